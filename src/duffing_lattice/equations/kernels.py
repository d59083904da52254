"""Compiled (numba) right-hand sides for a batch of chains, the batch innermost.

These are the fast-path twins of :meth:`Lattice.rhs <duffing_lattice.equations.lattice.Lattice.rhs>`
(Eq. "Eq mec normalizada") and :meth:`AmplitudeEquation.rhs
<duffing_lattice.equations.amplitude.AmplitudeEquation.rhs>` (Eq. "soliton", order 1 = the eps
part, Eq. "Seculares_1" in the rotating frame; order 2 = the whole equation, either with the
coefficients L1..L5, F_chi_l, F_chi_l_chi_l, F_chi_nl and the quintic term of Appendix table
"auxiliares_sec_2" (``terms="paper"``) or with the derived secular terms of
``equations/derived.py`` (``terms="derived"``)). They compute the same terms in the same way
(same boundary handling as :mod:`duffing_lattice.equations.coupling`), so they agree with the
numpy code to rounding (tests/test_batched.py: 1e-13 relative on random states and chains).
``equations/derived.py`` is generated: if the derivation changes, :func:`_derived_coefficients`
and :func:`amplitude2_derived_rhs` must follow (the kernel test fails until they do).

Layout
------
A *lane group* of ``W`` trajectories is evaluated at once:

``y``   : float64, shape (2N, W)  state; column ``b`` is trajectory ``b`` (lattice: [u; u'],
          amplitude models: [Re A; Im A]).
``P``   : float64, shape (n_par, N, W)  per-site, per-trajectory parameters packed by
          :func:`pack_parameters` (zeta_eps, mu, K for the lattice; Lambda, mu, zeta_eps and the
          site coefficients L1..L5 for the amplitude equations).
``t``   : float64, shape (W,)  the time of each lane (only the lattice is non-autonomous).

The lane index is the innermost (contiguous) axis, so the loops over lanes have no branches and
vectorize (SIMD). Everything shared by a batch -- ``chi_l``, ``chi_nl``, ``sign``, ``eps``,
``Theta``, the boundary -- is passed once. The cost is O(N alpha) per lane and evaluation; no
N x N matrix is formed.

Lanes never interact: a lane's result does not depend on which other lanes are evaluated with
it, nor on its position (the kernels use no fast-math and no cross-lane reductions), which is
what makes the batched integrator's results independent of batch size, order and worker count.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numba import njit

from ..params import BOUNDARIES, Chain, ParameterError, close_match
from .amplitude import L1, L2, L3, L4, L5, TERMS

#: Model codes used by the compiled code (order 2 has one code per set of terms).
MODEL_CODES = {"lattice": 0, "order1": 1, "order2": 2}
ORDER2_DERIVED = 3
#: Coefficient sets of the order-2 equation the kernels implement.
FAST_TERMS = ("paper", "derived")
#: Boundary codes used by the compiled code.
BOUNDARY_CODES = {name: i for i, name in enumerate(BOUNDARIES)}  # fixed 0, free 1, periodic 2

# Rows of the packed amplitude-equation parameters P[:, n, b].
_A_LAM, _A_MU, _A_ZETA, _A_LAM3, _A_C1, _A_L1, _A_L2R, _A_L2I, _A_L3, _A_L4, _A_L5R, _A_L5I, _A_LAM2 = range(13)
# ... and for the derived order-2 terms (rows 0..4 as above, the G1 coefficients).
(_D_C1P, _D_D0R, _D_D0I, _D_D1, _D_D2, _D_D3, _D_D4R, _D_D4I, _D_E1R, _D_E1I, _D_E2,
 _D_E3) = range(5, 17)
#: Rows of the packed parameters, by model code.
N_PAR = {0: 3, 1: 13, 2: 13, 3: 17}
#: Rows of the scratch array needed by :func:`eval_rhs` (shape (N_SCRATCH, N, W)).
N_SCRATCH = 5


@njit(cache=True, fastmath=False, nogil=True, inline="always")
def _neighbour(n, m, N, bc, side):
    """Index and weights of the m-th neighbour on ``side`` (+1/-1) of site n.

    The neighbour difference X_n - X_{n+side*m} is ``ws * X_n - wn * X_j``:
    inside the chain ``(j, 1, 1)``; fixed ends ``(n, 1, 0)`` (X = 0 outside); free ends
    ``(n, 0, 0)`` (no spring); periodic wraps around (like ``np.roll``).
    """
    j = n + side * m
    if bc == 2:
        return j % N, 1.0, 1.0
    if j >= 0 and j < N:
        return j, 1.0, 1.0
    if bc == 0:
        return n, 1.0, 0.0
    return n, 0.0, 0.0


@njit(cache=True, fastmath=False, nogil=True)
def lattice_rhs(t, y, P, chi_l, chi_nl, sign, eps, Theta, bc, work, out):
    """Eq. "Eq mec normalizada" for a lane group (see the module docstring for shapes).

    u'' = -u - eps [2 zeta_eps u' +- u^3 + mu(n) u + sum_k chi_l^(k) Delta_k{u}]
          - eps^2 sum_k chi_nl^(k) [(u_n - u_{n+k})^3 + (u_n - u_{n-k})^3] - K_n cos(Theta t)

    Parameters
    ----------
    t : ndarray, shape (W,)
    y : ndarray, shape (2N, W)
    P : ndarray, shape (3, N, W)   rows zeta_eps, mu, K
    chi_l, chi_nl : ndarray, shape (alpha,)
    sign, eps, Theta : float
    bc : int  (0 fixed, 1 free, 2 periodic)
    work : ndarray, shape (>= 2, W)  scratch
    out : ndarray, shape (2N, W)  written
    """
    n2, W = y.shape
    N = n2 // 2
    alpha = chi_l.size
    if W == 1:
        # one lane: the same arithmetic, in the same order, without the lane loops
        c0 = math.cos(Theta * t[0])
        for n in range(N):
            cp = 0.0
            u = y[n, 0]
            for k in range(1, alpha + 1):
                cl = chi_l[k - 1]
                cnl = chi_nl[k - 1]
                if cl == 0.0 and cnl == 0.0:
                    continue
                jp, wsp, wnp = _neighbour(n, k, N, bc, 1)
                jm, wsm, wnm = _neighbour(n, k, N, bc, -1)
                dp = wsp * u - wnp * y[jp, 0]
                dm = wsm * u - wnm * y[jm, 0]
                cp += cl * (dp + dm)
                if cnl != 0.0:
                    cp += (eps * cnl) * (dp * dp * dp + dm * dm * dm)
            v = y[N + n, 0]
            lin = 2.0 * P[0, n, 0] * v + sign * (u * u * u) + P[1, n, 0] * u
            lin = lin + cp
            out[n, 0] = v
            out[N + n, 0] = -u - eps * lin - P[2, n, 0] * c0
        return
    cth = work[0]
    coup = work[1]
    for b in range(W):
        cth[b] = math.cos(Theta * t[b])
    for n in range(N):
        for b in range(W):
            coup[b] = 0.0
        for k in range(1, alpha + 1):
            cl = chi_l[k - 1]
            cnl = chi_nl[k - 1]
            if cl == 0.0 and cnl == 0.0:
                continue
            jp, wsp, wnp = _neighbour(n, k, N, bc, 1)
            jm, wsm, wnm = _neighbour(n, k, N, bc, -1)
            if cnl == 0.0:
                for b in range(W):
                    u = y[n, b]
                    dp = wsp * u - wnp * y[jp, b]
                    dm = wsm * u - wnm * y[jm, b]
                    coup[b] += cl * (dp + dm)
            else:
                ecnl = eps * cnl
                for b in range(W):
                    u = y[n, b]
                    dp = wsp * u - wnp * y[jp, b]
                    dm = wsm * u - wnm * y[jm, b]
                    coup[b] += cl * (dp + dm)
                    coup[b] += ecnl * (dp * dp * dp + dm * dm * dm)
        for b in range(W):
            u = y[n, b]
            v = y[N + n, b]
            lin = 2.0 * P[0, n, b] * v + sign * (u * u * u) + P[1, n, b] * u
            lin = lin + coup[b]
            out[n, b] = v
            out[N + n, b] = -u - eps * lin - P[2, n, b] * cth[b]


@njit(cache=True, fastmath=False, nogil=True)
def amplitude_rhs(order, y, P, chi_l, chi_nl, wmix, sign, eps, bc, S, work, out):
    """Eq. "soliton" truncated at ``order`` (1 or 2) for a lane group: dA/dt = i G(A) / 2.

    G = eps G1 (+ eps^2 G2 for order 2) with

    G1 = +-Lambda^3 +- 3|A|^2 A + (+-6 Lambda^2 + 2 i zeta + mu - 2 sigma) A + sum_k chi_l^(k) Delta_k{A}
    G2 = L1 A^2 + L2 + L3 |A|^2 + L4 A + L5 |A|^2 A - 15 |A|^4 A / 8
         + F_chi_l + F_chi_l_chi_l + F_chi_nl            (Appendix table "auxiliares_sec_2")

    F_chi_l = sum_k chi_l^(k) [ +-( 3 A^2 Delta_k{conj A}/4 - 3 Delta_k{A|A|^2}/4 - 3|A|^2 Delta_k{A}/2
              - 3 Lambda^2 Delta_k{A} ) - mu Delta_k{A}/4 - Delta_k{mu A}/4 ],
    F_chi_l_chi_l = sum_m wmix[m] Delta_m{A} (m = 1..2 alpha, weights from :func:`mix_weights`),
    F_chi_nl = sum_k 3 chi_nl^(k) [ D_+ |D_+|^2 + D_- |D_-|^2 ], D_+- = A_n - A_{n+-k}.

    Parameters
    ----------
    order : int, 1 or 2
    y : ndarray, shape (2N, W)  [Re A; Im A]
    P : ndarray, shape (13, N, W)  packed by :func:`pack_parameters`
    chi_l, chi_nl : ndarray, shape (alpha,)
    wmix : ndarray, shape (2 alpha + 1,)
    sign, eps : float
    bc : int  (0 fixed, 1 free, 2 periodic)
    S : ndarray, shape (5, N, W)  scratch (|A|^2, A|A|^2, mu A)
    work : ndarray, shape (>= 4, W)  scratch
    out : ndarray, shape (2N, W)  written: [d Re A/dt; d Im A/dt]
    """
    n2, W = y.shape
    N = n2 // 2
    alpha = chi_l.size
    eps2 = eps * eps
    two = order == 2
    if two:
        for n in range(N):
            for b in range(W):
                ar = y[n, b]
                ai = y[N + n, b]
                a2 = ar * ar + ai * ai
                S[0, n, b] = a2
                S[1, n, b] = ar * a2
                S[2, n, b] = ai * a2
                mu = P[_A_MU, n, b]
                S[3, n, b] = mu * ar
                S[4, n, b] = mu * ai
    g1r = work[0]
    g1i = work[1]
    g2r = work[2]
    g2i = work[3]
    mmax = 2 * alpha if two else alpha
    for n in range(N):
        # --- on-site terms ---
        for b in range(W):
            ar = y[n, b]
            ai = y[N + n, b]
            a2 = ar * ar + ai * ai
            s3a2 = sign * 3.0 * a2
            c1r = P[_A_C1, n, b]
            c1i = 2.0 * P[_A_ZETA, n, b]
            g1r[b] = P[_A_LAM3, n, b] + s3a2 * ar + (c1r * ar - c1i * ai)
            g1i[b] = s3a2 * ai + (c1r * ai + c1i * ar)
        if two:
            for b in range(W):
                ar = y[n, b]
                ai = y[N + n, b]
                a2 = ar * ar + ai * ai
                l1 = P[_A_L1, n, b]
                l5a2r = P[_A_L5R, n, b] * a2
                l5a2i = P[_A_L5I, n, b] * a2
                q = 15.0 / 8.0 * (a2 * a2)
                l4 = P[_A_L4, n, b]
                g2r[b] = (l1 * (ar * ar - ai * ai) + P[_A_L2R, n, b] + P[_A_L3, n, b] * a2 + l4 * ar
                          + (l5a2r * ar - l5a2i * ai) - q * ar)
                g2i[b] = (l1 * (ar * ai + ai * ar) + P[_A_L2I, n, b] + l4 * ai
                          + (l5a2r * ai + l5a2i * ar) - q * ai)
        # --- couplings, one neighbour distance m at a time ---
        for m in range(1, mmax + 1):
            cl = chi_l[m - 1] if m <= alpha else 0.0
            cnl = chi_nl[m - 1] if (two and m <= alpha) else 0.0
            wm = wmix[m] if two else 0.0
            if cl == 0.0 and cnl == 0.0 and wm == 0.0:
                continue
            jp, wsp, wnp = _neighbour(n, m, N, bc, 1)
            jm, wsm, wnm = _neighbour(n, m, N, bc, -1)
            if not two:
                # G1: chi_l Delta_m{A}
                for b in range(W):
                    arn = y[n, b]
                    ain = y[N + n, b]
                    dr = (wsp * arn - wnp * y[jp, b]) + (wsm * arn - wnm * y[jm, b])
                    di = (wsp * ain - wnp * y[N + jp, b]) + (wsm * ain - wnm * y[N + jm, b])
                    g1r[b] += cl * dr
                    g1i[b] += cl * di
                continue
            if cl == 0.0 and cnl == 0.0:
                # F_chi_l_chi_l only (m > alpha)
                for b in range(W):
                    arn = y[n, b]
                    ain = y[N + n, b]
                    dr = (wsp * arn - wnp * y[jp, b]) + (wsm * arn - wnm * y[jm, b])
                    di = (wsp * ain - wnp * y[N + jp, b]) + (wsm * ain - wnm * y[N + jm, b])
                    g2r[b] += wm * dr
                    g2i[b] += wm * di
                continue
            c3 = 3.0 * cnl
            nonlinear = cnl != 0.0
            for b in range(W):
                arn = y[n, b]
                ain = y[N + n, b]
                pr = wsp * arn - wnp * y[jp, b]          # A_n - A_{n+m}
                pi = wsp * ain - wnp * y[N + jp, b]
                qr = wsm * arn - wnm * y[jm, b]          # A_n - A_{n-m}
                qi = wsm * ain - wnm * y[N + jm, b]
                dr = pr + qr                             # Delta_m{A}
                di = pi + qi
                # G1: chi_l Delta_m{A}
                g1r[b] += cl * dr
                g1i[b] += cl * di
                # F_chi_l
                dBr = (wsp * S[1, n, b] - wnp * S[1, jp, b]) + (wsm * S[1, n, b] - wnm * S[1, jm, b])
                dBi = (wsp * S[2, n, b] - wnp * S[2, jp, b]) + (wsm * S[2, n, b] - wnm * S[2, jm, b])
                dMr = (wsp * S[3, n, b] - wnp * S[3, jp, b]) + (wsm * S[3, n, b] - wnm * S[3, jm, b])
                dMi = (wsp * S[4, n, b] - wnp * S[4, jp, b]) + (wsm * S[4, n, b] - wnm * S[4, jm, b])
                a2 = S[0, n, b]
                sqr = arn * arn - ain * ain
                sqi = arn * ain + ain * arn
                l2 = 3.0 * P[_A_LAM2, n, b]
                nlr = 0.75 * (sqr * dr + sqi * di) - 0.75 * dBr - 1.5 * a2 * dr - l2 * dr
                nli = 0.75 * (sqi * dr - sqr * di) - 0.75 * dBi - 1.5 * a2 * di - l2 * di
                mu = P[_A_MU, n, b]
                g2r[b] += cl * (sign * nlr - 0.25 * mu * dr - 0.25 * dMr)
                g2i[b] += cl * (sign * nli - 0.25 * mu * di - 0.25 * dMi)
                # F_chi_l_chi_l
                g2r[b] += wm * dr
                g2i[b] += wm * di
                # F_chi_nl
                if nonlinear:
                    p2 = pr * pr + pi * pi
                    q2 = qr * qr + qi * qi
                    g2r[b] += c3 * (pr * p2 + qr * q2)
                    g2i[b] += c3 * (pi * p2 + qi * q2)
        # --- dA/dt = i (eps G1 + eps^2 G2) / 2 ---
        if two:
            for b in range(W):
                gr = eps * g1r[b] + eps2 * g2r[b]
                gi = eps * g1i[b] + eps2 * g2i[b]
                out[n, b] = -0.5 * gi
                out[N + n, b] = 0.5 * gr
        else:
            for b in range(W):
                out[n, b] = -0.5 * (eps * g1i[b])
                out[N + n, b] = 0.5 * (eps * g1r[b])


@njit(cache=True, fastmath=False, nogil=True)
def amplitude2_derived_rhs(y, P, chi_l, chi_nl, sign, eps, bc, S, work, out):
    """Eq. "soliton" at order 2 with the derived secular terms (``terms="derived"``).

    G1 as in :func:`amplitude_rhs`; G2 as ``equations/derived.py`` (``G2_derived``) computes it,
    with P = G1 + 2 sigma A the O(eps) field and, per coupling order k and side,
    D B = A_n - A_{n+-k}, D Lambda, D P (boundary handling of ``neighbour_difference``):

    G2 = d0 + d1 A + d2 A^2 + d3 |A|^2 + d4 |A|^2 A - 15 |A|^4 A / 8
         + sum_k chi_l^(k) sum_+- [e1 D B + e2 D Lambda - D P / 4 + e3 A D Lambda
                                   +- 3 A^2 conj(D B) / 4 -+ 3 |A|^2 D B / 2]
         + sum_k chi_nl^(k) sum_+- [3 |D B|^2 D B + 6 D B D Lambda^2 + D Lambda^3]

    Parameters
    ----------
    y : ndarray, shape (2N, W);  P : ndarray, shape (17, N, W) (:func:`pack_parameters`)
    S : ndarray, shape (5, N, W) scratch;  work : ndarray, shape (>= 4, W) scratch
    out : ndarray, shape (2N, W)  written
    """
    n2, W = y.shape
    N = n2 // 2
    alpha = chi_l.size
    eps2 = eps * eps
    # pass 1: G1 (rows 0, 1) and P = G1 + 2 sigma A (rows 2, 3) at every site
    for n in range(N):
        for b in range(W):
            ar = y[n, b]
            ai = y[N + n, b]
            a2 = ar * ar + ai * ai
            s3a2 = sign * 3.0 * a2
            c1r = P[_A_C1, n, b]
            c1i = 2.0 * P[_A_ZETA, n, b]
            cpr = P[_D_C1P, n, b]
            S[0, n, b] = P[_A_LAM3, n, b] + s3a2 * ar + (c1r * ar - c1i * ai)
            S[1, n, b] = s3a2 * ai + (c1r * ai + c1i * ar)
            S[2, n, b] = P[_A_LAM3, n, b] + (cpr * ar - c1i * ai) + s3a2 * ar
            S[3, n, b] = (cpr * ai + c1i * ar) + s3a2 * ai
        for m in range(1, alpha + 1):
            cl = chi_l[m - 1]
            if cl == 0.0:
                continue
            jp, wsp, wnp = _neighbour(n, m, N, bc, 1)
            jm, wsm, wnm = _neighbour(n, m, N, bc, -1)
            for b in range(W):
                arn = y[n, b]
                ain = y[N + n, b]
                pr = wsp * arn - wnp * y[jp, b]
                pi = wsp * ain - wnp * y[N + jp, b]
                qr = wsm * arn - wnm * y[jm, b]
                qi = wsm * ain - wnm * y[N + jm, b]
                S[0, n, b] += cl * (pr + qr)
                S[1, n, b] += cl * (pi + qi)
                S[2, n, b] += cl * pr
                S[3, n, b] += cl * pi
                S[2, n, b] += cl * qr
                S[3, n, b] += cl * qi
    g2r = work[0]
    g2i = work[1]
    for n in range(N):
        # on-site terms of G2
        for b in range(W):
            ar = y[n, b]
            ai = y[N + n, b]
            a2 = ar * ar + ai * ai
            d4a2r = P[_D_D4R, n, b] * a2
            d4a2i = P[_D_D4I, n, b] * a2
            d1 = P[_D_D1, n, b]
            q = 15.0 / 8.0 * (a2 * a2)
            g2r[b] = (P[_D_D0R, n, b] + d1 * ar + P[_D_D2, n, b] * (ar * ar - ai * ai) + P[_D_D3, n, b] * a2
                      + (d4a2r * ar - d4a2i * ai) - q * ar)
            g2i[b] = (P[_D_D0I, n, b] + d1 * ai + P[_D_D2, n, b] * (ar * ai + ai * ar)
                      + (d4a2r * ai + d4a2i * ar) - q * ai)
        for m in range(1, alpha + 1):
            cl = chi_l[m - 1]
            cnl = chi_nl[m - 1]
            if cl == 0.0 and cnl == 0.0:
                continue
            for side in (1, -1):
                j, ws, wn = _neighbour(n, m, N, bc, side)
                if cl != 0.0:
                    for b in range(W):
                        arn = y[n, b]
                        ain = y[N + n, b]
                        dr = ws * arn - wn * y[j, b]
                        di = ws * ain - wn * y[N + j, b]
                        dl = ws * P[_A_LAM, n, b] - wn * P[_A_LAM, j, b]
                        dpr = ws * S[2, n, b] - wn * S[2, j, b]
                        dpi = ws * S[3, n, b] - wn * S[3, j, b]
                        e1r = P[_D_E1R, n, b]
                        e1i = P[_D_E1I, n, b]
                        e2 = P[_D_E2, n, b]
                        e3dl = P[_D_E3, n, b] * dl
                        a2 = ar2 = arn * arn + ain * ain
                        sqr = arn * arn - ain * ain
                        sqi = arn * ain + ain * arn
                        accr = ((e1r * dr - e1i * di) + e2 * dl - 0.25 * dpr + e3dl * arn
                                + sign * 0.75 * (sqr * dr + sqi * di) - sign * 1.5 * (a2 * dr))
                        acci = ((e1r * di + e1i * dr) - 0.25 * dpi + e3dl * ain
                                + sign * 0.75 * (sqi * dr - sqr * di) - sign * 1.5 * (ar2 * di))
                        g2r[b] += cl * accr
                        g2i[b] += cl * acci
                if cnl != 0.0:
                    for b in range(W):
                        arn = y[n, b]
                        ain = y[N + n, b]
                        dr = ws * arn - wn * y[j, b]
                        di = ws * ain - wn * y[N + j, b]
                        dl = ws * P[_A_LAM, n, b] - wn * P[_A_LAM, j, b]
                        d2 = dr * dr + di * di
                        dl2 = 6.0 * (dl * dl)
                        g2r[b] += cnl * (3.0 * d2 * dr + dl2 * dr + dl * dl * dl)
                        g2i[b] += cnl * (3.0 * d2 * di + dl2 * di)
        for b in range(W):
            gr = eps * S[0, n, b] + eps2 * g2r[b]
            gi = eps * S[1, n, b] + eps2 * g2i[b]
            out[n, b] = -0.5 * gi
            out[N + n, b] = 0.5 * gr


@njit(cache=True, fastmath=False, nogil=True)
def eval_rhs(model, t, y, P, chi_l, chi_nl, wmix, sign, eps, Theta, bc, S, work, out):
    """Dispatch on the model code (0 lattice, 1 order 1, 2 order 2 paper terms, 3 order 2
    derived terms); shapes as above."""
    if model == 0:
        lattice_rhs(t, y, P, chi_l, chi_nl, sign, eps, Theta, bc, work, out)
    elif model == ORDER2_DERIVED:
        amplitude2_derived_rhs(y, P, chi_l, chi_nl, sign, eps, bc, S, work, out)
    else:
        amplitude_rhs(model, y, P, chi_l, chi_nl, wmix, sign, eps, bc, S, work, out)


# --- packing (Python) ---------------------------------------------------------------------------
SHARED_FIELDS = ("N", "alpha", "chi_l", "chi_nl", "sign", "eps", "Theta", "boundary")


def check_model(model: str, terms: str = "paper") -> int:
    """The model code of ``model`` (``lattice``, ``order1``, ``order2``) with ``terms``.

    ``terms`` selects the order-2 coefficients (``"paper"``: Appendix table "auxiliares_sec_2";
    ``"derived"``: ``equations/derived.py``); order 1 and the lattice do not depend on it.
    """
    problems = []
    if model not in MODEL_CODES:
        problems.append(("model", f"unknown model {model!r}; use one of {tuple(MODEL_CODES)}"
                         + close_match(str(model), MODEL_CODES)))
    if terms not in TERMS:
        problems.append(("terms", f"must be one of {TERMS}, got {terms!r}" + close_match(str(terms), TERMS)))
    elif terms not in FAST_TERMS:
        problems.append(("terms", f"terms={terms!r} has no compiled kernel (available: {FAST_TERMS}); "
                                  f"use the reference path"))
    if problems:
        raise ParameterError(problems)
    if model == "order2" and terms == "derived":
        return ORDER2_DERIVED
    return MODEL_CODES[model]


def check_batch(chains: Sequence[Chain], model: str) -> Chain:
    """Check that every chain of a batch shares the batch-wide parameters; return the first.

    Only ``zeta_eps``, ``mu`` and ``K`` may differ between the chains of one batch.
    """
    if isinstance(chains, Chain):
        chains = [chains]
    chains = list(chains)
    if not chains:
        raise ParameterError([("chains", "must contain at least one Chain")])
    bad = [i for i, c in enumerate(chains) if not isinstance(c, Chain)]
    if bad:
        raise ParameterError([("chains", f"items {bad[:5]} are not Chain objects")])
    ref = chains[0]
    problems = []
    for name in SHARED_FIELDS:
        v0 = getattr(ref, name)
        diff = [i for i, c in enumerate(chains) if getattr(c, name) != v0]
        if diff:
            problems.append((name, f"must be the same for every chain of a batch (chain 0 has {v0!r}, "
                                   f"chains {diff[:5]} differ); split the batch by {name}"))
    if problems:
        raise ParameterError(problems)
    if model in ("order1", "order2"):
        ref.check_amplitude_frequency()
    return ref


def mix_weights(chi_l: Sequence[float]) -> np.ndarray:
    """Weights w_m, m = 0..2 alpha, with F_chi_l_chi_l = sum_m w_m Delta_m{A}.

    From F = sum_k sum_j chi_l^(k) chi_l^(j) [Delta_{|k-j|}/4 + Delta_{k+j}/4 - Delta_j/2 - Delta_k/2]
    (Appendix table "auxiliares_sec_2"; Delta_0 = 0).
    """
    alpha = len(chi_l)
    w = np.zeros(2 * alpha + 1)
    for k in range(1, alpha + 1):
        for j in range(1, alpha + 1):
            c = chi_l[k - 1] * chi_l[j - 1]
            if c == 0.0:
                continue
            if k != j:
                w[abs(k - j)] += 0.25 * c
            w[k + j] += 0.25 * c
            w[j] -= 0.5 * c
            w[k] -= 0.5 * c
    w[0] = 0.0
    return w


def _derived_coefficients(Lam, mu, zeta, Th, sg, s):
    """Per-site coefficients of ``derived.G2_derived`` (same expressions, same order).

    Returns d0 (complex), d1, d2, d3 (real), d4 (complex), e1 (complex), e2, e3 (real): see
    :func:`amplitude2_derived_rhs`.
    """
    D = (Th - 1) * (Th + 1)
    d0 = (-(1/4)*Lam**3*(6*Lam**2*Th**2 - 42*Lam**2 + Th**2*mu*s + 2*Th**2*sg*s - 2*1j*Th**2*s*zeta
                         - 24*1j*Th*s*zeta - 13*mu*s - 2*sg*s + 2*1j*s*zeta)/D)
    d1 = (-(1/4)*(36*Lam**4*Th**2 - 198*Lam**4 + 12*Lam**2*Th**2*mu*s - 60*Lam**2*mu*s + Th**2*mu**2
                  + 4*Th**2*zeta**2 - mu**2 - 4*zeta**2)/D)
    d2 = ((3/4))*Lam**3*(Th**2 - 3*Th + 18)/(Th*(Th - 3))
    d3 = -(3/2)*Lam**3*(Th**2 - 19)/D
    d4 = (-(3/2)*(6*Lam**2*Th**4 - 132*Lam**2*Th**2 + 414*Lam**2 + Th**4*mu*s + 2*1j*Th**4*s*zeta
                  - 10*Th**2*mu*s - 20*1j*Th**2*s*zeta + 9*mu*s + 18*1j*s*zeta)
          / ((Th - 3)*(Th - 1)*(Th + 1)*(Th + 3)))
    e1 = -(1/4)*(6*Lam**2*s + mu - 2*1j*zeta)
    e2 = 3*Lam**2*s/D
    e3 = 12*Lam*s/D
    return d0, d1, d2, d3, d4, e1, e2, e3


def pack_parameters(model: str, chains: Sequence[Chain], terms: str = "paper") -> np.ndarray:
    """Per-site, per-chain parameters of a batch, shape (B, n_par, N), float64.

    lattice: rows zeta_eps, mu, K. Amplitude models: Lambda, mu, zeta_eps, +-Lambda^3,
    +-6 Lambda^2 + mu - 2 sigma (G1), then for the paper's order-2 terms L1, Re L2, Im L2, L3,
    L4, Re L5, Im L5, Lambda^2 (the coefficient functions of
    :mod:`duffing_lattice.equations.amplitude`), for the derived ones +-6 Lambda^2 + mu and the
    coefficients of :func:`_derived_coefficients`.
    """
    code = check_model(model, terms)
    chains = list(chains)
    B, N = len(chains), chains[0].N
    P = np.empty((B, N_PAR[code], N))
    for i, c in enumerate(chains):
        if code == 0:
            P[i, 0], P[i, 1], P[i, 2] = c.zeta_eps, c.mu, c.K
            continue
        s, Th, sg = c.sign, c.Theta, c.sigma
        Lam, mu, ze = c.Lambda, c.mu, c.zeta_eps
        P[i, _A_LAM] = Lam
        P[i, _A_MU] = mu
        P[i, _A_ZETA] = ze
        P[i, _A_LAM3] = s * Lam**3
        P[i, _A_C1] = s * 6.0 * Lam**2 + mu - 2.0 * sg
        if code == ORDER2_DERIVED:
            d0, d1, d2, d3, d4, e1, e2, e3 = _derived_coefficients(Lam, mu, ze, Th, sg, s)
            P[i, _D_C1P] = 6 * Lam**2 * s + mu
            P[i, _D_D0R], P[i, _D_D0I] = d0.real, d0.imag
            P[i, _D_D1] = np.real(d1)
            P[i, _D_D2] = d2
            P[i, _D_D3] = d3
            P[i, _D_D4R], P[i, _D_D4I] = d4.real, d4.imag
            P[i, _D_E1R], P[i, _D_E1I] = e1.real, e1.imag
            P[i, _D_E2] = e2
            P[i, _D_E3] = e3
            continue
        P[i, _A_L1] = L1(Lam, Th)
        l2 = L2(Lam, mu, ze, Th, sg, s)
        P[i, _A_L2R], P[i, _A_L2I] = l2.real, l2.imag
        P[i, _A_L3] = L3(Lam, Th)
        P[i, _A_L4] = L4(Lam, mu, ze, Th, s)
        l5 = L5(Lam, mu, ze, Th, s)
        P[i, _A_L5R], P[i, _A_L5I] = l5.real, l5.imag
        P[i, _A_LAM2] = Lam**2
    return P


def shared_arguments(chain: Chain):
    """``(chi_l, chi_nl, wmix, sign, eps, Theta, bc)`` of a batch, typed for the kernels."""
    chi_l = np.asarray(chain.chi_l, dtype=np.float64)
    chi_nl = np.asarray(chain.chi_nl, dtype=np.float64)
    if chi_l.size == 0:
        chi_l = np.zeros(0)
        chi_nl = np.zeros(0)
    return (chi_l, chi_nl, mix_weights(chain.chi_l), float(chain.sign), float(chain.eps),
            float(chain.Theta), int(BOUNDARY_CODES[chain.boundary]))


def rhs_batch(model: str, chains: Sequence[Chain], t, Y: np.ndarray, terms: str = "paper") -> np.ndarray:
    """Evaluate the compiled right-hand side for a batch, in the (B, 2N) layout.

    Parameters
    ----------
    model : {"lattice", "order1", "order2"}
    chains : sequence of Chain, length B (sharing everything but zeta_eps, mu, K)
    t : float or array_like, shape (B,)
    Y : ndarray, shape (B, 2N)
    terms : {"paper", "derived"}

    Returns
    -------
    ndarray, shape (B, 2N): row b equals ``make_equation(chains[b], model, terms).rhs(t[b], Y[b])``.
    """
    code = check_model(model, terms)
    ref = check_batch(chains, model)
    chains = list(chains) if not isinstance(chains, Chain) else [chains]
    Y = np.asarray(Y, dtype=np.float64)
    B = len(chains)
    if Y.shape != (B, 2 * ref.N):
        raise ParameterError([("Y", f"must have shape (B, 2N) = {(B, 2 * ref.N)}, got {Y.shape}")])
    tv = np.ascontiguousarray(np.broadcast_to(np.asarray(t, dtype=np.float64), (B,)))
    P = np.ascontiguousarray(pack_parameters(model, chains, terms).transpose(1, 2, 0))
    yl = np.ascontiguousarray(Y.T)
    out = np.empty_like(yl)
    S = np.empty((N_SCRATCH, ref.N, B))
    work = np.empty((4, B))
    chi_l, chi_nl, wmix, sign, eps, Theta, bc = shared_arguments(ref)
    eval_rhs(code, tv, yl, P, chi_l, chi_nl, wmix, sign, eps, Theta, bc, S, work, out)
    return np.ascontiguousarray(out.T)
