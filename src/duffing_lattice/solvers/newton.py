"""Steady states of the amplitude equations by Newton's method, with an analytic banded Jacobian.

The stationary rotating-frame amplitude equation (Eq. "soliton" with dA/dt = 0),

    F(A) = eps G1(A) + eps^2 G2(A) = 0      (order 2; order 1 keeps eps G1 only),

is solved as a real system of 2N unknowns (Re A_n, Im A_n). G is not analytic in A (it contains
|A|^2 = A conj(A)), so its derivative is written with Wirtinger derivatives,

    dG = P dA + Q d(conj A),   P = dG/dA,   Q = dG/d(conj A),

and, with dA = dx + i dy, the real Jacobian of [Re G; Im G] with respect to [x; y] is

    [[Re(P + Q), -Im(P - Q)],
     [Im(P + Q),  Re(P - Q)]].

Every term of G1 and G2 (Appendix table "auxiliares_sec_2") is an on-site function or a
coupling operator Delta_k (Eq. of the last row of that table) multiplied on the left or right by
an on-site factor, so P and Q are *banded*: the half-bandwidth is alpha at order 1 and 2 alpha at
order 2 (F_{chi_l chi_l} contains Delta_{k+j}, k, j <= alpha); a periodic chain adds the
wrap-around corners. In the interleaved ordering (x_0, y_0, x_1, y_1, ...) the real Jacobian is
banded with half-bandwidth 2 b + 1 (b the complex half-bandwidth), so one factorization costs
O(N b^2) (``scipy.linalg.solve_banded``); a periodic chain uses a sparse LU
(``scipy.sparse.linalg.splu``) of the banded-plus-corner matrix.

Public functions
----------------
* :func:`wirtinger` -- the banded P, Q at a state;
* :func:`jacobian` -- the real Jacobian of G (the residual) or of ``rhs`` (dA/dt = i G / 2);
* :func:`eigenvalues` -- eigenvalues of the rhs Jacobian (linear stability of a steady state);
* :func:`newton_steady` -- damped Newton from an initial guess, returning :class:`NewtonResult`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg

from ..equations.amplitude import AmplitudeEquation, L1, L3, L4, L5, make_equation
from ..equations.state import join_complex, split_complex
from ..params import Chain, ParameterError, close_match

__all__ = ["Band", "wirtinger", "jacobian", "eigenvalues", "residual", "NewtonResult", "newton_steady",
           "NEWTON_STATUSES", "LINEAR_SOLVERS", "as_equation"]

NEWTON_STATUSES = ("converged", "max_iter", "singular", "diverged")
LINEAR_SOLVERS = ("auto", "banded", "sparse", "dense")


# --- banded operators with per-row coefficients ----------------------------------------------
class Band:
    """An N x N complex operator stored by diagonals: ``M[n, n + o] = D[o + w, n]``, |o| <= w.

    For a periodic chain the column index wraps (``(n + o) mod N``, duplicates add up); otherwise
    entries whose column falls outside 0..N-1 are kept at zero. Every operator of Eq. "soliton"
    is a sum of ``diag(v) Delta_k``, ``Delta_k diag(v)``, ``diag(v)`` and (``terms="derived"``)
    products of two bond differences; each is built here in O(N w) vectorized operations.
    """

    __slots__ = ("N", "periodic", "w", "D", "_idx")

    def __init__(self, N: int, periodic: bool, w: int, D: np.ndarray | None = None):
        self.N = N
        self.periodic = periodic
        self.w = w
        self.D = np.zeros((2 * w + 1, N), dtype=complex) if D is None else D
        self._idx = _index(N, w)

    # construction
    def add(self, off: int, rows) -> None:
        self.D[off + self.w] += rows

    def add_diag(self, v) -> None:
        self.D[self.w] += v

    def add_scaled(self, other: "Band", left=None, right=None, c: complex = 1.0) -> None:
        """self += c diag(left) other diag(right) (``None`` means the identity)."""
        r = other.D if c == 1.0 else c * other.D
        if left is not None:
            r = r * left
        if right is not None:
            r = r * np.asarray(right)[self._idx]
        self.D += r

    def matmul(self, other: "Band") -> "Band":
        """The product self @ other (offsets add up; must stay within the width)."""
        w = self.w
        out = Band(self.N, self.periodic, w)
        for i in np.flatnonzero(np.any(self.D != 0, axis=1)):
            o1 = i - w
            shifted = other.D[:, self._idx[i]] * self.D[i]      # other rows taken at n + o1
            lo, hi = max(0, -o1), min(2 * w + 1, 2 * w + 1 - o1)  # keep o1 + o2 within [-w, w]
            if np.any(shifted[:lo] != 0) or np.any(shifted[hi:] != 0):
                raise ValueError("band product exceeds the band width")
            out.D[lo + o1:hi + o1] += shifted[lo:hi]
        return out

    @property
    def bandwidth(self) -> int:
        nz = np.flatnonzero(np.any(self.D != 0, axis=1)) - self.w
        return int(np.max(np.abs(nz))) if nz.size else 0

    def matvec(self, x: np.ndarray) -> np.ndarray:
        return np.sum(self.D * np.asarray(x)[self._idx], axis=0)

    def triplets(self):
        """(rows, cols, values) of the pattern (duplicates possible when periodic)."""
        N, w = self.N, self.w
        rows = np.broadcast_to(np.arange(N), (2 * w + 1, N))
        cols = rows + np.arange(-w, w + 1)[:, None]
        keep = np.ones(cols.shape, bool) if self.periodic else (cols >= 0) & (cols < N)
        return rows[keep], np.mod(cols[keep], N), self.D[keep]

    def dense(self) -> np.ndarray:
        M = np.zeros((self.N, self.N), dtype=complex)
        r, c, v = self.triplets()
        np.add.at(M, (r, c), v)
        return M


@functools.lru_cache(maxsize=64)
def _index(N: int, w: int) -> np.ndarray:
    """IDX[o + w, n] = (n + o) mod N."""
    idx = np.mod(np.arange(N)[None, :] + np.arange(-w, w + 1)[:, None], N)
    idx.setflags(write=False)
    return idx


@functools.lru_cache(maxsize=256)
def _delta_rows(N: int, k: int, boundary: str, w: int) -> np.ndarray:
    B = np.zeros((2 * w + 1, N))
    if k == 0:
        return B
    n = np.arange(N)
    if boundary == "periodic":
        B[w] += 2.0
        if k <= w:
            B[w + k] -= 1.0
            B[w - k] -= 1.0
        return B
    up = (n + k < N).astype(float)
    dn = (n - k >= 0).astype(float)
    B[w] += 2.0 if boundary == "fixed" else up + dn
    if k <= w:
        B[w + k] -= up
        B[w - k] -= dn
    return B


def delta_band(N: int, k: int, boundary: str, w: int | None = None) -> Band:
    """Delta_k{X}_n = 2 X_n - X_{n+k} - X_{n-k} as a :class:`Band` (``equations.coupling.delta``).

    The width ``w`` (default k) must hold the offsets +-k, except where they fall outside a
    non-periodic chain (k >= N).
    """
    w = k if w is None else w
    if k > w and (boundary == "periodic" or k < N):
        raise ValueError(f"Delta_{k} does not fit a band of width {w}")
    return Band(N, boundary == "periodic", w, _delta_rows(N, k, boundary, w).astype(complex))


def difference_band(N: int, k: int, boundary: str, side: int, w: int | None = None) -> Band:
    """X_n - X_{n + side k} as a :class:`Band` (``equations.coupling.neighbour_difference``)."""
    w = k if w is None else w
    B = Band(N, boundary == "periodic", w)
    n = np.arange(N)
    if boundary == "periodic":
        B.add(0, 1.0)
        B.add(side * k, -1.0)
        return B
    has = ((n + side * k >= 0) & (n + side * k < N)).astype(float)
    B.add(0, 1.0 if boundary == "fixed" else has)
    B.add(side * k, -has)
    return B


# --- the Wirtinger derivatives of Eq. "soliton" ----------------------------------------------
def as_equation(obj: Any, model: str = "order2", terms: str | None = None) -> AmplitudeEquation:
    """An :class:`AmplitudeEquation` from itself or from a chain, a model name and ``terms``
    (None: the equation's default)."""
    if isinstance(obj, AmplitudeEquation):
        return obj
    if isinstance(obj, Chain):
        if model not in ("order1", "order2"):
            raise ParameterError([("model", f"must be 'order1' or 'order2', got {model!r}"
                                   + close_match(str(model), ("order1", "order2")))])
        return make_equation(obj, model) if terms is None else make_equation(obj, model, terms)
    raise ParameterError([("chain", f"must be a Chain or an AmplitudeEquation, got {type(obj).__name__}")])


def wirtinger(eq: AmplitudeEquation, A: np.ndarray) -> tuple[Band, Band]:
    """P = dG/dA and Q = dG/d(conj A) of G = eps G1 (+ eps^2 G2), Eq. "soliton".

    Parameters
    ----------
    eq : AmplitudeEquation
    A : complex ndarray, shape (N,)

    Returns
    -------
    (P, Q) : Band, Band
        Half-bandwidth alpha (order 1) or 2 alpha (order 2), wrapped when periodic.

    Notes
    -----
    The on-site part of G2 is the same for ``terms="paper"`` and ``"derived"`` (the derived
    on-site coefficients equal L1..L5); the coupling part follows ``eq.terms``: the printed
    F_chi_l, F_chi_l_chi_l, F_chi_nl below, or :func:`_derived_coupling`. Term by term for
    ``"paper"`` (s = +-1 the sign, D = Delta_k, n.d. = on-site):

    * G1: P = 6 s |A|^2 + s 6 Lambda^2 + 2 i zeta + mu - 2 sigma + sum_k chi_k D_k,  Q = 3 s A^2;
    * L1 A^2 -> P += 2 L1 A;  L3 |A|^2 -> P += L3 conj A, Q += L3 A;  L4 A -> P += L4;
      L5 |A|^2 A -> P += 2 L5 |A|^2, Q += L5 A^2;  -15 |A|^4 A / 8 -> P += -45 |A|^4 / 8,
      Q += -15 |A|^2 A^2 / 4;
    * F_chi_l: 3 A^2 D(conj A)/4 -> P += 3 A D(conj A)/2, Q += 3 diag(A^2) D / 4;
      -3 D(A |A|^2)/4 -> P += -3 D diag(|A|^2)/2, Q += -3 D diag(A^2)/4;
      -3 |A|^2 D(A)/2 -> P += -3 (conj A D(A) + diag(|A|^2) D)/2, Q += -3 A D(A)/2;
      -3 Lambda^2 D(A) -> P += -3 diag(Lambda^2) D (all times s), and
      -mu D(A)/4 - D(mu A)/4 -> P += -(diag(mu) D + D diag(mu))/4;
    * F_chi_l chi_l: linear, P += chi_k chi_j (D_|k-j| + D_(k+j) - 2 D_j - 2 D_k)/4;
    * F_chi_nl: with d = A_n - A_(n +- k) = N_+- A, f(d) = d |d|^2:
      P += 3 chi_nl 2 diag(|d|^2) N_+-,  Q += 3 chi_nl diag(d^2) N_+-.
    """
    c = eq.chain
    N, s, bnd = c.N, c.sign, c.boundary
    per = bnd == "periodic"
    A = np.asarray(A, dtype=complex).reshape(N)
    Ab = A.conj()
    a2 = (A * Ab).real
    Lam, mu, zeta = c.Lambda, c.mu, c.zeta_eps
    eps = c.eps
    W = max(2 * c.alpha, 1)  # band width: Delta_(k+j) and the derived dP reach 2 alpha
    # order 1 ------------------------------------------------------------------------------
    P1 = Band(N, per, W)
    Q1 = Band(N, per, W)
    P1.add_diag(6.0 * s * a2 + s * 6.0 * Lam**2 + 2j * zeta + mu - 2.0 * c.sigma)
    Q1.add_diag(3.0 * s * A**2)
    D = {}

    def Dk(k):
        if k not in D:
            D[k] = delta_band(N, k, bnd, W)
        return D[k]

    for k, chi in enumerate(c.chi_l, start=1):
        if chi != 0.0:
            P1.add_scaled(Dk(k), c=chi)
    P = Band(N, per, W)
    Q = Band(N, per, W)
    P.add_scaled(P1, c=eps)
    Q.add_scaled(Q1, c=eps)
    if eq.order == 1:
        return P, Q
    # order 2: on-site part ------------------------------------------------------------------
    Th = c.Theta
    l1, l3 = L1(Lam, Th), L3(Lam, Th)
    l4, l5 = L4(Lam, mu, zeta, Th, s), L5(Lam, mu, zeta, Th, s)
    P2 = Band(N, per, W)
    Q2 = Band(N, per, W)
    P2.add_diag(2.0 * l1 * A + l3 * Ab + l4 + 2.0 * l5 * a2 - 45.0 / 8.0 * a2**2)
    Q2.add_diag(l3 * A + l5 * A**2 - 15.0 / 4.0 * a2 * A**2)
    if eq.terms == "paper":
        _paper_coupling(P2, Q2, A, c, Dk)
    else:
        _derived_coupling(P2, Q2, A, c)
    P.add_scaled(P2, c=eps**2)
    Q.add_scaled(Q2, c=eps**2)
    return P, Q


def _paper_coupling(P2: Band, Q2: Band, A: np.ndarray, c: Chain, Dk) -> None:
    """Wirtinger derivatives of the printed F_chi_l, F_chi_l_chi_l, F_chi_nl (``terms="paper"``)."""
    N, s, bnd = c.N, c.sign, c.boundary
    W = P2.w
    Ab = A.conj()
    a2 = (A * Ab).real
    Lam, mu = c.Lambda, c.mu
    # F_chi_l
    for k, chi in enumerate(c.chi_l, start=1):
        if chi == 0.0:
            continue
        Dk_ = Dk(k)
        DA = Dk_.matvec(A)
        DAb = Dk_.matvec(Ab)
        P2.add_diag(chi * s * (1.5 * A * DAb - 1.5 * Ab * DA))
        Q2.add_diag(chi * s * (-1.5 * A * DA))
        Q2.add_scaled(Dk_, left=0.75 * A**2, c=chi * s)
        P2.add_scaled(Dk_, right=2.0 * a2, c=-0.75 * chi * s)
        Q2.add_scaled(Dk_, right=A**2, c=-0.75 * chi * s)
        P2.add_scaled(Dk_, left=-1.5 * a2 - 3.0 * Lam**2, c=chi * s)
        P2.add_scaled(Dk_, left=mu, c=-0.25 * chi)
        P2.add_scaled(Dk_, right=mu, c=-0.25 * chi)
    # F_chi_l_chi_l
    alpha = len(c.chi_l)
    for k in range(1, alpha + 1):
        for j in range(1, alpha + 1):
            cc = c.chi_l[k - 1] * c.chi_l[j - 1]
            if cc == 0.0:
                continue
            if k != j:
                P2.add_scaled(Dk(abs(k - j)), c=0.25 * cc)
            P2.add_scaled(Dk(k + j), c=0.25 * cc)
            P2.add_scaled(Dk(j), c=-0.5 * cc)
            P2.add_scaled(Dk(k), c=-0.5 * cc)
    # F_chi_nl
    for k, chn in enumerate(c.chi_nl, start=1):
        if chn == 0.0:
            continue
        for side in (+1, -1):
            Nb = difference_band(N, k, bnd, side, W)
            d = Nb.matvec(A)
            P2.add_scaled(Nb, left=6.0 * (d * d.conj()).real, c=chn)
            Q2.add_scaled(Nb, left=3.0 * d**2, c=chn)


@functools.lru_cache(maxsize=32)
def _bond_coupling_product(N: int, boundary: str, chi_l: tuple, w: int) -> Band:
    """sum_(k, side) chi_k N_(k, side) @ sum_(j, side') chi_j N_(j, side'): constant, cached."""
    L = Band(N, boundary == "periodic", w)
    for j, chi in enumerate(chi_l, start=1):
        if chi != 0.0:
            for side in (+1, -1):
                L.add_scaled(difference_band(N, j, boundary, side, w), c=chi)
    out = Band(N, boundary == "periodic", w)
    for k, chi in enumerate(chi_l, start=1):
        if chi != 0.0:
            for side in (+1, -1):
                out.add_scaled(difference_band(N, k, boundary, side, w).matmul(L), c=chi)
    out.D.setflags(write=False)
    return out


def _derived_coupling(P2: Band, Q2: Band, A: np.ndarray, c: Chain) -> None:
    """Wirtinger derivatives of the coupling terms of ``equations.derived.G2_derived``.

    Per bond (k, side), with N_+- the bond difference X_n - X_(n +- k), dB = N A,
    dLam = N Lambda and dP = N P(A), P the O(eps) field (``derived.P_field``):

    chi_l:  -(6 s Lambda^2 + mu - 2 i zeta) dB / 4 + 3 s Lambda^2 dLam / (Theta^2 - 1) - dP / 4
            + 12 s Lambda A dLam / (Theta^2 - 1) + 3 s A^2 conj(dB) / 4 - 3 s |A|^2 dB / 2;
    chi_nl: 3 dB^2 conj(dB) + 6 dB dLam^2 + dLam^3.

    The dP term is the product of two bands (N_+- times the Jacobian of P): reach 2 alpha.
    """
    N, s, bnd = c.N, c.sign, c.boundary
    W = P2.w
    Ab = A.conj()
    a2 = (A * Ab).real
    Lam, mu, zeta, Th = c.Lambda, c.mu, c.zeta_eps, c.Theta
    d = Th**2 - 1.0
    if any(chi != 0.0 for chi in c.chi_l):
        # -dP/4 with dP = N P(A): P's Jacobian is diag(pd) + L (L = sum chi N, constant) in A and
        # diag(3 s A^2) in conj A, so -N (diag(pd) + L) / 4 = -(N diag(pd) + N L) / 4.
        pd = 6.0 * s * Lam**2 + mu + 2j * zeta + 6.0 * s * a2
        P2.add_scaled(_bond_coupling_product(N, bnd, tuple(c.chi_l), W), c=-0.25)
        for k, chi in enumerate(c.chi_l, start=1):
            if chi == 0.0:
                continue
            for side in (+1, -1):
                Nb = difference_band(N, k, bnd, side, W)
                dB = Nb.matvec(A)
                dLam = Nb.matvec(Lam).real
                P2.add_scaled(Nb, left=-0.25 * (6.0 * s * Lam**2 + mu - 2j * zeta) - 1.5 * s * a2, c=chi)
                P2.add_scaled(Nb, right=pd, c=-0.25 * chi)
                Q2.add_scaled(Nb, right=3.0 * s * A**2, c=-0.25 * chi)
                P2.add_diag(chi * (12.0 * s * Lam * dLam / d + 1.5 * s * A * dB.conj() - 1.5 * s * Ab * dB))
                Q2.add_scaled(Nb, left=0.75 * s * A**2, c=chi)
                Q2.add_diag(chi * (-1.5 * s * A * dB))
    for k, chn in enumerate(c.chi_nl, start=1):
        if chn == 0.0:
            continue
        for side in (+1, -1):
            Nb = difference_band(N, k, bnd, side, W)
            dB = Nb.matvec(A)
            dLam = Nb.matvec(Lam).real
            P2.add_scaled(Nb, left=6.0 * (dB * dB.conj()).real + 6.0 * dLam**2, c=chn)
            Q2.add_scaled(Nb, left=3.0 * dB**2, c=chn)


# --- real Jacobians ----------------------------------------------------------------------------
def _blocks(P: Band, Q: Band, of: str) -> np.ndarray:
    """Real 2x2 blocks per diagonal, shape (2, 2, 2w + 1, N): block[i, j] couples the
    component i (0 = Re, 1 = Im) of row n with component j of column n + o."""
    S, Dm = P.D + Q.D, P.D - Q.D
    if of == "G":
        return np.array([[S.real, -Dm.imag], [S.imag, Dm.real]])
    # rhs = i G / 2
    return 0.5 * np.array([[-S.imag, -Dm.real], [S.real, -Dm.imag]])


def _pattern(P: Band):
    N, w = P.N, P.w
    rows = np.broadcast_to(np.arange(N), (2 * w + 1, N))
    cols = rows + np.arange(-w, w + 1)[:, None]
    keep = np.ones(cols.shape, bool) if P.periodic else (cols >= 0) & (cols < N)
    return rows[keep], np.mod(cols[keep], N), keep


def _triplets_real(P: Band, Q: Band, of: str, layout: str):
    N = P.N
    r0, c0, keep = _pattern(P)
    blk = _blocks(P, Q, of)[:, :, keep]           # (2, 2, nnz)
    i = np.arange(2)[:, None, None]
    j = np.arange(2)[None, :, None]
    if layout == "interleaved":
        R, C = 2 * r0 + i, 2 * c0 + j
    else:
        R, C = r0 + i * N, c0 + j * N
    R, C = np.broadcast_arrays(R, C)
    return R.ravel(), C.ravel(), blk.ravel()


def _check_of(of: str) -> None:
    if of not in ("G", "rhs"):
        raise ParameterError([("of", f"must be 'G' (the residual) or 'rhs' (dA/dt = i G / 2), got {of!r}")])


def jacobian(eq: Any, A: np.ndarray, *, of: str = "G", layout: str = "split", sparse: bool = False,
             model: str = "order2", terms: str | None = None):
    """Real Jacobian of the stationary residual or of the rotating-frame right-hand side.

    Parameters
    ----------
    eq : AmplitudeEquation or Chain
        A chain is wrapped with ``model`` and ``terms``.
    A : complex ndarray, shape (N,)
    of : {"G", "rhs"}
        "G": d[Re G; Im G]/d[Re A; Im A] (Eq. "soliton", the Newton residual);
        "rhs": the Jacobian of ``AmplitudeEquation.rhs`` (dA/dt = i G / 2), whose eigenvalues give
        the linear stability of a steady state.
    layout : {"split", "interleaved"}
        "split": the project's state layout [Re A_0..Re A_{N-1}, Im A_0..]; "interleaved":
        (Re A_0, Im A_0, Re A_1, ...), banded with half-bandwidth 2 b + 1.
    sparse : bool
        Return a ``scipy.sparse.csc_matrix`` instead of a dense array.

    Returns
    -------
    ndarray or csc_matrix, shape (2N, 2N)
    """
    _check_of(of)
    if layout not in ("split", "interleaved"):
        raise ParameterError([("layout", f"must be 'split' or 'interleaved', got {layout!r}")])
    eq = as_equation(eq, model, terms)
    P, Q = wirtinger(eq, A)
    n = 2 * eq.chain.N
    r, c, v = _triplets_real(P, Q, of, layout)
    M = scipy.sparse.coo_matrix((v, (r, c)), shape=(n, n)).tocsc()
    M.sum_duplicates()
    return M if sparse else M.toarray()


def _banded_ab(P: Band, Q: Band) -> tuple[np.ndarray, int]:
    """LAPACK band storage of the interleaved real Jacobian of G (non-periodic chains)."""
    N = P.N
    b = max(P.bandwidth, Q.bandwidth)
    u = 2 * b + 1
    ab = np.zeros((2 * u + 1, 2 * N))
    r, c, v = _triplets_real(P, Q, "G", "interleaved")
    keep = np.abs(r - c) <= u          # diagonals beyond the actual bandwidth hold zeros only
    ab[u + r[keep] - c[keep], c[keep]] = v[keep]  # each (row, col) appears once (non-periodic)
    return ab, u


def eigenvalues(eq: Any, A: np.ndarray, *, model: str = "order2", terms: str | None = None) -> np.ndarray:
    """Eigenvalues of the Jacobian of dA/dt = i G(A) / 2 at a steady state (dense, 2N values).

    The state is linearly stable when every real part is negative; a real eigenvalue crossing
    zero is a fold (or branch point), a complex pair crossing the imaginary axis a Hopf point.
    """
    return np.linalg.eigvals(jacobian(eq, A, of="rhs", model=model, terms=terms))


def residual(eq: AmplitudeEquation, A: np.ndarray) -> float:
    """max_n |G_n(A)| (= 2 max_n |dA_n/dt|), the residual of the stationary Eq. "soliton"."""
    g = eq.G(np.asarray(A, dtype=complex))
    return float(np.max(np.abs(g)))


# --- Newton ------------------------------------------------------------------------------------
class _Singular(Exception):
    pass


def _solve(eq: AmplitudeEquation, A: np.ndarray, g: np.ndarray, solver: str) -> np.ndarray:
    """Newton step dA solving J dA = -[Re g; Im g] (complex result, shape (N,))."""
    N = eq.chain.N
    rhs = np.empty(2 * N)
    rhs[0::2] = -g.real
    rhs[1::2] = -g.imag
    P, Q = wirtinger(eq, A)
    if solver == "auto":
        solver = "sparse" if eq.chain.boundary == "periodic" else "banded"
    try:
        with np.errstate(all="ignore"):
            if solver == "banded":
                ab, u = _banded_ab(P, Q)
                z = scipy.linalg.solve_banded((u, u), ab, rhs, check_finite=False)
            else:
                r, c, v = _triplets_real(P, Q, "G", "interleaved")
                M = scipy.sparse.coo_matrix((v, (r, c)), shape=(2 * N, 2 * N)).tocsc()
                if solver == "sparse":
                    z = scipy.sparse.linalg.splu(M).solve(rhs)
                else:
                    z = np.linalg.solve(M.toarray(), rhs)
    except (np.linalg.LinAlgError, RuntimeError, ValueError) as exc:
        raise _Singular(str(exc)) from None
    if not np.all(np.isfinite(z)):
        raise _Singular("non-finite Newton step (singular Jacobian)")
    return z[0::2] + 1j * z[1::2]


@dataclass(frozen=True, eq=False)
class NewtonResult:
    """The outcome of :func:`newton_steady`.

    Attributes
    ----------
    A : complex ndarray, shape (N,)
        The last iterate (the steady amplitude when converged).
    status : {"converged", "max_iter", "singular", "diverged"}
    message : str
    iterations : int
        Newton steps taken (Jacobian factorizations).
    residuals : ndarray, shape (iterations + 1,)
        max_n |G_n| before the first step and after each step.
    steps : ndarray, shape (iterations,)
        max_n |dA_n| of each (damped) step.
    damping : ndarray, shape (iterations,)
        Step fraction accepted by the backtracking line search (1 = full Newton step).
    nfev : int
        Evaluations of G (line search included).
    """

    A: np.ndarray
    status: str
    message: str
    iterations: int
    residuals: np.ndarray
    steps: np.ndarray
    damping: np.ndarray
    nfev: int
    model: str
    chain: Chain = field(repr=False)
    settings: dict = field(default_factory=dict, repr=False)

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def residual(self) -> float:
        return float(self.residuals[-1])

    @property
    def y(self) -> np.ndarray:
        """The state in the project's real layout [Re A; Im A], shape (2N,)."""
        return split_complex(self.A)


def _check_newton_options(tol, step_tol, max_iter, bound, solver) -> None:
    p = []
    for name, v in (("tol", tol), ("step_tol", step_tol), ("bound", bound)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
            p.append((name, f"must be a finite number > 0, got {v!r}"))
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        p.append(("max_iter", f"must be an integer >= 1, got {max_iter!r}"))
    if solver not in LINEAR_SOLVERS:
        p.append(("solver", f"must be one of {LINEAR_SOLVERS}, got {solver!r}" + close_match(str(solver), LINEAR_SOLVERS)))
    if p:
        raise ParameterError(p)


def newton_steady(chain: Any, model: str = "order2", *, A0: Any = "rest", tol: float = 1e-12,
                  step_tol: float = 1e-9, max_iter: int = 30, damped: bool = True,
                  solver: str = "auto", bound: float = 1e2, terms: str | None = None) -> NewtonResult:
    """Solve the stationary amplitude equation G(A) = 0 (Eq. "soliton", dA/dt = 0) by Newton.

    Parameters
    ----------
    chain : Chain or AmplitudeEquation
    model : {"order1", "order2"}
        Ignored when ``chain`` is already an equation.
    terms : {"derived", "paper"}, optional
        Coefficients of the order-2 equation (default: the equation's default, "derived").
    A0 : "rest", "zero", complex array (N,) or real array (2N,) [Re A; Im A]
        Initial guess ("rest" is A = -Lambda, the lattice at rest).
    tol : float
        Convergence needs max_n |G_n| <= tol ...
    step_tol : float
        ... and the last step max_n |dA_n| <= step_tol (1 + max_n |A_n|).
    max_iter : int
    damped : bool
        Backtracking on ||G||_2: halve the step until ||G|| decreases (Armijo, c = 1e-4), at most
        10 halvings; without it every step is a full Newton step.
    solver : {"auto", "banded", "sparse", "dense"}
        Linear solver of each step: "banded" (``solve_banded`` on the interleaved band, O(N b^2),
        not for periodic chains), "sparse" (SuperLU of the banded-plus-corner matrix), "dense";
        "auto" picks banded, or sparse when periodic.
    bound : float
        ``diverged`` when max |A| exceeds it or a residual is not finite.

    Returns
    -------
    NewtonResult
        ``status``: "converged", "max_iter", "singular" (the Jacobian could not be factorized)
        or "diverged" (non-finite / unbounded iterate, or the line search found no decrease).

    Examples
    --------
    >>> import duffing_lattice as dl
    >>> r = newton_steady(dl.preset("paper-hardening", N=11), "order2")
    >>> r.status, r.residual < 1e-12
    ('converged', True)
    """
    eq = as_equation(chain, model, terms)
    _check_newton_options(tol, step_tol, max_iter, bound, solver)
    if solver == "banded" and eq.chain.boundary == "periodic":
        raise ParameterError([("solver", "'banded' cannot hold the corners of a periodic chain; "
                               "use 'sparse' or 'auto'")])
    A = join_complex(eq.initial_state(A0)).astype(complex)
    g = eq.G(A)
    nfev = 1
    res = [float(np.max(np.abs(g)))]
    steps: list[float] = []
    lams: list[float] = []
    settings = dict(tol=tol, step_tol=step_tol, max_iter=max_iter, damped=damped, solver=solver, bound=bound)

    def done(status, msg):
        return NewtonResult(A=A, status=status, message=msg, iterations=len(steps), residuals=np.array(res),
                            steps=np.array(steps), damping=np.array(lams), nfev=nfev, model=eq.name,
                            chain=eq.chain, settings=settings)

    if not np.isfinite(res[0]):
        return done("diverged", "initial residual is not finite")
    if res[0] == 0.0:
        return done("converged", "the initial guess solves G(A) = 0 exactly")
    for _ in range(max_iter):
        try:
            dA = _solve(eq, A, g, solver)
        except _Singular as exc:
            return done("singular", f"singular Jacobian at iteration {len(steps) + 1}: {exc}")
        norm0 = float(np.linalg.norm(g))
        lam = 1.0
        while True:
            A_new = A + lam * dA
            g_new = eq.G(A_new)
            nfev += 1
            norm1 = float(np.linalg.norm(g_new))
            if not damped or (np.isfinite(norm1) and norm1 <= (1.0 - 1e-4 * lam) * norm0) or norm0 == 0.0:
                break
            if lam < 1.0 / 1024.0:
                A = A_new
                g = g_new
                steps.append(float(lam * np.max(np.abs(dA))))
                lams.append(lam)
                res.append(float(np.max(np.abs(g_new))))
                return done("diverged", "line search found no decrease of ||G|| along the Newton step")
            lam *= 0.5
        A, g = A_new, g_new
        steps.append(float(lam * np.max(np.abs(dA))))
        lams.append(lam)
        res.append(float(np.max(np.abs(g))))
        if not np.isfinite(res[-1]) or np.max(np.abs(A)) > bound:
            return done("diverged", f"iterate left max|A| <= {bound} or became non-finite")
        if res[-1] <= tol and steps[-1] <= step_tol * (1.0 + float(np.max(np.abs(A)))):
            return done("converged", f"max|G| = {res[-1]:.3g} <= {tol} after {len(steps)} steps")
    return done("max_iter", f"not converged in max_iter = {max_iter} steps (max|G| = {res[-1]:.3g}); "
                            "try a closer initial guess A0 or a larger max_iter")
