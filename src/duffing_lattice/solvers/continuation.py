"""Numerical continuation of the steady states of the amplitude equations (BifurcationKit-style).

A branch of solutions of the stationary Eq. "soliton" (dA/dt = 0),

    F(y, p) = [Re G; Im G](A, p) = 0,   y = [Re A; Im A] in R^{2N},

is followed in one scalar parameter p of the chain (``Theta``, the disorder ``mu`` at the
disordered site, the forcing ``K``, the couplings ``chi_l`` / ``chi_nl``, the damping ``zeta_eps``
or ``eps``) without time stepping. Two interchangeable methods share one interface:

* ``"natural"``: p steps by +-ds, tangent predictor y + dp dy/dp (J dy/dp = -F_p), Newton at fixed
  p. It stops at a fold (the Jacobian J = F_y becomes singular and p cannot pass).
* ``"arclength"`` (pseudo-arclength, Keller): x = (y, p), tangent predictor x + ds t, Newton
  corrector on the bordered system

      [ J    F_p ] [dy]   [ -F                   ]
      [ t_y' t_p ] [dp] = [ -(t . (x - x_pred))  ]

  which stays regular at simple folds, so the branch passes them and p turns back.

J is the analytic banded Jacobian of :mod:`duffing_lattice.solvers.newton`; F_p is a central
finite difference (two evaluations of G on chains rebuilt with ``Chain.replace``). The step ds
adapts (fields of :class:`ContinuationOptions`): it grows by ``grow`` = 1.5 after a corrector that
converged in <= ``fast_corrector`` = 3 iterations, shrinks by ``shrink`` = 0.7 after a slow one
(>= ``slow_corrector`` = 6) and by ``fail_shrink`` = 0.5 after a failure, between ``ds_min`` and
``ds_max``.

Linear stability of each point is read from the eigenvalues of the real 2N x 2N Jacobian of the
autonomous rotating-frame system dA/dt = i G / 2 (``AmplitudeEquation.rhs``). Between two
consecutive points

* a **fold** (saddle-node) is a sign change of the p-component of the tangent (the parameter
  turns; a real eigenvalue crosses zero there);
* a **Hopf** point is a change of the number of complex eigenvalues with positive real part
  (a complex pair crosses the imaginary axis);
* a **branch point** ("bp") is a real eigenvalue crossing zero without the parameter turning.

The kinds are :class:`SpecialKind` (labels "fold", "hopf", "bp"; integer codes as stored).

Each is located by bisection in arclength (in p for the natural method) and kept, BifurcationKit
style, with the parameter interval it lies in.

Each branch point records small observables (p, max|A|, the reconstructed displacement amplitude
max_t |u| of Eq. "solu_1DOF" and the kinetic energy E_c of Eq. "E_c" at the disordered site, the
number of unstable eigenvalues and the Newton iterations); the full states only on request.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Callable

import numpy as np
import scipy.sparse
import scipy.sparse.linalg

from ..defaults import AMPLITUDE_BOUND, ATOL, DEFAULT_TERMS, PERIODS, RTOL, TERMS
from ..equations import reconstruct
from ..equations.amplitude import AmplitudeEquation
from ..equations.state import join_complex, split_complex
from ..errors import ParameterError
from ..params import Chain, close_match
from ..status import Status
from .batched import integrate_batch
from .newton import as_equation, jacobian, newton_steady, rhs_jacobian
from .results import Result
from .time_results import _max_abs_u

__all__ = ["PARAMETERS", "METHODS", "BRANCH_STATUSES", "ContinuationOptions", "SpecialKind", "SpecialPoint",
           "Branch", "continuation", "parameter_setter", "disordered_site"]

PARAMETERS = ("Theta", "mu", "K", "chi_l", "chi_nl", "zeta_eps", "eps")
METHODS = ("arclength", "natural")
#: How a branch ends: COMPLETED (an end of the interval reached), NOT_CONVERGED (``max_points``
#: reached first; the message says so) or FAILED (no start, or the step fell below ``ds_min``).
BRANCH_STATUSES = (Status.COMPLETED, Status.NOT_CONVERGED, Status.FAILED)
#: Equations (one per parameter value) kept by a continuation problem.
_EQ_CACHE = 8


class SpecialKind(StrEnum):
    """Kinds of special points: the value is the label ("fold", "hopf", "bp"), ``code`` the
    integer a store writes (0, 1, 2; -1 for no point, see :meth:`cf_attrs`)."""

    FOLD = "fold"
    HOPF = "hopf"
    BP = "bp"

    @property
    def label(self) -> str:
        return self.value

    @property
    def code(self) -> int:
        return _KIND_CODES[self]

    @classmethod
    def from_code(cls, code: int) -> SpecialKind:
        return next(k for k, c in _KIND_CODES.items() if c == int(code))

    @property
    def description(self) -> str:
        return {SpecialKind.FOLD: "fold (saddle-node: the parameter turns)",
                SpecialKind.HOPF: "Hopf point (a complex pair crosses the imaginary axis)",
                SpecialKind.BP: "branch point (a real eigenvalue crosses zero, the parameter does not turn)"}[self]

    @classmethod
    def cf_attrs(cls) -> dict[str, Any]:
        """CF flag attributes for a stored special-kind variable (-1: no point)."""
        return {"flag_values": [-1] + [k.code for k in cls],
                "flag_meanings": " ".join(["none"] + [k.label for k in cls]), "long_name": "special point kind"}


_KIND_CODES = {SpecialKind.FOLD: 0, SpecialKind.HOPF: 1, SpecialKind.BP: 2}


# --- parameters ------------------------------------------------------------------------------
def disordered_site(chain: Chain) -> int:
    """The disordered site: :attr:`Chain.disordered_site <duffing_lattice.params.Chain.disordered_site>`
    (the one rule: mu furthest from its median; the centre N // 2 for uniform mu)."""
    return chain.disordered_site


def parameter_setter(chain: Chain, param: str) -> tuple[Callable[[float], Chain], float]:
    """``(set, p0)``: ``set(p)`` is ``chain`` with parameter ``param`` = p, and p0 its current value.

    Parameters
    ----------
    param : {"Theta", "mu", "K", "chi_l", "chi_nl", "zeta_eps", "eps"}
        ``Theta``, ``eps``: the scalar field. ``mu``: mu(n) at :func:`disordered_site` (the
        disorder strength), the other sites unchanged. ``K``, ``zeta_eps``: the per-site profile
        scaled uniformly so that its largest entry (in modulus) equals p. ``chi_l``, ``chi_nl``:
        every coupling order scaled uniformly so that the first order chi^(1) equals p.
    """
    if param not in PARAMETERS:
        raise ParameterError([("param", f"unknown continuation parameter {param!r}; use one of {PARAMETERS}"
                               + close_match(str(param), PARAMETERS))])
    if param in ("Theta", "eps"):
        return (lambda p: chain.replace(**{param: float(p)})), float(getattr(chain, param))
    if param == "mu":
        site = disordered_site(chain)
        base = np.array(chain.mu)

        def set_mu(p: float) -> Chain:
            mu = base.copy()
            mu[site] = p
            return chain.replace(mu=mu)
        return set_mu, float(base[site])
    if param in ("K", "zeta_eps"):
        prof = np.array(getattr(chain, param))
        ref = prof[int(np.argmax(np.abs(prof)))]
        if ref == 0.0:
            raise ParameterError([("param", f"cannot scale {param}: it is zero at every site")])
        shape = prof / ref
        return (lambda p: chain.replace(**{param: shape * float(p)})), float(ref)
    orders = np.array(getattr(chain, param), dtype=float)
    if orders.size == 0 or orders[0] == 0.0:
        raise ParameterError([("param", f"cannot scale {param}: its first order {param}^(1) is zero "
                               "(scaling keeps the ratios between orders)")])
    shape = orders / orders[0]
    return (lambda p: chain.replace(**{param: tuple(shape * float(p))})), float(orders[0])


# --- options and results ---------------------------------------------------------------------
@dataclass(frozen=True)
class ContinuationOptions:
    """Validated settings of :func:`continuation` (one object, as BifurcationKit's ContinuationPar).

    Attributes
    ----------
    ds, ds_min, ds_max : float
        Initial, smallest and largest step (arclength, or |dp| for the natural method), > 0.
        ``ds_min = ds = ds_max`` gives a fixed step (a uniform grid for ``natural``).
    max_points : int
        Largest number of branch points (the start included).
    tol : float
        Corrector convergence: max_n |G_n| <= tol ...
    step_tol : float
        ... and the last correction max|dx| <= step_tol (1 + max|A|).
    max_corrector : int
        Newton iterations per point before the step is declared failed.
    p_weight : float
        Weight of the parameter in the arclength norm ||dx||^2 = ||dy||^2 + p_weight dp^2.
    bisect_tol : float
        Special points are bisected until their bracket is shorter than this (arclength or |dp|).
    detect : bool
        Detect and locate folds, Hopf and branch points.
    save_states, save_eigenvalues : bool
        Keep the complex state A (N,) / the 2N eigenvalues of every point.
    fd_step : float
        Relative step of the central difference for F_p.
    grow, shrink : float
        Step factors after a fast corrector (<= ``fast_corrector`` iterations: ds *= grow > 1) and
        a slow one (>= ``slow_corrector`` iterations: ds *= shrink < 1).
    fast_corrector, slow_corrector : int
    fail_shrink : float
        Step factor after a failed corrector or a tangent that turned too much (< 1).
    min_tangent_cos : float
        Arclength: a step whose new tangent makes a cosine below this with the previous one is
        refined (the branch turned too much for the step).
    max_bisections : int
        Bisection steps per special point.
    max_events : int
        Special points of one kind located between two consecutive branch points.
    start_max_iter : int
        Newton iterations of the polish of the start.
    """

    ds: float = 1e-3
    ds_min: float = 1e-8
    ds_max: float = 5e-2
    max_points: int = 2000
    tol: float = 1e-11
    step_tol: float = 1e-9
    max_corrector: int = 10
    p_weight: float = 1.0
    bisect_tol: float = 1e-9
    detect: bool = True
    save_states: bool = False
    save_eigenvalues: bool = False
    fd_step: float = 1e-6
    grow: float = 1.5
    shrink: float = 0.7
    fast_corrector: int = 3
    slow_corrector: int = 6
    fail_shrink: float = 0.5
    min_tangent_cos: float = 0.5
    max_bisections: int = 80
    max_events: int = 8
    start_max_iter: int = 50

    def __post_init__(self) -> None:
        p = []
        for name in ("ds", "ds_min", "ds_max", "tol", "step_tol", "p_weight", "bisect_tol", "fd_step", "grow",
                     "shrink", "fail_shrink", "min_tangent_cos"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
                p.append((name, f"must be a finite number > 0, got {v!r}"))
        for name, lo in (("max_points", 2), ("max_corrector", 1), ("fast_corrector", 1), ("slow_corrector", 1),
                         ("max_bisections", 1), ("max_events", 1), ("start_max_iter", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
                p.append((name, f"must be an integer >= {lo}, got {v!r}"))
        if not p and not (self.ds_min <= self.ds <= self.ds_max):
            p.append(("ds", f"must satisfy ds_min <= ds <= ds_max, got ds_min={self.ds_min}, ds={self.ds}, "
                            f"ds_max={self.ds_max}"))
        if not p:
            if not self.grow > 1.0:
                p.append(("grow", f"must be > 1, got {self.grow!r}"))
            for name in ("shrink", "fail_shrink", "min_tangent_cos"):
                if not getattr(self, name) < 1.0:
                    p.append((name, f"must be < 1, got {getattr(self, name)!r}"))
            if not self.fast_corrector < self.slow_corrector:
                p.append(("slow_corrector", f"must exceed fast_corrector = {self.fast_corrector}, "
                                            f"got {self.slow_corrector!r}"))
        if p:
            raise ParameterError(p)


@dataclass(frozen=True, eq=False)
class SpecialPoint:
    """A bifurcation located on a branch.

    Attributes
    ----------
    kind : SpecialKind
        FOLD, HOPF or BP (a str enum: equals its label "fold", "hopf", "bp"; ``kind.code`` is its
        stored integer).
    index : int
        It lies between branch points ``index`` and ``index + 1``.
    param : float
        Best estimate of the parameter (fold: the turning point of a Hermite fit of p along the
        arclength; Hopf / bp: linear interpolation of the critical eigenvalue's real part).
    interval : (float, float)
        A parameter interval that contains it: the bracket of the last bisection (for a fold,
        widened around ``param`` by the distance to the bracket ends, since p is extremal there).
    A : complex ndarray (N,)
        State at the end of the bracket nearest the point.
    eigenvalue : complex
        The critical eigenvalue there (real ~ 0 for a fold / bp, +-i omega for a Hopf point).
    bisections : int
    bracket : float
        Final bracket length (arclength or |dp|).
    n_unstable : (int, int)
        Unstable eigenvalues at the two ends of the final bracket (before, after along the branch).
    """

    kind: SpecialKind
    index: int
    param: float
    interval: tuple[float, float]
    A: np.ndarray
    eigenvalue: complex
    bisections: int
    bracket: float
    n_unstable: tuple[int, int] = (0, 0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", SpecialKind(self.kind))
        self.A.setflags(write=False)

    def __repr__(self) -> str:
        return (f"SpecialPoint({self.kind}, param={self.param:.12g}, interval=({self.interval[0]:.12g}, "
                f"{self.interval[1]:.12g}), eigenvalue={self.eigenvalue:.3g}, "
                f"n_unstable={self.n_unstable[0]}->{self.n_unstable[1]})")


@dataclass(frozen=True, eq=False)
class Branch(Result):
    """A continued branch of steady states, stored column by column (read-only arrays of length M).

    Attributes
    ----------
    param : str
        The continuation parameter; ``p`` (M,) its values.
    max_abs_A : (M,)
        max_n |A_n|.
    u_amplitude, E_c : (M,)
        Reconstructed displacement amplitude max_t |u_site(t)| (Eq. "solu_1DOF") and kinetic
        energy (Eq. "E_c") at ``site`` (the disordered site).
    A_site : (M,) complex
        A at ``site``.
    n_unstable : (M,) int
        Eigenvalues of the rhs Jacobian with positive real part (0 = linearly stable).
    n_unstable_complex : (M,) int
        Those of them with nonzero imaginary part.
    iterations : (M,) int
        Newton (corrector) iterations of each point.
    residual : (M,)
        max_n |G_n| at each point.
    ds : (M,)
        Step that produced each point (0 for the start).
    t_p : (M,)
        p-component of the unit tangent (arclength) or dp/ds sign (natural).
    states : (M, N) complex or None; eigenvalues : (M, 2N) complex or None
    special_points : tuple of SpecialPoint
    end_state : (N,) complex or None
        A of the last point (kept even when ``save_states`` is off; None when there is no point).
    options : ContinuationOptions
    wall_s : float
    status : Status
        COMPLETED (an end of the interval was reached), NOT_CONVERGED (``max_points`` reached
        first) or FAILED (see :data:`BRANCH_STATUSES`); ``message`` says why. ``settings`` holds
        ``terms``; ``provenance`` the package version and git revision.
    """

    param: str
    model: str
    method: str
    chain: Chain = field(repr=False)
    site: int
    p: np.ndarray
    max_abs_A: np.ndarray
    u_amplitude: np.ndarray
    E_c: np.ndarray
    A_site: np.ndarray
    n_unstable: np.ndarray
    n_unstable_complex: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    ds: np.ndarray
    t_p: np.ndarray
    states: np.ndarray | None
    eigenvalues: np.ndarray | None
    special_points: tuple[SpecialPoint, ...]
    end_state: np.ndarray | None = field(default=None, repr=False)
    options: ContinuationOptions = field(default_factory=ContinuationOptions, repr=False)
    wall_s: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("p", "max_abs_A", "u_amplitude", "E_c", "A_site", "n_unstable", "n_unstable_complex",
                     "iterations", "residual", "ds", "t_p", "states", "eigenvalues", "end_state"):
            v = getattr(self, name)
            if isinstance(v, np.ndarray):
                v.setflags(write=False)

    def __len__(self) -> int:
        return int(self.p.size)

    @property
    def stable(self) -> np.ndarray:
        return self.n_unstable == 0

    @property
    def folds(self) -> list[SpecialPoint]:
        return [s for s in self.special_points if s.kind is SpecialKind.FOLD]

    @property
    def hopfs(self) -> list[SpecialPoint]:
        return [s for s in self.special_points if s.kind is SpecialKind.HOPF]

    def chain_at(self, p: float) -> Chain:
        """The chain with the continuation parameter set to p."""
        return parameter_setter(self.chain, self.param)[0](p)


# --- the continuation problem ----------------------------------------------------------------
@dataclass
class _Point:
    y: np.ndarray          # (2N,) split layout
    p: float
    t: np.ndarray          # unit tangent (2N + 1,) in the weighted norm (arclength); empty until known
    eig: np.ndarray
    iterations: int
    residual: float
    J: Any                 # sparse Jacobian of F at the point
    Fp: np.ndarray         # dF/dp at the point
    ds: float = 0.0


class _Failed(Exception):
    pass


class _Problem:
    def __init__(self, chain: Chain, param: str, model: str, terms: str | None, opts: ContinuationOptions):
        self.chain = chain
        self.param = param
        self.model = model
        self.terms = terms
        self.opts = opts
        self.set, self.p0 = parameter_setter(chain, param)
        self.N = chain.N
        self._eq_cache: dict[float, AmplitudeEquation] = {}

    def eq(self, p: float) -> AmplitudeEquation:
        e = self._eq_cache.get(p)
        if e is None:
            e = as_equation(self.set(p), self.model, self.terms)
            if len(self._eq_cache) > _EQ_CACHE:
                self._eq_cache.clear()
            self._eq_cache[p] = e
        return e

    def F(self, y: np.ndarray, p: float) -> np.ndarray:
        return split_complex(self.eq(p).G(join_complex(y)))

    def Fp(self, y: np.ndarray, p: float) -> np.ndarray:
        h = self.opts.fd_step * max(1.0, abs(p))
        A = join_complex(y)
        return split_complex(self.set_G(A, p + h) - self.set_G(A, p - h)) / (2.0 * h)

    def set_G(self, A: np.ndarray, p: float) -> np.ndarray:
        return as_equation(self.set(p), self.model, self.terms).G(A)

    def J(self, y: np.ndarray, p: float) -> Any:
        return jacobian(self.eq(p), join_complex(y), sparse=True)

    def eigs(self, J: Any) -> np.ndarray:
        return np.linalg.eigvals(rhs_jacobian(J.toarray()))

    def weights(self) -> np.ndarray:
        w = np.ones(2 * self.N + 1)
        w[-1] = self.opts.p_weight
        return w

    # bordered linear solve ----------------------------------------------------------------
    @staticmethod
    def bordered_solve(J: Any, Fp: np.ndarray, row: np.ndarray, corner: float, rhs: np.ndarray) -> np.ndarray:
        M = scipy.sparse.bmat([[J, scipy.sparse.csc_matrix(Fp[:, None])],
                               [scipy.sparse.csc_matrix(row[None, :]), scipy.sparse.csc_matrix([[corner]])]],
                              format="csc")
        try:
            with np.errstate(all="ignore"):
                z = scipy.sparse.linalg.splu(M).solve(rhs)
        except RuntimeError as exc:
            raise _Failed(f"singular bordered system: {exc}") from None
        if not np.all(np.isfinite(z)):
            raise _Failed("non-finite bordered solve")
        return z

    def tangent(self, J: Any, Fp: np.ndarray, t_ref: np.ndarray) -> np.ndarray:
        """Unit tangent (weighted norm) of the branch, oriented along t_ref."""
        w = self.weights()
        n = 2 * self.N
        rhs = np.zeros(n + 1)
        rhs[-1] = 1.0
        r = w * t_ref
        z = self.bordered_solve(J, Fp, r[:n], r[n], rhs)
        z = z / np.sqrt(np.sum(w * z * z))
        if np.dot(w * z, t_ref) < 0:
            z = -z
        return z

    def converged(self, res: float, step: float, y: np.ndarray) -> bool:
        amp = float(np.max(np.hypot(y[: self.N], y[self.N:])))
        return res <= self.opts.tol and step <= self.opts.step_tol * (1.0 + amp)

    # correctors ---------------------------------------------------------------------------
    def correct_arclength(self, x_a: np.ndarray, t_a: np.ndarray, s: float) -> _Point:
        """Newton on F = 0 and (w t_a) . (x - x_a) = s from the predictor x_a + s t_a."""
        w = self.weights()
        n = 2 * self.N
        x = x_a + s * t_a
        row = w * t_a
        Fp = self.Fp(x[:n], float(x[n]))  # F_p frozen over the corrector (it varies slowly)
        Fv = self.F(x[:n], float(x[n]))
        for it in range(1, self.opts.max_corrector + 1):
            y, p = x[:n], float(x[n])
            J = self.J(y, p)
            rhs = -np.concatenate([Fv, [np.dot(row, x - x_a) - s]])
            dx = self.bordered_solve(J, Fp, row[:n], row[n], rhs)
            x = x + dx
            if not np.all(np.isfinite(x)):
                raise _Failed("non-finite corrector iterate")
            y, p = x[:n], float(x[n])
            Fv = self.F(y, p)
            res = float(np.max(np.abs(join_complex(Fv))))
            if self.converged(res, float(np.max(np.abs(dx))), y):
                return self.finish(y, p, it, res, t_a, s)
        raise _Failed(f"corrector did not converge in {self.opts.max_corrector} iterations")

    def correct_natural(self, y_a: np.ndarray, dydp: np.ndarray, p_a: float, dp: float,
                        t_sign: float) -> _Point:
        """Newton on F(y, p_a + dp) = 0 from the tangent predictor y_a + dp dy/dp."""
        p = p_a + dp
        y = y_a + dp * dydp
        Fv = self.F(y, p)
        for it in range(1, self.opts.max_corrector + 1):
            J = self.J(y, p)
            try:
                with np.errstate(all="ignore"):
                    dy = scipy.sparse.linalg.splu(J).solve(-Fv)
            except RuntimeError as exc:
                raise _Failed(f"singular Jacobian: {exc}") from None
            if not np.all(np.isfinite(dy)):
                raise _Failed("non-finite Newton step")
            y = y + dy
            Fv = self.F(y, p)
            res = float(np.max(np.abs(join_complex(Fv))))
            if self.converged(res, float(np.max(np.abs(dy))), y):
                pt = self.finish(y, p, it, res, None, abs(dp))
                pt.t = np.concatenate([pt_dydp(self, pt), [1.0]]) * t_sign
                return pt
        raise _Failed(f"Newton did not converge in {self.opts.max_corrector} iterations")

    def finish(self, y: np.ndarray, p: float, it: int, res: float, t_ref: np.ndarray | None, s: float) -> _Point:
        J = self.J(y, p)
        Fp = self.Fp(y, p)
        t = self.tangent(J, Fp, t_ref) if t_ref is not None else np.empty(0)
        return _Point(y=y, p=p, t=t, eig=self.eigs(J), iterations=it, residual=res, ds=s, J=J, Fp=Fp)


def pt_dydp(prob: _Problem, pt: _Point) -> np.ndarray:
    """dy/dp = -J^{-1} F_p at a point (natural tangent)."""
    try:
        with np.errstate(all="ignore"):
            v = scipy.sparse.linalg.splu(pt.J).solve(-pt.Fp)
    except RuntimeError as exc:
        raise _Failed(f"singular Jacobian: {exc}") from None
    if not np.all(np.isfinite(v)):
        raise _Failed("singular Jacobian (non-finite dy/dp)")
    return v


def _counts(eig: np.ndarray) -> tuple[int, int]:
    unst = eig.real > 0.0
    return int(np.sum(unst)), int(np.sum(unst & (eig.imag != 0.0)))


# --- the driver --------------------------------------------------------------------------------
def continuation(chain: Chain, param: str, start: float, stop: float, *, model: str = "order2",
                 method: str = "arclength", ds: float | None = None, ds_min: float | None = None,
                 ds_max: float | None = None, max_points: int | None = None, A0: Any = None,
                 terms: str | None = None,
                 options: ContinuationOptions | None = None, throw: bool = False, **option_overrides: Any) -> Branch:
    """Follow a branch of steady states of Eq. "soliton" in one parameter, from ``start`` to ``stop``.

    Parameters
    ----------
    chain : Chain
        The fixed parameters; ``param`` is replaced along the branch (``Chain.replace``).
    param : {"Theta", "mu", "K", "chi_l", "chi_nl", "zeta_eps", "eps"}
        See :func:`parameter_setter` (``mu`` is the disorder strength at the disordered site,
        ``K`` / ``chi_l`` scale every site / order uniformly).
    start, stop : float
        The parameter interval; the branch starts at ``start`` and ends when p leaves
        [min(start, stop), max(start, stop)] (the last point lands exactly on the end it crossed).
    model : {"order1", "order2"}
    method : {"arclength", "natural"}
    ds, ds_min, ds_max : float, optional
        Step control (arclength for "arclength", |dp| for "natural"); defaults 1e-3, 1e-8, 5e-2
        (or those of ``options``).
    max_points : int, optional
        Default 2000 (or that of ``options``).
    A0 : None, "rest", "zero" or array
        The initial guess at ``start``. None: the time-domain steady state from rest (the
        paper's protocol: the compiled DOP853 of :func:`~duffing_lattice.solvers.batched.integrate_batch`
        from A = -Lambda to Eq. "critério de regime permanente", at most ``defaults.PERIODS``
        forcing periods, rtol/atol of ``defaults``), falling back to the lattice at rest
        (A = -Lambda) when it does not converge; then polished by
        :func:`~duffing_lattice.solvers.newton.newton_steady`. Otherwise Newton from A0.
    terms : {"derived", "paper"}, optional
        Coefficients of the order-2 equation (default: the equation's default).
    options : ContinuationOptions, optional
        Every setting in one object; ``option_overrides`` (``tol``, ``bisect_tol``,
        ``save_states``, ...) replace its fields.
    throw : bool
        Raise :class:`~duffing_lattice.errors.SolverError` (with the branch's status and message)
        when the branch does not reach an end of the interval (FAILED or NOT_CONVERGED) instead of
        returning it, as ``steady_state(..., throw=True)`` and ``newton_steady(..., throw=True)`` do.

    Returns
    -------
    Branch
        ``status`` COMPLETED (an end of the interval was reached), NOT_CONVERGED (``max_points``
        reached first) or FAILED (no start, or the step fell below ds_min; ``message`` says
        why). A failed branch keeps the points it had.

    Examples
    --------
    >>> import duffing_lattice as dl
    >>> br = continuation(dl.preset("one-dof-hardening"), "Theta", 0.3405, 0.3420, ds=1e-2)
    >>> [str(f.kind) for f in br.special_points]
    ['fold', 'fold']
    """
    if not isinstance(chain, Chain):
        raise ParameterError([("chain", f"must be a Chain, got {type(chain).__name__}")])
    problems = []
    if model not in ("order1", "order2"):
        problems.append(("model", f"must be 'order1' or 'order2', got {model!r}" + close_match(str(model), ("order1", "order2"))))
    if method not in METHODS:
        problems.append(("method", f"must be one of {METHODS}, got {method!r}" + close_match(str(method), METHODS)))
    for name, v in (("start", start), ("stop", stop)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not np.isfinite(v):
            problems.append((name, f"must be a finite number, got {v!r}"))
    if not problems and start == stop:
        problems.append(("stop", "must differ from start"))
    if terms is not None and terms not in TERMS:
        problems.append(("terms", f"must be one of {TERMS}, got {terms!r}" + close_match(str(terms), TERMS)))
    if not isinstance(throw, (bool, np.bool_)):
        problems.append(("throw", f"must be True or False, got {throw!r}"))
    if options is not None and not isinstance(options, ContinuationOptions):
        problems.append(("options", f"must be a ContinuationOptions, got {type(options).__name__}"))
        options = None
    # the step options too, so that one error names every bad option of the call
    base = options or ContinuationOptions()
    fields = {k: v for k, v in dict(ds=ds, ds_min=ds_min, ds_max=ds_max, max_points=max_points).items()
              if v is not None}
    known = ContinuationOptions.__dataclass_fields__
    problems += [(k, "unknown continuation option" + close_match(k, known)) for k in option_overrides if k not in known]
    try:
        opts = ContinuationOptions(**{**base.__dict__, **fields,
                                      **{k: v for k, v in option_overrides.items() if k in known}})
    except ParameterError as exc:
        problems += exc.problems
    if problems:
        raise ParameterError(problems)
    setter, _ = parameter_setter(chain, param)
    c0 = setter(float(start))  # validates the parameter value at the start (e.g. Theta > 0)
    c1 = setter(float(stop))
    for c in (c0, c1):
        c.check_amplitude_chain()
    prob = _Problem(chain, param, model, terms, opts)
    branch = _run(prob, float(start), float(stop), A0, method)
    if throw:
        branch.raise_for_status()
    return branch


def _start_state(prob: _Problem, p: float, A0: Any) -> tuple[np.ndarray | None, str]:
    eq = prob.eq(p)
    msg = ""
    guess = A0
    if A0 is None:
        # The lower-level integrator, not the time-domain API: the same run as steady_state(chain)
        # (the same steps, so the same start), without climbing to the API layer.
        t_max = PERIODS * 2.0 * np.pi / eq.chain.Theta
        r0 = integrate_batch(prob.model, [eq.chain], "rest", t_max, rtol=RTOL, atol=ATOL, steady=True,
                             bound=AMPLITUDE_BOUND, terms=eq.terms, workers=1)
        status = Status.parse(str(r0.status_names[0]))
        if status is Status.CONVERGED:
            guess = join_complex(np.array(r0.y[0]))
            msg = "start from the time-domain steady state"
        else:
            guess = "rest"
            msg = f"time-domain start was {status}; Newton from rest"
    r = newton_steady(eq, A0=guess, tol=prob.opts.tol, step_tol=prob.opts.step_tol,
                      max_iter=prob.opts.start_max_iter)
    if not r.converged:
        return None, f"{msg}; start Newton {r.status}: {r.message}"
    return split_complex(r.A), msg


def _run(prob: _Problem, start: float, stop: float, A0: Any, method: str) -> Branch:
    t_wall = time.perf_counter()
    opts = prob.opts
    n = 2 * prob.N
    lo, hi = min(start, stop), max(start, stop)
    direction = 1.0 if stop > start else -1.0
    site = disordered_site(prob.chain)
    rec = _Recorder(prob, site)
    specials: list[SpecialPoint] = []

    def result(status: Status, message: str) -> Branch:
        return rec.branch(method, specials, status, message, time.perf_counter() - t_wall)

    y0, msg0 = _start_state(prob, start, A0)
    if y0 is None:
        return result(Status.FAILED, msg0)
    try:
        J = prob.J(y0, start)
        Fp = prob.Fp(y0, start)
        first = _Point(y=y0, p=start, t=np.empty(0), eig=prob.eigs(J), iterations=0,
                       residual=float(np.max(np.abs(join_complex(prob.F(y0, start))))), J=J, Fp=Fp)
        dydp = pt_dydp(prob, first)
        t0 = np.concatenate([dydp, [1.0]]) * direction
        if method == "arclength":
            t0 = t0 / np.sqrt(np.sum(prob.weights() * t0 * t0))
            first.t = prob.tangent(J, Fp, t0)
        else:
            first.t = t0
    except _Failed as exc:
        return result(Status.FAILED, f"singular Jacobian at the start: {exc}")
    rec.add(first)
    cur = first
    ds = opts.ds
    status, message = Status.NOT_CONVERGED, f"max_points = {opts.max_points} reached before the end of the interval"
    while len(rec) < opts.max_points:
        try:
            if method == "arclength":
                new = prob.correct_arclength(np.concatenate([cur.y, [cur.p]]), cur.t, ds)
            else:
                dp = direction * ds
                if (cur.p + dp - stop) * direction > -1e-9 * ds:
                    dp = stop - cur.p                   # land on the end of the interval exactly
                new = prob.correct_natural(cur.y, cur.t[:n] * direction, cur.p, dp, direction)
        except _Failed as exc:
            ds *= opts.fail_shrink
            if ds < opts.ds_min:
                status, message = Status.FAILED, (f"step fell below ds_min = {opts.ds_min} at p = {cur.p:.12g} "
                                             f"({exc}){'; a fold stops natural continuation' if method == 'natural' else ''}")
                break
            continue
        if method == "arclength" and np.dot(prob.weights() * new.t, cur.t) < opts.min_tangent_cos and ds > opts.ds_min:
            ds = max(opts.fail_shrink * ds, opts.ds_min)  # the tangent turned too much: refine
            continue
        ended = not (lo < new.p < hi)
        if not (lo <= new.p <= hi):
            bound = hi if new.p > hi else lo
            land = _land(prob, cur, new, bound)
            if land is not None:
                new = land
        if opts.detect:
            specials.extend(_detect(prob, cur, new, len(rec) - 1, method, direction))
        rec.add(new)
        cur = new
        if ended:
            status = Status.COMPLETED
            message = f"reached p = {cur.p:.12g} ({'stop' if np.isclose(cur.p, stop, rtol=0, atol=1e-12 * max(1, abs(stop))) else 'start'} end)"
            break
        if new.iterations <= opts.fast_corrector:
            ds = min(ds * opts.grow, opts.ds_max)
        elif new.iterations >= opts.slow_corrector:
            ds = max(ds * opts.shrink, opts.ds_min)
    return result(status, message)


def _land(prob: _Problem, a: _Point, b: _Point, bound: float) -> _Point | None:
    """The point at p = bound between a (inside) and b (outside), by Newton at fixed p (arclength;
    the natural method lands on the end by its last step)."""
    f = (bound - a.p) / (b.p - a.p)
    y = a.y + f * (b.y - a.y)
    eq = prob.eq(bound)
    r = newton_steady(eq, A0=join_complex(y), tol=prob.opts.tol, step_tol=prob.opts.step_tol,
                      max_iter=prob.opts.max_corrector, damped=False)
    if not r.converged:
        return None
    yb = split_complex(r.A)
    J = prob.J(yb, bound)
    Fp = prob.Fp(yb, bound)
    pt = _Point(y=yb, p=bound, t=b.t, eig=prob.eigs(J), iterations=r.iterations, residual=r.residual,
                ds=b.ds * f, J=J, Fp=Fp)
    try:
        pt.t = prob.tangent(J, Fp, b.t)
    except _Failed:
        pass
    return pt


# --- special points ----------------------------------------------------------------------------
def _detect(prob: _Problem, a: _Point, b: _Point, index: int, method: str, direction: float) -> list[SpecialPoint]:
    """Folds, Hopf and branch points between consecutive points a and b, located by bisection."""
    out = []
    ra, ca = _counts(a.eig)
    rb, cb = _counts(b.eig)
    fold = method == "arclength" and np.sign(a.t[-1]) != np.sign(b.t[-1]) and a.t[-1] != 0.0
    d_real, d_cplx = (rb - cb) - (ra - ca), cb - ca
    s_fold, d_fold = np.inf, 0
    if fold:
        sp, s_fold, (plo, phi) = _locate(prob, a, b, index, SpecialKind.FOLD, method, direction)
        if sp is not None:
            out.append(sp)
            d_fold = (_counts(phi.eig)[0] - _counts(phi.eig)[1]) - (_counts(plo.eig)[0] - _counts(plo.eig)[1])
    if d_cplx != 0 and d_cplx != -d_real:
        out.extend(_locate_all(prob, a, b, index, SpecialKind.HOPF, method, direction))
    elif d_real - d_fold != 0 and d_real != -d_cplx:
        # a real eigenvalue crossing other than the fold's own: a branch point
        def ind(pt: _Point, s: float) -> int:
            r, c = _counts(pt.eig)
            return r - c - (d_fold if s >= s_fold else 0)
        out.extend(_locate_all(prob, a, b, index, SpecialKind.BP, method, direction, indicator=ind))
    return out


Indicator = Callable[[_Point, float], int]


def _locate_all(prob: _Problem, a: _Point, b: _Point, index: int, kind: SpecialKind, method: str,
                direction: float, indicator: Indicator | None = None) -> list[SpecialPoint]:
    """Every crossing of ``kind`` between a and b (at most ``max_events``): bisect to the first,
    then go on from there."""
    out = []
    lo_pt, s0 = a, 0.0
    for _ in range(prob.opts.max_events):
        sp, s_hi, (plo, phi) = _locate(prob, a, b, index, kind, method, direction, indicator=indicator,
                                       s_start=s0, p_start=lo_pt)
        if sp is None:
            break
        out.append(sp)
        if phi is b:
            break
        lo_pt, s0 = phi, s_hi
    return out


def _indicator(kind: SpecialKind, pt: _Point) -> int:
    if kind == "fold":
        return int(np.sign(pt.t[-1]))
    r, c = _counts(pt.eig)
    return c if kind == "hopf" else r - c


def _critical(kind: SpecialKind, eig: np.ndarray) -> complex:
    if kind == "hopf":
        cand = eig[eig.imag > 0]
        if cand.size == 0:
            cand = eig
    else:
        cand = eig[eig.imag == 0]
        if cand.size == 0:
            cand = eig
    return complex(cand[np.argmin(np.abs(cand.real))])


def _locate(prob: _Problem, a: _Point, b: _Point, index: int, kind: SpecialKind, method: str,
            direction: float, indicator: Indicator | None = None, s_start: float = 0.0,
            p_start: _Point | None = None) -> tuple[SpecialPoint | None, float, tuple[_Point, _Point]]:
    """Bisection between a and b (arclength along a's tangent, or p) on the indicator of ``kind``,
    from the bracket end ``s_start`` (the point ``p_start``, default a).

    Returns (SpecialPoint or None, upper bracket end s, (lower point, upper point)).
    """
    n = 2 * prob.N
    opts = prob.opts
    x_a = np.concatenate([a.y, [a.p]])
    if method == "arclength":
        w = prob.weights()
        s_b = float(np.dot(w * a.t, np.concatenate([b.y, [b.p]]) - x_a))
    else:
        s_b = abs(b.p - a.p)
    dydp_a = a.t[:n] * direction
    ind = indicator or (lambda pt, s: _indicator(kind, pt))

    def at(s: float) -> _Point:
        if method == "arclength":
            return prob.correct_arclength(x_a, a.t, s)
        return prob.correct_natural(a.y, dydp_a, a.p, direction * s, direction)

    start_pt = a if p_start is None else p_start
    ia = ind(start_pt, s_start)
    if ind(b, s_b) == ia:
        return None, s_b, (start_pt, b)
    lo, hi = s_start, s_b
    plo, phi = start_pt, b
    it = 0
    while hi - lo > opts.bisect_tol and it < opts.max_bisections:
        mid = 0.5 * (lo + hi)
        try:
            pm = at(mid)
        except _Failed:
            break
        it += 1
        if ind(pm, mid) == ia:
            lo, plo = mid, pm
        else:
            hi, phi = mid, pm
    if kind == "fold":
        ta, tb = plo.t[-1], phi.t[-1]
        near = plo if abs(ta) < abs(tb) else phi
        p_star = _fold_estimate(plo, phi, lo, hi)
        # the bracket ends, and the uncertainty of p from the corrector tolerance (|dp| ~ tol / |F_p|)
        floor = 10.0 * opts.tol / max(float(np.max(np.abs(near_fp(plo, phi)))), 1e-300) + 4e-16 * abs(p_star)
        rad = max(abs(plo.p - p_star), abs(phi.p - p_star), floor)
        interval = (min(plo.p, phi.p, p_star) - rad, max(plo.p, phi.p, p_star) + rad)
    else:
        ea, eb = _critical(kind, plo.eig), _critical(kind, phi.eig)
        if eb.real != ea.real:
            f = min(max(-ea.real / (eb.real - ea.real), 0.0), 1.0)
        else:
            f = 0.5
        p_star = plo.p + f * (phi.p - plo.p)
        interval = (min(plo.p, phi.p), max(plo.p, phi.p))
        near = plo if abs(ea.real) < abs(eb.real) else phi
    sp = SpecialPoint(kind=kind, index=index, param=float(p_star), interval=(float(interval[0]), float(interval[1])),
                      A=join_complex(near.y), eigenvalue=_critical(kind, near.eig), bisections=it,
                      bracket=float(hi - lo), n_unstable=(_counts(plo.eig)[0], _counts(phi.eig)[0]))
    return sp, hi, (plo, phi)


def near_fp(a: _Point, b: _Point) -> np.ndarray:
    return a.Fp if a.Fp.size else b.Fp


def _fold_estimate(plo: _Point, phi: _Point, lo: float, hi: float) -> float:
    """Extremum of the cubic Hermite interpolant of p(s) on [lo, hi] (dp/ds = t_p), the fold's p."""
    h = hi - lo
    if h <= 0:
        return plo.p
    p0, p1 = plo.p, phi.p
    m0, m1 = plo.t[-1] * h, phi.t[-1] * h   # derivatives in the unit variable u in [0, 1]
    # p(u) = h00 p0 + h10 m0 + h01 p1 + h11 m1; p'(u) = a u^2 + b u + c
    a = 6 * p0 + 3 * m0 - 6 * p1 + 3 * m1
    b = -6 * p0 - 4 * m0 + 6 * p1 - 2 * m1
    c = m0
    roots = np.roots([a, b, c]) if abs(a) > 1e-300 else (np.array([-c / b]) if b != 0 else np.array([0.5]))
    roots = roots[np.isreal(roots)].real
    roots = roots[(roots >= -0.5) & (roots <= 1.5)]
    if roots.size == 0:
        return p0 if abs(m0) < abs(m1) else p1
    u = roots[np.argmin(np.abs(roots - 0.5))]
    h00 = 2 * u**3 - 3 * u**2 + 1
    h10 = u**3 - 2 * u**2 + u
    h01 = -2 * u**3 + 3 * u**2
    h11 = u**3 - u**2
    return float(h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1)


# --- recording -----------------------------------------------------------------------------------
class _Recorder:
    def __init__(self, prob: _Problem, site: int):
        self.prob = prob
        self.site = site
        self.cols: dict[str, list[Any]] = {k: [] for k in ("p", "max_abs_A", "u_amplitude", "E_c", "A_site", "n_unstable",
                                                      "n_unstable_complex", "iterations", "residual", "ds", "t_p")}
        self.states: list[np.ndarray] = []
        self.eigs: list[np.ndarray] = []
        self.last: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.cols["p"])

    def add(self, pt: _Point) -> None:
        prob, k = self.prob, self.site
        A = join_complex(pt.y)
        chain = prob.eq(pt.p).chain
        terms = prob.eq(pt.p).terms
        co = reconstruct.harmonics(A, chain, order=1, terms=terms)
        # the compiled form of reconstruct.amplitude that the steady states' observables use (the
        # same method, equal to it to 1e-13): 86 us against 731 us a point, side by side
        u = _max_abs_u(np.array([v[k:k + 1] for v in co.values()]), np.array([float(h) for h in co]))[0]
        Ec = reconstruct.kinetic_energy(A, chain, terms)[k]
        r, c = _counts(pt.eig)
        for key, val in (("p", pt.p), ("max_abs_A", float(np.max(np.abs(A)))), ("u_amplitude", float(u)),
                         ("E_c", float(Ec)), ("A_site", complex(A[k])), ("n_unstable", r),
                         ("n_unstable_complex", c), ("iterations", pt.iterations), ("residual", pt.residual),
                         ("ds", pt.ds), ("t_p", float(pt.t[-1]) if pt.t.size else np.nan)):
            self.cols[key].append(val)
        if prob.opts.save_states:
            self.states.append(A)
        if prob.opts.save_eigenvalues:
            self.eigs.append(pt.eig)
        self.last = A

    def branch(self, method: str, specials: list[SpecialPoint], status: Status, message: str, wall: float) -> Branch:
        c = self.cols
        prob = self.prob
        dtypes = {"n_unstable": int, "n_unstable_complex": int, "iterations": int, "A_site": complex}
        arrs: dict[str, Any] = {k: np.array(v, dtype=dtypes.get(k, float)) for k, v in c.items()}
        for v in arrs.values():
            v.setflags(write=False)
        N = prob.N
        states = np.array(self.states).reshape(-1, N) if prob.opts.save_states else None
        eigs = np.array(self.eigs).reshape(-1, 2 * N) if prob.opts.save_eigenvalues else None
        terms = prob.terms or DEFAULT_TERMS
        return Branch(param=prob.param, model=prob.model, method=method, chain=prob.chain, site=self.site,
                      states=states, eigenvalues=eigs, special_points=tuple(specials),
                      end_state=None if self.last is None else np.array(self.last), options=prob.opts,
                      wall_s=wall, status=status, message=message, settings=dict(terms=terms), **arrs)
