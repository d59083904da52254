"""Branch points, branch switching and two-parameter curves of folds and Hopf points.

All of it works on the stationary amplitude equation, Eq. "soliton" with dA/dt = 0,

    F(y, p) = [Re G; Im G](A, p) = 0,   y = [Re A; Im A] in R^{2N},

with the analytic Jacobian J = F_y of :func:`duffing_lattice.solvers.newton.jacobian` (the one
source of the equations). Derivatives it does not provide are central finite differences,
documented where used:

* F_p (a parameter derivative): two evaluations of G on rebuilt chains (as ``continuation``);
* the derivative of J v with respect to y, the matrix dy -> F_yy[v, dy]: since F_yy is a
  symmetric bilinear form, it is (J(y + h v) - J(y - h v)) / (2 h), two analytic Jacobians
  (exact up to O(h^2) F_yyyy, F being a polynomial of degree 5 in y);
* J_p v: (J(y, p + h) - J(y, p - h)) v / (2 h).

Mirror symmetry
---------------
A chain whose mu, K and zeta_eps are symmetric about a site c (fixed or free ends with
N = 2 c + 1, or any c on a ring) is equivariant under the mirror n -> 2 c - n, R: F(R y) = R F(y).
On a symmetric state J commutes with R, so its null vectors are symmetric (R v = v) or
antisymmetric (R v = -v). A real eigenvalue crossing zero with an antisymmetric null vector while
the parameter does not turn is a symmetry-breaking pitchfork: psi . F_p = 0 (psi the left null
vector, antisymmetric; F_p symmetric) and psi . F_yy[phi, phi] = 0, so the bifurcation equation
has no quadratic term in the amplitude of phi. Such points are the regular solutions of the
Werner-Spence system (y symmetric, v antisymmetric)

    P_s F(y, p) = 0,   P_a J(y, p) v = 0,   c . v = 1,

which :func:`analyse_branch_point` solves to locate the point to machine precision.

Branch switching (Keller; BifurcationKit's ``BranchPoint`` normal form)
-------------------------------------------------------------------------
At a simple branch point x* = (y*, p*) the augmented Jacobian [J | F_p] has a two-dimensional
null space, spanned by the tangent tau of the known branch and (phi, 0), and one left null vector
psi. Every branch through x* has its tangent d = alpha q1 + beta q2 (q1, q2 an orthonormal basis)
on a root of the algebraic bifurcation equation

    c11 alpha^2 + 2 c12 alpha beta + c22 beta^2 = 0,   c_ij = psi . D^2F(x*)[q_i, q_j].

The root that is not the known branch is the new direction; the new branch is then followed by
pseudo-arclength continuation (:func:`.palc.palc`) from x* + s d.

Two-parameter curves (the standard extended systems)
----------------------------------------------------
Fold (saddle-node) points, unknowns (y, v, p1, p2), 4N + 1 equations:

    F(y, p) = 0,   J(y, p) v = 0,   c . v - 1 = 0;

Hopf points of the rotating-frame flow dA/dt = i G / 2 (Jacobian J_r), unknowns
(y, a, b, omega, p1, p2), 6N + 2 equations (J_r (a + i b) = i omega (a + i b)):

    F = 0,   J_r a + omega b = 0,   J_r b - omega a = 0,   c . a - 1 = 0,   c . b = 0.

Both are regular at a generic fold / Hopf point and are continued by :func:`.palc.palc`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from ..equations.amplitude import AmplitudeEquation
from ..equations.state import join_complex, split_complex
from ..errors import ParameterError
from ..params import Chain
from ..status import Status
from .continuation import PARAMETERS, SpecialPoint, continuation, parameter_setter
from .newton import as_equation, jacobian, newton_steady
from .palc import CorrectorFailed, PalcPath, correct, palc

__all__ = ["SteadySystem", "mirror_map", "symmetry_bases", "parity", "BranchPointAnalysis",
           "analyse_branch_point", "SwitchedBranch", "switch_branch", "TwoParameterCurve",
           "fold_curve", "hopf_curve", "continue_steady", "two_parameter_curves"]

Params = Sequence[float] | np.ndarray
FD_Y = 1e-6      # relative step of the J v derivative (J(y +- h v))
FD_P = 1e-6      # relative step of the parameter derivatives


# --- the steady-state problem in several parameters -----------------------------------------
class SteadySystem:
    """F(y, p) of Eq. "soliton" (split real layout) with the parameters ``params`` free.

    Parameters
    ----------
    chain : Chain
        The fixed values of every other parameter.
    params : sequence of str
        Names from :data:`~duffing_lattice.solvers.continuation.PARAMETERS`, each set by
        :func:`~duffing_lattice.solvers.continuation.parameter_setter` on ``chain`` (``mu`` is
        the disorder at the disordered site, ``K`` / ``chi_l`` scale the profile / the orders).
    model : {"order1", "order2"}
    terms : {"derived", "paper"}, optional
    """

    def __init__(self, chain: Chain, params: Sequence[str], model: str = "order2", terms: str | None = None):
        params = tuple(params)
        if len(set(params)) != len(params) or not params:
            raise ParameterError([("params", f"must be distinct continuation parameters, got {params!r}")])
        self.chain = chain
        self.params = params
        self.model = model
        self.terms = terms
        self.N = chain.N
        self._setters = [parameter_setter(chain, name)[0] for name in params]
        self.p0 = np.array([parameter_setter(chain, name)[1] for name in params])
        self._cache: dict[tuple[float, ...], AmplitudeEquation] = {}

    def chain_at(self, p: Params) -> Chain:
        """The chain with the free parameters set to ``p`` (each field taken from its own setter)."""
        fields: dict[str, Any] = {}
        for name, setter, value in zip(self.params, self._setters, p, strict=True):
            if name not in PARAMETERS:  # pragma: no cover - parameter_setter validated it
                raise ParameterError([("params", f"unknown parameter {name!r}")])
            fields[name] = getattr(setter(float(value)), name)
        return self.chain.replace(**fields)

    def eq(self, p: Params) -> AmplitudeEquation:
        key = tuple(float(v) for v in p)
        e = self._cache.get(key)
        if e is None:
            e = as_equation(self.chain_at(key), self.model, self.terms)
            if len(self._cache) > 16:
                self._cache.clear()
            self._cache[key] = e
        return e

    def F(self, y: np.ndarray, p: Params) -> np.ndarray:
        return split_complex(self.eq(p).G(join_complex(y)))

    def J(self, y: np.ndarray, p: Params, of: str = "G") -> np.ndarray:
        """Dense analytic Jacobian d[Re G; Im G]/dy (``of="G"``) or of the rhs i G / 2 (``"rhs"``)."""
        return np.asarray(jacobian(self.eq(p), join_complex(y), of=of))

    def _hp(self, p: Params, k: int) -> tuple[np.ndarray, np.ndarray, float]:
        h = FD_P * max(1.0, abs(float(p[k])))
        up = np.array(p, dtype=float)
        dn = np.array(p, dtype=float)
        up[k] += h
        dn[k] -= h
        return up, dn, h

    def Fp(self, y: np.ndarray, p: Params, k: int = 0) -> np.ndarray:
        """dF/dp_k by a central difference."""
        up, dn, h = self._hp(p, k)
        return (self.F(y, up) - self.F(y, dn)) / (2.0 * h)

    def Jy_v(self, y: np.ndarray, p: Params, v: np.ndarray, of: str = "G") -> np.ndarray:
        """The matrix dy -> d(J v)/dy dy = F_yy[v, dy], as (J(y + h v) - J(y - h v)) / (2 h)."""
        nv = float(np.max(np.abs(v)))
        if nv == 0.0:
            return np.zeros((y.size, y.size))
        h = FD_Y * max(1.0, float(np.max(np.abs(y)))) / nv
        return (self.J(y + h * v, p, of) - self.J(y - h * v, p, of)) / (2.0 * h)

    def Jp_v(self, y: np.ndarray, p: Params, v: np.ndarray, k: int = 0, of: str = "G") -> np.ndarray:
        """d(J v)/dp_k by a central difference."""
        up, dn, h = self._hp(p, k)
        return (self.J(y, up, of) @ v - self.J(y, dn, of) @ v) / (2.0 * h)

    def Fx(self, y: np.ndarray, p: Params) -> np.ndarray:
        """[J | F_p1 | F_p2 ...], shape (2N, 2N + len(params))."""
        return np.column_stack([self.J(y, p)] + [self.Fp(y, p, k) for k in range(len(self.params))])


# --- mirror symmetry -----------------------------------------------------------------------
def mirror_map(chain: Chain, site: int | None = None) -> np.ndarray | None:
    """The site map of the mirror symmetry of the chain, or None if it has none.

    Fixed or free ends: the reflection about the chain's centre, n -> N - 1 - n (about the site
    (N - 1) / 2, or about the middle bond when N is even). A ring: n -> 2 c - n (mod N) about
    ``site`` (default: the disordered site). The chain is symmetric when mu, K and zeta_eps are.
    """
    N = chain.N
    n = np.arange(N)
    if chain.boundary == "periodic":
        c = int(chain.disordered_site if site is None else site)
        m = np.mod(2 * c - n, N)
    else:
        if site is not None and 2 * int(site) != N - 1:
            return None
        m = N - 1 - n
    for arr in (chain.mu, chain.K, chain.zeta_eps):
        if not np.array_equal(arr, arr[m]):
            return None
    return m


def _mirror_matrix(m: np.ndarray) -> np.ndarray:
    N = m.size
    P = np.zeros((N, N))
    P[m, np.arange(N)] = 1.0
    R = np.zeros((2 * N, 2 * N))
    R[:N, :N] = P
    R[N:, N:] = P
    return R


def symmetry_bases(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal bases (S, Aa) of the symmetric (R y = y) and antisymmetric (R y = -y)
    subspaces of the split layout, shapes (2N, n_s) and (2N, n_a), n_s + n_a = 2N."""
    R = _mirror_matrix(m)
    n = R.shape[0]
    w, V = np.linalg.eigh(0.5 * (R + R.T))
    S = V[:, w > 0.0]
    Aa = V[:, w < 0.0]
    if S.shape[1] + Aa.shape[1] != n:  # pragma: no cover - R is an involution
        raise ValueError("the mirror map is not an involution")
    return S, Aa


def parity(v: np.ndarray, m: np.ndarray) -> float:
    """(v . R v) / (v . v): +1 symmetric, -1 antisymmetric about the mirror site."""
    N = m.size
    Rv = np.concatenate([v[:N][m], v[N:][m]])
    return float(np.dot(v, Rv) / np.dot(v, v))


def _classify(par: float, tol: float = 1e-6) -> str:
    if par > 1.0 - tol:
        return "symmetric"
    if par < -1.0 + tol:
        return "antisymmetric"
    return "mixed"


# --- branch points ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class BranchPointAnalysis:
    """What a steady state with a (near) singular Jacobian is.

    Attributes
    ----------
    kind : {"pitchfork", "transcritical", "fold"}
        "fold": psi . F_p is not small (the parameter turns); otherwise a branch point, a
        pitchfork when the quadratic coefficient c22 = psi . F_yy[phi, phi] vanishes.
    param : float
        The parameter at the point (refined by the Werner-Spence system on a symmetric chain).
    A : complex ndarray (N,)
    phi, psi : ndarray (2N,)
        Unit right and left null vectors of J (split layout).
    singular_values : ndarray (3,)
        The three smallest singular values of J (one ~ 0 at a simple point).
    parity_phi, parity_psi : float or None
        (v . R v) / |v|^2 (None without mirror symmetry); symmetry : their class.
    fold_test : float
        The p-component of the unit tangent of the branch through the point (nonzero: the
        parameter does not turn there).
    psi_Fp : float
        psi . F_p / |F_p| (~0 at a branch point, nonzero at a fold).
    eigenvalue : float
        The real eigenvalue of the rhs Jacobian nearest zero.
    eigenvalue_slope : float or None
        d(eigenvalue)/dp of the antisymmetric critical eigenvalue along the symmetric branch (a
        simple, transversal crossing when nonzero); None without symmetry.
    abe : ndarray (3,)
        (c11, c12, c22) of the algebraic bifurcation equation in the basis (tau, (phi, 0)).
    residual : float
    """

    kind: str
    param: float
    A: np.ndarray
    phi: np.ndarray
    psi: np.ndarray
    singular_values: np.ndarray
    parity_phi: float | None
    parity_psi: float | None
    symmetry: str
    fold_test: float
    psi_Fp: float
    eigenvalue: float
    eigenvalue_slope: float | None
    abe: np.ndarray
    residual: float
    tau: np.ndarray = field(repr=False)
    settings: dict[str, Any] = field(default_factory=dict, repr=False)


def _null_vectors(J: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    U, s, Vt = np.linalg.svd(J)
    return Vt[-1], U[:, -1], s[::-1][:3]


def _werner_spence(sys: SteadySystem, y: np.ndarray, p: float, S: np.ndarray, Aa: np.ndarray,
                   tol: float = 1e-12, max_iter: int = 30) -> tuple[np.ndarray, float, np.ndarray, int]:
    """Newton on the symmetry-breaking bifurcation system (y symmetric, v antisymmetric)."""
    z = S.T @ y
    J = sys.J(y, [p])
    # start v: the antisymmetric singular vector of the restricted Jacobian
    _, _, Vt = np.linalg.svd(Aa.T @ J @ Aa)
    w = Vt[-1]
    c = w.copy()
    ns, na = S.shape[1], Aa.shape[1]
    it = 0
    while it < max_iter:
        it += 1
        yy = S @ z
        v = Aa @ w
        Fv = sys.F(yy, [p])
        J = sys.J(yy, [p])
        r = np.concatenate([S.T @ Fv, Aa.T @ (J @ v), [c @ w - 1.0]])
        M = np.zeros((ns + na + 1, ns + na + 1))
        M[:ns, :ns] = S.T @ J @ S
        M[:ns, -1] = S.T @ sys.Fp(yy, [p])
        M[ns:ns + na, :ns] = Aa.T @ sys.Jy_v(yy, [p], v) @ S
        M[ns:ns + na, ns:ns + na] = Aa.T @ J @ Aa
        M[ns:ns + na, -1] = Aa.T @ sys.Jp_v(yy, [p], v)
        M[-1, ns:ns + na] = c
        d = np.linalg.solve(M, -r)
        z = z + d[:ns]
        w = w + d[ns:ns + na]
        p = p + float(d[-1])
        if float(np.max(np.abs(d))) < 1e-13 * (1.0 + float(np.max(np.abs(z)))) and float(np.max(np.abs(r))) < tol:
            break
    yy = S @ z
    return yy, p, Aa @ w / np.linalg.norm(w), it


def _d2(sys: SteadySystem, x: np.ndarray, u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """D^2F(x)[u, w] for x = (y, p), by a central difference of [J | F_p] along w."""
    n = x.size - 1
    h = FD_Y * max(1.0, float(np.max(np.abs(x)))) / max(float(np.max(np.abs(w))), 1e-300)
    up, dn = x + h * w, x - h * w
    return (sys.Fx(up[:n], up[n:]) @ u - sys.Fx(dn[:n], dn[n:]) @ u) / (2.0 * h)


def _abe(sys: SteadySystem, x: np.ndarray, q1: np.ndarray, q2: np.ndarray, psi: np.ndarray) -> np.ndarray:
    c11 = float(psi @ _d2(sys, x, q1, q1))
    c12 = 0.5 * float(psi @ (_d2(sys, x, q1, q2) + _d2(sys, x, q2, q1)))
    c22 = float(psi @ _d2(sys, x, q2, q2))
    return np.array([c11, c12, c22])


def analyse_branch_point(chain: Chain, point: SpecialPoint | tuple[float, np.ndarray], *, param: str = "Theta",
                         model: str = "order2", terms: str | None = None, site: int | None = None) -> BranchPointAnalysis:
    """Null vectors, symmetry and type of a singular steady state (a bp or a fold of ``continuation``).

    Parameters
    ----------
    chain : Chain
    point : SpecialPoint or (p, A)
        A located special point of :func:`~duffing_lattice.solvers.continuation.continuation`
        (its ``param`` and ``A``), or a parameter value and a complex state near the point.
    param : str
        The continuation parameter of the branch.
    site : int, optional
        Mirror site (default: the disordered site).

    Returns
    -------
    BranchPointAnalysis

    Notes
    -----
    On a mirror-symmetric chain a point with an antisymmetric null vector is refined by the
    Werner-Spence system (regular there), so ``param`` is the pitchfork to ~1e-14; otherwise the
    state is polished by Newton at the given parameter (J is nearly singular, so the state is as
    accurate as the located point).
    """
    if isinstance(point, SpecialPoint):
        p, A = float(point.param), np.asarray(point.A, dtype=complex)
    else:
        p, A = float(point[0]), np.asarray(point[1], dtype=complex)
    sys = SteadySystem(chain, (param,), model, terms)
    y = split_complex(A)
    m = mirror_map(chain, site)
    J = sys.J(y, [p])
    phi, psi, sv = _null_vectors(J)
    settings: dict[str, Any] = {"param": param, "model": model, "terms": terms}
    S = Aa = None
    if m is not None:
        S, Aa = symmetry_bases(m)
        sym_y = float(np.linalg.norm(Aa.T @ y) / np.linalg.norm(y))
        settings["state_asymmetry"] = sym_y
        if _classify(parity(phi, m)) == "antisymmetric" and sym_y < 1e-6:
            y, p, _, it = _werner_spence(sys, S @ (S.T @ y), p, S, Aa)
            settings["werner_spence_iterations"] = it
            J = sys.J(y, [p])
            phi, psi, sv = _null_vectors(J)
    Fp = sys.Fp(y, [p])
    x = np.concatenate([y, [p]])
    # tangent of the branch through the point: the symmetric one on a symmetric chain
    if m is not None and S is not None and _classify(parity(phi, m)) == "antisymmetric":
        zs = np.linalg.solve(S.T @ J @ S, -(S.T @ Fp))
        tau = np.concatenate([S @ zs, [1.0]])
    else:
        _, _, Vt = np.linalg.svd(np.column_stack([J, Fp]))
        # the null direction of [J | F_p] least aligned with (phi, 0)
        cand = Vt[-2:]
        q = np.concatenate([phi, [0.0]])
        tau = cand[int(np.argmin(np.abs(cand @ q)))]
        tau = tau - (tau @ q) * q
    tau = tau / np.linalg.norm(tau)
    q2 = np.concatenate([phi, [0.0]])
    q2 = q2 - (q2 @ tau) * tau
    q2 = q2 / np.linalg.norm(q2)
    abe = _abe(sys, x, tau, q2, psi)
    psi_Fp = float(psi @ Fp / np.linalg.norm(Fp))
    lam = np.linalg.eigvals(sys.J(y, [p], of="rhs"))
    real = lam[np.abs(lam.imag) < 1e-9 * max(1.0, float(np.max(np.abs(lam))))]
    eig0 = float(real[np.argmin(np.abs(real))].real) if real.size else float(lam[np.argmin(np.abs(lam))].real)
    slope = None
    if m is not None and S is not None and Aa is not None and _classify(parity(phi, m)) == "antisymmetric":
        slope = _antisymmetric_eigenvalue_slope(sys, y, p, S, Aa, tau)
    par_phi = parity(phi, m) if m is not None else None
    par_psi = parity(psi, m) if m is not None else None
    sym = "none" if par_phi is None else _classify(par_phi)
    scale = max(1.0, float(np.max(np.abs(abe))))
    if abs(psi_Fp) > 1e-6:
        kind = "fold"
    elif abs(abe[2]) < 1e-6 * scale:
        kind = "pitchfork"
    else:
        kind = "transcritical"
    res = float(np.max(np.abs(sys.F(y, [p]))))
    return BranchPointAnalysis(kind=kind, param=float(p), A=join_complex(y), phi=phi, psi=psi, singular_values=sv,
                               parity_phi=par_phi, parity_psi=par_psi, symmetry=sym, fold_test=float(tau[-1]),
                               psi_Fp=psi_Fp, eigenvalue=eig0, eigenvalue_slope=slope, abe=abe, residual=res,
                               tau=tau, settings=settings)


def _antisymmetric_eigenvalue_slope(sys: SteadySystem, y: np.ndarray, p: float, S: np.ndarray,
                                    Aa: np.ndarray, tau: np.ndarray, dp: float = 1e-7) -> float:
    """d lambda / dp of the antisymmetric rhs eigenvalue nearest zero, along the symmetric branch
    (points at p +- dp corrected by Newton in the symmetric subspace, regular at the pitchfork)."""
    vals = []
    for sgn in (-1.0, 1.0):
        pp = p + sgn * dp
        yy = y + sgn * dp * tau[:-1] / tau[-1]
        for _ in range(20):
            Fv = sys.F(yy, [pp])
            if float(np.max(np.abs(Fv))) < 1e-13:
                break
            J = sys.J(yy, [pp])
            yy = yy + S @ np.linalg.solve(S.T @ J @ S, -(S.T @ Fv))
        Jr = sys.J(yy, [pp], of="rhs")
        lam = np.linalg.eigvals(Aa.T @ Jr @ Aa)
        vals.append(float(lam[np.argmin(np.abs(lam))].real))
    return (vals[1] - vals[0]) / (2.0 * dp)


# --- branch switching -------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SwitchedBranch:
    """A branch followed from a branch point along its bifurcating direction.

    Attributes
    ----------
    p : ndarray (M,)  parameter; states : complex ndarray (M, N); n_unstable : ndarray (M,) of int
    direction : ndarray (2N + 1,)  the bifurcating tangent (y, p) at the point.
    abe_roots : ndarray (2, 2)  (alpha, beta) of both roots of the bifurcation equation.
    path : PalcPath
    analysis : BranchPointAnalysis
    """

    p: np.ndarray
    states: np.ndarray
    n_unstable: np.ndarray
    direction: np.ndarray
    abe_roots: np.ndarray
    path: PalcPath
    analysis: BranchPointAnalysis
    status: Status
    message: str


def _abe_roots(c: np.ndarray) -> np.ndarray:
    """The two unit (alpha, beta) with d' C d = 0, C = [[c11, c12], [c12, c22]]: with C = V diag(l1, l2) V',
    l1 < 0 < l2 (a simple branch point has det C < 0), d = V (sqrt(l2), +-sqrt(-l1))."""
    C = np.array([[c[0], c[1]], [c[1], c[2]]])
    lam, V = np.linalg.eigh(C)
    if not (lam[0] < 0.0 < lam[1]):
        raise ParameterError([("point", f"the bifurcation equation has no real roots (eigenvalues {lam}): "
                               "not a simple branch point")])
    out = []
    for sgn in (1.0, -1.0):
        d = V @ np.array([np.sqrt(lam[1]), sgn * np.sqrt(-lam[0])])
        out.append(d / np.linalg.norm(d))
    return np.array(out)


def switch_branch(chain: Chain, point: SpecialPoint | tuple[float, np.ndarray] | BranchPointAnalysis, *,
                  param: str = "Theta", bounds: tuple[float, float], model: str = "order2",
                  terms: str | None = None, side: float = 1.0, ds: float = 1e-3, ds_max: float = 2e-2,
                  max_points: int = 400, amplitude: float = 1e-3, tol: float = 1e-11,
                  stop_at_symmetric: bool = True) -> SwitchedBranch:
    """Follow the branch that bifurcates at a simple branch point (Keller's algebraic
    bifurcation equation for the direction, then pseudo-arclength continuation).

    Parameters
    ----------
    point : SpecialPoint, (p, A) or BranchPointAnalysis
    bounds : (lo, hi)
        The branch ends where the parameter leaves [lo, hi].
    side : +1 or -1
        Which half of the new branch (the sign of its direction; for a pitchfork the two halves
        are mirror images).
    amplitude : float
        Arclength of the first step off the branch point along the new direction.
    stop_at_symmetric : bool
        On a mirror-symmetric chain, stop after the point where the branch crosses the symmetric
        subspace again (it reached another branch point; beyond it the mirror image follows).
    """
    an = point if isinstance(point, BranchPointAnalysis) else analyse_branch_point(
        chain, point, param=param, model=model, terms=terms)
    sys = SteadySystem(chain, (param,), model, terms)
    y = split_complex(an.A)
    x = np.concatenate([y, [an.param]])
    q1 = an.tau
    q2 = np.concatenate([an.phi, [0.0]])
    q2 = q2 - (q2 @ q1) * q1
    q2 = q2 / np.linalg.norm(q2)
    roots = _abe_roots(an.abe)
    # the root farthest from the known branch (alpha = 1, beta = 0)
    k = int(np.argmin(np.abs(roots[:, 0])))
    a, b = roots[k]
    d = a * q1 + b * q2
    d = side * d / np.linalg.norm(d)

    def H(xx: np.ndarray) -> np.ndarray:
        return sys.F(xx[:-1], xx[-1:])

    def Hx(xx: np.ndarray) -> np.ndarray:
        return sys.Fx(xx[:-1], xx[-1:])

    try:
        x1, _, _ = correct(H, Hx, x, d, amplitude, tol=tol, step_tol=1e-9, max_iter=20)
    except CorrectorFailed as exc:
        path = PalcPath(x=np.zeros((0, x.size)), t=np.zeros((0, x.size)), iterations=np.zeros(0, int),
                        residual=np.zeros(0), status=Status.FAILED, message=str(exc), wall_s=0.0)
        return SwitchedBranch(p=np.zeros(0), states=np.zeros((0, chain.N), complex), n_unstable=np.zeros(0, int),
                              direction=d, abe_roots=roots, path=path, analysis=an, status=Status.FAILED,
                              message=f"first step off the branch point failed: {exc}")
    t1 = x1 - x
    m = mirror_map(chain)
    stop = None
    if m is not None and stop_at_symmetric:
        _, Aa = symmetry_bases(m)
        last = [Aa.T @ x1[:-1]]

        def stop(xx: np.ndarray) -> bool:
            # the antisymmetric part turned over: the branch crossed the symmetric subspace
            # (another branch point) and goes on as the mirror image of itself
            ya = Aa.T @ xx[:-1]
            crossed = float(ya @ last[0]) < 0.0
            last[0] = ya
            return crossed
    path = palc(H, Hx, x1, t1, ds=ds, ds_max=ds_max, max_points=max_points, tol=tol, step_tol=1e-9,
                max_iter=10, bounds=(x.size - 1, bounds[0], bounds[1]), stop=stop)
    xs = np.vstack([x[None, :], path.x])
    states = np.array([join_complex(r[:-1]) for r in xs])
    nu = np.array([int(np.sum(np.linalg.eigvals(sys.J(r[:-1], r[-1:], of="rhs")).real > 0)) for r in xs])
    return SwitchedBranch(p=xs[:, -1].copy(), states=states, n_unstable=nu, direction=d, abe_roots=roots,
                          path=path, analysis=an, status=path.status, message=path.message)


def continue_steady(chain: Chain, A0: np.ndarray, p0: float, *, param: str = "Theta",
                    bounds: tuple[float, float], direction: float = 1.0, model: str = "order2",
                    terms: str | None = None, ds: float = 1e-3, ds_max: float = 2e-2, max_points: int = 400,
                    tol: float = 1e-11) -> tuple[np.ndarray, np.ndarray, np.ndarray, PalcPath]:
    """A branch of steady states by the dense PALC of :mod:`.palc` (small N): (p, A, n_unstable, path).

    Used to continue a chain from any state (e.g. a perturbed chain from a switched branch's
    state); ``direction`` orients the start along +-p.
    """
    sys = SteadySystem(chain, (param,), model, terms)
    r = newton_steady(sys.eq([p0]), A0=np.asarray(A0, dtype=complex), tol=tol, max_iter=50)
    y = split_complex(r.A)
    J = sys.J(y, [p0])
    Fp = sys.Fp(y, [p0])
    t0 = np.concatenate([np.linalg.solve(J, -Fp), [1.0]]) * direction

    def H(xx: np.ndarray) -> np.ndarray:
        return sys.F(xx[:-1], xx[-1:])

    def Hx(xx: np.ndarray) -> np.ndarray:
        return sys.Fx(xx[:-1], xx[-1:])

    path = palc(H, Hx, np.concatenate([y, [p0]]), t0, ds=ds, ds_max=ds_max, max_points=max_points, tol=tol,
                step_tol=1e-9, max_iter=10, bounds=(2 * chain.N, bounds[0], bounds[1]))
    states = np.array([join_complex(r_[:-1]) for r_ in path.x]) if len(path) else np.zeros((0, chain.N), complex)
    nu = np.array([int(np.sum(np.linalg.eigvals(sys.J(r_[:-1], r_[-1:], of="rhs")).real > 0)) for r_ in path.x])
    return path.x[:, -1].copy() if len(path) else np.zeros(0), states, nu, path


# --- two-parameter curves ---------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class TwoParameterCurve:
    """A curve of folds or Hopf points in the plane of two parameters.

    Attributes
    ----------
    kind : {"fold", "hopf"}
    params : (str, str)
    p1, p2 : ndarray (M,)
    states : complex ndarray (M, N)
    max_abs_A : ndarray (M,)
    omega : ndarray (M,) or None  the Hopf frequency (rotating frame).
    residual : ndarray (M,)
    path : PalcPath
    """

    kind: str
    params: tuple[str, str]
    p1: np.ndarray
    p2: np.ndarray
    states: np.ndarray
    max_abs_A: np.ndarray
    omega: np.ndarray | None
    residual: np.ndarray
    path: PalcPath
    status: Status
    message: str


def _fold_system(sys: SteadySystem, c: np.ndarray) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    n = 2 * sys.N

    def H(X: np.ndarray) -> np.ndarray:
        y, v, p = X[:n], X[n:2 * n], X[2 * n:]
        return np.concatenate([sys.F(y, p), sys.J(y, p) @ v, [c @ v - 1.0]])

    def Hx(X: np.ndarray) -> np.ndarray:
        y, v, p = X[:n], X[n:2 * n], X[2 * n:]
        J = sys.J(y, p)
        M = np.zeros((2 * n + 1, 2 * n + 2))
        M[:n, :n] = J
        M[n:2 * n, :n] = sys.Jy_v(y, p, v)
        M[n:2 * n, n:2 * n] = J
        for k in range(2):
            M[:n, 2 * n + k] = sys.Fp(y, p, k)
            M[n:2 * n, 2 * n + k] = sys.Jp_v(y, p, v, k)
        M[2 * n, n:2 * n] = c
        return M

    return H, Hx


def _hopf_system(sys: SteadySystem, c: np.ndarray) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    n = 2 * sys.N

    def split(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
        return X[:n], X[n:2 * n], X[2 * n:3 * n], float(X[3 * n]), X[3 * n + 1:]

    def H(X: np.ndarray) -> np.ndarray:
        y, a, b, w, p = split(X)
        Jr = sys.J(y, p, of="rhs")
        return np.concatenate([sys.F(y, p), Jr @ a + w * b, Jr @ b - w * a, [c @ a - 1.0, c @ b]])

    def Hx(X: np.ndarray) -> np.ndarray:
        y, a, b, w, p = split(X)
        J = sys.J(y, p)
        Jr = sys.J(y, p, of="rhs")
        eye = np.eye(n)
        M = np.zeros((3 * n + 2, 3 * n + 3))
        M[:n, :n] = J
        M[n:2 * n, :n] = sys.Jy_v(y, p, a, of="rhs")
        M[n:2 * n, n:2 * n] = Jr
        M[n:2 * n, 2 * n:3 * n] = w * eye
        M[n:2 * n, 3 * n] = b
        M[2 * n:3 * n, :n] = sys.Jy_v(y, p, b, of="rhs")
        M[2 * n:3 * n, n:2 * n] = -w * eye
        M[2 * n:3 * n, 2 * n:3 * n] = Jr
        M[2 * n:3 * n, 3 * n] = -a
        for k in range(2):
            M[:n, 3 * n + 1 + k] = sys.Fp(y, p, k)
            M[n:2 * n, 3 * n + 1 + k] = sys.Jp_v(y, p, a, k, of="rhs")
            M[2 * n:3 * n, 3 * n + 1 + k] = sys.Jp_v(y, p, b, k, of="rhs")
        M[3 * n, n:2 * n] = c
        M[3 * n + 1, 2 * n:3 * n] = c
        return M

    return H, Hx


def _two_param_start(chain: Chain, point: SpecialPoint | tuple[float, np.ndarray],
                     params: tuple[str, str]) -> tuple[float, float, np.ndarray]:
    if isinstance(point, SpecialPoint):
        p1, A = float(point.param), np.asarray(point.A, dtype=complex)
    else:
        p1, A = float(point[0]), np.asarray(point[1], dtype=complex)
    p2 = parameter_setter(chain, params[1])[1]
    return p1, p2, A


def fold_curve(chain: Chain, point: SpecialPoint | tuple[float, np.ndarray], params: tuple[str, str] = ("Theta", "K"),
               *, bounds2: tuple[float, float], model: str = "order2", terms: str | None = None,
               direction: float = 1.0, ds: float = 1e-3, ds_max: float = 5e-2, max_points: int = 300,
               tol: float = 1e-10) -> TwoParameterCurve:
    """Continue a fold of the branch in ``params[0]`` as ``params[1]`` varies (standard extended system).

    Parameters
    ----------
    point : SpecialPoint or (p1, A)
        A fold located by ``continuation`` in ``params[0]`` (its second parameter is the
        chain's current value).
    bounds2 : (lo, hi)
        Stop where ``params[1]`` leaves this interval.
    direction : +1 or -1
        Start towards increasing / decreasing ``params[1]``.
    """
    p1, p2, A = _two_param_start(chain, point, params)
    sys = SteadySystem(chain, params, model, terms)
    y = split_complex(A)
    phi, _, _ = _null_vectors(sys.J(y, [p1, p2]))
    c = phi / np.linalg.norm(phi)
    v = phi / float(c @ phi)
    X0 = np.concatenate([y, v, [p1, p2]])
    H, Hx = _fold_system(sys, c)
    t0 = np.zeros(X0.size)
    t0[-1] = direction
    return _curve("fold", params, chain.N, H, Hx, X0, t0, bounds2, ds=ds, ds_max=ds_max, max_points=max_points,
                  tol=tol)


def _curve(kind: str, params: tuple[str, str], N: int, H: Any, Hx: Any, X0: np.ndarray, t0: np.ndarray,
           bounds2: tuple[float, float], *, ds: float, ds_max: float, max_points: int, tol: float) -> TwoParameterCurve:
    """PALC of an extended system X = [Re A; Im A; ...; p1, p2] until p2 leaves ``bounds2``, as a
    curve (a Hopf system carries omega right after its two eigenvector halves)."""
    n = 2 * N
    path = palc(H, Hx, X0, t0, ds=ds, ds_max=ds_max, max_points=max_points, tol=tol, step_tol=1e-8,
                max_iter=10, bounds=(X0.size - 1, bounds2[0], bounds2[1]))
    ok = len(path) > 0
    states = np.array([join_complex(r[:n]) for r in path.x]) if ok else np.zeros((0, N), complex)
    omega = (path.x[:, 3 * n].copy() if ok else None) if kind == "hopf" else None
    return TwoParameterCurve(kind=kind, params=params, p1=path.x[:, -2].copy() if ok else np.zeros(0),
                             p2=path.x[:, -1].copy() if ok else np.zeros(0), states=states,
                             max_abs_A=np.max(np.abs(states), axis=1) if ok else np.zeros(0), omega=omega,
                             residual=path.residual, path=path, status=path.status, message=path.message)


def hopf_curve(chain: Chain, point: SpecialPoint | tuple[float, np.ndarray], params: tuple[str, str] = ("Theta", "K"),
               *, bounds2: tuple[float, float], model: str = "order2", terms: str | None = None,
               direction: float = 1.0, ds: float = 1e-3, ds_max: float = 5e-2, max_points: int = 300,
               tol: float = 1e-10) -> TwoParameterCurve:
    """Continue a Hopf point of the branch in ``params[0]`` as ``params[1]`` varies (extended system
    J_r (a + i b) = i omega (a + i b), c . a = 1, c . b = 0)."""
    p1, p2, A = _two_param_start(chain, point, params)
    sys = SteadySystem(chain, params, model, terms)
    y = split_complex(A)
    lam, V = np.linalg.eig(sys.J(y, [p1, p2], of="rhs"))
    cand = np.flatnonzero(lam.imag > 0)
    if cand.size == 0:
        raise ParameterError([("point", "no complex eigenvalue pair at the given point: not a Hopf point")])
    k = cand[np.argmin(np.abs(lam[cand].real))]
    q = V[:, k]
    c = q.real / np.linalg.norm(q.real)
    q = q / complex(c @ q)
    w = float(lam[k].imag)
    X0 = np.concatenate([y, q.real, q.imag, [w, p1, p2]])
    H, Hx = _hopf_system(sys, c)
    t0 = np.zeros(X0.size)
    t0[-1] = direction
    return _curve("hopf", params, chain.N, H, Hx, X0, t0, bounds2, ds=ds, ds_max=ds_max, max_points=max_points,
                  tol=tol)


def two_parameter_curves(chain: Chain, param: str, param2: str, start: float, stop: float, *,
                         bounds2: tuple[float, float], kinds: tuple[str, ...] = ("fold", "hopf"),
                         directions: tuple[float, ...] = (1.0, -1.0), model: str = "order2",
                         terms: str | None = None, A0: Any = None, ds: float = 1e-2, ds_max: float = 0.1,
                         max_points: int = 300, branch_max_points: int | None = None,
                         tol: float = 1e-10) -> list[TwoParameterCurve]:
    """Continue ``chain`` in ``param`` from ``start`` to ``stop`` (``solvers.continuation``), then
    every fold (and Hopf point) it meets in the plane (``param``, ``param2``): :func:`fold_curve`
    / :func:`hopf_curve`, one curve per special point and direction of ``param2`` (the order of
    ``branch.special_points``, then ``directions``). What ``continue --param2`` calls.

    Parameters
    ----------
    param2 : one of ``solvers.continuation.PARAMETERS``; ``mu`` is mu(n) at the impurity.
    bounds2 : (lo, hi)
        Each curve stops where ``param2`` leaves this interval.
    kinds : the special points to continue, ``"fold"`` and / or ``"hopf"``.
    A0 : the start of the one-parameter branch (``continuation``'s; None: the steady state in time).
    """
    bad = [k for k in kinds if k not in ("fold", "hopf")]
    if bad or not kinds:
        raise ParameterError([("kinds", f"must be a non-empty subset of ('fold', 'hopf'), got {kinds!r}")])
    if not bounds2[0] < bounds2[1]:
        raise ParameterError([("bounds2", f"must be (low, high) with low < high, got {bounds2!r}")])
    parameter_setter(chain, param2)                           # an unknown name fails here, with its hint
    c = chain.replace(**{param: float(start)}) if param in ("Theta", "eps") else chain
    br = continuation(c, param, start, stop, model=model, terms=terms, A0=A0, ds=ds, max_points=branch_max_points)
    out: list[TwoParameterCurve] = []
    for sp in br.special_points:
        if str(sp.kind) not in kinds:
            continue
        f = fold_curve if str(sp.kind) == "fold" else hopf_curve
        for d in directions:
            out.append(f(c, sp, (param, param2), bounds2=bounds2, model=model, terms=terms, direction=d, ds=ds,
                         ds_max=ds_max, max_points=max_points, tol=tol))
    return out
