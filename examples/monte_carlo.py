# %% [markdown]
# # Monte Carlo robustness and its acceptance table (Table "tab:acceptance_rates")
#
# Eq. "incertezas": damping, stiffness and forcing of every site varied at once by up to delta;
# each sample integrated from rest and classified as a soliton or not. The table gives every rate
# with its accepted count, the 95 % Clopper-Pearson interval and the converged fraction.
#
# Run as a script (`python examples/monte_carlo.py [small|paper]`) or open as a notebook with
# jupytext. `paper` runs the paper's 1000 samples per cell (long: use the CLI's --workers).

# %%
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent) if "__file__" in globals() else "examples")
from _size import out_dir, size

from duffing_lattice import plots, report
from duffing_lattice.execution import run_study

SIZE = size()
settings = ({"samples": 4, "chunk": 4, "deltas": [0.01, 0.05], "terms": ["derived"], "case": {"N": 11}}
            if SIZE == "small" else {})

# %%
run = run_study("robustness", settings, quick=SIZE == "small", out=out_dir())
print(f"{run.tasks_total} tasks, {run.wall_s:.1f} s; store {run.path}")

# %%
print(report.acceptance_markdown(run.dataset))

# %%
for p in plots.figures(run.dataset, out_dir()):
    if p.suffix == ".png":
        print(p)
