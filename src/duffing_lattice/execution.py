"""Where the work runs (serially, local processes, a Dask cluster) and the study runner.

The runner keeps one writer: results come back to this process as tasks finish and are written
into the study's chunked Zarr store here, so that the store is the record of what is done.

Every executor has one method, ``run(fn, items)``, yielding ``(item, result, error)`` as each item
finishes (in any order). The caller, not the executor, writes results, so the store stays the one
record of what is done. ``fn`` must be a module-level function (it is pickled for processes).
"""

from __future__ import annotations

import os
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterable, Iterator

import hashlib
import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
import xarray as xr
import zarr

from .params import ParameterError, close_match
from .store import _jsonable, open_zarr, provenance, write_zarr
from .studies.base import Study, Task, Var, get_study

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


def config_hash(cfg: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(_jsonable(cfg), sort_keys=True).encode()).hexdigest()[:16]


def run_task(job: tuple[str, dict[str, Any], Task]) -> tuple[dict[str, np.ndarray], float]:
    """Executed on a worker: the study's compute for one task, and its wall time."""
    name, cfg, task = job
    study = get_study(name)
    t0 = time.perf_counter()
    out = study.compute(cfg, task)
    return out, time.perf_counter() - t0


def _region_index(var: Var, region: Mapping[str, tuple[int, int]]) -> tuple[slice, ...]:
    return tuple(slice(*region[d]) if d in region else slice(None) for d in var.dims)


def _skeleton(study: Study, cfg: dict[str, Any], tasks: list[Task], path: Path) -> None:
    coords, variables = study.layout(cfg)
    data = {}
    encoding = {}
    for name, var in variables.items():
        shape = tuple(len(coords[d]) for d in var.dims)
        dt = np.dtype(var.dtype)
        fill = np.nan if np.issubdtype(dt, np.floating) else (False if dt == np.bool_ else -1)
        data[name] = xr.DataArray(np.full(shape, fill, dtype=dt), dims=var.dims, attrs=dict(var.attrs))
        # Chunks follow the task regions so that each task writes whole chunks.
        t0 = tasks[0].region if tasks else {}
        encoding[name] = {"chunks": tuple((t0[d][1] - t0[d][0]) if d in t0 else len(coords[d]) for d in var.dims)}
    data["task_done"] = xr.DataArray(np.zeros(len(tasks), dtype=bool), dims=("task",),
                                     attrs={"long_name": "task finished and written"})
    ds = xr.Dataset(data, coords={k: v for k, v in coords.items()})
    ds.attrs.update({"study": study.name, "config_hash": config_hash(cfg),
                     "config": json.dumps(_jsonable(cfg), sort_keys=True), "compute_s": 0.0})
    if path.exists():
        shutil.rmtree(path)
    ds.to_zarr(path, mode="w", consolidated=False, encoding=encoding, zarr_format=2)


@dataclass
class StudyRun:
    """What :func:`run_study` returns: the stored Dataset, where it is, its figures and timings."""

    name: str
    path: Path
    dataset: xr.Dataset
    wall_s: float
    compute_s: float
    tasks_run: int
    tasks_total: int


def run_study(name: str, overrides: Mapping[str, Any] | None = None, *, quick: bool = False,
              out: str | Path = "results", executor=None, resume: bool = False,
              progress: Callable[[int, int], None] | None = None,
              stop_after: int | None = None) -> StudyRun:
    """Run (or resume) a study and write ``out/NAME.zarr``.

    Store life cycle: ``out/NAME.zarr.partial`` holds the skeleton (every variable allocated, a
    ``task_done`` flag per task); each finished task writes its region and then its flag.
    ``resume`` reopens the partial store (refusing one made with another config) and submits
    only the tasks whose flag is unset. When all are done the finalized Dataset is written to
    ``out/NAME.zarr`` through a temporary name and a rename, and the partial store is removed.

    Parameters
    ----------
    progress : callable ``progress(done, total)`` after each finished task.
    stop_after : int
        Stop after this many tasks (testing interruption); the partial store is kept.
    """
    study = get_study(name)
    cfg = study.config(overrides, quick=quick)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    final = out / f"{name}.zarr"
    partial = out / f"{name}.zarr.partial"
    tasks = study.tasks(cfg)
    _, variables = study.layout(cfg)
    h = config_hash(cfg)
    if resume and partial.exists():
        root = zarr.open_group(str(partial), mode="r+")
        if root.attrs.get("config_hash") != h:
            raise ParameterError([("--resume", f"{partial} was made with another configuration; "
                                   "rerun without --resume to start over")])
    else:
        _skeleton(study, cfg, tasks, partial)
        root = zarr.open_group(str(partial), mode="r+")
    done = np.asarray(root["task_done"][:], dtype=bool)
    todo = [t for t in tasks if not done[t.id]]
    executor = executor or SerialExecutor()
    compute_s = float(root.attrs.get("compute_s", 0.0))
    failures = dict(root.attrs.get("failures", {}))
    start = time.perf_counter()
    n_done = int(done.sum())
    if progress:
        progress(n_done, len(tasks))
    jobs = [(name, cfg, t) for t in todo]
    ran = 0
    gen = executor.run(run_task, jobs)
    try:
        for job, result, error in gen:
            task = job[2]
            if error is None:
                values, dt = result
                compute_s += dt
            else:
                values = study.failed(cfg, task, error)
                failures[str(task.id)] = error.splitlines()[0][:500]
                root.attrs["failures"] = failures
            for vname, arr in values.items():
                root[vname][_region_index(variables[vname], task.region)] = arr
            root["task_done"][task.id] = True
            root.attrs["compute_s"] = compute_s
            ran += 1
            n_done += 1
            if progress:
                progress(n_done, len(tasks))
            if stop_after is not None and ran >= stop_after:
                break
    finally:
        gen.close()
        if hasattr(executor, "close"):
            executor.close()
    wall = time.perf_counter() - start
    if n_done < len(tasks):
        return StudyRun(name, partial, xr.open_zarr(partial, consolidated=False).load(), wall, compute_s,
                        ran, len(tasks))
    ds = xr.open_zarr(partial, consolidated=False).load()
    ds = ds.drop_vars("task_done")
    ds = study.finalize(ds, cfg)
    ds.attrs = {}
    ds.attrs.update(provenance(cfg, study=name, title=study.title, quick=quick, tasks=len(tasks),
                               compute_s=compute_s, failures=failures))
    write_zarr(ds, final)
    shutil.rmtree(partial, ignore_errors=True)
    stored = open_zarr(final)
    return StudyRun(name, final, stored, wall, compute_s, ran, len(tasks))


