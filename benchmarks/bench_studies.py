"""The whole robustness Monte Carlo (2 regimes x 4 uncertainty levels x 1000 samples, order 2)
on this machine, fast path, 2 local processes; and the same through Dask (LocalCluster of 1 and
2 workers), with the Dask overhead per task.

Each Monte Carlo is timed in a fresh interpreter (as a user's ``duffing-lattice run`` is), from
the executor's construction to ``run_study``'s return: the first run of a process pays the imports
and numba's set-up that its store and its readings need, and the later runs of a process do not
(an earlier version timed processes(2) first and Dask after it in the same process, which gave
Dask a warm runner). The processes(2) and Dask(2) rows are the medians of :data:`ROUNDS` rounds
that alternate the two, so that a busy spell of this shared machine slows both alike. Dask runs
on a cluster that is already up, its workers warm (the package imported and the kernels loaded,
as on a cluster that serves many runs); a LocalCluster started for the run (``--dask-local``)
adds its start-up and its workers' first imports, timed once as its own row. Each Dask(2) run
gets a cluster started and warmed for it, closed after it: until 2026-12-24 one cluster stayed
up through the rounds and its idle servers (0.88-1.36 s of CPU in 10 s here) slowed the
processes(2) runs beside it. The running clusters have the settings README "Running on a
cluster" gives for servers started by hand (``LOCAL_CLUSTER_CONFIG``); one more run has Dask's
defaults."""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from duffing_lattice.dask_executor import LOCAL_CLUSTER_CONFIG, DaskExecutor


#: Alternating rounds of the processes(2) and Dask(2) Monte Carlo, each run in a fresh process.
ROUNDS = 3

FRESH_SNIPPET = r"""
import json, sys, tempfile, time
from duffing_lattice.dask_executor import DaskExecutor
from duffing_lattice.execution import ProcessExecutor, run_study
kind, arg, cfg = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
t = time.perf_counter()
if kind == "processes":
    ex = ProcessExecutor(int(arg))
elif kind == "dask-local":
    ex = DaskExecutor(local_workers=int(arg))
else:
    ex = DaskExecutor(scheduler=arg)
with tempfile.TemporaryDirectory() as d:
    run_study("robustness", cfg, out=d, executor=ex)
    print(time.perf_counter() - t)
"""


def fresh(kind: str, arg: str | int, cfg: dict) -> float:
    """The wall time of one Monte Carlo in a fresh interpreter: ``kind`` "processes" (``arg``
    workers), "dask-local" (a LocalCluster of ``arg`` workers started for the run) or "dask" (the
    running scheduler at address ``arg``)."""
    out = subprocess.run([sys.executable, "-c", FRESH_SNIPPET, kind, str(arg), json.dumps(cfg)],
                         check=True, capture_output=True, text=True).stdout.split()
    return float(out[-1])


def _warm_worker() -> None:
    # what a worker's first task loads: the package, the study runner and the studies (xarray
    # with them: 0.74 s a worker here, paid in its first task before 2026-12-24) and the order-2
    # kernels with the lane loop
    import duffing_lattice.execution
    import duffing_lattice.studies  # noqa: F401
    from duffing_lattice import preset
    from duffing_lattice.solvers.batched import integrate_batch
    c = preset("paper-hardening").replace(N=5, mu=0.0)
    integrate_batch("order2", [c, c], "rest", 1.0, steady=True, workers=1, terms="derived")


def warm_cluster(n: int, defaults: bool = False):
    """A LocalCluster of ``n`` single-threaded workers, each warmed by :func:`_warm_worker`, with
    the settings README "Running on a cluster" gives for servers started by hand
    (``LOCAL_CLUSTER_CONFIG``), or Dask's ``defaults``."""
    import dask
    from distributed import Client, LocalCluster
    with dask.config.set({} if defaults else LOCAL_CLUSTER_CONFIG):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, dashboard_address=None)
        client = Client(cluster)
    client.run(_warm_worker)
    return cluster, client


def on_warm_cluster(n: int, cfg: dict, defaults: bool = False) -> float:
    """:func:`fresh` Monte Carlo on a :func:`warm_cluster` of ``n`` started for it, closed after it."""
    cluster, client = warm_cluster(n, defaults)
    try:
        return fresh("dask", cluster.scheduler_address, cfg)
    finally:
        client.close()
        cluster.close()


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
    procs, dask2 = [], []
    for _ in range(ROUNDS):
        # processes(2) with no cluster alive: an idle LocalCluster of 2 workers took 0.88-1.36 s of
        # CPU in 10 s here (heartbeats and monitors of the scheduler, nannies and workers), which the
        # runs of processes(2) had to share the two cores with while it waited between the rounds
        procs.append(fresh("processes", 2, cfg))
        dask2.append(on_warm_cluster(2, cfg))
    w_d1 = on_warm_cluster(1, cfg)
    w_dd = on_warm_cluster(2, cfg, defaults=True)
    w_local = fresh("dask-local", 2, cfg)
    w_p, w_d2 = statistics.median(procs), statistics.median(dask2)
    ratio = statistics.median(p / d for p, d in zip(procs, dask2, strict=True))
    print("| executor | wall (s) | samples per s | ratio to processes(2) | runs |")
    print("|---|---|---|---|---|")
    print(f"| processes, 2 workers | {w_p:.1f} | {n / w_p:.0f} | 1.00 | median of {ROUNDS}: "
          f"{', '.join(f'{w:.1f}' for w in procs)} |")
    print(f"| dask, running cluster of 1 warm worker | {w_d1:.1f} | {n / w_d1:.0f} | {w_p / w_d1:.2f} | one run |")
    print(f"| dask, running cluster of 2 warm workers | {w_d2:.1f} | {n / w_d2:.0f} | {ratio:.2f} | median of "
          f"{ROUNDS}: {', '.join(f'{w:.1f}' for w in dask2)} |")
    print(f"| dask, running cluster of 2 warm workers, Dask's default settings | {w_dd:.1f} | {n / w_dd:.0f} | "
          f"{w_p / w_dd:.2f} | one run |")
    print(f"| dask LocalCluster of 2 started for the run | {w_local:.1f} | {n / w_local:.0f} | {w_p / w_local:.2f} | "
          "one run |")
    print("\n(each run in a fresh process, timed from the executor's construction to run_study's return; the "
          "processes(2) and Dask(2) runs alternate, each Dask(2) run on a cluster started and warmed for it and closed "
          "after it, so that no idle cluster shares the cores with processes(2); the Dask(2) ratio is the median of "
          "the rounds' own ratios. The running clusters have the settings of dask_executor.LOCAL_CLUSTER_CONFIG, as "
          "README \"Running on a cluster\" gives them for servers started by hand, but for the row that says "
          "otherwise)")
    both = dict(cfg, terms=["derived", "paper"])
    w_b = fresh("processes", 2, both)
    print(f"\nBoth order-2 variants (16000 samples), processes(2), one run: {w_b:.1f} s")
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
