"""analysis/: validation protocol options (D6), exact binomial intervals, the one max|u| and
the 1-DOF helpers' single homes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.stats import binom

import duffing_lattice as dl
from duffing_lattice.analysis import localization, one_dof as od, statistics, validation
from duffing_lattice.equations import reconstruct as rc


# --- D6: validate_chain passes terms to both amplitude runs ---------------------------------------
def test_validate_chain_passes_terms_to_the_order1_run(monkeypatch, hardening):
    calls: list[tuple[str, dict]] = []

    def fake_simulate(chain, model, **kw):
        calls.append((model, kw))
        return "lattice-result"

    def fake_steady_state(chain, model, **kw):
        calls.append((model, kw))
        return model

    monkeypatch.setattr(validation, "simulate", fake_simulate)
    monkeypatch.setattr(validation, "steady_state", fake_steady_state)
    v = validation.validate_chain(hardening, terms="paper")
    by_model = dict(calls)
    # order 1 has no terms of its own, but its reconstruction (u amplitude, E_c) adds the
    # lambda-coupling of "derived" only: the chosen terms must reach it.
    assert by_model["order1"]["terms"] == "paper"
    assert by_model["order2"]["terms"] == "paper"
    assert (v.order1, v.order2) == ("order1", "order2")


def test_the_order1_reconstruction_depends_on_terms(hardening):
    """Why D6 matters: on the fixed-end paper chain the lambda-coupling term is non-zero."""
    A = np.full(hardening.N, 0.2 + 0.1j)
    d = rc.amplitude(rc.harmonics(A, hardening, order=1, terms="derived"), hardening.Theta)
    p = rc.amplitude(rc.harmonics(A, hardening, order=1, terms="paper"), hardening.Theta)
    assert np.max(np.abs(d - p)) > 1e-4


# --- Clopper-Pearson ----------------------------------------------------------------------------
@pytest.mark.parametrize("k, n", [(1, 10), (3, 10), (517, 1000), (999, 1000), (0, 7), (7, 7)])
def test_clopper_pearson_is_the_exact_interval(k, n):
    """The definition (Clopper & Pearson 1934): P(X >= k | lo) = P(X <= k | hi) = alpha / 2,
    evaluated with the binomial distribution itself, not with the beta quantiles used inside."""
    lo, hi = statistics.clopper_pearson(k, n)
    if k > 0:
        assert binom.sf(k - 1, n, lo) == pytest.approx(0.025, rel=1e-8)
    else:
        assert lo == 0.0
    if k < n:
        assert binom.cdf(k, n, hi) == pytest.approx(0.025, rel=1e-8)
    else:
        assert hi == 1.0


def test_clopper_pearson_tabulated_value():
    # R: binom.test(5, 10)$conf.int = 0.1870860 0.8129140
    lo, hi = statistics.clopper_pearson(5, 10)
    assert (lo, hi) == pytest.approx((0.1870860, 0.8129140), abs=5e-8)
    assert np.isnan(statistics.clopper_pearson(0, 0)).all()


def test_rsd_summary_is_gone():
    assert not hasattr(statistics, "rsd_summary")


def test_localization_ratio():
    assert localization.localization_ratio(np.array([1.0, 1.0, 4.0, 1.0])) == 4.0
    assert np.isnan(localization.localization_ratio(np.zeros(3)))


# --- one home for Pi, max|u|, the Theta check ---------------------------------------------------
def test_one_dof_uses_the_reconstruction_pi_and_max():
    assert od.Pi_1 is rc.Pi_1 and od.Pi_2 is rc.Pi_2
    c = dl.preset("one-dof-hardening", Theta=0.336)
    a, g = od.response_roots(c, a_max=5.0)
    Lam, zeta = float(c.Lambda[0]), float(c.zeta_eps[0])
    got = od.displacement_amplitude(a, g, Lam, zeta, c.Theta, c.eps, c.sign)
    # the same steady state through the chain reconstruction (mu = 0, N = 1, no coupling)
    for aj, gj, uj in zip(a, g, got, strict=True):
        A = np.array([0.5 * aj * np.exp(-1j * gj)])
        ref = rc.amplitude(rc.harmonics(A, c, order=1), c.Theta)[0]
        assert uj == pytest.approx(ref, rel=1e-13)


def test_amplitude_refines_beyond_the_grid():
    """A peak between samples: cos(x - phi) with phi off the grid peaks at exactly 1."""
    co = {1: np.array([np.exp(-1j * 0.123456789)]), 3: np.array([0.0j])}
    assert rc.amplitude(co, 1.0, samples=16)[0] == pytest.approx(1.0, rel=1e-14)
    # non-integer harmonic keys (frequency-response models) and NaN sites
    co = {1.0: np.array([1.0 + 0j, np.nan]), 2.5: np.array([0.5 + 0j, 0.0])}
    out = rc.amplitude(co, 0.4)
    assert out[0] == pytest.approx(1.5, rel=1e-12) and np.isnan(out[1])


@pytest.mark.parametrize("Theta", [1.0, 3.0, 1.0 + 5e-10])
def test_one_theta_singularity_check(Theta):
    with pytest.raises(dl.ParameterError, match="Theta") as info:
        od.response_roots(dl.preset("one-dof-hardening").replace(Theta=Theta))
    with pytest.raises(dl.ParameterError) as info2:
        dl.preset("one-dof-hardening").replace(Theta=Theta).check_amplitude_chain()
    assert str(info.value) == str(info2.value)


def test_frequency_response_is_frozen():
    fr = od.frequency_response("one-dof-hardening", [0.336], a_max=5.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fr.a = fr.a  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        fr.a[0, 0] = 1.0
