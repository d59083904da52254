# %% [markdown]
# # The lattice against the amplitude equations (Figs. "ValidationHardening" / "ValidationSoftening")
#
# The full lattice (Eq. "Eq mec normalizada") integrated from rest, against the order-1 and
# order-2 amplitude equations (Eq. "soliton") run to the steady-state criterion. In the softening
# case at F = 700 m/s^2 the order-1 equation misses the localized state that order 2 and the
# lattice share.
#
# Run as a script (`python examples/lattice_vs_amplitude.py [small|paper]`) or open as a notebook
# with jupytext (`jupytext --to notebook examples/lattice_vs_amplitude.py`).

# %%
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent) if "__file__" in globals() else "examples")
from _size import out_dir, size

import numpy as np

import duffing_lattice as dl
from duffing_lattice import plots
from duffing_lattice.analysis.validation import rmse

SIZE = size()
# small: a short chain and a short window (seconds); paper: N = 41, 500 periods, 200 discarded.
N, PERIODS, DISCARD = (11, 120, 60) if SIZE == "small" else (41, 500, 200)
print(f"size {SIZE}: N = {N}, {PERIODS} periods ({DISCARD} discarded)")

# %%
chain = dl.preset("paper-softening", N=N)
lattice = dl.simulate(chain, periods=PERIODS, discard=DISCARD)
order1 = dl.steady_state(chain, "order1")
order2 = dl.steady_state(chain, "order2")
site = N // 2
for name, r in (("order 1", order1), ("order 2", order2)):
    print(f"{name}: {r.status}, |A_{site}| = {r.A_abs[site]:.4f}, "
          f"RMSE against the lattice {rmse(r.u_amplitude, lattice.max_abs_u):.4f}")
print(f"lattice: {lattice.status}, max|u_{site}| = {lattice.max_abs_u[site]:.4f}")

# %%
fig, ax = plots.subplots(figsize=(plots.COLUMN_IN, 2.4))
n = np.arange(N)
ax.plot(n, lattice.max_abs_u, "ks", mfc="none", label="lattice from rest")
ax.plot(n, order1.u_amplitude, "-", color=plots.colour("softening", 0.2), label="order 1")
ax.plot(n, order2.u_amplitude, "--", color=plots.colour("softening", 0.65), label="order 2")
ax.set_xlabel(plots.SITE)
ax.set_ylabel(r"$\max_t |u_n|$")
ax.legend(loc="upper left")
print(plots.save(fig, out_dir(), "example-lattice-vs-amplitude")[0])
