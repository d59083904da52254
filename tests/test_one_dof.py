"""The isolated oscillator in the superharmonic regime (paper Section 3, Fig. "1DOF").

Independent checks of ``duffing_lattice.analysis.one_dof``:

(a) V..Z and sin/cos(gamma) against the paper's table "auxiliares_sen_coseno" typed anew in
    SymPy here (not calling the module);
(b) every root makes the order-2 reduced equation (Eq. "soliton", N = 1) stationary;
(c) the number of steady states changes at folds;
(d) stability of the branches, checked against a time integration of the reduced equation;
(e) Theta = 1 and 3 raise;
plus the numerical validation of Fig. "1DOF" against the full 1-DOF equation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from duffing_lattice import ParameterError, preset
from duffing_lattice.analysis import one_dof as od
from duffing_lattice.equations.amplitude import AmplitudeEquation

HARD = "one-dof-hardening"
SOFT = "one-dof-softening"
A_PHYS = 5.0   # eps a^2 = 0.25: excludes the a ~ 23 roots of the truncated hardening equation


# --- (a) the table, typed anew ---------------------------------------------------------------
a_, L_, z_, T_, s_, e_, g_ = sp.symbols("a Lambda zeta Theta sigma eps s", real=True)

SYM = {
    "V": a_ * e_ * z_ * (g_ * 3 * a_**2 * e_ - 8) / 8,
    "W": (3 * L_**5 * e_**2 * (T_**2 - 7) / (2 * (T_**2 - 1))
          + 3 * L_**3 * e_**2 * a_**2 * (T_**2 - 19) / (8 * (T_**2 - 1))
          + g_ * L_**3 * (e_**2 * s_ - 2 * e_) / 2),
    "X": g_ * L_**3 * e_**2 * z_ * (-T_**2 - 12 * T_ + 1) / (2 * (T_**2 - 1)),
    "Y": -3 * a_**2 * L_**3 * e_**2 * (T_**2 - 3 * T_ + 18) / (16 * T_ * (T_ - 3)),
    "Z": (sp.Rational(15, 256) * a_**5 * e_**2
          + g_ * 3 * e_ * a_ * (-a_**2 - 8 * L_**2) / 8
          + 9 * e_**2 * a_**3 * L_**2 * (T_**4 - 22 * T_**2 + 69) / (8 * (T_**2 - 9) * (T_**2 - 1))
          + 9 * e_**2 * a_ * L_**4 * (2 * T_**2 - 11) / (4 * (T_**2 - 1))
          + e_**2 * z_**2 * a_ / 2),
}
_den = SYM["W"] ** 2 + SYM["X"] ** 2 - SYM["Y"] ** 2
SYM["sin"] = (SYM["Z"] * SYM["X"] - SYM["V"] * SYM["W"] - SYM["V"] * SYM["Y"]
              + SYM["X"] * a_ * e_ * s_) / _den
SYM["cos"] = (-SYM["V"] * SYM["X"] - (SYM["Z"] + a_ * e_ * s_) * (SYM["W"] - SYM["Y"])) / _den
FUNCS = {"V": od.V, "W": od.W, "X": od.X, "Y": od.Y, "Z": od.Z,
         "sin": od.sin_gamma, "cos": od.cos_gamma}


@pytest.mark.parametrize("name", list(SYM))
def test_table_against_independent_sympy(name):
    rng = np.random.default_rng(1234)
    for _ in range(40):
        p = dict(a=rng.uniform(0.02, 4.0), Lambda=rng.uniform(-2.0, 2.0), zeta_eps=rng.uniform(0.0, 1.0),
                 Theta=rng.uniform(0.15, 0.6), sigma=rng.uniform(-10.0, 10.0), eps=rng.uniform(1e-3, 0.2),
                 sign=int(rng.choice([-1, 1])))
        subs = {a_: p["a"], L_: p["Lambda"], z_: p["zeta_eps"], T_: p["Theta"], s_: p["sigma"],
                e_: p["eps"], g_: p["sign"]}
        ref = float(sp.N(SYM[name].subs(subs), 30))
        got = FUNCS[name](p["a"], p["Lambda"], p["zeta_eps"], p["Theta"], p["sigma"], p["eps"], p["sign"])
        assert got == pytest.approx(ref, rel=1e-10, abs=1e-14 * (1 + abs(ref))), (name, p)


def test_amplitude_polynomial_matches_identity():
    """P(b) = b (S^2 + C^2) - D^2 equals den^2 (sin^2 + cos^2 - 1) of the SymPy table."""
    Th, eps, zeta, s, Lam = 0.3371, 0.02, 0.4, -1, -0.6
    sigma = (3 * Th - 1) / eps
    P = od.amplitude_polynomial(Lam, zeta, Th, sigma, eps, s)
    assert P.degree() == 7
    sub = {L_: Lam, z_: zeta, T_: Th, s_: sigma, e_: eps, g_: s}
    expr = sp.lambdify(a_, ((SYM["sin"] ** 2 + SYM["cos"] ** 2 - 1) * _den**2).subs(sub))
    for a in (0.1, 0.7, 1.9, 6.0):
        assert P(a * a) == pytest.approx(float(expr(a)), rel=1e-9)


def _independent_count(chain, a_lo=1e-4, a_hi=A_PHYS, n=400_000):
    """Sign changes of num_sin^2 + num_cos^2 - den^2 (SymPy table, no poles) on a log grid of a."""
    sub = {L_: float(chain.Lambda[0]), z_: float(chain.zeta_eps[0]), T_: chain.Theta,
           s_: chain.sigma, e_: chain.eps, g_: chain.sign}
    ns = (SYM["Z"] * SYM["X"] - SYM["V"] * SYM["W"] - SYM["V"] * SYM["Y"] + SYM["X"] * a_ * e_ * s_)
    nc = (-SYM["V"] * SYM["X"] - (SYM["Z"] + a_ * e_ * s_) * (SYM["W"] - SYM["Y"]))
    f = sp.lambdify(a_, (ns**2 + nc**2 - _den**2).subs(sub), "numpy")
    a = np.geomspace(a_lo, a_hi, n)
    v = f(a)
    return int(np.count_nonzero(np.sign(v[1:]) != np.sign(v[:-1])))


@pytest.mark.parametrize("name,Theta,F", [(HARD, 0.336, None), (HARD, 0.34145, None), (HARD, 0.36, None),
                                          (SOFT, 0.33, None), (SOFT, 0.322, 700.0)])
def test_no_root_missed(name, Theta, F):
    chain = preset(name, Theta=Theta) if F is None else preset(name, Theta=Theta, F=F)
    a, _ = od.response_roots(chain, a_max=A_PHYS)
    assert a.size == _independent_count(chain)


# --- (b) stationarity of the reduced equation ------------------------------------------------
@pytest.mark.parametrize("name,F,lo,hi", [(HARD, None, 0.30, 0.37), (SOFT, None, 0.30, 0.37),
                                          (SOFT, 700.0, 0.31, 0.33)])
def test_roots_make_order2_equation_stationary(name, F, lo, hi):
    base = preset(name) if F is None else preset(name, F=F)
    grid = np.concatenate([np.linspace(lo, hi, 41), [0.34140, 0.34145, 0.3415, 0.322]])
    fr = od.frequency_response(base, grid)
    checked = 0
    for i, j in zip(*np.nonzero(fr.valid), strict=True):
        chain = base.replace(Theta=float(fr.Theta[i]))
        a, g = fr.a[i, j], fr.gamma[i, j]
        A = np.array([0.5 * a * np.exp(-1j * g)])
        G = AmplitudeEquation(chain, order=2).G(A)[0]
        if a <= A_PHYS:
            assert abs(G) < 1e-9, (fr.Theta[i], a, abs(G))
        else:   # a ~ 23: terms of size eps^2 a^5 ~ 1e2; require relative stationarity
            scale = chain.eps**2 * 15 / 8 * abs(A[0]) ** 5
            assert abs(G) < 1e-10 * scale, (fr.Theta[i], a, abs(G))
        # and the phase really is atan2 of Eqs. "seno_fase"/"coseno_fase"
        args = (a, float(chain.Lambda[0]), float(chain.zeta_eps[0]), chain.Theta, chain.sigma,
                chain.eps, chain.sign)
        tol = 1e-9 if a <= A_PHYS else 1e-7   # cancellation in the table's sums at a ~ 23
        assert math.sin(g) == pytest.approx(od.sin_gamma(*args), abs=tol)
        assert math.cos(g) == pytest.approx(od.cos_gamma(*args), abs=tol)
        checked += 1
    assert checked >= grid.size


# --- (c) folds -------------------------------------------------------------------------------
def test_hardening_preset_has_three_states_between_folds():
    base = preset(HARD)
    n = {Th: od.response_roots(base.replace(Theta=Th), a_max=A_PHYS)[0].size
         for Th in (0.3400, 0.3413, 0.34140, 0.34145, 0.34150, 0.3416, 0.3450)}
    assert n == {0.3400: 1, 0.3413: 1, 0.34140: 3, 0.34145: 3, 0.34150: 3, 0.3416: 1, 0.3450: 1}
    folds = od.find_folds(base, 0.340, 0.343, n=301, a_max=A_PHYS)
    assert len(folds) == 2
    assert folds[0] == pytest.approx(0.3413792, abs=2e-7)
    assert folds[1] == pytest.approx(0.3415187, abs=2e-7)
    # with every root kept, the two a ~ 23 roots of the truncated equation are added
    assert od.response_roots(base.replace(Theta=0.34145))[0].size == 5
    assert od.response_roots(base.replace(Theta=0.336))[0].size == 3


def test_softening_folds_with_stronger_forcing():
    # the softening preset (F = 400) is single-valued; at the hardening forcing F = 700 it folds
    assert od.find_folds(preset(SOFT), 0.30, 0.37, n=701, a_max=A_PHYS) == []
    folds = od.find_folds(preset(SOFT, F=700.0), 0.318, 0.326, n=161, a_max=A_PHYS)
    assert len(folds) == 2
    assert folds[0] == pytest.approx(0.320886, abs=2e-6)
    assert folds[1] == pytest.approx(0.323743, abs=2e-6)


def test_frequency_response_structure_and_branches():
    fr = od.frequency_response(HARD, np.linspace(0.3410, 0.3420, 101), a_max=A_PHYS)
    assert fr.a.shape == (101, 3) and fr.gamma.shape == (101, 3)
    assert set(fr.n_roots.tolist()) == {1, 3}
    assert np.all(np.isnan(fr.a[fr.n_roots == 1, 1:]))
    assert np.all(np.diff(fr.a[fr.n_roots == 3], axis=1) > 0)      # sorted by a
    assert [f[2:] for f in fr.fold_intervals()] == [(1, 3), (3, 1)]
    # continuation: the resonant branch (0) ends at the upper fold, the lower one (1) is born
    # at the first fold and continues; the middle one (2) lives between the folds only
    br = fr.branches()
    assert sorted(br) == [0, 1, 2]
    assert br[0]["Theta"].max() < 0.34152 < br[1]["Theta"].max()
    assert br[1]["Theta"].min() > 0.34137 and br[2]["Theta"].min() > 0.34137
    assert br[2]["Theta"].max() < 0.34152
    # between the folds the middle branch lies between the other two
    both = np.intersect1d(br[0]["Theta"], br[2]["Theta"])
    assert both.size > 0
    for Th in both:
        a0, a1, a2 = (br[k]["a"][br[k]["Theta"] == Th][0] for k in (0, 1, 2))
        assert a1 < a2 < a0
    rec = fr.records()
    assert len(rec) == int(fr.n_roots.sum())
    assert {"Theta", "a", "gamma", "u_amplitude", "stable", "branch"} <= set(rec[0])


def test_accepts_physical_parameters_and_chain():
    from duffing_lattice.cases import case_to_physical, preset_case
    phys = case_to_physical(preset_case(HARD))
    f1 = od.frequency_response(phys, [0.336], a_max=A_PHYS)
    f2 = od.frequency_response(preset(HARD), [0.336], a_max=A_PHYS)
    np.testing.assert_allclose(f1.a, f2.a, rtol=1e-12)
    with pytest.raises(ParameterError, match="N"):
        od.frequency_response(preset("paper-hardening"), [0.336])


# --- (d) stability ---------------------------------------------------------------------------
def test_middle_branch_unstable_outer_stable():
    for base, Th in ((preset(HARD), 0.34145), (preset(SOFT, F=700.0), 0.322)):
        fr = od.frequency_response(base, [Th], a_max=A_PHYS)
        assert fr.n_roots[0] == 3
        assert fr.stable[0].tolist() == [True, False, True]
        ev = fr.eigenvalues[0, 1]
        # a saddle: real eigenvalues of opposite sign
        assert np.all(np.abs(ev.imag) < 1e-12) and ev.real.min() < 0 < ev.real.max()
    # away from folds the single state is stable (hardening and softening presets)
    for name in (HARD, SOFT):
        fr = od.frequency_response(name, np.linspace(0.30, 0.37, 15), a_max=A_PHYS)
        single = fr.n_roots == 1
        assert np.all(fr.stable[single, 0])


def _reduced_trajectory(chain, A0, t_end):
    eq = AmplitudeEquation(chain, order=2)
    sol = solve_ivp(eq.rhs, (0.0, t_end), [A0.real, A0.imag], method="DOP853", rtol=1e-10, atol=1e-12)
    return sol.y[0, -1] + 1j * sol.y[1, -1]


def test_stability_flags_agree_with_time_integration():
    """Perturbed stable states return; the saddle's perturbation along its unstable
    eigenvector leaves it (order-2 reduced equation integrated in time)."""
    chain = preset(HARD, Theta=0.34145)
    fr = od.frequency_response(chain, [chain.Theta], a_max=A_PHYS)
    states = [0.5 * fr.a[0, j] * np.exp(-1j * fr.gamma[0, j]) for j in range(3)]
    for j in (0, 2):
        end = _reduced_trajectory(chain, states[j] * (1 + 1e-3), 20_000.0)
        assert abs(end - states[j]) < 1e-5
    J = od.finite_difference_jacobian(chain, fr.a[0, 1], fr.gamma[0, 1])
    w, vecs = np.linalg.eig(J)
    vu = vecs[:, np.argmax(w.real)].real
    for sgn in (+1, -1):
        A0 = states[1] + sgn * 1e-4 * (vu[0] + 1j * vu[1])
        end = _reduced_trajectory(chain, A0, 20_000.0)
        # it lands on one of the two stable states, not back on the saddle
        d = [abs(end - states[k]) for k in range(3)]
        assert min(d[0], d[2]) < 1e-5 and d[1] > 1e-2


# --- (e) singular frequencies ----------------------------------------------------------------
@pytest.mark.parametrize("Th", [1.0, 3.0])
def test_singular_Theta_raises(Th):
    with pytest.raises(ParameterError, match="Theta") as info:
        od.frequency_response(preset(HARD), [0.33, Th])
    assert any(name == "Theta" for name, _ in info.value.problems)


# --- displacement amplitude ------------------------------------------------------------------
def test_displacement_amplitude_is_max_over_period():
    c = preset(HARD, Theta=0.336)
    a, g = od.response_roots(c, a_max=A_PHYS)
    Lam, zeta = float(c.Lambda[0]), float(c.zeta_eps[0])
    got = od.displacement_amplitude(a, g, Lam, zeta, c.Theta, c.eps, c.sign, n_grid=64)
    t = np.linspace(0, 2 * np.pi / c.Theta, 2_000_001)
    # Eq. "solu_1DOF" written out here, Pi's of table "tabela Ec" inline, mu = 0
    d = c.Theta**2 - 1
    pi1 = 3 * a[0] * Lam**2 * np.sin(g[0]) / (4 * c.Theta * (c.Theta - 1)) - 4 * c.Theta * Lam * zeta / d
    pi2 = 3 * a[0] * Lam**2 * np.cos(g[0]) / (4 * c.Theta * (c.Theta - 1)) + 3 * Lam * (a[0]**2 + 2 * Lam**2) / d
    u = (a[0] * np.cos(3 * c.Theta * t - g[0]) + (2 * Lam + c.eps * pi2) * np.cos(c.Theta * t)
         + c.eps * pi1 * np.sin(c.Theta * t))
    assert got[0] == pytest.approx(np.abs(u).max(), rel=1e-10)
    y0 = od.analytic_initial_state(c, a[0], g[0])
    assert y0[0] == pytest.approx(u[0], rel=1e-12)
    assert y0[1] == pytest.approx((u[1] - u[0]) / (t[1] - t[0]), rel=1e-4)


# --- numerical validation, Fig. "1DOF" ---------------------------------------------------------
def test_validation_against_full_equation_hardening():
    """Three stable points of the hardening preset: the analytic max|u| of Eq. "solu_1DOF"
    against LSODA integration of the full 1-DOF equation (500 cycles, 200 discarded) through the
    package's reference path (``solvers.run.simulate``, scipy backend).

    Measured: rel. errors 5.3e-4 (Theta = 0.33), 2.7e-3 (0.336), 5.5e-3 (0.345). The
    approximation neglects O(eps^2) terms and the non-resonant harmonics (5 Theta, 7 Theta, ...)
    of u1; with eps = 0.01 a few-percent tolerance is the O(eps) scale, 2 % is used.
    """
    pts = od.validate_points(preset(HARD), [0.33, 0.336, 0.345], which="stable", a_max=A_PHYS)
    assert len(pts) == 3
    for p in pts:
        assert p.success and p.stable
        assert abs(p.rel_error) < 0.02, (p.Theta, p.u_analytic, p.u_numeric)
    errs = [abs(p.rel_error) for p in pts]
    assert max(errs) > 1e-5    # a real comparison, not the analytic value echoed back
    # The round-1 measurement (scipy solve_ivp, LSODA, rtol 1e-6, atol 1e-8; docstring of
    # validate_points): the reference path of the package must give the same errors.
    assert errs == pytest.approx([5.3e-4, 2.7e-3, 5.5e-3], rel=0.05)
    assert all(p.status == "converged" for p in pts)


def test_validate_points_rejects_bad_selector():
    with pytest.raises(ParameterError, match="which"):
        od.validate_points(preset(HARD), [0.336], which="middle")


def test_close_real_roots_returned_as_a_complex_pair_are_bracketed():
    """P(b) = (b - 3)^2 (b s^2 - (b - 1)^2) has the roots 1 -+ s (1 + O(s)); at s = 1e-8 numpy
    returns them as a complex pair 1 +- 7.6e-8 i, and the bracketing path must find both (its
    brentq call once asked for rtol below scipy's floor and raised ValueError)."""
    from numpy.polynomial import Polynomial

    from duffing_lattice.analysis import one_dof as od

    s = 1e-8
    q, d = Polynomial([-3.0, 1.0]), Polynomial([-1.0, 1.0])
    pc = od._Pieces(v=Polynomial([-s]), z=Polynomial([0.0]), W=(q + d) / 2, Y=(q - d) / 2, X=0.0)
    P = Polynomial([0.0, 1.0]) * (pc.S**2 + pc.C**2) - pc.D**2
    assert any(abs(r.imag) > 1e-9 and abs(r - 1.0) < 1e-6 for r in P.roots())     # the pair is complex
    exact = 1.0 + s * s / 2 + np.array([-1.0, 1.0]) * s * np.sqrt(1.0 + s * s / 4)
    got = np.sort(od._real_positive_roots(pc))
    np.testing.assert_allclose(got[:2], exact, rtol=0, atol=1e-15)
