"""The study runner: the Zarr skeleton, the task loop, resume and finalize.

Where the work runs is ``executors.py`` (serial, processes) and ``dask_executor.py``; this module
keeps one writer: results come back to this process as tasks finish and are written into the
study's chunked Zarr store here, so that the store is the record of what is done.

Failures: a task that raises one of ``studies.base.NUMERICAL_ERRORS`` is stored as ``failed``
(status variables) with its exception type and message in the ``failures`` attribute and its
traceback in ``tracebacks``, the same whichever executor ran it; samples that failed inside a
task are in ``failures`` too (key ``"TASK:WHERE"``). Any other exception is a bug: it stops
the run with its traceback and leaves the partial store for ``--resume``.
"""

from __future__ import annotations

import hashlib
import shutil
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
import zarr

from .errors import NUMERICAL_ERRORS, StoreError
from .executors import EXECUTORS, Executor, ProcessExecutor, SerialExecutor, make_executor
from .store import open_zarr, provenance, recover, write_zarr
from .studies.base import Study, Task, TaskResult, Var, describe, get_study
from .studies.fields import StudyConfig

__all__ = ["EXECUTORS", "Executor", "ProcessExecutor", "SerialExecutor", "StudyRun", "config_hash",
           "make_executor", "run_study", "run_task"]


def config_hash(cfg: StudyConfig) -> str:
    """The identity of a config for ``--resume``: a hash of its JSON dump."""
    return hashlib.sha256(cfg.to_json().encode()).hexdigest()[:16]


@dataclass(frozen=True)
class TaskOutcome:
    """What a worker sends back: the task's result, or why it failed numerically."""

    result: TaskResult | None
    wall_s: float
    error: str | None = None
    traceback: str | None = None


def run_task(job: tuple[str, StudyConfig, Task]) -> TaskOutcome:
    """Executed on a worker: the study's compute for one task, and its wall time.

    A numerical failure (``NUMERICAL_ERRORS``) is returned with its traceback, formatted here on
    the worker so that every executor records the same text; anything else propagates.
    """
    name, cfg, task = job
    study = get_study(name)
    t0 = time.perf_counter()
    try:
        result = study.compute(cfg, task)
    except NUMERICAL_ERRORS as exc:
        return TaskOutcome(None, time.perf_counter() - t0, describe(exc), traceback.format_exc())
    return TaskOutcome(result, time.perf_counter() - t0)


def _region_index(var: Var, region: Mapping[str, tuple[int, int]]) -> tuple[slice, ...]:
    return tuple(slice(*region[d]) if d in region else slice(None) for d in var.dims)


def _skeleton(study: Study[Any], cfg: StudyConfig, tasks: list[Task], path: Path) -> None:
    coords, variables = study.layout(cfg)
    # Chunks follow the task regions (the first task that splits a dim) so tasks write whole chunks.
    split: dict[str, int] = {}
    for t in tasks:
        for d, (a, b) in t.region.items():
            split.setdefault(d, b - a)
    data = {}
    encoding = {}
    for name, var in variables.items():
        shape = tuple(len(coords[d]) for d in var.dims)
        dt = np.dtype(var.dtype)
        fill = np.nan if np.issubdtype(dt, np.floating) else (False if dt == np.bool_ else -1)
        data[name] = xr.DataArray(np.full(shape, fill, dtype=dt), dims=var.dims, attrs=dict(var.attrs))
        encoding[name] = {"chunks": tuple(split.get(d, len(coords[d])) for d in var.dims)}
    data["task_done"] = xr.DataArray(np.zeros(len(tasks), dtype=bool), dims=("task",),
                                     attrs={"long_name": "task finished and written"})
    ds = xr.Dataset(data, coords=dict(coords))
    ds.attrs.update({"study": study.name, "config_hash": config_hash(cfg), "config": cfg.to_json(),
                     "compute_s": 0.0})
    if path.exists():
        shutil.rmtree(path)
    ds.to_zarr(path, mode="w", consolidated=False, encoding=encoding, zarr_format=2)


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` returns: the stored Dataset, where it is, and timings."""

    name: str
    path: Path
    dataset: xr.Dataset
    wall_s: float
    compute_s: float
    tasks_run: int
    tasks_total: int


def run_study(name: str, overrides: Mapping[str, Any] | None = None, *, quick: bool = False,
              out: str | Path = "results", executor: Executor | None = None, resume: bool = False,
              progress: Callable[[int, int], None] | None = None) -> StudyRun:
    """Run (or resume) a study and write ``out/NAME.zarr``.

    Store life cycle: ``out/NAME.zarr.partial`` holds the skeleton (every variable allocated, a
    ``task_done`` flag per task); each finished task writes its region and then its flag.
    ``resume`` reopens the partial store (refusing one made with another config:
    :class:`StoreError`) and submits only the tasks whose flag is unset. When all are done the
    finalized Dataset is written to ``out/NAME.zarr`` (``store.write_zarr``) and the partial
    store is removed. The config is validated before anything is written.

    Parameters
    ----------
    executor : where the tasks run (default: serially here). An executor given here is the
        caller's: it is not closed.
    progress : callable ``progress(done, total)``, before the first task and after each one.
        An exception it raises stops the run as an interrupt does (the partial store is kept).
    """
    study = get_study(name)
    cfg = study.config(overrides, quick=quick)
    tasks = study.tasks(cfg)
    _, variables = study.layout(cfg)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    final = out / f"{name}.zarr"
    partial = out / f"{name}.zarr.partial"
    recover(final)
    h = config_hash(cfg)
    if resume and partial.exists():
        root: Any = zarr.open_group(str(partial), mode="r+")
        if root.attrs.get("config_hash") != h:
            raise StoreError(f"--resume: {partial} was made with another configuration; "
                             "rerun without --resume to start over")
    else:
        _skeleton(study, cfg, tasks, partial)
        root = zarr.open_group(str(partial), mode="r+")
    done = np.asarray(root["task_done"][:], dtype=bool)
    todo = [t for t in tasks if not done[t.id]]
    compute_s = float(root.attrs.get("compute_s", 0.0))
    failures: dict[str, str] = dict(root.attrs.get("failures", {}))
    tracebacks: dict[str, str] = dict(root.attrs.get("tracebacks", {}))
    start = time.perf_counter()
    n_done = int(done.sum())
    if progress:
        progress(n_done, len(tasks))
    own = executor is None
    ex: Executor = SerialExecutor() if executor is None else executor
    ran = 0
    gen = ex.run(run_task, [(name, cfg, t) for t in todo])
    try:
        for job, outcome in gen:
            task = job[2]
            compute_s += outcome.wall_s
            if outcome.result is None:
                values: Mapping[str, np.ndarray] = study.failed(cfg, task)
                failures[str(task.id)] = (outcome.error or "")[:500]
                tracebacks[str(task.id)] = (outcome.traceback or "")[-4000:]
                root.attrs["tracebacks"] = tracebacks
            else:
                values = outcome.result.values
                failures.update({f"{task.id}:{where}": msg[:500] for where, msg in outcome.result.failures.items()})
            if failures:
                root.attrs["failures"] = failures
            for vname, arr in values.items():
                root[vname][_region_index(variables[vname], task.region)] = arr
            root["task_done"][task.id] = True
            root.attrs["compute_s"] = compute_s
            ran += 1
            n_done += 1
            if progress:
                progress(n_done, len(tasks))
    finally:
        close = getattr(gen, "close", None)  # a generator: stop the executor's submissions
        if close is not None:
            close()
        if own:
            ex.close()
    wall = time.perf_counter() - start
    ds = xr.open_zarr(partial, consolidated=False).load()
    ds = ds.drop_vars("task_done")
    ds = study.finalize(ds, cfg)
    ds.attrs = {}
    ds.attrs.update(provenance(cfg.dump(), study=name, title=study.title, quick=int(quick), tasks=len(tasks),
                               compute_s=compute_s, failures=failures, tracebacks=tracebacks))
    write_zarr(ds, final)
    shutil.rmtree(partial, ignore_errors=True)
    return StudyRun(name, final, open_zarr(final), wall, compute_s, ran, len(tasks))
