"""A small dense pseudo-arclength continuation (Keller) for any smooth map H: R^(m+1) -> R^m.

The steady-state continuation of :mod:`duffing_lattice.solvers.continuation` is specialised to
F(y, p) of the amplitude equations with its banded Jacobian. The curves of this module's callers
live in other spaces: the extended systems of fold and Hopf points (:mod:`.bifurcation`, unknowns
(y, v, p1, p2)), the periodic orbits of the full lattice (:mod:`.lattice_continuation`, unknowns
(y0, Theta)) and the bifurcating branch of a branch point. All have m <= a few hundred, so the
bordered system is solved densely:

    [ H_x(x)  ] dx = [ -H(x)                 ]
    [ t_prev' ]      [ -(t_prev . (x - x_pred)) ]

with the tangent of the previous point, the predictor x_pred = x_prev + ds t_prev. The tangent at
a converged point solves [H_x; t_prev'] t = [0; 1], normalised and oriented along t_prev.

``chord=True`` keeps the Jacobian of the previous point for every corrector iteration (the chord
method): each iteration then costs one evaluation of H, which pays off when H_x is expensive
(a monodromy matrix); the Jacobian is evaluated once per accepted point, for its tangent.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..status import Status

__all__ = ["PalcPath", "palc", "tangent", "correct"]

Vector = np.ndarray
Residual = Callable[[Vector], Vector]
JacobianFn = Callable[[Vector], np.ndarray]


@dataclass(frozen=True, eq=False)
class PalcPath:
    """The points of a continued curve, row by row.

    Attributes
    ----------
    x : ndarray, shape (M, m + 1)
        The points (the start first).
    t : ndarray, shape (M, m + 1)
        Unit tangents there.
    iterations : ndarray of int, shape (M,)
        Corrector iterations of each point (0 for the start).
    residual : ndarray, shape (M,)
        max |H| at each point.
    status : Status
        COMPLETED (a bound was crossed), NOT_CONVERGED (max_points reached) or FAILED (the step
        fell below ds_min).
    message : str
    wall_s : float
    """

    x: np.ndarray
    t: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    status: Status
    message: str
    wall_s: float

    def __len__(self) -> int:
        return int(self.x.shape[0])


class CorrectorFailed(Exception):
    """The corrector did not converge (the caller halves the step)."""


def tangent(Hx: np.ndarray, t_ref: Vector) -> Vector:
    """Unit tangent of the curve H = 0 where its Jacobian is ``Hx`` (m, m + 1), along ``t_ref``."""
    m = Hx.shape[0]
    M = np.vstack([Hx, t_ref[None, :]])
    rhs = np.zeros(m + 1)
    rhs[-1] = 1.0
    try:
        z = np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError as exc:
        raise CorrectorFailed(f"singular bordered matrix for the tangent: {exc}") from None
    z = z / np.linalg.norm(z)
    return z if float(np.dot(z, t_ref)) >= 0.0 else -z


#: A corrector iterate further than this many step lengths from the last point is refused.
TRUST_RADIUS = 10.0


def correct(H: Residual, Hx: JacobianFn, x_a: Vector, t_a: Vector, s: float, *, tol: float,
            step_tol: float, max_iter: int, J_frozen: np.ndarray | None = None) -> tuple[Vector, int, float]:
    """Newton (or chord, when ``J_frozen`` is given) on H(x) = 0, t_a . (x - x_a) = s.

    Returns (x, iterations, max|H|); raises :class:`CorrectorFailed`.
    """
    x = x_a + s * t_a
    r = H(x)
    for it in range(1, max_iter + 1):
        J = J_frozen if J_frozen is not None else Hx(x)
        M = np.vstack([J, t_a[None, :]])
        rhs = -np.concatenate([r, [float(np.dot(t_a, x - x_a)) - s]])
        try:
            dx = np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError as exc:
            raise CorrectorFailed(f"singular bordered matrix: {exc}") from None
        x = x + dx
        if not np.all(np.isfinite(x)):
            raise CorrectorFailed("non-finite corrector iterate")
        # A Newton iterate far from the predictor has jumped to another part of the curve (or out
        # of the parameter domain): refuse it, so that the step is shortened.
        if s and float(np.linalg.norm(x - x_a)) > TRUST_RADIUS * abs(s):
            raise CorrectorFailed(f"corrector left the trust region ({TRUST_RADIUS:g} x the step)")
        r = H(x)
        res = float(np.max(np.abs(r)))
        if not np.isfinite(res):
            raise CorrectorFailed("non-finite residual")
        if res <= tol and float(np.max(np.abs(dx))) <= step_tol * (1.0 + float(np.max(np.abs(x)))):
            return x, it, res
    raise CorrectorFailed(f"corrector did not converge in {max_iter} iterations (max|H| = {res:.3g})")


def palc(H: Residual, Hx: JacobianFn, x0: Vector, t0: Vector, *, ds: float = 1e-3, ds_min: float = 1e-9,
         ds_max: float = 1e-1, max_points: int = 500, tol: float = 1e-10, step_tol: float = 1e-8,
         max_iter: int = 8, grow_iter: int | None = None, chord: bool = False,
         bounds: tuple[int, float, float] | None = None,
         stop: Callable[[Vector], bool] | None = None,
         on_point: Callable[[Vector, Vector, np.ndarray], None] | None = None) -> PalcPath:
    """Follow the curve H(x) = 0 from a point x0 (H(x0) ~ 0) along the direction t0.

    Parameters
    ----------
    H : callable x (m + 1,) -> (m,)
    Hx : callable x -> (m, m + 1)
        Jacobian of H.
    x0, t0 : ndarray, shape (m + 1,)
        Start (corrected first, by Newton orthogonal to t0) and initial direction (normalised here;
        the first tangent is the true one oriented along t0).
    ds, ds_min, ds_max : float
        Step control in arclength (Euclidean norm of x): grow by 1.5 after a corrector of at most
        ``grow_iter`` iterations (default a third of ``max_iter``), shrink by 0.7 after one of
        ``max_iter - 1`` or more, halve after a failure or a turn of the tangent by more than 60
        degrees.
    bounds : (index, lo, hi), optional
        Stop (status COMPLETED) once x[index] leaves [lo, hi].
    stop : callable x -> bool, optional
        Stop (COMPLETED) after the point where it returns True.
    on_point : callable (x, t, Hx) -> None, optional
        Called at each accepted point (the start included) with its Jacobian, e.g. to record
        eigenvalues or Floquet multipliers.
    """
    t_wall = time.perf_counter()
    t0 = np.asarray(t0, dtype=float)
    t0 = t0 / np.linalg.norm(t0)
    xs: list[Vector] = []
    ts: list[Vector] = []
    its: list[int] = []
    res: list[float] = []

    def done(status: Status, msg: str) -> PalcPath:
        return PalcPath(x=np.array(xs), t=np.array(ts), iterations=np.array(its, dtype=int),
                        residual=np.array(res), status=status, message=msg,
                        wall_s=time.perf_counter() - t_wall)

    def keep(x: Vector, t: Vector, J: np.ndarray, it: int, r: float) -> None:
        xs.append(x)
        ts.append(t)
        its.append(it)
        res.append(r)
        if on_point is not None:
            on_point(x, t, J)

    try:
        x, it0, r0 = correct(H, Hx, np.asarray(x0, dtype=float), t0, 0.0, tol=tol, step_tol=step_tol,
                             max_iter=max(max_iter, 20))
        J = Hx(x)
        t = tangent(J, t0)
    except CorrectorFailed as exc:
        return done(Status.FAILED, f"no start: {exc}")
    keep(x, t, J, it0, r0)
    h = ds
    while len(xs) < max_points:
        try:
            xn, it, rn = correct(H, Hx, x, t, h, tol=tol, step_tol=step_tol, max_iter=max_iter,
                                 J_frozen=J if chord else None)
            Jn = Hx(xn)
            tn = tangent(Jn, t)
        except CorrectorFailed as exc:
            h *= 0.5
            if h < ds_min:
                return done(Status.FAILED, f"step fell below ds_min = {ds_min} ({exc})")
            continue
        if float(np.dot(tn, t)) < 0.5 and h > ds_min:
            h = max(0.5 * h, ds_min)
            continue
        x, t, J = xn, tn, Jn
        keep(x, t, J, it, rn)
        if bounds is not None and not (bounds[1] <= x[bounds[0]] <= bounds[2]):
            return done(Status.COMPLETED, f"x[{bounds[0]}] = {x[bounds[0]]:.12g} left [{bounds[1]}, {bounds[2]}]")
        if stop is not None and stop(x):
            return done(Status.COMPLETED, "stop condition met")
        if it <= (max(1, max_iter // 3) if grow_iter is None else grow_iter):
            h = min(1.5 * h, ds_max)
        elif it >= max_iter - 1:
            h = max(0.7 * h, ds_min)
    return done(Status.NOT_CONVERGED, f"max_points = {max_points} reached")
