"""What every study shares: a validated config, the layout of its Dataset, a task list, and the
compute of one task. Running, storing and resuming are in ``execution.py``; figures in ``plots.py``.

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

import json
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import numpy as np
import xarray as xr

from ..params import ParameterError, close_match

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
    ``layout``, ``tasks`` and ``compute``; ``finalize`` (derived variables from the stored raw
    results) is optional."""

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

    def caption(self, ds: xr.Dataset) -> str:
        """Title, the lattice parameters (paper units) and the study settings, from the stored config."""
        from ..cases import CASE_DEFAULTS
        cfg = json.loads(ds.attrs.get("config", "{}"))
        case = {**CASE_DEFAULTS, **cfg.get("case", {})}
        site = case["disorder_site"] if case["disorder_site"] is not None else f"{case['N'] // 2} (centre)"
        lattice = (f"zeta = {case['zeta']:g}, f0 = {case['f0']:g} Hz, beta = {case['beta']:g} N/(kg m^3), "
                   f"eps = {case['eps']:g}, F = {case['F']} m/s^2, N = {case['N']}, alpha = {case['alpha']}, "
                   f"C_l(1) = {100 * case['C_l1']:g} % omega0^2 ({case['coupling_law']}), "
                   f"C_nl(1) = {case['C_nl1']:g} beta, disorder {case['disorder']:g} omega0^2 at site {site}, "
                   f"{case['boundary']} ends")
        settings = ", ".join(f"{k} = {v}" for k, v in cfg.items() if k != "case")
        return (f"{self.title}. Lattice: {lattice}. Study settings: {settings}. Integration: DOP853, "
                "rtol 1e-6, atol 1e-8 unless a setting says otherwise.")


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


def sample_rng(seed: int, *key: int) -> np.random.Generator:
    """The generator of one sample: ``SeedSequence(seed, spawn_key=key)``, i.e. the same stream as
    ``SeedSequence(seed).spawn(...)`` gives that index, whatever process computes it."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=tuple(int(k) for k in key)))


def chunks(n: int, size: int) -> Iterable[tuple[int, int]]:
    for s in range(0, n, size):
        yield s, min(n, s + size)
