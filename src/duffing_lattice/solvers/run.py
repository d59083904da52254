"""``simulate`` and ``steady_state``: one function per task, one result object each.

Both take a :class:`~duffing_lattice.params.Chain` and a model name (``lattice``, ``order1``,
``order2``) and return immutable results carrying the run's status, counters and settings.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..equations import reconstruct
from ..equations.amplitude import RESONANCE_MODELS, make_equation
from ..params import Chain, ParameterError, close_match
from .reference import Recorder, UniformSampler, WindowStats, check_method, check_tolerances, integrate
from .steady import SteadyCriterion, classify_late

BACKENDS = ("fast", "scipy")
#: Models the compiled fast path integrates; the others always run on the scipy path.
FAST_MODELS = ("lattice", "order1", "order2")
MODELS = ("lattice", "order1", "order2") + RESONANCE_MODELS

#: Default divergence bounds on max|y| (dimensionless): far above any weakly nonlinear state.
LATTICE_BOUND = 1e3
AMPLITUDE_BOUND = 1e2


def _check_backend(backend: str) -> None:
    if backend not in BACKENDS:
        raise ParameterError([("backend", f"unknown backend {backend!r}; available: {BACKENDS}"
                               + close_match(str(backend), BACKENDS))])


def _use_fast(backend: str, model: str, method: str) -> bool:
    """The compiled path when asked for and able (DOP853, a compiled model), else scipy."""
    return backend == "fast" and model in FAST_MODELS and method == "DOP853"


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
             y0: Any = "rest", store: bool | None = None, terms: str = "derived", backend: str = "fast",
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
    backend : {"fast", "scipy"}
        ``fast`` (default): the compiled batched DOP853 (``solvers/batched.py``), which takes the
        same steps as scipy's DOP853; other methods and models not compiled run on ``scipy``.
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
    # Stored lattice samples (2N x samples) are kept on the scipy path only.
    fast = _use_fast(backend, model, method) and not (model == "lattice" and store)
    settings["backend"] = "fast" if fast else "scipy"
    if fast:
        return _simulate_fast(chain, model, eq, y_init, t_end, T, dt, periods, discard, samples_per_period,
                              rtol, atol, terms, bound, periodic_tol, settings)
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


def _fast_message(name: str, t: float, bound: float) -> str:
    return {"converged": f"steady-state criterion met at t = {t:.6g}",
            "not_converged": "reached the end time",
            "diverged": f"non-finite state or max|y| exceeded the bound {bound:g} at t = {t:.6g}",
            "failed": f"step size underflow or max_steps at t = {t:.6g}"}.get(name, name) + " (fast path)"


def _simulate_fast(chain, model, eq, y_init, t_end, T, dt, periods, discard, spp, rtol, atol, terms, bound,
                   periodic_tol, settings) -> SimulationResult:
    from .batched import integrate_batch
    nan_site = np.full(chain.N, np.nan)
    if model == "lattice":
        M = int(round((periods - discard) * spp))
        r = integrate_batch("lattice", [chain], y_init[None], t_end, rtol=rtol, atol=atol,
                            window=(discard * T, dt, M), harmonics=(1, 3), t_record=t_end - T, bound=bound,
                            workers=1)
        name = r.status_names[0]
        status = name if name in ("diverged", "failed") else None
        resid = float(r.periodicity_residual[0]) if name == "not_converged" else np.nan
        if status is None:
            status = "converged" if resid < periodic_tol else "not_converged"
        complete = int(r.n_window[0]) == M
        return SimulationResult(
            model=model, chain=chain, status=status, message=_fast_message(name, float(r.t[0]), bound or LATTICE_BOUND),
            t_end=float(r.t[0]),
            nfev=int(r.nfev[0]), n_steps=int(r.n_accepted[0] + r.n_rejected[0]), wall_s=r.wall_s, settings=settings,
            max_abs_u=np.array(r.max_abs[0]) if complete else nan_site,
            harmonics={h: np.array(r.harmonic(h)[0]) if complete else nan_site + 0j for h in (1, 3)},
            periodicity_residual=resid)
    M = int(np.floor(periods * spp)) + 1
    t_eval = np.arange(M) * dt
    r = integrate_batch(model, [chain], y_init[None], t_end, rtol=rtol, atol=atol, t_eval=t_eval, bound=bound,
                        terms=terms, workers=1)
    Y = np.array(r.samples[0])
    filled = int(np.sum(np.all(np.isfinite(Y), axis=1)))
    Y = Y[:filled]
    name = r.status_names[0]
    status = name if name in ("diverged", "failed") else "not_converged"
    if status == "not_converged":
        ok, _ = SteadyCriterion().met(eq.rhs, float(r.t[0]), np.array(r.y[0]), None)
        status = "converged" if ok else _late_label(Y, chain.N)
    return SimulationResult(model=model, chain=chain, status=status,
                            message=_fast_message(name, float(r.t[0]), bound or AMPLITUDE_BOUND),
                            t_end=float(r.t[0]), nfev=int(r.nfev[0]), n_steps=int(r.n_accepted[0] + r.n_rejected[0]),
                            wall_s=r.wall_s, settings=settings, t=t_eval[:filled], y=Y)


def _late_label(Y: np.ndarray, N: int, fraction: float = 0.3) -> str:
    """Recurrence label from the last ``fraction`` of a stored amplitude history."""
    if Y.shape[0] < 16:
        return "not_converged"
    late = Y[int((1.0 - fraction) * Y.shape[0]):]
    s = np.sum(late[:, :N] ** 2 + late[:, N:] ** 2, axis=1)
    return classify_late(s)


def steady_state(chain: Chain, model: str = "order2", *, A0: Any = "rest", t_max: float | None = None,
                 method: str = "DOP853", rtol: float = 1e-6, atol: float = 1e-8, terms: str = "derived",
                 backend: str = "fast", criterion: SteadyCriterion | None = None,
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

    backend : {"fast", "scipy"}
        ``fast`` (default) runs the compiled DOP853 of ``solvers/batched.py`` (same steps as
        scipy's); ``method`` other than DOP853 or a model that is not compiled runs on scipy.

    Returns
    -------
    SteadyState with status "converged", "periodic", "irregular", "not_converged", "diverged"
    or "failed".
    """
    if _use_fast(backend, model, method):
        return steady_states([chain], model, A0s=[A0], t_max=t_max, rtol=rtol, atol=atol, terms=terms,
                             criterion=criterion, late_samples=late_samples, bound=bound)[0]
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


def steady_states(chains, model: str = "order2", *, A0s=None, t_max: float | None = None, rtol: float = 1e-6,
                  atol: float = 1e-8, terms: str = "derived", criterion: SteadyCriterion | None = None,
                  late_samples: int = 4000, bound: float | None = None, workers: int | None = 1) -> list[SteadyState]:
    """Many amplitude-equation runs to the steady-state criterion at once on the compiled path.

    All chains must share N, alpha, couplings, sign, eps, Theta and boundary (per-site zeta, mu,
    K may differ). The result of each equals ``steady_state(chain, backend="scipy")`` up to
    rounding: same steps, same status.
    """
    from .batched import integrate_batch
    chains = list(chains)
    if not chains:
        return []
    if model not in ("order1", "order2"):
        raise ParameterError([("model", f"the fast path integrates order1 and order2, got {model!r}")])
    crit = criterion or SteadyCriterion()
    eqs = [make_equation(c, model, terms) for c in chains]
    A0s = A0s if A0s is not None else ["rest"] * len(chains)
    y0 = np.stack([eq.initial_state(a) for eq, a in zip(eqs, A0s)])
    c0 = chains[0]
    if t_max is None:
        t_max = 500 * 2.0 * np.pi / c0.Theta
    if not isinstance(t_max, (int, float)) or not np.isfinite(t_max) or t_max <= 0:
        raise ParameterError([("t_max", f"must be a finite number > 0, got {t_max!r}")])
    t_late = 0.7 * t_max
    r = integrate_batch(model, chains, y0, t_max, rtol=rtol, atol=atol, steady=True,
                        steady_tol=(crit.tol_d1, crit.tol_d2), window=(t_late, (t_max - t_late) / late_samples, late_samples),
                        bound=bound, terms=terms, workers=workers)
    labels = r.labels()
    out = []
    for b, (c, eq) in enumerate(zip(chains, eqs)):
        A = eq.A(np.array(r.y[b]))
        finite = bool(np.all(np.isfinite(A)))
        coeffs = reconstruct.harmonics(A, c, order=1, terms=terms) if finite else None
        settings = dict(method="DOP853", rtol=rtol, atol=atol, t_max=t_max,
                        A0=A0s[b] if isinstance(A0s[b], str) else "explicit", terms=terms, backend="fast",
                        tol_d1=crit.tol_d1, tol_d2=crit.tol_d2)
        out.append(SteadyState(
            model=model, chain=c, status=str(labels[b]),
            message=_fast_message(str(r.status_names[b]), float(r.t[b]), bound or AMPLITUDE_BOUND), A=A,
            t_end=float(r.t[b]), nfev=int(r.nfev[b]), n_steps=int(r.n_accepted[b] + r.n_rejected[b]),
            wall_s=r.wall_s / len(chains), settings=settings,
            u_amplitude=reconstruct.amplitude(coeffs, c.Theta) if finite else np.full(c.N, np.nan),
            E_c=reconstruct.kinetic_energy(A, c, terms) if finite else np.full(c.N, np.nan)))
    return out


def ensemble(chains, model: str = "order2", *, backend: str = "fast", workers: int | None = None, **options):
    """Many independent runs as an xarray Dataset over a ``sample`` dimension.

    Amplitude models run to the steady-state criterion (options of :func:`steady_state`:
    ``A0s``, ``t_max``, ``rtol``, ``atol``, ``terms``...); the lattice runs the paper's protocol
    (options of :func:`simulate`). Chains in one call share N (and, on the fast path for the
    amplitude models, couplings, sign, eps, Theta and boundary).
    """
    import xarray as xr
    chains = list(chains)
    _check_backend(backend)
    if model == "lattice":
        res = [simulate(c, "lattice", backend=backend, **options) for c in chains]
        data = {"max_abs_u": (("sample", "site"), np.stack([r.max_abs_u for r in res])),
                "harmonic_Theta_abs": (("sample", "site"), np.stack([np.abs(r.harmonics[1]) for r in res])),
                "harmonic_3Theta_abs": (("sample", "site"), np.stack([np.abs(r.harmonics[3]) for r in res]))}
    else:
        if backend == "fast" and model in FAST_MODELS:
            try:
                res = steady_states(chains, model, workers=workers, **options)
            except ParameterError as exc:
                if not any(name == "chains" or "differ" in msg for name, msg in exc.problems):
                    raise
                res = [steady_state(c, model, backend="fast", **{k: v for k, v in options.items() if k != "A0s"})
                       for c in chains]
        else:
            A0s = options.pop("A0s", None)
            res = [steady_state(c, model, backend=backend, A0=(A0s[i] if A0s is not None else "rest"), **options)
                   for i, c in enumerate(chains)]
        data = {"A_abs": (("sample", "site"), np.stack([r.A_abs for r in res])),
                "A_phase": (("sample", "site"), np.stack([np.angle(r.A) for r in res])),
                "u_amplitude": (("sample", "site"), np.stack([r.u_amplitude for r in res])),
                "E_c": (("sample", "site"), np.stack([r.E_c for r in res]))}
    data["status"] = (("sample",), np.array([r.status for r in res]))
    data["t_end"] = (("sample",), np.array([r.t_end for r in res]))
    data["nfev"] = (("sample",), np.array([r.nfev for r in res]))
    ds = xr.Dataset(data, coords={"sample": np.arange(len(chains)), "site": np.arange(chains[0].N)})
    ds.attrs.update(model=model, backend=backend)
    return ds
