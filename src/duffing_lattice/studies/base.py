"""What every study shares: a typed config, the layout of its Dataset, a task list, and the
compute of one task. Running, storing and resuming are in ``execution.py``; figures in ``plots.py``.

A study is a pure function of its configuration: its tasks are fixed by the config, every random
draw comes from ``SeedSequence(seed, spawn_key=(...sample index...))`` (identical to
``SeedSequence(seed).spawn(n)[i]``), so the Dataset does not depend on how tasks are spread over
cores or machines, nor on the order in which they finish.

Errors: a task or a sample that fails for a numerical reason (:data:`NUMERICAL_ERRORS`) is
recorded with status ``failed`` and its exception type and message (the Dataset's ``failures``
attribute); any other exception is a bug and stops the run with its traceback.

Store life cycle: ``DIR/NAME.zarr.partial`` holds the skeleton (every variable allocated, a
``task_done`` flag per task); each finished task writes its region and then its flag. ``--resume``
reopens the partial store (refusing one made with another config) and submits only the tasks
whose flag is unset. When all are done the finalized Dataset is written to ``DIR/NAME.zarr`` by a
rename and the partial store is removed.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Generic, TypeVar

import numpy as np
import xarray as xr

from ..errors import ParameterError
from ..params import close_match
from ..status import Status
from .fields import StudyConfig


#: Stored status variables: ``Status`` codes with the CF flag attributes.
STATUS_VAR_ATTRS: Mapping[str, Any] = Status.cf_attrs()


def describe(exc: BaseException) -> str:
    """``"Type: message"`` of an exception, as the ``failures`` attribute records it."""
    return f"{type(exc).__name__}: {exc}"


@dataclass(frozen=True)
class Var:
    """A stored variable: dims, dtype, attributes (units, long_name)."""

    dims: tuple[str, ...]
    dtype: Any = np.float64
    attrs: Mapping[str, Any] = field(default_factory=dict)


def status_var(dims: tuple[str, ...]) -> Var:
    """A per-sample status variable (int8 ``Status`` codes, CF flags)."""
    return Var(dims, np.int8, STATUS_VAR_ATTRS)


@dataclass(frozen=True)
class Task:
    """One unit of work: its id, the region of the store it fills and what it needs.

    ``writes`` names the variables it fills where a study has tasks of several kinds (so that a
    failed task marks only its own variables); empty means every variable that spans the region.
    """

    id: int
    region: Mapping[str, tuple[int, int]]
    payload: Mapping[str, Any]
    writes: tuple[str, ...] = ()


@dataclass(frozen=True)
class TaskResult:
    """What one task gives back: region values, and the samples that failed (where -> reason)."""

    values: Mapping[str, np.ndarray]
    failures: Mapping[str, str] = field(default_factory=dict)


C = TypeVar("C", bound=StudyConfig)


class Study(Generic[C]):
    """Base class. Subclasses set ``name``, ``title``, ``Config`` (a :class:`StudyConfig`) and
    implement ``layout``, ``tasks`` and ``compute``; ``finalize`` (derived variables from the
    stored raw results, no solving) is optional."""

    name: ClassVar[str] = ""
    title: ClassVar[str] = ""
    Config: type[C]

    # -- configuration ------------------------------------------------------------------------
    def config(self, overrides: Mapping[str, Any] | None = None, *, quick: bool = False) -> C:
        """The paper's caption values, then the ``quick`` settings if asked, then overrides;
        every unknown key and invalid value reported at once (:class:`ParameterError`)."""
        return self.Config.build(overrides, quick=quick, study=self.name)

    def stored_config(self, ds: xr.Dataset) -> C:
        """The config a stored Dataset was made with."""
        return self.Config.build(json.loads(ds.attrs["config"]), study=self.name)

    # -- the work -----------------------------------------------------------------------------
    def layout(self, cfg: C) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        raise NotImplementedError

    def tasks(self, cfg: C) -> list[Task]:
        raise NotImplementedError

    def compute(self, cfg: C, task: Task) -> TaskResult:
        raise NotImplementedError

    def schedule(self, cfg: C, tasks: list[Task]) -> list[Task]:
        """The order in which the runner hands ``tasks`` out: the longest expected first, so that
        no worker is left alone with a long task at the end. The ids (and the store) do not
        depend on it, nor do the results. Default: as :meth:`tasks` lists them."""
        return tasks

    def failed(self, cfg: C, task: Task) -> dict[str, np.ndarray]:
        """Region values for a task that failed: status ``failed``, everything else missing."""
        coords, variables = self.layout(cfg)
        names = task.writes or tuple(n for n, v in variables.items() if set(task.region) <= set(v.dims))
        out = {}
        for name in names:
            var = variables[name]
            shape = tuple((task.region[d][1] - task.region[d][0]) if d in task.region else len(coords[d])
                          for d in var.dims)
            if name.endswith("status"):
                out[name] = np.full(shape, int(Status.FAILED), dtype=np.int8)
            elif np.issubdtype(np.dtype(var.dtype), np.floating):
                out[name] = np.full(shape, np.nan)
            elif np.dtype(var.dtype) == np.bool_:
                out[name] = np.zeros(shape, dtype=bool)
            else:
                out[name] = np.full(shape, -1, dtype=var.dtype)
        return out

    def finalize(self, ds: xr.Dataset, cfg: C) -> xr.Dataset:
        return ds

    def prepare_finalize(self, cfg: C) -> None:
        """Load ahead what :meth:`finalize` needs (compiled code, modules): the runner calls it once
        the first task's result is stored, while the workers compute the tasks still in flight (in
        its main thread, after the workers have started). Default: nothing."""

    def caption(self, ds: xr.Dataset) -> str:
        """Title, the lattice parameters (paper units) and the study settings, from the stored config."""
        from ..cases import CASE_DEFAULTS
        cfg = json.loads(ds.attrs.get("config", "{}"))
        case = {**CASE_DEFAULTS, **cfg.get("case", {})}
        # A study's own setting of a case key is what it ran (disorder-toggle's disorder, the
        # bifurcation study's N, the saturation map's grid of N): the case's value would mislead.
        case.update({k: v for k, v in cfg.items() if k in CASE_DEFAULTS and k != "case" and v is not None})

        def g(v: Any, scale: float = 1.0) -> str:
            if v is None:
                return "-"
            if isinstance(v, (list, tuple)):
                return "[" + ", ".join(f"{scale * float(x):g}" for x in v) + "]"
            return f"{scale * float(v):g}"

        N = case["N"]
        site = (case["disorder_site"] if case["disorder_site"] is not None
                else f"{N // 2} (centre)" if isinstance(N, int) else "N // 2 (centre)")
        # omega0 given instead of f0 (the case's alternative): f0 would show the default's 100 Hz
        freq = f"f0 = {g(case['f0'])} Hz" if case.get("omega0") is None else f"omega0 = {g(case['omega0'])} rad/s"
        lattice = (f"zeta = {g(case['zeta'])}, {freq}, beta = {g(case['beta'])} N/(kg m^3), "
                   f"eps = {g(case['eps'])}, F = {case['F']} m/s^2, N = {N}, alpha = {case['alpha']}, "
                   f"C_l(1) = {g(case['C_l1'], 100)} % omega0^2 ({case['coupling_law']}), "
                   f"C_nl(1) = {g(case['C_nl1'])} beta, disorder {g(case['disorder'])} omega0^2 at site {site}, "
                   f"{case['boundary']} ends")
        settings = ", ".join(f"{k} = {v}" for k, v in cfg.items() if k != "case")
        return (f"{self.title}. Lattice: {lattice}. Study settings: {settings}. Integration: DOP853, "
                "rtol 1e-6, atol 1e-8 unless a setting says otherwise.")


REGISTRY: dict[str, Study[Any]] = {}

S = TypeVar("S", bound="type[Study[Any]]")


def register(study_cls: S) -> S:
    """Class decorator: add one instance of a study to :data:`REGISTRY`."""
    REGISTRY[study_cls.name] = study_cls()
    return study_cls


def get_study(name: str) -> Study[Any]:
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
