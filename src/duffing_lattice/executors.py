"""Where the work runs: in this process, in a local pool of processes, or on a Dask cluster.

Every executor has ``run(fn, items)``, yielding ``(item, fn(item))`` as each item finishes (in
any order), and ``close()``. Executors catch nothing: an exception raised by ``fn`` comes out of
``run`` with its traceback (a worker's traceback is chained to it), so that a bug stops the run;
deciding which failures are a sample's numerical outcome is the caller's business (the runner
records those, see ``execution.run_task``). The caller, not the executor, writes results, so the
store stays the one record of what is done. ``fn`` must be a module-level function (it is
pickled for processes).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol, TypeVar

from .dask_executor import DaskExecutor
from .errors import ExecutorError, ParameterError
from .params import close_match

#: How many times in a row the pool may die under one item before the run gives up (an item
#: that kills every worker it lands on, e.g. by exhausting memory, is not retried for ever).
POOL_RESTARTS = 3

EXECUTORS = ("serial", "processes", "dask")

T = TypeVar("T")
R = TypeVar("R")


class Executor(Protocol):
    """What the runner needs of an executor."""

    name: str
    workers: int

    def run(self, fn: Callable[[T], R], items: Iterable[T],
            started: Callable[[], None] | None = None) -> Iterator[tuple[T, R]]: ...

    def close(self) -> None: ...


class SerialExecutor:
    """In this process, one item after another."""

    name = "serial"
    workers = 1

    def run(self, fn: Callable[[T], R], items: Iterable[T],
            started: Callable[[], None] | None = None) -> Iterator[tuple[T, R]]:
        if started is not None:
            started()
        for item in items:
            yield item, fn(item)

    def close(self) -> None:
        pass


def _exit_with_parent(parent: int) -> None:
    """Pool initializer: end this worker when the process that started it dies.

    A worker blocked on its pipe, or busy in a compiled loop, would otherwise outlive a CLI
    killed by SIGKILL or SIGTERM for minutes. On Linux the kernel sends SIGKILL on the parent's
    death (``PR_SET_PDEATHSIG``); everywhere a daemon thread also polls the parent pid.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)        # PR_SET_PDEATHSIG = 1
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:      # the parent died before the line above ran
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


class ProcessExecutor:
    """A local pool of worker processes (``workers`` defaults to the number of cores).

    Workers exit with the process that started them (:func:`_exit_with_parent`). A worker that
    dies (killed, out of memory) costs only time: the pool is rebuilt and every item that was in
    flight is submitted again, at most :data:`POOL_RESTARTS` times in a row for one item
    (then :class:`ExecutorError`).
    """

    name = "processes"

    def __init__(self, workers: int | None = None):
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise ParameterError([("workers", f"must be an integer >= 1, got {workers!r}")])
        self.workers: int = workers or os.cpu_count() or 1
        self._pool: ProcessPoolExecutor | None = None

    def run(self, fn: Callable[[T], R], items: Iterable[T],
            started: Callable[[], None] | None = None) -> Iterator[tuple[T, R]]:
        todo = list(items)
        if not todo:
            if started is not None:
                started()
            return
        it = iter([(x,) for x in todo])  # wrapped, so that no item is mistaken for the end
        # Keep a bounded number in flight so that an interrupted run has little work in the air.
        pending: dict[Future[R], T] = {}
        retry: list[T] = []          # items lost with a dead pool, submitted again first
        restarts = 0

        def rebuild() -> None:
            # Every future of a broken pool fails: take them all back, and start a new pool.
            nonlocal restarts
            retry.extend(pending.values())
            pending.clear()
            restarts += 1
            if restarts > POOL_RESTARTS:
                raise ExecutorError(f"the process pool died {restarts} times in a row (a worker was killed: "
                                    "out of memory?); the partial store is kept for --resume")
            self._discard_pool()

        def fill() -> None:
            while len(pending) < 2 * self.workers:
                if retry:
                    item = retry.pop(0)
                else:
                    nxt = next(it, None)
                    if nxt is None:
                        return
                    item = nxt[0]
                try:
                    pending[self._ensure_pool().submit(fn, item)] = item
                except BrokenProcessPool:
                    retry.insert(0, item)
                    rebuild()

        try:
            fill()
            if started is not None:
                started()       # the workers are forked and busy: nothing of this thread is in them
            while pending:
                # timed: a Ctrl-C delivered to the pool's own thread is raised in the main thread
                # only when it next runs Python
                done, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                broken = False
                for fut in done:
                    item = pending.pop(fut)
                    try:
                        # A worker's exception is raised here, its traceback chained as the cause.
                        result = fut.result()
                    except BrokenProcessPool:
                        retry.append(item)
                        broken = True
                        continue
                    restarts = 0
                    yield item, result
                if broken:
                    rebuild()
                fill()
        finally:
            for fut in pending:
                fut.cancel()

    def _ensure_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_exit_with_parent,
                                             initargs=(os.getpid(),))
        return self._pool

    def _discard_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def make_executor(kind: str = "processes", workers: int | None = None, **kwargs: Any) -> Executor:
    """An executor by name: ``serial``, ``processes`` or ``dask`` (``kwargs`` go to DaskExecutor)."""
    if kind == "serial":
        return SerialExecutor()
    if kind == "processes":
        if workers == 1:
            return SerialExecutor()
        return ProcessExecutor(workers)
    if kind == "dask":
        return DaskExecutor(workers=workers, **kwargs)
    raise ParameterError([("executor", f"unknown executor {kind!r}; use one of {EXECUTORS}"
                           + close_match(str(kind), EXECUTORS))])
