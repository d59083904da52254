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

from ..equations import jacobians
from ..equations.amplitude import AmplitudeEquation, make_equation
from ..equations.coupling import mix_weights, neighbour_difference
from ..equations.state import join_complex, split_complex
from ..defaults import AMPLITUDE_BOUND, FD_REL
from ..errors import ParameterError
from ..params import Chain, close_match
from ..status import Status
from .results import Result, read_only

__all__ = ["Band", "wirtinger", "jacobian", "eigenvalues", "residual", "NewtonResult", "newton_steady",
           "LINEAR_SOLVERS", "as_equation", "rhs_jacobian"]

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
    def add(self, off: int, rows: Any) -> None:
        self.D[off + self.w] += rows

    def add_diag(self, v: Any) -> None:
        self.D[self.w] += v

    def add_scaled(self, other: "Band", left: Any = None, right: Any = None, c: complex = 1.0) -> None:
        """self += c diag(left) other diag(right) (``None`` means the identity)."""
        r = other.D if c == 1.0 else c * other.D
        if left is not None:
            r = r * left
        if right is not None:
            right = np.asarray(right)
            r = r * (right[self._idx] if right.ndim else right)    # a number scales every entry
        self.D += r

    def matmul(self, other: "Band") -> "Band":
        """The product self @ other (offsets add up; must stay within the width)."""
        w = self.w
        out = Band(self.N, self.periodic, w)
        for i in np.flatnonzero(np.any(self.D != 0, axis=1)):
            o1 = i - w
            shifted = other.D[:, self._idx[i]] * self.D[i]      # other rows taken at n + o1
            lo, hi = max(0, int(-o1)), min(2 * w + 1, 2 * w + 1 - int(o1))  # keep o1 + o2 within [-w, w]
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

    def pattern(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, keep): the entries of the band inside the matrix (``keep`` masks ``D``)."""
        N, w = self.N, self.w
        rows = np.broadcast_to(np.arange(N), (2 * w + 1, N))
        cols = rows + np.arange(-w, w + 1)[:, None]
        keep = np.ones(cols.shape, bool) if self.periodic else (cols >= 0) & (cols < N)
        return rows[keep], np.mod(cols[keep], N), keep

    def triplets(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, values) of the pattern (duplicates possible when periodic)."""
        rows, cols, keep = self.pattern()
        return rows, cols, self.D[keep]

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
def as_equation(obj: Any, model: str = "order2", terms: str | None = None) -> Any:
    """An :class:`AmplitudeEquation` from itself or from a chain, a model name and ``terms``
    (None: the equation's default). Another stationary amplitude equation (an object with ``G``,
    ``initial_state`` and ``chain``, e.g. the resonance models of ``equations/resonances.py``)
    is returned as it is."""
    if isinstance(obj, AmplitudeEquation):
        return obj
    if isinstance(obj, Chain):
        if model not in ("order1", "order2"):
            raise ParameterError([("model", f"must be 'order1' or 'order2', got {model!r}"
                                   + close_match(str(model), ("order1", "order2")))])
        return make_equation(obj, model) if terms is None else make_equation(obj, model, terms)
    if all(hasattr(obj, a) for a in ("G", "initial_state", "chain")) and isinstance(obj.chain, Chain):
        return obj
    raise ParameterError([("chain", f"must be a Chain or an amplitude equation, got {type(obj).__name__}")])


# --- the Wirtinger derivatives of Eq. "soliton" ----------------------------------------------
def _vec(x: Any, N: int, full: bool = True) -> np.ndarray:
    """``x`` as a complex (N,) array: itself when it is one (a read-only use), else broadcast; a
    number stays a 0-d array with ``full=False`` (the band operations broadcast it: the same
    values, without a view per coefficient, 19 000 of them in a 200-point continuation)."""
    a = np.asarray(x, dtype=complex)
    if a.shape == (N,) or (not full and a.ndim == 0):
        return a
    return np.broadcast_to(a, (N,))


@functools.lru_cache(maxsize=256)
def _bond_band(N: int, k: int, boundary: str, side: int, w: int) -> Band:
    """:func:`difference_band` built once per shape and kept read-only (the assembly of each
    Jacobian used ~18 of them, rebuilt every time)."""
    out = difference_band(N, k, boundary, side, w)
    out.D.setflags(write=False)
    return out


@functools.lru_cache(maxsize=64)
def _coupling_band(N: int, boundary: str, chi_l: tuple[float, ...], w: int) -> Band:
    """L = sum_j chi_j sum_(side) N_(j, side): the coupling part of a field's dependence on A."""
    L = Band(N, boundary == "periodic", w)
    for j, chi in enumerate(chi_l, start=1):
        if chi != 0.0:
            for side in (+1, -1):
                L.add_scaled(difference_band(N, j, boundary, side, w), c=chi)
    L.D.setflags(write=False)
    return L


@functools.lru_cache(maxsize=256)
def _linked_band(N: int, boundary: str, chi_l: tuple[float, ...], k: int, side: int, w: int) -> Band:
    """N_(k, side) @ L (constant, cached): the bond difference of a coupled field's coupling part."""
    out = difference_band(N, k, boundary, side, w).matmul(_coupling_band(N, boundary, chi_l, w))
    out.D.setflags(write=False)
    return out


def _assemble(P: Band, Q: Band, A: np.ndarray, c: Chain, table: str, order: int) -> None:
    """Add the Wirtinger derivatives of one order of a term table to (P, Q).

    The partial derivatives come from ``equations/jacobians.py`` (generated from the same table
    as the right-hand side). Per part, with the bond difference N_(k, side) (``difference_band``)
    and ``d = N A``: an on-site term f(B, Bb) adds diag(f_B) to P and diag(f_Bb) to Q; a per-bond
    term adds chi (diag(f_B) + diag(f_dB) N) to P and chi (diag(f_Bb) + diag(f_dBb) N) to Q, and
    for each field X (value X(B, Bb) + link sum_j chi_j d_j): chi diag(f_dX) N (diag(X_B) + link L)
    to P and chi diag(f_dX) N diag(X_Bb) to Q.
    """
    N, bnd, W = c.N, c.boundary, P.w
    v: dict[str, Any] = {"B": A, "Bb": A.conj(), "Lam": c.Lambda, "mu": c.mu, "zeta": c.zeta_eps,
                         "Theta": c.Theta, "sigma": c.sigma, "sign": float(c.sign)}
    bonds: dict[tuple[int, int], tuple[Band, np.ndarray]] = {}
    diffs: dict[tuple[int, int, str], np.ndarray] = {}

    # N_(k, side) x is neighbour_difference(x): the band's product, whose other 2w - 1 diagonals
    # are zeros, gives the same values (to the sign of a zero) at a seventh of the cost
    def bond(k: int, side: int) -> tuple[Band, np.ndarray]:
        """N_(k, side) and N_(k, side) A, once per assembly (the fields' links and every part use them)."""
        if (k, side) not in bonds:
            bonds[(k, side)] = (_bond_band(N, k, bnd, side, W), neighbour_difference(A, k, bnd, side))
        return bonds[(k, side)]

    def diff(k: int, side: int, name: str, x: np.ndarray) -> np.ndarray:
        """N_(k, side) x of Lambda or of a field, once per assembly (the linear and nonlinear parts share it)."""
        if (k, side, name) not in diffs:
            diffs[(k, side, name)] = neighbour_difference(np.asarray(x, dtype=complex), k, bnd, side)
        return diffs[(k, side, name)]
    g = f"G{order}"
    local = getattr(jacobians, f"{table}_{g}_local")(v)
    P.add_diag(_vec(local.get("B", 0.0), N, full=False))
    Q.add_diag(_vec(local.get("Bb", 0.0), N, full=False))
    fields = jacobians.FIELDS[table] if order == 2 else ()
    values = {name: fn(v) for name, fn, _ in fields}
    links = {name: link for name, _, link in fields}
    for X, vals in values.items():
        x = _vec(vals["value"], N).copy()
        if links[X] != 0.0:
            for k, chi in enumerate(c.chi_l, start=1):
                if chi != 0.0:
                    for side in (+1, -1):
                        x = x + links[X] * chi * bond(k, side)[1]
        values[X] = {**vals, "value": x}
    parts = [("lin", c.chi_l)] + ([("nl", c.chi_nl)] if order == 2 else [])
    for part, chis in parts:
        fn = getattr(jacobians, f"{table}_{g}_{part}", None)
        if fn is None:
            continue
        for k, chi in enumerate(chis, start=1):
            if chi == 0.0:
                continue
            for side in (+1, -1):
                Nb, dB = bond(k, side)
                vb = {**v, "dB": dB, "dBb": dB.conj(), "dLam": diff(k, side, "Lam", c.Lambda).real}
                for X, vals in values.items():
                    vb["d" + X] = diff(k, side, X, vals["value"])
                d = fn(vb)
                P.add_diag(chi * _vec(d.get("B", 0.0), N, full=False))
                Q.add_diag(chi * _vec(d.get("Bb", 0.0), N, full=False))
                if "dB" in d:
                    P.add_scaled(Nb, left=_vec(d["dB"], N, full=False), c=chi)
                if "dBb" in d:
                    Q.add_scaled(Nb, left=_vec(d["dBb"], N, full=False), c=chi)
                for X, vals in values.items():
                    if "d" + X not in d:
                        continue
                    fX = _vec(d["d" + X], N, full=False)
                    P.add_scaled(Nb, left=fX, right=_vec(vals.get("B", 0.0), N, full=False), c=chi)
                    Q.add_scaled(Nb, left=fX, right=_vec(vals.get("Bb", 0.0), N, full=False), c=chi)
                    if links[X] != 0.0:
                        P.add_scaled(_linked_band(N, bnd, tuple(c.chi_l), k, side, W), left=fX, c=chi * links[X])
    if order == 2 and jacobians.MIX[table]:
        for m, w in enumerate(mix_weights(c.chi_l)):
            if w != 0.0:
                P.add_scaled(delta_band(N, m, bnd, W), c=w)


#: The term table of ``equations/jacobians.py`` for each value of ``terms``.
TABLES = {"paper": "printed", "derived": "derived"}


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
    Assembled by :func:`_assemble` from the partial derivatives generated from the term tables
    (the printed G1 for order 1; G2 after ``eq.terms``), so the Jacobian follows the equations
    it differentiates without a hand-written copy.
    """
    c = eq.chain
    N, per = c.N, c.boundary == "periodic"
    A = np.asarray(A, dtype=complex).reshape(N)
    W = max(2 * c.alpha, 1)  # band width: Delta_(k+j) and the derived dP reach 2 alpha
    P1, Q1 = Band(N, per, W), Band(N, per, W)
    _assemble(P1, Q1, A, c, "printed", 1)
    P, Q = Band(N, per, W), Band(N, per, W)
    P.add_scaled(P1, c=c.eps)
    Q.add_scaled(Q1, c=c.eps)
    if eq.order == 1:
        return P, Q
    P2, Q2 = Band(N, per, W), Band(N, per, W)
    _assemble(P2, Q2, A, c, TABLES[eq.terms], 2)
    P.add_scaled(P2, c=c.eps**2)
    Q.add_scaled(Q2, c=c.eps**2)
    return P, Q


# --- real Jacobians ----------------------------------------------------------------------------
def _blocks(P: Band, Q: Band) -> np.ndarray:
    """Real 2x2 blocks of the Jacobian of G per diagonal, shape (2, 2, 2w + 1, N): block[i, j]
    couples the component i (0 = Re, 1 = Im) of row n with component j of column n + o."""
    S, Dm = P.D + Q.D, P.D - Q.D
    return np.array([[S.real, -Dm.imag], [S.imag, Dm.real]])


def _triplets_real(P: Band, Q: Band, layout: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    N = P.N
    r0, c0, keep = P.pattern()
    blk = _blocks(P, Q)[:, :, keep]           # (2, 2, nnz)
    i = np.arange(2)[:, None, None]
    j = np.arange(2)[None, :, None]
    if layout == "interleaved":
        R, C = 2 * r0 + i, 2 * c0 + j
    else:
        R, C = r0 + i * N, c0 + j * N
    R, C = np.broadcast_arrays(R, C)
    return R.ravel(), C.ravel(), blk.ravel()


def rhs_jacobian(J: Any, layout: str = "split") -> Any:
    """The Jacobian of dA/dt = i G / 2 from the real Jacobian ``J`` of G (dense or sparse).

    With G = Gr + i Gi: d(Re rhs) = -dGi / 2 and d(Im rhs) = dGr / 2, row-block by row-block
    (``layout`` as in :func:`jacobian`). The one place this transform is written.
    """
    n = J.shape[0] // 2
    if layout == "interleaved":
        re, im = J[0::2], J[1::2]
    else:
        re, im = J[:n], J[n:]
    if scipy.sparse.issparse(J):
        if layout == "interleaved":
            perm = np.ravel(np.column_stack([np.arange(n), np.arange(n) + n]))
            out = scipy.sparse.vstack([-0.5 * im, 0.5 * re], format="csr")[perm]
            return out.tocsc()
        return scipy.sparse.vstack([-0.5 * im, 0.5 * re], format="csc")
    out = np.empty_like(J)
    if layout == "interleaved":
        out[0::2], out[1::2] = -0.5 * im, 0.5 * re
    else:
        out[:n], out[n:] = -0.5 * im, 0.5 * re
    return out


def _check_of(of: str) -> None:
    if of not in ("G", "rhs"):
        raise ParameterError([("of", f"must be 'G' (the residual) or 'rhs' (dA/dt = i G / 2), got {of!r}")])


def jacobian(eq: Any, A: np.ndarray, *, of: str = "G", layout: str = "split", sparse: bool = False,
             model: str = "order2", terms: str | None = None) -> Any:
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
    r, c, v = _triplets_real(P, Q, layout)
    M = scipy.sparse.coo_matrix((v, (r, c)), shape=(n, n)).tocsc()
    M.sum_duplicates()
    if of == "rhs":
        M = rhs_jacobian(M, layout)
    return M if sparse else M.toarray()


def _banded_ab(P: Band, Q: Band) -> tuple[np.ndarray, int]:
    """LAPACK band storage of the interleaved real Jacobian of G (non-periodic chains)."""
    N = P.N
    b = max(P.bandwidth, Q.bandwidth)
    u = 2 * b + 1
    ab = np.zeros((2 * u + 1, 2 * N))
    r, c, v = _triplets_real(P, Q, "interleaved")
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


def _fd_jacobian(eq: Any, A: np.ndarray) -> np.ndarray:
    """Central-difference real Jacobian of G, interleaved layout (equations without a term table)."""
    N = A.size
    x = np.empty(2 * N)
    x[0::2], x[1::2] = A.real, A.imag
    J = np.empty((2 * N, 2 * N))
    for i in range(2 * N):
        h = FD_REL * max(1.0, abs(x[i]))
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        gp, gm = eq.G(xp[0::2] + 1j * xp[1::2]), eq.G(xm[0::2] + 1j * xm[1::2])
        J[0::2, i] = (gp.real - gm.real) / (2 * h)
        J[1::2, i] = (gp.imag - gm.imag) / (2 * h)
    return J


def _solve(eq: Any, A: np.ndarray, g: np.ndarray, solver: str) -> np.ndarray:
    """Newton step dA solving J dA = -[Re g; Im g] (complex result, shape (N,))."""
    N = eq.chain.N
    rhs = np.empty(2 * N)
    rhs[0::2] = -g.real
    rhs[1::2] = -g.imag
    if not isinstance(eq, AmplitudeEquation):
        try:
            with np.errstate(all="ignore"):
                z = np.linalg.solve(_fd_jacobian(eq, A), rhs)
        except np.linalg.LinAlgError as exc:
            raise _Singular(str(exc)) from None
        if not np.all(np.isfinite(z)):
            raise _Singular("non-finite Newton step (singular Jacobian)")
        return z[0::2] + 1j * z[1::2]
    P, Q = wirtinger(eq, A)
    if solver == "auto":
        solver = "sparse" if eq.chain.boundary == "periodic" else "banded"
    try:
        with np.errstate(all="ignore"):
            if solver == "banded":
                ab, u = _banded_ab(P, Q)
                z = scipy.linalg.solve_banded((u, u), ab, rhs, check_finite=False)
            else:
                r, c, v = _triplets_real(P, Q, "interleaved")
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
class NewtonResult(Result):
    """The outcome of :func:`newton_steady` (base fields: :class:`~duffing_lattice.solvers.results.Result`).

    Attributes
    ----------
    A : complex ndarray, shape (N,)
        The last accepted iterate (the steady amplitude when converged).
    iterations : int
        Newton steps taken (Jacobian factorizations).
    residuals : ndarray, shape (iterations + 1,)
        max_n |G_n| before the first step and after each step.
    steps : ndarray, shape (iterations,)
        max_n |dA_n| of each (damped) step.
    damping : ndarray, shape (iterations,)
        Step fraction accepted by the backtracking line search (1 = full Newton step).
    model : str
    chain : Chain
    status : Status
        CONVERGED; NOT_CONVERGED (max_iter steps); FAILED (singular Jacobian, or the line search
        found no decrease: the message says which); DIVERGED (non-finite or unbounded iterate).
    nfev : int
        Evaluations of G (line search included).
    """

    A: np.ndarray
    iterations: int
    residuals: np.ndarray
    steps: np.ndarray
    damping: np.ndarray
    model: str
    chain: Chain = field(repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        # as every result's arrays (solvers/results.read_only): residuals[-1] = 1e9 changed the
        # residual of a converged result, and A[3] = 42 its state
        for name in ("A", "residuals", "steps", "damping"):
            object.__setattr__(self, name, read_only(getattr(self, name)))

    @property
    def converged(self) -> bool:
        return self.status is Status.CONVERGED

    @property
    def residual(self) -> float:
        return float(self.residuals[-1])

    @property
    def y(self) -> np.ndarray:
        """The state in the project's real layout [Re A; Im A], shape (2N,)."""
        return split_complex(self.A)


def _newton_option_problems(tol: Any, step_tol: Any, max_iter: Any, bound: Any, solver: Any) -> list[tuple[str, str]]:
    p = []
    for name, v in (("tol", tol), ("step_tol", step_tol), ("bound", bound)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0:
            p.append((name, f"must be a finite number > 0, got {v!r}"))
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        p.append(("max_iter", f"must be an integer >= 1, got {max_iter!r}"))
    if solver not in LINEAR_SOLVERS:
        p.append(("solver", f"must be one of {LINEAR_SOLVERS}, got {solver!r}" + close_match(str(solver), LINEAR_SOLVERS)))
    return p


#: Backtracking: at most this many halvings of the Newton step (Armijo constant ARMIJO).
MAX_HALVINGS = 10
ARMIJO = 1e-4


def newton_steady(chain: Any, model: str = "order2", *, A0: Any = "rest", tol: float = 1e-12,
                  step_tol: float = 1e-9, max_iter: int = 30, damped: bool = True,
                  solver: str = "auto", bound: float = AMPLITUDE_BOUND, terms: str | None = None,
                  throw: bool = False) -> NewtonResult:
    """Solve the stationary amplitude equation G(A) = 0 (Eq. "soliton", dA/dt = 0) by Newton.

    Parameters
    ----------
    chain : Chain, AmplitudeEquation or another amplitude equation
        An :class:`AmplitudeEquation` gets the analytic banded Jacobian; another equation with
        ``G`` (the resonance models of ``equations/resonances.py``) a dense central-difference one.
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
        Backtracking on ||G||_2: the step fraction lam = 1, 1/2, ..., 2^-MAX_HALVINGS (at most 10
        halvings) until ||G(A + lam dA)|| <= (1 - 1e-4 lam) ||G(A)|| (Armijo) or the trial point
        meets ``tol``; if none does, Newton stops (FAILED) at the last accepted iterate. Without
        damping every step is a full Newton step.
    solver : {"auto", "banded", "sparse", "dense"}
        Linear solver of each step: "banded" (``solve_banded`` on the interleaved band, O(N b^2),
        not for periodic chains), "sparse" (SuperLU of the banded-plus-corner matrix), "dense";
        "auto" picks banded, or sparse when periodic.
    bound : float
        DIVERGED when max |A| exceeds it or a residual is not finite.
    throw : bool
        Raise :class:`~duffing_lattice.errors.SolverError` (with the result's status) instead of
        returning a result that did not converge, as ``steady_state(..., throw=True)`` does.

    Returns
    -------
    NewtonResult
        ``status``: CONVERGED, NOT_CONVERGED (max_iter steps), FAILED (singular Jacobian: the
        message starts "singular Jacobian"; or no decrease along the step) or DIVERGED
        (non-finite / unbounded iterate).

    Examples
    --------
    >>> import duffing_lattice as dl
    >>> r = newton_steady(dl.preset("paper-hardening", N=11), "order2")
    >>> str(r.status), r.residual < 1e-12
    ('converged', True)
    """
    p = _newton_option_problems(tol, step_tol, max_iter, bound, solver)
    if not isinstance(throw, (bool, np.bool_)):
        p.append(("throw", f"must be True or False, got {throw!r}"))
    try:
        eq = as_equation(chain, model, terms)
    except ParameterError as exc:       # the chain's, model's or terms' problems, and the options'
        raise ParameterError(exc.problems + p) from None
    if p:
        raise ParameterError(p)
    if solver == "banded" and eq.chain.boundary == "periodic":
        raise ParameterError([("solver", "'banded' cannot hold the corners of a periodic chain; "
                               "use 'sparse' or 'auto'")])
    A = join_complex(eq.initial_state(A0)).astype(complex)
    g = eq.G(A)
    nfev = 1
    res = [float(np.max(np.abs(g)))]
    steps: list[float] = []
    lams: list[float] = []
    settings = dict(tol=tol, step_tol=step_tol, max_iter=max_iter, damped=damped, solver=solver, bound=bound,
                    terms=getattr(eq, "terms", None))

    def done(status: Status, msg: str) -> NewtonResult:
        result = NewtonResult(A, len(steps), np.array(res), np.array(steps), np.array(lams), eq.name, eq.chain,
                              status=status, message=msg, nfev=nfev, settings=settings)
        if throw:
            result.raise_for_status()
        return result

    if not np.isfinite(res[0]):
        return done(Status.DIVERGED, "initial residual is not finite")
    if res[0] == 0.0:
        return done(Status.CONVERGED, "the initial guess solves G(A) = 0 exactly")
    for _ in range(max_iter):
        try:
            dA = _solve(eq, A, g, solver)
        except _Singular as exc:
            return done(Status.FAILED, f"singular Jacobian at iteration {len(steps) + 1}: {exc}")
        norm0 = float(np.linalg.norm(g))
        lam = 1.0
        for halvings in range(MAX_HALVINGS + 1):
            A_new = A + lam * dA
            g_new = eq.G(A_new)
            nfev += 1
            norm1 = float(np.linalg.norm(g_new))
            if (not damped or (np.isfinite(norm1) and norm1 <= (1.0 - ARMIJO * lam) * norm0)
                    or float(np.max(np.abs(g_new))) <= tol):
                break
            if halvings == MAX_HALVINGS:
                return done(Status.FAILED, f"line search found no decrease of ||G|| along the Newton step "
                                           f"in {MAX_HALVINGS} halvings (iteration {len(steps) + 1})")
            lam *= 0.5
        A, g = A_new, g_new
        steps.append(float(lam * np.max(np.abs(dA))))
        lams.append(lam)
        res.append(float(np.max(np.abs(g))))
        if not np.isfinite(res[-1]) or np.max(np.abs(A)) > bound:
            return done(Status.DIVERGED, f"iterate left max|A| <= {bound} or became non-finite")
        if res[-1] <= tol and steps[-1] <= step_tol * (1.0 + float(np.max(np.abs(A)))):
            return done(Status.CONVERGED, f"max|G| = {res[-1]:.3g} <= {tol} after {len(steps)} steps")
    return done(Status.NOT_CONVERGED, f"not converged in max_iter = {max_iter} steps (max|G| = {res[-1]:.3g}); "
                                      "try a closer initial guess A0 or a larger max_iter")
