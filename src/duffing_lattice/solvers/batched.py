"""The fast path: a compiled DOP853 integrator for batches of independent chains.

:func:`integrate_batch` integrates B trajectories of one model -- the lattice (Eq. "Eq mec
normalizada") or the amplitude equations of order 1 or 2 (Eq. "soliton", with the paper's or the
derived order-2 terms) -- with numba-compiled right-hand sides
(:mod:`duffing_lattice.equations.kernels`) and an explicit Runge-Kutta method of order 8(5,3)
that reproduces scipy's ``solve_ivp(method="DOP853")`` step for step:

* the same tableau (``scipy.integrate._ivp.dop853_coefficients``), the same error estimate
  (``DOP853._estimate_error_norm``: the 5th-order estimate corrected by the 3rd-order one), the
  same initial step (``select_initial_step``), the same step-size control (SAFETY = 0.9,
  MIN_FACTOR = 0.2, MAX_FACTOR = 10, no growth right after a rejection, the minimum step
  10 ulp(t)), the same clipping of the last step onto ``t_end`` and the same 7th-degree dense
  output (3 extra evaluations in a step that contains a requested time, as ``solve_ivp`` with
  ``t_eval`` does).

So on the same problem it takes the same steps and makes the same number of evaluations as
scipy, up to rounding (the sums are done in a different order than numpy/BLAS).

Batching
--------
Trajectories are integrated in *lane groups* of ``lanes`` (default 32) trajectories held side by
side, the lane index innermost, so every stage evaluation is one SIMD-friendly kernel call for the
whole group. Each lane has its own time, step size, step acceptance and termination; when a lane
finishes, the next trajectory of its chunk takes its place. Lanes never exchange numbers, so the
result of a trajectory is bitwise the same whatever the batch size, its order, the number of lanes
or of workers. Chunks of the batch run on ``workers`` threads (the compiled loop releases the GIL).

Termination (per trajectory)
----------------------------
``converged``      steady-state criterion of Eq. "critério de regime permanente" met (amplitude
                   models with ``steady=True``): max_n |dA_n/dt| < 1e-7 and
                   max_n |d2A_n/dt2| < 1e-8. The first is read from the derivative at the end of
                   the step (the last DOP853 stage, no extra cost); only when it passes is
                   d2A/dt2 = J(A) dA/dt computed by a central finite-difference directional
                   derivative (2 extra evaluations, step 1e-6 max(1, max|y|) / max|f|), as
                   ``solvers.steady.SteadyCriterion`` does.
``not_converged``  ``t_end`` reached.
``diverged``       after an accepted step the state is non-finite or max|y| > ``bound``.
``failed``         the step size fell below 10 ulp(t) (scipy's "Required step size is less than
                   spacing between numbers"), or ``max_steps`` accepted steps were taken.

Streaming observables
---------------------
Over a retained window t_j = t_start + j dt, j = 0..M-1, evaluated from the dense output inside
the loop. Lattice: the running max_j |u_n(t_j)| and the harmonic sums
S_h[n] = sum_j u_n(t_j) exp(-i h Theta t_j) for h in ``harmonics`` -- O(B N) memory whatever M.
Amplitude models: max_j |A_n(t_j)| and the late observable sum_n |A_n(t_j)|^2 (O(B M)), which
:meth:`BatchResult.labels` turns into the reference path's periodic / irregular labels.
``BatchResult.harmonic(h) = 2 S_h / M`` is the complex amplitude of u_n at h Theta over whole
forcing periods (as ``solvers.reference.WindowStats``). Optionally the state at ``t_record``
(e.g. t_end - 2 pi / Theta for a periodicity residual) and the states at common times ``t_eval``.

Caching
-------
The compiled code is cached on disk (numba ``cache=True``). Numba invalidates a cache only when
the file of the cached function changes, not when a compiled callee in another file does; the
integrator inlines the kernels of ``equations/kernels.py``, so on import this module compares a
hash of that file with the one stored next to its cache and flushes its cache when they differ
(:func:`_guard_cache`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from numba import njit
from scipy.integrate._ivp import dop853_coefficients as _dop

from ..equations import kernels as _kernels
from ..equations.amplitude import AmplitudeEquation, make_equation
from ..equations.kernels import (N_SCRATCH, check_batch, check_model, eval_rhs, pack_parameters,
                                 shared_arguments)
from ..params import Chain, ParameterError

__all__ = ["integrate_batch", "BatchResult", "STATUS_NAMES", "CONVERGED", "NOT_CONVERGED",
           "DIVERGED", "FAILED"]

_DEFAULT_TERMS = {f.name: f.default for f in dataclasses.fields(AmplitudeEquation)}["terms"]

#: Status codes of :class:`BatchResult` (names as in ``solvers.reference.STATUSES``).
CONVERGED, NOT_CONVERGED, DIVERGED, FAILED = 0, 1, 2, 3
STATUS_NAMES = ("converged", "not_converged", "diverged", "failed")

# --- the DOP853 tableau, exactly scipy's --------------------------------------------------------
_NS = _dop.N_STAGES                     # 12 stages per step
_NSE = _dop.N_STAGES_EXTENDED           # 16 with the 3 dense-output stages (+ the FSAL one)
_A = np.ascontiguousarray(_dop.A, dtype=np.float64)
_B = np.ascontiguousarray(_dop.B, dtype=np.float64)
_C = np.ascontiguousarray(_dop.C, dtype=np.float64)
_E3 = np.ascontiguousarray(_dop.E3, dtype=np.float64)
_E5 = np.ascontiguousarray(_dop.E5, dtype=np.float64)
_D = np.ascontiguousarray(_dop.D, dtype=np.float64)
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
_ERR_EXP = -1.0 / (7 + 1)               # error estimator order 7
_FD_REL = 1e-6                          # central-difference step scale (as solvers.steady.SteadyCriterion)


@njit(cache=True, fastmath=False, nogil=True)
def _combine(coef, s, y, K, h, out):
    """out = y + (sum_{j<s} coef[j] K[j]) h, lane by lane.

    The stages of scipy's ``rk_step`` (``y + np.dot(K[:s].T, a[:s]) * h``) and the new state
    (``y + h * np.dot(K[:-1].T, B)``); the sum runs over j in order, zero coefficients skipped.
    """
    n, W = y.shape
    nW = n * W
    yf = y.reshape(nW)
    of = out.reshape(nW)
    Kf = K.reshape((K.shape[0], nW))
    for q in range(nW):
        of[q] = 0.0
    for j in range(s):
        a = coef[j]
        if a == 0.0:
            continue
        for q in range(nW):
            of[q] += a * Kf[j, q]
    if W == 1:
        h0 = h[0]
        for q in range(nW):
            of[q] = yf[q] + of[q] * h0
    else:
        for i in range(n):
            for b in range(W):
                out[i, b] = y[i, b] + out[i, b] * h[b]


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _dense_value(Fd, yold, i, b, x):
    """Dop853DenseOutput at x = (t - t_old) / h for component i of lane b."""
    v = 0.0
    for r in range(6, -1, -1):
        v += Fd[r, i, b]
        if (6 - r) % 2 == 0:
            v *= x
        else:
            v *= 1.0 - x
    return v + yold[i, b]


@njit(cache=True, fastmath=False, nogil=True)
def _run_lanes(model, traj, W, y0_all, P_all, chi_l, chi_nl, wmix, sign, eps, Theta, bc,
               t0, t_end, rtol, atol, bound, max_steps, steady, tol_d1, tol_d2,
               win_M, t_start, dt_win, harm, t_rec, t_eval,
               status, t_out, nfev_out, nacc_out, nrej_out, y_out,
               maxabs, hre, him, wpow, nwin, yrec, samples):
    """Integrate the trajectories ``traj`` (indices into the batch) on ``W`` lanes.

    Outputs are written into the batch-sized arrays at the trajectories' indices only.
    """
    n = y0_all.shape[1]
    N = n // 2
    npar = P_all.shape[1]
    ntraj = traj.size
    n_eval = t_eval.size
    H = harm.size
    interval = abs(t_end - t0)

    y = np.zeros((n, W))
    f = np.zeros((n, W))
    ynew = np.zeros((n, W))
    ys = np.zeros((n, W))
    fa = np.zeros((n, W))
    fb = np.zeros((n, W))
    K = np.zeros((_NSE, n, W))
    Fd = np.zeros((7, n, W))
    Pl = np.zeros((npar, N, W))
    S = np.zeros((N_SCRATCH, N, W))
    work = np.zeros((4, W))
    tv = np.zeros(W)
    hv = np.zeros(W)
    tl = np.zeros(W)
    tnew = np.zeros(W)
    hab = np.zeros(W)
    minstep = np.zeros(W)
    err = np.zeros(W)
    s5 = np.zeros(W)
    s3 = np.zeros(W)
    dlt = np.zeros(W)
    cur = -np.ones(W, dtype=np.int64)
    fin = -np.ones(W, dtype=np.int64)
    nfev = np.zeros(W, dtype=np.int64)
    nacc = np.zeros(W, dtype=np.int64)
    nrej = np.zeros(W, dtype=np.int64)
    jw = np.zeros(W, dtype=np.int64)
    je = np.zeros(W, dtype=np.int64)
    fresh = np.zeros(W, dtype=np.bool_)
    rej = np.zeros(W, dtype=np.bool_)
    init = np.zeros(W, dtype=np.bool_)
    act = np.zeros(W, dtype=np.bool_)
    ok = np.zeros(W, dtype=np.bool_)
    dense = np.zeros(W, dtype=np.bool_)
    cand = np.zeros(W, dtype=np.bool_)
    recd = np.zeros(W, dtype=np.bool_)
    rec_on = not math.isnan(t_rec)
    cs = np.zeros(H)
    sn = np.zeros(H)
    qpos = 0

    while True:
        # ---- refill free lanes from this chunk's queue ----
        any_init = False
        for b in range(W):
            if cur[b] < 0 and qpos < ntraj:
                q = traj[qpos]
                qpos += 1
                cur[b] = q
                for i in range(n):
                    y[i, b] = y0_all[q, i]
                for p in range(npar):
                    for i in range(N):
                        Pl[p, i, b] = P_all[q, p, i]
                tl[b] = t0
                nfev[b] = 0
                nacc[b] = 0
                nrej[b] = 0
                jw[b] = 0
                je[b] = 0
                recd[b] = False
                fin[b] = -1
                fresh[b] = True
                rej[b] = False
                init[b] = True
                any_init = True
        nact = 0
        for b in range(W):
            if cur[b] >= 0:
                nact += 1
        if nact == 0:
            break

        # ---- new trajectories: f0 and scipy's select_initial_step ----
        if any_init:
            for b in range(W):
                tv[b] = tl[b]
            eval_rhs(model, tv, y, Pl, chi_l, chi_nl, wmix, sign, eps, Theta, bc, S, work, fa)
            for b in range(W):
                if init[b]:
                    d0 = 0.0
                    d1 = 0.0
                    for i in range(n):
                        f[i, b] = fa[i, b]
                        sc = atol + abs(y[i, b]) * rtol
                        d0 += (y[i, b] / sc) ** 2
                        d1 += (fa[i, b] / sc) ** 2
                    d0 = math.sqrt(d0) / math.sqrt(n)
                    d1 = math.sqrt(d1) / math.sqrt(n)
                    if d0 < 1e-5 or d1 < 1e-5:
                        h0 = 1e-6
                    else:
                        h0 = 0.01 * d0 / d1
                    if interval < h0:
                        h0 = interval
                    hab[b] = h0          # temporarily h0
                    err[b] = d1          # temporarily d1
                    for i in range(n):
                        ys[i, b] = y[i, b] + h0 * f[i, b]
                    tv[b] = t0 + h0
                    nfev[b] += 1
                else:
                    for i in range(n):
                        ys[i, b] = y[i, b]
            eval_rhs(model, tv, ys, Pl, chi_l, chi_nl, wmix, sign, eps, Theta, bc, S, work, fb)
            for b in range(W):
                if init[b]:
                    h0 = hab[b]
                    d1 = err[b]
                    d2 = 0.0
                    for i in range(n):
                        sc = atol + abs(y[i, b]) * rtol
                        d2 += ((fb[i, b] - f[i, b]) / sc) ** 2
                    d2 = math.sqrt(d2) / math.sqrt(n) / h0
                    if d1 <= 1e-15 and d2 <= 1e-15:
                        h1 = 1e-6 if not (h0 * 1e-3 > 1e-6) else h0 * 1e-3
                    else:
                        dm = d2 if d2 > d1 else d1
                        h1 = (0.01 / dm) ** (1.0 / (7 + 1))
                    hh = 100.0 * h0
                    if h1 < hh:
                        hh = h1
                    if interval < hh:
                        hh = interval
                    hab[b] = hh
                    nfev[b] += 1
                    init[b] = False

        # ---- one step attempt on every active lane ----
        for b in range(W):
            hv[b] = 0.0
            act[b] = False
            if cur[b] < 0:
                continue
            if fresh[b]:
                tt = tl[b]
                minstep[b] = 10.0 * abs(np.nextafter(tt, np.inf) - tt)
                if hab[b] < minstep[b]:
                    hab[b] = minstep[b]
                fresh[b] = False
                rej[b] = False
            if hab[b] < minstep[b]:
                fin[b] = FAILED
                continue
            tn = tl[b] + hab[b]
            if tn - t_end > 0:
                tn = t_end
            h = tn - tl[b]
            hab[b] = abs(h)
            hv[b] = h
            tnew[b] = tn
            act[b] = True

        for i in range(n):
            for b in range(W):
                K[0, i, b] = f[i, b]
        for s in range(1, _NS):
            _combine(_A[s], s, y, K, hv, ys)
            for b in range(W):
                tv[b] = tl[b] + _C[s] * hv[b]
            eval_rhs(model, tv, ys, Pl, chi_l, chi_nl, wmix, sign, eps, Theta, bc, S, work, K[s])
        # y_new = y + h * (K[:12].T @ B)
        _combine(_B, _NS, y, K, hv, ynew)
        for b in range(W):
            tv[b] = tl[b] + hv[b]
        eval_rhs(model, tv, ynew, Pl, chi_l, chi_nl, wmix, sign, eps, Theta, bc, S, work, K[_NS])

        # error norm of DOP853._estimate_error_norm
        for b in range(W):
            s5[b] = 0.0
            s3[b] = 0.0
        for i in range(n):
            for b in range(W):
                e5 = 0.0
                e3 = 0.0
                for j in range(_NS + 1):
                    e5 += _E5[j] * K[j, i, b]
                    e3 += _E3[j] * K[j, i, b]
                ay = abs(y[i, b])
                an = abs(ynew[i, b])
                sc = atol + (ay if ay > an else an) * rtol
                e5 = e5 / sc
                e3 = e3 / sc
                s5[b] += e5 * e5
                s3[b] += e3 * e3

        any_dense = False
        for b in range(W):
            ok[b] = False
            dense[b] = False
            if not act[b]:
                continue
            nfev[b] += _NS
            n5 = math.sqrt(s5[b])
            n3 = math.sqrt(s3[b])
            e5n2 = n5 * n5
            e3n2 = n3 * n3
            if e5n2 == 0.0 and e3n2 == 0.0:
                en = 0.0
            else:
                en = abs(hv[b]) * e5n2 / math.sqrt((e5n2 + 0.01 * e3n2) * n)
            if en < 1.0:
                if en == 0.0:
                    factor = MAX_FACTOR
                else:
                    factor = SAFETY * en ** _ERR_EXP
                    if not (factor < MAX_FACTOR):
                        factor = MAX_FACTOR
                if rej[b] and not (factor < 1.0):
                    factor = 1.0
                hab[b] *= factor
                ok[b] = True
                nacc[b] += 1
            else:
                factor = SAFETY * en ** _ERR_EXP
                if not (factor > MIN_FACTOR):
                    factor = MIN_FACTOR
                hab[b] *= factor
                rej[b] = True
                nrej[b] += 1
                continue
            # divergence
            bad = False
            for i in range(n):
                v = ynew[i, b]
                if not math.isfinite(v):
                    bad = True
                    break
            if not bad:
                for i in range(n):
                    if abs(ynew[i, b]) > bound:
                        bad = True
                        break
            if bad:
                fin[b] = DIVERGED
                continue
            tn = tnew[b]
            if win_M > 0 and jw[b] < win_M and t_start + jw[b] * dt_win <= tn:
                dense[b] = True
            if rec_on and (not recd[b]) and tl[b] < t_rec and t_rec <= tn:
                dense[b] = True
            if je[b] < n_eval and t_eval[je[b]] <= tn:
                dense[b] = True
            if dense[b]:
                any_dense = True

        # ---- dense output (Dop853DenseOutput) where a requested time lies in the step ----
        if any_dense:
            for s in range(_NS + 1, _NSE):
                _combine(_A[s], s, y, K, hv, ys)
                for b in range(W):
                    tv[b] = tl[b] + _C[s] * hv[b]
                eval_rhs(model, tv, ys, Pl, chi_l, chi_nl, wmix, sign, eps, Theta, bc, S, work, K[s])
            for b in range(W):
                if not dense[b]:
                    continue
                nfev[b] += 3
                h = hv[b]
                for i in range(n):
                    dy = ynew[i, b] - y[i, b]
                    Fd[0, i, b] = dy
                    Fd[1, i, b] = h * K[0, i, b] - dy
                    Fd[2, i, b] = 2.0 * dy - h * (K[_NS, i, b] + K[0, i, b])
                    for r in range(4):
                        acc = 0.0
                        for j in range(_NSE):
                            acc += _D[r, j] * K[j, i, b]
                        Fd[3 + r, i, b] = h * acc
                q = cur[b]
                told = tl[b]
                hd = tnew[b] - told
                tn = tnew[b]
                while win_M > 0 and jw[b] < win_M:
                    tj = t_start + jw[b] * dt_win
                    if not (tj <= tn):
                        break
                    x = (tj - told) / hd
                    if model == 0:
                        for k in range(H):
                            ang = (harm[k] * Theta) * tj
                            cs[k] = math.cos(ang)
                            sn[k] = math.sin(ang)
                        for i in range(N):
                            u = _dense_value(Fd, y, i, b, x)
                            au = abs(u)
                            if au > maxabs[q, i]:
                                maxabs[q, i] = au
                            for k in range(H):
                                hre[q, k, i] += u * cs[k]
                                him[q, k, i] -= u * sn[k]
                    else:
                        pw = 0.0
                        for i in range(N):
                            ar = _dense_value(Fd, y, i, b, x)
                            ai = _dense_value(Fd, y, N + i, b, x)
                            a2 = ar * ar + ai * ai
                            pw += a2
                            aa = math.sqrt(a2)
                            if aa > maxabs[q, i]:
                                maxabs[q, i] = aa
                        wpow[q, jw[b]] = pw
                    jw[b] += 1
                if rec_on and (not recd[b]) and told < t_rec and t_rec <= tn:
                    x = (t_rec - told) / hd
                    for i in range(n):
                        yrec[q, i] = _dense_value(Fd, y, i, b, x)
                    recd[b] = True
                while je[b] < n_eval and t_eval[je[b]] <= tn:
                    x = (t_eval[je[b]] - told) / hd
                    for i in range(n):
                        samples[q, je[b], i] = _dense_value(Fd, y, i, b, x)
                    je[b] += 1

        # ---- accept: y <- y_new, f <- f_new, t <- t_new ----
        any_cand = False
        for b in range(W):
            cand[b] = False
            if ok[b]:
                for i in range(n):
                    y[i, b] = ynew[i, b]
                    f[i, b] = K[_NS, i, b]
                tl[b] = tnew[b]
                fresh[b] = True
                if fin[b] < 0 and steady and model != 0:
                    d1 = 0.0
                    for i in range(N):
                        m2 = math.hypot(f[i, b], f[N + i, b])
                        if not (m2 <= d1):
                            d1 = m2
                    if d1 < tol_d1:
                        cand[b] = True
                        any_cand = True
                        ymax = 1.0
                        fmax = 0.0
                        for i in range(n):
                            if abs(y[i, b]) > ymax:
                                ymax = abs(y[i, b])
                            if abs(f[i, b]) > fmax:
                                fmax = abs(f[i, b])
                        dlt[b] = _FD_REL * ymax / fmax if fmax > 0.0 else 0.0

        # ---- steady-state criterion: d2A/dt2 = J f by central differences ----
        if any_cand:
            for b in range(W):
                d = dlt[b] if cand[b] else 0.0
                for i in range(n):
                    ys[i, b] = y[i, b] + d * f[i, b]
            eval_rhs(model, tl, ys, Pl, chi_l, chi_nl, wmix, sign, eps, Theta, bc, S, work, fa)
            for b in range(W):
                d = dlt[b] if cand[b] else 0.0
                for i in range(n):
                    ys[i, b] = y[i, b] - d * f[i, b]
            eval_rhs(model, tl, ys, Pl, chi_l, chi_nl, wmix, sign, eps, Theta, bc, S, work, fb)
            for b in range(W):
                if not cand[b]:
                    continue
                nfev[b] += 2
                d2 = 0.0
                if dlt[b] > 0.0:
                    inv = 1.0 / (2.0 * dlt[b])
                    for i in range(N):
                        gr = (fa[i, b] - fb[i, b]) * inv
                        gi = (fa[N + i, b] - fb[N + i, b]) * inv
                        m2 = math.hypot(gr, gi)
                        if not (m2 <= d2):
                            d2 = m2
                if d2 < tol_d2:
                    fin[b] = CONVERGED

        for b in range(W):
            if ok[b] and fin[b] < 0:
                if tl[b] - t_end >= 0:
                    fin[b] = NOT_CONVERGED
                elif nacc[b] >= max_steps:
                    fin[b] = FAILED

        # ---- retire finished lanes ----
        for b in range(W):
            if cur[b] < 0 or fin[b] < 0:
                continue
            q = cur[b]
            status[q] = fin[b]
            if fin[b] == DIVERGED:
                t_out[q] = tnew[b]
                for i in range(n):
                    y_out[q, i] = ynew[i, b]
            else:
                t_out[q] = tl[b]
                for i in range(n):
                    y_out[q, i] = y[i, b]
            nfev_out[q] = nfev[b]
            nacc_out[q] = nacc[b]
            nrej_out[q] = nrej[b]
            nwin[q] = jw[b]
            cur[b] = -1
            fin[b] = -1
            for i in range(n):
                y[i, b] = 0.0
                f[i, b] = 0.0
            hab[b] = 0.0
            tl[b] = t0


def _guard_cache() -> None:
    """Flush the on-disk numba cache of this module when ``equations/kernels.py`` changed.

    The compiled integrator contains the kernels' code, but numba keys its cache on this file
    only; a stale cache would run old kernels silently.
    """
    try:
        with open(_kernels.__file__, "rb") as fh:
            digest = hashlib.sha256(fh.read()).hexdigest()
        stamp = os.path.join(_run_lanes._cache.cache_path, "batched.kernels-sha256")
        if os.path.exists(stamp):
            with open(stamp) as fh:
                if fh.read().strip() == digest:
                    return
        for fn in (_combine, _dense_value, _run_lanes):
            fn._cache.flush()
        os.makedirs(os.path.dirname(stamp), exist_ok=True)
        with open(stamp, "w") as fh:
            fh.write(digest)
    except (OSError, AttributeError):    # read-only install or another numba: keep numba's own rule
        pass


_guard_cache()


@dataclass(frozen=True, eq=False)
class BatchResult:
    """What :func:`integrate_batch` returns: one row per trajectory (read-only arrays).

    Attributes
    ----------
    model : str
    status : ndarray of int8, shape (B,)
        Codes into :data:`STATUS_NAMES` (0 converged, 1 not_converged, 2 diverged, 3 failed).
    t : ndarray, shape (B,)  time reached.
    nfev, n_accepted, n_rejected : ndarray of int64, shape (B,)
    y : ndarray, shape (B, 2N)  final state (the offending state for ``diverged``).
    max_abs : ndarray, shape (B, N) or None
        max over the window samples of |u_n(t_j)| (lattice) or |A_n(t_j)| (amplitude models).
    harmonic_sums : dict h -> complex ndarray, shape (B, N), or None
        Lattice: sum_j u_n(t_j) exp(-i h Theta t_j) over the window.
    window_power : ndarray, shape (B, M) or None
        Amplitude models: sum_n |A_n(t_j)|^2 at each window sample (NaN after an early stop),
        the late observable that :func:`duffing_lattice.solvers.steady.classify_late` labels.
    n_window : ndarray of int64, shape (B,)  window samples taken (M unless stopped early).
    y_record : ndarray, shape (B, 2N) or None  state at ``t_record`` (NaN if not reached).
    t_eval : ndarray, shape (n_eval,) or None;  samples : ndarray, shape (B, n_eval, 2N) or None
        states at ``t_eval`` (NaN where not reached).
    wall_s : float  wall-clock time of the integration (compilation excluded once cached).
    """

    model: str
    status: np.ndarray
    t: np.ndarray
    nfev: np.ndarray
    n_accepted: np.ndarray
    n_rejected: np.ndarray
    y: np.ndarray
    max_abs: np.ndarray | None = None
    harmonic_sums: dict | None = None
    window_power: np.ndarray | None = None
    n_window: np.ndarray | None = None
    y_record: np.ndarray | None = None
    t_eval: np.ndarray | None = None
    samples: np.ndarray | None = None
    wall_s: float = 0.0
    options: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("status", "t", "nfev", "n_accepted", "n_rejected", "y", "max_abs", "window_power", "n_window",
                     "y_record", "t_eval", "samples"):
            v = getattr(self, name)
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
        if self.harmonic_sums:
            for v in self.harmonic_sums.values():
                v.setflags(write=False)

    @property
    def status_names(self) -> np.ndarray:
        """Status of each trajectory as a string (``converged``, ``not_converged``, ...)."""
        return np.array(STATUS_NAMES, dtype=object)[self.status]

    @property
    def periodicity_residual(self) -> np.ndarray:
        """max|y(t_end) - y(t_record)| / max|y(t_end)| per trajectory, shape (B,) (NaN where the
        state at ``t_record`` was not recorded); with t_record = t_end - T, as
        ``SimulationResult.periodicity_residual`` of the reference path."""
        if self.y_record is None:
            return np.full(self.status.size, np.nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.max(np.abs(self.y - self.y_record), axis=1) / np.max(np.abs(self.y), axis=1)

    def labels(self) -> np.ndarray:
        """Status names with runs that reached t_end labelled as the reference path does.

        An amplitude-model run that is ``not_converged`` is labelled by
        :func:`~duffing_lattice.solvers.steady.classify_late` from its ``window_power`` samples
        (``periodic``, ``irregular`` or ``not_converged``); other statuses are kept. Without a
        window (or for the lattice) this is :attr:`status_names`.
        """
        names = self.status_names.copy()
        if self.window_power is None:
            return names
        from .steady import classify_late

        for b in np.flatnonzero(self.status == NOT_CONVERGED):
            names[b] = classify_late(self.window_power[b, : self.n_window[b]])
        return names

    def harmonic(self, h: int) -> np.ndarray:
        """Complex amplitude 2 S_h / M of u_n at h Theta over the window, shape (B, N)."""
        if not self.harmonic_sums or h not in self.harmonic_sums:
            raise ParameterError([("h", f"harmonic {h!r} was not computed; pass harmonics=(..., {h!r}) and a window")])
        M = np.maximum(self.n_window, 1)[:, None]
        return 2.0 * self.harmonic_sums[h] / M

    def __len__(self) -> int:
        return self.status.size


def _default_bound(code: int) -> float:
    """The reference path's divergence bound for the model (lazy import: no import cycle)."""
    try:
        from .run import AMPLITUDE_BOUND, LATTICE_BOUND
    except ImportError:                      # pragma: no cover - run.py reorganised
        LATTICE_BOUND, AMPLITUDE_BOUND = 1e3, 1e2
    return float(LATTICE_BOUND if code == 0 else AMPLITUDE_BOUND)


def _initial_states(model: str, chains: list[Chain], y0, terms: str) -> np.ndarray:
    B, n = len(chains), 2 * chains[0].N
    if isinstance(y0, str):
        return np.array([make_equation(c, model, terms).initial_state(y0) for c in chains])
    if np.iscomplexobj(y0):
        A = np.asarray(y0)
        if model == "lattice" or A.shape not in ((B, n // 2), (n // 2,)):
            raise ParameterError([("y0", f"a complex y0 is A0 of an amplitude model, shape (B, N) = {(B, n // 2)} "
                                         f"or (N,); got shape {A.shape} for model {model!r}")])
        A = np.broadcast_to(A, (B, n // 2))
        y0 = np.concatenate([A.real, A.imag], axis=1)
    try:
        arr = np.asarray(y0, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError([("y0", f"must be 'rest', 'zero' or an array of shape (B, 2N) = {(B, n)}")]) from None
    if arr.shape == (n,):
        arr = np.broadcast_to(arr, (B, n))
    if arr.shape != (B, n):
        raise ParameterError([("y0", f"must have shape (B, 2N) = {(B, n)} or (2N,), got {arr.shape}")])
    if not np.all(np.isfinite(arr)):
        raise ParameterError([("y0", "must be finite (no NaN or inf)")])
    return np.ascontiguousarray(arr, dtype=np.float64).copy()


def _positive(problems, name, v, allow_inf=False):
    ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
    if ok:
        v = float(v)
        ok = (v > 0) and (math.isfinite(v) or (allow_inf and v == math.inf))
    if not ok:
        problems.append((name, f"must be a {'' if allow_inf else 'finite '}number > 0, got {v!r}"))


def integrate_batch(model: str, chains: Sequence[Chain], y0, t_end: float, *, t0: float = 0.0,
                    rtol: float = 1e-6, atol: float = 1e-8, steady: bool = False,
                    steady_tol: tuple[float, float] = (1e-7, 1e-8),
                    window: tuple[float, float, int] | None = None, harmonics: Sequence[int] = (1, 3),
                    t_record: float | None = None, t_eval=None, bound: float | None = None,
                    workers: int | None = None, terms: str | None = None, lanes: int = 32,
                    max_steps: int | None = None) -> BatchResult:
    """Integrate a batch of chains with the compiled DOP853 (scipy's steps, compiled and batched).

    Parameters
    ----------
    model : {"lattice", "order1", "order2"}
        Eq. "Eq mec normalizada", or Eq. "soliton" truncated at order 1 / 2.
    chains : sequence of Chain, length B
        They may differ in ``zeta_eps``, ``mu`` and ``K`` only (ParameterError otherwise).
    y0 : ndarray, shape (B, 2N) or (2N,), or "rest" / "zero"
        Initial states in the model's layout (lattice [u; u'], amplitude [Re A; Im A]; a complex
        array of shape (B, N) or (N,) is taken as A0); ``"rest"`` is the lattice at rest
        (A = -Lambda for the amplitude equations).
    t_end : float
        End time (> t0).
    t0 : float
    rtol, atol : float
        As in scipy (scale = atol + max(|y|, |y_new|) rtol).
    steady : bool
        Stop at the steady state of Eq. "critério de regime permanente" (amplitude models only).
    steady_tol : (float, float)
        Thresholds on max_n |dA_n/dt| and max_n |d2A_n/dt2|.
    window : (t_start, dt, M) or None
        Samples t_j = t_start + j dt, j < M, from the dense output. Lattice: streaming max |u_n|
        and harmonic sums (O(B N) memory). Amplitude models: max |A_n| and sum_n |A_n|^2 per
        sample (O(B M)), to label runs that do not converge (:meth:`BatchResult.labels`).
    harmonics : sequence of int
        Harmonics h of Theta for the lattice's window sums.
    t_record : float or None
        Also return the state at this time (e.g. ``t_end - 2 pi / Theta``), t0 < t_record <= t_end.
    t_eval : array_like, shape (n_eval,), or None
        Common times (increasing, in [t0, t_end]) at which to store the whole state.
    bound : float or None
        A state with max|y| > bound after an accepted step is ``diverged`` (may be inf). None:
        the reference path's defaults (``solvers.run.LATTICE_BOUND`` = 1e3 for the lattice,
        ``AMPLITUDE_BOUND`` = 1e2 for the amplitude models).
    workers : int or None
        Threads (None: all cores). Results do not depend on it.
    terms : {"paper", "derived"} or None
        Order-2 coefficients: the paper's Appendix table "auxiliares_sec_2" or the project's
        derivation (``equations/derived.py``). None: the default of
        :class:`~duffing_lattice.equations.amplitude.AmplitudeEquation`, so that the fast and the
        reference path integrate the same equation unless told otherwise.
    lanes : int
        Trajectories integrated side by side (SIMD width of the batch). Results do not depend on it.
    max_steps : int or None
        Accepted steps after which a trajectory is ``failed`` (None: no limit).

    Returns
    -------
    BatchResult

    Examples
    --------
    >>> from duffing_lattice import preset
    >>> c = preset("paper-hardening")
    >>> r = integrate_batch("order2", [c], "rest", 2e5, steady=True)
    >>> r.status_names[0]
    'converged'
    """
    if terms is None:
        terms = _DEFAULT_TERMS
    code = check_model(model, terms)
    if isinstance(chains, Chain):
        chains = [chains]
    chains = list(chains)
    ref = check_batch(chains, model)
    B, N = len(chains), ref.N
    n = 2 * N
    problems: list[tuple[str, str]] = []
    for name, v in (("t0", t0), ("t_end", t_end)):
        if not isinstance(v, (int, float, np.integer, np.floating)) or isinstance(v, bool) or not math.isfinite(v):
            problems.append((name, f"must be a finite number, got {v!r}"))
    if not problems and not t_end > t0:
        problems.append(("t_end", f"must be > t0 = {t0}, got {t_end!r}"))
    _positive(problems, "rtol", rtol)
    _positive(problems, "atol", atol)
    if not problems and rtol < 100 * np.finfo(float).eps:
        problems.append(("rtol", f"must be >= 100 * machine eps = {100 * np.finfo(float).eps:.3g}, got {rtol!r}"))
    if bound is None:
        bound = _default_bound(code)
    _positive(problems, "bound", bound, allow_inf=True)
    if steady and code == 0:
        problems.append(("steady", "the steady-state criterion is defined for the amplitude models "
                                   "('order1', 'order2'), not for the lattice"))
    tol1, tol2 = 1e-7, 1e-8
    try:
        tol1, tol2 = (float(x) for x in steady_tol)
        if not (tol1 > 0 and tol2 > 0):
            raise ValueError
    except (TypeError, ValueError):
        problems.append(("steady_tol", f"must be two numbers > 0, got {steady_tol!r}"))
    win_M, t_start, dt_win = 0, 0.0, 1.0
    harm = np.zeros(0, dtype=np.int64)
    if window is not None:
        try:
            t_start, dt_win, win_M = float(window[0]), float(window[1]), window[2]
            if isinstance(win_M, bool) or not isinstance(win_M, (int, np.integer)) or win_M < 1:
                raise ValueError
            win_M = int(win_M)
            if not (math.isfinite(t_start) and math.isfinite(dt_win) and dt_win > 0):
                raise ValueError
        except (TypeError, ValueError, IndexError):
            problems.append(("window", f"must be (t_start, dt > 0, M >= 1 integer), got {window!r}"))
            win_M = 0
        if win_M and not problems:
            last = t_start + (win_M - 1) * dt_win
            if t_start < t0 or last > t_end:
                problems.append(("window", f"samples must lie in [t0, t_end] = [{t0}, {t_end}], "
                                           f"got [{t_start}, {last}]"))
        try:
            harm = np.array([int(h) for h in harmonics], dtype=np.int64)
            if any(int(h) != h or h < 1 for h in harmonics):
                raise ValueError
        except (TypeError, ValueError):
            problems.append(("harmonics", f"must be positive integers, got {harmonics!r}"))
    rec = math.nan
    if t_record is not None:
        if not isinstance(t_record, (int, float, np.integer, np.floating)) or not (t0 < t_record <= t_end):
            problems.append(("t_record", f"must satisfy t0 < t_record <= t_end, got {t_record!r}"))
        else:
            rec = float(t_record)
    te = np.zeros(0)
    if t_eval is not None:
        te = np.asarray(t_eval, dtype=np.float64).reshape(-1)
        if te.size and (np.any(np.diff(te) <= 0) or te[0] < t0 or te[-1] > t_end or not np.all(np.isfinite(te))):
            problems.append(("t_eval", f"must be increasing and lie in [t0, t_end] = [{t0}, {t_end}]"))
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        problems.append(("workers", f"must be an integer >= 1 or None, got {workers!r}"))
    if isinstance(lanes, bool) or not isinstance(lanes, (int, np.integer)) or lanes < 1:
        problems.append(("lanes", f"must be an integer >= 1, got {lanes!r}"))
    if max_steps is None:
        max_steps = np.iinfo(np.int64).max
    elif isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
        problems.append(("max_steps", f"must be an integer >= 1 or None, got {max_steps!r}"))
    if problems:
        raise ParameterError(problems)
    Y0 = _initial_states(model, chains, y0, terms)

    P = np.ascontiguousarray(pack_parameters(model, chains, terms))
    chi_l, chi_nl, wmix, sign, eps, Theta, bc = shared_arguments(ref)
    status = np.full(B, FAILED, dtype=np.int64)
    t_out = np.full(B, np.nan)
    nfev = np.zeros(B, dtype=np.int64)
    nacc = np.zeros(B, dtype=np.int64)
    nrej = np.zeros(B, dtype=np.int64)
    y_out = np.full((B, n), np.nan)
    H = harm.size if win_M else 0
    maxabs = np.zeros((B, N if win_M else 0))
    hre = np.zeros((B, H if code == 0 else 0, N))
    him = np.zeros((B, H if code == 0 else 0, N))
    wpow = np.full((B, win_M if code != 0 else 0), np.nan)
    nwin = np.zeros(B, dtype=np.int64)
    yrec = np.full((B, n if not math.isnan(rec) else 0), np.nan)
    samples = np.full((B, te.size, n), np.nan)
    harm_run = harm if (win_M and code == 0) else np.zeros(0, dtype=np.int64)

    lanes = int(lanes)
    workers = int(workers)
    # Chunks run on the thread pool; a chunk fills its lanes (>= 16 per chunk where possible:
    # narrower lane groups do not vectorize), several chunks per worker balance the load.
    n_chunks = 1
    if workers > 1:
        n_chunks = max(1, min(workers * 4, -(-B // lanes)), min(workers, -(-B // 16)))
    bounds = np.linspace(0, B, n_chunks + 1).round().astype(np.int64)
    chunks = [np.arange(bounds[i], bounds[i + 1], dtype=np.int64) for i in range(n_chunks)
              if bounds[i + 1] > bounds[i]]

    def run(idx: np.ndarray) -> None:
        _run_lanes(code, idx, min(lanes, idx.size), Y0, P, chi_l, chi_nl, wmix, sign, eps, Theta, bc,
                   float(t0), float(t_end), float(rtol), float(atol), float(bound), np.int64(max_steps),
                   bool(steady), tol1, tol2, np.int64(win_M), t_start, dt_win, harm_run, rec, te,
                   status, t_out, nfev, nacc, nrej, y_out, maxabs, hre, him, wpow, nwin, yrec, samples)

    start = time.perf_counter()
    if workers == 1 or len(chunks) == 1:
        for c in chunks:
            run(c)
    else:
        with ThreadPoolExecutor(max_workers=min(workers, len(chunks))) as pool:
            list(pool.map(run, chunks))
    wall = time.perf_counter() - start

    sums = None
    if win_M and code == 0:
        sums = {int(h): hre[:, k] + 1j * him[:, k] for k, h in enumerate(harm)}
    return BatchResult(
        model=model, status=status.astype(np.int8), t=t_out, nfev=nfev, n_accepted=nacc,
        n_rejected=nrej, y=y_out, max_abs=maxabs if win_M else None, harmonic_sums=sums,
        window_power=wpow if (win_M and code != 0) else None,
        n_window=nwin, y_record=yrec if not math.isnan(rec) else None,
        t_eval=te if t_eval is not None else None, samples=samples if t_eval is not None else None,
        wall_s=wall, options=dict(rtol=rtol, atol=atol, steady=steady, steady_tol=(tol1, tol2),
                                  window=window, harmonics=tuple(int(h) for h in harm), t_record=t_record,
                                  bound=bound, t0=t0, t_end=t_end, terms=terms))
