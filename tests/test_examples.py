"""The examples (percent-format scripts, notebooks via jupytext) run at their small size."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(p for p in EXAMPLES.glob("*.py") if not p.name.startswith("_"))


def test_examples_exist_and_are_percent_format():
    names = {p.stem for p in SCRIPTS}
    assert {"lattice_vs_amplitude", "theta_sweep_continuation", "monte_carlo"} <= names
    for p in SCRIPTS:
        text = p.read_text()
        assert text.startswith("# %% [markdown]") and text.count("\n# %%") >= 2, p.name


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_example_runs_at_small_size(script, tmp_path):
    env = dict(os.environ, DUFFING_EXAMPLE_SIZE="small", DUFFING_EXAMPLE_OUT=str(tmp_path), MPLBACKEND="Agg")
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, cwd=tmp_path,
                       timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    assert list(tmp_path.glob("*.png")), r.stdout
    print(f"{script.name}: {time.perf_counter() - t0:.1f} s")


def test_a_bad_size_is_one_line():
    r = subprocess.run([sys.executable, str(EXAMPLES / "lattice_vs_amplitude.py"), "huge"], capture_output=True,
                       text=True, env=dict(os.environ, PYTHONPATH=str(EXAMPLES.parent / "src")))
    assert r.returncode != 0 and "size must be one of ('small', 'paper'), got 'huge'" in r.stderr
