"""Studies on a Dask distributed cluster (``--executor dask``).

Tasks are submitted with ``Client.map`` (one future per study task: a chunk of samples or grid
points, seconds of work each) and gathered with ``as_completed``; the caller writes each result
to the study's store as it arrives, so the store stays the record of what is done. A worker that
dies mid-task costs only time: the scheduler reruns its tasks elsewhere (up to
``distributed.scheduler.allowed-failures`` times). Results are identical to a serial run because
every random draw is seeded per sample, not per worker.
"""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Callable, Iterable, Iterator
from typing import Any, TypeVar

from .errors import ExecutorError, ParameterError

T = TypeVar("T")
R = TypeVar("R")

#: Dask settings of the LocalCluster this executor starts (a cluster given by its scheduler
#: address keeps its own; README "Running on a cluster" gives them as environment variables).
#: Every server of it (scheduler, workers, nannies) wakes every 20 ms to measure its event loop's
#: latency, samples the system every 0.5 s and the worker's memory every 0.1 s, and each worker
#: samples its threads' stacks every 10 ms for the dashboard's profile; on a machine with no core
#: to spare those wake-ups take time from the tasks, which run for seconds each and are all
#: submitted at once (the scheduler queues them, so there is no queue on a worker for work
#: stealing to balance). Robustness Monte Carlo on 2 cores, three alternating rounds:
#: 14.09 / 14.32 / 14.57 s against 14.63 / 14.83 / 15.14 s with the defaults (processes(2):
#: 14.80 / 13.70 / 14.23 s). The profiler off as well (2026-12-24): an idle LocalCluster of 2
#: took 0.16 s of CPU in 10 s against 0.59-0.67 s without that and 0.97-1.14 s with the
#: defaults, and a Monte Carlo on a running cluster of 2 took 10.25-10.72 s against
#: 10.44-11.58 s and 10.96-11.84 s (processes(2): 9.18-10.45 s; three alternating rounds).
LOCAL_CLUSTER_CONFIG: dict[str, Any] = {
    "distributed.admin.tick.interval": "500ms",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.worker.profile.enabled": False,
    "distributed.scheduler.work-stealing": False,
}


def worker_environment() -> dict[str, str]:
    """:data:`LOCAL_CLUSTER_CONFIG` as the environment variables that Dask reads when a server
    starts (``DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL=500ms``, ...): for ``dask scheduler`` and
    ``dask worker`` started by hand on machines with no core to spare (README "Running on a
    cluster")."""
    return {"DASK_" + key.upper().replace(".", "__").replace("-", "_"): str(value)
            for key, value in LOCAL_CLUSTER_CONFIG.items()}


def _connect(dist: Any, scheduler: str, timeout: float) -> Any:
    """A Client of the scheduler at ``scheduler``, or :class:`ExecutorError` within about ``timeout``.

    ``Client(timeout=...)`` bounds the TCP connection but not the handshake: a live service that
    is not a Dask scheduler (the dashboard port 8787, a web server) accepts and then never
    answers, or answers bytes that Dask reads as a frame length (a MemoryError of exabytes). The
    connection is therefore made in a daemon thread, given a hard deadline here.
    """
    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box["client"] = dist.Client(scheduler, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError, TypeError, MemoryError, RuntimeError,
                NameError, asyncio.CancelledError) as exc:
            # NameError: distributed's sync() when the interpreter exits under a pending connect.
            box["error"] = exc

    worker = threading.Thread(target=connect, name="dask-connect", daemon=True)
    worker.start()
    worker.join(timeout + 1.0)
    hint = "start one with 'dask scheduler' (port 8786; 8787 is its dashboard) or use --dask-local N"
    if worker.is_alive():
        raise ExecutorError(f"--scheduler: {scheduler} accepted the connection but did not answer as a Dask "
                            f"scheduler within {timeout:g} s; {hint}")
    if "error" in box:
        exc = box["error"]
        if isinstance(exc, (MemoryError, TypeError, RuntimeError)):
            raise ExecutorError(f"--scheduler: {scheduler} did not answer as a Dask scheduler "
                                f"({type(exc).__name__}); {hint}")
        raise ExecutorError(f"--scheduler: no Dask scheduler answered at {scheduler} within {timeout:g} s "
                            f"({type(exc).__name__}); {hint}")
    return box["client"]


class DaskExecutor:
    """Run tasks on an existing scheduler (``scheduler="tcp://HOST:PORT"``) or on a
    ``LocalCluster`` of ``local_workers`` single-threaded worker processes started for the run.

    Raises :class:`ExecutorError` when ``distributed`` is missing or no scheduler answers.
    """

    name = "dask"

    def __init__(self, workers: int | None = None, scheduler: str | None = None, local_workers: int | None = None,
                 connect_timeout: float = 5.0, client: Any = None):
        try:
            import distributed  # optional dependency: imported when asked for
        except ImportError:  # pragma: no cover - optional dependency
            raise ExecutorError("--executor dask needs the 'distributed' package: "
                                "pip install 'duffing-lattice[dask]'") from None
        dist: Any = distributed  # untyped
        self._cluster: Any = None
        self._own_client = client is None
        if client is not None:
            self.client = client
        elif scheduler:
            self.client = _connect(dist, scheduler, connect_timeout)
        else:
            n = local_workers or workers or 2
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise ParameterError([("--dask-local", f"must be an integer >= 1, got {n!r}")])
            import dask

            with dask.config.set(LOCAL_CLUSTER_CONFIG):      # read as the servers start
                self._cluster = dist.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                  dashboard_address=None)
                self.client = dist.Client(self._cluster)
        self.workers: int = len(self.client.scheduler_info().get("workers", {})) or (local_workers or workers or 1)

    def run(self, fn: Callable[[T], R], items: Iterable[T],
            started: Callable[[], None] | None = None) -> Iterator[tuple[T, R]]:
        import distributed
        as_completed: Any = distributed.as_completed
        todo = list(items)
        if not todo:
            if started is not None:
                started()
            return
        futures = self.client.map(fn, todo, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            if started is not None:
                started()
            # this executor's own client: one of an existing scheduler is not the process's default,
            # where as_completed would look for it
            for fut in as_completed(futures, loop=self.client.loop):
                item = todo[index[fut.key]]
                # A task's exception is raised here with the worker's traceback.
                yield item, fut.result()
                fut.release()
        finally:
            for f in futures:
                if not f.done():
                    f.cancel()

    def close(self) -> None:
        if self._own_client:
            self.client.close()
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None
