"""Two-parameter fold curves of the hardening preset (N = 41): the end of the resonant branch (the
first fold, 0.3411315) in (Theta, mu at the impurity), (Theta, K) and (Theta, chi_l)."""
import json
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import duffing_lattice as dl
from duffing_lattice.solvers.bifurcation import fold_curve
from duffing_lattice.solvers.continuation import continuation

c = dl.preset("paper-hardening")
br = continuation(c, "Theta", 0.336, 0.3412, ds=1e-2, A0="rest")
f = br.folds[0]
print("fold", f.param)
fig, axes = plt.subplots(1, 3, figsize=(13, 4))
res = {}
for ax, (p2, lo, hi) in zip(axes, (("mu", -8.0, -2.0), ("K", 1.2, 1.6), ("chi_l", 2.0, 3.0)), strict=True):
    pts = []
    for d in (1.0, -1.0):
        t = time.time()
        fc = fold_curve(c, f, ("Theta", p2), bounds2=(lo, hi), direction=d, ds=1e-2, ds_max=0.1, max_points=80)
        print(p2, d, fc.status, fc.message, len(fc.p1), time.time() - t)
        pts.append((fc.p1, fc.p2))
    th = np.concatenate([pts[1][0][::-1], pts[0][0]])
    p = np.concatenate([pts[1][1][::-1], pts[0][1]])
    res[p2] = {"Theta": th.tolist(), p2: p.tolist()}
    ax.plot(th, p, "k-")
    ax.set_xlabel("Theta")
    ax.set_ylabel(p2)
    ax.set_title(f"fold curve (Theta, {p2})")
fig.tight_layout()
fig.savefig("explore/fold_curves_hardening.png", dpi=100)
json.dump(res, open("explore/fold_curves_hardening.json", "w"))
