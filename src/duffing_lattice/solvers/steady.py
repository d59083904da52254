"""Steady state of the amplitude equations as an event of the integration.

Eq. "critério de regime permanente": max_n |dA_n/dt| < TOL_D1 = 1e-7 and max_n |d^2A_n/dt^2| < TOL_D2 = 1e-8
(:mod:`duffing_lattice.defaults`).
The first derivative is the right-hand side the integrator already holds after each step (free);
the second, d^2A/dt^2 = J(A) dA/dt for the autonomous rotating-frame system, is computed only when
the first test passes, by a central difference along dA/dt (two extra evaluations).

A run that ends without meeting the criterion is labelled from the recurrence of its late
trajectory (:func:`classify_late`): ``periodic`` (a limit cycle: the sequence of maxima of
sum_n |A_n|^2 repeats with some period m <= 8, to 1 % of its range), ``not_converged`` (still settling: the
oscillation shrinks), or ``irregular`` (bounded, non-recurring).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..defaults import FD_REL, TOL_D1, TOL_D2
from ..status import Status

Rhs = Callable[[float, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class SteadyCriterion:
    """Thresholds of Eq. "critério de regime permanente" (defaults: ``defaults.TOL_D1``, ``TOL_D2``)."""

    tol_d1: float = TOL_D1
    tol_d2: float = TOL_D2

    def site_modulus(self, dy: np.ndarray) -> np.ndarray:
        N = dy.shape[0] // 2
        return np.hypot(dy[:N], dy[N:])

    def second_derivative(self, fun: Rhs, t: float, y: np.ndarray, f: np.ndarray) -> np.ndarray:
        """J(y) f by a central difference along f (relative step ``defaults.FD_REL``), shape of y."""
        nf = np.max(np.abs(f))
        if nf == 0.0:
            return np.zeros_like(f)
        h = FD_REL * max(1.0, np.max(np.abs(y))) / nf
        return (fun(t, y + h * f) - fun(t, y - h * f)) / (2.0 * h)

    def met(self, fun: Rhs, t: float, y: np.ndarray, f: np.ndarray | None) -> tuple[bool, int]:
        """(criterion met, extra rhs evaluations used)."""
        extra = 0
        if f is None:
            f = fun(t, y)
            extra += 1
        if np.max(self.site_modulus(f)) >= self.tol_d1:
            return False, extra
        d2 = self.second_derivative(fun, t, y, f)
        return bool(np.max(self.site_modulus(d2)) < self.tol_d2), extra + 2


def _local_maxima(s: np.ndarray) -> np.ndarray:
    """Values of the interior local maxima, refined by a parabola through each peak."""
    i = np.flatnonzero((s[1:-1] > s[:-2]) & (s[1:-1] >= s[2:])) + 1
    y0, y1, y2 = s[i - 1], s[i], s[i + 1]
    den = y0 - 2.0 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den < 0, y1 - 0.125 * (y2 - y0) ** 2 / den, y1)


def classify_late(s: np.ndarray, *, rtol: float = 1e-2, max_period: int = 8) -> Status:
    """Label a bounded run that did not meet the criterion from a late scalar observable.

    Parameters
    ----------
    s : ndarray, shape (M,)
        Observable sampled uniformly over the late part of the run (e.g. sum_n |A_n|^2).
    rtol : float
        Two maxima are "the same" when they differ by less than rtol times the oscillation
        range of ``s``; chaotic runs have maxima that differ by a sizeable part of the range.

    Returns
    -------
    Status.PERIODIC, NOT_CONVERGED or IRREGULAR (a Status equals its label, e.g. ``"periodic"``).
    """
    s = np.asarray(s, dtype=float)
    if s.size < 8:
        return Status.NOT_CONVERGED
    span = float(np.max(s) - np.min(s))
    scale = max(float(np.max(np.abs(s))), 1e-300)
    if span <= 1e-9 * scale:
        return Status.NOT_CONVERGED
    peaks = _local_maxima(s)
    if peaks.size < 3:
        return Status.NOT_CONVERGED  # a monotone drift or too short a window: still settling
    tol = rtol * span
    for m in range(1, min(max_period, (peaks.size - 1) // 2) + 1):
        if np.max(np.abs(peaks[m:] - peaks[:-m])) < tol:
            return Status.PERIODIC
    q = max(s.size // 4, 2)
    if np.ptp(s[-q:]) < 0.5 * np.ptp(s[:q]):
        return Status.NOT_CONVERGED  # the oscillation is dying out
    d = np.diff(peaks)
    if d.size >= 4 and (np.all(d <= 0) or np.all(d >= 0)):
        return Status.NOT_CONVERGED  # maxima creeping monotonically towards a cycle
    return Status.IRREGULAR
