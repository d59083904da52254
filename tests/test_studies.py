"""Studies: tiny runs of each, resume after a kill, classification rules, intervals, bad configs."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest

from duffing_lattice import plots, report
from duffing_lattice.analysis.localization import SolitonRule, classify_soliton, profile_peaks
from duffing_lattice.analysis.statistics import clopper_pearson, rsd
from duffing_lattice.execution import ProcessExecutor, SerialExecutor, run_study
from duffing_lattice.params import ParameterError
from duffing_lattice.store import open_zarr
from duffing_lattice.studies.base import STATUS_CODES, get_study, sample_rng

TINY = {
    "continuation": {"cases": ["one-dof-hardening"], "max_points": 80},
    "robustness": {"samples": 3, "chunk": 3, "deltas": [0.01, 0.1], "terms": ["derived"], "case": {"N": 13},
                   "t_max_periods": 300.0},
    "saturation": {"C_l1": [0.025], "N": [5, 9], "n_Theta": 2, "t_max_periods": 200.0},
    "disorder-sweep": {"n_disorder": 2, "n_Theta": 2, "polarities": ["negative"], "regimes": ["hardening"],
                       "case": {"N": 11}, "t_max_periods": 150.0},
    "time-evolution": {"t_max": 2000.0, "n_times": 40, "case": {"N": 11}},
    "disorder-toggle": {"periods": 30, "on_period": 5, "off_period": 20, "method": "DOP853", "case": {"N": 9}},
    "nonlinear-coupling": {"C_nl1": [0.0, 0.02], "n_Theta": 2, "regimes": ["softening"], "case": {"N": 11},
                           "t_max_periods": 150.0},
    "one-dof": {"n_Theta": 21, "n_validation": 1, "validation_chunk": 1, "n_cycles": 40, "n_discard": 20,
                "points_per_cycle": 100},
    "validation": {"F": [700.0], "lattice_method": "DOP853", "periods": 40, "discard": 20, "samples_per_period": 100,
                   "surface_n_Theta": 2, "surface_lattice_every": 2, "case": {"N": 11}, "regimes": ["hardening"]},
}


@pytest.mark.parametrize("name", sorted(TINY))
def test_each_study_at_tiny_size(name, tmp_path):
    run = run_study(name, TINY[name], out=tmp_path)
    ds = open_zarr(run.path)
    assert run.path == tmp_path / f"{name}.zarr" and not (tmp_path / f"{name}.zarr.partial").exists()
    assert ds.attrs["study"] == name and ds.attrs["package_version"] and ds.attrs["git_revision"]
    cfg = json.loads(ds.attrs["config"])
    assert all(cfg[k] == v for k, v in TINY[name].items())
    statuses = [v for k, v in ds.data_vars.items() if k.endswith("status")]
    assert statuses and all(int(v.min()) >= 0 for v in statuses)  # every task ran and recorded a status
    for v in ds.data_vars.values():
        assert v.attrs.get("long_name") or v.attrs.get("flag_meanings") or v.dims == (), v.name
    figs = plots.figures(ds, tmp_path)
    assert figs
    for f in figs:
        head = Path(f).read_bytes()[:8]
        assert head.startswith(b"\x89PNG") or head.startswith(b"%PDF"), f
        assert Path(f).stat().st_size > 2000


def test_robustness_tiny_dimensions_and_table(tmp_path):
    run = run_study("robustness", TINY["robustness"], out=tmp_path)
    ds = run.dataset
    assert ds.sizes["sample"] == 3 and ds.sizes["delta"] == 2 and ds.sizes["site"] == 13
    assert ds.A_abs.dims == ("terms", "regime", "delta", "sample", "site")
    assert set(ds.rule.values) >= {"literal", "ends_are_peaks", "subtract_reference"}
    paths = report.write_tables(open_zarr(run.path), tmp_path)
    md = Path(paths[1]).read_text()
    assert "| delta (%) | Hardening case (%) | Softening case (%) |" in md
    csv = Path(paths[0]).read_text().splitlines()
    assert csv[0].startswith("terms,regime,delta_percent,accepted,samples,rate_percent,ci95_low_percent")
    assert len(csv) == 1 + 2 * 2


def test_results_do_not_depend_on_the_executor(tmp_path):
    cfg = dict(TINY["robustness"], samples=4, chunk=2, model="order1", deltas=[0.05])
    a = run_study("robustness", cfg, out=tmp_path / "serial", executor=SerialExecutor()).dataset
    b = run_study("robustness", cfg, out=tmp_path / "proc", executor=ProcessExecutor(2)).dataset
    for v in ("status", "A_abs", "u_amplitude", "nfev"):
        np.testing.assert_array_equal(a[v].values, b[v].values)


def test_seeds_are_per_sample():
    x = sample_rng(7, 0, 1, 5).uniform(size=3)
    spawned = np.random.SeedSequence(7).spawn(1)[0]  # spawn_key (0,)
    assert np.array_equal(np.random.default_rng(np.random.SeedSequence(7, spawn_key=(0,))).uniform(size=3),
                          np.random.default_rng(spawned).uniform(size=3))
    assert np.array_equal(x, sample_rng(7, 0, 1, 5).uniform(size=3))
    assert not np.array_equal(x, sample_rng(7, 0, 1, 6).uniform(size=3))


def _cli(*args):
    return [sys.executable, "-m", "duffing_lattice", "study", *args]


def test_resume_after_kill_equals_uninterrupted_run(tmp_path):
    sets = ["--set", "samples=16", "--set", "chunk=1", "--set", 'model="order1"', "--set", 'regimes=["hardening"]', "--set", "deltas=[0.01]", "--set", 'terms=["derived"]',
            "--set", "case={N = 13}", "--set", "t_max_periods=300.0", "--quiet", "--executor", "serial"]
    out = tmp_path / "killed"
    p = subprocess.Popen(_cli("robustness", "--out", str(out), *sets), stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    partial = out / "robustness.zarr.partial"
    deadline = time.time() + 120
    done = 0
    import zarr
    while time.time() < deadline:
        time.sleep(0.05)
        if (partial / "task_done").exists():
            try:
                done = int(np.sum(zarr.open_group(str(partial), mode="r")["task_done"][:]))
            except Exception:
                done = 0
            if done >= 3:
                break
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert 3 <= done < 16, "the run should be killed mid-way"
    assert not (out / "robustness.zarr").exists()
    r = subprocess.run(_cli("robustness", "--out", str(out), "--resume", *sets), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    resumed = open_zarr(out / "robustness.zarr")
    full = subprocess.run(_cli("robustness", "--out", str(tmp_path / "full"), *sets), capture_output=True, text=True)
    assert full.returncode == 0, full.stderr
    ref = open_zarr(tmp_path / "full" / "robustness.zarr")
    for v in ("status", "A_abs", "u_amplitude", "soliton", "acceptance_rate"):
        np.testing.assert_array_equal(resumed[v].values, ref[v].values)


def test_resume_refuses_another_config(tmp_path):
    cfg = dict(TINY["robustness"], samples=4, chunk=1, model="order1", regimes=["hardening"], deltas=[0.05])
    run_study("robustness", cfg, out=tmp_path, stop_after=1)
    assert (tmp_path / "robustness.zarr.partial").exists()
    with pytest.raises(ParameterError, match="another configuration"):
        run_study("robustness", dict(cfg, seed=1), out=tmp_path, resume=True)
    run = run_study("robustness", cfg, out=tmp_path, resume=True)
    assert run.tasks_run == run.tasks_total - 1


# --- classification rules on hand-made profiles --------------------------------------------------
def profile(peaks):
    x = np.full(21, 0.05)
    for i, v in peaks.items():
        x[i] = v
    return x


def test_one_peak_is_a_soliton():
    c = classify_soliton(profile({10: 1.0}), True, REF=1.0)
    assert c.soliton and c.n_peaks == 1 and c.ratio == 0.0


@pytest.mark.parametrize("second, expected", [(0.49, True), (0.51, False)])
def test_second_peak_ratio_threshold(second, expected):
    c = classify_soliton(profile({10: 1.0, 4: second}), True, REF=1.0)
    assert c.n_peaks == 2 and c.ratio == pytest.approx(second) and c.soliton is expected


@pytest.mark.parametrize("peak, expected", [(0.24, False), (0.26, True), (3.9, True), (4.1, False)])
def test_amplitude_band(peak, expected):
    assert classify_soliton(profile({10: peak}), True, REF=1.0).soliton is expected


def test_not_converged_is_never_a_soliton():
    assert not classify_soliton(profile({10: 1.0}), False, REF=1.0).soliton


def test_open_choices_change_the_verdict():
    x = profile({10: 1.0})
    x[0] = 0.7  # a high chain end
    assert classify_soliton(x, True, 1.0).soliton                                  # ends are not peaks
    assert not classify_soliton(x, True, 1.0, SolitonRule(ends_are_peaks=True)).soliton
    bumpy = profile({10: 1.0, 4: 0.6})
    ref = profile({4: 0.58})                                                       # the bump is the reference pattern
    assert not classify_soliton(bumpy, True, 1.0).soliton
    assert classify_soliton(bumpy, True, 1.0, SolitonRule(subtract_reference=True), reference=ref).soliton
    small = profile({10: 1.0, 7: 0.58, 8: 0.6, 9: 0.59})   # a bump on the flank of the main peak: prominence 0.01
    assert not classify_soliton(small, True, 1.0).soliton
    assert classify_soliton(small, True, 1.0, SolitonRule(prominence=0.05)).soliton
    np.testing.assert_array_equal(profile_peaks(profile({3: 1.0, 12: 0.5})), [3, 12])


@pytest.mark.parametrize("k, n", [(0, 10), (3, 10), (10, 10), (517, 1000), (999, 1000)])
def test_clopper_pearson_matches_exact_binomial(k, n):
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    lo, hi = clopper_pearson(k, n)
    assert lo == pytest.approx(ci.low, abs=1e-12) and hi == pytest.approx(ci.high, abs=1e-12)


def test_rsd():
    x = np.array([[1.0, 2.0], [3.0, 2.0], [np.nan, 2.0]])
    np.testing.assert_allclose(rsd(x, axis=0), [np.std([1, 3], ddof=1) / 2, 0.0])


# --- bad configurations ---------------------------------------------------------------------------
@pytest.mark.parametrize("name, cfg, message", [
    ("robustness", {"samples": 0}, "samples: must be >= 1"),
    ("robustness", {"deltas": [-0.01]}, "deltas: must be a non-empty list of numbers >= 0"),
    ("robustness", {"deltas": []}, "deltas"),
    ("robustness", {"sampels": 10}, "sampels: unknown robustness setting (did you mean 'samples'?)"),
    ("robustness", {"samples": "ten"}, "samples: must be an integer"),
    ("saturation", {"Theta_range_hardening": [0.34, 0.33]}, "low < high"),
    ("saturation", {"n_Theta": 1}, "n_Theta: must be >= 2"),
    ("disorder-sweep", {"n_Theta": 0}, "n_Theta"),
])
def test_bad_study_configs(name, cfg, message):
    with pytest.raises(ParameterError, match=message.replace("(", r"\(").replace(")", r"\)").replace("?", r"\?")):
        get_study(name).config(cfg)


def test_unknown_study():
    with pytest.raises(ParameterError, match="unknown study 'robustnes'.*did you mean 'robustness'"):
        get_study("robustnes")


def test_cli_study_bad_config_exit_code():
    r = subprocess.run(_cli("robustness", "--set", "samples=0"), capture_output=True, text=True)
    assert r.returncode == 2 and "samples: must be >= 1" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run(_cli("nope"), capture_output=True, text=True)
    assert r.returncode == 2 and "unknown study" in r.stderr


def test_continuation_study_finds_the_one_dof_folds(tmp_path):
    ds = run_study("continuation", TINY["continuation"], out=tmp_path).dataset
    folds = ds.special_Theta.values[0][ds.special_kind.values[0] == 0]
    # The analytic folds of the polynomial (analysis/one_dof.py) lie at 0.3413792 and 0.3415187.
    assert np.sort(folds) == pytest.approx([0.3413792031, 0.3415187125], abs=1e-8)
    assert np.nanmax(ds.one_dof_root_distance.values) < 1e-6   # every branch point is a polynomial root


def test_cli_continue_json(tmp_path):
    r = subprocess.run([sys.executable, "-m", "duffing_lattice", "continue", "--preset", "one-dof-hardening",
                        "--from", "0.338", "--to", "0.345", "--json", "--out", str(tmp_path)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert [sp["kind"] for sp in d["special_points"]].count("fold") == 2 and d["status"] == "completed"
    assert (tmp_path / "continue.zarr").exists()
    r = subprocess.run([sys.executable, "-m", "duffing_lattice", "continue", "--param", "Thta", "--from", "0.3",
                        "--to", "0.31"], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def _register_flaky():
    """A study whose second task raises: the run must record it as failed and go on."""
    from duffing_lattice.studies.base import STATUS_ATTRS, REGISTRY, Study, Task, Var

    class Flaky(Study):
        name = "flaky-test"
        title = "test"
        defaults = {"n": 4}

        def layout(self, cfg):
            return {"i": np.arange(cfg["n"])}, {"status": Var(("i",), np.int8, STATUS_ATTRS),
                                                "x": Var(("i",), np.float64, {"long_name": "x"})}

        def tasks(self, cfg):
            return [Task(k, {"i": (k, k + 1)}, {}) for k in range(cfg["n"])]

        def compute(self, cfg, task):
            k = task.region["i"][0]
            if k == 1:
                raise RuntimeError("boom in task 1")
            return {"status": np.array([0], np.int8), "x": np.array([float(k)])}

    REGISTRY["flaky-test"] = Flaky()


@pytest.mark.parametrize("executor", [SerialExecutor, lambda: ProcessExecutor(2)])
def test_a_task_that_raises_is_recorded_as_failed(executor, tmp_path):
    _register_flaky()
    ds = run_study("flaky-test", out=tmp_path, executor=executor()).dataset
    np.testing.assert_array_equal(ds.status.values, [0, STATUS_CODES["failed"], 0, 0])
    assert np.isnan(ds.x.values[1]) and ds.x.values[3] == 3.0
    assert "boom in task 1" in json.loads(ds.attrs["failures"])["1"]
