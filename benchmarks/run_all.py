"""Run every benchmark script in this folder (bench_*.py) in turn; each prints its own table and
side-by-side ratios and writes its section of benchmarks/results.md."""

import subprocess
import sys
from pathlib import Path

here = Path(__file__).resolve().parent
scripts = sorted(here.glob("bench_*.py"))
if not scripts:
    sys.exit("no benchmarks found")
status = 0
for script in scripts:
    print(f"==> {script.name}", flush=True)
    status |= subprocess.call([sys.executable, str(script)])
sys.exit(status)
