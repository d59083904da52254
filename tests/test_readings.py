"""Readings of the paper's soliton rules (analysis/readings.py) against independent references."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.signal import find_peaks, peak_prominences
from scipy.stats import binomtest

from duffing_lattice.analysis import readings as R
from duffing_lattice.analysis.localization import SolitonRule, classify_soliton
from duffing_lattice.analysis.statistics import clopper_pearson
from duffing_lattice.errors import ParameterError
from duffing_lattice.params import Chain
from duffing_lattice.status import CONVERGED, DIVERGED, IRREGULAR, PERIODIC

FLAT = np.ones(9)


def one(profile, reading, *, status=CONVERGED, reference=None, free=None, site=4):
    """Score a single hand-made profile."""
    p = np.asarray(profile, float)
    ref = np.full(p.size, 3.0) if reference is None else np.asarray(reference, float)
    fr = np.zeros(p.size) if free is None else np.asarray(free, float)
    return bool(R.score(p[None, :], np.array([status]), ref, fr, site, reading)[0])


# ----- hand-made profiles whose classification is known under each choice --------------------

def test_single_peak_on_background_is_a_soliton_and_two_equal_peaks_are_not():
    assert one([1, 1, 1, 1, 3, 1, 1, 1, 1], R.Reading())
    assert not one([1, 3, 1, 1, 1, 1, 1, 3, 1], R.Reading())          # ratio 1
    assert one([1, 1.4, 1, 1, 3, 1, 1, 1, 1], R.Reading())            # ratio 0.47
    assert not one([1, 1.6, 1, 1, 3, 1, 1, 1, 1], R.Reading())        # ratio 0.53


def test_no_peak_is_not_a_soliton():
    assert not one([1, 2, 3, 4, 5, 6, 7, 8, 9], R.Reading(band=(0.0, 10.0)))


def test_chain_ends_as_peaks():
    p = [2.0, 1, 1, 1, 3, 1, 1, 1, 1]                                 # the left end stands at 2/3
    assert one(p, R.Reading())
    assert not one(p, R.Reading(ends_are_peaks=True))


def test_excess_over_the_impurity_free_pattern():
    free = [1, 2, 1, 2, 1, 2, 1, 2, 1]
    p = [1, 2, 1, 2, 3.5, 2, 1, 2, 1]                                 # pattern + a bump at the impurity
    assert not one(p, R.Reading(band=(0.0, 10.0)), free=free)         # |A| peaks 2, 3.5, 2: ratio 0.57
    assert one(p, R.Reading(peak_profile="excess", band=(0.0, 10.0)), free=free)


def test_excess_ratio_fails_when_the_highest_excess_is_not_positive():
    free = [1, 5, 1, 5, 5, 5, 1, 5, 1]
    p = [1, 2, 1, 2, 3, 2, 1, 2, 1]                                   # below the pattern everywhere
    assert not one(p, R.Reading(peak_profile="excess", band=(0.0, 10.0)), free=free)


def test_prominence_drops_a_shoulder_peak():
    # interior peaks at 1 (1.7, prominence 0.02) and 3 (3.0); ratio 0.57 without a threshold
    p = [1.65, 1.7, 1.68, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    assert not one(p, R.Reading(), site=3)
    assert not one(p, R.Reading(prominence=0.005), site=3)            # 0.015 < 0.02: kept
    assert one(p, R.Reading(prominence=0.05), site=3)                 # 0.15 > 0.02: dropped


def test_highest_peak_at_the_impurity():
    p = [1, 1, 1, 1, 1, 1, 3, 1, 1]
    assert one(p, R.Reading(), site=4)
    assert not one(p, R.Reading(peak_at_impurity=True), site=4)
    assert one(p, R.Reading(peak_at_impurity=True), site=6)


def test_band_on_the_peak_or_at_the_impurity():
    p = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 2.0, 0.1, 0.1]               # REF = 1
    ref = np.ones(9)
    assert one(p, R.Reading(), reference=ref, site=4)
    assert not one(p, R.Reading(band_amplitude="impurity"), reference=ref, site=4)  # 0.1 < 0.25
    assert not one(p, R.Reading(), reference=np.full(9, 0.4), site=4)              # 2 > 4 * 0.4


def test_band_reference_from_the_impurity_free_chain():
    p = [0.1, 0.1, 0.1, 0.1, 1.0, 0.1, 0.1, 0.1, 0.1]
    ref, free = np.ones(9), np.full(9, 0.1)
    assert one(p, R.Reading(), reference=ref, free=free)
    assert not one(p, R.Reading(band_reference="impurity_free"), reference=ref, free=free)  # 1 > 0.4


@pytest.mark.parametrize("status, steady, bounded", [(CONVERGED, True, True), (PERIODIC, False, True),
                                                     (IRREGULAR, False, True), (DIVERGED, False, False)])
def test_steady_state_required_or_not(status, steady, bounded):
    p = [1, 1, 1, 1, 3, 1, 1, 1, 1]
    assert one(p, R.Reading(), status=status) is steady
    assert one(p, R.Reading(require_steady=False), status=status) is bounded


def test_non_finite_profiles_are_never_solitons():
    p = [1, 1, 1, 1, 3, 1, np.nan, 1, 1]
    assert not one(p, R.Reading(require_steady=False))


def test_bad_readings_and_shapes_are_parameter_errors():
    with pytest.raises(ParameterError):
        R.Reading(band_amplitude="centre")
    with pytest.raises(ParameterError):
        R.Reading(band=(4.0, 0.25))
    with pytest.raises(ParameterError):
        R.score(np.ones((2, 5)), np.zeros(3), np.ones(5), np.ones(5), 2)
    with pytest.raises(ParameterError):
        R.score(np.ones((2, 5)), np.zeros(2), np.ones(5), np.ones(5), 7)


# ----- against the per-sample reference implementation ---------------------------------------

def _random_profiles(seed, S=400, N=15):
    rng = np.random.default_rng(seed)
    P = rng.random((S, N)) * rng.random((S, 1))
    P[: S // 4] = rng.integers(0, 4, (S // 4, N))                    # plateaus and ties
    P[S // 4: S // 2, N // 2] += 2.0                                  # localized states
    return P


@pytest.mark.parametrize("ends, subtract, prom", list(itertools.product([False, True], [False, True],
                                                                        [0.0, 0.01, 0.05, 0.1])))
def test_score_equals_classify_soliton(ends, subtract, prom):
    rng = np.random.default_rng(7)
    P = _random_profiles(1)
    S, N = P.shape
    ref = rng.random(N) + 0.5
    free = rng.random(N) * 0.5
    status = rng.choice([CONVERGED, CONVERGED, PERIODIC, DIVERGED], S)
    REF = float(ref.max())
    rule = SolitonRule(ends_are_peaks=ends, subtract_reference=subtract, prominence=prom)
    expected = np.array([classify_soliton(p, s == CONVERGED, REF, rule, reference=free).soliton
                         for p, s in zip(P, status, strict=True)])
    got = R.score(P, status, ref, free, N // 2, R.Reading(ends_are_peaks=ends, prominence=prom,
                                                         peak_profile="excess" if subtract else "absolute"))
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(got, expected)


def test_literal_rule_set_is_classify_soliton_default():
    P = _random_profiles(2)
    N = P.shape[1]
    ref = np.full(N, 1.5)
    st = np.zeros(P.shape[0], int)
    expected = np.array([classify_soliton(p, True, 1.5).soliton for p in P])
    np.testing.assert_array_equal(R.score(P, st, ref, np.zeros(N), N // 2, R.RULE_SETS["literal"]), expected)
    assert R.RULE_SETS["literal"] == R.Reading()


@pytest.mark.parametrize("seed", [3, 4])
def test_local_maxima_and_prominences_equal_scipy(seed):
    P = _random_profiles(seed, S=200)
    mask, prom = R.local_maxima(P)
    for p, m, pr in zip(P, mask, prom, strict=True):
        idx, _ = find_peaks(p)
        np.testing.assert_array_equal(np.flatnonzero(m), idx)
        if idx.size:
            np.testing.assert_allclose(pr[idx], peak_prominences(p, idx)[0], rtol=0, atol=1e-12)


@pytest.mark.parametrize("ends, prom", [(False, 0.0), (True, 0.0), (False, 0.1), (True, 0.05)])
def test_local_maxima_equal_scipy_with_padding_and_flat_tops(ends, prom):
    """Rows of plateaus, ties and random values, padded or not: the compiled scan gives
    find_peaks' peaks and peak_prominences' values exactly (both are differences of samples)."""
    P = _random_profiles(11, S=300, N=9)
    P[::7] = np.round(P[::7] * 3) / 3
    mask, pr = R.local_maxima(P, ends_are_peaks=ends)
    for p, m, q in zip(P, mask, pr, strict=True):
        x = p
        if ends:
            pad = np.min(p) - 1.0 - abs(np.min(p))
            x = np.concatenate([[pad], p, [pad]])
        idx, _ = find_peaks(x)
        idx_in = idx - 1 if ends else idx
        np.testing.assert_array_equal(np.flatnonzero(m), idx_in)
        np.testing.assert_array_equal(q[idx_in], peak_prominences(x, idx)[0])
        assert np.all(np.isnan(np.delete(q, idx_in)))


@pytest.mark.parametrize("ends, subtract, prom", [(False, False, 0.0), (True, False, 0.0), (False, True, 0.0),
                                                  (False, False, 0.05), (True, True, 0.1)])
def test_peak_ratios_equal_classify_soliton(ends, subtract, prom):
    """The robustness finalize's peak and second-peak ratio, for all samples at once, against
    classify_soliton sample by sample (non-finite rows and a zero top peak included)."""
    from duffing_lattice.analysis.localization import peak_ratios
    P = _random_profiles(12)
    P[5, 3] = np.nan
    P[6] = 0.0
    P[7, 2] = np.inf
    rng = np.random.default_rng(12)
    REF = rng.random(P.shape[0]) + 0.5
    ref = rng.random(P.shape[1]) * 0.5
    rule = SolitonRule(ends_are_peaks=ends, subtract_reference=subtract, prominence=prom)
    peak, ratio = peak_ratios(P, REF, rule, reference=ref)
    for b, p in enumerate(P):
        c = classify_soliton(p, True, float(REF[b]), rule, reference=ref)
        np.testing.assert_array_equal([peak[b], ratio[b]], [c.peak, c.ratio])


def test_score_many_equals_score_one_at_a_time():
    P = _random_profiles(5)
    N = P.shape[1]
    rng = np.random.default_rng(5)
    ref, free = rng.random(N) + 0.5, rng.random(N) * 0.5
    st = rng.choice([CONVERGED, PERIODIC], P.shape[0])
    rds = R.enumerate_readings()
    many = R.score_many(P, st, ref, free, 3, rds)
    for k in range(0, len(rds), 17):
        np.testing.assert_array_equal(many[k], R.score(P, st, ref, free, 3, rds[k]))


# ----- statistics and the distance table -----------------------------------------------------

@pytest.mark.parametrize("k, n", [(0, 1000), (3, 1000), (631, 1000), (1000, 1000), (5, 12)])
def test_clopper_pearson_against_binomtest(k, n):
    """The readings use the one interval (beta quantiles, vectorised); scipy's binomtest finds the
    same quantiles by a root search, an independent route."""
    lo, hi = clopper_pearson(k, n)
    ci = binomtest(k, n).proportion_ci(method="exact")
    assert (lo, hi) == pytest.approx((ci.low, ci.high), abs=1e-12)
    many_lo, many_hi = R.clopper_pearson_many(np.array([k, 0, n]), n)
    assert (many_lo[0], many_hi[0]) == (lo, hi) and many_lo[1] == 0.0 and many_hi[2] == 1.0


def _shifted(h, s):
    return {r: {dl: v + (h if r == "hardening" else s) for dl, v in by.items()}
            for r, by in R.PAPER_ACCEPTANCE.items()}


def test_distance_on_a_known_table():
    assert R.rms_distance(R.PAPER_ACCEPTANCE) == 0.0
    assert R.rms_distance(_shifted(1.0, 1.0)) == pytest.approx(1.0)
    assert R.rms_distance(_shifted(2.0, 0.0)) == pytest.approx(math.sqrt(2.0))
    assert R.rms_distance(_shifted(2.0, 0.0), regimes=["hardening"]) == pytest.approx(2.0)
    assert R.rms_distance(_shifted(2.0, 0.0), regimes=["softening"]) == 0.0
    assert R.rms_distance(_shifted(3.0, -4.0)) == pytest.approx(math.sqrt((9 + 16) / 2))


def test_paper_table_is_the_papers():
    assert R.PAPER_ACCEPTANCE["hardening"] == {0.01: 97.1, 0.025: 63.1, 0.05: 4.0, 0.10: 0.4}
    assert R.PAPER_ACCEPTANCE["softening"] == {0.01: 100.0, 0.025: 95.3, 0.05: 56.8, 0.10: 25.9}


def _store(accept):
    """Stored samples whose literal classification accepts the first ``accept[regime][i]`` of 20."""
    N, S = 9, 20
    good = np.array([1, 1, 1, 1, 3, 1, 1, 1, 1.0])
    bad = np.array([1, 3, 1, 1, 1, 1, 1, 3, 1.0])
    out = {}
    for r, ks in accept.items():
        A = np.stack([np.stack([good if s < k else bad for s in range(S)]) for k in ks])
        out[r] = dict(A=A, status=np.zeros((len(ks), S), int), reference=np.full(N, 3.0),
                      impurity_free=np.ones(N), impurity_site=4, deltas=[0.01, 0.025, 0.05, 0.10])
    return out


def test_score_store_rates_intervals_and_table():
    data = _store({"hardening": [20, 12, 1, 0], "softening": [20, 19, 11, 5]})
    scored = R.score_store(data, [R.Reading(), R.Reading(peak_profile="excess")], setup="toy",
                           names={R.Reading(): "literal"})
    lit = scored[0]
    assert lit.name == "literal" and lit.accepted["hardening"] == {0.01: 20, 0.025: 12, 0.05: 1, 0.10: 0}
    assert lit.rates["softening"][0.05] == pytest.approx(55.0)
    lo, hi = lit.ci["softening"][0.05]
    ci = binomtest(11, 20).proportion_ci(method="exact")
    assert (lo, hi) == pytest.approx((100 * ci.low, 100 * ci.high))
    expected = math.sqrt(np.mean(np.square([100 - 97.1, 60 - 63.1, 5 - 4.0, 0 - 0.4,
                                            100 - 100, 95 - 95.3, 55 - 56.8, 25 - 25.9])))
    assert lit.distance == pytest.approx(expected)
    rows = R.table_rows(scored, top=1)
    assert [r["name"] for r in rows][-1] == "literal"
    md = R.markdown(rows)
    assert "**literal**" in md and md.count("\n") == len(rows) + 1
    # The labels' "|" separators are escaped: every row has as many cells as the header.
    import re
    lines = md.splitlines()
    cells = [len(re.split(r"(?<!\\)\|", line)) for line in lines]
    assert len(set(cells)) == 1 and "\\|" in lines[2]


def test_literal_row_is_shown_even_when_far():
    data = _store({"hardening": [20, 12, 1, 0], "softening": [20, 19, 11, 5]})
    rds = R.enumerate_readings()
    scored = R.score_store(data, rds, names={R.Reading(): "literal"})
    rows = R.table_rows(scored, top=3)
    assert len(rows) in (3, 4) and any(r["name"] == "literal" for r in rows)
    ranked = R.distance_table(scored)
    assert all(a.distance <= b.distance for a, b in zip(ranked, ranked[1:], strict=False))


def test_enumeration_covers_every_combination_once():
    rds = R.enumerate_readings()
    assert len(rds) == math.prod(len(v) for v in R.CHOICES.values())
    assert len({r.label() for r in rds}) == len(rds)
    assert R.Reading() in rds
    assert all(r.band == (0.5, 2.0) for r in R.enumerate_readings(band=(0.5, 2.0)))
    with pytest.raises(ParameterError):
        R.enumerate_readings({"ends": (True,)})


def test_named_rule_sets_are_readings():
    for name, rd in R.RULE_SETS.items():
        assert isinstance(rd, R.Reading), name


# ----- Eq. "incertezas" under each stiffness law ---------------------------------------------

def _nominal():
    mu = np.zeros(7)
    mu[3] = -5.0
    return Chain(zeta_eps=0.3, mu=mu, K=1.4, chi_l=(2.5,), sign=1, eps=0.01, Theta=0.336)


def test_perturbation_laws():
    nom = _nominal()
    U = np.random.default_rng(0).uniform(-1, 1, (3, nom.N))
    d = 0.05
    c = R.perturb(nom, d, U, "total")
    np.testing.assert_allclose(1 + nom.eps * c.mu, (1 + nom.eps * nom.mu) * (1 + d * U[1]))
    np.testing.assert_allclose(c.zeta_eps, nom.zeta_eps * (1 + d * U[0]))
    np.testing.assert_allclose(c.K, nom.K * (1 + d * U[2]))
    c = R.perturb(nom, d, U, "disorder")
    np.testing.assert_array_equal(c.mu[nom.mu == 0], 0.0)
    assert c.mu[3] == pytest.approx(-5.0 * (1 + d * U[1, 3]))
    c = R.perturb(nom, d, U, "disorder_scale")
    np.testing.assert_allclose(c.mu - nom.mu, 5.0 * d * U[1])
    c = R.perturb(nom, d, U, "natural_frequency")
    np.testing.assert_allclose(np.sqrt((1 + nom.eps * c.mu) / (1 + nom.eps * nom.mu)), 1 + d * U[1])


@pytest.mark.parametrize("law", R.STIFFNESS_LAWS)
def test_perturb_many_is_perturb_of_each_draw(law):
    nom = _nominal()
    U = np.random.default_rng(2).uniform(-1, 1, (5, 3, nom.N))
    many = R.perturb_many(nom, 0.07, U, law, ("zeta", "stiffness"))
    assert [c == R.perturb(nom, 0.07, U[b], law, ("zeta", "stiffness")) for b, c in enumerate(many)] == [True] * 5
    np.testing.assert_array_equal(many[2].K, nom.K)
    with pytest.raises(ParameterError, match="U: must have shape"):
        R.perturb_many(nom, 0.1, U[0], law)


def test_perturbing_a_subset_keeps_the_others_nominal():
    nom = _nominal()
    U = np.random.default_rng(1).uniform(-1, 1, (3, nom.N))
    c = R.perturb(nom, 0.1, U, "total", ("zeta",))
    np.testing.assert_array_equal(c.mu, nom.mu)
    np.testing.assert_array_equal(c.K, nom.K)
    assert not np.array_equal(c.zeta_eps, nom.zeta_eps)
    c = R.perturb(nom, 0.1, U, "total", ("stiffness", "forcing"))
    np.testing.assert_array_equal(c.zeta_eps, nom.zeta_eps)
    with pytest.raises(ParameterError):
        R.perturb(nom, 0.1, U[:2], "total")
    with pytest.raises(ParameterError):
        R.SampleSetup(perturbed=("mass",))


def test_rule_set_lookup_and_setups():
    assert R.rule_set("literal") == R.Reading()
    assert set(R.RULE_SET_SETUPS) == set(R.RULE_SETS)
    with pytest.raises(ParameterError, match="paper-hardening-fit"):
        R.rule_set("paper")


def test_hardening_fit_ignores_the_bulk_pattern_that_the_literal_rule_sees():
    # A flat impurity-free bulk at 0.21 with a bump of 0.26 at one site and the soliton (0.5) at
    # the impurity: |A_n| peaks 0.26 / 0.5 = 0.52 (literal: rejected); the excess over the
    # pattern has peaks 0.05 / 0.29 = 0.17 (fit: accepted).
    free = np.full(9, 0.21)
    p = free.copy()
    p[1], p[4] = 0.26, 0.5
    assert not one(p, R.rule_set("literal"), reference=p, free=free)
    assert one(p, R.rule_set("paper-hardening-fit"), reference=p, free=free)


def test_csv_and_markdown_with_a_regime_missing():
    data = _store({"hardening": [20, 12, 1, 0], "softening": [20, 19, 11, 5]})
    soft = {"softening": data["softening"]}
    scored = R.score_store(data, [R.Reading()], setup="both", names={R.Reading(): "literal"})
    scored += R.score_store(soft, [R.Reading()], setup="soft-only")
    assert math.isnan(scored[1].distance) and scored[1].distance_regime["softening"] >= 0
    rows = R.table_rows(scored, top=None, key="softening")
    text = R.csv_text(rows)
    assert text.splitlines()[0].startswith("rank,name,setup,reading,distance")
    assert len(text.splitlines()) == 3
    md = R.markdown(rows)
    assert "| - |" in md or "| - " in md
