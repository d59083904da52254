"""The multiple-scales method beyond the paper: primary resonance, 1/3 subharmonic, continuum limit."""

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

import duffing_lattice as dl
from duffing_lattice.derive import continuum as cont
from duffing_lattice.derive import engine as en
from duffing_lattice.derive import resonances as rs
from duffing_lattice.derive.engine import I, chi_l, s, sigma, site
from duffing_lattice.equations import resonances as R
from duffing_lattice.solvers.newton import newton_steady
from duffing_lattice.solvers.shooting import lattice_orbit

B, Bb = (lambda o=0: site("B", o)), (lambda o=0: site("Bb", o))


def _delta(o_fn, k):
    return 2 * o_fn(0) - o_fn(k) - o_fn(-k)


# --- the derived equations against hand-written forms ------------------------------------------------
@pytest.mark.parametrize("alpha", [1, 2])
def test_primary_equation_is_the_damped_driven_dnls(alpha):
    d = rs.derive_resonance("primary", alpha, order=1)
    mu, z, k = site("mu"), site("zeta"), site("kap")
    # 2 i dA/dT1 + 2 i zeta A +- 3|A|^2 A + mu A + sum chi Delta A + (k/2) e^{i sigma T1} = 0, then A = B E
    want = (2 * I * z * B() + 3 * s * B()**2 * Bb() + mu * B() + k / 2 - 2 * sigma * B()
            + sum(chi_l(j) * _delta(B, j) for j in range(1, alpha + 1)))
    assert en.is_zero(d.G1 - want)
    # the non-rotating secular terms carry the forcing on the slow phase E = e^{i sigma T1}
    assert en.is_zero(d.S1.coeff(en.E) - k / 2)
    # the hand-written form used by the numpy model is the derived one, and it is not trivially so
    assert en.is_zero(d.G1 - rs.expected_G1("primary", alpha))
    assert not en.is_zero(d.G1 - rs.expected_G1("subharmonic", alpha))


@pytest.mark.parametrize("alpha", [1, 2])
def test_subharmonic_equation_has_the_conj_A_squared_coupling(alpha):
    d = rs.derive_resonance("subharmonic", alpha, order=1)
    mu, z, L = site("mu"), site("zeta"), site("Lam")
    want = ((2 * I * z + mu - 2 * sigma + 6 * s * L**2) * B() + 3 * s * B()**2 * Bb() + 3 * s * L * Bb()**2
            + sum(chi_l(j) * _delta(B, j) for j in range(1, alpha + 1)))
    assert en.is_zero(d.G1 - want)
    # non-rotating: 3 s Lambda conj(A)^2 e^{3 i sigma T1}
    assert en.is_zero(d.S1.coeff(en.E**3) - 3 * s * L * site("Ab")**2)
    assert en.is_zero(d.G1 - rs.expected_G1("subharmonic", alpha))


def test_general_engine_reproduces_the_superharmonic_engine():
    d = rs.derive_resonance("superharmonic", 1, order=2)
    ref = en.derivation(1)
    assert en.is_zero(d.G1 - ref.G1)
    assert en.is_zero(d.G2 - ref.G2_site)


def test_primary_order_two_backbone_is_the_classical_one():
    # undamped, unforced, uncoupled: 2 i B' + eps 3|B|^2 B - eps^2 15/8 |B|^4 B (Nayfeh), i.e. the
    # frequency 1 + 3 eps a^2 / 8 - 15 eps^2 a^4 / 256 of u = a cos(w t)
    G2 = rs.primary_G2_one_dof().xreplace({site("kap"): 0, site("zeta"): 0, site("mu"): 0})
    assert en.is_zero(G2 + sp.Rational(15, 8) * B()**3 * Bb()**2)


def _eval_site_form(expr, A, pars):
    """A site-form expression at every site of a periodic chain (site n + o -> (n + o) mod N)."""
    N = len(A)
    syms = en.site_symbols(expr)
    f = sp.lambdify(syms + list(pars["scalars"]), expr, "numpy")
    out = []
    for n in range(N):
        vals = []
        for x in syms:
            fam, o = en._INFO[x]
            m = (n + o) % N
            vals.append({"B": A[m], "Bb": np.conj(A[m])}.get(fam, pars.get(fam, np.zeros(N))[m]))
        out.append(complex(f(*vals, *pars["scalars"].values())))
    return np.array(out)


@pytest.mark.parametrize("kind", ["primary", "subharmonic"])
def test_numpy_models_equal_the_derivation(kind, rng):
    N, alpha = 9, 2
    eps, sg = 0.01, rng.uniform(-2, 2)
    c = dl.Chain(zeta_eps=rng.uniform(0.1, 0.5, N), mu=rng.uniform(-1, 1, N), K=rng.uniform(0.5, 1.5, N) * 5 * eps,
                 chi_l=tuple(rng.uniform(0.2, 1.0, alpha)), chi_nl=(0.7, 0.2), sign=-1, eps=eps,
                 Theta=R.theta_for(kind, eps, sg), boundary="periodic")
    m1, m2 = R.make_resonance_equation(c, kind, 1), R.make_resonance_equation(c, kind, 2)
    A = rng.normal(size=N) + 1j * rng.normal(size=N)
    d = rs.derive_resonance(kind, alpha, order=2)
    pars = {"mu": c.mu, "zeta": c.zeta_eps, "kap": c.K / eps, "Lam": c.K / (2 * (c.Theta**2 - 1)),
            "scalars": {s: c.sign, sigma: m1.sigma, en.Theta: c.Theta, chi_l(1): c.chi_l[0], chi_l(2): c.chi_l[1],
                        en.chi_nl(1): c.chi_nl[0], en.chi_nl(2): c.chi_nl[1]}}
    g1 = _eval_site_form(d.G1, A, pars)
    g2 = _eval_site_form(d.G2, A, pars)
    np.testing.assert_allclose(m1.G1(A), g1, rtol=1e-12)
    np.testing.assert_allclose(m2.G2(A), g2, rtol=1e-10)      # generated bond form = site form
    assert np.max(np.abs(g2)) > 1.0
    np.testing.assert_allclose(m2.G(A), eps * g1 + eps**2 * g2, rtol=1e-12)
    assert m1.sigma == pytest.approx(sg, rel=1e-9)
    # 2 i dA/dt + G = 0 in the real layout, batched too
    y = m2.initial_state(A)
    np.testing.assert_allclose(2j * m2.A(m2.rhs(0.0, y)) + m2.G(A), 0, atol=1e-14)
    Y = np.stack([y, 2 * y], axis=1)
    np.testing.assert_allclose(m2.rhs(0.0, Y)[:, 1], m2.rhs(0.0, 2 * y), rtol=1e-13)


def test_model_interface():
    c = dl.Chain(zeta_eps=0.3, mu=0.0, K=16.0, eps=0.01, Theta=3.03)
    m = R.SubharmonicEquation(c)
    assert m.n_state == 2 and m.period == pytest.approx(3 * 2 * np.pi / 3.03)
    np.testing.assert_array_equal(m.initial_state("zero"), [0.0, 0.0])
    np.testing.assert_allclose(m.A(m.initial_state("rest")), -m.Lambda)
    assert np.all(m.G(np.zeros(1, complex)) == 0)      # the trivial state always exists
    A = np.array([0.3 - 0.2j])
    for img in m.subharmonic_images(A):                  # time shifts by one forcing period
        np.testing.assert_allclose(abs(m.G(img)), abs(m.G(A)), rtol=1e-12)
    u = m.displacement(A, [0.0])[:, 0]
    np.testing.assert_allclose(u, 2 * m.Lambda + 2 * A.real)
    with pytest.raises(dl.ParameterError):
        m.initial_state("nope")
    with pytest.raises(dl.ParameterError):
        R.SubharmonicEquation(c.replace(Theta=1.0))
    p = R.PrimaryEquation(c.replace(Theta=1.01, K=0.01))
    assert p.sigma == pytest.approx(1.0) and p.k[0] == pytest.approx(1.0)
    np.testing.assert_allclose(p.G(np.zeros(1, complex)), 0.01 * 0.5)


# --- validation against the lattice's periodic orbit --------------------------------------------------
EPSS = [0.01, 0.005, 0.0025, 0.00125]


def _settle(m, A0, zeta):
    """The model's stable steady state from A0 (time integration, then Newton)."""
    nr = newton_steady(m, A0=A0)
    if not nr.converged:
        sol = solve_ivp(m.rhs, (0.0, 60.0 / (m.chain.eps * zeta)), m.initial_state(A0), method="DOP853",
                        rtol=1e-10, atol=1e-12)
        nr = newton_steady(m, A0=m.A(sol.y[:, -1]))
    assert nr.converged
    return nr.A


def _jacobian_eigs(m, A):
    y = m.initial_state(A)
    n, hh = y.size, 1e-7
    J = np.column_stack([(m.rhs(0, y + hh * e) - m.rhs(0, y - hh * e)) / (2 * hh) for e in np.eye(n)])
    return np.linalg.eigvals(J)


def _validate(kind, make_chain, guess, zeta):
    """max_n |c_n - 2 A_n| of the order-1 and order-2 models against the lattice orbit, per eps."""
    errs = {1: [], 2: []}
    for eps in EPSS:
        c = make_chain(eps)
        m1, m2 = (R.make_resonance_equation(c, kind, order) for order in (1, 2))
        A = {1: _settle(m1, guess(m1), zeta)}
        A[2] = _settle(m2, A[1], zeta)
        for o, m in ((1, m1), (2, m2)):
            assert np.max(_jacobian_eigs(m, A[o]).real) < 0      # a stable state of the model
        lr = lattice_orbit(m2, A[2])
        assert lr.orbit.converged and lr.orbit.stable
        for o, m in ((1, m1), (2, m2)):
            errs[o].append(np.max(np.abs(lr.harmonic - m.response_harmonic(A[o]))))
    slopes = {o: np.polyfit(np.log(EPSS), np.log(e), 1)[0] for o, e in errs.items()}
    for o in (1, 2):
        shown = ", ".join(f"{e:.3e}" for e in errs[o])
        print(f"{kind} order {o}: max|c_lattice - 2A| = {shown}, slope {slopes[o]:.3f}")
    return slopes, errs, A[1], lr


def _check_orders(slopes, errs):
    assert slopes[1] == pytest.approx(1.0, abs=0.3)
    assert slopes[2] == pytest.approx(2.0, abs=0.3)
    assert 1e-2 < errs[1][0] / EPSS[0] < 3.0          # err ~ eps with an O(1) constant
    assert errs[2][-1] < 0.05 * errs[1][-1]


PRIMARY = {
    "1dof-hardening": (dict(zeta_eps=0.3, mu=0.0, k=1.0, sign=1), 0.5),
    "1dof-softening": (dict(zeta_eps=0.3, mu=0.0, k=1.0, sign=-1), -0.5),
    "chain-N4-fixed": (dict(zeta_eps=0.3, mu=(0.0, -0.5, 0.3, 0.1), k=(1.0, 0.6, 1.2, 0.8), chi_l=(0.8, 0.2),
                            chi_nl=(1.0,), sign=1, boundary="fixed"), 0.5),
}


@pytest.mark.parametrize("case", list(PRIMARY))
def test_primary_model_against_lattice(case):
    p, sg = PRIMARY[case]

    def make(eps):
        q = dict(p)
        q["K"] = eps * np.asarray(q.pop("k"))   # K = eps k, with k, zeta_eps, mu, chi, sigma fixed
        return dl.Chain(eps=eps, Theta=R.theta_for("primary", eps, sg), **q)

    slopes, errs, A, lr = _validate("primary", make, lambda m: np.full(m.chain.N, -0.5 + 0j), 0.3)
    _check_orders(slopes, errs)
    assert np.min(np.abs(A)) > 0.3                     # a genuinely nonlinear response


SUB = {  # Lambda = K / (2 (Theta^2 - 1)) fixed while eps shrinks
    "1dof-hardening": (dict(zeta_eps=0.3, mu=0.0, sign=1), 0.7, 1.5),
    "1dof-softening": (dict(zeta_eps=0.1, mu=0.0, sign=-1), 0.5, -0.75),
    "chain-N4-fixed": (dict(zeta_eps=0.3, mu=(0.0, 0.3, -0.2, 0.1), chi_l=(0.5,), chi_nl=(1.0,), sign=1,
                            boundary="fixed", N=4), 0.7, 2.5),
    "chain-N4-free-site-dependent": (dict(zeta_eps=(0.3, 0.35, 0.3, 0.25), mu=(0.0, 0.3, -0.2, 0.1),
                                          chi_l=(0.5, 0.2), chi_nl=(1.0, 0.5), sign=1, boundary="free"),
                                     np.array([0.7, 0.6, 0.75, 0.65]), 2.5),
}


@pytest.mark.parametrize("case", list(SUB))
def test_subharmonic_model_against_lattice(case):
    p, Lam, sg = SUB[case]

    def make(eps):
        Th = R.theta_for("subharmonic", eps, sg)
        return dl.Chain(eps=eps, Theta=Th, K=2 * Lam * (Th**2 - 1), **p)

    def guess(m):   # the largest uniform branch of the uncoupled problem with mean parameters
        c = m.chain
        m0 = R.SubharmonicEquation(c.replace(K=float(np.mean(c.K)), zeta_eps=float(np.mean(c.zeta_eps)),
                                             mu=0.0, chi_l=(), chi_nl=()))
        return m0.uniform_branches()[0]

    slopes, errs, A, lr = _validate("subharmonic", make, guess, np.min(p["zeta_eps"]))
    _check_orders(slopes, errs)
    assert np.min(np.abs(A)) > 0.3                     # the non-trivial subharmonic branch, not A = 0
    # the lattice orbit really has the period 3 (2 pi / Theta): a large Theta/3 harmonic ...
    assert np.min(np.abs(lr.harmonic)) > 0.6
    np.testing.assert_allclose(lr.forced, 2 * Lam * np.ones(len(A)), atol=0.05)   # ... and 2 Lambda cos(Theta t)


def test_uniform_subharmonic_branches_solve_the_model():
    c = dl.Chain(zeta_eps=0.3, mu=0.0, K=0.0, eps=0.01, Theta=3.045)
    c = c.replace(K=2 * 0.7 * (c.Theta**2 - 1))
    m = R.SubharmonicEquation(c)
    br = m.uniform_branches()
    assert len(br) == 2 and abs(br[0][0]) > abs(br[1][0])
    for A in br:
        np.testing.assert_allclose(m.G1(A), 0, atol=1e-12)
    eig = [np.max(_jacobian_eigs(m, A).real) for A in br]
    assert eig[0] < 0 < eig[1]                          # node and saddle
    # outside the window (sigma too small) there is no subharmonic
    far = R.SubharmonicEquation(c.replace(Theta=R.theta_for("subharmonic", 0.01, -2.0)))
    assert far.uniform_branches() == []


# --- the continuum limit -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def continuum():
    return cont.continuum_limit(order=2)


def test_continuum_first_order_is_the_classical_damped_driven_nls(continuum):
    P, Pb = cont.PHI[0], cont.PHIB[0]
    L, z, chi, hh = cont.Lam, cont.zeta, cont.chi, cont.h
    want = s * L**3 + (6 * s * L**2 - 2 * sigma - 2 * I * z) * P + 3 * s * P**2 * Pb - chi * hh**2 * cont.PHI[2]
    assert sp.expand(continuum.C1 - want) == 0
    assert sp.expand(cont.continuum_limit(order=1).C1 - want) == 0
    # the A form is its conjugate: 2 i A_t + eps [... + chi_l Delta_1{A}] with Delta_1 -> -Ds^2 d2/ds2
    assert continuum.G1.coeff(cont.AS[2]) == -chi * hh**2


def test_continuum_comparison_with_the_printed_equation(continuum):
    differ = {r.monomial: r for r in continuum.differing()}
    # printed -chi_l Ds^2/2 Phi_ss (Delta_1 -> -Ds^2/2 d2/ds2, Eq. "continuidade3") vs derived -chi_l Ds^2 Phi_ss
    assert differ["Phi_ss*chi_l*h**2"].derived == "-1" and differ["Phi_ss*chi_l*h**2"].printed == "-1/2"
    # printed chi_l^2 3 Ds^2/4 Phi_ss: the derived chi_l^2 terms chi^2 [Delta_2/4 - Delta_1] vanish at O(Ds^2)
    assert differ["Phi_ss*chi_l**2*h**2"].derived == "0"
    assert set(differ) == {"Phi_ss*chi_l*h**2", "Phi_ss*chi_l**2*h**2"}
    # the +-3 chi_l Ds^2 [...] bracket and the L-bar / |Phi|^4 Phi terms all match
    names = " ".join(r.printed_terms for r in continuum.table if r.verdict == "matches")
    for t in ("Lambda^2 Phi_ss", "(Phi |Phi|^2)_ss", "|Phi|^2 Phi_ss", "Phi^2 Phib_ss", "L1bar", "L2bar",
              "L3bar", "L4bar", "L5bar", "-15/8"):
        assert t in names
    assert continuum.expr.has(sp.Derivative)
