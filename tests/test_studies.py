"""Studies: tiny runs of each, resume after a kill, classification rules, intervals, bad configs."""

import inspect
import json
import re
import signal
import subprocess
import sys
import time
import traceback
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from scipy.stats import binomtest

from duffing_lattice import plots, report
from duffing_lattice.analysis.localization import SolitonRule, classify_soliton, profile_peaks
from duffing_lattice.analysis.statistics import clopper_pearson, rsd
from duffing_lattice.errors import ParameterError, StoreError
from duffing_lattice.execution import ProcessExecutor, SerialExecutor, run_study
from duffing_lattice.status import Status
from duffing_lattice.store import open_zarr
from duffing_lattice.studies import STUDIES
from duffing_lattice.studies.base import Study, Task, TaskResult, Var, get_study, register, sample_rng, status_var
from duffing_lattice.studies.fields import PosInt, StudyConfig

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
def test_each_study_at_tiny_size(name, tmp_path, monkeypatch):
    import duffing_lattice.execution as execution
    import duffing_lattice.store as store

    # the final store copies the raw results from the partial one: it must open as a store
    # written from scratch does, for every study (store._write_copying's check must not fail)
    copied: list[tuple[bool, int]] = []
    plain = tmp_path / "plain" / "written.zarr"

    def write_both(ds, path, copy_arrays=None):
        store.write_zarr(ds, plain)
        return store.write_zarr(ds, path, copy_arrays=copy_arrays)

    def recording(ds, tmp, source, names):
        ok = real_copying(ds, tmp, source, names)
        copied.append((ok, len([n for n in names if (source / n).is_dir()])))
        return ok

    real_copying = store._write_copying
    monkeypatch.setattr(execution, "write_zarr", write_both)
    monkeypatch.setattr(store, "_write_copying", recording)
    run = run_study(name, TINY[name], out=tmp_path)
    ds = open_zarr(run.path)
    assert len(copied) == 1 and copied[0][0] and copied[0][1] > 0, copied
    reference = open_zarr(plain)
    xr.testing.assert_identical(ds, reference)
    for var in ds.variables:
        assert ds[var].encoding.get("chunks") == reference[var].encoding.get("chunks"), var
    assert run.path == tmp_path / f"{name}.zarr" and not (tmp_path / f"{name}.zarr.partial").exists()
    assert ds.attrs["study"] == name and ds.attrs["package_version"] and ds.attrs["git_revision"]
    cfg = json.loads(ds.attrs["config"])
    assert all(cfg[k] == v for k, v in TINY[name].items())
    statuses = [v for k, v in ds.data_vars.items() if k.endswith("status")]
    assert statuses and all(int(v.min()) >= 0 for v in statuses)  # every task ran and recorded a status
    # ...and none failed: a solver that raises (or a bug turned into "failed") shows here.
    assert all(int((v == Status.FAILED).sum()) == 0 for v in statuses), json.loads(ds.attrs["failures"])
    assert json.loads(ds.attrs["failures"]) == {}
    for v in statuses:
        assert v.attrs["flag_values"] == [int(s) for s in Status] and "converged" in v.attrs["flag_meanings"]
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


def test_results_do_not_depend_on_the_order_tasks_are_handed_out(tmp_path, monkeypatch):
    from duffing_lattice.studies.base import Study, get_study
    from duffing_lattice.studies.robustness import Robustness
    cfg = dict(TINY["robustness"], samples=4, chunk=2, model="order1", deltas=[0.01, 0.05])
    study = get_study("robustness")
    c = study.config(cfg)
    tasks = study.tasks(c)
    order = study.schedule(c, tasks)
    # every task once; the references first, then softening before hardening, larger delta first
    assert sorted(t.id for t in order) == [t.id for t in tasks]
    kinds = [t.payload["kind"] for t in order]
    assert kinds == sorted(kinds, key=lambda k: k != "reference")
    samples = [(c.regimes[t.region["regime"][0]], c.deltas[t.region["delta"][0]]) for t in order
               if t.payload["kind"] == "samples"]
    assert samples == sorted(samples, key=lambda rd: (rd[0] != "softening", -rd[1]))
    a = run_study("robustness", cfg, out=tmp_path / "scheduled").dataset
    monkeypatch.setattr(Robustness, "schedule", Study.schedule)
    b = run_study("robustness", cfg, out=tmp_path / "listed").dataset
    for v in a.data_vars:
        xr.testing.assert_identical(a[v], b[v])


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


class Interrupt(Exception):
    pass


def _stop_after(n):
    def progress(done, total):
        if done >= n:
            raise Interrupt
    return progress


def test_resume_refuses_another_config(tmp_path):
    cfg = dict(TINY["robustness"], samples=4, chunk=1, model="order1", regimes=["hardening"], deltas=[0.05])
    with pytest.raises(Interrupt):
        run_study("robustness", cfg, out=tmp_path, progress=_stop_after(1))
    assert (tmp_path / "robustness.zarr.partial").exists() and not (tmp_path / "robustness.zarr").exists()
    with pytest.raises(StoreError, match="another configuration"):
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
NAN, INF = float("nan"), float("inf")
BAD_CONFIGS = [
    ("robustness", {"samples": 0}, "samples: must be >= 1"),
    ("robustness", {"deltas": [-0.01]}, "deltas: item 0: must be >= 0"),
    ("robustness", {"deltas": []}, "deltas: must not be empty"),
    ("robustness", {"sampels": 10}, "sampels: unknown robustness setting (did you mean 'samples'?)"),
    ("robustness", {"samples": "ten"}, "samples: must be an integer"),
    ("robustness", {"samples": 3.0}, "samples: must be an integer"),
    ("robustness", {"t_max_periods": True}, "t_max_periods: must be a number"),
    ("saturation", {"Theta_range_hardening": [0.34, 0.33]}, "Theta_range_hardening: must be [low, high] with low < high"),
    ("saturation", {"n_Theta": 1}, "n_Theta: must be >= 2"),
    ("disorder-sweep", {"n_Theta": 0}, "n_Theta: must be >= 2"),
    # ISSUE16 M4: each of these ran to exit 0 with every task failed.
    ("robustness", {"deltas": [NAN]}, "deltas: item 0: must be a finite number"),
    ("robustness", {"deltas": [INF]}, "deltas: item 0: must be a finite number"),
    ("robustness", {"seed": -1}, "seed: must be >= 0"),
    ("robustness", {"t_max_periods": 0}, "t_max_periods: must be > 0"),
    ("robustness", {"backend": "bogus"}, "backend: must be one of ('fast', 'scipy'), got 'bogus'"),
    ("robustness", {"Theta_hardening": 1.0}, "Theta_hardening: Theta = 1.0 is a singularity of the amplitude"),
    ("saturation", {"C_l1": [NAN]}, "C_l1: item 0: must be a finite number"),
    ("disorder-toggle", {"method": "Euler"}, "method: must be one of ('DOP853', 'RK45', 'LSODA', 'Radau', 'BDF')"),
    ("validation", {"lattice_method": "Euler"}, "lattice_method: must be one of ('DOP853', 'RK45', 'LSODA'"),
    ("continuation", {"ds": 0}, "ds: must be > 0"),
    ("one-dof", {"points_per_cycle": 0}, "points_per_cycle: must be >= 8"),
    ("time-evolution", {"late_fraction": 2}, "late_fraction: must be <= 1"),
    # Repeated coordinates (a TypeError in plots after the store was written).
    ("robustness", {"regimes": ["hardening", "hardening"]}, "regimes: has duplicate entries ['hardening']"),
    ("robustness", {"deltas": [0.05, 0.05]}, "deltas: has duplicate entries [0.05]"),
    ("robustness", {"deltas": [1.5]}, "deltas: item 0: must be < 1"),
    ("robustness", {"terms": ["derivd"]}, "terms: item 0: must be one of ('derived', 'paper'), got 'derivd' "
                                          "(did you mean 'derived'?)"),
    ("robustness", {"case": {"Nn": 13}}, "case.Nn: unknown case parameter (did you mean 'N'?)"),
    ("robustness", {"case": {"N": 0}}, "case.N: must be an integer >= 1"),
    ("time-evolution", {"Thetas": [0.322, 3.0]}, "Thetas: Theta = 3.0 is a singularity"),
    ("disorder-sweep", {"Theta_range_softening": [0.9, 1.1], "n_Theta": 3}, "Theta_range_softening: Theta = 1.0"),
    ("disorder-toggle", {"on_period": 900}, "on_period/off_period: must satisfy 0 <= on_period < off_period"),
    ("one-dof", {"n_discard": 600}, "n_discard: must satisfy 0 < n_discard < n_cycles"),
    ("validation", {"discard": 500}, "discard: must satisfy 0 <= discard < periods"),
    ("continuation", {"cases": ["chain-hardening-sideways"]}, "cases: item 0: must be one of"),
    ("nonlinear-coupling", {"C_nl1": [-0.01]}, "C_nl1: item 0: must be >= 0"),
]


@pytest.mark.parametrize("name, cfg, message", BAD_CONFIGS)
def test_bad_study_configs(name, cfg, message):
    with pytest.raises(ParameterError, match=re.escape(message)):
        get_study(name).config(cfg)


@pytest.mark.parametrize("name, cfg, message", BAD_CONFIGS)
def test_bad_configs_are_refused_before_any_task_runs(name, cfg, message, tmp_path, monkeypatch):
    from duffing_lattice import execution

    def no_task(job):
        raise AssertionError("a task ran")
    monkeypatch.setattr(execution, "run_task", no_task)
    with pytest.raises(ParameterError, match=re.escape(message)):
        run_study(name, cfg, out=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_every_problem_is_reported_at_once():
    with pytest.raises(ParameterError) as exc:
        get_study("robustness").config({"samples": 0, "seed": -1, "sampels": 3, "deltas": [NAN]})
    assert sorted(name for name, _ in exc.value.problems) == ["deltas", "sampels", "samples", "seed"]


def test_configs_are_frozen_and_quick_settings_valid():
    from pydantic import ValidationError
    for study in map(get_study, STUDIES):
        full, quick = study.config(), study.config(quick=True)
        assert full != quick or not study.Config.QUICK
        assert study.Config.build(json.loads(full.to_json())) == full  # the stored form reads back
        with pytest.raises(ValidationError):
            full.case = {}  # frozen
    cfg = get_study("robustness").config({"samples": 7}, quick=True)
    assert cfg.samples == 7 and cfg.chunk == 6 and cfg.terms == ("derived",)  # overrides win over quick


def test_config_enumerations_match_their_owners():
    from typing import get_args

    from duffing_lattice.defaults import TERMS
    from duffing_lattice.solvers.reference import METHODS
    from duffing_lattice.solvers.run import BACKENDS
    from duffing_lattice.studies import fields
    from duffing_lattice.studies.common import REGIMES
    assert get_args(fields.Backend) == BACKENDS and get_args(fields.Method) == tuple(METHODS)
    assert get_args(fields.Terms) == TERMS and get_args(fields.Regime) == REGIMES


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


class FlakyConfig(StudyConfig):
    n: PosInt = 4
    #: task index -> exception raised there (a class name of the builtins or of duffing_lattice.errors)
    raise_in: dict[str, str] = {}


class Flaky(Study[FlakyConfig]):
    """A study whose tasks raise what the config says: the runner must record a numerical failure
    as failed and go on, and stop on anything else."""

    name = "flaky-test"
    title = "test"
    Config = FlakyConfig

    def layout(self, cfg):
        return {"i": np.arange(cfg.n)}, {"status": status_var(("i",)), "x": Var(("i",), np.float64, {"long_name": "x"})}

    def tasks(self, cfg):
        return [Task(k, {"i": (k, k + 1)}, {}) for k in range(cfg.n)]

    def compute(self, cfg, task):
        k = task.region["i"][0]
        kind = cfg.raise_in.get(str(k))
        if kind:
            import builtins

            from duffing_lattice import errors
            raise (getattr(errors, kind, None) or getattr(builtins, kind))(f"boom in task {k}")
        return TaskResult({"status": np.array([0], np.int8), "x": np.array([float(k)])})


register(Flaky)


@pytest.mark.parametrize("executor", [SerialExecutor, lambda: ProcessExecutor(2)])
def test_a_task_that_fails_numerically_is_recorded_as_failed(executor, tmp_path):
    ex = executor()
    try:
        ds = run_study("flaky-test", {"raise_in": {"1": "SolverError", "2": "FloatingPointError"}}, out=tmp_path,
                       executor=ex).dataset
    finally:
        ex.close()
    np.testing.assert_array_equal(ds.status.values, [0, Status.FAILED, Status.FAILED, 0])
    assert np.isnan(ds.x.values[1]) and ds.x.values[3] == 3.0
    failures, tracebacks = json.loads(ds.attrs["failures"]), json.loads(ds.attrs["tracebacks"])
    assert failures == {"1": "SolverError: boom in task 1", "2": "FloatingPointError: boom in task 2"}
    # The same traceback text whichever executor ran the task (formatted on the worker).
    assert tracebacks["1"].startswith("Traceback") and "in compute" in tracebacks["1"]
    assert tracebacks["1"].rstrip().endswith("SolverError: boom in task 1")


@pytest.mark.parametrize("executor", [SerialExecutor, lambda: ProcessExecutor(2)])
def test_a_task_with_a_bug_stops_the_run_with_its_traceback(executor, tmp_path):
    ex = executor()
    try:
        with pytest.raises(TypeError, match="boom in task 2") as info:
            run_study("flaky-test", {"raise_in": {"2": "TypeError"}, "n": 3}, out=tmp_path, executor=ex)
    finally:
        ex.close()
    text = "".join(traceback.format_exception(info.value))
    assert "in compute" in text  # the worker's frames are in the traceback
    assert (tmp_path / "flaky-test.zarr.partial").exists() and not (tmp_path / "flaky-test.zarr").exists()


def test_prepare_finalize_runs_before_finalize_and_its_bug_stops_the_run(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(Flaky, "prepare_finalize", lambda self, cfg: calls.append(("prepare", cfg.n)), raising=False)
    real = Flaky.finalize

    def finalize(self, ds, cfg):
        calls.append(("finalize", cfg.n))
        return real(self, ds, cfg)
    monkeypatch.setattr(Flaky, "finalize", finalize)
    run_study("flaky-test", {"n": 2}, out=tmp_path / "a", executor=SerialExecutor())
    assert calls == [("prepare", 2), ("finalize", 2)]

    def broken(self, cfg):
        raise TypeError("bug in prepare_finalize")
    monkeypatch.setattr(Flaky, "prepare_finalize", broken)
    with pytest.raises(TypeError, match="bug in prepare_finalize"):
        run_study("flaky-test", {"n": 2}, out=tmp_path / "b", executor=SerialExecutor())
    # the computed tasks stay in the partial store; nothing is finalized
    assert (tmp_path / "b" / "flaky-test.zarr.partial").exists() and not (tmp_path / "b" / "flaky-test.zarr").exists()


def test_study_run_reads_its_dataset_from_the_store_at_first_use(tmp_path, monkeypatch):
    from duffing_lattice import execution
    opened = []
    real = execution.open_zarr
    monkeypatch.setattr(execution, "open_zarr", lambda path: opened.append(path) or real(path))
    run = run_study("flaky-test", {"n": 3}, out=tmp_path)
    assert opened == []                                     # nothing read back yet
    ds = run.dataset
    assert opened == [tmp_path / "flaky-test.zarr"] and run.dataset is ds      # once
    xr.testing.assert_identical(ds, open_zarr(tmp_path / "flaky-test.zarr"))


class OrderExecutor(SerialExecutor):
    """Serial, recording when it hands out each result."""

    def __init__(self, events):
        self.events = events

    def run(self, fn, items):
        for item, result in super().run(fn, items):
            self.events.append("result")
            yield item, result


def test_prepare_finalize_runs_in_the_main_thread_after_the_first_result(tmp_path, monkeypatch):
    # A thread loading compiled code while a process pool forked its workers left numba's
    # compiler lock held in a worker, which then waited for ever: the hook runs in the runner's
    # own thread, once the executor has started (its first result), and once.
    import threading
    events = []

    def prepare(self, cfg):
        events.append(("prepare", threading.current_thread() is threading.main_thread()))
    monkeypatch.setattr(Flaky, "prepare_finalize", prepare)
    run_study("flaky-test", {"n": 3}, out=tmp_path, executor=OrderExecutor(events))
    assert events == ["result", ("prepare", True), "result", "result"]
    # every task stored, finalize stopped by a bug; resumed, no task runs and the hook still
    # comes before finalize
    real = Flaky.finalize
    monkeypatch.setattr(Flaky, "finalize", _raising(TypeError))
    with pytest.raises(TypeError):
        run_study("flaky-test", {"n": 3}, out=tmp_path / "b", executor=OrderExecutor(events))
    events.clear()
    monkeypatch.setattr(Flaky, "finalize", lambda self, ds, cfg: events.append("finalize") or real(self, ds, cfg))
    monkeypatch.setattr(Flaky, "compute", _raising(TypeError))
    run_study("flaky-test", {"n": 3}, out=tmp_path / "b", executor=OrderExecutor(events), resume=True)
    assert events == [("prepare", True), "finalize"]


@pytest.mark.parametrize("kind", ["serial", "processes"])
def test_a_fresh_store_is_made_once_the_first_tasks_are_handed_out(kind, tmp_path, monkeypatch):
    # The skeleton is written while the workers start on the first tasks (executors' ``started``
    # hook): after the pool exists for processes, before the first task for serial, and once.
    from duffing_lattice import execution
    events = []
    ex = SerialExecutor() if kind == "serial" else ProcessExecutor(2)
    real_skeleton, real_compute = execution._skeleton, Flaky.compute

    def skeleton(*args, **kwargs):
        events.append(("skeleton", getattr(ex, "_pool", None) is not None))
        return real_skeleton(*args, **kwargs)

    def compute(self, cfg, task):                 # seen in this process with the serial executor
        events.append("compute")
        return real_compute(self, cfg, task)
    monkeypatch.setattr(execution, "_skeleton", skeleton)
    monkeypatch.setattr(Flaky, "compute", compute)
    try:
        run = run_study("flaky-test", {"n": 3}, out=tmp_path, executor=ex)
    finally:
        ex.close()
    if kind == "serial":
        assert events == [("skeleton", False), "compute", "compute", "compute"]
    else:
        assert events == [("skeleton", True)]
    assert run.dataset.x.values.tolist() == [0.0, 1.0, 2.0] and run.tasks_run == 3


class NoHookExecutor(SerialExecutor):
    """An executor of the caller's whose ``run`` has no ``started`` hook."""

    def __init__(self, events):
        self.events = events

    def run(self, fn, items):
        self.events.append("run")
        yield from super().run(fn, items)


def test_an_executor_without_the_hook_gets_the_store_before_its_run(tmp_path, monkeypatch):
    from duffing_lattice import execution
    events = []
    real = execution._skeleton
    monkeypatch.setattr(execution, "_skeleton", lambda *a, **k: events.append("skeleton") or real(*a, **k))
    run = run_study("flaky-test", {"n": 2}, out=tmp_path, executor=NoHookExecutor(events))
    assert events == ["skeleton", "run"] and run.dataset.x.values.tolist() == [0.0, 1.0]


def test_an_exception_in_the_started_hook_comes_out_of_run():
    def boom():
        raise OSError("no space left on device")
    for ex in (SerialExecutor(), ProcessExecutor(2)):
        try:
            with pytest.raises(OSError, match="no space"):
                for _ in ex.run(abs, [-1, -2, -3, -4, -5], started=boom):
                    pass
        finally:
            ex.close()


class SpyExecutor(SerialExecutor):
    def __init__(self):
        self.closed = 0

    def close(self):
        self.closed += 1


def test_run_study_does_not_close_the_callers_executor(tmp_path, monkeypatch):
    ex = SpyExecutor()
    run_study("flaky-test", out=tmp_path / "a", executor=ex)
    run_study("flaky-test", out=tmp_path / "b", executor=ex)
    assert ex.closed == 0
    from duffing_lattice import execution
    made = []
    monkeypatch.setattr(execution, "SerialExecutor", lambda: made.append(SpyExecutor()) or made[-1])
    run_study("flaky-test", out=tmp_path / "c")
    assert len(made) == 1 and made[0].closed == 1  # the one it made, it closes


# --- errors are never swallowed (D5) ---------------------------------------------------------------
SOLVING = ["saturation", "disorder-sweep", "nonlinear-coupling", "robustness"]


def _raising(kind):
    def solver(*args, **kwargs):
        raise kind("patched solver")
    return solver


@pytest.mark.parametrize("name", SOLVING)
def test_a_solver_bug_stops_the_study(name, tmp_path, monkeypatch):
    from duffing_lattice.studies import common
    monkeypatch.setattr(common, "steady_state", _raising(TypeError))
    monkeypatch.setattr(common, "steady_batch", _raising(TypeError))
    with pytest.raises(TypeError, match="patched solver"):
        run_study(name, TINY[name], out=tmp_path)


@pytest.mark.parametrize("name", SOLVING)
def test_a_numerical_failure_is_recorded_per_sample(name, tmp_path, monkeypatch):
    from duffing_lattice.studies import common
    monkeypatch.setattr(common, "steady_state", _raising(FloatingPointError))
    monkeypatch.setattr(common, "steady_batch", _raising(FloatingPointError))
    ds = run_study(name, TINY[name], out=tmp_path).dataset
    statuses = [v for k, v in ds.data_vars.items() if k.endswith("status")]
    assert all(bool((v == Status.FAILED).all()) for v in statuses)
    failures = json.loads(ds.attrs["failures"])
    n = sum(int(v.size) for v in statuses)
    assert len(failures) == n and set(failures.values()) == {"FloatingPointError: patched solver"}


def test_robustness_finalize_solves_nothing(tmp_path, monkeypatch):
    from duffing_lattice.studies import robustness
    calls = []
    real = robustness.solve_many

    def counting(chains, **kw):
        calls.append(len(chains))
        return real(chains, **kw)
    monkeypatch.setattr(robustness, "solve_many", counting)
    run = run_study("robustness", TINY["robustness"], out=tmp_path)
    assert len(calls) == run.tasks_total  # one call per task, none in finalize
    kinds = [t.payload["kind"] for t in get_study("robustness").tasks(get_study("robustness").config(TINY["robustness"]))]
    assert kinds.count("reference") == 2  # (terms, regime)
    ds = run.dataset
    assert (ds.reference_status == Status.CONVERGED).all() and (ds.clean_status == Status.CONVERGED).all()
    np.testing.assert_array_equal(ds.REF.values, ds.reference_A_abs.max("site").values)


# --- the continuation study's statuses and special points (D10) ------------------------------------
def test_continuation_special_kinds_match_the_solver(tmp_path, monkeypatch):
    from types import SimpleNamespace

    from duffing_lattice.solvers import continuation as solver
    from duffing_lattice.studies import continuation as study
    assert set(study.SPECIAL_KINDS) == {"fold", "hopf", "bp"}
    assert all(f'"{k}"' in inspect.getsource(solver) for k in study.SPECIAL_KINDS)

    def fake(chain, param, start, stop, **kw):
        sp = [SimpleNamespace(kind=k, param=0.34 + 0.001 * i, interval=(0.34, 0.35))
              for i, k in enumerate(("fold", "hopf", "bp"))]
        p = np.linspace(start, stop, 5)
        return SimpleNamespace(p=p, max_abs_A=p, u_amplitude=p, E_c=p, n_unstable=np.zeros(5, int),
                               iterations=np.ones(5, int), special_points=sp, status="max_points",
                               message="max_points = 5 reached")
    monkeypatch.setattr(study, "continuation", fake)
    ds = run_study("continuation", {"cases": ["chain-hardening-up"], "max_points": 5}, out=tmp_path).dataset
    np.testing.assert_array_equal(ds.special_kind.values[0][:3], [0, 1, 2])
    assert int(ds.status.values[0]) == Status.NOT_CONVERGED
    assert json.loads(ds.attrs["failures"]) == {"0:chain-hardening-up": "not_converged: max_points = 5 reached"}
    assert study.branch_status("completed") is Status.COMPLETED
    assert study.branch_status(Status.NOT_CONVERGED) is Status.NOT_CONVERGED


def test_time_domain_sweeps_take_one_end_time_per_branch():
    """Branches of one batch keep their own t_max (the disorder sweep's up and down branches end
    after periods of their own first point): equal to each branch run alone with its t_max."""
    from duffing_lattice import preset
    from duffing_lattice.studies.common import time_domain_sweep, time_domain_sweeps

    c = preset("paper-hardening", N=5)
    up = [c.replace(Theta=float(t)) for t in (0.334, 0.336, 0.338)]
    down = up[::-1]
    t_up, t_down = 800.0, 1500.0
    both = time_domain_sweeps([up, down], t_max=[t_up, t_down])
    for br, t_m, got in ((up, t_up, both[0]), (down, t_down, both[1])):
        one = time_domain_sweep(br, t_max=t_m)
        np.testing.assert_array_equal(got["status"], one["status"])
        np.testing.assert_array_equal(got["t_end"], one["t_end"])
        np.testing.assert_array_equal(got["A"], one["A"])
    assert np.all(both[0]["t_end"] <= t_up) and np.any(both[1]["t_end"] > t_up)
    with pytest.raises(ParameterError, match="t_max"):
        time_domain_sweeps([up, down], t_max=[t_up])
