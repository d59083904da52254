# %% [markdown]
# # A Theta sweep with continuation (Fig. "Prova_de_soliton", panel (d))
#
# The softening chain swept down in Theta in the time domain (each point integrated from its
# neighbour's state, as the paper does), with the branch of the same steady states traced by
# pseudo-arclength continuation: stable solid, unstable dashed, folds and Hopf points.
#
# Run as a script (`python examples/theta_sweep_continuation.py [small|paper]`) or open as a
# notebook with jupytext.

# %%
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent) if "__file__" in globals() else "examples")
from _size import out_dir, size

import numpy as np

import duffing_lattice as dl
from duffing_lattice import plots
from duffing_lattice.studies.common import time_domain_sweep

SIZE = size()
# small: 11 sites, a short interval; paper: N = 41 over the paper's interval 0.332 -> 0.300.
N, LO, HI, N_SWEEP, MAX_POINTS = (11, 0.318, 0.332, 8, 300) if SIZE == "small" else (41, 0.300, 0.332, 41, 2000)

# %%
chain = dl.preset("paper-softening", N=N)
site = N // 2
branch = dl.continuation(chain.replace(Theta=HI), "Theta", HI, LO, max_points=MAX_POINTS)
print(f"continuation {HI} -> {LO}: {len(branch.p)} points, {branch.status}: {branch.message}")
for sp in sorted(branch.special_points, key=lambda s: s.param):
    if sp.kind != "bp":
        print(f"  {sp.kind:5s} Theta = {sp.param:.6f}")

# %%
Thetas = np.linspace(HI, LO, N_SWEEP)
sweep = time_domain_sweep([chain.replace(Theta=float(t)) for t in Thetas])
statuses = [str(dl.Status.parse(int(s))) for s in sweep["status"]]
print("time-domain sweep down:", ", ".join(f"{t:.4f} {s}" for t, s in zip(Thetas, statuses, strict=True)))

# %%
fig, ax = plots.subplots(figsize=(plots.COLUMN_IN, 2.4))
p, u, nu = np.asarray(branch.p), np.asarray(branch.u_amplitude), np.asarray(branch.n_unstable)
ax.plot(p, np.where(nu == 0, u, np.nan), "k-", lw=0.9, label="continuation, stable")
ax.plot(p, np.where(nu > 0, u, np.nan), "k--", lw=0.7, label="continuation, unstable")
ok = np.asarray(sweep["status"]) == int(dl.Status.CONVERGED)
ax.plot(Thetas[ok], sweep["u_amplitude"][ok, site], "<", color=plots.colour("softening", 0.6),
        label="time domain, sweep down")
ax.set_xlabel(plots.THETA)
ax.set_ylabel(rf"$\max_t |u_{{{site}}}|$")
ax.legend(loc="upper left", fontsize=6)
print(plots.save(fig, out_dir(), "example-theta-sweep")[0])
