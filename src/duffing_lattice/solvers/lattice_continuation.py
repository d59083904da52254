"""Continuation of the periodic orbits of the full lattice (Eq. "Eq mec normalizada") by shooting.

A T-periodic orbit, T = 2 pi / Theta (the forcing period), is a zero of the shooting map

    H(y0, Theta) = phi_T(y0; Theta) - y0,   y0 = [u(0); u'(0)] in R^{2N},

phi_t the flow of the lattice with the phase of the forcing fixed (-K cos(Theta t), t = 0 at the
start). The curve H = 0 in (y0, Theta) is followed by pseudo-arclength continuation
(:func:`.palc.palc`, chord corrector: one plain period map per iteration). Its Jacobian is

    H_y0 = M - I,   H_Theta = w(T) - f(T, y(T)) 2 pi / Theta^2,

with the monodromy matrix M = d phi_T / d y0 and the parameter sensitivity w = d phi_t / d Theta
at fixed t, integrated together with the orbit from the variational equations

    Phi' = J(t, y) Phi,  Phi(0) = I;     w' = J(t, y) w + (0, K t sin(Theta t)),  w(0) = 0,

J = [[0, I], [-I - eps (diag(3 s u^2 + mu) + C(u)), -2 eps diag(zeta_eps)]], C the Jacobian of the
coupling force (constant for linear couplings; complex-step otherwise). One DOP853 integration
(scipy, rtol 1e-11) of 2N (2N + 2) equations gives both.

Stability and special points
----------------------------
The Floquet multipliers are the eigenvalues of M. Near the superharmonic resonance 3 Theta ~ 1 the
free oscillation turns about three times per period, so the multipliers sit near
exp(lambda T) with lambda the eigenvalues of the amplitude equations, close to +1. Between two
consecutive points,

* a **fold** is a sign change of the Theta-component of the tangent (a multiplier crosses +1
  and Theta turns), refined by regula falsi on that component along the arclength;
* a **bp** (branch point) is a real multiplier crossing +1 while Theta does not turn;
* a **period doubling** (``"pd"``) a real multiplier crossing -1;
* a **Neimark-Sacker** point (``"ns"``) a complex pair crossing the unit circle.

The harmonics of u_n at Theta and 3 Theta, c_h = (2 / T) int_0^T u_n e^{-i h Theta t} dt (so
u_n ~ sum_h Re(c_h e^{i h Theta t}), as ``equations.reconstruct.harmonics``), are integrated with
the orbit as quadratures.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from ..equations import reconstruct
from ..equations.lattice import Lattice
from ..equations.lattice_terms import coupling_force
from ..errors import ParameterError
from ..params import Chain, is_count, is_number
from ..status import Status
from ..status import NOT_CONVERGED
from .batched import integrate_batch
from .newton import newton_steady
from .palc import CorrectorFailed, PalcPath, correct, palc, tangent

__all__ = ["LatticeShooting", "Flow", "LatticeSpecialPoint", "LatticeBranch", "lattice_branch",
           "initial_orbit"]


@dataclass(frozen=True, eq=False)
class Flow:
    """One forcing period of the lattice from y0.

    Attributes
    ----------
    yT : ndarray (2N,)
    M : ndarray (2N, 2N) or None   monodromy matrix d y(T) / d y0.
    w : ndarray (2N,) or None      d y(T) / d Theta at fixed T.
    fT : ndarray (2N,)             the lattice's rhs at (T, y(T)).
    harmonics : dict h -> complex ndarray (N,), h = 1, 3
    nfev : int
    """

    yT: np.ndarray
    M: np.ndarray | None
    w: np.ndarray | None
    fT: np.ndarray
    harmonics: dict[int, np.ndarray]
    nfev: int


class LatticeShooting:
    """The period map of the lattice and its derivatives at any Theta (the chain's other fields fixed).

    Parameters
    ----------
    chain : Chain
    rtol, atol : float
        DOP853 tolerances of every integration (the shooting residual is as accurate as these).
    compiled : bool
        The plain period map (the corrector's residual) by the compiled integrator; the
        variational equations are always integrated by scipy's DOP853.
    """

    def __init__(self, chain: Chain, rtol: float = 1e-11, atol: float = 1e-12, compiled: bool = True):
        self.chain = chain
        self.compiled = compiled
        self.N = chain.N
        self.rtol = rtol
        self.atol = atol
        self.nonlinear = any(c != 0.0 for c in chain.chi_nl)
        zero = tuple(0.0 for _ in chain.chi_l)
        # the linear coupling force is linear in u: its matrix is its action on the identity
        self._L = coupling_force(np.eye(self.N), chain.chi_l, zero, chain.boundary, chain.eps)
        self._lattices: dict[float, Lattice] = {}
        self.nfev = 0

    def lattice(self, Theta: float) -> Lattice:
        lat = self._lattices.get(Theta)
        if lat is None:
            if len(self._lattices) > 8:
                self._lattices.clear()
            lat = Lattice(self.chain.replace(Theta=float(Theta)))
            self._lattices[Theta] = lat
        return lat

    def coupling_jacobian(self, u: np.ndarray) -> np.ndarray:
        """d(coupling force)/du, (N, N): chi_l Delta_k, plus the nonlinear bonds by complex step."""
        c = self.chain
        if not self.nonlinear:
            return self._L
        h = 1e-30
        U = u[:, None] + 1j * h * np.eye(self.N)
        return coupling_force(U, c.chi_l, c.chi_nl, c.boundary, c.eps).imag / h

    def jacobian(self, t: float, y: np.ndarray) -> np.ndarray:
        """The lattice's Jacobian df/dy at (t, y), (2N, 2N)."""
        c, N = self.chain, self.N
        u = y[:N]
        Jm = np.zeros((2 * N, 2 * N))
        Jm[:N, N:] = np.eye(N)
        Jm[N:, :N] = -np.eye(N) - c.eps * (np.diag(3.0 * c.sign * u**2 + c.mu) + self.coupling_jacobian(u))
        Jm[N:, N:] = -2.0 * c.eps * np.diag(c.zeta_eps)
        return Jm

    def flow(self, y0: np.ndarray, Theta: float, *, variational: bool = True) -> Flow:
        """Integrate one forcing period (and the variational equations when asked)."""
        c, N = self.chain, self.N
        n = 2 * N
        lat = self.lattice(float(Theta))
        T = 2.0 * np.pi / Theta
        K, zeta, mu, s, eps = c.K, c.zeta_eps, c.mu, c.sign, c.eps
        nq = 4 * N                      # quadratures of u e^{-i h Theta t}, h = 1, 3 (re, im)

        def quad(t: float, u: np.ndarray) -> np.ndarray:
            c1, s1 = np.cos(Theta * t), np.sin(Theta * t)
            c3, s3 = np.cos(3.0 * Theta * t), np.sin(3.0 * Theta * t)
            return np.concatenate([u * c1, -u * s1, u * c3, -u * s3])

        if variational:
            def rhs(t: float, z: np.ndarray) -> np.ndarray:
                y = z[:n]
                P = z[n + nq:].reshape(n, n + 1)
                u = y[:N]
                Pu, Pv = P[:N], P[N:]
                dPv = (-Pu - eps * ((3.0 * s * u**2 + mu)[:, None] * Pu + self.coupling_jacobian(u) @ Pu)
                       - 2.0 * eps * zeta[:, None] * Pv)
                dPv[:, -1] += K * t * np.sin(Theta * t)
                return np.concatenate([lat.rhs(t, y), quad(t, u), Pv.ravel(), dPv.ravel()])
            P0 = np.zeros((n, n + 1))
            P0[:, :n] = np.eye(n)
            z0 = np.concatenate([y0, np.zeros(nq), P0.ravel()])
        else:
            def rhs(t: float, z: np.ndarray) -> np.ndarray:
                y = z[:n]
                return np.concatenate([lat.rhs(t, y), quad(t, y[:N])])
            z0 = np.concatenate([y0, np.zeros(nq)])
        # P (n, n + 1) is stored row-major with its u rows first, so d/dt [Pu; Pv] = [Pv; dPv]
        # flattens in place
        sol = solve_ivp(rhs, (0.0, T), z0, method="DOP853", rtol=self.rtol, atol=self.atol)
        if not sol.success:
            raise CorrectorFailed(f"integration failed: {sol.message}")
        self.nfev += int(sol.nfev)
        z = sol.y[:, -1]
        yT = z[:n]
        q = z[n:n + nq] * (2.0 / T)
        harm = {1: q[:N] + 1j * q[N:2 * N], 3: q[2 * N:3 * N] + 1j * q[3 * N:]}
        M = w = None
        if variational:
            P = z[n + nq:].reshape(n, n + 1)
            M, w = P[:, :n], P[:, n]
        return Flow(yT=yT, M=M, w=w, fT=lat.rhs(T, yT), harmonics=harm, nfev=int(sol.nfev))

    # the shooting map in x = (y0, Theta) ----------------------------------------------------
    def period_map(self, y0: np.ndarray, Theta: float) -> np.ndarray:
        """y(T) from y0: the compiled DOP853 of :func:`.batched.integrate_batch` (scipy's steps,
        ~100 times faster than ``solve_ivp`` here), or scipy when ``compiled`` is off."""
        if not self.compiled:
            return self.flow(y0, Theta, variational=False).yT
        T = 2.0 * np.pi / Theta
        r = integrate_batch("lattice", [self.lattice(float(Theta)).chain], np.asarray(y0, dtype=float)[None, :], T,
                            rtol=self.rtol, atol=self.atol, workers=1, bound=1e6)
        if int(r.status[0]) != NOT_CONVERGED or not np.isclose(float(r.t[0]), T, rtol=0, atol=1e-9 * T):
            raise CorrectorFailed(f"period map failed: {r.status_names[0]} at t = {float(r.t[0]):.6g}")
        self.nfev += int(r.nfev[0])
        return np.array(r.y[0])

    def H(self, x: np.ndarray) -> np.ndarray:
        return self.period_map(x[:-1], float(x[-1])) - x[:-1]

    def Hx(self, x: np.ndarray) -> np.ndarray:
        return self.derivatives(x)[0]

    def derivatives(self, x: np.ndarray) -> tuple[np.ndarray, Flow]:
        """[M - I | H_Theta] and the flow, at x = (y0, Theta)."""
        Theta = float(x[-1])
        fl = self.flow(x[:-1], Theta, variational=True)
        if fl.M is None or fl.w is None:  # pragma: no cover - variational=True fills both
            raise CorrectorFailed("the variational equations were not integrated")
        n = 2 * self.N
        Hy = fl.M - np.eye(n)
        HTh = fl.w - fl.fT * (2.0 * np.pi / Theta**2)
        return np.column_stack([Hy, HTh]), fl


# --- initial guess from the amplitude equations ------------------------------------------------------
def initial_orbit(chain: Chain, A: np.ndarray | None = None, *, model: str = "order2") -> np.ndarray:
    """y0 = [u(0); u'(0)] of the orbit reconstructed from a steady amplitude A (Eq. "solu_1DOF",
    with the non-resonant harmonics); A from Newton from rest when not given."""
    if A is None:
        r = newton_steady(chain, model, A0="rest")
        if not r.converged:
            raise ParameterError([("A", f"no steady amplitude from rest at Theta = {chain.Theta}: {r.message}")])
        A = r.A
    co = reconstruct.harmonics(np.asarray(A, dtype=complex), chain, order=1, nrt=True)
    u0 = sum(np.real(v) for v in co.values())
    v0 = sum(np.real(1j * h * chain.Theta * v) for h, v in co.items())
    return np.concatenate([np.asarray(u0, dtype=float), np.asarray(v0, dtype=float)])


# --- the branch -----------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class LatticeSpecialPoint:
    """A special point of a lattice branch.

    kind : {"fold", "bp", "pd", "ns"}; index : between points index and index + 1;
    param : Theta estimate; interval : a Theta interval containing it; multiplier : the critical
    Floquet multiplier at the end of the bracket nearest the point; y0 : state there.
    """

    kind: str
    index: int
    param: float
    interval: tuple[float, float]
    multiplier: complex
    y0: np.ndarray = field(repr=False)

    def __repr__(self) -> str:
        return (f"LatticeSpecialPoint({self.kind}, param={self.param:.12g}, interval=({self.interval[0]:.12g}, "
                f"{self.interval[1]:.12g}), multiplier={self.multiplier:.6g})")


@dataclass(frozen=True, eq=False)
class LatticeBranch:
    """Periodic orbits of the lattice along Theta (arrays of length M).

    Attributes
    ----------
    Theta : (M,);  y0 : (M, 2N) the orbits' states at t = 0;  floquet : (M, 2N) complex
    n_unstable : (M,) multipliers outside the unit circle
    c1, c3 : (M, N) complex  harmonics of u_n at Theta and 3 Theta
    t_Theta : (M,)  Theta-component of the unit tangent
    special_points : tuple of LatticeSpecialPoint
    """

    chain: Chain = field(repr=False)
    site: int
    Theta: np.ndarray
    y0: np.ndarray
    floquet: np.ndarray
    n_unstable: np.ndarray
    c1: np.ndarray
    c3: np.ndarray
    t_Theta: np.ndarray
    residual: np.ndarray
    special_points: tuple[LatticeSpecialPoint, ...]
    status: Status
    message: str
    nfev: int
    wall_s: float
    path: PalcPath = field(repr=False)

    def __len__(self) -> int:
        return int(self.Theta.size)

    @property
    def folds(self) -> list[LatticeSpecialPoint]:
        return [s for s in self.special_points if s.kind == "fold"]

    @property
    def amplitude3(self) -> np.ndarray:
        """|c_3| at the disordered site: the 3 Theta amplitude of u there."""
        return np.abs(self.c3[:, self.site])


def _counts(mult: np.ndarray) -> tuple[int, int, int]:
    out = np.abs(mult) > 1.0
    real = mult.imag == 0.0
    return (int(np.sum(out & real & (mult.real > 0))), int(np.sum(out & real & (mult.real < 0))),
            int(np.sum(out & ~real)))


def lattice_branch(chain: Chain, start: float, stop: float, *, y0: np.ndarray | None = None,
                   A0: np.ndarray | None = None, ds: float = 1e-2, ds_min: float = 1e-8,
                   ds_max: float = 0.1, max_points: int = 500, tol: float = 1e-9,
                   rtol: float = 1e-11, atol: float = 1e-12, refine_folds: bool = True) -> LatticeBranch:
    """Follow the T-periodic orbits of the lattice (T = 2 pi / Theta) in Theta from ``start`` to ``stop``.

    Parameters
    ----------
    chain : Chain
        Every field but Theta fixed.
    start, stop : float
        The branch starts at Theta = start (the orbit found by shooting from ``y0``, or from the
        amplitude equations' steady state ``A0`` / Newton from rest) and ends when Theta leaves
        [min, max] of the two.
    ds, ds_min, ds_max : float
        Arclength steps in (y0, Theta).
    tol : float
        Shooting residual max |y(T) - y0|.
    refine_folds : bool
        Locate each fold by regula falsi on the tangent's Theta component (a few extra period maps).

    Returns
    -------
    LatticeBranch
    """
    if not (np.isfinite(start) and np.isfinite(stop) and start > 0 and stop > 0 and start != stop):
        raise ParameterError([("stop", f"need distinct finite Theta > 0, got start={start!r}, stop={stop!r}")])
    # the wording of the amplitude continuation's settings (solvers/continuation.py); before, a
    # negative max_points ran one point and reported "max_points = -5 reached"
    p = [(name, f"must be a finite number > 0, got {v!r}")
         for name, v in (("ds", ds), ("ds_min", ds_min), ("ds_max", ds_max), ("tol", tol), ("rtol", rtol), ("atol", atol))
         if not is_number(v) or not np.isfinite(v) or v <= 0]
    if not is_count(max_points, 2):
        p.append(("max_points", f"must be an integer >= 2, got {max_points!r}"))
    if not p and not ds_min <= ds <= ds_max:
        p.append(("ds", f"must satisfy ds_min <= ds <= ds_max, got ds_min={ds_min}, ds={ds}, ds_max={ds_max}"))
    if p:
        raise ParameterError(p)
    t_wall = time.perf_counter()
    sh = LatticeShooting(chain, rtol=rtol, atol=atol)
    c0 = chain.replace(Theta=float(start))
    guess = np.asarray(y0, dtype=float) if y0 is not None else initial_orbit(c0, A0)
    x0 = np.concatenate([guess, [float(start)]])
    n = 2 * chain.N
    direction = 1.0 if stop > start else -1.0
    # Newton at fixed Theta for the first orbit, then the first tangent
    e = np.zeros(n + 1)
    e[-1] = 1.0
    try:
        x0, _, _ = correct(sh.H, sh.Hx, x0, e, 0.0, tol=tol, step_tol=1e-7, max_iter=30)
    except CorrectorFailed as exc:
        raise ParameterError([("y0", f"no periodic orbit found from the initial guess at Theta = {start}: {exc}")]) from None
    records: list[dict[str, Any]] = []

    def on_point(x: np.ndarray, t: np.ndarray, Hx: np.ndarray) -> None:
        fl = last_flow[0]
        records.append(dict(x=x.copy(), t=t.copy(), mult=np.linalg.eigvals(Hx[:, :n] + np.eye(n)),
                            c1=fl.harmonics[1], c3=fl.harmonics[3]))

    last_flow: list[Flow] = []

    def Hx(x: np.ndarray) -> np.ndarray:
        J, fl = sh.derivatives(x)
        last_flow[:] = [fl]
        return J

    J0 = Hx(x0)
    t0 = tangent(J0, e * direction)
    lo, hi = min(start, stop), max(start, stop)
    path = palc(sh.H, Hx, x0, t0, ds=ds, ds_min=ds_min, ds_max=ds_max, max_points=max_points, tol=tol,
                step_tol=1e-7, max_iter=10, grow_iter=4, chord=True, bounds=(n, lo, hi), on_point=on_point)
    specials = _detect(sh, records, tol) if refine_folds else _detect(sh, records, tol, refine=False)
    X = np.array([r["x"] for r in records])
    site = chain.disordered_site
    return LatticeBranch(chain=chain, site=site, Theta=X[:, -1].copy(), y0=X[:, :-1].copy(),
                         floquet=np.array([r["mult"] for r in records]),
                         n_unstable=np.array([int(np.sum(np.abs(r["mult"]) > 1.0)) for r in records]),
                         c1=np.array([r["c1"] for r in records]), c3=np.array([r["c3"] for r in records]),
                         t_Theta=np.array([r["t"][-1] for r in records]), residual=path.residual,
                         special_points=tuple(specials), status=path.status, message=path.message,
                         nfev=sh.nfev, wall_s=time.perf_counter() - t_wall, path=path)


def _critical(mult: np.ndarray, kind: str) -> complex:
    if kind == "pd":
        cand = mult[(mult.imag == 0.0) & (mult.real < 0)]
    elif kind == "ns":
        cand = mult[mult.imag > 0.0]
    else:
        cand = mult[(mult.imag == 0.0) & (mult.real > 0)]
    if cand.size == 0:
        cand = mult
    return complex(cand[np.argmin(np.abs(np.abs(cand) - 1.0))])


def _detect(sh: LatticeShooting, rec: list[dict[str, Any]], tol: float, refine: bool = True) -> list[LatticeSpecialPoint]:
    out: list[LatticeSpecialPoint] = []
    n = 2 * sh.N
    for i in range(len(rec) - 1):
        a, b = rec[i], rec[i + 1]
        (ra, ma, ca), (rb, mb, cb) = _counts(a["mult"]), _counts(b["mult"])
        fold = np.sign(a["t"][-1]) != np.sign(b["t"][-1])
        if fold:
            p_star, y_star, interval, mult = _locate_fold(sh, a, b, tol, refine)
            out.append(LatticeSpecialPoint("fold", i, p_star, interval, mult, y_star))
        d_real = (rb + mb) - (ra + ma)
        # a fold moves one real multiplier across +1; any other change of that count is a bp
        # (also one in the same step as a fold)
        if (rb - ra) != (int(np.sign(rb - ra)) if fold else 0) and (cb - ca) != -d_real:
            out.append(_interp_event("bp", i, a, b, n))
        if mb != ma and (cb - ca) != -d_real:
            out.append(_interp_event("pd", i, a, b, n))
        if cb != ca and (cb - ca) != -d_real:
            out.append(_interp_event("ns", i, a, b, n))
    return out


def _interp_event(kind: str, i: int, a: dict[str, Any], b: dict[str, Any], n: int) -> LatticeSpecialPoint:
    ma, mb = _critical(a["mult"], kind), _critical(b["mult"], kind)
    ga, gb = np.log(abs(ma)), np.log(abs(mb))
    f = min(max(-ga / (gb - ga), 0.0), 1.0) if gb != ga else 0.5
    pa, pb = float(a["x"][-1]), float(b["x"][-1])
    near = a if abs(ga) < abs(gb) else b
    return LatticeSpecialPoint(kind, i, pa + f * (pb - pa), (min(pa, pb), max(pa, pb)),
                               ma if near is a else mb, near["x"][:n].copy())


def _locate_fold(sh: LatticeShooting, a: dict[str, Any], b: dict[str, Any], tol: float,
                 refine: bool) -> tuple[float, np.ndarray, tuple[float, float], complex]:
    """Regula falsi (Illinois) in arclength s on the tangent's Theta component; the fold's Theta is
    the extremum of the cubic Hermite interpolant of Theta(s) on the final bracket."""
    n = 2 * sh.N
    xa, ta = a["x"], a["t"]
    s_b = float(np.dot(ta, b["x"] - xa))
    lo = (0.0, float(ta[-1]), xa, ta)
    hi = (s_b, float(b["t"][-1]), b["x"], b["t"])
    J_a = None
    if refine:
        J_a, _ = sh.derivatives(xa)
        side = 0
        for _ in range(8):
            (s0, f0, _, _), (s1, f1, _, _) = lo, hi
            fw0 = f0 * (0.5 if side == -1 else 1.0)
            fw1 = f1 * (0.5 if side == 1 else 1.0)
            s = s0 - fw0 * (s1 - s0) / (fw1 - fw0)
            try:
                x, _, _ = correct(sh.H, sh.Hx, xa, ta, s, tol=tol, step_tol=1e-7, max_iter=10, J_frozen=J_a)
                J, _ = sh.derivatives(x)
                t = tangent(J, ta)
            except CorrectorFailed:
                break
            ft = float(t[-1])
            if np.sign(ft) == np.sign(lo[1]):
                lo, side = (s, ft, x, t), -1
            else:
                hi, side = (s, ft, x, t), 1
            if abs(hi[0] - lo[0]) < 1e-9 or abs(ft) < 1e-12:
                break
    (s0, f0, x0, _), (s1, f1, x1, _) = lo, hi
    h = s1 - s0
    p0, p1 = float(x0[-1]), float(x1[-1])
    m0, m1 = f0 * h, f1 * h
    # p(u) = h00 p0 + h10 m0 + h01 p1 + h11 m1 on u in [0, 1]; its extremum
    qa = 6 * p0 + 3 * m0 - 6 * p1 + 3 * m1
    qb = -6 * p0 - 4 * m0 + 6 * p1 - 2 * m1
    roots = np.roots([qa, qb, m0]) if abs(qa) > 1e-300 else np.array([-m0 / qb if qb != 0 else 0.5])
    roots = roots[np.isreal(roots)].real
    roots = roots[(roots >= -0.5) & (roots <= 1.5)]
    u = float(roots[np.argmin(np.abs(roots - 0.5))]) if roots.size else 0.5
    p_star = float((2 * u**3 - 3 * u**2 + 1) * p0 + (u**3 - 2 * u**2 + u) * m0 + (-2 * u**3 + 3 * u**2) * p1
                   + (u**3 - u**2) * m1)
    rad = max(abs(p0 - p_star), abs(p1 - p_star), 1e-13)
    near = x0 if abs(f0) < abs(f1) else x1
    J, _ = sh.derivatives(near)
    mult = _critical(np.linalg.eigvals(J[:, :n] + np.eye(n)), "fold")
    return p_star, near[:n].copy(), (min(p0, p1, p_star) - rad, max(p0, p1, p_star) + rad), mult
