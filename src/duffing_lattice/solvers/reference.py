"""The reference path: scipy's ``OdeSolver`` classes stepped one step at a time.

Stepping by hand (rather than ``solve_ivp``) lets observers consume each step's dense output as
it is produced, so that a 500-period run keeps O(N) numbers instead of 500 x 1000 x 2N, and lets
a stop condition (the steady-state criterion) end the run between steps, as an event would.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Protocol, Sequence

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK45, Radau

from ..errors import ParameterError
from ..params import close_match, is_number
from ..status import Status, labels

#: Accepted steps after which a run is ``failed`` (both backends): 10x a lattice run of the paper's
#: protocol (500 periods: ~9.4e3 steps; amplitude runs ~1e2-1e3), so that a runaway (stiff) run ends.
DEFAULT_MAX_STEPS = 100_000

#: The lower-order and implicit methods take up to ~10x as many steps as DOP853 on the same run
#: (LSODA: ~1.1e5 accepted steps for the paper's softening lattice at F = 700), so the default cap
#: is scaled by this factor for them; an explicit ``max_steps`` is used as given.
METHOD_STEP_FACTOR: dict[str, int] = {"DOP853": 1, "RK45": 10, "LSODA": 10, "Radau": 10, "BDF": 10}


def default_max_steps(method: str) -> int:
    """The default step cap of ``method`` (:data:`DEFAULT_MAX_STEPS` x :data:`METHOD_STEP_FACTOR`)."""
    return DEFAULT_MAX_STEPS * METHOD_STEP_FACTOR.get(method, 10)

METHODS: dict[str, type[Any]] = {"DOP853": DOP853, "RK45": RK45, "LSODA": LSODA, "Radau": Radau, "BDF": BDF}

#: The labels of :class:`~duffing_lattice.status.Status` (the one vocabulary; kept for callers).
STATUSES = labels()

Dense = Callable[[np.ndarray], np.ndarray]


class Observer(Protocol):
    def wants(self, t_old: float, t_new: float) -> bool: ...

    def update(self, t_old: float, t_new: float, sol: Dense) -> None: ...


@dataclass(frozen=True)
class Outcome:
    """What a stepping loop ended with (internal; the public results wrap it).

    ``status``: CONVERGED (``stop`` returned True), COMPLETED (``t_end`` reached), DIVERGED
    (non-finite state or max|y| > bound) or FAILED (the method's step failed, or ``max_steps``).
    """

    status: Status
    message: str
    t: float
    y: np.ndarray
    f: np.ndarray | None
    nfev: int
    n_steps: int
    wall_s: float


def method_problems(method: Any) -> list[tuple[str, str]]:
    """What is wrong with ``method`` as ``(field, message)`` pairs (none: empty)."""
    if isinstance(method, str) and method in METHODS:
        return []
    return [("method", f"unknown method {method!r}; use one of {tuple(METHODS)}" + close_match(str(method), METHODS))]


def tolerance_problems(rtol: Any, atol: Any) -> list[tuple[str, str]]:
    """What is wrong with ``rtol`` and ``atol`` as ``(field, message)`` pairs (none: empty)."""
    return [(name, f"must be a finite number > 0, got {v!r}") for name, v in (("rtol", rtol), ("atol", atol))
            if not is_number(v) or not np.isfinite(v) or v <= 0]


def check_method(method: str, rtol: float, atol: float) -> type[Any]:
    """The scipy solver class of ``method``, after checking it and the tolerances (every bad one
    named in one ParameterError)."""
    problems = method_problems(method) + tolerance_problems(rtol, atol)
    if problems:
        raise ParameterError(problems)
    return METHODS[method]


def integrate(fun: Callable[[float, np.ndarray], np.ndarray], t0: float, y0: np.ndarray, t_end: float, *,
              method: str = "DOP853", rtol: float = 1e-6, atol: float = 1e-8,
              observers: Sequence[Observer] = (), stop: Callable[[float, np.ndarray, np.ndarray | None], bool] | None = None,
              bound: float = np.inf, max_steps: int | None = DEFAULT_MAX_STEPS,
              max_wall_s: float | None = None) -> Outcome:
    """Step ``fun`` from ``t0`` to ``t_end``, feeding observers and testing ``stop`` after each step.

    Parameters
    ----------
    fun : callable ``fun(t, y) -> dy/dt``, y shape (n,)
    y0 : ndarray, shape (n,)
    observers : objects with ``update(t_old, t_new, sol)``; ``sol(t)`` is the step's dense output.
    stop : callable ``stop(t, y, f) -> bool``; ``f`` is dy/dt at (t, y) when the method keeps it.
    bound : a state with ``max|y| > bound`` ends the run as diverged (the initial state too, at once).
    max_steps : accepted steps after which the run is ``failed`` (default :data:`DEFAULT_MAX_STEPS`,
        None: no cap).
    max_wall_s : wall-time budget in seconds (None: none); the run is ``failed`` when it is spent.
    """
    cls = check_method(method, rtol, atol)
    start = time.perf_counter()
    y0 = np.asarray(y0, dtype=float)
    if not np.all(np.isfinite(y0)) or np.max(np.abs(y0), initial=0.0) > bound:
        return Outcome(status=Status.DIVERGED, message=f"the initial state is beyond the bound {bound:g} (max|y0| = "
                       f"{np.max(np.abs(y0)):.3g})", t=float(t0), y=np.array(y0), f=None, nfev=0, n_steps=0,
                       wall_s=time.perf_counter() - start)
    deadline = np.inf if max_wall_s is None else start + float(max_wall_s)
    with np.errstate(over="ignore", invalid="ignore"):      # a runaway state ends as diverged below
        solver = cls(fun, t0, y0, t_end, rtol=rtol, atol=atol)
    steps = 0
    status, message = Status.COMPLETED, "reached the end time"
    while solver.status == "running":
        t_old = solver.t
        msg = solver.step()
        if solver.status == "failed":
            status, message = Status.FAILED, f"{method}: {msg}"
            break
        steps += 1
        y = solver.y
        if not np.all(np.isfinite(y)):
            status, message = Status.DIVERGED, f"non-finite state at t = {solver.t:.6g}"
            break
        if np.max(np.abs(y)) > bound:
            status, message = Status.DIVERGED, f"max|y| = {np.max(np.abs(y)):.3g} exceeded the bound {bound:g} at t = {solver.t:.6g}"
            break
        # Dense output costs extra stages (3 evaluations for DOP853): only for steps an observer needs.
        needy = [ob for ob in observers if ob.wants(t_old, solver.t)]
        if needy:
            sol = solver.dense_output()
            for ob in needy:
                ob.update(t_old, solver.t, sol)
        if stop is not None and stop(solver.t, y, getattr(solver, "f", None)):
            status, message = Status.CONVERGED, f"steady-state criterion met at t = {solver.t:.6g}"
            break
        if max_steps is not None and steps >= max_steps:
            status, message = Status.FAILED, f"max_steps = {max_steps} reached at t = {solver.t:.6g}; increase max_steps"
            break
        if time.perf_counter() > deadline:
            status, message = Status.FAILED, f"wall-time budget max_wall_s = {max_wall_s:g} s spent at t = {solver.t:.6g}"
            break
    return Outcome(status=status, message=message, t=float(solver.t), y=np.array(solver.y),
                   f=getattr(solver, "f", None), nfev=int(solver.nfev), n_steps=steps,
                   wall_s=time.perf_counter() - start)


class UniformSampler:
    """Evaluates the dense output on a uniform grid t_j = t_start + j dt, j = 0..M-1.

    Subclasses consume the samples in blocks (``consume(t, Y)``, Y shape (n, m)), so memory stays
    independent of M.
    """

    def __init__(self, t_start: float, dt: float, M: int):
        self.t_start, self.dt, self.M = float(t_start), float(dt), int(M)
        self.j = 0

    def _times(self, t_old: float, t_new: float) -> np.ndarray:
        # Samples in (t_old, t_new]; j = 0 at t_start == t0 is taken by `initial`.
        j_end = min(self.M, int(np.floor((t_new - self.t_start) / self.dt + 1e-9)) + 1)
        if j_end <= self.j:
            return np.empty(0)
        ts = self.t_start + self.dt * np.arange(self.j, j_end)
        self.j = j_end
        return ts

    def initial(self, t0: float, y0: np.ndarray) -> None:
        if self.M > 0 and abs(self.t_start - t0) <= 1e-12 * max(1.0, abs(t0)):
            self.consume(np.array([t0]), y0[:, None])
            self.j = 1

    def wants(self, t_old: float, t_new: float) -> bool:
        """Whether a sample falls in (t_old, t_new]."""
        return self.j < self.M and self.t_start + self.j * self.dt <= t_new + 1e-9 * self.dt

    def update(self, t_old: float, t_new: float, sol: Dense) -> None:
        ts = self._times(t_old, t_new)
        if ts.size:
            self.consume(ts, np.atleast_2d(sol(ts)).reshape(-1, ts.size))

    def consume(self, t: np.ndarray, Y: np.ndarray) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


class WindowStats(UniformSampler):
    """Per-site running max |u_n| and harmonic projections over the retained window.

    ``harmonic[h][n] = (2/M) sum_j u_n(t_j) exp(-i h Theta t_j)``: over whole forcing periods this
    is the complex amplitude of u_n at h Theta, u_n ~ Re(c_h e^{i h Theta t}).
    """

    def __init__(self, N: int, t_start: float, dt: float, M: int, Theta: float,
                 harmonics: Sequence[int] = (1, 3), t_ref: float | None = None):
        super().__init__(t_start, dt, M)
        self.N, self.Theta, self.h = N, Theta, tuple(harmonics)
        self.max_abs = np.zeros(N)
        self.sums = {h: np.zeros(N, dtype=complex) for h in self.h}
        self.t_ref = t_ref
        self.y_ref: np.ndarray | None = None

    def consume(self, t: np.ndarray, Y: np.ndarray) -> None:
        u = Y[: self.N]
        self.max_abs = np.maximum(self.max_abs, np.max(np.abs(u), axis=1))
        for h in self.h:
            self.sums[h] += u @ np.exp(-1j * h * self.Theta * t)

    def wants(self, t_old: float, t_new: float) -> bool:
        ref = self.t_ref is not None and self.y_ref is None and t_old < self.t_ref <= t_new
        return ref or super().wants(t_old, t_new)

    def update(self, t_old: float, t_new: float, sol: Dense) -> None:
        super().update(t_old, t_new, sol)
        if self.t_ref is not None and self.y_ref is None and t_old < self.t_ref <= t_new:
            self.y_ref = np.asarray(sol(np.asarray(self.t_ref)), dtype=float)

    def harmonic(self, h: int) -> np.ndarray:
        return 2.0 * self.sums[h] / max(self.j, 1)


class Recorder(UniformSampler):
    """Stores the whole state on a uniform grid (time histories, space-time maps)."""

    def __init__(self, n: int, t_start: float, dt: float, M: int):
        super().__init__(t_start, dt, M)
        self.t = np.empty(M)
        self.Y = np.empty((M, n))

    def consume(self, t: np.ndarray, Y: np.ndarray) -> None:
        j0 = self.j - t.size if self.j >= t.size else 0
        self.t[j0:j0 + t.size] = t
        self.Y[j0:j0 + t.size] = Y.T

    def initial(self, t0: float, y0: np.ndarray) -> None:
        if self.M > 0 and abs(self.t_start - t0) <= 1e-12 * max(1.0, abs(t0)):
            self.t[0] = t0
            self.Y[0] = y0
            self.j = 1

    @property
    def filled(self) -> int:
        return self.j


class PeriodEnvelope(UniformSampler):
    """max |u_n| over each forcing period (the envelope of a heat map), plus one site's samples.

    ``envelope`` has shape (n_periods, N); ``trace`` the samples of site ``probe``.
    """

    def __init__(self, N: int, T: float, n_periods: int, samples_per_period: int, probe: int):
        super().__init__(0.0, T / samples_per_period, n_periods * samples_per_period)
        self.N, self.spp, self.probe = N, samples_per_period, probe
        self.envelope = np.zeros((n_periods, N))
        self.trace = np.empty(self.M)
        self.t = self.t_start + self.dt * np.arange(self.M)

    def consume(self, t: np.ndarray, Y: np.ndarray) -> None:
        j0 = self.j - t.size if self.j >= t.size else 0
        u = Y[: self.N]
        self.trace[j0:j0 + t.size] = u[self.probe]
        per = (j0 + np.arange(t.size)) // self.spp
        np.maximum.at(self.envelope, (per[:, None], np.arange(self.N)[None, :]), np.abs(u.T))
