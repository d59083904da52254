"""Count of coexisting / stable / stable localized states against Theta, softening preset (N = 41)."""
import json
import time

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import duffing_lattice as dl
from duffing_lattice.analysis.coexistence import coexistence_scan
from duffing_lattice.solvers.continuation import continuation

c = dl.preset("paper-softening")
Thetas = np.round(np.linspace(0.312, 0.328, 9), 4)
t = time.time()
br = continuation(c, "Theta", 0.312, 0.330, ds=1e-2, max_points=600, save_states=True)
out = coexistence_scan(c, Thetas, n_random=16, n_deflation_random=8, max_attempts=80, branch=br)
print("wall", time.time() - t)
keys = ("Theta", "n_states", "n_stable", "n_stable_localized", "n_time_domain", "time_domain_matched",
        "n_time_domain_converged")
print(" ".join(f"{k:>22}" for k in keys))
for i in range(len(Thetas)):
    print(" ".join(f"{out[k][i]:>22}" for k in keys))
json.dump({k: np.asarray(out[k]).tolist() for k in keys}, open("explore/coexistence_softening.json", "w"), indent=1)
fig, ax = plt.subplots(figsize=(7, 4))
for k in ("n_states", "n_stable", "n_stable_localized", "n_time_domain"):
    ax.plot(out["Theta"], out[k], "o-", label=k)
ax.set_xlabel("Theta")
ax.set_ylabel("count")
ax.legend()
fig.savefig("explore/coexistence_softening.png", dpi=110)
