"""One request, two backends: what the public API asks of an integrator, and who answers.

A :class:`Request` says everything about one trajectory: the chain and model, the initial state,
the end time, the tolerances, the divergence bound, whether to stop at the steady-state
criterion (Eq. "critério de regime permanente") and which samples to take (a retained window of
per-site statistics, a late window of sum_n |A_n|^2 for labelling, a stored history). Both
backends take the same request and return the same :class:`Raw` record:

* :func:`run_fast` -- the compiled batched DOP853 (:func:`~duffing_lattice.solvers.batched.integrate_batch`)
  for a group of requests that can share a batch;
* :func:`run_scipy` -- scipy's ``OdeSolver`` stepped by :func:`~duffing_lattice.solvers.reference.integrate`.

Which requests can share a batch is decided once, by :func:`batch_groups`, from the fields that a
batch holds in common (:data:`~duffing_lattice.equations.kernels.SHARED_FIELDS`: N, alpha, the
couplings, sign, boundary; eps, Theta and the per-site arrays may differ, and so may the end time,
the windows' start and step and the record time, which follow Theta) and the request's own
settings; :func:`fast_path_reason`
says why a request cannot run on the compiled path at all (another method, a model that is not
compiled, ``backend="scipy"``). No decision reads an error message.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ..defaults import TOL_D1, TOL_D2
from ..equations.amplitude import make_equation
from ..equations.kernels import SHARED_FIELDS, shared_key
from ..params import Chain
from ..status import Status
from .batched import integrate_batch
from .reference import DEFAULT_MAX_STEPS, Recorder, default_max_steps, UniformSampler, WindowStats, integrate
from .steady import SteadyCriterion

__all__ = ["BACKENDS", "FAST_MODELS", "Grid", "Request", "Raw", "BatchGroup", "batch_key", "batch_groups",
           "fast_path_reason", "run_fast", "run_scipy"]

BACKENDS = ("fast", "scipy")
#: Models the compiled fast path integrates; the others always run on the scipy path.
FAST_MODELS = ("lattice", "order1", "order2")


@dataclass(frozen=True)
class Grid:
    """Uniform sample times t_j = t_start + j dt, j = 0..M-1."""

    t_start: float
    dt: float
    M: int

    def times(self) -> np.ndarray:
        return self.t_start + self.dt * np.arange(self.M)


@dataclass(eq=False)
class Request:
    """One trajectory, as either backend integrates it: built once by the API, read by the
    backends, never changed (a plain dataclass: a frozen one sets its 18 fields one
    ``object.__setattr__`` at a time; 256 requests took 6.5 us each against 1.3 us, about a tenth
    of an order-1 ensemble's post-processing).

    Attributes
    ----------
    chain, model, terms
        The equation (``make_equation(chain, model, terms)``).
    y0 : ndarray (2N,)
        Initial state in the model's layout (validated).
    t_end, rtol, atol, method, bound
        End time, tolerances, integration method, divergence bound on max|y|.
    criterion : SteadyCriterion or None
        Stop when it is met (amplitude models).
    window : Grid or None
        Lattice: running max|u_n| and harmonic sums over it; amplitude models: sum_n |A_n|^2 at
        each sample (the late observable that labels a run that did not converge).
    harmonics : tuple of int
        Harmonics h of Theta summed over the lattice window.
    t_record : float or None
        Also keep the state at this time (lattice periodicity residual).
    store : Grid or None
        Keep the whole state at these times.
    schedule : tuple of (t_k, mu_k) or None
        Piecewise-constant disorder: mu = mu_k from t_k on (``integrate_batch``'s ``schedule``).
    max_wall_s : float or None
        Wall-time budget of the run (``failed`` when spent).
    max_steps : int or None
        Step cap (``failed`` after so many accepted steps; None: no cap).
    """

    chain: Chain
    model: str
    terms: str
    y0: np.ndarray
    t_end: float
    rtol: float
    atol: float
    method: str
    bound: float
    criterion: SteadyCriterion | None = None
    window: Grid | None = None
    harmonics: tuple[int, ...] = (1, 3)
    t_record: float | None = None
    store: Grid | None = None
    schedule: tuple[tuple[float, Any], ...] | None = None
    max_wall_s: float | None = None
    max_steps: int | None = DEFAULT_MAX_STEPS

    def settings_key(self) -> tuple[Any, ...]:
        """What requests of one batch share: not the per-chain parameters, y0, the end time, the
        window's start and step nor the record time (one per trajectory on the compiled path)."""
        return (self.model, self.terms, self.rtol, self.atol, self.method, self.bound, self.criterion,
                None if self.window is None else self.window.M, self.harmonics, self.t_record is None, self.store,
                id(self.schedule) if self.schedule is not None else None, self.max_wall_s, self.max_steps)


@dataclass
class Raw:
    """What a backend returns for one request (the public results are built from it).

    ``status`` is CONVERGED (the criterion stopped the run), COMPLETED (``t_end`` reached),
    DIVERGED or FAILED.
    """

    status: Status
    message: str
    t: float
    y: np.ndarray
    nfev: int
    n_steps: int
    wall_s: float
    backend: str
    max_abs: np.ndarray | None = None
    harmonics: dict[int, np.ndarray] = field(default_factory=dict)
    n_window: int = 0
    power: np.ndarray | None = None
    y_record: np.ndarray | None = None
    t_store: np.ndarray | None = None
    y_store: np.ndarray | None = None


# --- which requests share a batch ------------------------------------------------------------------
def batch_key(chain: Chain) -> tuple[Any, ...]:
    """The batch-wide parameters of a chain: chains with equal keys can share one compiled batch."""
    return shared_key(chain)


@dataclass(frozen=True)
class BatchGroup:
    """Indices of requests that share one batch, and why they are apart from the other groups."""

    indices: tuple[int, ...]
    reason: str


def batch_groups(requests: Sequence[Request]) -> list[BatchGroup]:
    """Split requests into groups that can each share one compiled batch, in order of first index.

    Two requests share a batch when their chains agree in every batch-wide field
    (:data:`SHARED_FIELDS`: eps, Theta and the per-site zeta_eps, mu and K may differ) and their
    settings agree (model, terms, tolerances, number of window samples, bound, stored grid). Each group's ``reason`` names the fields in which
    it differs from the first group ("" for the first group and when there is one group).
    """
    keys: dict[tuple[Any, ...], list[int]] = {}
    for i, r in enumerate(requests):
        keys.setdefault((batch_key(r.chain), r.settings_key()), []).append(i)
    groups = list(keys.values())
    out = []
    first = requests[groups[0][0]] if groups else None
    for idx in groups:
        reason = ""
        if first is not None and idx is not groups[0]:
            r = requests[idx[0]]
            differ = [name for name in SHARED_FIELDS if getattr(r.chain, name) != getattr(first.chain, name)]
            if r.settings_key() != first.settings_key():
                differ.append("settings (model, tolerances, bound, window size or stored grid)")
            reason = "differs from group 0 in " + ", ".join(differ)
        out.append(BatchGroup(tuple(idx), reason))
    return out


def fast_path_reason(backend: str, model: str, method: str) -> str:
    """Why a run goes to the scipy path ("" when the compiled path takes it)."""
    if backend == "scipy":
        return "backend='scipy' was asked for"
    if model not in FAST_MODELS:
        return f"model {model!r} is not compiled (compiled: {', '.join(FAST_MODELS)})"
    if method != "DOP853":
        return f"method {method!r} is not compiled (compiled: DOP853)"
    return ""


# --- the compiled backend --------------------------------------------------------------------------
def _fast_message(status: Status, t: float, bound: float) -> str:
    """The message of a compiled-path run (one per sample: f-strings and identity tests, ~30 % less
    time than a format template looked up by the enum's hash)."""
    if status is Status.CONVERGED:
        return f"steady-state criterion met at t = {t:.6g} (fast path)"
    if status is Status.COMPLETED:
        return "reached the end time (fast path)"
    if status is Status.DIVERGED:
        return f"non-finite state or max|y| exceeded the bound {bound:g} at t = {t:.6g} (fast path)"
    if status is Status.FAILED:
        return f"step size underflow or the step cap (max_steps) at t = {t:.6g} (fast path)"
    return f"{status} (fast path)"


def _batch_status(name: Any) -> Status:
    s = Status.parse(str(name))
    return Status.COMPLETED if s is Status.NOT_CONVERGED else s


def run_fast(requests: Sequence[Request], workers: int | None = 1) -> list[Raw]:
    """Integrate requests that share one batch (one :func:`batch_groups` group) on the compiled path."""
    r0 = requests[0]
    chains = [r.chain for r in requests]
    Y0 = np.concatenate([r.y0 for r in requests]).reshape(len(requests), -1)   # np.stack took 3x as long
    crit = r0.criterion
    window = None
    if r0.window is not None:
        window = (np.array([r.window.t_start for r in requests if r.window is not None]),
                  np.array([r.window.dt for r in requests if r.window is not None]), r0.window.M)
    t_record = None if r0.t_record is None else np.array([r.t_record for r in requests], dtype=float)
    t_eval = None if r0.store is None else r0.store.times()
    res = integrate_batch(r0.model, chains, Y0, np.array([r.t_end for r in requests]), rtol=r0.rtol, atol=r0.atol,
                          steady=crit is not None,
                          steady_tol=(crit.tol_d1, crit.tol_d2) if crit is not None else (TOL_D1, TOL_D2),
                          window=window, harmonics=r0.harmonics, t_record=t_record, t_eval=t_eval,
                          bound=r0.bound, terms=r0.terms, workers=workers, schedule=r0.schedule,
                          max_wall_s=r0.max_wall_s, max_steps=r0.max_steps or np.iinfo(np.int64).max)
    lattice = r0.model == "lattice"
    share = res.wall_s / len(requests)
    # per-trajectory values as Python lists and rows of single copies, read once for the batch
    names = res.status_names
    status_of: dict[int, Status] = {}
    codes = res.status.tolist()
    for b, code in enumerate(codes):
        if code not in status_of:
            status_of[code] = _batch_status(names[b])
    ts, nfevs, steps = res.t.tolist(), res.nfev.tolist(), res.n_accepted.tolist()
    n_windows = res.n_window.tolist() if res.n_window is not None else [0] * len(requests)
    stopped = res.stopped.tolist() if res.stopped is not None else [False] * len(requests)
    ys = np.array(res.y)
    harmonics = {h: res.harmonic(h) for h in r0.harmonics} if window is not None and lattice else {}
    max_abs = np.array(res.max_abs) if window is not None and lattice and res.max_abs is not None else None
    power = window is not None and not lattice and res.window_buffer is not None
    y_record = np.array(res.y_record) if res.y_record is not None else None
    out = []
    for b in range(len(requests)):
        status = status_of[codes[b]]
        t = ts[b]
        n_window = n_windows[b]
        message = _fast_message(status, t, r0.bound)
        if stopped[b]:
            message = f"wall-time budget max_wall_s = {r0.max_wall_s:g} s spent at t = {t:.6g} (fast path)"
        raw = Raw(status=status, message=message, t=t, y=ys[b], nfev=nfevs[b], n_steps=steps[b], wall_s=share,
                  backend="fast", n_window=n_window)
        if window is not None and lattice:
            raw.max_abs = max_abs[b] if max_abs is not None else None
            raw.harmonics = {h: harmonics[h][b] for h in r0.harmonics}
        elif power:
            raw.power = res.window_samples(b)           # a read-only view of the batch's buffer
        if y_record is not None:
            raw.y_record = y_record[b]
        if t_eval is not None and res.samples is not None:
            Y = np.array(res.samples[b])
            filled = int(np.sum(np.all(np.isfinite(Y), axis=1)))
            raw.t_store, raw.y_store = t_eval[:filled], Y[:filled]
        out.append(raw)
    return out


# --- the scipy backend -----------------------------------------------------------------------------
class _WindowPower(UniformSampler):
    """sum_n |A_n|^2 on a uniform grid (the late observable of :func:`~.steady.classify_late`)."""

    def __init__(self, N: int, grid: Grid):
        super().__init__(grid.t_start, grid.dt, grid.M)
        self.N = N
        self.s = np.empty(grid.M)

    def consume(self, t: np.ndarray, Y: np.ndarray) -> None:
        j0 = self.j - t.size if self.j >= t.size else 0
        self.s[j0:j0 + t.size] = np.sum(Y[: self.N] ** 2 + Y[self.N:] ** 2, axis=0)


def run_scipy(req: Request) -> Raw:
    """Integrate one request on the scipy path (:func:`~duffing_lattice.solvers.reference.integrate`)."""
    eq = make_equation(req.chain, req.model, req.terms)
    N = req.chain.N
    lattice = req.model == "lattice"
    stats: WindowStats | None = None
    power: _WindowPower | None = None
    rec: Recorder | None = None
    observers: list[Any] = []
    if req.window is not None and lattice:
        stats = WindowStats(N, req.window.t_start, req.window.dt, req.window.M, req.chain.Theta, req.harmonics,
                            t_ref=req.t_record)
        observers.append(stats)
    elif req.window is not None:
        power = _WindowPower(N, req.window)
        observers.append(power)
    if req.store is not None:
        rec = Recorder(req.y0.size, req.store.t_start, req.store.dt, req.store.M)
        observers.append(rec)
    for ob in observers:
        ob.initial(0.0, req.y0)
    extra = [0]
    stop: Callable[[float, np.ndarray, np.ndarray | None], bool] | None = None
    crit = req.criterion
    rhs = [eq.rhs]
    if crit is not None:
        def stop(t: float, y: np.ndarray, f: np.ndarray | None) -> bool:
            ok, n = crit.met(rhs[0], t, y, f)
            extra[0] += n
            return ok

    # one solve per segment of the mu schedule (scipy restarted at each breakpoint)
    segments = [(req.t_end, req.chain)]
    if req.schedule:
        inside = [(float(tk), mu) for tk, mu in req.schedule if float(tk) < req.t_end]
        ends = [tk for tk, _ in inside] + [req.t_end]
        chains = [req.chain] + [req.chain.replace(mu=np.broadcast_to(np.asarray(mu, float), (N,)).copy())
                                for _, mu in inside]
        segments = list(zip(ends, chains, strict=True))
    t0, y = 0.0, req.y0
    nfev = steps = 0
    wall = 0.0
    for k, (t1, chain) in enumerate(segments):
        fun = eq.rhs if k == 0 else make_equation(chain, req.model, req.terms).rhs
        rhs[0] = fun
        budget = None if req.max_wall_s is None else max(req.max_wall_s - wall, 1e-9)
        limit = default_max_steps(req.method) if req.max_steps == DEFAULT_MAX_STEPS else req.max_steps
        cap = None if limit is None else max(1, limit - steps)
        out = integrate(fun, t0, y, t1, method=req.method, rtol=req.rtol, atol=req.atol, observers=observers,
                        stop=stop, bound=req.bound, max_wall_s=budget, max_steps=cap)
        nfev, steps, wall = nfev + out.nfev, steps + out.n_steps, wall + out.wall_s
        t0, y = out.t, out.y
        if out.status is not Status.COMPLETED:
            break
    raw = Raw(status=out.status, message=out.message, t=out.t, y=out.y, nfev=nfev + extra[0],
              n_steps=steps, wall_s=wall, backend="scipy")
    if stats is not None:
        raw.max_abs = stats.max_abs
        raw.harmonics = {h: stats.harmonic(h) for h in req.harmonics}
        raw.n_window = stats.j
        raw.y_record = stats.y_ref
    if power is not None:
        raw.power = power.s[: power.j]
        raw.n_window = power.j
    if rec is not None:
        raw.t_store, raw.y_store = rec.t[: rec.filled], rec.Y[: rec.filled]
    return raw
