"""Periodic orbits of the full lattice continued in Theta by shooting (solvers/lattice_continuation.py).

Known answers: the monodromy matrix against a direct time integration of a perturbed orbit over
one period; the round-1 shooting (``solvers.shooting.periodic_orbit``, complex-step variational
equations) for the Floquet multipliers; the pitchfork of a symmetric 2-site lattice from its
antisymmetric Hill equation (derived below); the folds against the amplitude equations.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import duffing_lattice as dl
from duffing_lattice.params import ParameterError
from duffing_lattice.equations.lattice import Lattice
from duffing_lattice.solvers.bifurcation import mirror_map, parity
from duffing_lattice.solvers.continuation import continuation
from duffing_lattice.solvers.lattice_continuation import LatticeShooting, initial_orbit, lattice_branch
from duffing_lattice.solvers.palc import correct
from duffing_lattice.solvers.shooting import complex_step_jacobian, periodic_orbit

from conftest import random_chain


def _orbit(chain):
    sh = LatticeShooting(chain)
    x0 = np.concatenate([initial_orbit(chain), [chain.Theta]])
    e = np.zeros(x0.size)
    e[-1] = 1.0
    x, _, res = correct(sh.H, sh.Hx, x0, e, 0.0, tol=1e-10, step_tol=1e-8, max_iter=20)
    return sh, x, res


def test_lattice_jacobian_matches_complex_step(rng):
    c = random_chain(rng, N=7, alpha=2, boundary="fixed", chi_nl=True)
    sh = LatticeShooting(c)
    y = rng.normal(size=14)
    np.testing.assert_allclose(sh.jacobian(0.7, y), complex_step_jacobian(Lattice(c).rhs, 0.7, y), atol=1e-13)


def test_monodromy_propagates_a_small_perturbation():
    c = dl.preset("paper-hardening", N=5)
    sh, x, res = _orbit(c)
    assert res < 1e-10
    y0, Th = x[:-1], float(x[-1])
    fl = sh.flow(y0, Th)
    T = 2 * np.pi / Th
    lat = Lattice(c)
    d = np.random.default_rng(1).normal(size=10)
    errs = []
    for h in (1e-4, 5e-5):
        # the perturbed orbit by a direct (independent) scipy integration over one period
        yT = solve_ivp(lat.rhs, (0.0, T), y0 + h * d, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
        lin = fl.M @ (h * d)
        errs.append(np.max(np.abs(yT - fl.yT - lin)) / np.max(np.abs(lin)))
    assert errs[0] < 1e-3
    assert errs[0] / errs[1] == pytest.approx(2.0, rel=0.1)        # the remainder is O(h^2)
    # the Floquet multipliers agree with round 1's shooting (complex-step variational equations)
    orb = periodic_orbit(lat, y0)
    assert orb.converged
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(fl.M)), np.sort_complex(orb.floquet), atol=1e-8)
    # the Theta column of the shooting Jacobian against a central difference of H
    Hx, _ = sh.derivatives(x)
    h = 1e-6
    e = np.zeros(x.size)
    e[-1] = h
    np.testing.assert_allclose(Hx[:, -1], (sh.H(x + e) - sh.H(x - e)) / (2 * h), rtol=0, atol=1e-7 * np.max(np.abs(Hx[:, -1])))


@pytest.fixture(scope="module")
def hardening5():
    c = dl.preset("paper-hardening", N=5)
    return c, lattice_branch(c, 0.336, 0.345, ds=1e-2, ds_max=0.2)


def test_lattice_branch_folds_and_stability(hardening5):
    c, lb = hardening5
    assert lb.status == "completed" and np.all(lb.residual < 1e-9)
    folds = sorted(lb.folds, key=lambda s: -s.param)
    assert [s.kind for s in lb.special_points] == ["fold", "fold"]
    assert folds[0].param == pytest.approx(0.3416993940, abs=1e-9)
    assert folds[1].param == pytest.approx(0.3410641032, abs=1e-9)
    for f in folds:
        assert abs(f.multiplier - 1.0) < 1e-6
    # stable, unstable (one multiplier outside) between the folds, stable again
    i0, i1 = folds[0].index, folds[1].index
    assert np.all(lb.n_unstable[:i0 + 1] == 0) and np.all(lb.n_unstable[i0 + 1:i1 + 1] == 1)
    assert np.all(lb.n_unstable[i1 + 1:] == 0)
    # order 2 places the folds O(eps^2) from the lattice's, order 1 an order of magnitude worse
    for model, tol in (("order2", 3e-4), ("order1", 3e-3)):
        br = continuation(c, "Theta", 0.336, 0.345, model=model, ds=1e-2, A0="rest")
        up = max(br.folds, key=lambda s: s.param if model == "order2" else -abs(s.param - 0.3437)).param
        err = abs(up - folds[0].param)
        assert err < tol
        if model == "order2":
            err2 = err
    assert err2 < 0.2 * err
    # the 3 Theta amplitude at the impurity: the lattice's against 2 |A| of order 2 on the stable start
    br2 = continuation(c, "Theta", 0.336, 0.338, ds=1e-2, A0="rest")
    a2 = np.interp(0.337, br2.p, 2 * np.abs(br2.A_site))
    aL = np.interp(0.337, lb.Theta[:10], lb.amplitude3[:10])
    assert aL == pytest.approx(a2, rel=2e-2)


def test_pitchfork_of_a_symmetric_two_site_lattice():
    # u0 = u1 = u on the symmetric orbit: each site is a 1-DOF Duffing oscillator with
    # mu_eff = mu + chi (Delta{u}_0 = 2 u0 - u1 = u). An antisymmetric perturbation x = du0 = -du1
    # sees Delta{x}_0 = 3 x: it solves the Hill equation
    #     x'' + x + eps (2 zeta x' + 3 s u(t)^2 x + (mu + 3 chi) x) = 0,
    # and the pitchfork is where its 2 x 2 monodromy has the multiplier 1.
    chi, zeta, K, s, eps = 0.1, 0.3, 1.411, 1, 0.01
    c2 = dl.Chain(zeta_eps=zeta, mu=0.0, K=K, chi_l=(chi,), sign=s, eps=eps, Theta=0.336, N=2)
    lb = lattice_branch(c2, 0.336, 0.346, ds=1e-2, ds_max=0.2)
    bps = [p for p in lb.special_points if p.kind == "bp"]
    assert len(bps) == 2
    m = mirror_map(c2)
    one = dl.Chain(zeta_eps=zeta, mu=chi, K=K, sign=s, eps=eps, Theta=0.336, N=1)
    checked = []
    for bp in bps:
        i = bp.index
        # the critical Floquet vector is antisymmetric, the orbit symmetric
        sh = LatticeShooting(c2)
        J, _ = sh.derivatives(np.concatenate([lb.y0[i], [lb.Theta[i]]]))
        lam, V = np.linalg.eig(J[:, :4] + np.eye(4))
        k = int(np.argmin(np.abs(lam - 1.0)))
        assert parity(V[:, k].real, m) == pytest.approx(-1.0, abs=1e-9)
        assert parity(lb.y0[i], m) == pytest.approx(1.0, abs=1e-12)

        def hill(Th, y_guess=lb.y0[i][[0, 2]]):
            lat1 = Lattice(one.replace(Theta=Th))
            orb = periodic_orbit(lat1, y_guess)
            assert orb.converged
            T = 2 * np.pi / Th

            def var(t, z):
                u, v, x1, v1, x2, v2 = z
                acc = -u - eps * (2 * zeta * v + s * u**3 + chi * u) - K * np.cos(Th * t)
                a1 = -x1 - eps * (2 * zeta * v1 + 3 * s * u**2 * x1 + 3 * chi * x1)
                a2 = -x2 - eps * (2 * zeta * v2 + 3 * s * u**2 * x2 + 3 * chi * x2)
                return [v, acc, v1, a1, v2, a2]
            z = solve_ivp(var, (0, T), [orb.y0[0], orb.y0[1], 1, 0, 0, 1], method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
            Ma = np.array([[z[2], z[4]], [z[3], z[5]]])
            return float(np.linalg.det(Ma - np.eye(2)))

        if min(abs(f.param - bp.param) for f in lb.folds) < 1e-5:
            continue      # beside a fold the 1-DOF Newton below cannot tell the two close orbits apart
        checked.append(bp)
        lo, hi = bp.interval
        Th_bp = brentq(hill, lo - 2e-6, hi + 2e-6, xtol=1e-12)
        assert bp.interval[0] - 1e-9 <= Th_bp <= bp.interval[1] + 1e-9
        assert bp.param == pytest.approx(Th_bp, abs=5e-6)
    assert len(checked) == 1


def test_neimark_sacker_points_beside_the_hopf_points_of_order_two():
    # softening preset: order 2 loses stability at Hopf points 0.326955 and 0.326914 (round 1);
    # the lattice's periodic orbit at a complex pair of Floquet multipliers crossing |mu| = 1
    c = dl.preset("paper-softening")
    br = continuation(c, "Theta", 0.328, 0.3265, ds=1e-2, save_states=True)
    hopf = sorted((h.param for h in br.hopfs), reverse=True)[:2]
    lb = lattice_branch(c, 0.328, 0.3265, A0=br.states[0], ds=1e-2, ds_max=0.1)
    assert lb.status == "completed" and lb.n_unstable[0] == 0
    ns = sorted((s for s in lb.special_points if s.kind == "ns"), key=lambda s: -s.param)
    assert len(ns) >= 2 and not lb.folds
    for s, h in zip(ns[:2], hopf, strict=True):
        assert abs(s.param - h) < 3e-5
        assert s.interval[0] <= s.param <= s.interval[1]
        assert abs(abs(s.multiplier) - 1.0) < 2e-3 and abs(s.multiplier.imag) > 0.01
    i = ns[0].index
    assert lb.n_unstable[i] == 0 and lb.n_unstable[i + 1] == 2     # a complex pair leaves the unit circle


def test_validation():
    c = dl.preset("paper-hardening", N=5)
    with pytest.raises(ParameterError, match="stop"):
        lattice_branch(c, 0.336, 0.336)
