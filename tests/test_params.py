"""Parameters: the paper's scaling, presets, validation, round trips."""

import dataclasses
import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import duffing_lattice as dl
from duffing_lattice.cases import case_to_physical, merge_case, preset_case
from duffing_lattice.config import parse_sets, parse_value
from duffing_lattice.params import ParameterError


def test_paper_scaling_matches_model_notes(hardening):
    # Model notes: K = F sqrt(beta_eps) / omega0^3 = 1.411 with omega0 = 2 pi 100 rad/s.
    assert hardening.K[0] == pytest.approx(700 * math.sqrt(2.5e9 / 0.01) / (2 * math.pi * 100) ** 3, rel=1e-14)
    assert hardening.K[0] == pytest.approx(1.411, abs=5e-4)
    assert hardening.zeta_eps[0] == pytest.approx(0.3)
    assert hardening.chi_l == pytest.approx((2.5, 2.5 / 4, 2.5 / 9))
    assert hardening.mu[20] == pytest.approx(-5.0) and np.count_nonzero(hardening.mu) == 1
    assert hardening.N == 41 and hardening.sign == 1 and hardening.boundary == "fixed"
    assert hardening.sigma == pytest.approx((3 * 0.336 - 1) / 0.01)
    assert hardening.Lambda[0] == pytest.approx(hardening.K[0] / (2 * (0.336**2 - 1)))


def test_softening_preset(softening):
    assert softening.sign == -1 and softening.Theta == 0.312


def test_chain_is_immutable(hardening):
    with pytest.raises(dataclasses.FrozenInstanceError):
        hardening.eps = 0.1
    with pytest.raises(ValueError):
        hardening.mu[0] = 1.0


def test_replace_validates_and_broadcasts(hardening):
    c = hardening.replace(Theta=0.33, sign=-1)
    assert c.Theta == 0.33 and c.sign == -1 and hardening.Theta == 0.336
    with pytest.raises(ParameterError, match="mu: is not uniform"):
        hardening.replace(N=21)
    c2 = hardening.replace(N=21, mu=np.zeros(21))
    assert c2.K.shape == (21,)
    with pytest.raises(ParameterError, match="unknown Chain field.*Theta"):
        hardening.replace(Thetta=0.3)


def test_replace_sites_equals_replace_row_by_row(hardening):
    rng = np.random.default_rng(5)
    rows = {"zeta_eps": 0.3 * (1 + 0.1 * rng.uniform(-1, 1, (7, 41))), "mu": rng.normal(size=(7, 41)),
            "K": 1.4 + rng.uniform(size=(7, 41))}
    many = hardening.replace_sites(**rows)
    assert len(many) == 7
    for b, c in enumerate(many):
        one = hardening.replace(**{k: v[b] for k, v in rows.items()})
        assert c == one and hash(c) == hash(one) and repr(c) == repr(one)
        np.testing.assert_array_equal(c.Lambda, one.Lambda)   # not the base chain's cached Lambda
        assert not c.mu.flags.writeable and not c.K.flags.writeable and not c.zeta_eps.flags.writeable
        assert pickle.loads(pickle.dumps(c)) == one
    rows["mu"][0, 0] = 99.0                                   # the chains keep their own copy
    assert many[0].mu[0] != 99.0
    only_mu = hardening.replace_sites(mu=np.zeros((2, 41)))
    assert only_mu[1] == hardening.replace(mu=0.0)
    assert hardening.replace_sites(K=np.ones((0, 41))) == []


@pytest.mark.parametrize("rows, field", [
    (dict(zeta_eps=-np.ones((2, 41))), "zeta_eps: damping ratio must be >= 0"),
    (dict(mu=np.full((2, 41), np.nan)), "mu: must be finite"),
    (dict(K=np.ones((2, 40))), r"K: must have shape \(chains, N\) = \(2, 41\)"),
    (dict(mu=np.zeros((2, 41)), K=np.ones((3, 41))), r"K: must have shape \(chains, N\) = \(2, 41\)"),
    (dict(K=np.ones(41)), r"K: must have shape \(chains, N = 41\)"),
    (dict(Theta=np.ones((2, 41))), "Theta: is not a per-site field"),
    ({}, "rows: give at least one"),
])
def test_replace_sites_rejects_bad_rows(hardening, rows, field):
    with pytest.raises(ParameterError, match=field):
        hardening.replace_sites(**rows)


@pytest.mark.parametrize("changes, field", [
    (dict(N=0, zeta_eps=0.3, mu=0.0, K=1.0), "N"), (dict(zeta_eps=-0.1), "zeta_eps"), (dict(sign=0), "sign"), (dict(sign=True), "sign"),
    (dict(eps=0.0), "eps"), (dict(eps=1.0), "eps"), (dict(Theta=0.0), "Theta"), (dict(Theta=float("nan")), "Theta"),
    (dict(mu=[1.0, 2.0]), "mu"), (dict(K=float("inf")), "K"), (dict(boundary="open"), "boundary"),
    (dict(chi_l=(1.0,) * 41), "chi_l"),
])
def test_chain_rejects_bad_input(hardening, changes, field):
    with pytest.raises(ParameterError, match=rf"^(\d+ invalid parameters: )?.*{field}"):
        hardening.replace(**changes)


def test_one_dof_chain_without_coupling_is_valid():
    c = dl.preset("one-dof-hardening")
    assert c.N == 1 and c.alpha == 0 and c.mu[0] == 0.0


def test_all_bad_fields_reported_at_once():
    with pytest.raises(ParameterError) as info:
        case_to_physical(merge_case(preset_case("paper-hardening"), dict(zeta=-1.0, sign=2, eps=2.0, boundary="fixd")))
    names = {n for n, _ in info.value.problems}
    assert {"zeta", "sign", "eps", "boundary"} <= names
    assert "did you mean 'fixed'" in str(info.value)


def test_unknown_case_key_suggests_close_match():
    with pytest.raises(ParameterError, match="Thta: unknown case parameter \\(did you mean 'Theta'\\?\\)"):
        merge_case(preset_case("paper-hardening"), {"Thta": 0.3})


def test_unknown_preset():
    with pytest.raises(ParameterError, match="unknown preset 'paper-hardenin'.*did you mean 'paper-hardening'"):
        dl.preset("paper-hardenin")


@pytest.mark.parametrize("bad, field", [
    (dict(N=5, omega0=-1.0), "omega0"), (dict(beta=-1.0), "beta"), (dict(zeta=-0.01), "zeta"),
    (dict(F=[1.0, 2.0]), "F"), (dict(Omega=float("nan")), "Omega"), (dict(sign=3), "sign"),
])
def test_physical_rejects_bad_input(bad, field):
    base = dict(N=5, omega0=100.0, zeta=0.01, beta=1e9, sign=1, eps=0.01, C_l=(1.0,), C_nl=(), f=0.0,
                F=1.0, Omega=33.0)
    base.update(bad)
    with pytest.raises(ParameterError, match=field):
        dl.PhysicalParameters(**base)


def test_f0_in_hertz():
    p = case_to_physical(merge_case(preset_case("paper-hardening"), {}))
    assert p.omega0 == pytest.approx(2 * math.pi * 100.0)
    p2 = case_to_physical(merge_case(preset_case("paper-hardening"), {"omega0": 2 * math.pi * 100.0}))
    assert p2.to_chain().K[0] == pytest.approx(p.to_chain().K[0], rel=1e-14)
    assert dl.PhysicalParameters.from_f0(100.0, **{k: v for k, v in p.to_dict().items() if k != "omega0"}).omega0 \
        == pytest.approx(p.omega0)


@settings(max_examples=60, deadline=None)
@given(N=st.integers(2, 12), f0=st.floats(1.0, 1e4), zeta=st.floats(0.0, 0.1), beta=st.floats(1e-3, 1e12),
       eps=st.floats(1e-4, 0.5), c1=st.floats(0.0, 0.2), cnl=st.floats(0.0, 0.5), F=st.floats(0.0, 1e4),
       Theta=st.floats(0.05, 5.0), sign=st.sampled_from([1, -1]), seed=st.integers(0, 2**31))
def test_physical_dimensionless_round_trip(N, f0, zeta, beta, eps, c1, cnl, F, Theta, sign, seed):
    rng = np.random.default_rng(seed)
    w = 2 * math.pi * f0
    p = dl.PhysicalParameters(N=N, omega0=w, zeta=zeta * rng.uniform(0.5, 1.5, N), beta=beta, sign=sign, eps=eps,
                              C_l=(c1 * w**2,), C_nl=(cnl * beta,), f=rng.uniform(-0.1, 0.1, N) * w**2,
                              F=F * rng.uniform(0.5, 1.5, N), Omega=Theta * w)
    back = dl.PhysicalParameters.from_chain(p.to_chain(), omega0=p.omega0, beta=p.beta)
    for key in ("zeta", "f", "F"):
        np.testing.assert_allclose(getattr(back, key), getattr(p, key), rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(back.C_l, p.C_l, rtol=1e-12)
    np.testing.assert_allclose(back.C_nl, p.C_nl, rtol=1e-12, atol=1e-250)
    assert back.Omega == pytest.approx(p.Omega, rel=1e-12)
    # U from u and back.
    u = rng.normal(size=N)
    np.testing.assert_allclose(p.displacement(u) / p.length_scale, u, rtol=1e-14)


def test_set_values_are_toml_literals_not_code():
    assert parse_sets(["N=21", "Theta=0.33", "boundary=free", "F=[1.0, 2.0]", "name='x'"]) == \
        {"N": 21, "Theta": 0.33, "boundary": "free", "F": [1.0, 2.0], "name": "x"}
    with pytest.raises(ParameterError, match="not a TOML literal"):
        parse_value("__import__('os').getcwd()")
    with pytest.raises(ParameterError, match="expected key=value"):
        parse_sets(["N"])


# --- value semantics, one set of field checks ----------------------------------------------------
def test_chains_compare_and_hash_by_value(hardening):
    same = dl.preset("paper-hardening")
    assert same is not hardening and same == hardening and hash(same) == hash(hardening)
    assert len({hardening, same, pickle.loads(pickle.dumps(hardening))}) == 1
    # every field takes part, arrays compared exactly
    for change in (dict(Theta=0.3360000001), dict(sign=-1), dict(boundary="free"), dict(eps=0.02),
                   dict(chi_l=(2.5, 2.5 / 4, 2.5 / 9 + 1e-15)), dict(chi_nl=(0.0, 0.0, 1e-12))):
        assert hardening.replace(**change) != hardening, change
    mu = np.array(hardening.mu)
    mu[3] += 1e-13
    assert hardening.replace(mu=mu) != hardening
    assert hardening != "paper-hardening"
    # padding and broadcasting give equal chains: equality is of the validated values
    a = dl.Chain(zeta_eps=0.3, mu=[0.0, -1.0, 0.0], K=1.0, chi_l=(1.0,))
    b = dl.Chain(zeta_eps=[0.3] * 3, mu=(0, -1, 0), K=np.ones(3), chi_l=[1.0], chi_nl=[0.0], N=3)
    assert a == b and hash(a) == hash(b)


def test_physical_parameters_compare_by_value():
    p = case_to_physical(merge_case(preset_case("paper-hardening"), {}))
    q = case_to_physical(merge_case(preset_case("paper-hardening"), {}))
    assert p == q and hash(p) == hash(q) and p != dataclasses.replace(q, Omega=q.Omega * 1.001)


def test_N_is_inferred_or_given_no_sentinel():
    assert dl.Chain(zeta_eps=0.3, mu=0.0, K=1.0).N == 1
    assert dl.Chain(zeta_eps=0.3, mu=[0.0] * 5, K=1.0).N == 5
    assert dl.Chain(zeta_eps=0.3, mu=0.0, K=1.0, N=7).mu.shape == (7,)
    with pytest.raises(ParameterError, match="N: must be an integer >= 1, got -1"):
        dl.Chain(zeta_eps=0.3, mu=0.0, K=1.0, N=-1)


@pytest.mark.parametrize("field, chain_kw, phys_kw", [
    ("eps", dict(eps=2.0), dict(eps=2.0)), ("sign", dict(sign=0), dict(sign=0)),
    ("boundary", dict(boundary="fixd"), dict(boundary="fixd")), ("N", dict(N=0), dict(N=0)),
])
def test_chain_and_physical_share_the_field_checks(field, chain_kw, phys_kw):
    base = dict(N=5, omega0=100.0, zeta=0.01, beta=1e9, sign=1, eps=0.01, C_l=(1.0,), C_nl=(), f=0.0,
                F=1.0, Omega=33.0)
    with pytest.raises(ParameterError) as e1:
        dl.Chain(**{**dict(zeta_eps=0.3, mu=0.0, K=1.0, N=5), **chain_kw})
    with pytest.raises(ParameterError) as e2:
        dl.PhysicalParameters(**{**base, **phys_kw})
    m1 = dict(e1.value.problems)[field]
    m2 = dict(e2.value.problems)[field]
    assert m1 == m2


def test_theta_singularity_check_and_its_tolerance():
    from duffing_lattice.params import SINGULAR_THETAS, THETA_SINGULARITY_TOL, check_amplitude_Theta
    assert SINGULAR_THETAS == (1.0, 3.0) and THETA_SINGULARITY_TOL == 1e-9
    for Th in (1.0, 3.0, 1.0 + 0.9e-9, 3.0 - 0.9e-9):
        with pytest.raises(ParameterError, match="is a singularity"):
            check_amplitude_Theta(Th)
    for Th in (1.0 + 1.1e-9, 0.336, 2.9):
        check_amplitude_Theta(Th)
    for bad in (0.0, -0.3, float("nan"), True):
        with pytest.raises(ParameterError, match="Theta: must be a finite number > 0"):
            check_amplitude_Theta(bad)
    # the Chain method is the same check
    with pytest.raises(ParameterError, match="is a singularity"):
        dl.preset("paper-hardening", Theta=3.0).check_amplitude_chain()


def test_site_rows_stacks_the_per_site_arrays_and_refuses_mixed_N(hardening):
    """site_rows (one concatenation) equals np.array of the rows bitwise; chains of different N
    are refused by name even where the total length would fit a (B, N) array (41 + 40 + 42 = 3 x 41)."""
    from duffing_lattice.params import site_rows
    rng = np.random.default_rng(3)
    chains = [hardening.replace(mu=hardening.mu + 0.1 * rng.standard_normal(hardening.N),
                                K=hardening.K * (1 + 0.1 * rng.standard_normal(hardening.N))) for _ in range(5)]
    for name in ("Lambda", "mu", "zeta_eps", "K"):
        rows = site_rows(chains, name)
        assert rows.shape == (5, hardening.N)
        np.testing.assert_array_equal(rows, np.array([getattr(c, name) for c in chains]))
    mixed = [dl.Chain(zeta_eps=0.3, mu=[0.0] * n, K=1.4) for n in (41, 40, 42)]
    with pytest.raises(ParameterError, match="chains: must share N"):
        site_rows(mixed, "mu")
