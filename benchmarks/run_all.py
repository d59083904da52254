"""``make bench``: every benchmark in turn, each printing its table of side-by-side timings; the
combined output is written to benchmarks/results.md (overwritten each run, atomically)."""

import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

here = Path(__file__).resolve().parent
SCRIPTS = [("bench_fast.py", []), ("bench_scaling.py", []), ("bench_studies.py", []), ("bench_continuation.py", []),
           ("bench_peers.py", []), ("bench_issue14.py", []), ("bench_shortcut.py", [])]

parts = [f"# Benchmark results\n\nWritten by `make bench` on {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
         f"{platform.node()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the start. "
         "Numbers come from this run only.\n"]
status = 0
for script, args in SCRIPTS:
    print(f"==> {script}", flush=True)
    p = subprocess.run([sys.executable, str(here / script), *args], capture_output=True, text=True)
    print(p.stdout, end="")
    if p.returncode:
        print(p.stderr, file=sys.stderr)
        status = 1
    parts.append(f"\n<!-- {script} -->\n\n{p.stdout}\n")
fd, tmp = tempfile.mkstemp(dir=here, prefix=".results.", suffix=".md")
with os.fdopen(fd, "w") as fh:
    fh.write("".join(parts))
os.replace(tmp, here / "results.md")
print(f"wrote {here / 'results.md'}")
sys.exit(status)
