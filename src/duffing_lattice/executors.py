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

import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol, TypeVar

from .dask_executor import DaskExecutor
from .errors import ParameterError
from .params import close_match

EXECUTORS = ("serial", "processes", "dask")

T = TypeVar("T")
R = TypeVar("R")


class Executor(Protocol):
    """What the runner needs of an executor."""

    name: str
    workers: int

    def run(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R]]: ...

    def close(self) -> None: ...


class SerialExecutor:
    """In this process, one item after another."""

    name = "serial"
    workers = 1

    def run(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R]]:
        for item in items:
            yield item, fn(item)

    def close(self) -> None:
        pass


class ProcessExecutor:
    """A local pool of worker processes (``workers`` defaults to the number of cores)."""

    name = "processes"

    def __init__(self, workers: int | None = None):
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise ParameterError([("workers", f"must be an integer >= 1, got {workers!r}")])
        self.workers: int = workers or os.cpu_count() or 1
        self._pool: ProcessPoolExecutor | None = None

    def run(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[T, R]]:
        todo = list(items)
        if not todo:
            return
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers)
        pool = self._pool
        # Keep a bounded number in flight so that an interrupted run has little work in the air.
        pending: dict[Future[R], T] = {}
        it = iter(todo)

        def submit() -> None:
            for item in it:
                pending[pool.submit(fn, item)] = item
                return

        for _ in range(2 * self.workers):
            submit()
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    item = pending.pop(fut)
                    # A worker's exception is raised here, its traceback chained as the cause.
                    yield item, fut.result()
                    submit()
        finally:
            for fut in pending:
                fut.cancel()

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
