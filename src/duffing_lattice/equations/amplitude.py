"""Amplitude ("soliton") equations from the method of multiple scales.

Order 1 is the eps part of Eq. "soliton" (the discrete damped driven NLS of Eq. "Seculares_1"
in the rotating frame A e^{i eps sigma t} -> A); order 2 is the whole of Eq. "soliton", with the
coefficients of Appendix table "auxiliares_sec_2". Both are written as

    2 i dA_n/dt + G_n(A) = 0,   G = eps G1 + eps^2 G2,

so ``dA/dt = i G / 2``. The leading-order displacement is
u_n ~ 2 Lambda_n cos(Theta t) + a_n cos(3 Theta t - gamma_n) with A_n = a_n e^{-i gamma_n} / 2.

State layout: ``y = [Re A_0 .. Re A_{N-1}, Im A_0 .. Im A_{N-1}]``, shape (2N,) or (2N, B).

Every coefficient below takes per-site arrays (Lambda_n, mu_n, zeta_n) and scalars Theta,
sigma, sign, so that the same code serves the chain and the isolated oscillator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import Chain, ParameterError, close_match
from . import derived
from .coupling import delta, neighbour_difference
from .state import amplitude_state, join_complex, split_complex

MODELS = ("order1", "order2")
TERMS = ("derived", "paper")


# --- Appendix table "auxiliares_sec_2": the on-site coefficients L1..L5 ----------------------
def L1(Lam, Theta):
    """L1 = 3 Lambda^3 (Theta^2 - 3 Theta + 18) / (4 Theta (Theta - 3))."""
    return 3.0 * Lam**3 * (Theta**2 - 3.0 * Theta + 18.0) / (4.0 * Theta * (Theta - 3.0))


def L2(Lam, mu, zeta, Theta, sigma, sign):
    """L2 = -3 Lambda^5 (Theta^2 - 7) / (2 (Theta^2 - 1))
    +- ( i Lambda^3 zeta (Theta^2 + 12 Theta - 1) / (2 (Theta^2 - 1)) - Lambda^3 sigma / 2
         - Lambda^3 mu (Theta^2 - 13) / (4 (Theta^2 - 1)) )."""
    d = Theta**2 - 1.0
    return (-3.0 * Lam**5 * (Theta**2 - 7.0) / (2.0 * d)
            + sign * (1j * Lam**3 * zeta * (Theta**2 + 12.0 * Theta - 1.0) / (2.0 * d)
                      - Lam**3 * sigma / 2.0 - Lam**3 * mu * (Theta**2 - 13.0) / (4.0 * d)))


def L3(Lam, Theta):
    """L3 = -3 Lambda^3 (Theta^2 - 19) / (2 (Theta^2 - 1))."""
    return -3.0 * Lam**3 * (Theta**2 - 19.0) / (2.0 * (Theta**2 - 1.0))


def L4(Lam, mu, zeta, Theta, sign):
    """L4 = +- 3 Lambda^2 mu (5 - Theta^2) / (Theta^2 - 1) - 9 Lambda^4 (2 Theta^2 - 11) / (2 (Theta^2 - 1))
    - zeta^2 - mu^2 / 4."""
    d = Theta**2 - 1.0
    return (sign * 3.0 * Lam**2 * mu * (5.0 - Theta**2) / d
            - 9.0 * Lam**4 * (2.0 * Theta**2 - 11.0) / (2.0 * d) - zeta**2 - mu**2 / 4.0)


def L5(Lam, mu, zeta, Theta, sign):
    """L5 = -9 Lambda^2 (Theta^4 - 22 Theta^2 + 69) / ((Theta^2 - 9)(Theta^2 - 1)) +- (-3 i zeta - 3 mu / 2)."""
    return (-9.0 * Lam**2 * (Theta**4 - 22.0 * Theta**2 + 69.0) / ((Theta**2 - 9.0) * (Theta**2 - 1.0))
            + sign * (-3j * zeta - 1.5 * mu))


# --- Appendix table "auxiliares_sec_2": the coupling functions --------------------------------
def F_chi_l(A, Lam, mu, chi_l, sign, boundary):
    """F_{chi_l^(k)} = sum_k chi_l^(k) [ +-( 3 A_n^2 Delta_k{conj A}/4 - 3 Delta_k{A|A|^2}/4
    - 3 |A_n|^2 Delta_k{A}/2 - 3 Lambda_n^2 Delta_k{A} ) - mu(n) Delta_k{A}/4 - Delta_k{mu A}/4 ]."""
    out = np.zeros_like(A)
    absA2 = (A * A.conj()).real
    for k, c in enumerate(chi_l, start=1):
        if c == 0.0:
            continue
        dA = delta(A, k, boundary)
        nl = (0.75 * A**2 * delta(A.conj(), k, boundary) - 0.75 * delta(A * absA2, k, boundary)
              - 1.5 * absA2 * dA - 3.0 * Lam**2 * dA)
        out += c * (sign * nl - 0.25 * mu * dA - 0.25 * delta(mu * A, k, boundary))
    return out


def F_chi_l_chi_l(A, chi_l, boundary):
    """F_{chi_l^(k) chi_l^(j)} = sum_k sum_j chi_l^(k) chi_l^(j) [ Delta_{|k-j|}{A}/4
    + Delta_{k+j}{A}/4 - Delta_j{A}/2 - Delta_k{A}/2 ]  (Delta_0 = 0)."""
    out = np.zeros_like(A)
    alpha = len(chi_l)
    dk = [None] + [delta(A, k, boundary) for k in range(1, 2 * alpha + 1)]
    for k in range(1, alpha + 1):
        for j in range(1, alpha + 1):
            c = chi_l[k - 1] * chi_l[j - 1]
            if c == 0.0:
                continue
            d_diff = 0.0 if k == j else dk[abs(k - j)]
            out += c * (0.25 * d_diff + 0.25 * dk[k + j] - 0.5 * dk[j] - 0.5 * dk[k])
    return out


def F_chi_nl(A, chi_nl, boundary):
    """F_{chi_nl^(k)} = sum_k chi_nl^(k) [ 3 (A_n - A_{n+k})^2 conj(A_n - A_{n+k})
    + 3 (A_n - A_{n-k})^2 conj(A_n - A_{n-k}) ]."""
    out = np.zeros_like(A)
    for k, c in enumerate(chi_nl, start=1):
        if c == 0.0:
            continue
        for side in (+1, -1):
            D = neighbour_difference(A, k, boundary, side)
            out += 3.0 * c * D * (D * D.conj()).real
    return out


def G1(A, chain: Chain, Lam, mu, zeta):
    """The eps-order secular terms of Eq. "soliton" (Eq. "Seculares_1" in the rotating frame):

    G1 = +-Lambda^3 +- 3 |A|^2 A + (+-6 Lambda^2 + 2 i zeta + mu - 2 sigma) A + sum_k chi_l^(k) Delta_k{A}.
    """
    c = chain
    s = c.sign
    absA2 = (A * A.conj()).real
    g = s * Lam**3 + s * 3.0 * absA2 * A + (s * 6.0 * Lam**2 + 2j * zeta + mu - 2.0 * c.sigma) * A
    for k, chi in enumerate(c.chi_l, start=1):
        if chi != 0.0:
            g = g + chi * delta(A, k, c.boundary)
    return g


def G2(A, chain: Chain, Lam, mu, zeta):
    """The eps^2-order secular terms of Eq. "soliton" (Eq. "Seculares_2" in the rotating frame):

    G2 = L1 A^2 + L2 + L3 |A|^2 + L4 A + L5 |A|^2 A - 15 |A|^4 A / 8
         + F_chi_l + F_chi_l_chi_l + F_chi_nl.
    """
    c = chain
    s, Th, sg = c.sign, c.Theta, c.sigma
    absA2 = (A * A.conj()).real
    g = (L1(Lam, Th) * A**2 + L2(Lam, mu, zeta, Th, sg, s) + L3(Lam, Th) * absA2
         + L4(Lam, mu, zeta, Th, s) * A + L5(Lam, mu, zeta, Th, s) * absA2 * A
         - 15.0 / 8.0 * absA2**2 * A)
    g = g + F_chi_l(A, Lam, mu, c.chi_l, s, c.boundary)
    g = g + F_chi_l_chi_l(A, c.chi_l, c.boundary)
    g = g + F_chi_nl(A, c.chi_nl, c.boundary)
    return g


def rest_amplitude(chain: Chain) -> np.ndarray:
    """A_n(0) for the lattice at rest (u = u' = 0) at leading order.

    From Eq. "solu_u0": u(0) = 2 Lambda_n + 2 Re A_n = 0 and u'(0) = -2 Im A_n = 0 (the rotating
    frame coincides with the original one at t = 0), so A_n(0) = -Lambda_n.
    """
    return -chain.Lambda.astype(complex)


@dataclass(frozen=True, eq=False)
class AmplitudeEquation:
    """Eq. "soliton" truncated at ``order`` 1 or 2: 2 i dA/dt + eps G1 + eps^2 G2 = 0.

    Parameters
    ----------
    chain : Chain
    order : {1, 2}
    terms : {"derived", "paper"}
        ``"paper"``: the coefficients as printed in the appendix tables. ``"derived"`` (default):
        the complete order-2 secular terms of the project's own multiple-scales derivation
        (``duffing_lattice.derive``, generated into ``equations/derived.py``). They coincide for
        uniform K_n and zeta_n on a periodic chain; with fixed ends or site-dependent K_n, zeta_n
        the printed F_chi_l, F_chi_nl and F_chi_l chi_l lack terms and fall back to O(eps).
    """

    chain: Chain
    order: int = 2
    terms: str = "derived"

    def __post_init__(self) -> None:
        if self.order not in (1, 2):
            raise ParameterError([("order", f"must be 1 or 2, got {self.order!r}")])
        if self.terms not in TERMS:
            raise ParameterError([("terms", f"must be one of {TERMS}, got {self.terms!r}"
                                   + close_match(str(self.terms), TERMS))])
        self.chain.check_amplitude_frequency()

    @property
    def name(self) -> str:
        return f"order{self.order}"

    @property
    def n_state(self) -> int:
        return 2 * self.chain.N

    def _params(self, ndim: int):
        c = self.chain
        cols = (lambda a: a) if ndim == 1 else (lambda a: a[:, None])
        return cols(c.Lambda), cols(c.mu), cols(c.zeta_eps)

    def G(self, A: np.ndarray) -> np.ndarray:
        """eps G1 + eps^2 G2 (order 2) or eps G1 (order 1); A complex, shape (N,) or (N, B)."""
        Lam, mu, zeta = self._params(A.ndim)
        c = self.chain
        eps = c.eps
        g = eps * G1(A, c, Lam, mu, zeta)
        if self.order == 2:
            if self.terms == "paper":
                g = g + eps**2 * G2(A, c, Lam, mu, zeta)
            else:
                g = g + eps**2 * derived.G2_derived(A, Lam, mu, zeta, c.chi_l, c.chi_nl, c.Theta, c.sigma,
                                                    c.sign, c.boundary)
        return g

    def dA_dt(self, A: np.ndarray) -> np.ndarray:
        """Complex time derivative i G(A) / 2."""
        return 0.5j * self.G(A)

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt for the real layout [Re A; Im A]; autonomous (t unused)."""
        return split_complex(self.dA_dt(join_complex(y)))

    def initial_state(self, kind="rest") -> np.ndarray:
        """``"rest"`` (the lattice at rest, A = -Lambda), ``"zero"`` (A = 0) or explicit A.

        An explicit value may be complex of length N or real of length 2N ([Re A; Im A]).
        """
        return amplitude_state(kind, self.chain.N, lambda: rest_amplitude(self.chain))

    def A(self, y: np.ndarray) -> np.ndarray:
        return join_complex(y)


def make_equation(chain: Chain, model: str, terms: str = "derived"):
    """The equation object of a model name: ``lattice``, ``order1`` or ``order2``."""
    from .lattice import Lattice

    if model == "lattice":
        return Lattice(chain)
    if model == "order1":
        return AmplitudeEquation(chain, order=1, terms=terms)
    if model == "order2":
        return AmplitudeEquation(chain, order=2, terms=terms)
    if model in RESONANCE_MODELS:
        from .resonances import make_resonance_equation
        kind, order = model.rsplit("-order", 1)
        return make_resonance_equation(chain, kind, int(order))
    known = ("lattice", "order1", "order2") + RESONANCE_MODELS
    raise ParameterError([("model", f"unknown model {model!r}; use one of {known}" + close_match(str(model), known))])


#: Beyond the paper: the same method at the primary resonance and the 1/3 subharmonic
#: (equations/resonances.py, derived by derive/resonances.py).
RESONANCE_MODELS = ("primary-order1", "primary-order2", "subharmonic-order1", "subharmonic-order2")
