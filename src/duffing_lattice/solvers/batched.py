"""The fast path: a compiled DOP853 integrator for batches of independent chains.

:func:`integrate_batch` integrates B trajectories of one model -- the lattice (Eq. "Eq mec
normalizada") or the amplitude equations of order 1 or 2 (Eq. "soliton", with the paper's or the
derived order-2 terms) -- with the numba-compiled right-hand side of
:mod:`duffing_lattice.equations.kernels` and the physics-free lane scheduler of
:mod:`duffing_lattice.solvers.stepper`, which reproduces scipy's ``solve_ivp(method="DOP853")``
step for step (tableau in :mod:`duffing_lattice.solvers.dop853`): the same initial step, error
estimate, step-size control, minimum step (10 ulp(t)), clipping onto ``t_end`` and 7th-degree
dense output (3 extra evaluations in a step that holds a requested time, as ``solve_ivp`` with
``t_eval``; 2 in a lattice step where only the displacements are sampled, the window of max|u| and
the harmonics: :func:`positions`). So on the same problem it takes the same steps and makes the
same number of evaluations as scipy but for those, up to rounding (the sums are done in another
order than numpy/BLAS).

This module is the wiring: it validates the call, packs the parameters, chooses the plug-ins
(the kernel right-hand side, the observer and the event of :mod:`duffing_lattice.solvers.observers`
for the model) and runs chunks of the batch on threads.

Batching
--------
Trajectories are integrated in *lane groups* of ``lanes`` (default 32) side by side, the lane index
innermost, so every stage evaluation is one SIMD-friendly kernel call for the whole group. Each
lane has its own time, step size, acceptance and termination; when a lane finishes, the next
trajectory of its chunk takes its place. Lanes never exchange numbers, so the result of a
trajectory is bitwise the same whatever the batch size, its order, the number of lanes or of
workers. Chunks of the batch run on ``workers`` threads (the compiled loop releases the GIL).

Termination (per trajectory; :class:`~duffing_lattice.status.Status` codes)
---------------------------------------------------------------------------
``converged``      the steady-state criterion of Eq. "critério de regime permanente" met (amplitude
                   models with ``steady=True``; :data:`~duffing_lattice.solvers.observers.STEADY`).
``not_converged``  ``t_end`` reached.
``diverged``       after an accepted step the state is non-finite or max|y| > ``bound``.
``failed``         the step size fell below 10 ulp(t) (scipy's "Required step size is less than
                   spacing between numbers"), or ``max_steps`` accepted steps were taken.

Streaming observables
---------------------
Over a retained window t_j = t_start + j dt, j = 0..M-1, evaluated from the dense output inside
the loop. Lattice: the running max_j |u_n(t_j)| and the harmonic sums
S_h[n] = sum_j u_n(t_j) exp(-i h Theta t_j) for h in ``harmonics`` -- O(B N) memory whatever M.
Amplitude models: max_j |A_n(t_j)| and the late observable sum_n |A_n(t_j)|^2 (O(B M)), which
:meth:`BatchResult.labels` turns into the reference path's periodic / irregular labels.
``BatchResult.harmonic(h) = 2 S_h / M`` is the complex amplitude of u_n at h Theta over whole
forcing periods (as ``solvers.reference.WindowStats``). Optionally the state at ``t_record``
(e.g. t_end - 2 pi / Theta for a periodicity residual) and the states at common times ``t_eval``.

Caching
-------
One lane loop (:func:`duffing_lattice.solvers.stepper.make_integrator` with
:data:`~duffing_lattice.solvers.observers.WINDOW` and
:data:`~duffing_lattice.solvers.observers.STEADY`) serves every model; each model's right-hand
side is compiled on its own (:func:`~duffing_lattice.solvers.stepper.compile_rhs`) and passed to it
as a first-class function, so a first run compiles the loop and its own kernel, and a second model
its kernel only. Both are compiled at first use and cached on disk under names that carry a digest
of every source file compiled into them, so that an edited kernel never runs from a stale cache.
Importing this module compiles and writes nothing.
"""

from __future__ import annotations

import functools
import math
import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from .. import defaults
from ..equations.amplitude import make_equation
from ..equations.kernels import (KERNELS, MODEL_LATTICE, N_SCRATCH, N_WORK, ONE_LANE_KERNELS, check_batch, check_model,
                                 pack_parameters, shared_arguments)
from ..errors import ParameterError
from ..params import Chain, is_count, is_number
from ..status import FAILED, NOT_CONVERGED, Status
from . import observers
from .reference import DEFAULT_MAX_STEPS
from .stepper import (FINISH, NACC, NFEV, NREJ, TRAJ, WS_CURSOR, T, aligned_zeros, compile_rhs_for, make_integrator,
                      workspace)

__all__ = ["integrate_batch", "BatchResult"]

FloatArray = NDArray[np.float64]
#: Status labels indexed by code - PENDING (the codes are consecutive).
_LABELS = np.array([Status(code).label for code in range(int(Status.PENDING), int(Status.COMPLETED) + 1)],
                   dtype=object)
#: Steps of a lane group between two returns of the compiled loop to Python, where Ctrl-C and the
#: wall-time budget are checked (a few milliseconds of work for the paper's chains).
SLICE_STEPS = 2000
#: The same under a wall-time budget (``max_wall_s``): the budget is then checked ten times as
#: often, so that a run overshoots it by a fraction of a millisecond rather than a slice of ~30 ms.
BUDGET_SLICE_STEPS = 200


def positions(code: int, N: int) -> int:
    """The stepper's ``n_q``: the lattice's state is [u; u'] and its kernel returns u' as du/dt
    unchanged, so that a step whose dense output is read for u only spares one evaluation; the
    amplitude models' [Re A; Im A] have no such structure (0)."""
    return N if code == MODEL_LATTICE else 0


#: The right-hand-side plug-in of each model code: its kernel itself (``equations.kernels.KERNELS``,
#: which have the loop's calling convention), compiled on its own (stepper.compile_rhs) and passed
#: to the one compiled lane loop as a first-class function, so that a first run compiles the loop
#: and its own kernel only; a lane group of one lane takes the kernel's one-lane twin
#: (``ONE_LANE_KERNELS``), compiled only when a run has such a group.
RHS_PLUGINS = {code: kernel.py_func for code, kernel in KERNELS.items()}
RHS_ONE_LANE = {code: kernel.py_func for code, kernel in ONE_LANE_KERNELS.items()}


def _frozen_arrays(value: Any) -> None:
    if isinstance(value, np.ndarray):
        value.setflags(write=False)


@dataclass(frozen=True, eq=False)
class BatchResult:
    """What :func:`integrate_batch` returns: one row per trajectory (read-only arrays).

    Attributes
    ----------
    model : str
    status : ndarray of int8, shape (B,)
        :class:`~duffing_lattice.status.Status` codes (0 converged, 1 not_converged, 4 diverged,
        5 failed).
    t : ndarray, shape (B,)  time reached.
    nfev, n_accepted, n_rejected : ndarray of int64, shape (B,)
    y : ndarray, shape (B, 2N)  final state (the offending state for ``diverged``).
    max_abs : ndarray, shape (B, N) or None
        max over the window samples of |u_n(t_j)| (lattice) or |A_n(t_j)| (amplitude models).
    harmonic_sums : mapping h -> complex ndarray, shape (B, N), or None
        Lattice: sum_j u_n(t_j) exp(-i h Theta t_j) over the window.
    window_buffer : ndarray, shape (B, M) or None
        Amplitude models: sum_n |A_n(t_j)|^2 at the window samples j < ``n_window[b]`` (the late
        observable that :func:`duffing_lattice.solvers.steady.classify_late` labels); the entries
        past them are never written (not even filled: a run that stops early touches none of its
        row's memory). Read :attr:`window_power` (NaN there) or :meth:`window_samples`.
    n_window : ndarray of int64, shape (B,)  window samples taken (M unless stopped early).
    y_record : ndarray, shape (B, 2N) or None  state at ``t_record`` (NaN if not reached).
    t_eval : ndarray, shape (n_eval,) or None;  samples : ndarray, shape (B, n_eval, 2N) or None
        states at ``t_eval`` (NaN where not reached).
    stopped : ndarray of bool, shape (B,) or None
        Trajectories ended ``failed`` because the wall-time budget was spent (``max_wall_s``).
    wall_s : float  wall-clock time of the integration (compilation excluded once cached).
    options : mapping  the options of the call (read-only).
    """

    model: str
    status: NDArray[np.int8]
    t: FloatArray
    nfev: NDArray[np.int64]
    n_accepted: NDArray[np.int64]
    n_rejected: NDArray[np.int64]
    y: FloatArray
    max_abs: FloatArray | None = None
    harmonic_sums: Mapping[int, NDArray[np.complex128]] | None = None
    window_buffer: FloatArray | None = None
    n_window: NDArray[np.int64] | None = None
    y_record: FloatArray | None = None
    t_eval: FloatArray | None = None
    samples: FloatArray | None = None
    stopped: NDArray[np.bool_] | None = None
    wall_s: float = 0.0
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("status", "t", "nfev", "n_accepted", "n_rejected", "y", "max_abs", "window_buffer", "n_window",
                     "y_record", "t_eval", "samples", "stopped"):
            _frozen_arrays(getattr(self, name))
        if self.harmonic_sums is not None:
            for v in self.harmonic_sums.values():
                _frozen_arrays(v)
            object.__setattr__(self, "harmonic_sums", MappingProxyType(dict(self.harmonic_sums)))
        object.__setattr__(self, "options", MappingProxyType(dict(self.options)))

    # mappingproxy does not pickle: send plain dicts, freeze again on arrival (process pools).
    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["options"] = dict(self.options)
        if self.harmonic_sums is not None:
            state["harmonic_sums"] = dict(self.harmonic_sums)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        for key, value in state.items():
            object.__setattr__(self, key, value)
        self.__post_init__()

    @property
    def status_names(self) -> NDArray[np.object_]:
        """Status of each trajectory as its label (``converged``, ``not_converged``, ...)."""
        return _LABELS[self.status.astype(np.int64) - int(Status.PENDING)]

    @property
    def periodicity_residual(self) -> FloatArray:
        """max|y(t_end) - y(t_record)| / max|y(t_end)| per trajectory, shape (B,) (NaN where the
        state at ``t_record`` was not recorded); with t_record = t_end - T, as
        ``SimulationResult.periodicity_residual`` of the reference path."""
        if self.y_record is None:
            return np.full(self.status.size, np.nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.max(np.abs(self.y - self.y_record), axis=1) / np.max(np.abs(self.y), axis=1)

    def labels(self) -> NDArray[np.object_]:
        """Status labels with runs that reached t_end labelled as the reference path does.

        An amplitude-model run that is ``not_converged`` is labelled by
        :func:`~duffing_lattice.solvers.steady.classify_late` from its ``window_power`` samples
        (``periodic``, ``irregular`` or ``not_converged``); other statuses are kept. Without a
        window (or for the lattice) this is :attr:`status_names`.
        """
        names = self.status_names.copy()
        if self.window_buffer is None or self.n_window is None:
            return names
        from .steady import classify_late

        for b in np.flatnonzero(self.status == NOT_CONVERGED):
            names[b] = classify_late(self.window_samples(int(b)))
        return names

    @functools.cached_property
    def window_power(self) -> FloatArray | None:
        """sum_n |A_n(t_j)|^2 at each window sample, shape (B, M), NaN after an early stop (read-only)."""
        if self.window_buffer is None or self.n_window is None:
            return None
        out = np.array(self.window_buffer)
        out[np.arange(out.shape[1])[None, :] >= self.n_window[:, None]] = np.nan
        out.setflags(write=False)
        return out

    def window_samples(self, b: int) -> FloatArray:
        """The window samples trajectory ``b`` took: ``window_power[b, :n_window[b]]`` (a read-only view)."""
        if self.window_buffer is None or self.n_window is None:
            raise ParameterError([("window", "no amplitude-model window was sampled in this batch")])
        return self.window_buffer[b, : int(self.n_window[b])]

    def harmonic(self, h: int) -> NDArray[np.complex128]:
        """Complex amplitude 2 S_h / M of u_n at h Theta over the window, shape (B, N)."""
        if not self.harmonic_sums or h not in self.harmonic_sums or self.n_window is None:
            raise ParameterError([("h", f"harmonic {h!r} was not computed; pass harmonics=(..., {h!r}) and a window")])
        M = np.maximum(self.n_window, 1)[:, None]
        return 2.0 * self.harmonic_sums[h] / M

    def __len__(self) -> int:
        return int(self.status.size)


def _initial_states(model: str, chains: list[Chain], y0: Any, terms: str) -> FloatArray:
    B, n = len(chains), 2 * chains[0].N
    if isinstance(y0, str):
        return np.array([make_equation(c, model, terms).initial_state(y0) for c in chains])
    if np.iscomplexobj(y0):
        A = np.asarray(y0)
        if model == "lattice" or A.shape not in ((B, n // 2), (n // 2,)):
            raise ParameterError([("y0", f"a complex y0 is A0 of an amplitude model, shape (B, N) = {(B, n // 2)} "
                                         f"or (N,); got shape {A.shape} for model {model!r}")])
        A = np.broadcast_to(A, (B, n // 2))
        y0 = np.concatenate([A.real, A.imag], axis=1)
    try:
        arr = np.asarray(y0, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError([("y0", f"must be 'rest', 'zero' or an array of shape (B, 2N) = {(B, n)}")]) from None
    if arr.shape == (n,):
        arr = np.broadcast_to(arr, (B, n))
    if arr.shape != (B, n):
        raise ParameterError([("y0", f"must have shape (B, 2N) = {(B, n)} or (2N,), got {arr.shape}")])
    if not np.all(np.isfinite(arr)):
        raise ParameterError([("y0", "must be finite (no NaN or inf)")])
    return np.ascontiguousarray(arr, dtype=np.float64).copy()


def _positive(problems: list[tuple[str, str]], name: str, v: Any, allow_inf: bool = False) -> None:
    ok = is_number(v)
    if ok:
        v = float(v)
        ok = (v > 0) and (math.isfinite(v) or (allow_inf and v == math.inf))
    if not ok:
        problems.append((name, f"must be a {'' if allow_inf else 'finite '}number > 0, got {v!r}"))


def _per_trajectory(problems: list[tuple[str, str]], name: str, value: Any, B: int) -> FloatArray:
    """A number or one number per trajectory, as a float array of shape (B,)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        problems.append((name, f"must be a number or a sequence of B = {B} numbers, got {value!r}"))
        return np.zeros(B)
    if arr.ndim == 0:
        arr = np.full(B, float(arr))
    if arr.shape != (B,):
        problems.append((name, f"must be a number or have shape (B,) = ({B},), got shape {arr.shape}"))
        return np.zeros(B)
    if not np.all(np.isfinite(arr)):
        problems.append((name, "must be finite"))
    return np.ascontiguousarray(arr)


@dataclass(frozen=True)
class _Window:
    t_start: FloatArray
    dt: FloatArray
    M: int = 0
    harmonics: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _check_window(problems: list[tuple[str, str]], window: Any, harmonics: Sequence[int], t0: float,
                  t_end: FloatArray) -> _Window:
    B = t_end.size
    if window is None:
        return _Window(np.zeros(B), np.ones(B))
    t_start, dt, M = np.zeros(B), np.ones(B), 0
    try:
        M = window[2]
        if not is_count(M, 1):
            raise ValueError
        M = int(M)
        sub: list[tuple[str, str]] = []
        t_start = _per_trajectory(sub, "window", window[0], B)
        dt = _per_trajectory(sub, "window", window[1], B)
        if sub or not np.all(dt > 0):
            raise ValueError
    except (TypeError, ValueError, IndexError):
        problems.append(("window", f"must be (t_start, dt > 0, M >= 1 integer), t_start and dt numbers or one "
                                   f"per trajectory, got {window!r}"))
        M = 0
    if M and not problems:
        last = t_start + (M - 1) * dt
        bad = np.flatnonzero((t_start < t0) | (last > t_end))
        if bad.size:
            q = int(bad[0])
            problems.append(("window", f"samples must lie in [t0, t_end] = [{t0}, {t_end[q]}], got "
                                       f"[{t_start[q]}, {last[q]}] (trajectory {q})"))
    harm = np.zeros(0, dtype=np.int64)
    try:
        harm = np.array([int(h) for h in harmonics], dtype=np.int64)
        if any(int(h) != h or h < 1 for h in harmonics):
            raise ValueError
    except (TypeError, ValueError):
        problems.append(("harmonics", f"must be positive integers, got {harmonics!r}"))
    return _Window(t_start, dt, M, harm)


def _segments(problems: list[tuple[str, str]], model: str, chains: list[Chain], schedule: Any, t0: float,
              t_end: FloatArray, terms: str) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Packed parameters (B, S, n_par, N), segment ends (B, S) and counts (B,) of a mu schedule.

    ``schedule`` = [(t_1, mu_1), ..., (t_k, mu_k)]: from t_k on, mu = mu_k (a number, one value per
    site (N,), or per trajectory and site (B, N)); before t_1 each chain's own mu. A breakpoint at
    or after a trajectory's t_end is not reached by it.
    """
    B, N = len(chains), chains[0].N
    P0 = np.ascontiguousarray(pack_parameters(model, chains, terms))
    if schedule is None or len(schedule) == 0:
        return P0[:, None], np.ascontiguousarray(t_end[:, None]), np.ones(B, dtype=np.int64)
    times: list[float] = []
    mus: list[FloatArray] = []
    try:
        for t_k, mu_k in schedule:
            tk = float(t_k)
            mu = np.broadcast_to(np.asarray(mu_k, dtype=np.float64), (B, N))
            if not (math.isfinite(tk) and np.all(np.isfinite(mu))):
                raise ValueError
            times.append(tk)
            mus.append(mu)
    except (TypeError, ValueError):
        problems.append(("schedule", f"must be [(t_k, mu_k), ...] with finite t_k and mu_k a number or an array "
                                     f"of shape (N,) = ({N},) or (B, N) = ({B}, {N}), got {schedule!r}"))
        return P0[:, None], np.ascontiguousarray(t_end[:, None]), np.ones(B, dtype=np.int64)
    if any(b <= a for a, b in zip(times, times[1:], strict=False)) or times[0] <= t0:
        problems.append(("schedule", f"breakpoints must increase and lie after t0 = {t0}, got {times}"))
        return P0[:, None], np.ascontiguousarray(t_end[:, None]), np.ones(B, dtype=np.int64)
    S = len(times) + 1
    P = np.empty((B, S) + P0.shape[1:])
    P[:, 0] = P0
    for k, mu in enumerate(mus, start=1):
        P[:, k] = pack_parameters(model, [c.replace(mu=mu[i]) for i, c in enumerate(chains)], terms)
    seg_end = np.empty((B, S))
    n_seg = np.empty(B, dtype=np.int64)
    breaks = np.array(times)
    for q in range(B):
        inside = breaks[breaks < t_end[q]]
        n_seg[q] = inside.size + 1
        seg_end[q, : inside.size] = inside
        seg_end[q, inside.size:] = t_end[q]
    return np.ascontiguousarray(P), seg_end, n_seg


def _chunks(B: int, lanes: int, workers: int) -> list[NDArray[np.int64]]:
    """Split the batch for the thread pool: >= 16 trajectories per chunk where possible (narrower
    lane groups do not vectorize), several chunks per worker to balance the load."""
    n_chunks = 1
    if workers > 1:
        n_chunks = max(1, min(workers * 4, -(-B // lanes)), min(workers, -(-B // 16)))
    edges = np.linspace(0, B, n_chunks + 1).round().astype(np.int64)
    return [np.arange(edges[i], edges[i + 1], dtype=np.int64) for i in range(n_chunks) if edges[i + 1] > edges[i]]


def integrate_batch(model: str, chains: Sequence[Chain] | Chain, y0: Any, t_end: Any, *, t0: float = 0.0,
                    rtol: float = defaults.RTOL, atol: float = defaults.ATOL, steady: bool = False,
                    steady_tol: tuple[float, float] = (defaults.TOL_D1, defaults.TOL_D2),
                    window: tuple[Any, Any, int] | None = None, harmonics: Sequence[int] = (1, 3),
                    t_record: Any = None, t_eval: Any = None, bound: float | None = None,
                    workers: int | None = None, terms: str | None = None, lanes: int = 32,
                    max_steps: int | None = None, schedule: Any = None,
                    max_wall_s: float | None = None) -> BatchResult:
    """Integrate a batch of chains with the compiled DOP853 (scipy's steps, compiled and batched).

    Parameters
    ----------
    model : {"lattice", "order1", "order2"}
        Eq. "Eq mec normalizada", or Eq. "soliton" truncated at order 1 / 2.
    chains : sequence of Chain, length B
        They may differ in eps, Theta (so sigma and Lambda) and the per-site ``zeta_eps``, ``mu``,
        ``K``; they share N, the couplings, sign and boundary
        (:data:`~duffing_lattice.equations.kernels.SHARED_FIELDS`; ParameterError otherwise).
    y0 : ndarray, shape (B, 2N) or (2N,), or "rest" / "zero"
        Initial states in the model's layout (lattice [u; u'], amplitude [Re A; Im A]; a complex
        array of shape (B, N) or (N,) is taken as A0); ``"rest"`` is the lattice at rest
        (A = -Lambda for the amplitude equations).
    t_end : float or array_like, shape (B,)
        End time (> t0), one for the batch or one per trajectory (e.g. whole periods of each Theta).
    t0 : float
    rtol, atol : float
        As in scipy (scale = atol + max(|y|, |y_new|) rtol).
    steady : bool
        Stop at the steady state of Eq. "critério de regime permanente" (amplitude models only).
    steady_tol : (float, float)
        Thresholds on max_n |dA_n/dt| and max_n |d2A_n/dt2| (``defaults.TOL_D1``, ``TOL_D2``).
    window : (t_start, dt, M) or None
        Samples t_j = t_start + j dt, j < M, from the dense output (``t_start`` and ``dt`` a number
        or one per trajectory, M common). Lattice: streaming max |u_n|
        and harmonic sums (O(B N) memory). Amplitude models: max |A_n| and sum_n |A_n|^2 per
        sample (O(B M)), to label runs that do not converge (:meth:`BatchResult.labels`).
    harmonics : sequence of int
        Harmonics h of Theta for the lattice's window sums.
    t_record : float, array_like (B,) or None
        Also return the state at this time (e.g. ``t_end - 2 pi / Theta``), t0 < t_record <= t_end.
    t_eval : array_like, shape (n_eval,), or None
        Common times (increasing, in [t0, t_end]) at which to store the whole state.
    bound : float or None
        A state with max|y| > bound after an accepted step is ``diverged`` (may be inf). None:
        ``defaults.LATTICE_BOUND`` (1e3) for the lattice, ``defaults.AMPLITUDE_BOUND`` (1e2) for the
        amplitude models, as the reference path.
    workers : int or None
        Threads (None: all cores). Results do not depend on it.
    terms : {"paper", "derived"} or None
        Order-2 coefficients: the paper's Appendix table "auxiliares_sec_2" or the project's
        derivation (``equations/derived.py``). None: ``defaults.DEFAULT_TERMS``, as every other
        path, so that the fast and the reference path integrate the same equation.
    lanes : int
        Trajectories integrated side by side (SIMD width of the batch). Results do not depend on it.
    max_steps : int or None
        Accepted steps after which a trajectory is ``failed`` (None: :data:`DEFAULT_MAX_STEPS`).
    schedule : sequence of (t_k, mu_k) or None
        Time-dependent disorder: from t_k on, mu = mu_k (a number, (N,) or (B, N)); before the
        first breakpoint each chain's own mu. The step is clipped onto each breakpoint and the
        integration restarts there (a new initial step, the new parameters), exactly as scipy's
        ``solve_ivp`` called segment by segment.
    max_wall_s : float or None
        Wall-time budget of the call: trajectories not finished when it is spent are ``failed``
        (``BatchResult.stopped`` marks them). Ctrl-C is honoured within a few milliseconds whatever
        the budget (the compiled loop returns to Python every :data:`SLICE_STEPS` steps, every
        :data:`BUDGET_SLICE_STEPS` under a budget, which is also checked before the first).

    Returns
    -------
    BatchResult

    Examples
    --------
    >>> from duffing_lattice import preset
    >>> c = preset("paper-hardening")
    >>> r = integrate_batch("order2", [c], "rest", 2e5, steady=True)
    >>> r.status_names[0]
    'converged'
    """
    if terms is None:
        terms = defaults.DEFAULT_TERMS
    code = check_model(model, terms)
    chains = [chains] if isinstance(chains, Chain) else list(chains)
    ref = check_batch(chains, model)
    B, N = len(chains), ref.N
    n = 2 * N
    problems: list[tuple[str, str]] = []
    if not is_number(t0) or not math.isfinite(t0):
        problems.append(("t0", f"must be a finite number, got {t0!r}"))
        t0 = 0.0
    t0 = float(t0)
    if isinstance(t_end, bool) or (np.ndim(t_end) == 0 and not is_number(t_end)):
        problems.append(("t_end", f"must be a finite number or one per trajectory, got {t_end!r}"))
        t_end = 1.0 + t0
    t_ends = _per_trajectory(problems, "t_end", t_end, B)
    if not problems and not np.all(t_ends > t0):
        problems.append(("t_end", f"must be > t0 = {t0}, got {t_end!r}"))
    _positive(problems, "rtol", rtol)
    _positive(problems, "atol", atol)
    if not problems and rtol < 100 * np.finfo(float).eps:
        problems.append(("rtol", f"must be >= 100 * machine eps = {100 * np.finfo(float).eps:.3g}, got {rtol!r}"))
    if bound is None:
        bound = defaults.LATTICE_BOUND if code == 0 else defaults.AMPLITUDE_BOUND
    _positive(problems, "bound", bound, allow_inf=True)
    if steady and code == 0:
        problems.append(("steady", "the steady-state criterion is defined for the amplitude models "
                                   "('order1', 'order2'), not for the lattice"))
    tol_d1, tol_d2 = defaults.TOL_D1, defaults.TOL_D2
    try:
        tol_d1, tol_d2 = (float(x) for x in steady_tol)
        if not (tol_d1 > 0 and tol_d2 > 0):
            raise ValueError
    except (TypeError, ValueError):
        problems.append(("steady_tol", f"must be two numbers > 0, got {steady_tol!r}"))
    win = _check_window(problems, window, harmonics, t0, t_ends)
    t_rec = np.full(B, np.nan)
    if t_record is not None:
        sub: list[tuple[str, str]] = []
        t_rec = _per_trajectory(sub, "t_record", t_record, B)
        if sub or not np.all((t_rec > t0) & (t_rec <= t_ends)):
            problems.append(("t_record", f"must satisfy t0 < t_record <= t_end, got {t_record!r}"))
    te = np.zeros(0)
    if t_eval is not None:
        te = np.asarray(t_eval, dtype=np.float64).reshape(-1)
        if te.size and (np.any(np.diff(te) <= 0) or te[0] < t0 or te[-1] > t_ends.max()
                        or not np.all(np.isfinite(te))):
            problems.append(("t_eval", f"must be increasing and lie in [t0, t_end] = [{t0}, {t_ends.max()}]"))
    if workers is None:
        workers = os.cpu_count() or 1
    if not is_count(workers, 1):
        problems.append(("workers", f"must be an integer >= 1 or None, got {workers!r}"))
    if not is_count(lanes, 1):
        problems.append(("lanes", f"must be an integer >= 1, got {lanes!r}"))
    if max_steps is None:
        max_steps = DEFAULT_MAX_STEPS
    elif not is_count(max_steps, 1):
        problems.append(("max_steps", f"must be an integer >= 1 or None, got {max_steps!r}"))
    if max_wall_s is not None and not (is_number(max_wall_s) and max_wall_s > 0):
        problems.append(("max_wall_s", f"must be a number > 0 or None, got {max_wall_s!r}"))
    P, seg_end, n_seg = _segments(problems, model, chains, schedule, t0, t_ends, terms)
    if problems:
        raise ParameterError(problems)
    Y0 = _initial_states(model, chains, y0, terms)
    shared = shared_arguments(ref, code)
    Theta_all = np.array([float(c.Theta) for c in chains])

    # the batch's outputs, written by the compiled loop at each trajectory's index
    result = (np.full(B, FAILED, dtype=np.int64), np.full(B, t0), np.zeros(B, dtype=np.int64),
              np.zeros(B, dtype=np.int64), np.zeros(B, dtype=np.int64), Y0.copy())
    stopped = np.zeros(B, dtype=np.bool_)
    lattice = code == 0
    M = win.M
    harm = win.harmonics if (M and lattice) else np.zeros(0, dtype=np.int64)
    max_abs = np.zeros((B, N if M else 0))
    sums_re = np.zeros((B, harm.size, N))
    sums_im = np.zeros((B, harm.size, N))
    power = np.empty((B, M if not lattice else 0))          # written up to n_window only
    n_window = np.zeros(B, dtype=np.int64)
    recording = t_record is not None
    y_rec = np.full((B, n if recording else 0), np.nan)
    samples = np.full((B, te.size, n), np.nan)
    integrator = make_integrator(observers.WINDOW, observers.STEADY)
    settings = (t0, float(rtol), float(atol), float(bound), np.int64(max_steps), np.int64(positions(code, N)))
    segments = (seg_end, n_seg)
    cancel = threading.Event()
    deadline = math.inf if max_wall_s is None else time.perf_counter() + float(max_wall_s)

    def run(traj: NDArray[np.int64]) -> None:
        W = min(int(lanes), traj.size)
        scratch = (aligned_zeros((N_SCRATCH, N, W)), aligned_zeros((N_WORK, W)))
        window = observers.window_state(lattice, win.t_start, win.dt, M, n_window, max_abs, Theta_all, harm,
                                        sums_re, sums_im, power, N, W)
        obs = (window, (t_rec, np.zeros(W, dtype=np.bool_), y_rec, np.zeros(W)),
               (te, np.zeros(W, dtype=np.int64), samples))
        ev = observers.steady_state(bool(steady) and not lattice, tol_d1, tol_d2, defaults.FD_REL, W)
        ws = workspace(n, W, P.shape[2], N, observers.STEADY.n_probes(ev))
        rhs = compile_rhs_for((RHS_ONE_LANE if W == 1 else RHS_PLUGINS)[code], ws[10], ws[0], ws[8], shared,
                              scratch, ws[0])
        args = (traj, Y0, P, segments, shared, scratch, obs, ev, settings, result, ws,
                SLICE_STEPS if max_wall_s is None else BUDGET_SLICE_STEPS)
        loop = integrator.loop(rhs, *args)
        # the budget is checked before the first slice too: a run that fits in one slice ended
        # converged under a budget spent before it started, where scipy's path ends failed
        if time.perf_counter() > deadline:
            _stop(traj, ws, result, stopped)
            return
        while not loop(rhs, *args):
            if cancel.is_set() or time.perf_counter() > deadline:
                _stop(traj, ws, result, stopped)
                return

    chunks = _chunks(B, int(lanes), int(workers))
    start = time.perf_counter()
    try:
        if workers == 1 or len(chunks) == 1:
            for c in chunks:
                run(c)
        else:
            with ThreadPoolExecutor(max_workers=min(int(workers), len(chunks))) as pool:
                futures = [pool.submit(run, c) for c in chunks]
                try:
                    for fut in futures:
                        # waits of 0.1 s: Ctrl-C may be delivered to a worker thread, and the main
                        # thread raises it only when it next runs Python (an untimed wait would
                        # sleep through it until every trajectory had ended)
                        while not fut.done():
                            wait([fut], timeout=0.1)
                        fut.result()
                finally:
                    # On Ctrl-C in the waiting thread the workers must stop before the pool's exit
                    # waits for them (after a normal end they are already done).
                    cancel.set()
    finally:
        cancel.set()
    wall = time.perf_counter() - start

    status, t_out, nfev, nacc, nrej, y_out = result
    sums = None
    if M and lattice:
        sums = {int(h): sums_re[:, k] + 1j * sums_im[:, k] for k, h in enumerate(win.harmonics)}
    elif M:
        np.sqrt(max_abs, out=max_abs)          # the amplitude window kept max |A_n|^2
    return BatchResult(
        model=model, status=status.astype(np.int8), t=t_out, nfev=nfev, n_accepted=nacc,
        n_rejected=nrej, y=y_out, max_abs=max_abs if M else None, harmonic_sums=sums,
        window_buffer=power if (M and not lattice) else None,
        n_window=n_window, y_record=y_rec if recording else None,
        t_eval=te if t_eval is not None else None, samples=samples if t_eval is not None else None,
        stopped=stopped, wall_s=wall,
        options=dict(rtol=rtol, atol=atol, steady=steady, steady_tol=(tol_d1, tol_d2), window=window,
                     harmonics=tuple(int(h) for h in win.harmonics), t_record=t_record, bound=bound, t0=t0,
                     t_end=t_end, terms=terms, max_steps=max_steps, max_wall_s=max_wall_s,
                     schedule=None if schedule is None else [(float(tk), np.asarray(m)) for tk, m in schedule]))


def _stop(traj: NDArray[np.int64], ws: tuple[Any, ...], result: tuple[Any, ...], stopped: NDArray[np.bool_]) -> None:
    """The budget is spent: the lanes' trajectories end ``failed`` where they are, the queue at t0."""
    status, t_out, nfev, nacc, nrej, y_out = result
    y, clock, count = ws[0], ws[11], ws[12]
    for b in range(y.shape[1]):
        q = int(count[TRAJ, b])
        if q >= 0:
            status[q] = FAILED
            t_out[q] = clock[T, b]
            y_out[q] = y[:, b]
            nfev[q], nacc[q], nrej[q] = count[NFEV, b], count[NACC, b], count[NREJ, b]
            stopped[q] = True
            count[TRAJ, b] = -1
            count[FINISH, b] = -1
    for q in traj[int(ws[WS_CURSOR][0]):]:
        status[q] = FAILED
        stopped[q] = True


def precompile() -> float:
    """Compile (or load from the on-disk cache) the lane loop and every model's kernel and its
    one-lane twin, by tiny runs of one and of two chains; returns the seconds it took.
    ``duffing-lattice compile`` calls it, and the Makefile's install step runs that, so a first
    ``simulate`` / ``steady`` finds them cached."""
    from ..cases import preset

    start = time.perf_counter()
    chain = preset("paper-hardening", N=5)
    for model, terms in (("lattice", defaults.DEFAULT_TERMS), ("order1", defaults.DEFAULT_TERMS),
                         ("order2", "paper"), ("order2", "derived")):
        for chains in ([chain], [chain, chain]):        # the one-lane kernel, then the lane kernel
            integrate_batch(model, chains, "rest", 1.0, workers=1, terms=terms)
    return time.perf_counter() - start
