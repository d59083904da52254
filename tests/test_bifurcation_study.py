"""The bifurcation study (issue 15, beyond the paper) at tiny size: the stored numbers are those of
the library functions it calls, its tables and figures are made from the store."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import duffing_lattice as dl
from duffing_lattice.analysis.coexistence import coexistence_scan
from duffing_lattice.errors import ParameterError
from duffing_lattice.execution import run_study
from duffing_lattice.executors import SerialExecutor
from duffing_lattice.plots import figures
from duffing_lattice.solvers.bifurcation import fold_curve, two_parameter_curves
from duffing_lattice.solvers.continuation import continuation
from duffing_lattice.studies import STUDIES, get_study
from duffing_lattice.studies.bifurcation import fold_rows, tables


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bif")
    return out, run_study("bifurcation", None, quick=True, out=out, executor=SerialExecutor()).dataset.load()


def test_registered_after_continuation():
    # it reads no other study's store, but runs after continuation, whose branches it extends
    assert STUDIES.index("bifurcation") > STUDIES.index("continuation")
    cfg = get_study("bifurcation").config(quick=True)
    assert cfg.N == 5 and cfg.parts == ("overlay", "fold_curves", "coexistence")


def test_overlay_folds_are_the_continuation_folds(quick):
    _, ds = quick
    cfg = get_study("bifurcation").config(quick=True)
    c = dl.preset("paper-hardening", N=5)
    lo, hi = cfg.Theta_range_hardening
    br = continuation(c, "Theta", lo, hi, model="order2", ds=1e-2, A0=None, max_points=cfg.max_points)
    stored = ds.fold_Theta.sel(regime="hardening", model="order2").values
    np.testing.assert_allclose(stored[np.isfinite(stored)], sorted(s.param for s in br.folds), rtol=0, atol=1e-12)
    lat = ds.fold_Theta.sel(regime="hardening", model="lattice").values
    assert np.isfinite(lat).sum() == 2                       # the lattice's own two folds
    # order 2 places each within 5e-4 of the lattice's (N = 5, eps = 0.01)
    assert all(abs(r["minus_lattice"]) < 5e-4 for r in fold_rows(ds) if r["model"] == "order2")
    stable = ds.branch_stable.sel(regime="hardening", model="lattice").values
    assert {0, 1} <= set(np.unique(stable))                  # the middle branch is unstable


def test_fold_curve_is_the_library_curve(quick):
    _, ds = quick
    cfg = get_study("bifurcation").config(quick=True)
    c = dl.preset("paper-hardening", N=5)
    lo, hi = cfg.Theta_range_hardening
    br = continuation(c.replace(Theta=lo), "Theta", lo, hi, ds=1e-2, A0="rest", max_points=cfg.max_points)
    up = fold_curve(c.replace(Theta=lo), br.folds[0], ("Theta", "K"), bounds2=(1.2, 1.6), direction=1.0, ds=1e-2,
                    ds_max=0.1, max_points=cfg.curve_points)
    s = ds.sel(curve="hardening:fold:K")
    p1, p2 = s.curve_p1.values, s.curve_p2.values
    k = int(np.flatnonzero(np.isclose(p1, up.p1[0], rtol=0, atol=1e-14))[0])
    np.testing.assert_allclose(p1[k:k + len(up.p1)], up.p1, rtol=0, atol=1e-14)
    np.testing.assert_allclose(p2[k:k + len(up.p2)], up.p2, rtol=0, atol=1e-14)
    assert np.all(np.diff(p2[np.isfinite(p2)]) > 0)           # one curve through the fold, K increasing
    # the same curves from the API the CLI calls
    curves = two_parameter_curves(c, "Theta", "K", lo, hi, bounds2=(1.2, 1.6), kinds=("fold",), directions=(1.0,),
                                  A0="rest", max_points=cfg.curve_points, branch_max_points=cfg.max_points)
    assert len(curves) == len(br.folds)
    np.testing.assert_allclose(curves[0].p2, up.p2, rtol=0, atol=1e-14)


def test_coexistence_counts_are_the_scan(quick):
    _, ds = quick
    cfg = get_study("bifurcation").config(quick=True)
    out = coexistence_scan(dl.preset("paper-hardening", N=5), list(cfg.coexistence_Thetas), n_random=2, seed=cfg.seed,
                           n_deflation_random=1, max_attempts=6)
    for k in ("n_states", "n_stable", "n_stable_localized", "n_time_domain", "time_domain_matched"):
        np.testing.assert_array_equal(ds[k].values, out[k])


def test_tables_and_figures(quick):
    out, ds = quick
    t = tables(ds)
    assert set(t) == {"bifurcation-folds.md", "bifurcation-coexistence.md"}
    assert "beyond the paper" in t["bifurcation-folds.md"] and "quick run" in t["bifurcation-folds.md"]
    names = sorted(p.name for p in figures(ds, out))
    assert names == sorted(f"bifurcation-{n}.{e}" for n in ("overlay", "fold-curves", "coexistence")
                           for e in ("png", "pdf"))


def test_fold_accuracy_orders_from_the_store():
    # finalize fits log|sigma_k - sigma_L| against log eps: exact powers give exact orders
    study = get_study("bifurcation")
    cfg = study.config({"parts": ["fold_accuracy"]})
    eps = np.array(cfg.accuracy_eps)
    ds = xr.Dataset({"accuracy_sigmaL": (("eps",), np.ones(eps.size)),
                     "accuracy_sigma1": (("eps",), 1.0 + 3.0 * eps),
                     "accuracy_sigma2": (("eps",), 1.0 - 0.5 * eps ** 2)}, coords={"eps": eps})
    ds = study.finalize(ds, cfg)
    assert float(ds.accuracy_order1) == pytest.approx(1.0, abs=1e-9)
    assert float(ds.accuracy_order2) == pytest.approx(2.0, abs=1e-9)
    assert "Fitted orders in eps: order 1 1.00, order 2 2.00" in tables(ds)["bifurcation-fold-accuracy.md"]


def test_config_errors():
    with pytest.raises(ParameterError, match="parts: branch_points needs the hardening regime"):
        get_study("bifurcation").config({"regimes": ["softening"], "parts": ["branch_points"]})
    with pytest.raises(ParameterError, match="curves: item 0"):
        get_study("bifurcation").config({"curves": ["hardening:fold:eps"]})
    with pytest.raises(ParameterError, match="kinds"):
        two_parameter_curves(dl.preset("paper-hardening", N=5), "Theta", "K", 0.336, 0.34, bounds2=(1.2, 1.6),
                             kinds=("bp",))
