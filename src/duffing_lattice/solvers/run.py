"""The time-domain API: ``simulate``, ``steady_state``, ``steady_states`` and ``ensemble``.

Each function validates its input once, builds one :class:`~duffing_lattice.solvers.backends.Request`
per chain, and hands the requests to a backend: the compiled batched DOP853 where it applies,
grouped into batches by :func:`~duffing_lattice.solvers.backends.batch_groups`, else scipy
(:func:`~duffing_lattice.solvers.backends.fast_path_reason` says why; the reason is kept in the
result's ``settings["fallback"]``). Both backends answer with the same raw record, and one
function per result type turns it into the public result, so that for the same call both give the
same status and the same numbers to their tolerance.

Errors
------
Bad input raises :class:`~duffing_lattice.errors.ParameterError` before anything runs. A run
that ends without the answer asked for (not converged, diverged, failed) is a result with that
``status``: a sweep wants the status of every sample. Pass ``throw=True`` (or call
``result.raise_for_status()``) to get :class:`~duffing_lattice.errors.SolverError` instead. No
exception of the integrators is caught here.
"""

from __future__ import annotations

import functools
import inspect
import json
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ..defaults import (AMPLITUDE_BOUND, ATOL, DEFAULT_TERMS, DISCARD, LATE_FRACTION, LATTICE_BOUND, PERIODS, RTOL,
                        SAMPLES_PER_PERIOD, TERMS)
from ..equations.amplitude import RESONANCE_MODELS, initial_amplitude_states, make_equation
from ..equations import reconstruct
from ..errors import ParameterError
from ..params import Chain, close_match, is_count, is_number
from ..provenance import provenance
from ..status import Status
from .backends import (BACKENDS, FAST_MODELS, Grid, Raw, Request, batch_groups, fast_path_reason, run_fast,
                       run_scipy)
from .reference import DEFAULT_MAX_STEPS, method_problems, tolerance_problems
from .steady import SteadyCriterion, classify_late
from .results import observable_attrs
from .time_results import SimulationResult, SteadyState, amplitude_observables_batch

__all__ = ["simulate", "simulations", "steady_state", "steady_states", "steady_batch", "ensemble", "SimulationResult",
           "SteadyState", "SteadyBatch", "MODELS", "AMPLITUDE_MODELS", "BACKENDS", "FAST_MODELS"]

MODELS = ("lattice", "order1", "order2") + RESONANCE_MODELS
AMPLITUDE_MODELS = ("order1", "order2") + RESONANCE_MODELS

#: Relative tolerance on the lattice's repetition over the last forcing period for ``converged``.
PERIODIC_TOL = 1e-3
#: Samples of sum_n |A_n|^2 over the late part of a ``steady_state`` run (labels a run that does not converge).
LATE_SAMPLES = 4000
#: A stored history shorter than this is too short to label (``not_converged``).
_MIN_LABEL_SAMPLES = 16


# --- validation (once, before anything runs; every bad option in one ParameterError) -----------
Problems = list[tuple[str, str]]


def _check_common(p: Problems, backend: str, method: str, rtol: float, atol: float, terms: str) -> None:
    if backend not in BACKENDS:
        p.append(("backend", f"unknown backend {backend!r}; available: {BACKENDS}" + close_match(str(backend), BACKENDS)))
    if terms not in TERMS:
        p.append(("terms", f"unknown terms {terms!r}; use one of {TERMS}" + close_match(str(terms), TERMS)))
    p += method_problems(method)
    p += tolerance_problems(rtol, atol)


def _check_chains(chains: Sequence[Any]) -> list[Chain]:
    chains = list(chains)
    bad = [i for i, c in enumerate(chains) if not isinstance(c, Chain)]
    if bad:
        raise ParameterError([("chains", f"items {bad[:5]} are not Chain objects")])
    return chains


def _check_protocol(p: Problems, periods: Any, discard: Any, samples_per_period: Any) -> None:
    if not is_number(periods) or not np.isfinite(periods) or periods <= 0:
        p.append(("periods", f"must be > 0, got {periods!r}"))
    if not is_number(discard) or not np.isfinite(discard) or discard < 0 or (
            is_number(periods) and discard >= periods):
        p.append(("discard", f"must satisfy 0 <= discard < periods, got {discard!r}"))
    if not is_count(samples_per_period, 4):
        p.append(("samples_per_period", f"must be an integer >= 4, got {samples_per_period!r}"))


def _check_bound(p: Problems, bound: Any) -> None:
    if bound is not None and (not is_number(bound) or not bound > 0):
        p.append(("bound", f"must be a number > 0 (may be inf) or None, got {bound!r}"))


def _check_budget(p: Problems, max_steps: Any, max_wall_s: Any) -> None:
    if max_steps is not None and not is_count(max_steps, 1):
        p.append(("max_steps", f"must be an integer >= 1 or None, got {max_steps!r}"))
    if max_wall_s is not None and (not is_number(max_wall_s) or not max_wall_s > 0):
        p.append(("max_wall_s", f"must be a number > 0 or None, got {max_wall_s!r}"))


def _raise_if(p: Problems) -> None:
    if p:
        raise ParameterError(p)


#: Window samples x sites beyond which a run is refused up front (~10-30 s of dense output; the paper: 1.2e7).
MAX_SITE_SAMPLES = 10**10
#: A stored history larger than this is refused up front (bytes).
MAX_STORE_BYTES = 16 * 2**30


def _check_samples(M: int, N: int, store: bool, n_chains: int) -> None:
    """Refuse a window that could not be sampled (or stored) before anything runs."""
    nbytes = M * 2 * N * 8 * max(n_chains, 1)
    if store and nbytes > MAX_STORE_BYTES:
        raise ParameterError([("samples_per_period", f"the stored history would need {nbytes / 2**30:.3g} GiB "
                                                     f"({M} samples x {2 * N} components x 8 bytes); allowed "
                                                     f"{MAX_STORE_BYTES / 2**30:.0f} GiB: lower samples_per_period "
                                                     f"or periods")])
    if M * max(N, 1) > MAX_SITE_SAMPLES:
        raise ParameterError([("samples_per_period", f"{M} window samples x {N} sites = {M * N:.3g} evaluations "
                                                     f"of the dense output (a stored history would need "
                                                     f"{nbytes / 2**30:.3g} GiB); allowed {MAX_SITE_SAMPLES:.0e}: "
                                                     f"lower samples_per_period or periods")])


def t_max_each(t_max: float | Sequence[float | None] | None, n: int, what: str) -> list[float | None]:
    """``t_max`` as one value per chain (or branch): one number or None for all, or a sequence of
    ``n`` (each checked later by the run that uses it)."""
    if not isinstance(t_max, (list, tuple, np.ndarray)):     # one value (numpy scalars too)
        one: Any = t_max
        return [one] * n
    out = list(t_max)
    if len(out) != n:
        raise ParameterError([("t_max", f"must be one number or one per {what} ({n}), got {len(out)}")])
    return out


def _A0_each(A0s: Sequence[Any] | None, n: int) -> list[Any]:
    """``A0s`` as one initial state per chain ("rest" for every chain when None)."""
    out: list[Any] = ["rest"] * n if A0s is None else list(A0s)
    if len(out) != n:
        raise ParameterError([("A0s", f"must have one entry per chain ({n}), got {len(out)}")])
    return out


def _t_max(t_max: Any, chain: Chain) -> float:
    if t_max is None:
        return float(PERIODS * 2.0 * np.pi / chain.Theta)
    if not is_number(t_max) or not np.isfinite(t_max) or t_max <= 0:
        raise ParameterError([("t_max", f"must be a finite number > 0, got {t_max!r}")])
    return float(t_max)


def _label(A0: Any) -> str:
    return A0 if isinstance(A0, str) else "explicit"


def _backend(backend: str, model: str, method: str) -> tuple[str, str]:
    reason = fast_path_reason(backend, model, method)
    return ("scipy", reason) if reason else ("fast", "")


def _execute(requests: Sequence[Request], use_fast: bool, workers: int | None) -> list[Raw]:
    """Run requests on one backend: batches of the compiled path by :func:`batch_groups`, or scipy one by one."""
    if not use_fast:
        return [run_scipy(r) for r in requests]
    out: list[Raw | None] = [None] * len(requests)
    for group in batch_groups(requests):
        for i, raw in zip(group.indices, run_fast([requests[i] for i in group.indices], workers=workers),
                          strict=True):
            out[i] = raw
    return [r for r in out if r is not None]


def _finish(result: Any, throw: bool) -> Any:
    if throw:
        result.raise_for_status()
    return result


# --- simulate ------------------------------------------------------------------------------------
def simulate(chain: Chain, model: str = "lattice", *, method: str = "DOP853", rtol: float = RTOL,
             atol: float = ATOL, periods: float = PERIODS, discard: float = DISCARD,
             samples_per_period: int = SAMPLES_PER_PERIOD, y0: Any = "rest", store: bool | None = None,
             terms: str = DEFAULT_TERMS, backend: str = "fast", bound: float | None = None,
             periodic_tol: float = PERIODIC_TOL, max_steps: int | None = DEFAULT_MAX_STEPS,
             max_wall_s: float | None = None, throw: bool = False) -> SimulationResult:
    """Integrate a model from its initial state over ``periods`` forcing periods T = 2 pi / Theta.

    Parameters
    ----------
    chain : Chain
    model : {"lattice", "order1", "order2", resonance models}
    method : {"DOP853", "RK45", "LSODA", "Radau", "BDF"}
    periods, discard, samples_per_period
        The paper's protocol: 500 periods, the first 200 discarded, 1000 samples per period
        in the retained window (lattice). For the amplitude models the samples run over the whole
        run (``discard`` is not used).
    y0 : "rest", "zero" (amplitude models) or an explicit state
    store : bool
        Keep the samples (memory 2N x samples). Default: no for the lattice, yes for the
        amplitude models.
    terms : {"derived", "paper"}
    backend : {"fast", "scipy"}
        ``fast`` (default): the compiled batched DOP853 (``solvers/batched.py``), which takes the
        same steps as scipy's DOP853; other methods and models that are not compiled run on
        scipy (``settings["fallback"]`` says why).
    bound : float, optional
        Divergence bound on max|y| (default ``defaults.LATTICE_BOUND`` / ``AMPLITUDE_BOUND``).
    periodic_tol : float
        A lattice run is ``converged`` when its state repeats over the last forcing period to
        this relative tolerance (``periodicity_residual``), else ``not_converged``. An amplitude
        model is ``converged`` when Eq. "critério de regime permanente" holds at ``t_end``, else
        labelled from the last ``defaults.LATE_FRACTION`` of the run (periodic / irregular /
        not_converged).
    max_steps, max_wall_s : int or None, float or None
        The run's budget: ``failed`` (with a message) after ``max_steps`` accepted steps
        (default ``DEFAULT_MAX_STEPS`` = 1e5, 10x the paper's protocol; None: no cap) or
        ``max_wall_s`` seconds (default: none).
    throw : bool
        Raise :class:`~duffing_lattice.errors.SolverError` unless the run converged.

    Returns
    -------
    SimulationResult
    """
    if not isinstance(chain, Chain):
        raise ParameterError([("chain", f"must be a Chain, got {type(chain).__name__}")])
    return _simulations([chain], model, method=method, rtol=rtol, atol=atol, periods=periods, discard=discard,
                        samples_per_period=samples_per_period, y0=y0, store=store, terms=terms, backend=backend,
                        bound=bound, periodic_tol=periodic_tol, max_steps=max_steps, max_wall_s=max_wall_s,
                        throw=throw, workers=1)[0]


def simulations(chains: Sequence[Chain], model: str = "lattice", *, y0s: Sequence[Any] | None = None,
                method: str = "DOP853", rtol: float = RTOL, atol: float = ATOL, periods: float = PERIODS,
                discard: float = DISCARD, samples_per_period: int = SAMPLES_PER_PERIOD, store: bool | None = None,
                terms: str = DEFAULT_TERMS, backend: str = "fast", bound: float | None = None,
                periodic_tol: float = PERIODIC_TOL, max_steps: int | None = DEFAULT_MAX_STEPS,
                max_wall_s: float | None = None, workers: int | None = 1, throw: bool = False) -> list[SimulationResult]:
    """:func:`simulate` of many chains, one result per chain, integrated in batches on the compiled
    path (chains that share N, couplings, sign and boundary: Theta, eps and the per-site arrays may
    differ). ``y0s``: the initial state of each chain ("rest", "zero" or an array; default "rest").
    Each result equals ``simulate(chain, y0=y0s[i], ...)`` (lanes of a batch never exchange
    numbers); ``workers`` threads (None: all cores)."""
    return _simulations(chains, model, method=method, rtol=rtol, atol=atol, periods=periods, discard=discard,
                        samples_per_period=samples_per_period, y0="rest", y0s=y0s, store=store, terms=terms,
                        backend=backend, bound=bound, periodic_tol=periodic_tol, max_steps=max_steps,
                        max_wall_s=max_wall_s, throw=throw, workers=workers)


def _simulations(chains: Sequence[Chain], model: str, *, method: str, rtol: float, atol: float, periods: float,
                 discard: float, samples_per_period: int, y0: Any, store: bool | None, terms: str, backend: str,
                 bound: float | None, periodic_tol: float, throw: bool, workers: int | None,
                 max_steps: int | None = DEFAULT_MAX_STEPS, max_wall_s: float | None = None,
                 y0s: Sequence[Any] | None = None) -> list[SimulationResult]:
    """:func:`simulate` for many chains (batched where they can share a batch); ``y0s`` one initial
    state per chain instead of the common ``y0``."""
    chains = _check_chains(chains)
    if y0s is None:
        starts: list[Any] = [y0] * len(chains)
    else:
        starts = list(y0s)
        if len(starts) != len(chains):
            raise ParameterError([("y0s", f"must have one entry per chain ({len(chains)}), got {len(starts)}")])
    p: Problems = []
    if model not in MODELS:
        p.append(("model", f"unknown model {model!r}; use one of {MODELS}" + close_match(str(model), MODELS)))
    _check_common(p, backend, method, rtol, atol, terms)
    lattice = model == "lattice"
    _check_protocol(p, periods, discard if lattice else 0.0, samples_per_period)   # amplitude runs discard nothing
    _check_bound(p, bound)
    _check_budget(p, max_steps, max_wall_s)
    _raise_if(p)
    if store is None:
        store = not lattice
    b = float(bound if bound is not None else (LATTICE_BOUND if lattice else AMPLITUDE_BOUND))
    M = int(round((periods - discard) * samples_per_period)) if lattice else int(np.floor(periods * samples_per_period)) + 1
    _check_samples(M, chains[0].N if chains else 0, bool(store), len(chains))
    requests = []
    for chain, start in zip(chains, starts, strict=True):
        y_init = np.asarray(make_equation(chain, model, terms).initial_state(start), dtype=float)
        T = 2.0 * np.pi / chain.Theta
        t_end = periods * T
        dt = T / samples_per_period
        if lattice:
            window = Grid(discard * T, dt, M)
            requests.append(Request(chain, model, terms, y_init, t_end, rtol, atol, method, b, window=window,
                                    harmonics=(1, 3), t_record=t_end - T, store=window if store else None,
                                    max_wall_s=max_wall_s, max_steps=max_steps))
        else:
            # M - 1 = floor(periods * spp) samples of dt = T / spp: in exact arithmetic the last one is at or
            # before periods * T; in floating point it can round one ulp past it (periods 5, 7, 10, ...).
            t_end = max(t_end, (M - 1) * dt)
            j0 = int((1.0 - LATE_FRACTION) * M)
            late = Grid(j0 * dt, dt, M - j0)
            while late.M > 1 and late.t_start + (late.M - 1) * late.dt > t_end:   # last sample on or before t_end
                late = Grid(late.t_start, dt, late.M - 1)
            requests.append(Request(chain, model, terms, y_init, t_end, rtol, atol, method, b, window=late,
                                    store=Grid(0.0, dt, M) if store else None, max_wall_s=max_wall_s,
                                    max_steps=max_steps))
    used, why = _backend(backend, model, method)
    raws = _execute(requests, used == "fast", workers=workers)
    settings = dict(method=method, rtol=rtol, atol=atol, periods=periods, discard=discard,
                    samples_per_period=samples_per_period, terms=terms, backend=used, store=bool(store),
                    bound=b)
    if why:
        settings["fallback"] = why
    if lattice:
        return [_finish(_lattice_result(r, raw, dict(settings, y0=_label(start)), periodic_tol), throw)
                for r, raw, start in zip(requests, raws, starts, strict=True)]
    return [_finish(_amplitude_simulation(r, raw, dict(settings, y0=_label(start)), M), throw)
            for r, raw, start in zip(requests, raws, starts, strict=True)]


def _lattice_result(req: Request, raw: Raw, settings: dict[str, Any], periodic_tol: float) -> SimulationResult:
    N = req.chain.N
    resid = float("nan")
    if raw.status is Status.COMPLETED and raw.y_record is not None and np.all(np.isfinite(raw.y_record)):
        resid = float(np.max(np.abs(raw.y - raw.y_record)) / max(float(np.max(np.abs(raw.y))), 1e-300))
    if raw.status in (Status.DIVERGED, Status.FAILED):
        status = raw.status
    else:
        status = Status.CONVERGED if resid < periodic_tol else Status.NOT_CONVERGED
    complete = req.window is not None and raw.n_window == req.window.M and raw.max_abs is not None
    nan_site = np.full(N, np.nan)
    return SimulationResult(
        model=req.model, chain=req.chain, n_steps=raw.n_steps, wall_s=raw.wall_s, y_end=raw.y,
        max_abs_u=np.array(raw.max_abs) if complete and raw.max_abs is not None else nan_site,
        harmonics={h: np.array(raw.harmonics[h]) if complete else nan_site + 0j for h in req.harmonics},
        periodicity_residual=resid, t=raw.t_store, y=raw.y_store,
        status=status, message=raw.message, nfev=raw.nfev, t_end=raw.t, settings=settings)


def _amplitude_simulation(req: Request, raw: Raw, settings: dict[str, Any], M: int) -> SimulationResult:
    if raw.status in (Status.DIVERGED, Status.FAILED):
        status = raw.status
    else:
        eq = make_equation(req.chain, req.model, req.terms)
        ok, _ = SteadyCriterion().met(eq.rhs, raw.t, raw.y, None)
        if ok:
            status = Status.CONVERGED
        elif M < _MIN_LABEL_SAMPLES or raw.power is None:
            status = Status.NOT_CONVERGED
        else:
            status = classify_late(raw.power)
    return SimulationResult(
        model=req.model, chain=req.chain, n_steps=raw.n_steps, wall_s=raw.wall_s, y_end=raw.y,
        t=raw.t_store, y=raw.y_store, status=status, message=raw.message, nfev=raw.nfev, t_end=raw.t,
        settings=settings)


# --- steady states -------------------------------------------------------------------------------
def steady_state(chain: Chain, model: str = "order2", *, A0: Any = "rest", t_max: float | None = None,
                 method: str = "DOP853", rtol: float = RTOL, atol: float = ATOL, terms: str = DEFAULT_TERMS,
                 backend: str = "fast", criterion: SteadyCriterion | None = None,
                 late_samples: int = LATE_SAMPLES, bound: float | None = None,
                 max_steps: int | None = DEFAULT_MAX_STEPS, max_wall_s: float | None = None,
                 throw: bool = False) -> SteadyState:
    """Integrate an amplitude equation until Eq. "critério de regime permanente" holds.

    Parameters
    ----------
    chain : Chain
    model : {"order1", "order2", resonance models}
    A0 : "rest" (default: the lattice at rest, A = -Lambda), "zero", or an explicit A
    t_max : float
        End time if the criterion is never met; default ``defaults.PERIODS`` = 500 forcing
        periods (2 pi / Theta each).
    late_samples : int
        Samples of sum_n |A_n|^2 kept over the last ``defaults.LATE_FRACTION`` = 30 % of
        [0, t_max] to label a run that does not converge (periodic / irregular / not_converged).
    backend : {"fast", "scipy"}
        ``fast`` (default) runs the compiled DOP853 of ``solvers/batched.py`` (same steps as
        scipy's); ``method`` other than DOP853 or a model that is not compiled runs on scipy.
    max_steps, max_wall_s : int or None, float or None
        The run's budget (``failed`` when spent), as :func:`simulate`.
    throw : bool
        Raise :class:`~duffing_lattice.errors.SolverError` unless the run converged.

    Returns
    -------
    SteadyState with status converged, periodic, irregular, not_converged, diverged or failed.
    """
    return steady_states([chain], model, A0s=[A0], t_max=t_max, method=method, rtol=rtol, atol=atol, terms=terms,
                         backend=backend, criterion=criterion, late_samples=late_samples, bound=bound,
                         max_steps=max_steps, max_wall_s=max_wall_s, workers=1, throw=throw)[0]


def steady_states(chains: Sequence[Chain], model: str = "order2", *, A0s: Sequence[Any] | None = None,
                  t_max: float | Sequence[float | None] | None = None, method: str = "DOP853", rtol: float = RTOL, atol: float = ATOL,
                  terms: str = DEFAULT_TERMS, backend: str = "fast", criterion: SteadyCriterion | None = None,
                  late_samples: int = LATE_SAMPLES, bound: float | None = None, workers: int | None = 1,
                  max_steps: int | None = DEFAULT_MAX_STEPS, max_wall_s: float | None = None,
                  throw: bool = False) -> list[SteadyState]:
    """Many amplitude-equation runs to the steady-state criterion, one result per chain.

    On the compiled path the chains are integrated in batches: chains that share N, alpha,
    couplings, sign, eps, Theta and boundary (per-site zeta, mu, K may differ) form one batch
    (:func:`~duffing_lattice.solvers.backends.batch_groups`). The result of each chain equals
    ``steady_state(chain, A0=A0s[i], ...)`` bitwise (lanes of a batch never exchange numbers), and
    ``backend="scipy"`` up to rounding: same steps, same status.

    Parameters
    ----------
    A0s : sequence, optional
        Initial state of each chain ("rest", "zero" or an array); default "rest" for every chain.
    t_max : float or sequence, optional
        One end time for all, or one per chain (trajectories of a batch may end at different
        times). Default: ``defaults.PERIODS`` forcing periods of each chain.
    workers : int or None
        Threads of the compiled path (None: all cores); results do not depend on it.
    Other parameters as :func:`steady_state`. ``wall_s`` of a batched result is the batch's wall
    time divided by the batch size.
    """
    chains = _check_chains(chains)
    if not chains:
        return []
    A0_list = _A0_each(A0s, len(chains))
    t_list = t_max_each(t_max, len(chains), "chain")
    # the batch's post-processing stacks the sites: one run per N, the results in the chains' order
    by_N: dict[int, list[int]] = {}
    for i, c in enumerate(chains):
        by_N.setdefault(c.N, []).append(i)
    out: dict[int, SteadyState] = {}
    for idx in by_N.values():
        run = _steady_runs([chains[i] for i in idx], model, A0s=[A0_list[i] for i in idx],
                           t_max=[t_list[i] for i in idx], method=method, rtol=rtol, atol=atol, terms=terms,
                           backend=backend, criterion=criterion, late_samples=late_samples, bound=bound,
                           workers=workers, max_steps=max_steps, max_wall_s=max_wall_s)
        for j, (i, req, raw, a0) in enumerate(zip(idx, run.requests, run.raws, run.A0s, strict=True)):
            settings = dict(run.settings, t_max=req.t_end, A0=_label(a0))
            out[i] = SteadyState(model=req.model, chain=req.chain, A=run.A[j], n_steps=raw.n_steps,
                                 wall_s=raw.wall_s, u_amplitude=run.u_amplitude[j], E_c=run.E_c[j],
                                 status=run.status[j], message=raw.message, nfev=raw.nfev, t_end=raw.t,
                                 settings=settings)
    return [_finish(out[i], throw) for i in range(len(chains))]     # throw: the first failure in the chains' order


@dataclass(frozen=True)
class SteadyBatch:
    """What :func:`steady_states` computes for chains of one N, before the per-chain result
    objects: the requests, the backends' raw results and the status of each chain, and the
    stacked arrays ``A`` (B, N) complex, ``u_amplitude`` and ``E_c`` (B, N)."""

    requests: list[Request]
    raws: list[Raw]
    A0s: list[Any]
    status: list[Status]
    A: np.ndarray
    u_amplitude: np.ndarray
    E_c: np.ndarray
    settings: dict[str, Any]
    polar: tuple[np.ndarray, np.ndarray] | None = None     # reconstruct.polar(A), where computed


def _steady_runs(chains: list[Chain], model: str, *, A0s: Sequence[Any] | None, t_max: Any, method: str,
                 rtol: float, atol: float, terms: str, backend: str, criterion: SteadyCriterion | None,
                 late_samples: int, bound: float | None, workers: int | None, max_steps: int | None,
                 max_wall_s: float | None) -> SteadyBatch:
    """Validate, integrate and post-process a batch of steady-state runs: :func:`steady_states`
    without the per-chain result objects (:func:`ensemble` stores these arrays); every option
    given, the defaults being steady_states' own."""
    p: Problems = []
    if model not in AMPLITUDE_MODELS:
        p.append(("model", f"steady_state needs an amplitude model {AMPLITUDE_MODELS}, got {model!r}"
                  + close_match(str(model), AMPLITUDE_MODELS)))
    _check_common(p, backend, method, rtol, atol, terms)
    _check_bound(p, bound)
    _check_budget(p, max_steps, max_wall_s)
    if not is_count(late_samples, 1):
        p.append(("late_samples", f"must be an integer >= 1, got {late_samples!r}"))
    if criterion is not None and not isinstance(criterion, SteadyCriterion):
        # a string here raised AttributeError ('str' object has no attribute 'tol_d1')
        p.append(("criterion", f"must be a SteadyCriterion or None, got {criterion!r}"))
    _raise_if(p)
    A0_list = _A0_each(A0s, len(chains))
    t_maxs = t_max_each(t_max, len(chains), "chain")
    crit = criterion or SteadyCriterion()
    b = float(bound if bound is not None else AMPLITUDE_BOUND)
    if model in RESONANCE_MODELS:
        y0s = [make_equation(c, model, terms).initial_state(a0) for c, a0 in zip(chains, A0_list, strict=True)]
    else:
        y0s = initial_amplitude_states(chains, A0_list)
    requests = []
    for c, y0, t_m in zip(chains, y0s, t_maxs, strict=True):
        tm = _t_max(t_m, c)
        t_late = (1.0 - LATE_FRACTION) * tm
        requests.append(Request(c, model, terms, np.asarray(y0, dtype=float), tm, rtol, atol,
                                method, b, criterion=crit, window=Grid(t_late, (tm - t_late) / late_samples,
                                                                      late_samples),
                                max_wall_s=max_wall_s, max_steps=max_steps))
    used, why = _backend(backend, model, method)
    raws = _execute(requests, used == "fast", workers)
    # post-processing for the whole batch at once: the states as A, then u amplitude and E_c
    polar = None
    if model in RESONANCE_MODELS:
        As = np.array([np.asarray(make_equation(r.chain, model, terms).A(raw.y)) for r, raw in
                       zip(requests, raws, strict=True)])
    else:
        N = chains[0].N
        Y = np.concatenate([raw.y for raw in raws]).reshape(len(raws), -1)     # one batch: rows of one length
        As = Y[:, :N] + 1j * Y[:, N:]                                   # AmplitudeEquation.A
        with np.errstate(over="ignore", invalid="ignore"):             # a diverged A: inf / NaN
            polar = reconstruct.polar(As)
    u_amp, E_c = amplitude_observables_batch(As, chains, model, terms, polar=polar)
    settings = dict(method=method, rtol=rtol, atol=atol, terms=terms, backend=used, tol_d1=crit.tol_d1,
                    tol_d2=crit.tol_d2, bound=b)
    if why:
        settings["fallback"] = why
    return SteadyBatch(requests, raws, A0_list, [_steady_status(raw) for raw in raws], As, u_amp, E_c, settings,
                       polar)


def _steady_status(raw: Raw) -> Status:
    """A run that reached t_end without meeting the criterion is labelled from its late window."""
    if raw.status is Status.COMPLETED:
        return classify_late(raw.power if raw.power is not None else np.empty(0))
    return raw.status


# --- ensembles -------------------------------------------------------------------------------------
def ensemble(chains: Sequence[Chain], model: str = "order2", *, backend: str = "fast", workers: int | None = None,
             **options: Any) -> Any:
    """Many independent runs as an xarray Dataset over a ``sample`` dimension.

    Amplitude models run to the steady-state criterion (:func:`steady_states`; its options:
    ``A0s``, ``t_max``, ``rtol``, ``atol``, ``terms``, ...); the lattice runs the paper's protocol
    (:func:`simulate`; its options). Chains in one call share N; chains that cannot share a
    compiled batch are integrated in separate batches, with every option. ``status`` holds the
    integer codes of :class:`~duffing_lattice.status.Status` (CF flag attributes).
    """
    chains = _check_chains(chains)
    if not chains:
        raise ParameterError([("chains", "must contain at least one Chain")])
    Ns = {c.N for c in chains}
    if len(Ns) > 1:
        raise ParameterError([("chains", f"must share N to stack over sites, got N in {sorted(Ns)}")])
    data: dict[str, Any]
    res: Sequence[SimulationResult | SteadyState]
    if model == "lattice":
        kw: dict[str, Any] = dict(method="DOP853", rtol=RTOL, atol=ATOL, periods=PERIODS, discard=DISCARD,
                                  samples_per_period=SAMPLES_PER_PERIOD, y0="rest", store=None, terms=DEFAULT_TERMS,
                                  bound=None, periodic_tol=PERIODIC_TOL, throw=False, max_steps=DEFAULT_MAX_STEPS,
                                  max_wall_s=None)
        unknown = sorted(set(options) - set(kw))
        if unknown:
            raise TypeError(f"ensemble(model='lattice') got unexpected options {unknown}; known: {sorted(kw)}")
        kw.update(options)
        lat = _simulations(chains, "lattice", backend=backend, workers=workers, **kw)
        res = lat
        settings = dict(lat[0].settings)
        data = {"max_abs_u": np.stack([np.asarray(r.max_abs_u) for r in lat]),
                "harmonic_Theta_abs": np.stack([np.abs(r.harmonics[1]) for r in lat]),
                "harmonic_3Theta_abs": np.stack([np.abs(r.harmonics[3]) for r in lat])}
    else:
        sig = _steady_signature()
        known = set(sig.parameters) - {"chains", "model", "backend", "workers"}
        unknown = sorted(set(options) - known)
        if unknown:
            raise TypeError(f"ensemble(model={model!r}) got unexpected options {unknown}; known: {sorted(known)}")
        if not options.get("throw", False):
            # the batch's arrays as they are: no per-chain result objects to build and stack again
            run = steady_batch(chains, model, backend=backend, workers=workers, **options)
            return _ensemble_dataset(_amplitude_data(run.A, run.u_amplitude, run.E_c, run.polar), chains, model,
                                     run.settings, run.status, [raw.t for raw in run.raws],
                                     [raw.nfev for raw in run.raws])
        call = sig.bind(chains, model, backend=backend, workers=workers, **options)
        call.apply_defaults()                  # steady_states' defaults, written there only
        kw = dict(call.arguments)
        res = steady_states(**kw)
        settings = {k: v for k, v in res[0].settings.items() if k not in ("t_max", "A0")}   # per chain
        data = _amplitude_data(np.stack([r.A for r in res]), np.stack([r.u_amplitude for r in res]),
                               np.stack([r.E_c for r in res]))
    return _ensemble_dataset(data, chains, model, settings, [r.status for r in res], [r.t_end for r in res],
                             [r.nfev for r in res])


def steady_batch(chains: Sequence[Chain], model: str = "order2", **options: Any) -> SteadyBatch:
    """:func:`steady_states` of chains of one N as arrays (:class:`SteadyBatch`), for callers
    that store arrays (:func:`ensemble`, the studies): the same integration and numbers, without
    the per-chain result objects. ``options``: steady_states' own, with its defaults; ``throw``
    is not one (a batch's failures are its statuses)."""
    call = _steady_signature().bind(chains, model, **options)
    call.apply_defaults()                      # steady_states' defaults, written there only
    kw = dict(call.arguments)
    if kw.pop("throw"):
        raise ParameterError([("throw", "steady_batch reports failures as statuses; use steady_states(throw=True)")])
    kw["chains"] = _check_chains(kw["chains"])
    if not kw["chains"]:
        raise ParameterError([("chains", "must contain at least one Chain")])
    Ns = {c.N for c in kw["chains"]}
    if len(Ns) > 1:
        raise ParameterError([("chains", f"must share N to stack over sites, got N in {sorted(Ns)}")])
    return _steady_runs(**kw)


@functools.cache
def _steady_signature() -> inspect.Signature:
    """steady_states' signature (its options and defaults, written there only; read once)."""
    return inspect.signature(steady_states)


def _amplitude_data(A: np.ndarray, u_amplitude: np.ndarray, E_c: np.ndarray,
                    polar: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    # |A| = a / 2 and arg A = -gamma exactly (a halving and a negation) where polar(A) is at hand
    A_abs, A_phase = (np.abs(A), np.angle(A)) if polar is None else (0.5 * polar[0], -polar[1])
    return {"A_abs": A_abs, "A_phase": A_phase, "u_amplitude": u_amplitude, "E_c": E_c}


def _ensemble_dataset(data: dict[str, np.ndarray], chains: list[Chain], model: str, settings: dict[str, Any],
                      status: list[Status], t_end: list[float], nfev: list[int]) -> Any:
    """The ensemble's Dataset: per-site observables (sample, site) and per-run status, t_end and
    nfev (sample,), each with its CF attributes (``results.OBSERVABLE_ATTRS``); the run's
    settings (JSON) and the provenance in the Dataset's attributes."""
    import xarray as xr

    variables: dict[str, tuple[tuple[str, ...], np.ndarray, dict[str, Any]]] = {
        name: (("sample", "site"), values, observable_attrs(name)) for name, values in data.items()}
    variables["status"] = (("sample",), np.array([int(s) for s in status], dtype=np.int8), Status.cf_attrs())
    variables["t_end"] = (("sample",), np.array(t_end), observable_attrs("t_end"))
    variables["nfev"] = (("sample",), np.array(nfev), observable_attrs("nfev"))
    ds = xr.Dataset(variables, coords={"sample": np.arange(len(chains)), "site": np.arange(chains[0].N)})
    ds.attrs.update(model=model, backend=str(settings.get("backend", "")),
                    settings=json.dumps(settings, default=str, sort_keys=True), **provenance())
    return ds
