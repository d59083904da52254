"""Amplitude equations (Eqs. "Seculares_1", "soliton"), reconstruction, E_c, steady states."""

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import duffing_lattice as dl
from duffing_lattice.equations import amplitude as am
from duffing_lattice.equations import reconstruct as rc
from duffing_lattice.equations.amplitude import AmplitudeEquation
from duffing_lattice.equations.lattice import Lattice
from duffing_lattice.solvers.newton import newton_steady
from duffing_lattice.solvers.shooting import orbit_harmonics, periodic_orbit
from duffing_lattice.solvers.steady import classify_late

from conftest import random_chain


def nb(X, m, boundary):
    """X at site m with the boundary rule, typed independently of equations/coupling.py."""
    N = len(X)
    if 0 <= m < N:
        return X[m]
    if boundary == "periodic":
        return X[m % N]
    return None  # outside: fixed -> 0, free -> no spring


def delta_loop(X, n, k, boundary):
    out = 0
    for m in (n + k, n - k):
        x = nb(X, m, boundary)
        if x is None:
            out += X[n] if boundary == "fixed" else 0
        else:
            out += X[n] - x
    return out


def rand_complex(rng, N):
    return rng.normal(size=N) * 0.5 + 1j * rng.normal(size=N) * 0.5


@pytest.mark.parametrize("boundary", ["fixed", "free", "periodic"])
@pytest.mark.parametrize("sign", [1, -1])
def test_G1_is_the_discrete_damped_driven_nls(boundary, sign, rng):
    c = random_chain(rng, N=9, alpha=3, boundary=boundary, sign=sign)
    A = rand_complex(rng, c.N)
    eq = AmplitudeEquation(c, order=1)
    Lam, s = c.Lambda, c.sign
    want = np.array([
        s * Lam[n]**3 + s * 3 * abs(A[n])**2 * A[n]
        + (s * 6 * Lam[n]**2 + 2j * c.zeta_eps[n] + c.mu[n] - 2 * c.sigma) * A[n]
        + sum(c.chi_l[k - 1] * delta_loop(A, n, k, boundary) for k in range(1, c.alpha + 1))
        for n in range(c.N)])
    np.testing.assert_allclose(eq.G(A), c.eps * want, rtol=1e-13)
    # 2 i dA/dt + G = 0 in the real layout.
    y = np.concatenate([A.real, A.imag])
    dA = eq.rhs(0.0, y)
    np.testing.assert_allclose(2j * (dA[:9] + 1j * dA[9:]) + eq.G(A), 0, atol=1e-15)


def test_dropping_eps2_terms_gives_order_one(rng):
    c = random_chain(rng, N=7, alpha=2, boundary="fixed")
    A = rand_complex(rng, 7)
    o1, o2 = AmplitudeEquation(c, 1), AmplitudeEquation(c, 2, terms="paper")
    Lam, mu, z = c.Lambda, c.mu, c.zeta_eps
    G2 = am.G2(A, c, Lam, mu, z)
    assert np.max(np.abs(G2)) > 1.0  # the eps^2 part is not trivially small
    np.testing.assert_allclose(o2.G(A) - c.eps**2 * G2, o1.G(A), rtol=1e-12, atol=1e-15)


# --- coefficients against SymPy evaluations of the printed tables, typed anew --------------------
Lm, m_, z_, Th, sg, s_, a_, g_ = sp.symbols("Lambda mu zeta Theta sigma s a gamma", real=True)
TABLE = {
    "L1": 3 * Lm**3 * (Th**2 - 3 * Th + 18) / (4 * Th * (Th - 3)),
    "L2": -3 * Lm**5 * (Th**2 - 7) / (2 * (Th**2 - 1)) + s_ * (
        sp.I * Lm**3 * z_ * (Th**2 + 12 * Th - 1) / (2 * (Th**2 - 1)) - Lm**3 * sg / 2
        - Lm**3 * m_ * (Th**2 - 13) / (4 * (Th**2 - 1))),
    "L3": -3 * Lm**3 * (Th**2 - 19) / (2 * (Th**2 - 1)),
    "L4": s_ * 3 * Lm**2 * m_ * (5 - Th**2) / (Th**2 - 1) - 9 * Lm**4 * (2 * Th**2 - 11) / (2 * (Th**2 - 1))
    - z_**2 - m_**2 / 4,
    "L5": -9 * Lm**2 * (Th**4 - 22 * Th**2 + 69) / ((Th**2 - 9) * (Th**2 - 1)) + s_ * (-3 * sp.I * z_ - 3 * m_ / 2),
    "Pi_1": s_ * 3 * a_ * Lm**2 * sp.sin(g_) / (4 * Th * (Th - 1)) - 4 * Th * Lm * z_ / (Th**2 - 1),
    "Pi_2": s_ * 3 * a_ * Lm**2 * sp.cos(g_) / (4 * Th * (Th - 1))
    + (s_ * 3 * Lm * (a_**2 + 2 * Lm**2) + 2 * Lm * m_) / (Th**2 - 1),
}


@pytest.mark.parametrize("trial", range(5))
def test_coefficients_match_the_printed_tables(trial):
    rng = np.random.default_rng(100 + trial)
    vals = {Lm: rng.uniform(-1.5, 1.5), m_: rng.uniform(-6, 6), z_: rng.uniform(0, 1), Th: rng.uniform(0.2, 0.6),
            sg: rng.uniform(-8, 8), s_: rng.choice([-1, 1]), a_: rng.uniform(0, 3), g_: rng.uniform(-3, 3)}
    L, mu, z, T, sigma, s, a, g = (float(vals[k]) for k in (Lm, m_, z_, Th, sg, s_, a_, g_))
    got = {"L1": am.L1(L, T), "L2": am.L2(L, mu, z, T, sigma, s), "L3": am.L3(L, T),
           "L4": am.L4(L, mu, z, T, s), "L5": am.L5(L, mu, z, T, s),
           "Pi_1": rc.Pi_1(a, g, L, z, T, s), "Pi_2": rc.Pi_2(a, g, L, mu, T, s)}
    for name, expr in TABLE.items():
        want = complex(expr.subs(vals).evalf(30))
        assert got[name] == pytest.approx(want, rel=1e-12, abs=1e-14), name


@pytest.mark.parametrize("boundary", ["fixed", "free", "periodic"])
def test_coupling_functions_match_explicit_sums(boundary, rng):
    c = random_chain(rng, N=10, alpha=3, boundary=boundary, sign=-1)
    A = rand_complex(rng, c.N)
    Lam, mu, s, chi, chinl = c.Lambda, c.mu, c.sign, c.chi_l, c.chi_nl
    absA2 = np.abs(A)**2
    Ac, AA = A.conj(), A * absA2
    muA = mu * A
    want_l, want_ll, want_nl = [], [], []
    for n in range(c.N):
        fl = 0
        for k in range(1, 4):
            dA = delta_loop(A, n, k, boundary)
            fl += chi[k - 1] * (s * (3 * A[n]**2 * delta_loop(Ac, n, k, boundary) / 4 - 3 * delta_loop(AA, n, k, boundary) / 4
                                     - 3 * absA2[n] * dA / 2 - 3 * Lam[n]**2 * dA)
                                - mu[n] * dA / 4 - delta_loop(muA, n, k, boundary) / 4)
        want_l.append(fl)
        fll = 0
        for k in range(1, 4):
            for j in range(1, 4):
                d = lambda q: 0 if q == 0 else delta_loop(A, n, q, boundary)  # noqa: E731, B023
                fll += chi[k - 1] * chi[j - 1] * (d(abs(k - j)) / 4 + d(k + j) / 4 - d(j) / 2 - d(k) / 2)
        want_ll.append(fll)
        fnl = 0
        for k in range(1, 4):
            for m in (n + k, n - k):
                x = nb(A, m, boundary)
                if x is None:
                    if boundary == "free":
                        continue
                    x = 0
                D = A[n] - x
                fnl += chinl[k - 1] * 3 * D**2 * np.conj(D)
        want_nl.append(fnl)
    np.testing.assert_allclose(am.F_chi_l(A, Lam, mu, chi, s, boundary), want_l, rtol=1e-12)
    np.testing.assert_allclose(am.F_chi_l_chi_l(A, chi, boundary), want_ll, rtol=1e-12)
    np.testing.assert_allclose(am.F_chi_nl(A, chinl, boundary), want_nl, rtol=1e-12)


def test_batched_rhs_equals_single_rhs(rng):
    c = random_chain(rng, N=6, alpha=2, boundary="fixed")
    eq = AmplitudeEquation(c, 2)
    Y = rng.normal(size=(12, 5))
    out = eq.rhs(0.0, Y)
    for b in range(5):
        np.testing.assert_allclose(out[:, b], eq.rhs(0.0, Y[:, b]), rtol=1e-14)


# --- reconstruction and E_c -----------------------------------------------------------------
def test_rest_state_is_the_lattice_at_rest(hardening):
    A0 = am.rest_amplitude(hardening)
    co = rc.harmonics(A0, hardening, order=0)
    u0 = rc.evaluate(co, hardening.Theta, np.array([0.0]))[:, 0]
    v0 = sum(np.real(1j * h * hardening.Theta * ch) for h, ch in co.items())
    np.testing.assert_allclose(u0, 0.0, atol=1e-15)
    np.testing.assert_allclose(v0, 0.0, atol=1e-15)
    assert np.all(np.abs(A0) > 0.7)  # not A = 0


def test_kinetic_energy_equals_quadrature_of_reconstructed_velocity(hardening, rng):
    A = 0.6 * rand_complex(rng, hardening.N)
    co = rc.harmonics(A, hardening, order=1)
    T = 2 * np.pi / hardening.Theta
    t = np.linspace(0, T, 4001)
    du = sum(np.real(np.multiply.outer(1j * h * hardening.Theta * ch, np.exp(1j * h * hardening.Theta * t)))
             for h, ch in co.items())
    Ec_num = np.trapezoid(du**2, t, axis=1)
    np.testing.assert_allclose(rc.kinetic_energy(A, hardening), Ec_num, rtol=1e-10)


def test_amplitude_of_a_pure_cosine():
    co = {1: np.array([2.0 + 0j]), 3: np.array([0j])}
    assert rc.amplitude(co, 0.3)[0] == pytest.approx(2.0, rel=1e-12)
    co = {1: np.array([1.0 + 0j]), 3: np.array([1.0 + 0j])}  # cos x + cos 3x peaks at 2 at x = 0
    assert rc.amplitude(co, 0.3)[0] == pytest.approx(2.0, rel=1e-9)


# --- the decisive test: order of accuracy against the exact periodic orbit ------------------
def _errors(sign, sigma, K, epss):
    errs = {1: [], 2: []}
    for eps in epss:
        c = dl.Chain(zeta_eps=0.3, mu=0.0, K=K, sign=sign, eps=eps, Theta=(1 + eps * sigma) / 3)
        A = {}
        for o in (1, 2):
            s = dl.steady_state(c, f"order{o}", t_max=60 / eps)
            assert s.status == "converged"
            nr = newton_steady(AmplitudeEquation(c, o), A0=s.A)
            assert nr.converged
            A[o] = nr.A[0]
        co = rc.harmonics(np.array([A[2]]), c, order=1, nrt=True)
        y0 = np.array([sum(np.real(v) for v in co.values())[0],
                       sum(np.real(1j * h * c.Theta * v) for h, v in co.items())[0]])
        L = Lattice(c)
        orb = periodic_orbit(L, y0)
        assert orb.converged and orb.stable
        c3 = orbit_harmonics(L, orb.y0)[3][0]
        for o in (1, 2):
            errs[o].append(abs(c3 - 2 * A[o]))
    return {o: np.polyfit(np.log(epss), np.log(e), 1)[0] for o, e in errs.items()}, errs


@pytest.mark.parametrize("sign, sigma, K", [(1, 0.8, 1.411), (-1, -3.0, 1.0)])
def test_order_of_accuracy_one_dof(sign, sigma, K):
    slopes, errs = _errors(sign, sigma, K, [0.008, 0.004, 0.002, 0.001])
    assert slopes[1] == pytest.approx(1.0, abs=0.3)
    assert slopes[2] == pytest.approx(2.0, abs=0.3)
    assert errs[2][-1] < 0.05 * errs[1][-1]


@pytest.fixture(scope="module")
def lattice_runs():
    return {name: dl.simulate(dl.preset(name)) for name in ("paper-hardening", "paper-softening")}


def test_order1_hardening_chain_agrees_with_lattice_within_O_eps(lattice_runs, hardening):
    a3 = np.abs(lattice_runs["paper-hardening"].harmonics[3])
    s1 = dl.steady_state(hardening, "order1")
    s2 = dl.steady_state(hardening, "order2")
    assert s1.converged and s2.converged
    err1 = np.max(np.abs(2 * s1.A_abs - a3))
    err2 = np.max(np.abs(2 * s2.A_abs - a3))
    # The 1-DOF test measures |c3 - 2 A1| ~ 1.1 eps (hardening, sigma = 0.8): allow 3x that.
    assert err1 < 3 * 1.14 * hardening.eps
    assert err2 < err1


def test_softening_needs_order_two(lattice_runs, softening):
    a3c = np.abs(lattice_runs["paper-softening"].harmonics[3][20]) / 2
    s1 = dl.steady_state(softening, "order1")
    s2 = dl.steady_state(softening, "order2")
    assert a3c > 1.0                          # the lattice localizes strongly at the impurity
    assert s1.A_abs[20] < 0.2 * a3c           # order 1 misses it
    assert s2.A_abs[20] == pytest.approx(a3c, rel=0.05)  # order 2 finds it


def test_rest_and_zero_initial_states_can_end_apart():
    c = dl.preset("paper-softening").replace(Theta=0.318)
    rest = dl.steady_state(c, A0="rest")
    zero = dl.steady_state(c, A0="zero")
    assert rest.converged and zero.converged
    assert rest.A_abs[20] > 4 * zero.A_abs[20]


# --- statuses on cases whose behaviour is known by construction ------------------------------
def test_weakly_forced_damped_case_converges_to_the_linear_answer(hardening):
    c = hardening.replace(K=0.02, mu=0.0, boundary="periodic")
    # The paper's thresholds are absolute: A ~ 1e-6 here meets them almost at once.
    assert dl.steady_state(c, "order1", A0="zero").t_end < 100
    tight = dl.solvers.steady.SteadyCriterion(tol_d1=1e-14, tol_d2=1e-15)
    s = dl.steady_state(c, "order1", A0="zero", criterion=tight, t_max=2e4, rtol=1e-9, atol=1e-16)
    assert s.status == "converged" and s.t_end > 1000
    # Linear limit of G1 = 0 for a uniform periodic chain: A = -Lambda^3 / (6 Lambda^2 + 2 i zeta - 2 sigma).
    L = c.Lambda[20]
    want = -L**3 / (6 * L**2 + 2j * 0.3 - 2 * c.sigma)
    # |dA/dt| < 1e-14 with decay rate eps zeta = 3e-3 leaves |A - A*| ~ 3e-12, i.e. 1e-5 relative.
    np.testing.assert_allclose(s.A, want, rtol=2e-5)


def _sample(fun, y0, t_end, t_late, n):
    t = np.linspace(t_late, t_end, n)
    sol = solve_ivp(fun, (0, t_end), y0, method="DOP853", rtol=1e-9, atol=1e-11, t_eval=t)
    return sol.y


def test_classify_limit_cycle_chaos_and_settling():
    vdp = lambda t, y: [y[1], 2.0 * (1 - y[0]**2) * y[1] - y[0]]  # noqa: E731  stable limit cycle
    Y = _sample(vdp, [0.1, 0.0], 300, 150, 6000)
    assert classify_late(Y[0]**2 + Y[1]**2) == "periodic"
    ueda = lambda t, y: [y[1], -0.05 * y[1] - y[0]**3 + 7.5 * np.cos(t)]  # noqa: E731  Ueda's chaos
    Y = _sample(ueda, [3.0, 0.0], 1500, 500, 20000)
    assert classify_late(Y[0]**2 + Y[1]**2) == "irregular"
    decay = lambda t, y: [y[1], -0.02 * y[1] - y[0]]  # noqa: E731
    Y = _sample(decay, [1.0, 0.0], 300, 100, 4000)
    assert classify_late(Y[0]**2 + Y[1]**2 + 0.3 * Y[0]) == "not_converged"


def test_paper_appendix_labels(softening):
    """Fig. "Timeevo": converged at 0.322, periodic at 0.324, irregular at 0.326."""
    labels = {Th: dl.steady_state(softening.replace(Theta=Th), t_max=2e4).status for Th in (0.322, 0.324, 0.326)}
    assert labels == {0.322: "converged", 0.324: "periodic", 0.326: "irregular"}


def test_softening_escape_is_diverged(softening):
    big = softening.replace(K=8.0, mu=0.0, N=5, chi_l=(2.5,))
    r = dl.simulate(big, periods=100, discard=10, samples_per_period=50)
    assert r.status == "diverged" and "exceeded the bound" in r.message
    assert np.all(np.isnan(r.max_abs_u))  # the window was never completed: no made-up numbers
    # The same bound mechanism on an amplitude model.
    s = dl.steady_state(softening, "order2", bound=1.0)
    assert s.status == "diverged"


def test_bad_amplitude_input(hardening):
    with pytest.raises(dl.ParameterError, match="A0: must be finite"):
        dl.steady_state(hardening, A0=np.full(41, np.nan))
    with pytest.raises(dl.ParameterError, match=r"A0: must have length N = 41 \(A, complex, or Re A\) or 2N = 82"):
        dl.steady_state(hardening, A0=np.zeros(5))
    with pytest.raises(dl.ParameterError, match="A0: unknown initial state 'rst'.*did you mean 'rest'"):
        dl.steady_state(hardening, A0="rst")
    with pytest.raises(dl.ParameterError, match="model: unknown model"):
        dl.simulate(hardening, model="order3")
    with pytest.raises(dl.ParameterError, match="terms"):
        dl.steady_state(hardening, terms="printed")
    with pytest.raises(dl.ParameterError, match="t_max"):
        dl.steady_state(hardening, t_max=-1.0)
    with pytest.raises(dl.ParameterError, match="method"):
        dl.steady_state(hardening, method="Euler")
