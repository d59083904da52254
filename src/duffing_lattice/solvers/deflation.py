"""Coexisting steady states of the amplitude equations by deflated Newton (Farrell et al. 2015).

Once the roots r_1..r_k of F(y) = 0 (Eq. "soliton", dA/dt = 0, split layout) are known, Newton
is run on the deflated map

    D(y) = m(y) F(y),   m(y) = prod_i (1 / ||y - r_i||^q + shift),

which has the same other roots but none at the r_i, so the iteration cannot return to them.
Its Newton step is the plain one rescaled (Sherman-Morrison): with d = -J^{-1} F,

    d_D = d / (1 + (grad m . d) / m),   grad m / m = sum_i -q (y - r_i) / ||y - r_i||^2
                                                     * (1 / ||y - r_i||^q) / (1 / ||y - r_i||^q + shift),

so each iteration costs one factorization of the analytic Jacobian J
(:func:`~duffing_lattice.solvers.newton.jacobian`). A converged deflated iterate is polished by
plain Newton (:func:`~duffing_lattice.solvers.newton.newton_steady`) and kept if it is new;
its linear stability is read from the eigenvalues of the rotating-frame Jacobian.

Farrell, Birkisson & Funke, "Deflation techniques for finding distinct solutions of nonlinear
partial differential equations", SIAM J. Sci. Comput. 37 (2015) A2026.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ..equations.state import join_complex, split_complex
from ..errors import ParameterError
from ..params import Chain
from .newton import as_equation, eigenvalues, jacobian, newton_steady

__all__ = ["CoexistingStates", "deflated_newton", "coexisting_states"]


@dataclass(frozen=True, eq=False)
class CoexistingStates:
    """The distinct steady states found at one parameter point.

    Attributes
    ----------
    A : complex ndarray (S, N)
    stable : ndarray (S,) of bool
    n_unstable : ndarray (S,) of int
    residual : ndarray (S,)
    attempts : int
        Deflated Newton runs (starts) made.
    found_by : ndarray (S,) of int
        The start that found each state.
    """

    A: np.ndarray
    stable: np.ndarray
    n_unstable: np.ndarray
    residual: np.ndarray
    attempts: int
    found_by: np.ndarray
    chain: Chain = field(repr=False)
    model: str = "order2"
    settings: dict[str, Any] = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return int(self.A.shape[0])

    def match(self, A: np.ndarray, tol: float = 1e-6) -> int:
        """Index of the state within ``tol`` (max norm) of A, or -1."""
        if len(self) == 0:
            return -1
        d = np.max(np.abs(self.A - np.asarray(A)[None, :]), axis=1)
        k = int(np.argmin(d))
        return k if d[k] <= tol else -1


def _log_m_and_grad(y: np.ndarray, R: Sequence[np.ndarray], power: float, shift: float) -> tuple[float, np.ndarray]:
    logm = 0.0
    g = np.zeros_like(y)
    for r in R:
        e = y - r
        n2 = float(e @ e)
        if n2 == 0.0:
            return np.inf, g
        inv = n2 ** (-power / 2.0)
        logm += float(np.log(inv + shift))
        g += -power * e / n2 * inv / (inv + shift)
    return logm, g


def deflated_newton(eq: Any, y0: np.ndarray, roots: Sequence[np.ndarray], *, power: float = 2.0,
                    shift: float = 1.0, tol: float = 1e-10, max_iter: int = 100,
                    bound: float = 1e2) -> tuple[np.ndarray | None, int]:
    """Deflated Newton from y0 (split layout) away from ``roots``: (y or None, iterations).

    Damped: the step is halved (at most 12 times) until ||m F|| decreases.
    """
    y = np.array(y0, dtype=float)
    R = [np.asarray(r, dtype=float) for r in roots]

    def deflated_norm(v: np.ndarray) -> tuple[float, np.ndarray]:
        F = split_complex(eq.G(join_complex(v)))
        logm, _ = _log_m_and_grad(v, R, power, shift)
        with np.errstate(over="ignore", invalid="ignore"):
            return float(np.exp(logm) * np.linalg.norm(F)), F

    nD, F = deflated_norm(y)
    for it in range(1, max_iter + 1):
        if not np.all(np.isfinite(F)):
            return None, it
        if float(np.max(np.abs(F))) < tol:
            return y, it
        J = np.asarray(jacobian(eq, join_complex(y)))
        try:
            d = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            return None, it
        _, g = _log_m_and_grad(y, R, power, shift)
        den = 1.0 + float(g @ d)
        if den == 0.0 or not np.isfinite(den):
            return None, it
        step = d / den
        lam = 1.0
        for _ in range(8):
            y_new = y + lam * step
            n_new, F_new = deflated_norm(y_new)
            if np.isfinite(n_new) and n_new < nD:
                break
            lam *= 0.5
        y, nD, F = y_new, n_new, F_new
        if not np.all(np.isfinite(y)) or float(np.max(np.abs(y))) > bound:
            return None, it
    return None, max_iter


def coexisting_states(chain: Chain, model: str = "order2", *, starts: Sequence[Any] | None = None,
                      n_random: int = 20, seed: int = 0, scale: float = 1.0, n_local: int = 3,
                      local_scale: float = 0.1, power: float = 2.0, shift: float = 1.0, tol: float = 1e-11,
                      max_iter: int = 40, max_attempts: int = 200, terms: str | None = None) -> CoexistingStates:
    """Every steady state the deflated Newton finds from a set of starts, with its stability.

    Parameters
    ----------
    starts : sequence of complex arrays (N,), optional
        First initial guesses (default: the lattice at rest, A = -Lambda); then ``n_random``
        random states rest + scale (x + i y), x, y standard normal, from ``seed``. Every start is
        deflated by all the states found before it (and retried until it finds nothing new);
        each new state adds ``n_local`` starts state + local_scale (x + i y) to the queue.
    max_attempts : int
        Deflated Newton runs at most.
    power, shift : float
        The deflation operator's q and shift.
    """
    if n_random < 0 or n_local < 0:
        raise ParameterError([("n_random", f"n_random and n_local must be >= 0, got {n_random!r}, {n_local!r}")])
    eq = as_equation(chain, model, terms)
    N = chain.N
    rng = np.random.default_rng(seed)
    rest = -chain.Lambda.astype(complex)
    queue: list[np.ndarray] = [np.asarray(s, dtype=complex) for s in starts] if starts is not None else [rest]
    queue += [rest + scale * (rng.normal(size=N) + 1j * rng.normal(size=N)) for _ in range(n_random)]
    roots: list[np.ndarray] = []
    found_by: list[int] = []
    attempts = 0
    k = 0
    while k < len(queue) and attempts < max_attempts:
        y0 = split_complex(queue[k])
        for _ in range(4):            # deflate again from the same start until nothing new
            attempts += 1
            y, _ = deflated_newton(eq, y0, roots, power=power, shift=shift, tol=1e-8, max_iter=max_iter)
            if y is None:
                break
            if float(np.max(np.abs(eq.G(join_complex(y))))) > tol:
                # polish undamped: at round-off level the damped line search finds no decrease
                r = newton_steady(eq, A0=join_complex(y), tol=tol, max_iter=30, damped=False)
                if not r.converged:
                    break
                y = split_complex(r.A)
            yr = y
            if any(float(np.max(np.abs(yr - q))) < 1e-7 for q in roots):
                break
            roots.append(yr)
            found_by.append(k)
            # explore the new state's neighbourhood: the states born with it at a fold lie close
            queue += [join_complex(yr) + local_scale * (rng.normal(size=N) + 1j * rng.normal(size=N)) for _ in range(n_local)]
        k += 1
    A = np.array([join_complex(r) for r in roots]).reshape(-1, N)
    nu = np.array([int(np.sum(eigenvalues(eq, a).real > 0)) for a in A], dtype=int)
    res = np.array([float(np.max(np.abs(eq.G(a)))) for a in A])
    return CoexistingStates(A=A, stable=nu == 0, n_unstable=nu, residual=res, attempts=attempts,
                            found_by=np.array(found_by, dtype=int), chain=chain, model=model,
                            settings=dict(n_random=n_random, seed=seed, scale=scale, n_local=n_local,
                                          local_scale=local_scale, power=power, shift=shift,
                                          tol=tol, terms=terms))
