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
            "soliton", state [Re A; Im A]) max_j |A_n(t_j)|^2 (integrate_batch returns its root)
            and the late-window power sum_n |A_n(t_j)|^2 at each sample. One observer for every
            model, so that one compiled lane loop serves them all (the right-hand side is its
            argument).

Window state ``(t_start (B,), dt (B,), M, next_j (W,), n_window (B,), max_abs (B, N), lane (2, W),
Theta (B,), harm (H,), phasor (2, H, W) (at the lane's next sample), rho (W, H, 4, CHUNK + 1) (the
phasors of a chunk's samples relative to its first, and their prefix sums), re (B, H, N), im (B,
H, N), x (CHUNK,) a step's samples, power (B, M'), lattice, Z (2, H, 8) a step's basis sums, |u|
(CHUNK,), room (N,) (the maximum pass's margins; an amplitude window's |A_n|^2), basis (7, CHUNK)
and local, a lane's dense output copied once per step ((8, N) of u_n on the lattice, (8, 2N)
else), G (H, 2, 8) a chunk's sums)`` (each trajectory its own window, e.g. whole periods of its
own Theta; ``lane`` holds the start and step of the lane's trajectory; H = 0 for an amplitude
model, M' = 0 for the lattice);
record ``(t_record (B,) (NaN: off), recorded (W,), y_record (B, n), lane_t (W,))``; samples
``(t_eval (n_eval,), next_e (W,), samples (B, n_eval, n))``.

The lattice's harmonic sums need no trig call per sample. Within a chunk of at most :data:`CHUNK`
samples, exp(-i h Theta t_(j0 + c)) = z_(j0) rho_c with rho_c = exp(-i h Theta c dt), a table made
once per trajectory (cos / sin of each c), so z_(j0) factors out of the chunk's sums; z_(j0) is
the previous chunk's times rho_(n), or cos / sin again when the chunk holds a multiple of
:data:`ANCHOR` (the drift stays at rounding level, ~1e-14). The dense output is u_n(t_old + x h)
= y_n + sum_r F_rn phi_r(x) with basis products phi_r that do not depend on the site, so a step
adds sum_r F_rn Z_r + y_n Z_y to S_h[n], where Z_r = sum_j phi_r(x_j) exp(-i h Theta t_j) is
summed once per sample for all sites (in a reassociated, vectorized loop with fused multiply-adds:
the sums' rounding differs from a sum in sample order by ~1e-16 relative): the per-sample cost
does not grow with N. The maximum evaluates u_n at the samples only on the sites where the step's
polynomial can beat the running maximum, so that it is the same value, bitwise, as evaluating
every sample: a cheap bound (the end values plus sum_r |F_rn| max phi_r, :data:`PHI_MAX`) lets
about four fifths of the sites of a step go, the Bernstein coefficients (:data:`BERNSTEIN`) half
of the rest; in a steady oscillation about a tenth of the sites of a step are evaluated.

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
from ..jit import njit

from ..status import CONVERGED
from .dop853 import INTERPOLATOR_POWER
from .stepper import Event, FloatArray, Observer, dense_value, running_max

__all__ = ["WINDOW", "STEADY", "window_state", "steady_state"]

#: Samples between exact evaluations of the lattice window's phasors.
ANCHOR = 256
#: Samples of one step buffered for the lattice window's maximum pass.
CHUNK = 64
#: Relative margin of the bound that lets the maximum pass skip a site (rounding of both sides).
BOUND_MARGIN = 1e-12


def _bernstein_matrix(power: int) -> FloatArray:
    """Row k: the Bernstein coefficient b_k (degree ``power``) of each basis product phi_r of the
    dense output, phi_r(x) = x^(r // 2 + 1) (1 - x)^((r + 1) // 2) (x and 1 - x alternate, x first)."""
    d = power
    M = np.zeros((d + 1, power))
    for r in range(power):
        a, c = r // 2 + 1, (r + 1) // 2
        for j in range(d - a - c + 1):
            M[a + j, r] = math.comb(d - a - c, j) / math.comb(d, a + j)
    return M


#: u(x) = sum_k (y + BERNSTEIN[k] . F) B_k(x) on [0, 1], so |u| <= max_k |y + BERNSTEIN[k] . F| there.
BERNSTEIN = _bernstein_matrix(INTERPOLATOR_POWER)
#: max phi_r on [0, 1] (phi_r = x^a (1 - x)^c: a^a c^c / (a + c)^(a + c)), rounded up by a relative 1e-15.
PHI_MAX = np.array([(r // 2 + 1) ** (r // 2 + 1) * ((r + 1) // 2) ** ((r + 1) // 2) / (r + 1) ** (r + 1)
                    for r in range(INTERPOLATOR_POWER)]) * (1.0 + 1e-15)


# --- window, record and samples: which times lie in (t_old, t_new] -------------------------------
@njit(inline="always", refcount=False)
def _window_due(win: tuple[Any, ...], b: int, t_new: float) -> bool:
    M, next_j, lane = win[2], win[3], win[6]
    return M > 0 and next_j[b] < M and lane[0, b] + next_j[b] * lane[1, b] <= t_new


@njit(inline="always", refcount=False)
def _record_due(rec: tuple[Any, ...], b: int, t_old: float, t_new: float) -> bool:
    recorded, t_rec = rec[1], rec[3][b]
    return (not math.isnan(t_rec)) and (not recorded[b]) and t_old < t_rec and t_rec <= t_new


@njit(inline="always", refcount=False)
def _samples_due(smp: tuple[Any, ...], b: int, t_new: float) -> bool:
    t_eval, next_e = smp[0], smp[1]
    return next_e[b] < t_eval.size and t_eval[next_e[b]] <= t_new


@njit(inline="always", refcount=False)
def _record_update(rec: tuple[Any, ...], b: int, q: int, t_old: float, t_new: float, F: FloatArray,
                   y: FloatArray) -> None:
    recorded, y_rec, t_rec = rec[1], rec[2], rec[3][b]
    if (not math.isnan(t_rec)) and (not recorded[b]) and t_old < t_rec and t_rec <= t_new:
        x = (t_rec - t_old) / (t_new - t_old)
        for i in range(y.shape[0]):
            y_rec[q, i] = dense_value(F, y, i, b, x)
        recorded[b] = True


@njit(inline="always", refcount=False)
def _samples_update(smp: tuple[Any, ...], b: int, q: int, t_old: float, t_new: float, F: FloatArray,
                    y: FloatArray) -> None:
    t_eval, next_e, samples = smp
    hd = t_new - t_old
    while next_e[b] < t_eval.size and t_eval[next_e[b]] <= t_new:
        x = (t_eval[next_e[b]] - t_old) / hd
        for i in range(y.shape[0]):
            samples[q, next_e[b], i] = dense_value(F, y, i, b, x)
        next_e[b] += 1


@njit(inline="always", refcount=False)
def _reset(obs: tuple[Any, ...], b: int, q: int) -> None:
    win, rec, smp = obs
    win[3][b] = 0
    lane = win[6]
    lane[0, b] = win[0][q]
    lane[1, b] = win[1][q]
    rec[1][b] = False
    rec[3][b] = rec[0][q]
    smp[1][b] = 0


@njit(inline="always", refcount=False)
def _window_reset(obs: tuple[Any, ...], b: int, q: int) -> None:
    _reset(obs, b, q)
    win = obs[0]
    Theta, harm, rho = win[7][q], win[8], win[10]
    for k in range(harm.size):
        w = (harm[k] * Theta) * win[1][q]
        # rows 0, 1: exp(-i w c); rows 2, 3: their prefix sums, sum_(c' < c) exp(-i w c')
        rho[b, k, 2, 0] = 0.0
        rho[b, k, 3, 0] = 0.0
        for c in range(rho.shape[3]):
            rho[b, k, 0, c] = math.cos(w * c)
            rho[b, k, 1, c] = -math.sin(w * c)
            if c > 0:
                rho[b, k, 2, c] = rho[b, k, 2, c - 1] + rho[b, k, 0, c - 1]
                rho[b, k, 3, c] = rho[b, k, 3, c - 1] + rho[b, k, 1, c - 1]


@njit(inline="always", refcount=False)
def _due(obs: tuple[Any, ...], b: int, t_old: float, t_new: float) -> int:
    """The state components read in this step: the whole state for the record, the samples and
    an amplitude window, the displacements u_n (the first half) for the lattice window alone."""
    win, rec, smp = obs
    n = 2 * win[18].shape[0]          # the room scratch has one entry per site, whatever M is
    if _record_due(rec, b, t_old, t_new) or _samples_due(smp, b, t_new):
        return n
    if _window_due(win, b, t_new):
        return n // 2 if win[15] else n
    return 0


@njit(inline="always", refcount=False)
def _retire(obs: tuple[Any, ...], b: int, q: int) -> None:
    win = obs[0]
    win[4][q] = win[3][b]


@njit(inline="always", refcount=False)
def _copy_lane(local: FloatArray, F: FloatArray, y: FloatArray, b: int) -> None:
    """Lane b's dense output of the first ``local.shape[1]`` components into ``local`` (rows 0 .. 6
    the coefficients F_r, row 7 the state at the step's start), once per step: read in place,
    every pass over the components gathers values a lane group apart. Row by row, so that the
    writes run along a row (a third of the time of site by site for one lane)."""
    for r in range(INTERPOLATOR_POWER):
        for i in range(local.shape[1]):
            local[r, i] = F[r, i, b]
    for i in range(local.shape[1]):
        local[INTERPOLATOR_POWER, i] = y[i, b]


# --- the lattice window: max |u_n| and the harmonic sums at h Theta -------------------------------
@njit(refcount=False)
def _lattice_max(win: tuple[Any, ...], q: int, n_x: int, L: FloatArray) -> None:
    """max_j |u_n(t_j)| over the buffered samples x_j of the step, site by site, from the lane's
    dense output ``L`` (rows 0 .. 6 the coefficients F_r of u_n, row 7 u_n at the step's start).

    A site is skipped when no sample can beat its running maximum: on [0, 1], |u_n| is at most
    max(|y_n|, |y_n + F_0n|) + sum_(r >= 1) |F_rn| max phi_r (:data:`PHI_MAX`), and at most the
    largest |Bernstein coefficient| of the step's polynomial (:data:`BERNSTEIN`); a margin of
    :data:`BOUND_MARGIN` times the coefficients' size covers the rounding of both sides. The
    other sites are evaluated by dense_value's Horner steps, unrolled for DOP853's 7 coefficients
    (tests/test_observers.py checks both against dense_value), so that the maximum is the one of
    every sample, bitwise.
    """
    max_abs, xs, ub, room = win[5], win[13], win[17], win[18]
    N = L.shape[1]
    # pass 1, a branch-free loop over the sites that vectorizes: a cheap bound, |u_n| <= the larger
    # end value plus sum_r |F_r| max phi_r (:data:`PHI_MAX`), lets four fifths of them go (19-22 %
    # of the sites pass it in the paper-protocol runs of both regimes)
    for i in range(N):
        yi = L[INTERPOLATOR_POWER, i]
        y1 = yi + L[0, i]
        size = abs(yi) + abs(L[0, i])
        bound = abs(yi) if abs(yi) > abs(y1) else abs(y1)
        for r in range(1, INTERPOLATOR_POWER):
            size += abs(L[r, i])
            bound += PHI_MAX[r] * abs(L[r, i])
        room[i] = bound + BOUND_MARGIN * size - max_abs[q, i]
    for i in range(N):
        if room[i] <= 0.0:
            continue
        # pass 2, the sites left: the tighter bound of the Bernstein coefficients lets about half
        # of them go too (11 % of the sites are evaluated)
        yi = L[INTERPOLATOR_POWER, i]
        size = abs(yi)
        for r in range(INTERPOLATOR_POWER):
            size += abs(L[r, i])
        bound = 0.0
        for k in range(INTERPOLATOR_POWER + 1):
            acc = yi
            for r in range(INTERPOLATOR_POWER):
                if BERNSTEIN[k, r] != 0.0:        # half the table: a constant, folded away
                    acc += BERNSTEIN[k, r] * L[r, i]
            beta = abs(acc)
            bound = beta if beta > bound else bound
        if bound + BOUND_MARGIN * size <= max_abs[q, i]:
            continue
        # _local_value's steps with the site's coefficients loaded once for all its samples
        # (calling it per sample: 1.25-1.26x against 1.23-1.24x for the paper-protocol run)
        f0 = L[0, i]
        f1 = L[1, i]
        f2 = L[2, i]
        f3 = L[3, i]
        f4 = L[4, i]
        f5 = L[5, i]
        f6 = L[6, i]
        for c in range(n_x):
            x = xs[c]
            mx = 1.0 - x
            u = f6 * x
            u = (u + f5) * mx
            u = (u + f4) * x
            u = (u + f3) * mx
            u = (u + f2) * x
            u = (u + f1) * mx
            u = (u + f0) * x
            ub[c] = abs(u + yi)
        max_abs[q, i] = running_max(ub, n_x, max_abs[q, i])


@njit(fastmath={"reassoc", "nsz", "contract"}, refcount=False)
def _basis_sums(basis: FloatArray, n_x: int, rho: FloatArray, b: int, H: int, G: FloatArray) -> None:
    """G[k, :, r] = sum_c phi_r(x_c) rho_kc over the buffered samples, for every harmonic k (rows 0
    .. 6 of ``basis`` the basis products, rho_kc = exp(-i h_k Theta c dt) the phasor of sample c
    relative to the chunk's first), and G[k, :, 7] = sum_c rho_kc (a prefix sum of the table).
    Two harmonics a pass, so that each basis product is read once for both; reassociated, so that
    the sums vectorize: a harmonic sum's rounding, not the maximum's (which stays exact)."""
    P = INTERPOLATOR_POWER
    k = 0
    while k < H:
        k2 = k + 1 if k + 1 < H else k      # an odd last harmonic: summed twice, kept once
        for r in range(P):
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            for c in range(n_x):
                v = basis[r, c]
                s0 += v * rho[b, k, 0, c]
                s1 += v * rho[b, k, 1, c]
                s2 += v * rho[b, k2, 0, c]
                s3 += v * rho[b, k2, 1, c]
            G[k, 0, r] = s0
            G[k, 1, r] = s1
            G[k2, 0, r] = s2
            G[k2, 1, r] = s3
        G[k, 0, P] = rho[b, k, 2, n_x]
        G[k, 1, P] = rho[b, k, 3, n_x]
        G[k2, 0, P] = rho[b, k2, 2, n_x]
        G[k2, 1, P] = rho[b, k2, 3, n_x]
        k += 2


@njit(inline="always", refcount=False)
def _chunk_sums(win: tuple[Any, ...], b: int, Theta: float, j0: int, n_x: int) -> None:
    """Z_r += sum_c phi_r(x_c) exp(-i h Theta t_(j0 + c)) for every harmonic h, over the chunk's
    samples x_c (``win[13]``)."""
    lane, harm, ph, rho, xs, Z, basis, G = win[6], win[8], win[9], win[10], win[13], win[16], win[19], win[21]
    H = harm.size
    # u_n(t_j) = y_n + sum_r F_rn phi_r(x_j) with site-free basis products phi_r, so the
    # harmonic sums need only Z_r = sum_j phi_r(x_j) exp(-i h Theta t_j), once for all sites;
    # row by row, so that each product vectorizes along the samples
    for c in range(n_x):
        basis[0, c] = xs[c]
    for r in range(1, INTERPOLATOR_POWER):
        if r % 2 == 1:
            for c in range(n_x):
                basis[r, c] = basis[r - 1, c] * (1.0 - xs[c])
        else:
            for c in range(n_x):
                basis[r, c] = basis[r - 1, c] * xs[c]
    # a chunk's phasors are z_(j0 + c) = z_(j0) rho_c: z_(j0) factors out of its sums, and it
    # comes from the previous chunk's (z_(j1) = z_(j0) rho_(n_x)), exactly from cos / sin
    # when the chunk holds a multiple of ANCHOR
    anchor = (j0 + ANCHOR - 1) // ANCHOR * ANCHOR < j0 + n_x
    _basis_sums(basis, n_x, rho, b, H, G)
    for k in range(H):
        if anchor:
            ang = (harm[k] * Theta) * (lane[0, b] + j0 * lane[1, b])
            zr = math.cos(ang)
            zi = -math.sin(ang)
        else:
            zr = ph[0, k, b]
            zi = ph[1, k, b]
        for r in range(INTERPOLATOR_POWER + 1):
            Z[0, k, r] += zr * G[k, 0, r] - zi * G[k, 1, r]
            Z[1, k, r] += zr * G[k, 1, r] + zi * G[k, 0, r]
        ph[0, k, b] = zr * rho[b, k, 0, n_x] - zi * rho[b, k, 1, n_x]
        ph[1, k, b] = zr * rho[b, k, 1, n_x] + zi * rho[b, k, 0, n_x]


@njit(refcount=False)
def _lattice_window(win: tuple[Any, ...], b: int, q: int, t_old: float, t_new: float, F: FloatArray,
                    y: FloatArray) -> None:
    M, next_j, lane, Theta_all, harm, re, im, xs, Z, L = (win[2], win[3], win[6], win[7], win[8], win[11], win[12],
                                                          win[13], win[16], win[20])
    Theta = Theta_all[q]
    H = harm.size
    hd = t_new - t_old
    _copy_lane(L, F, y, b)                  # u_n only: L has N columns on the lattice
    for k in range(H):
        for r in range(INTERPOLATOR_POWER + 1):
            Z[0, k, r] = 0.0
            Z[1, k, r] = 0.0
    any_sample = False
    while True:
        # the next samples of the step, at most CHUNK of them: j0 <= j < j1 with t_j <= t_new (t_j
        # grows with j, so j1 is found from an estimate and the same test as _window_due)
        j0 = next_j[b]
        t_s = lane[0, b]
        d_s = lane[1, b]
        lim = min(M, j0 + xs.size)
        est = (t_new - t_s) / d_s           # compared as a float first: no overflow in int()
        j1 = lim if est >= lim else (min(lim, int(est) + 1) if est >= j0 else j0)
        while j1 > j0 and not (t_s + (j1 - 1) * d_s <= t_new):
            j1 -= 1
        while j1 < lim and t_s + j1 * d_s <= t_new:
            j1 += 1
        n_x = j1 - j0
        if n_x == 0:
            break
        for c in range(n_x):
            xs[c] = (t_s + (j0 + c) * d_s - t_old) / hd
        next_j[b] = j1
        any_sample = True
        if H > 0:
            _chunk_sums(win, b, Theta, j0, n_x)
        _lattice_max(win, q, n_x, L)
        if n_x < xs.size:
            break
    if any_sample:
        _harmonic_update(re, im, q, L, Z, H)


@njit(fastmath={"contract"}, refcount=False)
def _harmonic_update(re: FloatArray, im: FloatArray, q: int, L: FloatArray, Z: FloatArray, H: int) -> None:
    """S_h[n] += y_n Z_y + sum_r F_rn Z_r, the step's part of the harmonic sums, for every site
    (contracted into fused multiply-adds: a harmonic sum's rounding, not the maximum's)."""
    N = L.shape[1]
    for k in range(H):
        for i in range(N):
            sr = L[INTERPOLATOR_POWER, i] * Z[0, k, INTERPOLATOR_POWER]
            si = L[INTERPOLATOR_POWER, i] * Z[1, k, INTERPOLATOR_POWER]
            for r in range(INTERPOLATOR_POWER):
                sr += L[r, i] * Z[0, k, r]
                si += L[r, i] * Z[1, k, r]
            re[q, k, i] += sr
            im[q, k, i] += si


# --- the amplitude window: max |A_n| and sum_n |A_n|^2 per sample ---------------------------------
@njit(inline="always", refcount=False)
def _local_value(local: FloatArray, k: int, x: float, mx: float) -> float:
    """:func:`~duffing_lattice.solvers.stepper.dense_value`'s Horner steps, in its order, for
    component k of a lane's copied dense output (rows 0 .. 6 the F_r, row 7 the state; mx = 1 - x)."""
    v = local[6, k] * x
    v = (v + local[5, k]) * mx
    v = (v + local[4, k]) * x
    v = (v + local[3, k]) * mx
    v = (v + local[2, k]) * x
    v = (v + local[1, k]) * mx
    v = (v + local[0, k]) * x
    return v + local[INTERPOLATOR_POWER, k]


@njit(refcount=False)
def _amplitude_window(win: tuple[Any, ...], b: int, q: int, t_old: float, t_new: float, F: FloatArray,
                      y: FloatArray) -> None:
    """max_j |A_n(t_j)|^2 and sum_n |A_n(t_j)|^2 at the step's samples (the square root of the
    maximum is taken once, after the run: sqrt is monotone and correctly rounded, so it is the
    maximum of the roots bitwise, and a root per site and sample was a third of this loop).

    The lane's coefficients are copied once per step into ``local`` (:func:`_copy_lane`; read in
    place, every sample gathered 14 N values a lane group apart, ~1 us a sample at N = 41 and 32
    lanes). Each sample then evaluates every site in one vectorized pass, with
    dense_value's Horner steps in its order (the same numbers), and sums the power in site order.
    """
    M, next_j, max_abs, lane, power, a2, local = win[2], win[3], win[5], win[6], win[14], win[18], win[20]
    if not _window_due(win, b, t_new):
        return
    N = y.shape[0] // 2
    _copy_lane(local, F, y, b)
    hd = t_new - t_old
    while next_j[b] < M:
        tj = lane[0, b] + next_j[b] * lane[1, b]
        if not (tj <= t_new):
            break
        x = (tj - t_old) / hd
        mx = 1.0 - x
        for i in range(N):
            ar = _local_value(local, i, x, mx)
            ai = _local_value(local, N + i, x, mx)
            s2 = ar * ar + ai * ai
            a2[i] = s2
            m = max_abs[q, i]
            max_abs[q, i] = s2 if s2 > m else m       # |A_n|^2: integrate_batch takes the root once
        pw = 0.0
        for i in range(N):
            pw += a2[i]
        power[q, next_j[b]] = pw
        next_j[b] += 1


@njit(inline="always", refcount=False)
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
@njit(inline="always", refcount=False)
def _steady_probes(ev: tuple[Any, ...]) -> int:
    return 2


@njit(inline="always", refcount=False)
def _steady_test(ev: tuple[Any, ...], b: int, y: FloatArray, f: FloatArray) -> bool:
    """max_n |dA_n/dt| < tol_d1 (from the FSAL derivative); sets the difference step if so."""
    enabled, tol_d1, _tol_d2, fd_rel, delta = ev
    if not enabled:
        return False
    n = y.shape[0]
    N = n // 2
    for i in range(N):
        # |dA_n/dt| = hypot(fr, fi) lies in [max(fr, fi), sqrt(2) max(fr, fi)] (any faithful hypot):
        # the bounds decide most sites without the call (it took 4 % of a Monte Carlo), and the
        # first site at or above tol_d1 (or NaN) ends the test
        fr = abs(f[i, b])
        fi = abs(f[N + i, b])
        if not (fr < tol_d1 and fi < tol_d1):
            return False
        if (fr if fr > fi else fi) >= 0.7 * tol_d1 and not (math.hypot(fr, fi) < tol_d1):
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


@njit(inline="always", refcount=False)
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


@njit(inline="always", refcount=False)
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
            Theta, harm, np.zeros((2, H, lanes)),
            np.zeros((lanes, H, 4, CHUNK + 1)), sums_re, sums_im, np.zeros(CHUNK), power,
            bool(lattice), np.zeros((2, H, INTERPOLATOR_POWER + 1)), np.zeros(CHUNK), np.zeros(N),
            np.zeros((INTERPOLATOR_POWER, CHUNK)), np.zeros((INTERPOLATOR_POWER + 1, N if lattice else 2 * N)),
            np.zeros((H, 2, INTERPOLATOR_POWER + 1)))
