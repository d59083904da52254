"""Scaling of the fast path: cost per step against N (41, 410, 4100) and per sample against the
batch size (1 .. 1024), with the peak memory of each run (a fresh process per case, so that
ru_maxrss is that case's peak). Order-2 equation (derived terms), rtol 1e-6, atol 1e-8."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys

CASE = r"""
import json, resource, sys, time
import numpy as np
import duffing_lattice as dl
from duffing_lattice.solvers.batched import integrate_batch
N, B, t_end = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
c = dl.preset("paper-hardening", N=N, disorder_site=N // 2)
rng = np.random.default_rng(0)
chains = [c.replace(K=c.K * (1 + 0.01 * rng.uniform(-1, 1, N))) for _ in range(B)]
# compile / load the cache: the one-lane kernel (a batch of one) and the lane kernel
integrate_batch("order2", [chains[0]], "rest", 10.0, workers=1)
integrate_batch("order2", [chains[0]] * 2, "rest", 10.0, workers=1)
t = time.perf_counter()
r = integrate_batch("order2", chains, "rest", t_end, workers=1)
dt = time.perf_counter() - t
print(json.dumps({"N": N, "B": B, "wall_s": dt, "nfev": int(r.nfev.sum()),
                  "peak_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def run(N, B, t_end, repeats=3):
    """Median wall time over ``repeats`` fresh processes (the peak memory of the last)."""
    runs = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, "-c", CASE, str(N), str(B), str(t_end)], capture_output=True,
                             text=True, check=True)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    r = dict(runs[-1])
    r["wall_s"] = statistics.median(x["wall_s"] for x in runs)
    return r


def main() -> None:
    print("## Scaling of the fast path (order 2, derived terms, 1 worker, medians of 3 processes)\n")
    print("Cost per right-hand-side evaluation against N (one trajectory, t = 0 .. 3000 from rest):\n")
    print("| N | wall (s) | nfev | us per evaluation | per evaluation / N (ns) | peak RSS (MiB) |")
    print("|---|---|---|---|---|---|")
    base = None
    for N in (41, 410, 4100):
        r = run(N, 1, 3000.0)
        per = 1e6 * r["wall_s"] / r["nfev"]
        base = base or per / N
        print(f"| {N} | {r['wall_s']:.3f} | {r['nfev']} | {per:.2f} | {1e3 * per / N:.1f} | {r['peak_MiB']:.0f} |")
    print("\nPer sample against the batch size (N = 41, t = 0 .. 2000, 1 % uncertainty on K):\n")
    print("| batch | wall (s) | ms per sample | ratio to batch 1 | peak RSS (MiB) |")
    print("|---|---|---|---|---|")
    ref = None
    for B in (1, 4, 16, 64, 256, 1024):
        r = run(41, B, 2000.0)
        ms = 1e3 * r["wall_s"] / B
        ref = ref or ms
        print(f"| {B} | {r['wall_s']:.3f} | {ms:.3f} | {ref / ms:.1f}x | {r['peak_MiB']:.0f} |")


if __name__ == "__main__":
    main()
