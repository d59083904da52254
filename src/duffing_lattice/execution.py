"""Where the work runs: serially, in local processes, or on a Dask cluster.

Every executor has one method, ``run(fn, items)``, yielding ``(item, result, error)`` as each item
finishes (in any order). The caller, not the executor, writes results, so the store stays the one
record of what is done. ``fn`` must be a module-level function (it is pickled for processes).
"""

from __future__ import annotations

import os
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterable, Iterator

from .params import ParameterError, close_match

EXECUTORS = ("serial", "processes", "dask")


def _describe(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


class SerialExecutor:
    """In this process, one item after another."""

    name = "serial"
    workers = 1

    def run(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> Iterator[tuple[Any, Any, str | None]]:
        for item in items:
            try:
                yield item, fn(item), None
            except Exception as exc:  # one bad task never stops a study
                yield item, None, _describe(exc) + "\n" + traceback.format_exc(limit=3)

    def close(self) -> None:
        pass


class ProcessExecutor:
    """A local pool of worker processes (``workers`` defaults to the number of cores)."""

    name = "processes"

    def __init__(self, workers: int | None = None):
        if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
            raise ParameterError([("workers", f"must be an integer >= 1, got {workers!r}")])
        self.workers = workers or os.cpu_count() or 1
        self._pool: ProcessPoolExecutor | None = None

    def run(self, fn, items):
        items = list(items)
        if not items:
            return
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers)
        # Keep a bounded number in flight so that an interrupted run has little work in the air.
        pending = {}
        it = iter(items)
        for item in it:
            pending[self._pool.submit(fn, item)] = item
            if len(pending) >= 2 * self.workers:
                break
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                item = pending.pop(fut)
                exc = fut.exception()
                if exc is None:
                    yield item, fut.result(), None
                else:
                    yield item, None, _describe(exc)
                nxt = next(it, None)
                if nxt is not None:
                    pending[self._pool.submit(fn, nxt)] = nxt

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def make_executor(kind: str = "processes", workers: int | None = None, **kwargs: Any):
    """An executor by name: ``serial``, ``processes`` or ``dask``."""
    if kind == "serial":
        return SerialExecutor()
    if kind == "processes":
        if workers == 1:
            return SerialExecutor()
        return ProcessExecutor(workers)
    if kind == "dask":
        from .dask_executor import DaskExecutor  # optional dependency
        return DaskExecutor(workers=workers, **kwargs)
    raise ParameterError([("executor", f"unknown executor {kind!r}; use one of {EXECUTORS}"
                           + close_match(str(kind), EXECUTORS))])
