"""Exact periodic orbits of the full lattice without waiting for transients to die.

(Steady states of the amplitude equations: :func:`duffing_lattice.solvers.newton.newton_steady`.)

* :func:`periodic_orbit`: Newton shooting on the period map of the full lattice over one forcing
  period T = 2 pi / Theta, with the variational equations for the monodromy matrix; its Floquet
  multipliers are the eigenvalues of that matrix.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, cast

import numpy as np
from scipy.integrate import solve_ivp

from ..equations.lattice import Lattice
from ..status import Status
from .results import Result


def complex_step_jacobian(fun: Callable[[float, np.ndarray], np.ndarray], t: float, y: np.ndarray,
                          h: float = 1e-30) -> np.ndarray:
    """Exact Jacobian of an analytic rhs (the lattice is polynomial in y) in one batched call."""
    n = y.size
    Y = y[:, None] + 1j * h * np.eye(n)
    return fun(t, Y).imag / h


def period_map(eq: Any, y0: np.ndarray, *, rtol: float = 1e-12, atol: float = 1e-14,
               monodromy: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """State after one forcing period from y0 and, optionally, the monodromy matrix dy(T)/dy0."""
    n = y0.size
    T = 2.0 * np.pi / eq.chain.Theta
    if not monodromy:
        sol = solve_ivp(eq.rhs, (0.0, T), y0, method="DOP853", rtol=rtol, atol=atol)
        return sol.y[:, -1], None

    def aug(t: float, z: np.ndarray) -> np.ndarray:
        y = z[:n]
        Phi = z[n:].reshape(n, n)
        J = complex_step_jacobian(eq.rhs, t, y)
        return np.concatenate([eq.rhs(t, y), (J @ Phi).ravel()])

    z0 = np.concatenate([y0, np.eye(n).ravel()])
    sol = solve_ivp(aug, (0.0, T), z0, method="DOP853", rtol=rtol, atol=atol)
    z = sol.y[:, -1]
    return z[:n], z[n:].reshape(n, n)


@dataclass(frozen=True, eq=False)
class PeriodicOrbit(Result):
    """A periodic orbit of the lattice found by :func:`periodic_orbit`.

    Attributes
    ----------
    y0 : ndarray, shape (2N,)
        State at t = 0 (phase of the forcing cos(Theta t)).
    floquet : ndarray
        Multipliers, the eigenvalues of the monodromy matrix.
    residual : float
        max |P(y0) - y0| / max(max |y0|, 1).
    iterations : int
        Shooting (Newton) steps.
    status : Status
        CONVERGED or NOT_CONVERGED (max_iter steps).
    """

    y0: np.ndarray
    floquet: np.ndarray
    residual: float
    iterations: int

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED

    @property
    def stable(self) -> bool:
        return bool(np.all(np.abs(self.floquet) < 1.0))


def periodic_orbit(eq: Any, y_guess: np.ndarray, *, tol: float = 1e-11, max_iter: int = 20,
                   rtol: float = 1e-12, atol: float = 1e-14) -> PeriodicOrbit:
    """Newton shooting for y0 with P(y0) = y0, P the period map over T = 2 pi / Theta."""
    y = np.array(y_guess, dtype=float)
    settings = dict(tol=tol, max_iter=max_iter, rtol=rtol, atol=atol)
    scale = max(np.max(np.abs(y)), 1.0)
    res = np.inf
    M = np.eye(y.size)
    for it in range(1, max_iter + 1):
        yT, Mt = period_map(eq, y, rtol=rtol, atol=atol)
        M = cast(np.ndarray, Mt)  # monodromy=True returns the matrix
        r = yT - y
        res = float(np.max(np.abs(r)) / scale)
        if res < tol:
            return PeriodicOrbit(y, np.linalg.eigvals(M), res, it, status=Status.CONVERGED,
                                 message=f"|P(y0) - y0| = {res:.3g} < {tol} after {it} steps", settings=settings)
        y = y - np.linalg.solve(M - np.eye(y.size), r)
    return PeriodicOrbit(y, np.linalg.eigvals(M), res, max_iter, status=Status.NOT_CONVERGED,
                         message=f"not converged in max_iter = {max_iter} steps", settings=settings)


def orbit_harmonics(eq: Any, y0: np.ndarray, harmonics: tuple[int, ...] = (1, 3), samples: int = 4096,
                    rtol: float = 1e-12, atol: float = 1e-14) -> dict[int, np.ndarray]:
    """Complex harmonics c_h of u_n on one period of an orbit, u_n ~ sum_h Re(c_h e^{i h Theta t})."""
    Theta = eq.chain.Theta
    T = 2.0 * np.pi / Theta
    t = np.arange(samples) * (T / samples)
    sol = solve_ivp(eq.rhs, (0.0, T), y0, method="DOP853", rtol=rtol, atol=atol, t_eval=t)
    u = sol.y[: eq.chain.N]
    return {h: 2.0 * (u @ np.exp(-1j * h * Theta * t)) / samples for h in harmonics}


# --- validation against the full lattice ------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _OverPeriods:
    """The lattice seen with period m 2 pi / Theta (for the shooting and harmonic routines)."""

    lattice: Lattice
    periods: int

    @property
    def chain(self) -> Any:
        c = self.lattice.chain
        return c.replace(Theta=c.Theta / self.periods)

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        return self.lattice.rhs(t, y)


@dataclass(frozen=True)
class LatticeResponse:
    harmonic: np.ndarray      # complex harmonic of u_n at Theta / r
    forced: np.ndarray        # complex harmonic of u_n at Theta
    orbit: "PeriodicOrbit"    # period r 2 pi / Theta


def lattice_orbit(model: Any, A_guess: np.ndarray, *, tol: float = 1e-11,
                  samples: int = 2048) -> LatticeResponse:
    """Periodic orbit of the full lattice started from a resonance model's A, and its harmonics
    (``equations/resonances.py``: the primary resonance, r = 1, and the 1/3 subharmonic, r = 3).

    Newton shooting (``solvers.shooting.periodic_orbit``) over ``r`` forcing periods; the
    returned ``harmonic`` is c with u_n ~ Re(c e^{i Theta t / r}) + ..., to compare with 2 A.
    """
    lat = Lattice(model.chain)
    m = model.ratio
    eq = lat if m == 1 else _OverPeriods(lat, m)
    orb = periodic_orbit(eq, model.lattice_state(A_guess), tol=tol)
    co = orbit_harmonics(eq, orb.y0, harmonics=(1, m), samples=samples)
    return LatticeResponse(harmonic=co[1], forced=co[m], orbit=orb)
