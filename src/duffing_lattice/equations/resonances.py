"""Amplitude equations of the lattice at primary resonance and at the 1/3 subharmonic.

Plain numpy; derived by :mod:`duffing_lattice.derive.resonances` (the paper's multiple-scales
method of Section 2 for ``Theta = r (1 + eps sigma)``) and checked against that derivation in
``tests/test_resonances.py``, in the rotating frame ``A_n e^{i eps sigma t} -> A_n`` and written
like Eq. "soliton":

    2 i dA_n/dt + G_n(A) = 0,   dA/dt = i G / 2,   G = eps G1 (order 1) or eps G1 + eps^2 G2 (order 2).

G1 is written out below; G2 (all the O(eps^2) secular terms, boundary-correct bond form) is
generated into ``equations/resonances_generated.py`` by ``derive/codegen.py`` (``python -m duffing_lattice.derive.codegen``).

``PrimaryEquation`` -- ``Theta = 1 + eps sigma``, weak forcing ``K_n = eps k_n``
    (the classical damped driven discrete NLS):
    G1 = k_n / 2 + (2 i zeta_n + mu_n - 2 sigma) A_n +- 3 |A_n|^2 A_n + sum_k chi_l^(k) Delta_k{A},
    u_n ~ A_n e^{i Theta t} + c.c.
``SubharmonicEquation`` -- ``Theta = 3 (1 + eps sigma)``, O(1) forcing,
    ``Lambda_n = K_n / (2 (Theta^2 - 1))``:
    G1 = (2 i zeta_n + mu_n - 2 sigma +- 6 Lambda_n^2) A_n +- 3 |A_n|^2 A_n +- 3 Lambda_n conj(A_n)^2
         + sum_k chi_l^(k) Delta_k{A},
    u_n ~ 2 Lambda_n cos(Theta t) + A_n e^{i Theta t / 3} + c.c.
    A = 0 (no subharmonic) is always a solution; the non-trivial branch exists in a window
    of (sigma, Lambda, zeta) and comes with its images A e^{2 pi i j / 3}.

The ``chain`` is the usual :class:`~duffing_lattice.params.Chain` (``K`` is the physical
dimensionless forcing; the primary model reads ``k = K / eps``). ``Chain.sigma`` and
``Chain.check_amplitude_chain`` belong to the superharmonic case and are not used here:
``sigma`` is ``(Theta / r - 1) / eps``.

State layout: ``y = [Re A_0 .. Re A_{N-1}, Im A_0 .. Im A_{N-1}]``, shape (2N,) or (2N, B).

:func:`duffing_lattice.solvers.shooting.lattice_orbit` shoots the periodic orbit of the full lattice (over ``r`` forcing periods
for the subharmonic) from a model prediction and returns the lattice's harmonic at the response
frequency ``Theta / r`` to compare with ``2 A``.
"""

from __future__ import annotations

from dataclasses import dataclass

from typing import Any

import numpy as np

from ..errors import ParameterError
from ..params import Chain, close_match
from . import resonances_generated as generated
from .coupling import delta
from .state import amplitude_state, harmonic_series, join_complex, split_complex

KINDS = ("primary", "subharmonic")
RATIO = {"primary": 1, "subharmonic": 3}


def detuning(chain: Chain, kind: str) -> float:
    """sigma of ``Theta = r (1 + eps sigma)`` for the resonance ``kind``."""
    return (chain.Theta / RATIO[kind] - 1.0) / chain.eps


def theta_for(kind: str, eps: float, sigma: float) -> float:
    """``Theta = r (1 + eps sigma)``."""
    return RATIO[kind] * (1.0 + eps * sigma)


def G1_primary(A: Any, k: Any, mu: Any, zeta: Any, chi_l: Any, sigma: float, sign: float, boundary: str) -> Any:
    """G1 of the primary resonance (see the module docstring); per-site k, mu, zeta."""
    A = np.asarray(A, dtype=complex)
    absA2 = (A * A.conj()).real
    g = 0.5 * k + (2j * zeta + mu - 2.0 * sigma) * A + sign * 3.0 * absA2 * A
    for kk, chi in enumerate(chi_l, start=1):
        if chi != 0.0:
            g = g + chi * delta(A, kk, boundary)
    return g


def G1_subharmonic(A: Any, Lam: Any, mu: Any, zeta: Any, chi_l: Any, sigma: float, sign: float,
                   boundary: str) -> Any:
    """G1 of the 1/3 subharmonic (see the module docstring); per-site Lambda, mu, zeta."""
    A = np.asarray(A, dtype=complex)
    absA2 = (A * A.conj()).real
    g = ((2j * zeta + mu - 2.0 * sigma + sign * 6.0 * Lam**2) * A + sign * 3.0 * absA2 * A
         + sign * 3.0 * Lam * A.conj()**2)
    for kk, chi in enumerate(chi_l, start=1):
        if chi != 0.0:
            g = g + chi * delta(A, kk, boundary)
    return g


@dataclass(frozen=True, eq=False)
class _ResonanceEquation:
    chain: Chain
    order: int = 1

    kind = ""

    def __post_init__(self) -> None:
        if self.order not in (1, 2):
            raise ParameterError([("order", f"must be 1 or 2, got {self.order!r}")])

    # -- frequencies ----------------------------------------------------------------------------
    @property
    def ratio(self) -> int:
        return RATIO[self.kind]

    @property
    def sigma(self) -> float:
        return detuning(self.chain, self.kind)

    @property
    def response_frequency(self) -> float:
        """Theta / r, the frequency of A e^{i Theta t / r}."""
        return self.chain.Theta / self.ratio

    @property
    def period(self) -> float:
        """Period of the steady response, r 2 pi / Theta."""
        return 2.0 * np.pi / self.response_frequency

    @property
    def name(self) -> str:
        return f"{self.kind}-order{self.order}"

    @property
    def n_state(self) -> int:
        return 2 * self.chain.N

    def _cols(self, ndim: int, *arrs: Any) -> tuple[Any, ...]:
        return tuple(a if ndim == 1 else a[:, None] for a in arrs)

    # -- dynamics -------------------------------------------------------------------------------
    def G1(self, A: np.ndarray) -> np.ndarray:  # pragma: no cover - overridden
        raise NotImplementedError

    def _lam_kap(self) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - overridden
        raise NotImplementedError

    def G2(self, A: np.ndarray) -> np.ndarray:
        """The derived eps^2-order terms (``equations/resonances_generated.py``)."""
        c = self.chain
        A = np.asarray(A, dtype=complex)
        Lam, kap, mu, z = self._cols(A.ndim, *self._lam_kap(), c.mu, c.zeta_eps)
        f = getattr(generated, f"G2_{self.kind}")
        return f(A, Lam, kap, mu, z, c.chi_l, c.chi_nl, c.Theta, self.sigma, c.sign, c.boundary)

    def G(self, A: np.ndarray) -> np.ndarray:
        """eps G1 (order 1) or eps G1 + eps^2 G2 (order 2); A complex, shape (N,) or (N, B)."""
        A = np.asarray(A, dtype=complex)
        g = self.chain.eps * self.G1(A)
        if self.order == 2:
            g = g + self.chain.eps**2 * self.G2(A)
        return g

    def dA_dt(self, A: np.ndarray) -> np.ndarray:
        return 0.5j * self.G(A)

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt for the real layout [Re A; Im A]; autonomous (t unused)."""
        return split_complex(self.dA_dt(join_complex(y)))

    def A(self, y: np.ndarray) -> np.ndarray:
        return join_complex(y)

    def rest_amplitude(self) -> np.ndarray:
        raise NotImplementedError  # pragma: no cover

    def initial_state(self, kind: Any = "zero") -> np.ndarray:
        """``"zero"`` (A = 0), ``"rest"`` (the lattice at rest at leading order) or explicit A."""
        return amplitude_state(kind, self.chain.N, self.rest_amplitude)

    # -- reconstruction -------------------------------------------------------------------------
    def harmonics(self, A: np.ndarray) -> dict[float, np.ndarray]:
        """{frequency w: c_w} with u_n ~ sum_w Re(c_w e^{i w t}) at leading order."""
        return {self.response_frequency: 2.0 * np.asarray(A, dtype=complex)}

    def response_harmonic(self, A: np.ndarray) -> np.ndarray:
        """The complex harmonic of u_n at Theta / r: 2 A_n (u ~ A e^{i Theta t / r} + c.c.)."""
        return 2.0 * np.asarray(A, dtype=complex)

    def displacement(self, A: np.ndarray, t: Any) -> np.ndarray:
        """u_n(t) at leading order, shape (N, len(t))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return harmonic_series(self.harmonics(A), t)

    def lattice_state(self, A: np.ndarray) -> np.ndarray:
        """Lattice state [u; u'] at t = 0 from the leading-order reconstruction."""
        co = self.harmonics(A)
        u = sum(np.real(c) for c in co.values())
        v = sum(np.real(1j * w * c) for w, c in co.items())
        return np.concatenate([u, v])


@dataclass(frozen=True, eq=False)
class PrimaryEquation(_ResonanceEquation):
    """Primary resonance Theta = 1 + eps sigma with K = eps k: the damped driven DNLS (order 1),
    plus the derived eps^2 terms at order 2."""

    kind = "primary"

    @property
    def k(self) -> np.ndarray:
        """k_n = K_n / eps."""
        return self.chain.K / self.chain.eps

    def G1(self, A: np.ndarray) -> np.ndarray:
        c = self.chain
        k, mu, z = self._cols(A.ndim, self.k, c.mu, c.zeta_eps)
        return G1_primary(A, k, mu, z, c.chi_l, self.sigma, c.sign, c.boundary)

    def _lam_kap(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(self.chain.N), self.k

    def rest_amplitude(self) -> np.ndarray:
        """u = u' = 0 at t = 0: A = 0."""
        return np.zeros(self.chain.N, dtype=complex)


@dataclass(frozen=True, eq=False)
class SubharmonicEquation(_ResonanceEquation):
    """1/3 subharmonic Theta = 3 (1 + eps sigma), O(1) forcing; order 1 or 2."""

    kind = "subharmonic"

    def __post_init__(self) -> None:
        super().__post_init__()
        if abs(self.chain.Theta - 1.0) < 1e-9:
            raise ParameterError([("Theta", "Theta = 1 makes Lambda = K / (2 (Theta^2 - 1)) infinite")])

    @property
    def Lambda(self) -> np.ndarray:
        """Lambda_n = K_n / (2 (Theta^2 - 1))."""
        return self.chain.K / (2.0 * (self.chain.Theta**2 - 1.0))

    def G1(self, A: np.ndarray) -> np.ndarray:
        c = self.chain
        L, mu, z = self._cols(A.ndim, self.Lambda, c.mu, c.zeta_eps)
        return G1_subharmonic(A, L, mu, z, c.chi_l, self.sigma, c.sign, c.boundary)

    def _lam_kap(self) -> tuple[np.ndarray, np.ndarray]:
        return self.Lambda, np.zeros(self.chain.N)

    def harmonics(self, A: np.ndarray) -> dict[float, np.ndarray]:
        out = super().harmonics(A)
        out[self.chain.Theta] = 2.0 * self.Lambda.astype(complex)
        return out

    def rest_amplitude(self) -> np.ndarray:
        """u(0) = 2 Lambda + 2 Re A = 0 and u'(0) = -2 (Theta/3) Im A = 0: A = -Lambda."""
        return -self.Lambda.astype(complex)

    def uniform_branches(self) -> list[np.ndarray]:
        """Non-trivial uniform states A_n = b e^{i phi} of G1 = 0 without coupling (one per root).

        Exact for one oscillator or a uniform periodic chain (Delta_k{A} = 0), a guess otherwise;
        needs uniform Lambda, mu, zeta. With c = 2 i zeta + mu - 2 sigma +- 6 Lambda^2 and x = b^2:
        |c +- 3 x|^2 = 9 Lambda^2 x, and e^{3 i phi} = -+3 Lambda b / (c +- 3 x). Sorted by b, largest
        first (typically the stable node; the smaller one is the saddle). Each has two more
        images A e^{2 pi i j / 3}.
        """
        c = self.chain
        L, mu, z = (np.asarray(v, dtype=float) for v in (self.Lambda, c.mu, c.zeta_eps))
        if np.ptp(L) > 0 or np.ptp(mu) > 0 or np.ptp(z) > 0:
            raise ParameterError([("K", "uniform_branches needs uniform K, mu and zeta_eps")])
        Lf, muf, zf, s = float(L[0]), float(mu[0]), float(z[0]), c.sign
        cc = 2j * zf + muf - 2.0 * self.sigma + s * 6.0 * Lf**2
        roots = np.roots([9.0, 6.0 * s * cc.real - 9.0 * Lf**2, abs(cc)**2])
        out = []
        for x in sorted((r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0), reverse=True):
            b = np.sqrt(x)
            phi = np.angle(-s * 3.0 * Lf * b / (cc + s * 3.0 * x)) / 3.0
            out.append(np.full(c.N, b * np.exp(1j * phi)))
        return out

    def subharmonic_images(self, A: np.ndarray) -> list[np.ndarray]:
        """The three equivalent states A e^{2 pi i j / 3} (time shifts by one forcing period)."""
        return [np.asarray(A, dtype=complex) * np.exp(2j * np.pi * j / 3) for j in range(3)]


def make_resonance_equation(chain: Chain, kind: str, order: int = 1) -> Any:
    """``"primary"`` or ``"subharmonic"`` model of ``chain``."""
    if kind == "primary":
        return PrimaryEquation(chain, order)
    if kind == "subharmonic":
        return SubharmonicEquation(chain, order)
    raise ParameterError([("kind", f"unknown resonance {kind!r}; use one of {KINDS}"
                           + close_match(str(kind), KINDS))])


