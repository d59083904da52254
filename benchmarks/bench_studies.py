"""The whole robustness Monte Carlo (2 regimes x 4 uncertainty levels x 1000 samples, order 2)
on this machine, fast path, 2 local processes; and the same through Dask (LocalCluster of 1 and
2 workers), with the Dask overhead per task."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

from duffing_lattice.dask_executor import DaskExecutor
from duffing_lattice.execution import ProcessExecutor, run_study


def timed(executor, cfg):
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        r = run_study("robustness", cfg, out=d, executor=executor)
        return time.perf_counter() - t, r


WIDE_SNIPPET = r"""
import sys, tempfile, time
from duffing_lattice.execution import ProcessExecutor, run_study
cfg = {"terms": ["derived"], "samples": 1000, "chunk": 250}
for _ in range(2):     # the first compiles into the empty cache of this setting
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        run_study("robustness", cfg, out=d, executor=ProcessExecutor(2))
        w = time.perf_counter() - t
print(w)
"""


def host_features() -> str:
    import llvmlite.binding as ll
    ll.initialize_native_target()
    return ll.get_host_cpu_features().flatten()


def _second_run(env: dict[str, str]) -> float:
    out = subprocess.run([sys.executable, "-c", WIDE_SNIPPET], env=env, check=True, capture_output=True,
                         text=True).stdout.split()
    return float(out[-1])


def wide_vectors_row() -> None:
    """The opt-in of the README ("Speed"): numba's code for 512-bit vectors on an AVX-512 CPU
    (LLVM prefers 256-bit ones there unless told otherwise), against the default, each the second
    run of a fresh process (NUMBA_CPU_FEATURES is read when numba is imported; its cache is its
    own)."""
    features = host_features()
    if "+avx512f" not in features.split(","):
        print("\n512-bit vectors: this CPU has no AVX-512 (row skipped)")
        return
    w_default = _second_run(dict(os.environ))
    with tempfile.TemporaryDirectory() as cache:
        w_wide = _second_run(dict(os.environ, NUMBA_CPU_FEATURES=features + ",-prefer-256-bit",
                                  NUMBA_CACHE_DIR=cache))
    print(f"\nprocesses(2), second run of a fresh process: {w_default:.1f} s; with 512-bit vectors "
          f"(NUMBA_CPU_FEATURES = the host's features + \"-prefer-256-bit\", opt-in): {w_wide:.1f} s "
          f"(x{w_default / w_wide:.2f})")


def main() -> None:
    cfg = {"terms": ["derived"], "samples": 1000, "chunk": 250}
    n = 2 * 4 * 1000
    print("## Robustness Monte Carlo, whole study (order 2, derived terms, 8000 samples, 32 tasks)\n")
    print("| executor | wall (s) | samples per s | ratio to processes(2) |")
    print("|---|---|---|---|")
    w_p, r = timed(ProcessExecutor(2), cfg)
    print(f"| processes, 2 workers | {w_p:.1f} | {n / w_p:.0f} | 1.00 |")
    for k in (1, 2):
        w, _ = timed(DaskExecutor(local_workers=k), cfg)
        print(f"| dask LocalCluster, {k} worker(s) | {w:.1f} | {n / w:.0f} | {w_p / w:.2f} |")
    both = dict(cfg, terms=["derived", "paper"])
    w_b, _ = timed(ProcessExecutor(2), both)
    print(f"\nBoth order-2 variants (16000 samples), processes(2): {w_b:.1f} s")
    wide_vectors_row()
    # Dask overhead per task: tiny tasks, time per round trip.
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as c, Client(c) as client:
        ex = DaskExecutor(client=client)
        list(ex.run(abs, range(50)))
        t = time.perf_counter()
        list(ex.run(abs, range(500)))
        per = (time.perf_counter() - t) / 500
    print(f"Dask overhead per task (500 trivial tasks on 2 workers): {1e3 * per:.2f} ms")


if __name__ == "__main__":
    main()
