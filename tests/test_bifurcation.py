"""Branch points, branch switching and two-parameter fold / Hopf curves (solvers/bifurcation.py).

Known answers: the pitchfork of a symmetric 2-site chain from the order-1 equation written out by
hand (below); the 1-DOF fold curve in (Theta, K) against the double roots of the amplitude
polynomial of ``analysis.one_dof``; the mirror-symmetric paper chain (round 1: fold at
0.341823968, branch point at 0.341823247) against the same chain with its symmetry broken.
"""

import numpy as np
import pytest
from scipy.optimize import root

import duffing_lattice as dl
from duffing_lattice.analysis.one_dof import amplitude_polynomial, find_folds
from duffing_lattice.equations.state import split_complex
from duffing_lattice.params import ParameterError
from duffing_lattice.solvers.bifurcation import (SteadySystem, analyse_branch_point, fold_curve, hopf_curve,
                                                 mirror_map, parity, switch_branch, symmetry_bases)
from duffing_lattice.solvers.continuation import continuation
from duffing_lattice.solvers.newton import eigenvalues, newton_steady


@pytest.fixture(scope="module")
def hardening_branch():
    c = dl.preset("paper-hardening")
    return c, continuation(c, "Theta", 0.336, 0.345, ds=1e-2, A0="rest", max_points=400)


@pytest.fixture(scope="module")
def first_pitchfork(hardening_branch):
    c, br = hardening_branch
    bp = [s for s in br.special_points if s.kind == "bp" and abs(s.param - 0.3418232) < 1e-6]
    assert len(bp) == 1
    return c, analyse_branch_point(c, bp[0])


# --- symmetry ------------------------------------------------------------------------------------
def test_mirror_map_and_bases():
    c = dl.preset("paper-hardening")
    m = mirror_map(c)
    np.testing.assert_array_equal(m, 40 - np.arange(41))
    S, Aa = symmetry_bases(m)
    assert S.shape == (82, 42) and Aa.shape == (82, 40)
    np.testing.assert_allclose(np.hstack([S, Aa]).T @ np.hstack([S, Aa]), np.eye(82), atol=1e-13)
    assert parity(S[:, 3], m) == pytest.approx(1.0) and parity(Aa[:, 3], m) == pytest.approx(-1.0)
    mu = c.mu.copy()
    mu[5] = -0.5
    assert mirror_map(c.replace(mu=mu)) is None
    assert mirror_map(dl.preset("paper-hardening", N=40)) is None     # the impurity off the centre


def test_the_branch_points_are_symmetry_breaking_pitchforks(hardening_branch):
    c, br = hardening_branch
    bps = [s for s in br.special_points if s.kind == "bp"]
    folds = [s for s in br.special_points if s.kind == "fold"]
    assert len(bps) == 2 and len(folds) == 4
    for s in bps:
        an = analyse_branch_point(c, s)
        assert an.kind == "pitchfork" and an.symmetry == "antisymmetric"
        assert an.parity_phi == pytest.approx(-1.0, abs=1e-10) and an.parity_psi == pytest.approx(-1.0, abs=1e-10)
        # a simple zero: one singular value ~ 0, the next well away from it
        assert an.singular_values[0] < 1e-14 and an.singular_values[1] > 1e-5
        assert abs(an.eigenvalue) < 1e-12
        assert abs(an.eigenvalue_slope) > 1.0          # the antisymmetric eigenvalue crosses transversally
        assert abs(an.fold_test) > 1e-6                 # the parameter does not turn (not a fold) ...
        assert abs(an.psi_Fp) < 1e-12                   # ... F_p in the range of J (a branch point)
        c11, c12, c22 = an.abe
        assert abs(c11) < 1e-9 and abs(c22) < 1e-9 and abs(c12) > 1e-5   # pitchfork normal form
        assert abs(an.param - s.param) < 1e-11 and an.residual < 1e-14
    assert analyse_branch_point(c, bps[0]).param == pytest.approx(0.341823247, abs=1e-9)
    # every fold has a symmetric null vector and psi . F_p far from zero
    for s in folds:
        an = analyse_branch_point(c, s)
        assert an.kind == "fold" and an.symmetry == "symmetric" and abs(an.psi_Fp) > 0.1
    upper = min(folds, key=lambda s: abs(s.param - 0.341824))
    assert upper.param == pytest.approx(0.341823968, abs=1e-9)


def test_a_chain_without_the_symmetry_has_no_branch_point():
    c = dl.preset("paper-hardening")
    mu = c.mu.copy()
    mu[5] = -0.5
    cd = c.replace(mu=mu)
    br = continuation(cd, "Theta", 0.336, 0.345, ds=1e-2, A0="rest", max_points=400)
    assert br.status == "completed"
    assert not [s for s in br.special_points if s.kind == "bp"]
    near = [s for s in br.folds if 0.3417 < s.param < 0.3419]
    assert len(near) >= 2
    for s in near:
        an = analyse_branch_point(cd, s)
        assert an.kind == "fold" and an.symmetry == "none" and abs(an.psi_Fp) > 0.1


def test_pitchfork_of_a_symmetric_two_site_chain():
    # Order 1, N = 2, fixed ends: Delta{A}_0 = 2 A_0 - A_1. On the symmetric state A_0 = A_1 = A
    # (r = |A|^2), G = 0 is the 1-DOF cubic with D = 6 s Lambda^2 + 2 i zeta + mu - 2 sigma + chi:
    #     r |3 s r + D|^2 = Lambda^6.
    # An antisymmetric perturbation w = dA_0 = -dA_1 sees Delta{w} = 3 w instead of w: its
    # Wirtinger block is P = 6 s r + D + 2 chi, Q = 3 s A^2, singular when |P|^2 = |Q|^2:
    #     |6 s r + D + 2 chi|^2 = 9 r^2.
    chi, zeta, K, s, eps = 0.1, 0.3, 1.411, 1, 0.01
    c2 = dl.Chain(zeta_eps=zeta, mu=0.0, K=K, chi_l=(chi,), sign=s, eps=eps, Theta=0.336, N=2)
    br = continuation(c2, "Theta", 0.330, 0.36, model="order1", ds=1e-2, A0="rest")
    bps = [p for p in br.special_points if p.kind == "bp"]
    assert len(bps) == 2

    def conditions(v):
        r, Th = v
        Lam = K / (2 * (Th**2 - 1))
        D = 6 * s * Lam**2 + 2j * zeta - 2 * (3 * Th - 1) / eps + chi
        return [r * abs(3 * s * r + D)**2 - Lam**6, abs(6 * s * r + D + 2 * chi)**2 - 9 * r**2]

    for bp in bps:
        an = analyse_branch_point(c2, bp, model="order1")
        assert an.kind == "pitchfork" and an.symmetry == "antisymmetric"
        r0 = abs(an.A[0])**2
        r, Th = root(conditions, [r0 * 1.001, an.param + 1e-6], method="hybr", tol=1e-14).x
        assert np.max(np.abs(conditions([r, Th]))) < 1e-9
        assert an.param == pytest.approx(Th, abs=1e-11)
        assert abs(an.A[0])**2 == pytest.approx(r, rel=1e-9)


# --- branch switching ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def switched(first_pitchfork):
    c, an = first_pitchfork
    return c, an, switch_branch(c, an, bounds=(0.3415, 0.3422), side=1, ds=1e-3, max_points=300)


def test_branch_switching_follows_the_asymmetric_branch(switched):
    c, an, sb = switched
    assert sb.status == "completed" and "stop" in sb.message
    m = mirror_map(c)
    S, Aa = symmetry_bases(m)
    y = np.array([split_complex(A) for A in sb.states])
    asym = np.linalg.norm(y @ Aa, axis=1) / np.linalg.norm(y, axis=1)
    assert asym.max() > 0.1                                # a genuinely asymmetric branch
    # the direction is the antisymmetric null vector (a pitchfork: no p-component)
    assert abs(sb.direction[-1]) < 1e-8
    assert parity(sb.direction[:-1], m) == pytest.approx(-1.0, abs=1e-9)
    # every point solves the equations; the asymmetric branch is unstable (one real eigenvalue)
    sys = SteadySystem(c, ("Theta",))
    for i in range(0, len(sb.p), 15):
        assert np.max(np.abs(sys.F(y[i], [sb.p[i]]))) < 1e-10
    assert np.all(sb.n_unstable[1:-1] == 1)
    # it joins the other pitchfork of the symmetric branch (0.341792341)
    assert sb.p[-1] == pytest.approx(0.341792341, abs=2e-9) and asym[-1] < 2e-3
    # the other side is the mirror image
    other = switch_branch(c, an, bounds=(0.3415, 0.3422), side=-1, ds=1e-3, max_points=30)
    A_m = other.states[10]
    np.testing.assert_allclose(other.p[10], sb.p[10], rtol=0, atol=1e-12)
    np.testing.assert_allclose(A_m, sb.states[10][m], atol=1e-9)


def test_imperfect_bifurcation_lies_close_to_the_switched_branch(switched):
    c, an, sb = switched
    m = mirror_map(c)
    _, Aa = symmetry_bases(m)
    y = np.array([split_complex(A) for A in sb.states])
    asym = np.linalg.norm(y @ Aa, axis=1) / np.linalg.norm(y, axis=1)
    away = np.flatnonzero(asym > 0.3 * asym.max())[::6]
    errs = {}
    for delta in (1e-4, 5e-5):
        mu = c.mu.copy()
        mu[5] += delta
        cp = c.replace(mu=mu)
        e = []
        for i in away:
            r = newton_steady(cp.replace(Theta=float(sb.p[i])), A0=sb.states[i], tol=1e-12)
            assert r.converged
            e.append(np.max(np.abs(r.A - sb.states[i])))
        errs[delta] = np.array(e)
    assert np.max(errs[1e-4]) < 2e-3                            # close ...
    np.testing.assert_allclose(errs[1e-4] / errs[5e-5], 2.0, rtol=0.05)   # ... and O(delta)
    # the perturbed chain's own branch (continued by continuation) stays beside it
    i = away[len(away) // 2]
    mu = c.mu.copy()
    mu[5] += 1e-4
    cp = c.replace(mu=mu)
    pb = continuation(cp, "Theta", float(sb.p[i]), float(sb.p[away[0]]), A0=sb.states[i], ds=1e-3,
                      save_states=True, detect=False)
    assert pb.status == "completed"
    order = np.argsort(sb.p[away[0]:i + 1])
    ps = sb.p[away[0]:i + 1][order]
    for p, A in zip(pb.p[1:-1], pb.states[1:-1], strict=True):
        ref = np.array([np.interp(p, ps, sb.states[away[0]:i + 1, k].real[order]) for k in range(c.N)])
        assert np.max(np.abs(A.real - ref)) < 5e-3


# --- two-parameter curves ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def one_dof_folds():
    c = dl.preset("one-dof-hardening")
    br = continuation(c, "Theta", 0.3405, 0.3420, ds=1e-2)
    return c, sorted(br.folds, key=lambda f: -f.param)


def _double_root(c, K, Th0, b0):
    """Theta and b where the amplitude polynomial P(b) of one_dof has a double root at fixed K."""
    def eqs(v):
        Th, b = v
        ch = c.replace(K=K, Theta=Th)
        P = amplitude_polynomial(float(ch.Lambda[0]), float(ch.zeta_eps[0]), Th, ch.sigma, ch.eps, ch.sign)
        sc = np.max(np.abs(P.coef))
        return [P(b) / sc, P.deriv()(b) / sc]
    Th, b = root(eqs, [Th0 + 2e-6, b0 * 1.01], method="hybr", tol=1e-14).x
    assert np.max(np.abs(eqs([Th, b]))) < 1e-12
    return Th, b


def test_one_dof_fold_curve_in_Theta_K_is_the_double_root_of_the_polynomial(one_dof_folds):
    c, folds = one_dof_folds
    K0 = float(c.K[0])
    fc = fold_curve(c, folds[0], ("Theta", "K"), bounds2=(0.3 * K0, 1.001 * K0), direction=-1, ds=1e-2,
                    ds_max=2e-2, max_points=500)
    assert fc.status == "completed" and np.all(fc.residual < 1e-9)
    # several K along the curve: Theta of the fold against the polynomial's double root
    for i in np.linspace(0, len(fc.p1) - 1, 7).astype(int):
        b = 4 * abs(fc.states[i][0])**2                  # A = a e^{-i gamma} / 2, b = a^2
        Th, bb = _double_root(c, fc.p2[i], fc.p1[i], b)
        assert fc.p1[i] == pytest.approx(Th, abs=1e-11)
        assert b == pytest.approx(bb, rel=1e-8)
    # ... and against find_folds (the change of the number of roots) near the start
    # (points where one_dof's root finder works: its brentq rtol = 4e-16 is below what scipy
    # accepts, 4 eps, when a near-double root is bracketed)
    for i in (4, 20, 60):
        ff = find_folds(c.replace(K=fc.p2[i]), fc.p1[i] - 1e-5, fc.p1[i] + 1e-5, n=11)
        assert min(abs(np.array(ff) - fc.p1[i])) < 1e-12
    # the curve passes a cusp (minimum K) and comes back to K0 as the other fold
    k = int(np.argmin(fc.p2))
    assert 0 < k < len(fc.p2) - 1 and fc.p2[k] < 0.95 * K0
    back = slice(k, None)
    Th_back = np.interp(K0, fc.p2[back], fc.p1[back])
    assert Th_back == pytest.approx(folds[1].param, abs=1e-7)


@pytest.mark.parametrize("param2, scale", [("mu", -1.0), ("chi_l", 1.0)])
def test_fold_curves_in_mu_and_chi_l_solve_the_fold_conditions(param2, scale):
    c = dl.preset("paper-hardening", N=11)
    br = continuation(c, "Theta", 0.336, 0.345, ds=1e-2, A0="rest", max_points=300)
    f = br.folds[0]
    p20 = float(c.mu[c.N // 2]) if param2 == "mu" else float(c.chi_l[0])
    fc = fold_curve(c, f, ("Theta", param2), bounds2=sorted((p20, p20 * (1 + 0.1 * scale))), direction=1.0,
                    ds=1e-2, max_points=60)
    assert len(fc.p1) > 5 and np.all(fc.residual < 1e-9)
    sys = SteadySystem(c, ("Theta", param2))
    for i in range(0, len(fc.p1), 5):
        y = split_complex(fc.states[i])
        sv = np.linalg.svd(sys.J(y, [fc.p1[i], fc.p2[i]]), compute_uv=False)
        assert sv[-1] < 1e-9 * sv[0]                    # singular Jacobian: a fold ...
        # ... that continuation in Theta at that p2 finds
    i = len(fc.p1) // 2
    ch = sys.chain_at([fc.p1[i], fc.p2[i]])
    br2 = continuation(ch, "Theta", fc.p1[i] - 2e-4, fc.p1[i] + 2e-4, A0=fc.states[i], ds=1e-3)
    assert min(abs(s.param - fc.p1[i]) for s in br2.folds) < 1e-8


def test_hopf_curve_of_the_softening_chain():
    c = dl.preset("paper-softening")
    br = continuation(c, "Theta", 0.328, 0.3265, ds=1e-2)
    assert br.hopfs
    h = max(br.hopfs, key=lambda s: s.param)
    hc = hopf_curve(c, h, ("Theta", "K"), bounds2=(0.98 * c.K[0], 1.02 * c.K[0]), direction=1.0, ds=1e-2,
                    max_points=12)
    assert hc.p1[0] == pytest.approx(0.326955303, abs=1e-9)      # round 1's first Hopf point
    assert len(hc.p1) == 12 and np.all(np.diff(hc.p2) > 0) and np.all(hc.residual < 1e-9) and np.all(hc.omega > 0)
    sys = SteadySystem(c, ("Theta", "K"))
    for i in range(0, len(hc.p1), 4):
        lam = eigenvalues(sys.eq([hc.p1[i], hc.p2[i]]), hc.states[i])
        k = np.argmin(np.abs(lam - 1j * hc.omega[i]))
        assert abs(lam[k] - 1j * hc.omega[i]) < 1e-8


def test_validation():
    c = dl.preset("one-dof-hardening")
    with pytest.raises(ParameterError, match="params"):
        SteadySystem(c, ("Theta", "Theta"))
    with pytest.raises(ParameterError, match="param"):
        SteadySystem(c, ("Thetaa",))
