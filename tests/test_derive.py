"""The SymPy multiple-scales engine (derive/engine.py), its check against the printed equations
(derive/check.py) and the generated numpy module (equations/derived.py)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sp = pytest.importorskip("sympy")

import duffing_lattice as dl  # noqa: E402
from duffing_lattice.derive import check as ck  # noqa: E402
from duffing_lattice.derive import engine as en  # noqa: E402
from duffing_lattice.equations import derived as gen  # noqa: E402
from duffing_lattice.equations import amplitude as am  # noqa: E402
from duffing_lattice.equations.coupling import delta as num_delta  # noqa: E402

ALPHA = 2
SLOW_OK = os.environ.get("DUFFING_SLOW_DERIVATION") == "1"


@pytest.fixture(scope="module")
def der():
    t = time.perf_counter()
    d = en.derivation(ALPHA)
    d.timings.setdefault("wall", time.perf_counter() - t)
    return d


# --- the derivation itself -----------------------------------------------------------------
def test_derivation_is_fast(der):
    # CI budget: the alpha = 2 derivation must stay far below a minute
    assert der.timings["total"] < 60.0 or SLOW_OK


def test_u1_has_no_resonant_harmonic_and_is_real(der):
    assert der.u1 and not any(en.is_resonant(k) for k in der.u1)
    for (p, q), v in der.u1.items():
        assert (-p, -q) in der.u1
        assert en.is_zero(v - en.conj(der.u1[(-p, -q)]))
    # the harmonics of Eq. "solu_u01" (positive frequencies), nothing else
    pos = {k for k in der.u1 if k[0] + k[1] / 3 > 0}
    assert pos == {(2, -1), (1, 2), (1, -2), (2, 1), (3, 0), (0, 1)}


def test_particular_solution_solves_order1(der):
    # u1'' + u1 = -(non-resonant part of R1), harmonic by harmonic
    for (p, q), c in der.u1.items():
        w = p + q * en.Theta
        assert en.is_zero((1 - w**2) * c + der.R1[(p, q)])


def test_order1_secular_condition_is_seculares_1(der):
    B, Bb, L, mu, z = (en.site(f) for f in ("B", "Bb", "Lam", "mu", "zeta"))
    printed = (en.s * L**3 + 3 * en.s * B**2 * Bb + (6 * en.s * L**2 + 2 * en.I * z + mu - 2 * en.sigma) * B
               + sum(en.chi_l(k) * en.delta(B, k) for k in range(1, ALPHA + 1)))
    assert en.is_zero(der.G1 - printed)  # exact, site-dependent Lambda, mu, zeta included


def test_L_terms_match_paper_symbolically(der):
    # on-site coefficients L1..L5 and the quintic, for site-dependent K, zeta and mu
    parts = ck.split_order2(der.G2_site, ALPHA)
    printed = ck._L_printed()
    for name in ck.L_MONOMIAL:
        assert en.is_zero(parts[name] - printed[name]), name
    assert parts["other"] == 0
    # spot values: L1 at Theta = 1/3 and L5's damping part
    L1 = parts["L1"].subs({en.Theta: sp.Rational(1, 3), en.site("Lam"): 1})
    assert L1 == sp.Rational(3, 4) * (sp.Rational(1, 9) - 1 + 18) / (sp.Rational(1, 3) * sp.Rational(-8, 3))
    L5 = parts["L5"]
    assert sp.expand(sp.diff(L5, en.site("zeta"))) == -3 * en.I * en.s


def test_couplings_uniform_match_paper(der):
    G2u = ck.uniform_subs(der.G2_site)
    parts = ck.split_order2(G2u, ALPHA)
    for name, pv in ck.printed_couplings(ALPHA).items():
        assert en.is_zero(parts[name] - ck.uniform_subs(pv)), name
        assert ck.rel_diff(parts[name], ck.uniform_subs(pv), np.random.default_rng(1)) < 1e-12


def test_couplings_site_dependent_missing_terms(der):
    parts = ck.split_order2(der.G2_site, ALPHA)
    printed = ck.printed_couplings(ALPHA)
    miss = ck.missing_expressions(ALPHA)
    rng = np.random.default_rng(2)
    for name in ("F_chi_l", "F_chi_nl"):
        assert not en.is_zero(parts[name] - printed[name])
        assert en.is_zero(parts[name] - printed[name] - miss[name]), name
        assert ck.rel_diff(parts[name], printed[name], rng) > 1e-3
        # the missing terms vanish once K and zeta are uniform
        assert en.is_zero(ck.uniform_subs(miss[name]))
    # F_chi_l_chi_l is exact in the bulk: -(1/4) sum_k sum_j chi_k chi_j Delta_k Delta_j {A}
    B = en.site("B")
    comp = -sum(en.chi_l(k) * en.chi_l(j) * en.delta(en.delta(B, j), k)
                for k in range(1, ALPHA + 1) for j in range(1, ALPHA + 1)) / 4
    assert en.is_zero(parts["F_chi_l_chi_l"] - comp)
    assert en.is_zero(parts["F_chi_l_chi_l"] - printed["F_chi_l_chi_l"])


def test_u1_chain_term(der):
    printed = ck.printed_u1()
    d = der.u1[(0, 1)] - printed[(0, 1)]
    L = en.site("Lam")
    expected = sum(en.chi_l(k) * en.delta(L, k) for k in range(1, ALPHA + 1)) / (en.Theta**2 - 1)
    assert en.is_zero(d - expected)
    for key in printed:
        if key not in ((0, 1), (0, -1)):
            assert en.is_zero(der.u1[key] - printed[key]), key


def test_bond_form_is_the_same_for_every_alpha():
    # the per-bond templates do not depend on the coupling order used for the derivation
    ref = en.bond_form(en.derivation(ALPHA).G2_bond, ALPHA)
    one = en.bond_form(en.derivation(1).G2_bond, 1)
    for a, b in ((ref.local, one.local), (ref.lin, one.lin), (ref.nl, one.nl)):
        assert sp.expand(a - b) == 0


def test_check_terms_table():
    rows = ck.check_terms(order=2, alpha=ALPHA, seed=0)
    assert all(len(r) == 5 for r in rows)
    differs = {r.term for r in rows if r.verdict == "differs" and "total" not in r.term}
    assert differs == {"u1 e^{i Theta T0} [site-dependent]", "F_chi_l [site-dependent]",
                       "F_chi_nl [site-dependent]"}
    for r in rows:
        assert r.verdict in ("matches", "differs")
        if r.verdict == "matches":
            assert r.max_rel_diff < 1e-12, r
        else:
            assert r.max_rel_diff > 1e-3, r
    total = {r.term: r.verdict for r in rows if "total" in r.term}
    assert total["G2 total [uniform, periodic ends]"] == "matches"
    assert total["G2 total [uniform, fixed ends]"] == "differs"
    assert all(v == "matches" for t, v in total.items() if t.startswith("G1"))
    one = ck.check_terms(order=1, alpha=ALPHA, seed=0)
    assert not any(r.term.startswith(("L1", "F_chi")) for r in one)


# --- the generated module --------------------------------------------------------------------
GENERATED = ("derived", "printed", "compiled", "jacobians", "lattice_terms", "resonances_generated")


def test_generated_modules_are_up_to_date():
    # Every generated module is rebuilt in memory from its one authored form (the engine's
    # derivations, derive/paper.py) and must equal the file on disk, first line included.
    from duffing_lattice.derive import codegen

    sources = codegen.generated_sources(ALPHA)
    assert sorted(p.stem for p in sources) == sorted(GENERATED)
    for path, text in sources.items():
        assert path.exists(), f"{path.name} missing; regenerate with: {en.REGENERATE}"
        on_disk = path.read_text()
        assert on_disk.splitlines()[0].startswith("# Generated by duffing_lattice.derive."), path.name
        assert "do not edit" in on_disk.splitlines()[0] and en.REGENERATE in on_disk.splitlines()[0]
        assert on_disk == text, f"{path.name} is stale; regenerate with: {en.REGENERATE}"


def test_generated_modules_do_not_import_sympy():
    mods = ", ".join(f"duffing_lattice.equations.{m}" for m in GENERATED)
    code = f"import sys, {mods}; print('sympy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_codegen_rejects_a_table_outside_its_structure():
    from duffing_lattice.derive import codegen

    bad = codegen.TermSet("bad", en.BondForm(local=en.PLAIN["dB"], lin=sp.Integer(0), nl=sp.Integer(0)))
    with pytest.raises(codegen.CodegenError, match="local"):
        bad.check()


def test_derivation_invariants_raise_a_named_error():
    # not a bare assert (stripped by python -O): a DerivationError
    with pytest.raises(en.DerivationError, match="bond form"):
        en._to_bond(en.site("mu", 1) * en.site("B"))


def _chain(rng, N, boundary, uniform, sign, alpha=3, chi_nl=True):
    K = np.full(N, 1.1) if uniform else rng.uniform(0.6, 1.5, N)
    z = np.full(N, 0.3) if uniform else rng.uniform(0.1, 0.5, N)
    return dl.Chain(zeta_eps=z, mu=rng.uniform(-6, 1, N), K=K, chi_l=tuple(rng.uniform(0.2, 2.5, alpha)),
                    chi_nl=tuple(rng.uniform(0.1, 1.0, alpha)) if chi_nl else (), sign=sign, eps=0.01,
                    Theta=float(rng.uniform(0.3, 0.36)), boundary=boundary)


def _both(A, c, order):
    if A.ndim == 2:
        cols = (c.Lambda[:, None], c.mu[:, None], c.zeta_eps[:, None])
    else:
        cols = (c.Lambda, c.mu, c.zeta_eps)
    args = (c.Lambda, c.mu, c.zeta_eps, c.chi_l, c.chi_nl, c.Theta, c.sigma, c.sign, c.boundary)
    if order == 1:
        return am.G1(A, c, *cols), gen.G1_derived(A, *args)
    return am.G2(A, c, *cols), gen.G2_derived(A, *args)


@pytest.mark.parametrize("sign", [1, -1])
@pytest.mark.parametrize("batch", [False, True])
def test_generated_equals_handcoded_periodic_uniform(sign, batch):
    rng = np.random.default_rng(7 + sign + 3 * batch)
    c = _chain(rng, 15, "periodic", True, sign)
    shape = (15, 4) if batch else (15,)
    A = rng.normal(size=shape) + 1j * rng.normal(size=shape)
    for order in (1, 2):
        h, d = _both(A, c, order)
        assert d.shape == h.shape
        assert np.abs(d - h).max() <= 1e-12 * np.abs(h).max()


@pytest.mark.parametrize("boundary", ["fixed", "free", "periodic"])
def test_generated_G1_equals_handcoded_any_chain(boundary):
    rng = np.random.default_rng(11)
    c = _chain(rng, 12, boundary, False, -1)
    A = rng.normal(size=(12, 3)) + 1j * rng.normal(size=(12, 3))
    h, d = _both(A, c, 1)
    assert np.abs(d - h).max() <= 1e-12 * np.abs(h).max()


def test_generated_site_dependent_differs_by_missing_terms_periodic():
    # periodic ends: the whole difference is the missing terms of check.MISSING_TEXT
    rng = np.random.default_rng(3)
    c = _chain(rng, 14, "periodic", False, 1, alpha=2)
    A = rng.normal(size=14) + 1j * rng.normal(size=14)
    h, d = _both(A, c, 2)
    L, z, s, Th, bc = c.Lambda, c.zeta_eps, c.sign, c.Theta, c.boundary
    miss = np.zeros(14, complex)
    for k, chi in enumerate(c.chi_l, start=1):
        D = lambda X: num_delta(X, k, bc)  # noqa: E731, B023
        miss += chi * (s * (1.5 * (L**2 * D(A) - D(L**2 * A)) - D(L**3) / 4 + 12 * L * A * D(L) / (Th**2 - 1)
                            + 3 * L**2 * D(L) / (Th**2 - 1)) + 0.5j * (z * D(A) - D(z * A)))
    for k, chi in enumerate(c.chi_nl, start=1):
        for side in (1, -1):
            DL = L - np.roll(L, -side * k)
            DA = A - np.roll(A, -side * k)
            miss += chi * (6 * DL**2 * DA + DL**3)
    assert np.abs(d - h - miss).max() <= 1e-12 * np.abs(h).max()
    assert np.abs(miss).max() > 1e-3 * np.abs(h).max()


def test_generated_fixed_ends_uniform_K():
    # fixed ends: Lambda = 0 and dA/dT1 = 0 outside the chain, so Delta_k{Lambda} != 0 at the
    # ends even for uniform K; the bulk (>= alpha sites from an end) agrees with the paper.
    rng = np.random.default_rng(5)
    N, alpha = 16, 3
    c = _chain(rng, N, "fixed", True, 1, alpha=alpha)
    A = rng.normal(size=N) + 1j * rng.normal(size=N)
    h, d = _both(A, c, 2)
    r = np.abs(d - h) / np.abs(h).max()
    assert r[alpha:N - alpha].max() < 1e-12
    assert r[0] > 1e-3 and r[-1] > 1e-3
    # alpha = 1: the end site differs by exactly
    #   chi s (-Lambda^3/4 + 3 Lambda^3/(Theta^2-1) + 12 Lambda^2 A_0/(Theta^2-1)) + chi^2 A_0/4
    #   + chi_nl (6 Lambda^2 A_0 + Lambda^3)
    c1 = c.replace(chi_l=(1.7,), chi_nl=(0.6,))
    h, d = _both(A, c1, 2)
    L, s, Th, x, xn = c1.Lambda[0], c1.sign, c1.Theta, 1.7, 0.6
    for i in (0, N - 1):
        expect = (x * s * (-L**3 / 4 + 3 * L**3 / (Th**2 - 1) + 12 * L**2 * A[i] / (Th**2 - 1))
                  + x**2 * A[i] / 4 + xn * (6 * L**2 * A[i] + L**3))
        assert abs(d[i] - h[i] - expect) <= 1e-12 * np.abs(h).max()
    assert np.abs(d - h)[1:N - 1].max() <= 1e-12 * np.abs(h).max()


def test_generated_free_ends_uniform_K():
    # free ends: only F_chi_l_chi_l differs, the derived Delta_k(Delta_j A) versus the printed
    # Delta_{k+j}, Delta_|k-j| (equal in the bulk, not within k + j of a free end)
    rng = np.random.default_rng(6)
    N = 14
    c = _chain(rng, N, "free", True, -1, alpha=1).replace(chi_l=(1.3,), chi_nl=(0.5,))
    A = rng.normal(size=N) + 1j * rng.normal(size=N)
    h, d = _both(A, c, 2)
    x = 1.3
    expect = np.zeros(N, complex)
    expect[0], expect[1] = x**2 * (A[0] - A[1]) / 4, x**2 * (A[1] - A[0]) / 4
    expect[-1], expect[-2] = x**2 * (A[-1] - A[-2]) / 4, x**2 * (A[-2] - A[-1]) / 4
    assert np.abs(d - h - expect).max() <= 1e-12 * np.abs(h).max()
    assert np.abs(expect).max() > 1e-3 * np.abs(h).max()


def test_generated_free_ends_composition_alpha3():
    rng = np.random.default_rng(8)
    N, alpha = 20, 3
    c = _chain(rng, N, "free", True, 1, alpha=alpha)
    A = rng.normal(size=(N, 2)) + 1j * rng.normal(size=(N, 2))
    h, d = _both(A, c, 2)
    r = np.abs(d - h).max(axis=1) / np.abs(h).max()
    assert r[2 * alpha:N - 2 * alpha].max() < 1e-12
    assert r[:2].max() > 1e-4
    # derived chi_l^2 part = -(1/4) sum_k sum_j chi_k chi_j Delta_k(Delta_j A) with the free ends
    c0 = c.replace(chi_nl=())
    h0, d0 = _both(A, c0, 2)
    fl = am.F_chi_l_chi_l(A, c0.chi_l, "free")
    comp = np.zeros_like(A)
    for k, ck_ in enumerate(c0.chi_l, start=1):
        for j, cj in enumerate(c0.chi_l, start=1):
            comp -= ck_ * cj * num_delta(num_delta(A, j, "free"), k, "free") / 4
    assert np.abs((d0 - h0) - (comp - fl)).max() <= 1e-12 * np.abs(h0).max()


def test_generated_scalar_parameters_broadcast():
    rng = np.random.default_rng(9)
    A = rng.normal(size=(10, 2)) + 1j * rng.normal(size=(10, 2))
    args = dict(chi_l=(1.0, 0.3), chi_nl=(0.2,), Theta=0.33, sigma=-1.0, sign=1, boundary="periodic")
    a = gen.G2_derived(A, -0.6, -1.0, 0.3, **args)
    b = gen.G2_derived(A, np.full(10, -0.6), np.full(10, -1.0), np.full(10, 0.3), **args)
    assert a.shape == (10, 2)
    assert np.abs(a - b).max() == 0.0
    col = gen.G2_derived(A[:, 1], np.full(10, -0.6), np.full(10, -1.0), np.full(10, 0.3), **args)
    assert np.abs(col - a[:, 1]).max() <= 1e-14 * np.abs(col).max()


# --- against the full lattice: the derived terms are the O(eps^2)-accurate ones ---------------
def _lattice_harmonic3(chain, B_guess):
    """B_n of the lattice's periodic orbit, u_n ~ ... + (B_n e^{3 i Theta t} + c.c.)."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import root

    from duffing_lattice.equations.lattice import Lattice

    lat = Lattice(chain)
    T = 2.0 * np.pi / chain.Theta

    def pmap(y0, t_eval=None):
        return solve_ivp(lat.rhs, (0.0, T), y0, method="DOP853", rtol=1e-12, atol=1e-13, t_eval=t_eval)

    y = np.concatenate([2 * chain.Lambda + 2 * B_guess.real, -6 * chain.Theta * B_guess.imag])
    sol = root(lambda y0: pmap(y0).y[:, -1] - y0, y, method="hybr", tol=1e-12)
    assert np.abs(pmap(sol.x).y[:, -1] - sol.x).max() < 1e-10
    m = 512
    t = np.arange(m) * (T / m)
    u = pmap(sol.x, t_eval=t).y[: chain.N]
    return (u @ np.exp(-3j * chain.Theta * t)) / m


def _stationary(G, A0):
    from scipy.optimize import root

    from duffing_lattice.equations.state import join_complex, split_complex

    fun = lambda y: split_complex(G(join_complex(y)))  # noqa: E731
    sol = root(fun, split_complex(A0), method="hybr", tol=1e-14)
    assert np.abs(fun(sol.x)).max() < 1e-15
    return join_complex(sol.x)


@pytest.mark.parametrize("boundary, K, zeta", [("fixed", 1.4, 0.3), ("periodic", (1.8, 0.7, 1.4, 0.5, 1.2), 0.3),
                                               ("periodic", (1.8, 0.7, 1.4, 0.5, 1.2), (0.1, 0.6, 0.2, 0.5, 0.3))])
def test_against_lattice_error_orders(boundary, K, zeta):
    # fixed ends (the paper's default) with uniform K, and site-dependent K: halving eps divides
    # the error of the derived order-2 steady state by ~4 (O(eps^2)) and that of the printed
    # one by only ~2 (O(eps)); sigma = -2 fixed, Theta = (1 + eps sigma)/3
    errs = {}
    for eps in (0.01, 0.005):
        c = dl.Chain(zeta_eps=zeta, mu=0.0, K=K, N=5, chi_l=(2.5, 0.6), chi_nl=(1.0, 0.5), sign=1, eps=eps,
                     Theta=(1.0 - 2.0 * eps) / 3.0, boundary=boundary)
        args = (c.Lambda, c.mu, c.zeta_eps, c.chi_l, c.chi_nl, c.Theta, c.sigma, c.sign, c.boundary)
        paper = am.AmplitudeEquation(c, order=2, terms="paper").G
        derived = lambda A: eps * gen.G1_derived(A, *args) + eps**2 * gen.G2_derived(A, *args)  # noqa: E731, B023
        # the default order-2 model is the derived one
        np.testing.assert_allclose(am.AmplitudeEquation(c, order=2).G(c.Lambda + 0.3j), derived(c.Lambda + 0.3j),
                                   rtol=1e-13)
        A_paper = _stationary(paper, -c.Lambda.astype(complex))
        A_der = _stationary(derived, A_paper)
        B = _lattice_harmonic3(c, A_der)
        errs[eps] = (np.abs(A_paper - B).max(), np.abs(A_der - B).max())
    (p1, d1), (p2, d2) = errs[0.01], errs[0.005]
    print(f"{boundary}: max|A - A_lattice| paper {p1:.3e} -> {p2:.3e}, derived {d1:.3e} -> {d2:.3e}")
    assert 3.3 < d1 / d2 < 4.5
    assert p1 / p2 < 2.3
    assert d2 < p2 / 3


def test_generated_code_has_no_unused_variables():
    # D14: resonances_generated.py assigned dLam in a loop that never used it (ruff F841)
    import ast
    import importlib

    for name in GENERATED:
        mod = importlib.import_module(f"duffing_lattice.equations.{name}")
        tree = ast.parse(Path(mod.__file__).read_text())
        for fn in (n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)):
            stored = {n.id for n in ast.walk(fn) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
            loaded = {n.id for n in ast.walk(fn) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
            unused = {n for n in stored - loaded if not n.startswith("_")}     # _x: unused on purpose
            assert not unused, f"{name}.{fn.name} assigns {sorted(unused)} and never reads them"


def test_packed_rows_equal_their_symbolic_coefficients():
    # The generated packs (and the numpy twins, printed the same way) write small integer powers
    # as products; each row must equal its SymPy coefficient evaluated by SymPy's own printer
    # (lambdify, powers as **) on chains with negative Lambda (hardening and softening).
    from duffing_lattice.derive import codegen
    from duffing_lattice.equations import compiled

    tables = {"derived": codegen.derived_terms(ALPHA), "printed": codegen.printed_terms()}
    rng = np.random.default_rng(7)
    B, N = 5, 6
    Lam = -0.5 - rng.random((B, N))
    mu, zeta = rng.standard_normal((B, N)), 0.1 + rng.random((B, N))
    Theta = 0.3 + 0.05 * rng.random((B, 1))
    sigma, sign = rng.standard_normal((B, 1)), rng.choice([-1.0, 1.0], (B, 1))
    chi_l = (0.7, 0.0, 0.2)
    # fixed ends: Lambda = 0 outside the chain
    pad = np.concatenate([np.zeros((B, 3)), Lam, np.zeros((B, 3))], axis=1)
    lam_sum = sum(c * (2.0 * Lam - pad[:, 3 + k:3 + k + N] - pad[:, 3 - k:3 - k + N]) for k, c in enumerate(chi_l, 1))
    for kname, tname, order in codegen.KERNELS:
        _, rows, _ = codegen.kernel_source_one(kname, tables[tname], order)
        packed = getattr(compiled, f"pack_{kname}")(Lam, mu, zeta, Theta, sigma, sign, chi_l, "fixed")
        assert packed.shape == (len(rows.exprs), B, N)
        for i, e in enumerate(rows.exprs):
            if e == codegen.LAMBDA_BOND_SUM:
                ref = lam_sum         # the one row that is not a coefficient: sum_k chi_l^(k) Delta_k{Lambda}
            else:
                ref = np.broadcast_to(sp.lambdify(codegen.PARAMS, e, "numpy")(Lam, mu, zeta, Theta, sigma, sign),
                                      (B, N))
            np.testing.assert_allclose(packed[i], ref, rtol=1e-13, atol=1e-13, err_msg=f"{kname} row {i}: {e}")
