"""The full lattice: Eq. "Eq mec normalizada" (dimensionless) and Eq. "Equação mecânica dim".

The forces are generated (``equations/lattice_terms.py``) from the one form in ``derive/paper.py``,
as is the compiled kernel of ``equations/kernels.py``.

State layout: ``y = [u_0 .. u_{N-1}, u'_0 .. u'_{N-1}]``, shape (2N,) or (2N, B) for a batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..errors import ParameterError
from ..params import Chain, PhysicalParameters
from .coupling import bond_differences
from .lattice_terms import coupling_force, site_force
from .state import explicit_state


def coupling_energy(u: np.ndarray, chi_l: Any, chi_nl: Any, boundary: str, eps_nl: float) -> np.ndarray:
    """Potential whose gradient is :func:`coupling_force` (springs counted once)."""
    E = np.zeros(u.shape[1:])
    for k, (cl, cnl) in enumerate(zip(chi_l, chi_nl, strict=False), start=1):
        b = bond_differences(u, k, boundary)
        E = E + 0.5 * cl * np.sum(b**2, axis=0) + 0.25 * eps_nl * cnl * np.sum(b**4, axis=0)
    return E


def _col(a: np.ndarray, ndim: int) -> np.ndarray:
    return a if ndim == 1 else a[:, None]


@dataclass(frozen=True, eq=False)
class Lattice:
    """Dimensionless lattice, Eq. "Eq mec normalizada".

    u'' + u + eps [2 zeta_eps u' +- u^3 + sum_k chi_l^(k) Delta_k{u} + mu(n) u]
        + eps^2 sum_k chi_nl^(k) [(u_n - u_{n+k})^3 + (u_n - u_{n-k})^3] = -K_n cos(Theta t)

    Parameters
    ----------
    chain : Chain
    mu_of_t : callable, optional
        ``mu_of_t(t) -> array (N,)`` replacing ``chain.mu`` (disorder switched in time).
    """

    chain: Chain
    mu_of_t: Callable[[float], np.ndarray] | None = None

    name = "lattice"

    @property
    def n_state(self) -> int:
        return 2 * self.chain.N

    def initial_state(self, kind: Any = "rest") -> np.ndarray:
        """From rest (u = u' = 0), or an explicit state of length 2N."""
        N = self.chain.N
        if isinstance(kind, str):
            if kind not in ("rest", "zero"):
                raise ParameterError([("y0", f"unknown initial state {kind!r}; use 'rest' or an array")])
            return np.zeros(2 * N)
        return explicit_state(kind, 2 * N, "y0")

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """dy/dt, shape of ``y`` ((2N,) or (2N, B))."""
        c = self.chain
        N = c.N
        u, v = y[:N], y[N:]
        nd = y.ndim
        mu = c.mu if self.mu_of_t is None else np.asarray(self.mu_of_t(t), dtype=float)
        lin = site_force(u, v, _col(c.zeta_eps, nd), _col(mu, nd), c.sign)
        lin = lin + coupling_force(u, c.chi_l, c.chi_nl, c.boundary, c.eps)
        acc = -u - c.eps * lin - _col(c.K, nd) * np.cos(c.Theta * t)
        return np.concatenate([v, acc], axis=0)

    def energy(self, y: np.ndarray) -> np.ndarray:
        """Mechanical energy of the unforced, undamped lattice (constant when zeta = K = 0)."""
        c = self.chain
        N = c.N
        u, v = y[:N], y[N:]
        E = 0.5 * np.sum(v**2 + u**2, axis=0)
        E = E + c.eps * (np.sum(c.sign * u**4 / 4 + _col(c.mu, y.ndim) * u**2 / 2, axis=0)
                         + coupling_energy(u, c.chi_l, c.chi_nl, c.boundary, c.eps))
        return E

    def displacement(self, y: np.ndarray) -> np.ndarray:
        return y[: self.chain.N]


@dataclass(frozen=True, eq=False)
class DimensionalLattice:
    """Eq. "Equação mecânica dim" in SI units (per unit mass); accepts beta = 0.

    U'' + 2 zeta_n omega0 U' + omega0^2 U + f(n) U +- beta U^3 + sum_k C_l^(k) Delta_k{U}
        + sum_k C_nl^(k) [(U_n - U_{n+k})^3 + (U_n - U_{n-k})^3] = -F_n cos(Omega t_f)
    """

    params: PhysicalParameters

    name = "dimensional-lattice"

    @property
    def n_state(self) -> int:
        return 2 * self.params.N

    def initial_state(self, kind: Any = "rest") -> np.ndarray:
        if isinstance(kind, str):
            return np.zeros(2 * self.params.N)
        return explicit_state(kind, 2 * self.params.N, "y0")

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        p = self.params
        N = p.N
        U, V = y[:N], y[N:]
        nd = y.ndim
        w = p.omega0
        force = (2.0 * _col(p.zeta, nd) * w * V + w**2 * U + _col(p.f, nd) * U + p.sign * p.beta * U**3
                 + coupling_force(U, p.C_l, p.C_nl, p.boundary, 1.0))
        acc = -force - _col(p.F, nd) * np.cos(p.Omega * t)
        return np.concatenate([V, acc], axis=0)

    def displacement(self, y: np.ndarray) -> np.ndarray:
        return y[: self.params.N]
