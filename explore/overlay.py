"""Overlay of the lattice, order-1 and order-2 branches (3 Theta amplitude at the impurity) for the
paper presets, N = 41; writes explore/overlay_<preset>.png and .json (fold table)."""
import json
import sys
import time

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import duffing_lattice as dl
from duffing_lattice.analysis.branches import fold_table, overlay

RANGES = {"paper-hardening": (0.336, 0.345), "paper-softening": (0.312, 0.330)}
name = sys.argv[1]
c = dl.preset(name)
t = time.time()
data = overlay(c, *RANGES[name])
print(name, "wall", time.time() - t, {m: data[m]["status"] for m in ("order1", "order2", "lattice")})
for row in fold_table(data):
    print(row)
for m in ("order1", "order2", "lattice"):
    print(m, data[m]["special"])
fig, ax = plt.subplots(figsize=(8, 5))
for m, col in (("order1", "tab:blue"), ("order2", "tab:orange"), ("lattice", "k")):
    d = data[m]
    th, a, st = d["Theta"], d["amplitude3"], d["stable"]
    ax.plot(th, np.where(st, a, np.nan), "-", color=col, label=f"{m} stable")
    ax.plot(th, np.where(~st, a, np.nan), "--", color=col, lw=0.8, label=f"{m} unstable")
    for f in d["folds"]:
        ax.axvline(f, color=col, lw=0.3)
ax.set_xlabel("Theta")
ax.set_ylabel("|u_3Theta| at the impurity")
ax.set_title(name)
ax.legend(fontsize=7)
fig.savefig(f"explore/overlay_{name}.png", dpi=110)
json.dump({"folds": fold_table(data), "special": {m: data[m]["special"] for m in ("order1", "order2", "lattice")}},
          open(f"explore/overlay_{name}.json", "w"), indent=1)
np.savez(f"explore/overlay_{name}.npz", **{f"{m}_{k}": np.asarray(data[m][k]) for m in ("order1", "order2", "lattice")
                                          for k in ("Theta", "amplitude3", "stable")})
