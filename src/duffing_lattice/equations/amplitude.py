"""Amplitude ("soliton") equations from the method of multiple scales.

Order 1 is the eps part of Eq. "soliton" (the discrete damped driven NLS of Eq. "Seculares_1"
in the rotating frame A e^{i eps sigma t} -> A); order 2 is the whole of Eq. "soliton", with the
coefficients of Appendix table "auxiliares_sec_2". Both are written as

    2 i dA_n/dt + G_n(A) = 0,   G = eps G1 + eps^2 G2,

so ``dA/dt = i G / 2``. The leading-order displacement is
u_n ~ 2 Lambda_n cos(Theta t) + a_n cos(3 Theta t - gamma_n) with A_n = a_n e^{-i gamma_n} / 2.

State layout: ``y = [Re A_0 .. Re A_{N-1}, Im A_0 .. Im A_{N-1}]``, shape (2N,) or (2N, B).

The terms are written once: the printed ones in ``derive/paper.py``, the derived ones by the
engine (``derive/engine.py``); ``equations/printed.py`` and ``equations/derived.py`` are generated
from them (``python -m duffing_lattice.derive.codegen``), as are the compiled kernels and the
Wirtinger Jacobian. Every coefficient takes per-site arrays (Lambda_n, mu_n, zeta_n) and scalars
Theta, sigma, sign, so that the same code serves the chain and the isolated oscillator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..defaults import DEFAULT_TERMS, TERMS
from ..errors import ParameterError
from ..params import Chain, check_amplitude_chains, close_match, site_rows
from . import compiled, printed
from .coupling import delta, mix_weights
from .state import amplitude_state, join_complex, split_complex

MODELS = ("order1", "order2")


# --- the printed terms: generated from their one authored form (derive/paper.py) -------------
# L1..L5 (Appendix table "auxiliares_sec_2") are re-exported from the generated module.
L1, L2, L3, L4, L5 = printed.L1, printed.L2, printed.L3, printed.L4, printed.L5


def _args(chain: Chain, Lam: Any, mu: Any, zeta: Any) -> tuple[Any, ...]:
    c = chain
    return (Lam, mu, zeta, c.chi_l, c.chi_nl, c.Theta, c.sigma, c.sign, c.boundary)


def F_chi_l(A: np.ndarray, Lam: Any, mu: Any, chi_l: Any, sign: float, boundary: str) -> np.ndarray:
    """F_{chi_l^(k)} = sum_k chi_l^(k) [ +-( 3 A_n^2 Delta_k{conj A}/4 - 3 Delta_k{A|A|^2}/4
    - 3 |A_n|^2 Delta_k{A}/2 - 3 Lambda_n^2 Delta_k{A} ) - mu(n) Delta_k{A}/4 - Delta_k{mu A}/4 ]."""
    return printed.G2_printed_chi_l(A, Lam, mu, 0.0, chi_l, (), 0.0, 0.0, sign, boundary)


def F_chi_l_chi_l(A: np.ndarray, chi_l: Any, boundary: str) -> np.ndarray:
    """F_{chi_l^(k) chi_l^(j)} = sum_k sum_j chi_l^(k) chi_l^(j) [ Delta_{|k-j|}{A}/4
    + Delta_{k+j}{A}/4 - Delta_j{A}/2 - Delta_k{A}/2 ]  (Delta_0 = 0) = sum_m w_m Delta_m{A}."""
    out = np.zeros_like(A)
    for m, w in enumerate(mix_weights(chi_l)):
        if w != 0.0:
            out = out + w * delta(A, m, boundary)
    return out


def F_chi_nl(A: np.ndarray, chi_nl: Any, boundary: str) -> np.ndarray:
    """F_{chi_nl^(k)} = sum_k chi_nl^(k) [ 3 (A_n - A_{n+k})^2 conj(A_n - A_{n+k})
    + 3 (A_n - A_{n-k})^2 conj(A_n - A_{n-k}) ]."""
    return printed.G2_printed_chi_nl(A, 0.0, 0.0, 0.0, (), chi_nl, 0.0, 0.0, 1.0, boundary)


def G1(A: np.ndarray, chain: Chain, Lam: Any, mu: Any, zeta: Any) -> np.ndarray:
    """The eps-order secular terms of Eq. "soliton" (Eq. "Seculares_1" in the rotating frame):

    G1 = +-Lambda^3 +- 3 |A|^2 A + (+-6 Lambda^2 + 2 i zeta + mu - 2 sigma) A + sum_k chi_l^(k) Delta_k{A}.
    """
    return printed.G1_printed(A, *_args(chain, Lam, mu, zeta))


def G2(A: np.ndarray, chain: Chain, Lam: Any, mu: Any, zeta: Any) -> np.ndarray:
    """The eps^2-order secular terms of Eq. "soliton" (Eq. "Seculares_2" in the rotating frame):

    G2 = L1 A^2 + L2 + L3 |A|^2 + L4 A + L5 |A|^2 A - 15 |A|^4 A / 8
         + F_chi_l + F_chi_l_chi_l + F_chi_nl.
    """
    return printed.G2_printed(A, *_args(chain, Lam, mu, zeta))


#: The numpy twin of the order-2 kernel for each value of ``terms``.
_TWINS = {"paper": compiled.order2_printed_G, "derived": compiled.order2_derived_G}


def rest_amplitude(chain: Chain) -> np.ndarray:
    """A_n(0) for the lattice at rest (u = u' = 0) at leading order.

    From Eq. "solu_u0": u(0) = 2 Lambda_n + 2 Re A_n = 0 and u'(0) = -2 Im A_n = 0 (the rotating
    frame coincides with the original one at t = 0), so A_n(0) = -Lambda_n.
    """
    return -chain.Lambda.astype(complex)


def initial_amplitude_state(chain: Chain, kind: Any = "rest") -> np.ndarray:
    """:meth:`AmplitudeEquation.initial_state` without building the equation (many chains at once):
    the chain's frequency checked, then ``"rest"``, ``"zero"`` or an explicit A as [Re A; Im A]."""
    chain.check_amplitude_chain()
    return amplitude_state(kind, chain.N, lambda: rest_amplitude(chain))


def initial_amplitude_states(chains: list[Chain], kinds: list[Any]) -> list[np.ndarray]:
    """:func:`initial_amplitude_state` of many chains of one N: each frequency checked once (and
    every chain's stiffness), the ``"rest"`` states (-Lambda) as rows of one array; the same values."""
    check_amplitude_chains(chains)
    rest = [i for i, k in enumerate(kinds) if isinstance(k, str) and k == "rest"]
    out: list[np.ndarray | None] = [None] * len(chains)
    if rest:
        A = -site_rows([chains[i] for i in rest], "Lambda").astype(complex)   # rest_amplitude, row by row
        Y = np.concatenate([A.real, A.imag], axis=1)                      # split_complex, row by row
        for r, i in enumerate(rest):
            out[i] = Y[r]
    return [y if y is not None else initial_amplitude_state(chains[i], kinds[i]) for i, y in enumerate(out)]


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
    terms: str = DEFAULT_TERMS

    def __post_init__(self) -> None:
        if self.order not in (1, 2):
            raise ParameterError([("order", f"must be 1 or 2, got {self.order!r}")])
        if self.terms not in TERMS:
            raise ParameterError([("terms", f"must be one of {TERMS}, got {self.terms!r}"
                                   + close_match(str(self.terms), TERMS))])
        self.chain.check_amplitude_chain()

    @property
    def name(self) -> str:
        return f"order{self.order}"

    @property
    def n_state(self) -> int:
        return 2 * self.chain.N

    def _params(self, ndim: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.chain
        if ndim == 1:
            return c.Lambda, c.mu, c.zeta_eps
        return c.Lambda[:, None], c.mu[:, None], c.zeta_eps[:, None]

    def G(self, A: np.ndarray) -> np.ndarray:
        """eps G1 + eps^2 G2 (order 2) or eps G1 (order 1); A complex, shape (N,) or (N, B).

        Evaluated by the numpy twins of the compiled kernels (``equations/compiled.py``, generated
        from the same term tables as ``printed.py`` and ``derived.py``), which do the kernels'
        floating-point operations in the kernels' order: both backends integrate the same numbers.
        """
        Lam, mu, zeta = self._params(A.ndim)
        c = self.chain
        eps = c.eps
        twin = compiled.order1_G if self.order == 1 else _TWINS[self.terms]
        g1, g2 = twin(A, Lam, mu, zeta, c.chi_l, c.chi_nl, c.Theta, c.sigma, c.sign, c.boundary)
        if self.order == 1:
            return eps * g1
        return eps * g1 + (eps * eps) * g2

    def dA_dt(self, A: np.ndarray) -> np.ndarray:
        """Complex time derivative i G(A) / 2."""
        return 0.5j * self.G(A)

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt for the real layout [Re A; Im A]; autonomous (t unused)."""
        return split_complex(self.dA_dt(join_complex(y)))

    def initial_state(self, kind: Any = "rest") -> np.ndarray:
        """``"rest"`` (the lattice at rest, A = -Lambda), ``"zero"`` (A = 0) or explicit A.

        An explicit value may be complex of length N or real of length 2N ([Re A; Im A]).
        """
        return initial_amplitude_state(self.chain, kind)

    def A(self, y: np.ndarray) -> np.ndarray:
        return join_complex(y)


def make_equation(chain: Chain, model: str, terms: str = DEFAULT_TERMS) -> Any:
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
