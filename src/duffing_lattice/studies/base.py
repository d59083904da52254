"""What every study shares: a validated config, a task list, a chunked Zarr store written as tasks
finish, resume, and figures drawn from the stored data only.

A study is a pure function of its configuration: its tasks are fixed by the config, every random
draw comes from ``SeedSequence(seed, spawn_key=(...sample index...))`` (identical to
``SeedSequence(seed).spawn(n)[i]``), so the Dataset does not depend on how tasks are spread over
cores or machines, nor on the order in which they finish.

Store life cycle: ``DIR/NAME.zarr.partial`` holds the skeleton (every variable allocated, a
``task_done`` flag per task); each finished task writes its region and then its flag. ``--resume``
reopens the partial store (refusing one made with another config) and submits only the tasks
whose flag is unset. When all are done the finalized Dataset is written to ``DIR/NAME.zarr`` by an
atomic rename and the partial store is removed.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np
import xarray as xr
import zarr

from ..execution import SerialExecutor
from ..params import ParameterError, close_match
from ..store import _jsonable, open_zarr, provenance, write_zarr

#: Per-sample outcome codes stored in the data (CF flag convention).
STATUS_CODES = {"pending": -1, "converged": 0, "not_converged": 1, "periodic": 2, "irregular": 3,
                "diverged": 4, "failed": 5, "completed": 6}
STATUS_NAMES = {v: k for k, v in STATUS_CODES.items()}
STATUS_ATTRS = {"flag_values": list(STATUS_CODES.values()), "flag_meanings": " ".join(STATUS_CODES),
                "long_name": "run status"}


def status_code(name: str) -> int:
    return STATUS_CODES[name]


@dataclass(frozen=True)
class Var:
    """A stored variable: dims, dtype, attributes (units, long_name)."""

    dims: tuple[str, ...]
    dtype: Any = np.float64
    attrs: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Task:
    """One unit of work: its id, the region of the store it fills and what it needs."""

    id: int
    region: Mapping[str, tuple[int, int]]
    payload: Mapping[str, Any]


def _check_type(name: str, value: Any, default: Any) -> str | None:
    if default is None:
        return None
    if isinstance(default, bool):
        return None if isinstance(value, bool) else f"must be true or false, got {value!r}"
    if isinstance(default, int):
        return None if isinstance(value, int) and not isinstance(value, bool) else f"must be an integer, got {value!r}"
    if isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)
        return None if ok else f"must be a finite number, got {value!r}"
    if isinstance(default, str):
        return None if isinstance(value, str) else f"must be a string, got {value!r}"
    if isinstance(default, (list, tuple)):
        return None if isinstance(value, (list, tuple)) else f"must be a list, got {value!r}"
    if isinstance(default, dict):
        return None if isinstance(value, dict) else f"must be a table, got {value!r}"
    return None


class Study:
    """Base class. Subclasses set ``name``, ``title``, ``defaults``, ``quick`` and implement
    ``layout``, ``tasks``, ``compute`` and ``figures``; ``finalize`` is optional."""

    name: str = ""
    title: str = ""
    defaults: dict[str, Any] = {}
    quick: dict[str, Any] = {}

    # -- configuration ------------------------------------------------------------------------
    def config(self, overrides: Mapping[str, Any] | None = None, *, quick: bool = False) -> dict[str, Any]:
        """Defaults (the paper's caption values), then ``quick`` settings, then overrides;
        every unknown key or wrongly typed value reported at once."""
        cfg = json.loads(json.dumps(self.defaults))
        if quick:
            cfg.update(json.loads(json.dumps(self.quick)))
        problems = []
        for k, v in (overrides or {}).items():
            if k not in self.defaults:
                problems.append((k, f"unknown {self.name} setting" + close_match(k, self.defaults)))
                continue
            msg = _check_type(k, v, self.defaults[k])
            if msg:
                problems.append((k, msg))
            elif isinstance(self.defaults[k], float) and isinstance(v, int):
                cfg[k] = float(v)
            else:
                cfg[k] = v
        problems += self.check(cfg)
        if problems:
            raise ParameterError(problems)
        return cfg

    def check(self, cfg: dict[str, Any]) -> list[tuple[str, str]]:
        """Study-specific value checks (ranges, non-empty grids); return (field, message) pairs."""
        return []

    # -- the work -----------------------------------------------------------------------------
    def layout(self, cfg: dict[str, Any]) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        raise NotImplementedError

    def tasks(self, cfg: dict[str, Any]) -> list[Task]:
        raise NotImplementedError

    def compute(self, cfg: dict[str, Any], task: Task) -> dict[str, np.ndarray]:
        raise NotImplementedError

    def failed(self, cfg: dict[str, Any], task: Task, message: str) -> dict[str, np.ndarray]:
        """Region values for a task that raised: status ``failed``, everything else missing."""
        coords, variables = self.layout(cfg)
        out = {}
        for name, var in variables.items():
            shape = tuple((task.region[d][1] - task.region[d][0]) if d in task.region else len(coords[d])
                          for d in var.dims)
            if name.endswith("status"):
                out[name] = np.full(shape, STATUS_CODES["failed"], dtype=np.int8)
            elif np.issubdtype(np.dtype(var.dtype), np.floating):
                out[name] = np.full(shape, np.nan)
            elif np.dtype(var.dtype) == np.bool_:
                out[name] = np.zeros(shape, dtype=bool)
            else:
                out[name] = np.full(shape, -1, dtype=var.dtype)
        return out

    def finalize(self, ds: xr.Dataset, cfg: dict[str, Any]) -> xr.Dataset:
        return ds

    def figures(self, ds: xr.Dataset, out: Path) -> list[Path]:
        return []

    def caption(self, ds: xr.Dataset) -> str:
        return self.title


REGISTRY: dict[str, Study] = {}


def register(study_cls: type[Study]) -> type[Study]:
    REGISTRY[study_cls.name] = study_cls()
    return study_cls


def get_study(name: str) -> Study:
    from . import load_all
    load_all()
    if name not in REGISTRY:
        raise ParameterError([("study", f"unknown study {name!r}; known: {sorted(REGISTRY)}"
                               + close_match(str(name), REGISTRY))])
    return REGISTRY[name]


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
    ds.to_zarr(path, mode="w", consolidated=False, encoding=encoding)


@dataclass
class StudyRun:
    """What :func:`run_study` returns: the stored Dataset, where it is, its figures and timings."""

    name: str
    path: Path
    dataset: xr.Dataset
    figures: list[Path]
    wall_s: float
    compute_s: float
    tasks_run: int
    tasks_total: int


def run_study(name: str, overrides: Mapping[str, Any] | None = None, *, quick: bool = False,
              out: str | Path = "results", executor=None, resume: bool = False,
              progress: Callable[[int, int], None] | None = None, figures: bool = True,
              stop_after: int | None = None) -> StudyRun:
    """Run (or resume) a study and write ``out/NAME.zarr`` and its figures.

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
        return StudyRun(name, partial, xr.open_zarr(partial, consolidated=False).load(), [], wall, compute_s,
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
    figs = study.figures(stored, out) if figures else []
    return StudyRun(name, final, stored, figs, wall, compute_s, ran, len(tasks))


def sample_rng(seed: int, *key: int) -> np.random.Generator:
    """The generator of one sample: ``SeedSequence(seed, spawn_key=key)``, i.e. the same stream as
    ``SeedSequence(seed).spawn(...)`` gives that index, whatever process computes it."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=tuple(int(k) for k in key)))


def chunks(n: int, size: int) -> Iterable[tuple[int, int]]:
    for s in range(0, n, size):
        yield s, min(n, s + size)
