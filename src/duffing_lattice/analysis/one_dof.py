"""The isolated Duffing oscillator in the superharmonic regime (the paper's Section 3).

The 1-DOF system is Eq. "Eq mec normalizada" without coupling and disorder (mu = 0):

    u'' + u + eps (2 zeta_eps u' +- u^3) = -K cos(Theta t).

Its order-2 reduced (amplitude) equation is Eq. "soliton" for N = 1. With the polar form of
Eq. "polar", A = a e^{-i gamma} / 2, the steady state (dA/dt = 0) splits into Eqs. "seno_fase"
and "coseno_fase",

    sin(gamma) = (Z X - V W - V Y + X a eps sigma) / (W^2 + X^2 - Y^2),
    cos(gamma) = (-V X - (Z + a eps sigma)(W - Y)) / (W^2 + X^2 - Y^2),

with V, W, X, Y, Z of the Appendix table "auxiliares_sen_coseno". The amplitude a solves
sin^2 + cos^2 = 1. Because V and Z + a eps sigma are odd in a while W, X, Y are even, clearing
the denominator gives a polynomial of degree 7 in b = a^2,

    P(b) = b [S(b)^2 + C(b)^2] - D(b)^2 = 0,

    S = X z - v (W + Y),   C = v X + z (W - Y),   D = W^2 + X^2 - Y^2,

where V = a v(b) and Z + a eps sigma = a z(b); then sin(gamma) = a S / D and
cos(gamma) = -a C / D. Every real positive root b gives one steady state (a = sqrt(b)).
The displacement follows from Eq. "solu_1DOF" (mu = 0),

    u(t) = a cos(3 Theta t - gamma) + (2 Lambda + eps Pi_2) cos(Theta t) + eps Pi_1 sin(Theta t),

with Pi_1, Pi_2 of the Appendix table "tabela Ec".

Besides the roots of physical size, the truncated order-2 equation of the hardening oscillator
has two more real roots at a ~ 23 (eps a^2 ~ 5), produced by the quintic term
-15 |A|^4 A / 8: they solve the reduced equation but lie far outside the weakly nonlinear
ordering the expansion assumes. :func:`frequency_response` returns them unless ``a_max`` is
given.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
import numpy.typing as npt
from numpy.polynomial import Polynomial
from scipy.optimize import brentq

from ..cases import preset
from ..defaults import ATOL, DISCARD, PERIODS, RTOL, SAMPLES_PER_PERIOD
from ..equations.amplitude import AmplitudeEquation
from ..equations.reconstruct import Pi_1, Pi_2, Real, amplitude
from ..params import Chain, ParameterError, PhysicalParameters, check_amplitude_Theta
from ..solvers.run import simulations
from ..status import Status

__all__ = [
    "V", "W", "X", "Y", "Z", "sin_gamma", "cos_gamma", "Pi_1", "Pi_2",
    "displacement", "displacement_amplitude", "amplitude_polynomial", "response_roots",
    "finite_difference_jacobian", "FrequencyResponse", "frequency_response", "find_folds",
    "fold_refined_grid", "fold_points",
    "ValidationPoint", "validate_points", "analytic_initial_state",
]

FloatArray = npt.NDArray[np.float64]

#: Relative size of the imaginary part below which a root of P(b) counts as real.
REAL_ROOT_RTOL = 1e-9
#: A conjugate pair closer to the real axis than this (relative) may be two real roots that
#: rounding pushed off it near a fold; the sign of P about its midpoint decides.
NEAR_REAL_RTOL = 1e-3
#: Newton polishing steps of a real root (it converges in a few; the rest is a margin).
POLISH_STEPS = 30
#: Doublings of the bracket half-width around a near-real pair's midpoint.
BRACKET_DOUBLINGS = 60
#: Roots closer than this (relative) are one root found twice.
DUPLICATE_RTOL = 1e-11


# --- Appendix table "auxiliares_sen_coseno" --------------------------------------------------
def V(a: Real, Lambda: float, zeta_eps: float, Theta: float, sigma: float, eps: float,
      sign: int) -> Real:
    """V = a eps zeta_eps (+-3 a^2 eps - 8) / 8  (table "auxiliares_sen_coseno", row V).

    ``Lambda``, ``Theta`` and ``sigma`` are accepted for a uniform signature and unused.
    """
    return a * eps * zeta_eps * (sign * 3.0 * a**2 * eps - 8.0) / 8.0


def W(a: Real, Lambda: float, zeta_eps: float, Theta: float, sigma: float, eps: float,
      sign: int) -> Real:
    """W = 3 Lambda^5 eps^2 (Theta^2 - 7) / (2 (Theta^2 - 1))
    + 3 Lambda^3 eps^2 a^2 (Theta^2 - 19) / (8 (Theta^2 - 1))
    +- Lambda^3 (eps^2 sigma - 2 eps) / 2   (table "auxiliares_sen_coseno", row W).
    """
    d = Theta**2 - 1.0
    return (3.0 * Lambda**5 * eps**2 * (Theta**2 - 7.0) / (2.0 * d)
            + 3.0 * Lambda**3 * eps**2 * a**2 * (Theta**2 - 19.0) / (8.0 * d)
            + sign * Lambda**3 * (eps**2 * sigma - 2.0 * eps) / 2.0)


def X(a: Real, Lambda: float, zeta_eps: float, Theta: float, sigma: float, eps: float,
      sign: int) -> Real:
    """X = +- Lambda^3 eps^2 zeta_eps (-Theta^2 - 12 Theta + 1) / (2 (Theta^2 - 1))
    (table "auxiliares_sen_coseno", row X; independent of a).
    """
    return (sign * Lambda**3 * eps**2 * zeta_eps * (-Theta**2 - 12.0 * Theta + 1.0)
            / (2.0 * (Theta**2 - 1.0))) + 0.0 * a


def Y(a: Real, Lambda: float, zeta_eps: float, Theta: float, sigma: float, eps: float,
      sign: int) -> Real:
    """Y = -3 a^2 Lambda^3 eps^2 (Theta^2 - 3 Theta + 18) / (16 Theta (Theta - 3))
    (table "auxiliares_sen_coseno", row Y).
    """
    return (-3.0 * a**2 * Lambda**3 * eps**2 * (Theta**2 - 3.0 * Theta + 18.0)
            / (16.0 * Theta * (Theta - 3.0)))


def Z(a: Real, Lambda: float, zeta_eps: float, Theta: float, sigma: float, eps: float,
      sign: int) -> Real:
    """Z = 15 a^5 eps^2 / 256 +- 3 eps a (-a^2 - 8 Lambda^2) / 8
    + 9 eps^2 a^3 Lambda^2 (Theta^4 - 22 Theta^2 + 69) / (8 (Theta^2 - 9)(Theta^2 - 1))
    + 9 eps^2 a Lambda^4 (2 Theta^2 - 11) / (4 (Theta^2 - 1)) + eps^2 zeta_eps^2 a / 2
    (table "auxiliares_sen_coseno", row Z).
    """
    d = Theta**2 - 1.0
    return (15.0 * a**5 * eps**2 / 256.0
            + sign * 3.0 * eps * a * (-a**2 - 8.0 * Lambda**2) / 8.0
            + 9.0 * eps**2 * a**3 * Lambda**2 * (Theta**4 - 22.0 * Theta**2 + 69.0)
            / (8.0 * (Theta**2 - 9.0) * d)
            + 9.0 * eps**2 * a * Lambda**4 * (2.0 * Theta**2 - 11.0) / (4.0 * d)
            + eps**2 * zeta_eps**2 * a / 2.0)


def sin_gamma(a: Real, Lambda: float, zeta_eps: float, Theta: float, sigma: float, eps: float,
              sign: int) -> Real:
    """sin(gamma) of Eq. "seno_fase": (Z X - V W - V Y + X a eps sigma) / (W^2 + X^2 - Y^2)."""
    args = (a, Lambda, zeta_eps, Theta, sigma, eps, sign)
    v, w, x, y, z = V(*args), W(*args), X(*args), Y(*args), Z(*args)
    return (z * x - v * w - v * y + x * a * eps * sigma) / (w**2 + x**2 - y**2)


def cos_gamma(a: Real, Lambda: float, zeta_eps: float, Theta: float, sigma: float, eps: float,
              sign: int) -> Real:
    """cos(gamma) of Eq. "coseno_fase": (-V X - (Z + a eps sigma)(W - Y)) / (W^2 + X^2 - Y^2)."""
    args = (a, Lambda, zeta_eps, Theta, sigma, eps, sign)
    v, w, x, y, z = V(*args), W(*args), X(*args), Y(*args), Z(*args)
    return (-v * x - (z + a * eps * sigma) * (w - y)) / (w**2 + x**2 - y**2)


# --- Eq. "solu_1DOF" (Pi_1, Pi_2 of table "tabela Ec" live in equations/reconstruct.py) --------
def _u_coefficients(a: Real, gamma: Real, Lambda: float, zeta_eps: float, Theta: float, eps: float,
                    sign: int) -> tuple[Real, Real]:
    """(c1, s1): u = a cos(3 Theta t - gamma) + c1 cos(Theta t) + s1 sin(Theta t), mu = 0."""
    c1 = 2.0 * Lambda + eps * Pi_2(a, gamma, Lambda, 0.0, Theta, sign)
    s1 = eps * Pi_1(a, gamma, Lambda, zeta_eps, Theta, sign)
    return c1, s1


def displacement(t: Real, a: Real, gamma: Real, Lambda: float, zeta_eps: float, Theta: float, eps: float,
                 sign: int) -> Real:
    """u(t) of Eq. "solu_1DOF" with mu = 0, non-resonant terms (NRT) dropped:

    u = a cos(3 Theta t - gamma) + (2 Lambda + eps Pi_2) cos(Theta t) + eps Pi_1 sin(Theta t).
    """
    c1, s1 = _u_coefficients(a, gamma, Lambda, zeta_eps, Theta, eps, sign)
    return a * np.cos(3.0 * Theta * t - gamma) + c1 * np.cos(Theta * t) + s1 * np.sin(Theta * t)


def displacement_amplitude(a: npt.ArrayLike, gamma: npt.ArrayLike, Lambda: float, zeta_eps: float, Theta: float,
                           eps: float, sign: int, n_grid: int = 2048) -> FloatArray:
    """max_t |u(t)| of Eq. "solu_1DOF" over one forcing period 2 pi / Theta.

    The package's one max|u| (:func:`duffing_lattice.equations.reconstruct.amplitude`: ``n_grid``
    samples, then Newton on u'(t) = 0) applied to each steady state. ``a`` and ``gamma`` may be
    arrays (NaN entries give NaN).
    """
    aa = np.asarray(a, dtype=float)
    gg = np.asarray(gamma, dtype=float)
    shape = np.broadcast(aa, gg).shape
    aa, gg = np.broadcast_to(aa, shape).ravel(), np.broadcast_to(gg, shape).ravel()
    c1, s1 = _u_coefficients(aa, gg, Lambda, zeta_eps, Theta, eps, sign)
    # a cos(3 Theta t - gamma) = Re(a e^{-i gamma} e^{3 i Theta t}); c1 cos + s1 sin = Re((c1 - i s1) e^{i Theta t})
    coeffs = {1: np.asarray(c1 - 1j * s1), 3: aa * np.exp(-1j * gg)}
    return amplitude(coeffs, Theta, samples=n_grid).reshape(shape)


# --- the amplitude polynomial ----------------------------------------------------------------
@dataclass(frozen=True)
class _Pieces:
    """Polynomials in b = a^2: V = a v(b), Z + a eps sigma = a z(b), W(b), Y(b), constant X."""

    v: Polynomial
    z: Polynomial
    W: Polynomial
    Y: Polynomial
    X: float

    @property
    def S(self) -> Polynomial:
        return self.X * self.z - self.v * (self.W + self.Y)

    @property
    def C(self) -> Polynomial:
        return self.v * self.X + self.z * (self.W - self.Y)

    @property
    def D(self) -> Polynomial:
        return self.W**2 + self.X**2 - self.Y**2


def _pieces(Lambda: float, zeta_eps: float, Theta: float, sigma: float, eps: float, sign: int) -> _Pieces:
    """The rows of table "auxiliares_sen_coseno" as exact polynomials in b = a^2.

    The coefficients are read off the functions V..Z themselves (each is a polynomial in a of
    known parity and degree), so they cannot drift from the table's transcription.
    """
    args = (Lambda, zeta_eps, Theta, sigma, eps, sign)
    nodes = np.array([0.5, 1.0, 1.5])      # a values; the fit is exact (interpolation)

    Row = Callable[..., Any]

    def even(f: Row, deg: int) -> Polynomial:   # f(a) = p(a^2), deg in b
        aa = nodes[: deg + 1]
        return Polynomial.fit(aa**2, f(aa, *args), deg, domain=[-1, 1], window=[-1, 1])

    def odd(f: Row, deg: int) -> Polynomial:    # f(a) = a p(a^2)
        aa = nodes[: deg + 1]
        return Polynomial.fit(aa**2, f(aa, *args) / aa, deg, domain=[-1, 1], window=[-1, 1])

    def zprime(a: Real, *p: Any) -> Real:
        return Z(a, *p) + a * eps * sigma

    return _Pieces(v=odd(V, 1), z=odd(zprime, 2), W=even(W, 1), Y=even(Y, 1),
                   X=float(X(0.0, *args)))


def amplitude_polynomial(Lambda: float, zeta_eps: float, Theta: float, sigma: float, eps: float,
                         sign: int) -> Polynomial:
    """P(b), b = a^2, whose positive roots are the steady amplitudes: sin^2 + cos^2 = 1 of
    Eqs. "seno_fase" and "coseno_fase" with the denominator W^2 + X^2 - Y^2 cleared.

    P(b) = b [S^2 + C^2] - D^2, degree 7 (a^2 factors out of the numerators since V and
    Z + a eps sigma are odd in a).
    """
    p = _pieces(Lambda, zeta_eps, Theta, sigma, eps, sign)
    return Polynomial([0.0, 1.0]) * (p.S**2 + p.C**2) - p.D**2


def _real_positive_roots(pc: _Pieces) -> FloatArray:
    """All real positive roots b of P(b), robust near folds (near-double roots)."""
    S, C, D = pc.S, pc.C, pc.D
    P = Polynomial([0.0, 1.0]) * (S**2 + C**2) - D**2
    dP, d2P = P.deriv(), P.deriv(2)

    def f(b: float) -> float:
        return b * (S(b) ** 2 + C(b) ** 2) - D(b) ** 2

    def polish(b: float) -> float:
        for _ in range(POLISH_STEPS):
            g = dP(b)
            if g == 0.0:
                break
            step = f(b) / g
            b = b - step
            if abs(step) <= 1e-15 * abs(b):
                break
        return b

    def bracket_root(lo: float, hi: float) -> float:
        return float(brentq(f, lo, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200))   # scipy's floor

    z = [complex(r) for r in P.roots()]
    found: list[float] = []
    for r in z:
        mag = abs(r)
        if mag == 0.0 or r.real <= 0.0:
            continue
        im = abs(r.imag)
        if im <= REAL_ROOT_RTOL * mag:
            b = polish(r.real)
            if b > 0.0:
                found.append(b)
        elif im <= NEAR_REAL_RTOL * mag and r.imag > 0.0:
            # A near-real conjugate pair: two close real roots if P changes sign about its
            # midpoint (P(m) and P''(m) of opposite signs), else a genuinely complex pair.
            m = r.real
            fm, cm = f(m), d2P(m)
            if fm * cm < 0.0:
                h = im
                lo = m
                for _ in range(BRACKET_DOUBLINGS):
                    lo = m - h
                    if f(lo) * fm < 0.0:
                        break
                    h *= 2.0
                hi = m
                h = im
                for _ in range(BRACKET_DOUBLINGS):
                    hi = m + h
                    if f(hi) * fm < 0.0:
                        break
                    h *= 2.0
                if lo > 0.0 and f(lo) * fm < 0.0:
                    found.append(bracket_root(lo, m))
                if f(hi) * fm < 0.0:
                    found.append(bracket_root(m, hi))
    found.sort()
    out: list[float] = []
    for b in found:
        if not out or abs(b - out[-1]) > DUPLICATE_RTOL * max(abs(b), 1e-300):
            out.append(b)
    return np.array(out)


def _one_dof_chain(chain_or_params: Any) -> Chain:
    """A validated 1-DOF chain (N = 1, mu = 0) from a Chain, PhysicalParameters or preset name."""
    if isinstance(chain_or_params, str):
        chain = preset(chain_or_params)
    elif isinstance(chain_or_params, PhysicalParameters):
        chain = chain_or_params.to_chain()
    elif isinstance(chain_or_params, Chain):
        chain = chain_or_params
    else:
        raise ParameterError([("chain", f"must be a Chain, PhysicalParameters or preset name, "
                               f"got {type(chain_or_params).__name__}")])
    problems = []
    if chain.N != 1:
        problems.append(("N", f"the 1-DOF analysis needs N = 1, got N = {chain.N}"))
    if np.any(chain.mu != 0.0):
        problems.append(("mu", "the 1-DOF formulas of table 'auxiliares_sen_coseno' assume mu = 0"))
    if problems:
        raise ParameterError(problems)
    return chain


def _scalars(chain: Chain) -> tuple[float, float, float, float, float, int]:
    return (float(chain.Lambda[0]), float(chain.zeta_eps[0]), chain.Theta, chain.sigma,
            chain.eps, chain.sign)


def response_roots(chain: Chain, a_max: float | None = None) -> tuple[FloatArray, FloatArray]:
    """Every steady state (a, gamma) of the 1-DOF order-2 equation at ``chain.Theta``: the real
    positive roots of the amplitude polynomial (not a time integration; for those see
    ``duffing_lattice.solvers.run.steady_states``).

    Returns
    -------
    a, gamma : ndarray
        Amplitudes sorted ascending (a > 0, a <= a_max when given) and phases
        gamma = atan2(sin, cos) of Eqs. "seno_fase" / "coseno_fase", in (-pi, pi].
    """
    check_amplitude_Theta(chain.Theta)
    Lam, zeta, Th, sg, eps, s = _scalars(chain)
    pc = _pieces(Lam, zeta, Th, sg, eps, s)
    b = _real_positive_roots(pc)
    a = np.sqrt(b)
    if a_max is not None:
        a = a[a <= a_max]
        b = a**2
    D = pc.D(b)
    sn = a * pc.S(b) / D
    cs = -a * pc.C(b) / D
    return a, np.arctan2(sn, cs)


def finite_difference_jacobian(chain: Chain, a: float, gamma: float, order: int = 2,
                               h: float = 1e-6) -> FloatArray:
    """2x2 Jacobian of ``AmplitudeEquation(chain, order).rhs`` at A = a e^{-i gamma}/2, by central
    finite differences in the real layout [Re A, Im A] (step ``h`` times max(|A|, 1)).

    An independent check of the analytic ``duffing_lattice.solvers.newton.jacobian`` (the
    package's Jacobian); the 1-DOF stability flags use it so that they do not rest on the code
    they validate.
    """
    eq = AmplitudeEquation(chain, order=order)
    A = 0.5 * a * np.exp(-1j * gamma)
    y0 = np.array([A.real, A.imag])
    step = h * max(abs(A), 1.0)
    J = np.empty((2, 2))
    for j in range(2):
        e = np.zeros(2)
        e[j] = step
        J[:, j] = (eq.rhs(0.0, y0 + e) - eq.rhs(0.0, y0 - e)) / (2.0 * step)
    return J


# --- the frequency response ------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """Steady states of the 1-DOF oscillator on a grid of Theta (Fig. "1DOF").

    Arrays have shape (n_Theta, n_max) and are NaN-padded (``valid`` marks real entries);
    roots are sorted by a ascending along axis 1 (the *root index*).

    Attributes
    ----------
    Theta : (n_Theta,)
    n_roots : (n_Theta,) int
    a, gamma : amplitude and phase of A = a e^{-i gamma}/2 (Eq. "polar")
    u_amplitude : max_t |u(t)| of Eq. "solu_1DOF"
    stable : bool, linear stability of the order-2 reduced equation (False where padded)
    eigenvalues : (n_Theta, n_max, 2) complex, the Jacobian's eigenvalues
    branch : int, continuation label (-1 where padded): roots are followed in Theta from one
        grid point to the next; a pair born at a fold starts two new labels
    residual : |G(A)| of Eq. "soliton" (order 2) at the root
    chain : the chain at the first Theta (its other fields are those of every point)
    """

    Theta: np.ndarray
    n_roots: np.ndarray
    a: np.ndarray
    gamma: np.ndarray
    u_amplitude: np.ndarray
    stable: np.ndarray
    eigenvalues: np.ndarray
    branch: np.ndarray
    residual: np.ndarray
    chain: Chain

    def __post_init__(self) -> None:
        for name in ("Theta", "n_roots", "a", "gamma", "u_amplitude", "stable", "eigenvalues", "branch", "residual"):
            getattr(self, name).setflags(write=False)

    @property
    def valid(self) -> npt.NDArray[np.bool_]:
        return np.isfinite(self.a)

    def records(self) -> list[dict[str, Any]]:
        """One dict per steady state (tidy table): Theta, root, branch, a, gamma, u_amplitude,
        stable, residual."""
        rows = []
        for i, j in zip(*np.nonzero(self.valid), strict=True):
            rows.append({"Theta": float(self.Theta[i]), "root": int(j), "branch": int(self.branch[i, j]),
                         "a": float(self.a[i, j]), "gamma": float(self.gamma[i, j]),
                         "u_amplitude": float(self.u_amplitude[i, j]), "stable": bool(self.stable[i, j]),
                         "residual": float(self.residual[i, j])})
        return rows

    def branches(self) -> dict[int, dict[str, npt.NDArray[Any]]]:
        """The curve split by continuation label: {label: {"Theta", "a", "gamma", "u_amplitude",
        "stable"}}."""
        out: dict[int, dict[str, npt.NDArray[Any]]] = {}
        for lab in np.unique(self.branch[self.branch >= 0]):
            i, j = np.nonzero(self.branch == lab)
            out[int(lab)] = {"Theta": self.Theta[i], "a": self.a[i, j], "gamma": self.gamma[i, j],
                             "u_amplitude": self.u_amplitude[i, j], "stable": self.stable[i, j]}
        return out

    def fold_intervals(self) -> list[tuple[float, float, int, int]]:
        """Consecutive grid points where the root count changes: (Theta_i, Theta_{i+1}, n_i, n_{i+1})."""
        n = self.n_roots
        return [(float(self.Theta[i]), float(self.Theta[i + 1]), int(n[i]), int(n[i + 1]))
                for i in range(len(n) - 1) if n[i] != n[i + 1]]


def _track(a_rows: list[FloatArray]) -> list[npt.NDArray[np.int_]]:
    """Continuation labels for sorted roots on consecutive Theta points."""
    labels: list[npt.NDArray[np.int_]] = []
    next_label = 0
    prev_a: FloatArray | None = None
    prev_lab: npt.NDArray[np.int_] | None = None
    for a in a_rows:
        lab = np.full(a.size, -1, dtype=int)
        if prev_a is not None and prev_lab is not None and prev_a.size and a.size:
            la, lp = np.log(a), np.log(prev_a)
            if a.size == prev_a.size:
                lab[:] = prev_lab
            else:
                # order-preserving matching of the smaller set into the larger one, min cost
                small_is_prev = prev_a.size < a.size
                s_, L_ = (lp, la) if small_is_prev else (la, lp)
                best = min(itertools.combinations(range(L_.size), s_.size),
                           key=lambda comb: float(np.sum(np.abs(L_[list(comb)] - s_))))
                for k, idx in enumerate(best):
                    if small_is_prev:
                        lab[idx] = prev_lab[k]
                    else:
                        lab[k] = prev_lab[idx]
        for k in range(a.size):
            if lab[k] < 0:
                lab[k] = next_label
                next_label += 1
        labels.append(lab)
        prev_a, prev_lab = a, lab
    return labels


def frequency_response(chain_or_params: Any, Theta_grid: Sequence[float], *,
                       a_max: float | None = None, n_grid: int = 2048) -> FrequencyResponse:
    """Every steady state of the isolated oscillator on ``Theta_grid`` (Section 3, Fig. "1DOF").

    For each Theta: all real positive roots a of sin^2(gamma) + cos^2(gamma) = 1 with
    Eqs. "seno_fase" / "coseno_fase" (the degree-7 polynomial of :func:`amplitude_polynomial`,
    near-double roots at folds resolved by bracketing), gamma = atan2(sin, cos), the
    displacement amplitude max_t |u(t)| of Eq. "solu_1DOF" (mu = 0), and linear stability from
    the eigenvalues of the Jacobian of the order-2 reduced equation (Eq. "soliton", N = 1):
    stable if every real part is < 0.

    Parameters
    ----------
    chain_or_params : Chain, PhysicalParameters or preset name
        A 1-DOF system (N = 1, mu = 0); its Theta is replaced by each grid value.
    Theta_grid : sequence of float
        Excitation frequencies Omega/omega0; Theta = 1 or 3 raises ParameterError ("Theta").
    a_max : float, optional
        Drop roots with a > a_max (e.g. the a ~ 23 roots of the hardening case, see the module
        docstring). Default: keep every root.
    n_grid : int
        Points per forcing period for max |u|.
    """
    base = _one_dof_chain(chain_or_params)
    Th = np.atleast_1d(np.asarray(Theta_grid, dtype=float))
    if Th.ndim != 1 or Th.size == 0:
        raise ParameterError([("Theta_grid", "must be a non-empty 1-D sequence of numbers")])
    for t in Th:
        check_amplitude_Theta(float(t))
    rows = []
    for t in Th:
        c = base.replace(Theta=float(t))
        a, g = response_roots(c, a_max=a_max)
        rows.append((c, a, g))
    n_max = max([r[1].size for r in rows] + [1])
    n = Th.size
    A = np.full((n, n_max), np.nan)
    G = np.full((n, n_max), np.nan)
    U = np.full((n, n_max), np.nan)
    R = np.full((n, n_max), np.nan)
    S = np.zeros((n, n_max), dtype=bool)
    E = np.full((n, n_max, 2), np.nan + 0j)
    B = np.full((n, n_max), -1, dtype=int)
    labels = _track([r[1] for r in rows])
    for i, (c, a, g) in enumerate(rows):
        k = a.size
        if k == 0:
            continue
        A[i, :k], G[i, :k], B[i, :k] = a, g, labels[i]
        Lam, zeta, Thi, sg, eps, s = _scalars(c)
        U[i, :k] = displacement_amplitude(a, g, Lam, zeta, Thi, eps, s, n_grid=n_grid)
        eq = AmplitudeEquation(c, order=2)
        for j in range(k):
            Aj = 0.5 * a[j] * np.exp(-1j * g[j])
            R[i, j] = abs(eq.G(np.array([Aj]))[0])
            ev = np.linalg.eigvals(finite_difference_jacobian(c, a[j], g[j]))
            E[i, j] = ev
            S[i, j] = bool(np.all(ev.real < 0.0))
    return FrequencyResponse(Theta=Th, n_roots=np.array([r[1].size for r in rows]), a=A, gamma=G,
                             u_amplitude=U, stable=S, eigenvalues=E, branch=B, residual=R,
                             chain=base.replace(Theta=float(Th[0])))


def _count(base: Chain, Theta: float, a_max: float | None) -> int:
    return response_roots(base.replace(Theta=float(Theta)), a_max=a_max)[0].size


def find_folds(chain_or_params: Any, Theta_lo: float, Theta_hi: float, *, n: int = 2001,
               a_max: float | None = None, tol: float = 1e-12) -> list[float]:
    """Theta values in [Theta_lo, Theta_hi] where the number of steady states changes (folds,
    saddle-node bifurcations), located on an ``n``-point grid and refined by bisection to ``tol``."""
    base = _one_dof_chain(chain_or_params)
    grid = np.linspace(Theta_lo, Theta_hi, n)
    counts = [_count(base, t, a_max) for t in grid]
    folds = []
    for i in range(n - 1):
        if counts[i] != counts[i + 1]:
            lo, hi, clo = grid[i], grid[i + 1], counts[i]
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                if _count(base, mid, a_max) == clo:
                    lo = mid
                else:
                    hi = mid
            folds.append(0.5 * (lo + hi))
    return folds


#: Relative distances from a fold (in units of the grid step) at which :func:`fold_refined_grid`
#: adds points on each side: the branches meet like sqrt(|Theta - Theta_fold|), so geometric
#: spacing down to 1e-7 of a step (above the 1e-12 bisection tolerance of the fold) closes the
#: drawn curve to ~3e-4 of the branch separation a step away.
FOLD_OFFSETS = tuple(float(x) for x in np.geomspace(1e-7, 0.5, 12))


def fold_refined_grid(chain_or_params: Any, Theta_lo: float, Theta_hi: float, n: int, *,
                      a_max: float | None = None, n_search: int = 601,
                      max_folds: int = 4) -> tuple[FloatArray, list[float]]:
    """A Theta grid for drawing the response curve of Fig. "1DOF" through its folds.

    The uniform ``n``-point grid misses windows narrower than its step (the hardening bistable
    window Theta = 0.3413792-0.3415187 is 1.4e-4 wide; a 241-point grid over [0.30, 0.36] steps
    2.5e-4). The folds are located by :func:`find_folds` on an ``n_search``-point grid (bisection
    to 1e-12) and points are added at the geometric offsets :data:`FOLD_OFFSETS` (times the
    local step) on both sides of each. Returns the sorted grid and the folds (at most
    ``max_folds``, the first ones in Theta).
    """
    folds = find_folds(chain_or_params, Theta_lo, Theta_hi, n=n_search, a_max=a_max)[:max_folds]
    grid = list(np.linspace(Theta_lo, Theta_hi, n))
    step = (Theta_hi - Theta_lo) / max(n - 1, 1)
    for f in folds:
        for o in FOLD_OFFSETS:
            for t in (f - o * step, f + o * step):
                if Theta_lo <= t <= Theta_hi:
                    grid.append(t)
    return np.unique(np.asarray(grid, dtype=float)), [float(f) for f in folds]


def fold_points(chain_or_params: Any, folds: Sequence[float], *, a_max: float | None = None,
                n_grid: int = 2048) -> list[tuple[float, float, float, float]]:
    """(Theta, a, gamma, u_amplitude) of each fold: the double root, taken as the mean of the
    two closest roots just inside the window where they exist (1e-11 from the fold)."""
    base = _one_dof_chain(chain_or_params)
    out = []
    for f in folds:
        best: tuple[float, float, float] | None = None
        for t in (f - 1e-11, f + 1e-11):
            c = base.replace(Theta=float(t))
            a, g = response_roots(c, a_max=a_max)
            if a.size >= 2:
                k = int(np.argmin(np.diff(a)))
                gap = float(a[k + 1] - a[k])
                if best is None or gap < best[0]:
                    best = (gap, float(0.5 * (a[k] + a[k + 1])), float(np.angle(0.5 * (np.exp(1j * g[k]) + np.exp(1j * g[k + 1])))))
        if best is None:
            continue
        c = base.replace(Theta=float(f))
        Lam, zeta, Thi, _sg, eps, s = _scalars(c)
        u = float(displacement_amplitude(np.array([best[1]]), np.array([best[2]]), Lam, zeta, Thi, eps, s,
                                         n_grid=n_grid)[0])
        out.append((float(f), best[1], best[2], u))
    return out


# --- numerical validation (Fig. "1DOF", black squares) ----------------------------------------
def analytic_initial_state(chain: Chain, a: float, gamma: float) -> FloatArray:
    """[u(0), u'(0)] of Eq. "solu_1DOF" (mu = 0):

    u(0) = a cos(gamma) + 2 Lambda + eps Pi_2,   u'(0) = 3 Theta a sin(gamma) + eps Theta Pi_1.
    """
    Lam, zeta, Th, _, eps, s = _scalars(chain)
    c1, s1 = _u_coefficients(a, gamma, Lam, zeta, Th, eps, s)
    return np.array([a * math.cos(gamma) + float(c1), 3.0 * Th * a * math.sin(gamma) + Th * float(s1)])


@dataclass(frozen=True)
class ValidationPoint:
    """One black square of Fig. "1DOF": the analytic steady state and the integrated response.

    ``status`` is the time integration's (converged: the state repeated over the last period);
    ``success`` is True when the integration reached its end (neither diverged nor failed).
    """

    Theta: float
    a: float
    gamma: float
    stable: bool
    u_analytic: float
    u_numeric: float
    success: bool
    message: str
    status: Status = Status.COMPLETED

    @property
    def rel_error(self) -> float:
        """(u_numeric - u_analytic) / u_analytic."""
        return (self.u_numeric - self.u_analytic) / self.u_analytic


def _select(fr: FrequencyResponse, which: Any, Theta: float) -> list[int]:
    k = int(fr.n_roots[0])
    if which == "stable":
        return [j for j in range(k) if fr.stable[0, j]]
    if which == "all":
        return list(range(k))
    if isinstance(which, (int, np.integer)) and not isinstance(which, bool):
        if not (-k <= which < k):
            raise ParameterError([("which", f"root index {which} out of range: {k} roots at Theta = {Theta}")])
        return [int(which) % k]
    raise ParameterError([("which", f"must be 'stable', 'all' or a root index, got {which!r}")])


def validate_points(chain: Any, Theta_values: Sequence[float], *, which: Any = "stable",
                    a_max: float | None = None, n_cycles: int = PERIODS, n_discard: int = DISCARD,
                    points_per_cycle: int = SAMPLES_PER_PERIOD, method: str = "LSODA", rtol: float = RTOL,
                    atol: float = ATOL) -> list[ValidationPoint]:
    """Integrate the full 1-DOF equation from points of the analytic curve (Fig. "1DOF").

    For each Theta and each selected steady state, the analytic solution of Eq. "solu_1DOF" at
    t = 0 is the initial state of u'' + u + eps (2 zeta_eps u' +- u^3) = -K cos(Theta t), integrated
    as the lattice model on the 1-site chain (``solvers.run.simulations``: every point in one call,
    one compiled batch with per-trajectory Theta for ``method="DOP853"``, scipy one point at a time
    for the other methods) over ``n_cycles`` forcing periods; max |u| over the last
    ``n_cycles - n_discard`` periods, sampled at ``points_per_cycle`` points per period, is
    compared with the analytic max_t |u(t)|. LSODA by default, as in the paper's protocol; the
    one-dof study's default is DOP853 (``validation_method``).

    Measured (hardening preset, F = 700 m/s^2, eps = 0.01, LSODA, rtol 1e-6, atol 1e-8): relative
    errors 5.3e-4 at Theta = 0.33, 2.7e-3 at 0.336, 1.7e-3 at 0.34, 5.5e-3 at 0.345. Near the folds
    (0.34138 < Theta < 0.34152) the multiple-scales fold region does not match the full
    equation's: at Theta = 0.3414 the lower-branch initial state ends on the upper branch
    (rel. difference 13 %), and at 0.3416 the error is 3 %.

    Parameters
    ----------
    chain : Chain, PhysicalParameters or preset name (1-DOF)
    Theta_values : sequence of float
    which : "stable" | "all" | int
        Steady states to use at each Theta: the stable ones, all, or the root index (sorted by a).
    a_max : float, optional
        Passed to :func:`frequency_response`.
    """
    base = _one_dof_chain(chain)
    if n_discard >= n_cycles or n_discard < 0:
        raise ParameterError([("n_discard", f"must be in [0, n_cycles), got {n_discard}")])
    starts: list[tuple[float, float, float, bool, float, Chain]] = []
    for Th in np.atleast_1d(np.asarray(Theta_values, dtype=float)):
        fr = frequency_response(base, [Th], a_max=a_max)
        c = base.replace(Theta=float(Th))
        for j in _select(fr, which, float(Th)):
            starts.append((float(Th), float(fr.a[0, j]), float(fr.gamma[0, j]), bool(fr.stable[0, j]),
                           float(fr.u_amplitude[0, j]), c))
    if not starts:
        return []
    # every point in one call: one compiled batch (per-trajectory Theta) for DOP853, scipy one by one else
    runs = simulations([s[5] for s in starts], "lattice", y0s=[analytic_initial_state(s[5], s[1], s[2]) for s in starts],
                       method=method, rtol=rtol, atol=atol, periods=n_cycles, discard=n_discard,
                       samples_per_period=points_per_cycle)
    out: list[ValidationPoint] = []
    for (Th, a, g, stable, u_an, _c), run in zip(starts, runs, strict=True):
        status = Status.parse(run.status)
        ended = status not in (Status.DIVERGED, Status.FAILED)
        u_num = float(run.max_abs_u[0]) if ended and run.max_abs_u is not None else float("nan")
        out.append(ValidationPoint(Theta=Th, a=a, gamma=g, stable=stable, u_analytic=u_an, u_numeric=u_num,
                                   success=ended and math.isfinite(u_num), message=str(run.message), status=status))
    return out
