"""``simulate`` and ``steady_state``: one function per task, one result object each.

Both take a :class:`~duffing_lattice.params.Chain` and a model name (``lattice``, ``order1``,
``order2``) and return immutable results carrying the run's status, counters and settings.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..equations import reconstruct
from ..equations.amplitude import RESONANCE_MODELS, AmplitudeEquation, make_equation
from ..params import Chain, ParameterError, close_match
from .reference import Recorder, UniformSampler, WindowStats, check_method, check_tolerances, integrate
from .steady import SteadyCriterion, classify_late

BACKENDS = ("scipy",)
MODELS = ("lattice", "order1", "order2") + RESONANCE_MODELS

#: Default divergence bounds on max|y| (dimensionless): far above any weakly nonlinear state.
LATTICE_BOUND = 1e3
AMPLITUDE_BOUND = 1e2


def _check_backend(backend: str) -> None:
    if backend not in BACKENDS:
        raise ParameterError([("backend", f"unknown backend {backend!r}; available: {BACKENDS}"
                               + close_match(str(backend), BACKENDS))])


def _check_protocol(periods, discard, samples_per_period) -> None:
    p = []
    if not isinstance(periods, (int, float)) or not np.isfinite(periods) or periods <= 0:
        p.append(("periods", f"must be > 0, got {periods!r}"))
    if not isinstance(discard, (int, float)) or not np.isfinite(discard) or discard < 0 or (
            isinstance(periods, (int, float)) and discard >= periods):
        p.append(("discard", f"must satisfy 0 <= discard < periods, got {discard!r}"))
    if isinstance(samples_per_period, bool) or not isinstance(samples_per_period, int) or samples_per_period < 4:
        p.append(("samples_per_period", f"must be an integer >= 4, got {samples_per_period!r}"))
    if p:
        raise ParameterError(p)


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """A time integration of one model.

    For the lattice, per-site results over the retained window: ``max_abs_u`` (N,),
    ``harmonics[h]`` complex (N,) with u_n ~ Re(c_h e^{i h Theta t}), and
    ``periodicity_residual`` = max|y(t_end) - y(t_end - T)| / max|y(t_end)|.
    For the amplitude models, the time history ``t`` (M,) and ``A`` (M, N) on a uniform grid.
    """

    model: str
    chain: Chain
    status: str
    message: str
    t_end: float
    nfev: int
    n_steps: int
    wall_s: float
    settings: dict[str, Any]
    max_abs_u: np.ndarray | None = None
    harmonics: dict[int, np.ndarray] = field(default_factory=dict)
    periodicity_residual: float = np.nan
    t: np.ndarray | None = None
    y: np.ndarray | None = None

    @property
    def A(self) -> np.ndarray | None:
        """Complex amplitude history (M, N) for the amplitude models."""
        if self.model == "lattice" or self.y is None:
            return None
        N = self.chain.N
        return self.y[:, :N] + 1j * self.y[:, N:]

    @property
    def u(self) -> np.ndarray | None:
        """Displacement history (M, N) when samples were stored for the lattice."""
        if self.model != "lattice" or self.y is None:
            return None
        return self.y[:, : self.chain.N]


@dataclass(frozen=True, eq=False)
class SteadyState:
    """The end of an amplitude-equation run from a stated initial state.

    ``A`` complex (N,), ``u_amplitude`` = max_t |u_n(t)| of the reconstruction (Eq. "solu_1DOF"),
    ``E_c`` the kinetic energy of Eq. "E_c" per site.
    """

    model: str
    chain: Chain
    status: str
    message: str
    A: np.ndarray
    t_end: float
    nfev: int
    n_steps: int
    wall_s: float
    settings: dict[str, Any]
    u_amplitude: np.ndarray
    E_c: np.ndarray

    @property
    def A_abs(self) -> np.ndarray:
        return np.abs(self.A)

    @property
    def converged(self) -> bool:
        return self.status == "converged"


def simulate(chain: Chain, model: str = "lattice", *, method: str = "DOP853", rtol: float = 1e-6,
             atol: float = 1e-8, periods: float = 500, discard: float = 200, samples_per_period: int = 1000,
             y0: Any = "rest", store: bool | None = None, terms: str = "derived", backend: str = "scipy",
             bound: float | None = None, periodic_tol: float = 1e-3) -> SimulationResult:
    """Integrate a model from its initial state over ``periods`` forcing periods T = 2 pi / Theta.

    Parameters
    ----------
    chain : Chain
    model : {"lattice", "order1", "order2"}
    method : {"DOP853", "RK45", "LSODA", "Radau", "BDF"}
    periods, discard, samples_per_period
        The paper's protocol: 500 periods, the first 200 discarded, 1000 samples per period
        in the retained window (lattice). For the amplitude models the history is stored at
        ``samples_per_period`` points per forcing period over the whole run.
    y0 : "rest", "zero" (amplitude models) or an explicit state
    periodic_tol : float
        A lattice run is ``converged`` when its state repeats over the last forcing period to
        this relative tolerance (``periodicity_residual``), else ``not_converged``.
    store : bool
        Keep the lattice samples of the retained window (memory 2N x samples). Default: no for the
        lattice, yes for the amplitude models.
    """
    _check_backend(backend)
    check_method(method)
    check_tolerances(rtol, atol)
    _check_protocol(periods, discard, samples_per_period)
    eq = make_equation(chain, model, terms)
    T = 2.0 * np.pi / chain.Theta
    t_end = periods * T
    y_init = eq.initial_state(y0)
    settings = dict(method=method, rtol=rtol, atol=atol, periods=periods, discard=discard,
                    samples_per_period=samples_per_period, terms=terms, backend=backend)
    dt = T / samples_per_period
    if model == "lattice":
        M = int(round((periods - discard) * samples_per_period))
        stats = WindowStats(chain.N, discard * T, dt, M, chain.Theta, (1, 3), t_ref=t_end - T)
        observers = [stats]
        rec = None
        if store:
            rec = Recorder(eq.n_state, discard * T, dt, M)
            observers.append(rec)
        for ob in observers:
            ob.initial(0.0, y_init)
        out = integrate(eq.rhs, 0.0, y_init, t_end, method=method, rtol=rtol, atol=atol,
                        observers=observers, bound=bound or LATTICE_BOUND)
        resid = np.nan
        if stats.y_ref is not None and out.reason == "t_end":
            resid = float(np.max(np.abs(out.y - stats.y_ref)) / max(np.max(np.abs(out.y)), 1e-300))
        status = out.reason if out.reason in ("diverged", "failed") else (
            "converged" if resid < periodic_tol else "not_converged")
        complete = stats.j == M
        nan_site = np.full(chain.N, np.nan)
        return SimulationResult(
            model=model, chain=chain, status=status, message=out.message, t_end=out.t, nfev=out.nfev,
            n_steps=out.n_steps, wall_s=out.wall_s, settings=settings, max_abs_u=stats.max_abs if complete else nan_site,
            harmonics={h: stats.harmonic(h) if complete else nan_site + 0j for h in (1, 3)},
            periodicity_residual=resid,
            t=None if rec is None else rec.t[: rec.filled], y=None if rec is None else rec.Y[: rec.filled])
    M = int(np.floor(periods * samples_per_period)) + 1
    rec = Recorder(eq.n_state, 0.0, dt, M) if store is not False else None
    observers = [rec] if rec is not None else []
    for ob in observers:
        ob.initial(0.0, y_init)
    out = integrate(eq.rhs, 0.0, y_init, t_end, method=method, rtol=rtol, atol=atol,
                    observers=observers, bound=bound or AMPLITUDE_BOUND)
    status = {"t_end": "not_converged", "diverged": "diverged", "failed": "failed"}.get(out.reason, "not_converged")
    if status == "not_converged" and rec is not None:
        crit = SteadyCriterion()
        ok, _ = crit.met(eq.rhs, out.t, out.y, None)
        status = "converged" if ok else _late_label(rec.Y[: rec.filled], chain.N)
    return SimulationResult(
        model=model, chain=chain, status=status, message=out.message, t_end=out.t, nfev=out.nfev,
        n_steps=out.n_steps, wall_s=out.wall_s, settings=settings,
        t=None if rec is None else rec.t[: rec.filled], y=None if rec is None else rec.Y[: rec.filled])


def _late_label(Y: np.ndarray, N: int, fraction: float = 0.3) -> str:
    """Recurrence label from the last ``fraction`` of a stored amplitude history."""
    if Y.shape[0] < 16:
        return "not_converged"
    late = Y[int((1.0 - fraction) * Y.shape[0]):]
    s = np.sum(late[:, :N] ** 2 + late[:, N:] ** 2, axis=1)
    return classify_late(s)


def steady_state(chain: Chain, model: str = "order2", *, A0: Any = "rest", t_max: float | None = None,
                 method: str = "DOP853", rtol: float = 1e-6, atol: float = 1e-8, terms: str = "derived",
                 backend: str = "scipy", criterion: SteadyCriterion | None = None,
                 late_samples: int = 4000, bound: float | None = None) -> SteadyState:
    """Integrate an amplitude equation until Eq. "critério de regime permanente" holds.

    Parameters
    ----------
    chain : Chain
    model : {"order1", "order2"}
    A0 : "rest" (default: the lattice at rest, A = -Lambda), "zero", or an explicit A
    t_max : float
        End time if the criterion is never met; default 500 forcing periods (2 pi / Theta each).
    late_samples : int
        Samples of sum_n |A_n|^2 kept over the last 30 % of [0, t_max] to label a run that does
        not converge (periodic / irregular / not_converged).

    Returns
    -------
    SteadyState with status "converged", "periodic", "irregular", "not_converged", "diverged"
    or "failed".
    """
    _check_backend(backend)
    if model not in ("order1", "order2") + RESONANCE_MODELS:
        raise ParameterError([("model", f"steady_state needs an amplitude model (order1, order2, "
                               f"{', '.join(RESONANCE_MODELS)}), got {model!r}")])
    check_method(method)
    check_tolerances(rtol, atol)
    eq = make_equation(chain, model, terms)
    if t_max is None:
        t_max = 500 * 2.0 * np.pi / chain.Theta
    if not isinstance(t_max, (int, float)) or not np.isfinite(t_max) or t_max <= 0:
        raise ParameterError([("t_max", f"must be a finite number > 0, got {t_max!r}")])
    crit = criterion or SteadyCriterion()
    y_init = eq.initial_state(A0)
    extra = [0]

    def stop(t, y, f):
        ok, n = crit.met(eq.rhs, t, y, f)
        extra[0] += n
        return ok

    t_late = 0.7 * t_max
    late = _LateObservable(chain.N, t_late, (t_max - t_late) / late_samples, late_samples)
    out = integrate(eq.rhs, 0.0, y_init, t_max, method=method, rtol=rtol, atol=atol,
                    observers=[late], stop=stop, bound=bound or AMPLITUDE_BOUND)
    if out.reason == "stop":
        status = "converged"
    elif out.reason in ("diverged", "failed"):
        status = out.reason
    else:
        status = classify_late(late.s[: late.j])
    A = eq.A(out.y)
    finite = np.all(np.isfinite(A))
    if model in RESONANCE_MODELS:
        u_amp, E_c = _frequency_dict_amplitude(eq.harmonics(A), chain.N) if finite else (np.full(chain.N, np.nan),) * 2
    else:
        coeffs = reconstruct.harmonics(A, chain, order=1, terms=terms)
        u_amp = reconstruct.amplitude(coeffs, chain.Theta) if finite else np.full(chain.N, np.nan)
        E_c = reconstruct.kinetic_energy(A, chain, terms) if finite else np.full(chain.N, np.nan)
    settings = dict(method=method, rtol=rtol, atol=atol, t_max=t_max, A0=A0 if isinstance(A0, str) else "explicit",
                    terms=terms, backend=backend, tol_d1=crit.tol_d1, tol_d2=crit.tol_d2)
    return SteadyState(
        model=model, chain=chain, status=status, message=out.message, A=A, t_end=out.t,
        nfev=out.nfev + extra[0], n_steps=out.n_steps, wall_s=out.wall_s, settings=settings,
        u_amplitude=u_amp, E_c=E_c)


def _frequency_dict_amplitude(coeffs: dict, N: int, samples: int = 2048):
    """max_t |u_n| and int (du/dt)^2 over the common period of u ~ sum_w Re(c_w e^{i w t})."""
    w_min = min(coeffs)
    T = 2.0 * np.pi / w_min
    t = np.arange(samples) * (T / samples)
    u = sum(np.real(np.multiply.outer(np.asarray(c), np.exp(1j * w * t))) for w, c in coeffs.items())
    E = sum(0.5 * T * w**2 * np.abs(np.asarray(c)) ** 2 for w, c in coeffs.items())
    return np.max(np.abs(np.reshape(u, (N, samples))), axis=1), np.broadcast_to(E, (N,)).astype(float)


class _LateObservable(UniformSampler):
    """sum_n |A_n|^2 on a uniform grid of the late run (for :func:`classify_late`)."""

    def __init__(self, N: int, t_start: float, dt: float, M: int):
        super().__init__(t_start, dt, M)
        self.N = N
        self.s = np.empty(M)

    def consume(self, t: np.ndarray, Y: np.ndarray) -> None:
        j0 = self.j - t.size
        self.s[j0:self.j] = np.sum(Y[: self.N] ** 2 + Y[self.N:] ** 2, axis=0)
