"""Issue 13 in the robustness study: the same draws under every perturbation law, the stored end
states every reading needs, the start and model options, the readings step and its tables."""

from __future__ import annotations

import numpy as np
import pytest

from duffing_lattice import report
from duffing_lattice.analysis import readings as rd
from duffing_lattice.analysis.localization import classify_soliton
from duffing_lattice.errors import ParameterError
from duffing_lattice.execution import run_study
from duffing_lattice.status import Status
from duffing_lattice.studies import get_study
from duffing_lattice.studies.base import sample_rng
from duffing_lattice.studies.common import REGIMES, regime_chain
from duffing_lattice.studies.robustness import (RULE_VARIANTS, VARIANT_READINGS, perturbed_chain, readings_tables,
                                                scored_readings, stored_readings)

TINY = {"samples": 3, "chunk": 3, "deltas": [0.01, 0.1], "terms": ["derived"], "case": {"N": 13},
        "t_max_periods": 300.0}


def _old_perturbed_chain(nominal, delta, rng, stiffness_law="total"):
    """The study's perturbed_chain before issue 13 (kept here to pin the draws bit for bit)."""
    U_zeta, U_k, U_F = rng.uniform(-1.0, 1.0, (3, nominal.N))
    zeta = nominal.zeta_eps * (1.0 + delta * U_zeta)
    if stiffness_law == "total":
        mu = nominal.mu + delta * U_k * (1.0 / nominal.eps + nominal.mu)
    else:
        mu = nominal.mu * (1.0 + delta * U_k)
    return nominal.replace(zeta_eps=zeta, mu=mu, K=nominal.K * (1.0 + delta * U_F))


@pytest.mark.parametrize("law", ["total", "disorder"])
@pytest.mark.parametrize("regime", REGIMES)
def test_perturbed_chain_is_bitwise_the_old_draw(regime, law):
    nominal = regime_chain(regime, {}, Theta=0.336 if regime == "hardening" else 0.312)
    for idl, delta in enumerate((0.01, 0.025, 0.05, 0.10)):
        for s in range(5):
            key = (20261214, REGIMES.index(regime), idl, s)
            new = perturbed_chain(nominal, delta, sample_rng(*key), law)
            old = _old_perturbed_chain(nominal, delta, sample_rng(*key), law)
            for f in ("zeta_eps", "mu", "K"):
                assert np.array_equal(getattr(new, f), getattr(old, f)), (f, delta, s)


def test_perturbed_subset_leaves_the_others_nominal():
    nominal = regime_chain("hardening", {})
    c = perturbed_chain(nominal, 0.05, sample_rng(1, 0, 0, 0), perturbed=("zeta",))
    assert np.array_equal(c.mu, nominal.mu) and np.array_equal(c.K, nominal.K)
    assert not np.array_equal(c.zeta_eps, nominal.zeta_eps)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return run_study("robustness", TINY, out=tmp_path_factory.mktemp("rob")).dataset.load()


def test_end_states_and_references_are_stored_complex(tiny):
    ds = tiny
    for v in ("A_phase", "reference_A_phase", "clean_A_phase", "impurity_site"):
        assert v in ds
    assert ds.A_phase.dims == ds.A_abs.dims
    nominal = regime_chain("hardening", {"N": 13}, Theta=0.336)
    assert int(ds.impurity_site.sel(terms="derived", regime="hardening")) == nominal.disordered_site
    # The stored phase is the solver's: |A| e^{i phi} is the complex end state of the reference.
    from duffing_lattice.studies.common import solve_many
    r = solve_many([nominal], t_max=300.0 * 2 * np.pi / 0.336)
    A = (ds.reference_A_abs * np.exp(1j * ds.reference_A_phase)).sel(terms="derived", regime="hardening").values
    np.testing.assert_allclose(A, r["A"][0], rtol=0, atol=1e-12)


def test_variant_readings_equal_classify_soliton(tiny):
    ds = tiny
    for name, rule in RULE_VARIANTS.items():
        for idx in np.ndindex(ds.status.shape):
            c = classify_soliton(ds.A_abs.values[idx], int(ds.status.values[idx]) == int(Status.CONVERGED),
                                 float(ds.REF.values[idx[:2]]), rule, reference=ds.clean_A_abs.values[idx[:2]])
            assert bool(ds.soliton.sel(rule=name).values[idx]) == c.soliton, (name, idx)
    assert list(VARIANT_READINGS) == list(RULE_VARIANTS)


def test_readings_step_matches_score_store(tiny):
    ds = tiny
    readings = stored_readings(ds)
    assert readings[: len(rd.enumerate_readings())] == rd.enumerate_readings()
    assert all(r in readings for r in rd.RULE_SETS.values())
    assert ds.reading_rate.dims == ("reading", "terms", "regime", "delta")
    # The stored counts are those of score_store on the stored samples.
    data = {str(g): {"A": ds.A_abs.values[0, i], "status": ds.status.values[0, i],
                     "reference": ds.reference_A_abs.values[0, i], "impurity_free": ds.clean_A_abs.values[0, i],
                     "impurity_site": int(ds.impurity_site.values[0, i]), "deltas": ds.delta.values}
            for i, g in enumerate(ds.regime.values)}
    scored = rd.score_store(data, readings)
    for k in (0, 17, len(readings) - 1):
        for i, g in enumerate(ds.regime.values):
            got = ds.reading_accepted.values[k, 0, i]
            assert list(got) == [scored[k].accepted[str(g)][float(d)] for d in ds.delta.values]
    # The literal reading gives the literal acceptance of the study.
    lit = ds.reading_accepted.sel(reading=rd.Reading().label()).values
    np.testing.assert_array_equal(lit, ds.accepted.sel(rule="literal").values)
    assert str(ds.reading_name.sel(reading=rd.Reading().label()).values) == "literal"
    # Deltas 1 % and 10 % only: no distance to the paper's eight cells.
    assert np.all(np.isnan(ds.reading_distance.values))


def test_readings_tables(tiny, tmp_path):
    tables = readings_tables(tiny, top=3)
    assert set(tables) == {"robustness-readings.csv", "robustness-readings.md"}
    md = tables["robustness-readings.md"]
    for name in rd.RULE_SETS:
        assert f"**{name}**" in md
    csv = tables["robustness-readings.csv"].splitlines()
    assert csv[0].startswith("rank,name,setup,reading,distance")
    assert len(csv) == 1 + tiny.sizes["reading"]
    rows = scored_readings(tiny)
    assert rows[0].reading == rd.enumerate_readings()[0]
    # written beside the store with the study's other tables: the Markdown as made (not a quick
    # run), the CSV with its `quick` column
    paths = {p.name: p for p in report.write_tables(tiny, tmp_path)}
    assert set(tables) <= set(paths)
    assert paths["robustness-readings.md"].read_text() == readings_tables(tiny)["robustness-readings.md"]
    written = paths["robustness-readings.csv"].read_text().splitlines()
    assert written[0] == csv[0] + ",quick" and len(written) == len(csv)
    assert all(line.endswith(",false") for line in written[1:])


def test_rules_and_start_options(tmp_path):
    cfg = dict(TINY, samples=2, chunk=2, deltas=[0.05], regimes=["softening"], rules="paper-softening-fit",
               start="continuation", continuation_steps=2, readings=False)
    ds = run_study("robustness", cfg, out=tmp_path / "c").dataset
    assert list(ds.rule.values)[0] == "paper-softening-fit" and "reading_rate" not in ds
    # The accepted count is the rule set's score of the stored samples.
    ok = rd.score(ds.A_abs.values[0, 0, 0], ds.status.values[0, 0, 0], ds.reference_A_abs.values[0, 0],
                  ds.clean_A_abs.values[0, 0], int(ds.impurity_site.values[0, 0]), rd.rule_set("paper-softening-fit"))
    assert int(ds.accepted.sel(rule="paper-softening-fit").values[0, 0, 0]) == int(ok.sum())
    with pytest.warns(UserWarning, match="fitted under"):
        run_study("robustness", dict(cfg, start="rest"), out=tmp_path / "r")


def test_lattice_model_tiny(tmp_path):
    cfg = dict(TINY, model="lattice", samples=5, lattice_samples=2, chunk=2, deltas=[0.01], regimes=["hardening"],
               t_max_periods=20.0, lattice_samples_per_period=20)
    ds = run_study("robustness", cfg, out=tmp_path).dataset
    assert ds.sizes["sample"] == 2
    assert set(np.unique(ds.status.values)) <= {int(Status.CONVERGED), int(Status.PERIODIC)}
    assert np.all(np.isfinite(ds.A_abs.values)) and np.all(np.isfinite(ds.reference_A_abs.values))


@pytest.mark.parametrize("over, msg", [
    ({"rules": "paper"}, "rules: unknown rule set 'paper'"),
    ({"model": "lattice"}, "terms: the lattice model has no order-2 terms"),
    ({"model": "lattice", "terms": ["derived"], "start": "warm"}, "start: the lattice model starts from rest"),
    ({"stiffness_law": "omega"}, "stiffness_law: must be one of"),
    ({"perturbed": []}, "perturbed: must not be empty"),
    ({"readings": 1}, "readings: must be true or false"),
])
def test_config_errors(over, msg):
    with pytest.raises(ParameterError, match=msg):
        get_study("robustness").config(over)


def test_reproduced_cells_counts_the_intervals_that_hold_the_papers_value():
    import xarray as xr

    from duffing_lattice.studies.robustness import reproduced_cells
    dims = ("reading", "terms", "regime", "delta")
    coords = {"reading": ["a", "b"], "terms": ["derived"], "regime": ["hardening"], "delta": [0.01, 0.025]}
    rate = np.array([[[[97.0, 50.0]]], [[[90.0, 63.0]]]])
    ds = xr.Dataset({"reading_rate": (dims, rate), "reading_ci_low": (dims, rate - 1.0),
                     "reading_ci_high": (dims, rate + 1.0)}, coords=coords)
    lines = reproduced_cells(ds, "derived").splitlines()
    # 97.1 lies in [96, 98] (reading a) only; 63.1 in [62, 64] (reading b) only
    assert lines[2] == "| hardening | 1 | 97.1 | 1 of 2 | a: 97.0 |"
    assert lines[3] == "| hardening | 2.5 | 63.1 | 1 of 2 | b: 63.0 |"
    assert len(lines) == 4
