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

import asyncio
import contextlib
import functools
import hashlib
import inspect
import os
import shutil
import socket
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import filelock
import numpy as np
import xarray as xr
import zarr

from . import atomic
from .errors import NUMERICAL_ERRORS, StoreError
from .executors import EXECUTORS, Executor, ProcessExecutor, SerialExecutor, make_executor
from .provenance import git_revision, version
from .store import directory_store, open_group, open_zarr, provenance, recover, to_zarr_dir, write_zarr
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


#: What reading a damaged Zarr store raises (garbage chunk: blosc RuntimeError / ValueError, or
#: SystemError where the garbage header gives a negative size, 37 of 20 000 random 64-byte chunks;
#: bad JSON metadata: ValueError; a deleted array or group: KeyError / FileNotFoundError / zarr's
#: own not-found errors, which subclass these or TypeError).
_READ_ERRORS: tuple[type[BaseException], ...] = (RuntimeError, ValueError, OSError, KeyError, TypeError,
                                                  AttributeError, IndexError, SystemError)

#: Failures recorded by an older version when a pool worker died: an executor fault, not a
#: numerical outcome, so ``--resume`` recomputes those tasks.
_EXECUTOR_FAULTS = ("BrokenProcessPool", "CancelledError", "KilledWorker", "BrokenExecutor")


def _region_index(var: Var, region: Mapping[str, tuple[int, int]]) -> tuple[slice, ...]:
    return tuple(slice(*region[d]) if d in region else slice(None) for d in var.dims)


def _task_vars(task: Task, variables: Mapping[str, Var]) -> tuple[str, ...]:
    """The variables a task fills: its ``writes``, or every variable that spans its region."""
    return task.writes or tuple(n for n, v in variables.items() if set(task.region) <= set(v.dims))


def _digest(parts: list[tuple[str, np.ndarray]]) -> int:
    """A 63-bit checksum of a task's stored region (never 0: 0 means "no checksum"). Every NaN
    counts as one value: a region of NaN only is left to the fill value, whose bits may differ."""
    h = hashlib.blake2b(digest_size=8)
    for name, arr in parts:
        a = np.ascontiguousarray(arr)
        if a.dtype.kind in "fc":
            nan = np.isnan(a)
            if nan.any():
                a = np.where(nan, np.array(np.nan, dtype=a.dtype), a)
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(a.tobytes())
    return (int.from_bytes(h.digest(), "little") & (2**63 - 1)) or 1


def _stored_checksum(root: Any, task: Task, variables: Mapping[str, Var],
                     cache: Mapping[str, np.ndarray | None] | None = None) -> int | None:
    """The checksum of what the store holds in a task's region, or None if it cannot be read."""
    parts = []
    for name in _task_vars(task, variables):
        idx = _region_index(variables[name], task.region)
        full = cache.get(name) if cache is not None else None
        if full is not None:
            parts.append((name, full[idx]))
            continue
        try:
            parts.append((name, np.asarray(root[name][idx])))
        except _READ_ERRORS:
            return None
    return _digest(parts)


def _written_checksum(arrays: Any, task: Task, variables: Mapping[str, Var], values: Mapping[str, Any]) -> int | None:
    """:func:`_stored_checksum` of a task's region just written, from the values written (cast to
    each array's dtype and broadcast to the region, as zarr stores them); a variable of the region
    the values lack is read back. Reading every region back cost the main process a third of a
    second of CPU in a Monte Carlo on two cores, where the workers wait for it; the end of the run
    still reads every region against its checksum (:func:`_verify_tasks`), so a write that did not
    store what was written stops the run there."""
    parts = []
    for name in _task_vars(task, variables):
        idx = _region_index(variables[name], task.region)
        if name not in values:
            try:
                parts.append((name, np.asarray(arrays[name][idx])))
            except _READ_ERRORS:
                return None
            continue
        z = arrays[name]
        shape = tuple(len(range(*i.indices(n))) for i, n in zip(idx, z.shape, strict=True))
        parts.append((name, np.broadcast_to(np.asarray(values[name]).astype(z.dtype, copy=False), shape)))
    return _digest(parts)


class _Arrays:
    """The arrays of an open group, each opened once: every ``group[name]`` reads the array's
    metadata from the store again, and a task writes and reads back a dozen regions."""

    def __init__(self, root: Any):
        self._root = root
        self._open: dict[str, Any] = {}

    def __getitem__(self, name: str) -> Any:
        arr = self._open.get(name)
        if arr is None:
            arr = self._open[name] = self._root[name]
        return arr


class _TaskWriter:
    """What a finished task writes into the partial store (its regions, the group's attributes,
    then its checksum and flag), in one pass of an event loop of the runner's own thread.

    Why: each call of zarr's synchronous API is a round trip to zarr's event-loop thread, and a
    task made ten of them; the runner's CPU is taken from the workers on two cores. Here the
    regions are written concurrently, the store's files in this thread
    (:class:`duffing_lattice.store.DirectoryMapping`); compression still runs in the loop's
    thread pool. A Monte Carlo's 34 tasks, replayed: 7.8-11.6 ms of CPU a task against
    10.1-16.1 ms (alternating runs). A crash part-way leaves the task without its checksum (it
    is recomputed on ``--resume``) or with its checksum and regions but no flag (its regions
    read back to the checksum, so it is kept)."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()

    def write(self, arrays: _Arrays, root: Any, regions: list[tuple[str, Any, Any]], attrs: dict[str, Any],
              flags: list[tuple[str, Any, Any]]) -> None:
        async def run() -> None:
            # zarr's update_attributes_async replaces the attributes (and leaves root as it was
            # opened): the ones root was opened with, updated, each time
            await asyncio.gather(*(arrays[name].async_array.setitem(idx, value) for name, idx, value in regions),
                                 root.update_attributes_async({**root.attrs.asdict(), **attrs}))
            for name, idx, value in flags:             # in this order, after the regions
                await arrays[name].async_array.setitem(idx, value)
        self.loop.run_until_complete(run())

    def close(self) -> None:
        # after an interrupt or an error mid-write: the writes still in the air are cancelled
        left = asyncio.all_tasks(self.loop)
        if left:
            for task in left:
                task.cancel()
            self.loop.run_until_complete(asyncio.wait(left))
        self.loop.run_until_complete(self.loop.shutdown_default_executor())
        self.loop.close()


def _read_all(root: Any, names: set[str]) -> dict[str, np.ndarray | None]:
    out: dict[str, np.ndarray | None] = {}
    for name in names:
        try:
            out[name] = np.asarray(root[name][...])
        except _READ_ERRORS:
            out[name] = None        # a damaged chunk: read task by task, to find which
    return out


def _read_flags(root: Any, name: str, n: int, dtype: Any) -> np.ndarray:
    try:
        a = np.asarray(root[name][:], dtype=dtype)
        if a.shape == (n,):
            return a
    except _READ_ERRORS:
        pass
    return np.zeros(n, dtype=dtype)


def _as_stored(ds: xr.Dataset, names: set[str]) -> dict[str, np.ndarray | None]:
    """The arrays of a Dataset loaded from a store, where decoding left them as stored (the
    dtype on disk): what :func:`_read_all` would read, without reading it again. Others: None."""
    out: dict[str, np.ndarray | None] = {}
    for name in names:
        var = ds.variables.get(name)
        out[name] = var.values if var is not None and var.encoding.get("dtype") == var.dtype else None
    return out


def _verify_tasks(root: Any, tasks: list[Task], variables: Mapping[str, Var],
                  loaded: xr.Dataset | None = None) -> tuple[np.ndarray, list[int]]:
    """Which tasks the store really holds: flag set, checksum recorded, and the region reads back
    to that checksum. Returns the done mask and the ids of tasks flagged done that failed the check.

    ``loaded``: the store, just loaded whole (with ``task_done`` and ``task_checksum``); its
    arrays are checked instead of reading them again (a Monte Carlo's end read them twice,
    0.12-0.15 s each time)."""
    n = len(tasks)
    if loaded is not None and {"task_done", "task_checksum"} <= set(loaded.variables):
        flags = np.asarray(loaded["task_done"].values, dtype=bool)
        sums = np.asarray(loaded["task_checksum"].values, dtype=np.int64)
    else:
        flags = _read_flags(root, "task_done", n, bool)
        sums = _read_flags(root, "task_checksum", n, np.int64)
    names = {v for t in tasks if sums[t.id] for v in _task_vars(t, variables)}
    cache = _read_all(root, names) if loaded is None else _as_stored(loaded, names)
    done = np.zeros(n, dtype=bool)
    bad = []
    for t in tasks:
        if not sums[t.id]:
            if flags[t.id]:
                bad.append(t.id)
            continue
        if _stored_checksum(root, t, variables, cache) == int(sums[t.id]):
            done[t.id] = True
        else:
            bad.append(t.id)
    return done, bad


def _skeleton(study: Study[Any], cfg: StudyConfig, tasks: list[Task], path: Path) -> None:
    coords, variables = study.layout(cfg)
    # Chunks follow the task regions (the first task that splits a dim) so tasks write whole chunks.
    split: dict[str, int] = {}
    for t in sorted(tasks, key=lambda t: t.id):
        for d, (a, b) in t.region.items():
            split.setdefault(d, b - a)
    data = {}
    encoding: dict[str, dict[str, Any]] = {}
    for name, var in variables.items():
        shape = tuple(len(coords[d]) for d in var.dims)
        dt = np.dtype(var.dtype)
        fill = np.nan if np.issubdtype(dt, np.floating) else (False if dt == np.bool_ else -1)
        data[name] = xr.DataArray(np.full(shape, fill, dtype=dt), dims=var.dims, attrs=dict(var.attrs))
        encoding[name] = {"chunks": tuple(split.get(d, len(coords[d])) for d in var.dims)}
    data["task_done"] = xr.DataArray(np.zeros(len(tasks), dtype=bool), dims=("task",),
                                     attrs={"long_name": "task finished and written"})
    data["task_checksum"] = xr.DataArray(np.zeros(len(tasks), dtype=np.int64), dims=("task",),
                                         attrs={"long_name": "checksum of the task's stored region (0: none)"})
    ds = xr.Dataset(data, coords=dict(coords))
    ds.attrs.update({"study": study.name, "config_hash": config_hash(cfg), "config": cfg.to_json(),
                     "compute_s": 0.0, **_code_version()})
    if path.exists():
        shutil.rmtree(path)
    written = False
    try:
        to_zarr_dir(ds, path, encoding=encoding)
        written = True
    finally:
        if not written:                 # a full disk or Ctrl-C: no half-made skeleton stays
            shutil.rmtree(path, ignore_errors=True)


def _code_version() -> dict[str, str]:
    return {"package_version": version(), "git_revision": git_revision()}


def _check_code_version(attrs: Mapping[str, Any], where: Path, force: bool) -> None:
    now = _code_version()
    then = {k: attrs.get(k) for k in now}
    if then != now and not force:
        raise StoreError(f"--resume: {where} was made by another code version ({then['package_version']}, "
                         f"git {then['git_revision']}; this is {now['package_version']}, git "
                         f"{now['git_revision']}); rerun without --resume, or pass --force-resume to mix them")


class _StoreLock:
    """An exclusive lock on ``DIR/NAME.zarr`` for one run (``DIR/.NAME.zarr.lock``, filelock),
    with the holder's pid, host and start time beside it so that a second run can name it."""

    def __init__(self, out: Path, name: str):
        self.lock = filelock.FileLock(str(out / f".{name}.zarr.lock"))
        self.info = out / f".{name}.zarr.lock.info"
        self.target = out / f"{name}.zarr"

    def __enter__(self) -> "_StoreLock":
        try:
            self.lock.acquire(timeout=0)
        except filelock.Timeout:
            try:
                holder = self.info.read_text(encoding="utf-8").strip() or "unknown"
            except OSError:
                holder = "unknown"
            raise StoreError(f"{self.target} is being written by another run ({holder}); wait for it to "
                             "finish or use another --out") from None
        atomic.write_text(self.info, f"pid {os.getpid()} on {socket.gethostname()}, since "
                                     f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        return self

    def __exit__(self, *exc: Any) -> None:
        with contextlib.suppress(OSError):
            self.info.unlink()
        self.lock.release()


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` returns: where the stored Dataset is, the Dataset, and timings.

    ``dataset`` is read from the store at its first use (the CLI reads the store itself: opening
    it here as well took 0.23-0.29 s after a Monte Carlo). ``notes`` says what the runner found
    and did (tasks recomputed after a damaged store, a finished study reused).
    """

    name: str
    path: Path
    wall_s: float
    compute_s: float
    tasks_run: int
    tasks_total: int
    notes: tuple[str, ...] = ()

    @functools.cached_property
    def dataset(self) -> xr.Dataset:
        """The stored Dataset (:func:`duffing_lattice.store.open_zarr` of ``path``), loaded once."""
        return open_zarr(self.path)


def _open_partial(partial: Path) -> Any:
    try:
        root = open_group(partial)
        dict(root.attrs)
    except _READ_ERRORS as exc:
        raise StoreError(f"--resume: {partial} is damaged ({type(exc).__name__}: {str(exc)[:200]}); "
                         "rerun without --resume to start over") from None
    return root


def _finished(final: Path, h: str, force: bool) -> bool:
    """Whether ``final`` is this very study (config and code version), so ``--resume`` reuses it."""
    try:
        attrs = dict(zarr.open_group(str(final), mode="r").attrs)
    except _READ_ERRORS:
        return False
    if attrs.get("config_hash") != h:
        raise StoreError(f"--resume: {final} was made with another configuration; rerun without --resume "
                         "to start over")
    _check_code_version(attrs, final, force)
    return True


def run_study(name: str, overrides: Mapping[str, Any] | None = None, *, quick: bool = False,
              out: str | Path = "results", executor: Executor | None = None, resume: bool = False,
              progress: Callable[[int, int], None] | None = None, force_resume: bool = False,
              notify: Callable[[str], None] | None = None) -> StudyRun:
    """Run (or resume) a study and write ``out/NAME.zarr``.

    Store life cycle: ``out/NAME.zarr.partial`` holds the skeleton (every variable allocated, a
    ``task_done`` flag and a ``task_checksum`` per task), written once the executor has handed out
    the first tasks (its ``started`` hook; an executor without one gets it before its ``run``), so
    that the workers compute while it is written; each finished task writes its region,
    then its checksum (of the values written) and its flag. One run at a time: the run holds
    ``out/.NAME.zarr.lock`` and a second one is refused (:class:`StoreError`, naming the first).

    ``resume`` reopens the partial store, refusing one made with another config or another code
    version (package version and git revision; ``force_resume`` accepts the latter), verifies
    every stored task against its checksum, recomputes exactly those that fail (a deleted or
    garbage chunk; listed in ``notes``) and those never done. On a finished study (``out/NAME.zarr``
    of this config and code), ``resume`` reuses it and runs nothing. The final Dataset is written
    only when every task's flag is set and its region verifies; then the partial store is removed.
    The config is validated before anything is written.

    Parameters
    ----------
    executor : where the tasks run (default: serially here). An executor given here is the
        caller's: it is not closed.
    progress : callable ``progress(done, total)``, before the first task and after each one.
        An exception it raises stops the run as an interrupt does (the partial store is kept).
    notify : callable given each note as it is made (the CLI prints them).
    """
    study = get_study(name)
    cfg = study.config(overrides, quick=quick)
    tasks = study.tasks(cfg)
    _, variables = study.layout(cfg)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []

    def note(msg: str) -> None:
        notes.append(msg)
        if notify is not None:
            notify(msg)

    with _StoreLock(out, name):
        final = out / f"{name}.zarr"
        partial = out / f"{name}.zarr.partial"
        recover(final)
        h = config_hash(cfg)
        if resume and not partial.exists() and final.exists() and _finished(final, h, force_resume):
            note(f"{name}: already complete in {final}; reusing it (rerun without --resume to recompute)")
            stored_s = zarr.open_group(str(final), mode="r").attrs.get("compute_s", 0.0)
            return StudyRun(name, final, 0.0, float(stored_s) if isinstance(stored_s, (int, float)) else 0.0, 0,
                            len(tasks), tuple(notes))
        fresh = not (resume and partial.exists())
        root: Any = None
        arrays: Any = None
        made = False
        if not fresh:
            root = _open_partial(partial)
            if root.attrs.get("config_hash") != h:
                raise StoreError(f"--resume: {partial} was made with another configuration; "
                                 "rerun without --resume to start over")
            _check_code_version(root.attrs, partial, force_resume)
            for arr_name in ("task_done", "task_checksum", *variables):
                try:
                    root[arr_name]
                except _READ_ERRORS as exc:
                    raise StoreError(f"--resume: {partial}: the array {arr_name!r} is missing or damaged "
                                     f"({type(exc).__name__}; or written by an older version); rerun without "
                                     "--resume to start over") from None
            done, bad = _verify_tasks(root, tasks, variables)
            failures: dict[str, str] = dict(root.attrs.get("failures", {}))
            tracebacks: dict[str, str] = dict(root.attrs.get("tracebacks", {}))
            faulted = [int(k) for k, msg in failures.items() if k.isdigit() and msg.startswith(_EXECUTOR_FAULTS)]
            for tid in faulted:
                done[tid] = False
            redo = sorted(set(bad) | set(faulted))
            if redo:
                shown = ", ".join(map(str, redo[:20])) + (" ..." if len(redo) > 20 else "")
                note(f"--resume: {len(redo)} stored task(s) failed verification or were lost to an executor "
                     f"fault and will be recomputed: {shown}")
            redo_set = {str(t) for t in range(len(tasks)) if not done[t]}
            failures = {k: v for k, v in failures.items() if k.split(":")[0] not in redo_set}
            tracebacks = {k: v for k, v in tracebacks.items() if k.split(":")[0] not in redo_set}
            root["task_done"][:] = done
            root.attrs.update({"failures": failures, "tracebacks": tracebacks})
            arrays = _Arrays(root)
        else:
            done = np.zeros(len(tasks), dtype=bool)
            failures, tracebacks = {}, {}

        def make_store() -> None:
            # A fresh run's skeleton, made once the executor has handed out its first tasks: the
            # workers compute while this thread writes it (its first xarray call imports dask.array,
            # ~0.3 s), and no result is written before it exists.
            nonlocal root, arrays, made
            _skeleton(study, cfg, tasks, partial)
            root = open_group(partial)
            arrays = _Arrays(root)
            made = True

        todo = [t for t in study.schedule(cfg, tasks) if not done[t.id]]
        compute_s = 0.0 if fresh else float(root.attrs.get("compute_s", 0.0))
        start = time.perf_counter()
        n_done = int(done.sum())
        if progress:
            progress(n_done, len(tasks))
        own = executor is None
        ex: Executor = SerialExecutor() if executor is None else executor
        ran = 0
        jobs = [(name, cfg, t) for t in todo]
        if not fresh:
            gen = ex.run(run_task, jobs)
        elif "started" in inspect.signature(ex.run).parameters:
            gen = ex.run(run_task, jobs, started=make_store)
        else:                                   # an executor of the caller's without the hook
            make_store()
            gen = ex.run(run_task, jobs)
        prepared = False
        writer = _TaskWriter()
        try:
            for job, outcome in gen:
                task = job[2]
                compute_s += outcome.wall_s
                if outcome.result is None:
                    values: Mapping[str, np.ndarray] = study.failed(cfg, task)
                    failures[str(task.id)] = (outcome.error or "")[:500]
                    tracebacks[str(task.id)] = (outcome.traceback or "")[-4000:]
                else:
                    values = outcome.result.values
                    failures.update({f"{task.id}:{where}": msg[:500]
                                     for where, msg in outcome.result.failures.items()})
                # The checksum of the region as written, then the flag: a task is done only once
                # both are written, and the end of the run (or a resume) reads the region against it.
                digest = _written_checksum(arrays, task, variables, values)
                if digest is None:
                    raise StoreError(f"{partial}: task {task.id} cannot be read back after writing it")
                writer.write(arrays, root, [(v, _region_index(variables[v], task.region), a) for v, a in values.items()],
                             {"failures": failures, "tracebacks": tracebacks, "compute_s": compute_s},
                             [("task_checksum", task.id, digest), ("task_done", task.id, True)])
                ran += 1
                n_done += 1
                if progress:
                    progress(n_done, len(tasks))
                if not prepared:
                    # What finalize needs, loaded while the workers compute the tasks in flight, in
                    # this thread and only now: a thread that held a lock (numba's compiler lock)
                    # while the pool forked its workers left that lock held in them for ever.
                    prepared = True
                    study.prepare_finalize(cfg)
        finally:
            writer.close()
            close = getattr(gen, "close", None)  # a generator: stop the executor's submissions
            if close is not None:
                close()
            if own:
                ex.close()
        if fresh and not made:                  # an executor that never called the hook
            make_store()
        wall = time.perf_counter() - start
        # Finalize only what is really there: every flag set and every region as it was written,
        # checked on the Dataset that finalize gets. A store that cannot be loaded is checked
        # array by array, to name the tasks that are damaged.
        try:
            ds = xr.open_zarr(directory_store(partial, read_only=True), consolidated=False, chunks=None,
                              zarr_format=2).load()   # no dask: never a default Client
            read_error = None
        except _READ_ERRORS as exc:
            ds, read_error = None, exc
        done, bad = _verify_tasks(root, tasks, variables, loaded=ds)
        if not done.all():
            missing = sorted(set(np.flatnonzero(~done).tolist()) | set(bad))
            raise StoreError(f"{partial}: {len(missing)} task(s) are not stored intact ({missing[:20]}); "
                             "nothing was finalized; rerun with --resume to recompute them")
        if ds is None:
            raise StoreError(f"{partial} cannot be read ({type(read_error).__name__}: {str(read_error)[:200]}); "
                             "rerun with --resume to recompute damaged tasks")
        ds = ds.drop_vars(["task_done", "task_checksum"])
        if not prepared:                        # no task ran in this call (a resumed, finished run)
            study.prepare_finalize(cfg)
        stored = ds
        ds = study.finalize(ds, cfg)
        # the results finalize left as they were stored: their chunks are copied, not encoded again
        unchanged = [n for n in variables if n in ds.data_vars and n in stored.data_vars
                     and ds[n].variable.identical(stored[n].variable) and ds[n].encoding == stored[n].encoding]
        ds.attrs = {}
        ds.attrs.update(provenance(cfg.dump(), study=name, title=study.title, quick=int(quick), tasks=len(tasks),
                                   compute_s=compute_s, failures=failures, tracebacks=tracebacks,
                                   config_hash=h))
        write_zarr(ds, final, copy_arrays=(partial, unchanged))
        shutil.rmtree(partial, ignore_errors=True)
        return StudyRun(name, final, wall, compute_s, ran, len(tasks), tuple(notes))
