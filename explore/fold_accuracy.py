"""Fold of order 1, order 2 and the lattice as eps decreases (N = 5 chain, eps-scaled parameters fixed)."""
import json
import time


import duffing_lattice as dl
from duffing_lattice.analysis.branches import fold_accuracy

for name in ("paper-hardening",):
    base = dl.preset(name, N=5)
    t = time.time()
    out = fold_accuracy(base, [0.02, 0.01, 0.005, 0.0025], sigma_start=0.8, sigma_stop=5.0)
    print(name, "wall", time.time() - t)
    print(f"{'eps':>8} {'sigma1':>14} {'sigma2':>14} {'sigmaL':>14} {'err1':>10} {'err2':>10}")
    for i in range(out["eps"].size):
        print(f"{out['eps'][i]:8.4f} {out['sigma1'][i]:14.9f} {out['sigma2'][i]:14.9f} {out['sigmaL'][i]:14.9f} "
              f"{out['err1'][i]:10.3e} {out['err2'][i]:10.3e}")
    print("fitted orders (sigma): order 1", out["order1"][0], " order 2", out["order2"][0])
    json.dump({k: v.tolist() for k, v in out.items()}, open(f"explore/fold_accuracy_{name}.json", "w"), indent=1)
