"""The physics the compiled stepper is told about: observers and the steady-state event.

Plug-ins for :func:`duffing_lattice.solvers.stepper.make_integrator` (protocols in that module's
docstring). Each observer reads the DOP853 dense output at requested times inside an accepted step;
the window observables are O(B N) or O(B M) whatever the number of steps.

Observer (state tuples built by :func:`window_state`)
-----------------------------------------------------
``WINDOW``  samples at t_j = t_start + j dt, j < M, the record at ``t_record`` and the samples at
            ``t_eval``. On the lattice (Eq. "Eq mec normalizada") the window keeps the running
            max_j |u_n(t_j)| and the harmonic sums S_h[n] = sum_j u_n(t_j) exp(-i h Theta t_j)
            for the harmonics h of the forcing frequency Theta; on an amplitude model (Eq.
            "soliton", state [Re A; Im A]) max_j |A_n(t_j)| and the late-window power
            sum_n |A_n(t_j)|^2 at each sample. One observer for every model, so that one compiled
            lane loop serves them all (the right-hand side is its argument).

Window state ``(t_start (B,), dt (B,), M, next_j (W,), n_window (B,), max_abs (B, N), lane (2, W),
Theta (B,), harm (H,), phasor (2, H, W), rotation (2, H, W), re (B, H, N), im (B, H, N), u (N,)
scratch, power (B, M'), lattice)`` (each trajectory its own window, e.g. whole periods of its own
Theta; ``lane`` holds the start and step of the lane's trajectory; H = 0 for an amplitude model,
M' = 0 for the lattice); record ``(t_record (B,) (NaN: off), recorded (W,), y_record (B, n),
lane_t (W,))``; samples ``(t_eval (n_eval,), next_e (W,), samples (B, n_eval, n))``.

The lattice's harmonic sums use a phasor recurrence: exp(-i h Theta t_j) is the previous sample's
times exp(-i h Theta dt), re-anchored on cos / sin every :data:`ANCHOR` samples (the drift stays
at rounding level, ~1e-14), instead of two trig calls per harmonic and sample.

Events
------
``STEADY``    Eq. "critério de regime permanente": max_n |dA_n/dt| < tol_d1 and
              max_n |d2A_n/dt2| < tol_d2 ends the run ``CONVERGED``. The first is read from the
              derivative at the end of the step (the FSAL stage, no extra cost); only when it holds
              is d2A/dt2 = J(A) dA/dt estimated by a central difference along f (2 evaluations, step
              ``FD_REL`` max(1, max|y|) / max|f|), as ``solvers.steady.SteadyCriterion`` does.
              State ``(enabled, tol_d1, tol_d2, fd_rel, delta (W,))``; the lattice's runs (and
              any run without the criterion) pass ``enabled = False``, so that one compiled loop
              serves every model.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from ..status import CONVERGED
from .dop853 import INTERPOLATOR_POWER
from .stepper import Event, FloatArray, Observer, dense_value

__all__ = ["WINDOW", "STEADY", "window_state", "steady_state"]

#: Samples between exact evaluations of the lattice window's phasors.
ANCHOR = 256


# --- window, record and samples: which times lie in (t_old, t_new] -------------------------------
@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _window_due(win: tuple[Any, ...], b: int, t_new: float) -> bool:
    M, next_j, lane = win[2], win[3], win[6]
    return M > 0 and next_j[b] < M and lane[0, b] + next_j[b] * lane[1, b] <= t_new


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _record_due(rec: tuple[Any, ...], b: int, t_old: float, t_new: float) -> bool:
    recorded, t_rec = rec[1], rec[3][b]
    return (not math.isnan(t_rec)) and (not recorded[b]) and t_old < t_rec and t_rec <= t_new


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _samples_due(smp: tuple[Any, ...], b: int, t_new: float) -> bool:
    t_eval, next_e = smp[0], smp[1]
    return next_e[b] < t_eval.size and t_eval[next_e[b]] <= t_new


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _record_update(rec: tuple[Any, ...], b: int, q: int, t_old: float, t_new: float, F: FloatArray,
                   y: FloatArray) -> None:
    recorded, y_rec, t_rec = rec[1], rec[2], rec[3][b]
    if (not math.isnan(t_rec)) and (not recorded[b]) and t_old < t_rec and t_rec <= t_new:
        x = (t_rec - t_old) / (t_new - t_old)
        for i in range(y.shape[0]):
            y_rec[q, i] = dense_value(F, y, i, b, x)
        recorded[b] = True


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _samples_update(smp: tuple[Any, ...], b: int, q: int, t_old: float, t_new: float, F: FloatArray,
                    y: FloatArray) -> None:
    t_eval, next_e, samples = smp
    hd = t_new - t_old
    while next_e[b] < t_eval.size and t_eval[next_e[b]] <= t_new:
        x = (t_eval[next_e[b]] - t_old) / hd
        for i in range(y.shape[0]):
            samples[q, next_e[b], i] = dense_value(F, y, i, b, x)
        next_e[b] += 1


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _reset(obs: tuple[Any, ...], b: int, q: int) -> None:
    win, rec, smp = obs
    win[3][b] = 0
    lane = win[6]
    lane[0, b] = win[0][q]
    lane[1, b] = win[1][q]
    rec[1][b] = False
    rec[3][b] = rec[0][q]
    smp[1][b] = 0


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _window_reset(obs: tuple[Any, ...], b: int, q: int) -> None:
    _reset(obs, b, q)
    win = obs[0]
    Theta, harm, rot = win[7][q], win[8], win[10]
    for k in range(harm.size):
        w = (harm[k] * Theta) * win[1][q]
        rot[0, k, b] = math.cos(w)
        rot[1, k, b] = -math.sin(w)


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _due(obs: tuple[Any, ...], b: int, t_old: float, t_new: float) -> bool:
    win, rec, smp = obs
    return _window_due(win, b, t_new) or _record_due(rec, b, t_old, t_new) or _samples_due(smp, b, t_new)


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _retire(obs: tuple[Any, ...], b: int, q: int) -> None:
    win = obs[0]
    win[4][q] = win[3][b]


# --- the lattice window: max |u_n| and the harmonic sums at h Theta -------------------------------
@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _lattice_window(win: tuple[Any, ...], b: int, q: int, t_old: float, t_new: float, F: FloatArray,
                    y: FloatArray) -> None:
    M, next_j, max_abs, lane, Theta_all, harm, ph, rot, re, im, u = (win[2], win[3], win[5], win[6], win[7],
                                                                     win[8], win[9], win[10], win[11], win[12],
                                                                     win[13])
    Theta = Theta_all[q]
    N = y.shape[0] // 2
    hd = t_new - t_old
    while M > 0 and next_j[b] < M:
        j = next_j[b]
        tj = lane[0, b] + j * lane[1, b]
        if not (tj <= t_new):
            break
        x = (tj - t_old) / hd
        for k in range(harm.size):
            if j % ANCHOR == 0:
                ang = (harm[k] * Theta) * tj
                ph[0, k, b] = math.cos(ang)
                ph[1, k, b] = -math.sin(ang)
            else:
                pr = ph[0, k, b]
                pi = ph[1, k, b]
                ph[0, k, b] = pr * rot[0, k, b] - pi * rot[1, k, b]
                ph[1, k, b] = pr * rot[1, k, b] + pi * rot[0, k, b]
        # u_n(t_j) for every site: dense_value's Horner steps, site innermost (SIMD), same order
        for i in range(N):
            u[i] = 0.0
        for r in range(INTERPOLATOR_POWER - 1, -1, -1):
            m = x if (INTERPOLATOR_POWER - 1 - r) % 2 == 0 else 1.0 - x
            for i in range(N):
                u[i] = (u[i] + F[r, i, b]) * m
        for i in range(N):
            u[i] += y[i, b]
            au = abs(u[i])
            max_abs[q, i] = au if au > max_abs[q, i] else max_abs[q, i]
        for k in range(harm.size):
            pr = ph[0, k, b]
            pi = ph[1, k, b]
            for i in range(N):
                re[q, k, i] += u[i] * pr
                im[q, k, i] += u[i] * pi
        next_j[b] += 1


# --- the amplitude window: max |A_n| and sum_n |A_n|^2 per sample ---------------------------------
@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _amplitude_window(win: tuple[Any, ...], b: int, q: int, t_old: float, t_new: float, F: FloatArray,
                      y: FloatArray) -> None:
    M, next_j, max_abs, lane, power = win[2], win[3], win[5], win[6], win[14]
    N = y.shape[0] // 2
    hd = t_new - t_old
    while M > 0 and next_j[b] < M:
        tj = lane[0, b] + next_j[b] * lane[1, b]
        if not (tj <= t_new):
            break
        x = (tj - t_old) / hd
        pw = 0.0
        for i in range(N):
            ar = dense_value(F, y, i, b, x)
            ai = dense_value(F, y, N + i, b, x)
            a2 = ar * ar + ai * ai
            pw += a2
            aa = math.sqrt(a2)
            if aa > max_abs[q, i]:
                max_abs[q, i] = aa
        power[q, next_j[b]] = pw
        next_j[b] += 1


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _window_update(obs: tuple[Any, ...], b: int, q: int, t_old: float, t_new: float, F: FloatArray,
                   y: FloatArray) -> None:
    win, rec, smp = obs
    if win[15]:
        _lattice_window(win, b, q, t_old, t_new, F, y)
    else:
        _amplitude_window(win, b, q, t_old, t_new, F, y)
    _record_update(rec, b, q, t_old, t_new, F, y)
    _samples_update(smp, b, q, t_old, t_new, F, y)


WINDOW = Observer(reset=_window_reset, due=_due, update=_window_update, retire=_retire)


# --- the steady-state criterion (Eq. "critério de regime permanente") ----------------------------
@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _steady_probes(ev: tuple[Any, ...]) -> int:
    return 2


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _steady_test(ev: tuple[Any, ...], b: int, y: FloatArray, f: FloatArray) -> bool:
    """max_n |dA_n/dt| < tol_d1 (from the FSAL derivative); sets the difference step if so."""
    enabled, tol_d1, _tol_d2, fd_rel, delta = ev
    if not enabled:
        return False
    n = y.shape[0]
    N = n // 2
    d1 = 0.0
    for i in range(N):
        m2 = math.hypot(f[i, b], f[N + i, b])
        if not (m2 <= d1):
            d1 = m2
    if not (d1 < tol_d1):
        return False
    ymax = 1.0
    fmax = 0.0
    for i in range(n):
        if abs(y[i, b]) > ymax:
            ymax = abs(y[i, b])
        if abs(f[i, b]) > fmax:
            fmax = abs(f[i, b])
    delta[b] = fd_rel * ymax / fmax if fmax > 0.0 else 0.0
    return True


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _steady_probe(ev: tuple[Any, ...], k: int, b: int, candidate: bool, y: FloatArray, f: FloatArray,
                  out: FloatArray) -> None:
    """y + delta f (k = 0) and y - delta f (k = 1); delta = 0 on other lanes."""
    delta = ev[4]
    d = delta[b] if candidate else 0.0
    if k == 0:
        for i in range(y.shape[0]):
            out[i, b] = y[i, b] + d * f[i, b]
    else:
        for i in range(y.shape[0]):
            out[i, b] = y[i, b] - d * f[i, b]


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _steady_decide(ev: tuple[Any, ...], b: int, values: FloatArray) -> int:
    """max_n |d2A_n/dt2| < tol_d2, with d2A/dt2 = (f(y + d f) - f(y - d f)) / (2 d)."""
    _enabled, _tol_d1, tol_d2, _fd_rel, delta = ev
    N = values.shape[1] // 2
    d2 = 0.0
    if delta[b] > 0.0:
        inv = 1.0 / (2.0 * delta[b])
        for i in range(N):
            gr = (values[0, i, b] - values[1, i, b]) * inv
            gi = (values[0, N + i, b] - values[1, N + i, b]) * inv
            m2 = math.hypot(gr, gi)
            if not (m2 <= d2):
                d2 = m2
    return CONVERGED if d2 < tol_d2 else -1


STEADY = Event(probes=_steady_probes, test=_steady_test, probe=_steady_probe, decide=_steady_decide)




def steady_state(enabled: bool, tol_d1: float, tol_d2: float, fd_rel: float, lanes: int) -> tuple[Any, ...]:
    """The state of :data:`STEADY` for a lane group of ``lanes``."""
    return (bool(enabled), float(tol_d1), float(tol_d2), float(fd_rel), np.zeros(lanes))


def window_state(lattice: bool, t_start: FloatArray, dt: FloatArray, M: int, n_window: Any, max_abs: FloatArray,
                 Theta: FloatArray, harm: Any, sums_re: FloatArray, sums_im: FloatArray, power: FloatArray,
                 N: int, lanes: int) -> tuple[Any, ...]:
    """The window part of :data:`WINDOW`'s state for a lane group of ``lanes`` (module docstring);
    the same types for every model, so that one compiled loop serves them all."""
    H = int(np.asarray(harm).size)
    return (t_start, dt, np.int64(M), np.zeros(lanes, dtype=np.int64), n_window, max_abs, np.zeros((2, lanes)),
            Theta, harm, np.zeros((2, H, lanes)), np.zeros((2, H, lanes)), sums_re, sums_im, np.zeros(N), power,
            bool(lattice))
