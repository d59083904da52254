"""Bad input at the command line (issue 16, fault report M2, M3, M5-M7, M10, M11, L1-L9, H4): every
case ends with one ``error:`` line and exit code 2, before anything is computed or written.
Each test failed on main before issue 16 (or is marked with what it still needs)."""

from __future__ import annotations

import http.server
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from duffing_lattice import cli
from duffing_lattice.cli import app
from duffing_lattice.config import deep_merge, load_toml, parse_sets
from duffing_lattice.errors import ExecutorError, ParameterError

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def one_line_error(r, *needles):
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and r.exception is None or isinstance(r.exception, SystemExit)
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.output
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


# --- M10 conflicts, L1 dotted keys -------------------------------------------------------------
@pytest.mark.parametrize("sets, needle", [
    (["f0=100", "omega0=100"], "give one of f0 and omega0, not both"),
    (["Theta=0.3", "Omega=200"], "give one of Theta and Omega, not both"),
    (['C_l="12"'], "C_l: must be a list of numbers, got '12'"),
    (['f="0.1"'], "f: must be a list of numbers"),
    # a number where a list goes (a TypeError traceback in the length check of c871bb9)
    (["C_l=5"], "C_l: must be a list of numbers"),
    (["C_nl=true"], "C_nl: must be a list of numbers"),
    (["N=5", "N.x=1"], "N.x: conflicts with an earlier --set"),
    (["N.x=1", "N=5"], "N: conflicts with an earlier --set"),
])
def test_conflicting_or_mistyped_keys_are_errors(sets, needle):
    args = ["steady", "--json"]
    for s in sets:
        args += ["--set", s]
    one_line_error(run(*args), needle)


def test_a_key_of_a_lower_layer_is_replaced_not_in_conflict(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("f0 = 50.0\n")
    case = cli.load_case(None, cfg, ["omega0=400.0"])
    assert case["omega0"] == 400.0 and case["f0"] is None


@pytest.mark.parametrize("opts, needle", [
    (["--executor", "serial", "--scheduler", "tcp://127.0.0.1:8786"], "--executor: serial conflicts with --scheduler"),
    (["--executor", "processes", "--dask-local", "2"], "conflicts with --dask-local"),
    (["--dask-local", "2", "--scheduler", "tcp://127.0.0.1:8786"], "give one"),
    (["--dask-local", "0"], "--dask-local: must be an integer >= 1"),
    (["--scheduler", ""], "--scheduler: is empty"),
    (["--scheduler", "notaurl"], "expected tcp://HOST:PORT, got 'notaurl'"),
    (["--scheduler", "http://127.0.0.1:8787"], "is a web address"),
])
def test_executor_option_conflicts_and_bad_schedulers(opts, needle, tmp_path):
    one_line_error(run("study", "robustness", "--quick", "--out", tmp_path / "o", *opts), needle)
    assert not (tmp_path / "o").exists()


# --- M2: config tables merge with --set ---------------------------------------------------------
def test_config_case_table_merges_with_set(tmp_path):
    cfg = tmp_path / "mg.toml"
    cfg.write_text("samples = 4\n[case]\nF = 350.0\nN = 13\n")
    over = cli._study_overrides(cfg, ["case.N=21"])
    assert over == {"samples": 4, "case": {"F": 350.0, "N": 21}}
    from duffing_lattice.studies import get_study
    assert get_study("robustness").config(over).case == {"F": 350.0, "N": 21}


def test_deep_merge_and_inline_tables():
    assert deep_merge({"a": {"b": 1, "c": 2}}, {"a": {"b": 3}}) == {"a": {"b": 3, "c": 2}}
    assert parse_sets(["case={N=1}", "case.F=2"]) == {"case": {"N": 1, "F": 2}}


# --- M6: config files ----------------------------------------------------------------------------
def _endless_file(tmp_path: Path) -> Path:
    """A named pipe fed with zeros for as long as anyone reads it (what /dev/zero is, made here so
    that the test needs no device): its size is 0, so only a capped read can refuse it."""
    fifo = tmp_path / "endless.toml"
    os.mkfifo(fifo)

    def feed() -> None:
        try:
            with open(fifo, "wb") as fh:
                while True:
                    fh.write(bytes(65536))
        except OSError:                  # BrokenPipeError: the reader stopped reading, done
            pass

    threading.Thread(target=feed, daemon=True).start()
    return fifo


@pytest.mark.parametrize("kind, needle", [
    ("dir", "is a directory"), ("binary", "is not UTF-8 text"), ("latin1", "is not UTF-8 text (byte 0xe9"),
    ("devzero", "larger than 1024 KiB"), ("preset_int", "preset: must be a preset name (a string), got 5"),
    ("preset_list", "preset: must be a preset name (a string), got ['a']"),
])
def test_bad_config_files(kind, needle, tmp_path):
    p = tmp_path / "c.toml"
    if kind == "dir":
        p.mkdir()
    elif kind == "binary":
        p.write_bytes(b"N = 5\n" + bytes(range(128, 256)))
    elif kind == "latin1":
        p.write_bytes("boundary = 'caf\u00e9'\n".encode("latin-1"))
    elif kind == "devzero":
        p = _endless_file(tmp_path)
    elif kind == "preset_int":
        p.write_text("preset = 5\n")
    else:
        p.write_text("preset = ['a']\n")
    t0 = time.perf_counter()
    one_line_error(run("steady", "--config", p, "--json"), needle)
    assert time.perf_counter() - t0 < 10


def test_load_toml_reads_a_capped_amount(tmp_path):
    with pytest.raises(ParameterError, match="larger than"):
        load_toml(_endless_file(tmp_path))


# --- M11: huge sizes, refused up front with the memory they need ----------------------------------
@pytest.mark.parametrize("args, needle", [
    (["steady", "--set", "N=1000000000"], "N: must be at most 1000000 sites"),
    (["steady", "--set", "N=99999999999999999999"], "GiB of memory"),
    (["simulate", "--model", "order1", "--periods", "1e9"], "--periods: --periods 1e+09 of the order1 history would need"),
    (["simulate", "--periods", "10", "--discard", "1", "--samples-per-period", "100000000000"], "GiB of memory"),
    (["study", "robustness", "--set", "samples=10000000000"], "samples: must be <= 10000000"),
    (["study", "robustness", "--set", "samples=9000000", "--set", "chunk=9000000"], "GiB of memory"),
])
def test_huge_sizes_are_refused_with_the_memory_they_need(args, needle, tmp_path):
    t0 = time.perf_counter()
    one_line_error(run(*args, "--out", tmp_path / "o"), needle)
    assert time.perf_counter() - t0 < 30
    assert not (tmp_path / "o").exists()


# --- M5: output paths, checked before computing ---------------------------------------------------
COMMANDS = [
    ["steady"], ["simulate", "--model", "order1", "--periods", "20"], ["study", "robustness", "--quick"],
    ["reproduce", "--quick"], ["continue", "--preset", "one-dof-hardening", "--from", "0.338", "--to", "0.345"],
    ["demo"],
]


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: c[0])
@pytest.mark.parametrize("where", ["file", "under-file"])
def test_unusable_out_is_refused_before_computing(command, where, tmp_path, monkeypatch):
    f = tmp_path / "f"
    f.write_text("x")
    out = f if where == "file" else f / "sub"
    from duffing_lattice.solvers import run as solvers_run
    monkeypatch.setattr(solvers_run, "steady_state", lambda *a, **k: pytest.fail("computed first"))
    monkeypatch.setattr(solvers_run, "simulate", lambda *a, **k: pytest.fail("computed first"))
    r = run(*command, "--out", out)
    one_line_error(r, "--out:", "is not a directory" if where == "file" else "which is a file")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="makes a folder read-only (chmod 0o555), which does not stop root: run as a normal user")
def test_read_only_out_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        one_line_error(run("steady", "--out", ro), "not writable")
        one_line_error(run("study", "robustness", "--quick", "--out", ro / "sub"), "not writable")
    finally:
        ro.chmod(0o755)


def test_read_only_check_uses_access(tmp_path, monkeypatch):
    monkeypatch.setattr(cli.os, "access", lambda p, mode: False)
    one_line_error(run("steady", "--out", tmp_path / "x"), "is not writable (permission denied)")


def test_derive_latex_to_a_directory_leaves_nothing(tmp_path):
    d = tmp_path / "ldir"
    d.mkdir()
    one_line_error(run("derive", "--no-check", "--alpha", "1", "--latex", d), "--latex:", "is a directory")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ldir"]


def test_an_os_error_at_the_cli_is_one_line(monkeypatch, tmp_path):
    from duffing_lattice import execution
    def full(*a, **k):
        raise OSError(28, "No space left on device", str(tmp_path / "x"))
    monkeypatch.setattr(execution, "run_study", full)
    one_line_error(run("study", "robustness", "--quick", "--quiet", "--out", tmp_path), "No space left on device")


def test_a_failed_final_write_leaves_no_temporary_store(tmp_path, monkeypatch):
    import xarray as xr

    from duffing_lattice.store import write_zarr
    real = xr.Dataset.to_zarr

    def full(self, store, *a, **k):
        real(self, store, *a, **k)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(xr.Dataset, "to_zarr", full)
    with pytest.raises(OSError):
        write_zarr(xr.Dataset({"x": ("i", np.arange(3.0))}), tmp_path / "s.zarr")
    assert list(tmp_path.iterdir()) == []


def test_no_empty_out_before_a_case_error(tmp_path):
    for sets in (["case={N=0}"], ["case={Nn=5}"], ["Theta_hardening=0"]):
        args = ["study", "robustness", "--quick", "--out", tmp_path / "o"]
        for s in sets:
            args += ["--set", s]
        assert run(*args).exit_code == 2
        assert not (tmp_path / "o").exists()


# --- M7: a live port that is not a Dask scheduler -----------------------------------------------
def test_a_live_http_port_is_not_a_scheduler_and_fails_within_the_timeout():
    pytest.importorskip("distributed")
    from duffing_lattice.dask_executor import DaskExecutor
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        t0 = time.perf_counter()
        with pytest.raises(ExecutorError, match="--scheduler:"):
            DaskExecutor(scheduler=f"tcp://127.0.0.1:{server.server_address[1]}", connect_timeout=2)
        assert time.perf_counter() - t0 < 10
    finally:
        server.shutdown()


# --- L2, L3, L9: what an error and the JSON say ----------------------------------------------------
@pytest.mark.parametrize("sets, needle", [
    (["Theta=nan"], "Theta: must be a finite number > 0, got nan"),
    (["Theta=-0.3"], "Theta: must be a finite number > 0, got -0.3"),
    (["f0=0"], "f0: must be a finite number > 0 (Hz), got 0"),
    (["f0=nan"], "f0: must be a finite number > 0 (Hz), got nan"),
    (["disorder=nan"], "disorder: must be a finite number"),
    (["eps=1e-300"], "eps: eps = 1e-300 scales the chain out of the floating-point range"),
    (["beta=inf"], "beta: must be a finite number >= 0"),
    # the amplitude equations off the floating-point range: tracebacks before (a division by zero
    # in the integrator, an overflow in Lambda)
    (["Theta=1e-300"], "Theta: Theta = 1e-300 is outside [1e-06, 1e+06]"),
    (["Theta=1e160"], "Theta: Theta = 1e+160 is outside [1e-06, 1e+06]"),
])
def test_errors_name_the_users_key_once(sets, needle):
    args = ["steady"]
    for s in sets:
        args += ["--set", s]
    line = one_line_error(run(*args), needle)
    assert "Omega" not in line.replace("Omega/omega0", "") and "invalid parameters" not in line


def test_no_runtime_warning_before_an_error():
    for s in ("f0=inf", "beta=inf", "eps=1e-300"):
        r = subprocess.run([sys.executable, "-m", "duffing_lattice", "steady", "--set", s], capture_output=True,
                           text=True, timeout=60)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Warning" not in r.stderr, r.stderr


def test_continue_names_from_not_theta():
    one_line_error(run("continue", "--from", "nan", "--to", "0.316"), "--from: must be a finite number")
    one_line_error(run("continue", "--from", "-0.3", "--to", "0.316"), "--from:")


def test_json_has_no_nan():
    text = json.dumps(cli._finite_json({"a": [1.0, float("nan"), float("inf")], "b": {"c": float("-inf")}}))
    assert json.loads(text) == {"a": [1.0, None, None], "b": {"c": None}}


def test_json_output_of_a_diverged_run_is_strict_json(monkeypatch):
    from duffing_lattice.solvers import run as solvers_run
    real = solvers_run.steady_state

    def nan_result(*a, **k):
        res = real(*a, **k)
        import dataclasses
        return dataclasses.replace(res, wall_s=float("nan"))

    monkeypatch.setattr(solvers_run, "steady_state", nan_result)
    r = run("steady", "--set", "N=5", "--json", "--t-max", "50")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f"invalid JSON constant {c}"))
    assert d["wall_s"] is None


def test_ansi_escapes_in_a_key_are_shown_escaped():
    r = run("steady", "--set", "\x1b[31mRED\x1b[0m=1")
    line = one_line_error(r, "unknown case parameter")
    assert "\x1b" not in r.output and "\\x1b[31mRED" in line


def test_a_huge_value_gives_a_bounded_error_line():
    line = one_line_error(run("steady", "--set", "boundary=" + "x" * 20000), "boundary:")
    assert len(line) <= cli.MAX_ERROR_CHARS + 10


# --- issue 12 point 7: version, presets, help, continue, study headline, umask ----------------------
def test_version():
    r = run("--version")
    assert r.exit_code == 0 and r.output.startswith("duffing-lattice ") and "git" in r.output


def test_presets_show_lists_every_resolved_value_with_units():
    r = run("presets", "--show", "paper-hardening")
    assert r.exit_code == 0, r.output
    from duffing_lattice.cases import CASE_DEFAULTS
    for key in CASE_DEFAULTS:
        assert f"  {key} " in r.output, key
    assert "Hz" in r.output and "m/s^2" in r.output and "N/(kg m^3)" in r.output
    line = next(ln for ln in r.output.splitlines() if ln.strip().startswith("C_l1"))
    # the value as --set takes it (shown as 2.5 alone, it was given as 2.5: a coupling 100x too
    # strong), its percentage after the unit
    assert " 0.025 " in line and line.rstrip().endswith("fraction of omega0^2 (2.5 %)"), line
    line = next(ln for ln in r.output.splitlines() if ln.strip().startswith("disorder "))
    assert " -0.05 " in line and "(-5 %)" in line, line
    one_line_error(run("presets", "--show", "paper-hardning"), "did you mean")


def test_study_help_lists_every_study_and_flags_are_flags():
    from duffing_lattice.studies import STUDIES
    r = runner.invoke(app, ["study", "--help"], terminal_width=200)
    text = " ".join(r.output.split())
    for name in STUDIES:
        assert name in text, name
    for flag in ("--quick", "--resume", "--quiet", "--force-resume"):
        assert f"{flag} <bool>" not in text
    r = runner.invoke(app, ["steady", "--help"], terminal_width=200)
    assert "--json" in r.output and "--json <bool>" not in " ".join(r.output.split())


def test_continue_prints_a_sorted_table_and_writes_a_figure(tmp_path):
    old = os.umask(0o022)
    try:
        r = run("continue", "--preset", "one-dof-hardening", "--from", "0.338", "--to", "0.345", "--out", tmp_path)
    finally:
        os.umask(old)
    assert r.exit_code == 0, r.output
    rows = [ln.split() for ln in r.output.splitlines() if ln.strip().startswith("fold")]
    assert len(rows) == 2
    params = [float(row[1]) for row in rows]
    assert params == sorted(params)
    assert all(float(row[2]) > 0 and float(row[3]) > 0 for row in rows)    # max|A| and |A| at the impurity
    assert "width" in r.output
    for row in rows:                 # no degenerate "[x, x]" interval
        text = " ".join(row)
        if "[" in text:
            lo, hi = text.split("[")[1].split("]")[0].split(",")
            assert float(lo) < float(hi)
    fig = tmp_path / "continue.png"
    assert fig.exists() and fig.read_bytes()[:4] == b"\x89PNG"
    assert fig.stat().st_mode & 0o777 == 0o644
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_study_prints_its_headline_and_resume_reuses_a_finished_study(tmp_path):
    sets = ["--set", "samples=2", "--set", "chunk=2", "--set", 'model="order1"', "--set", 'regimes=["hardening"]',
            "--set", "deltas=[0.01]", "--set", 'terms=["derived"]', "--set", "case={N = 9}",
            "--set", "t_max_periods=200.0"]
    r = run("study", "robustness", "--out", tmp_path, "--executor", "serial", *sets)
    assert r.exit_code == 0, r.output
    assert "| delta (%) |" in r.output            # the acceptance table
    r = run("study", "robustness", "--out", tmp_path, "--executor", "serial", "--resume", *sets)
    assert r.exit_code == 0 and "already complete" in r.output and "0 run now" in r.output, r.output


def test_headline_falls_back_to_status_counts(tmp_path):
    import xarray as xr
    ds = xr.Dataset({"status": ("i", np.array([0, 0, 4], np.int8))})
    assert cli.headline(ds, []).startswith("statuses: ")


# --- M3: valid amplitude-model runs ----------------------------------------------------------------
@pytest.mark.parametrize("periods", ["5", "7", "10", "13", "20"])
def test_simulate_order1_short_runs(periods):
    r = run("simulate", "--model", "order1", "--periods", periods, "--json")
    assert r.exit_code == 0, r.output


def test_api_order1_with_the_default_discard():
    import duffing_lattice as dl
    res = dl.simulate(dl.preset("paper-hardening", N=5), "order1", periods=10)
    assert str(res.status) in ("converged", "not_converged", "periodic", "irregular")


# --- H4: hangs and overflow: the integrator budget (max_steps, max_wall_s) and the bound on y0 ------
def _steady(*sets, model="order2", timeout=90):
    args = [sys.executable, "-m", "duffing_lattice", "steady", "--json", "--model", model]
    for s in sets:
        args += ["--set", s]
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout)


def test_huge_forcing_F1e60_is_labelled_not_a_traceback():
    r = _steady("F=1e60")
    assert r.returncode in (0, 2) and "Traceback" not in r.stderr, r.stderr


@pytest.mark.parametrize("sets, model", [(["F=1e100"], "order2"), (["F=1e300"], "order1"), (["C_nl1=1e6"], "order2")])
def test_hanging_inputs_end_within_the_budget(sets, model):
    r = _steady(*sets, model=model, timeout=120)
    assert r.returncode in (0, 2) and "Traceback" not in r.stderr


# --- found by a newcomer's run on 2026-12-24: each failed on main before ---------------------------
@pytest.mark.parametrize("study, key, needle", [
    ("robustness", "case.Theta=1", "case.Theta: this study sets Theta from its setting Theta_hardening"),
    ("robustness", "case.Omega=200.0", "case.Omega: this study sets Theta from its setting Theta_hardening"),
    ("saturation", "case.N=21", "case.N: this study sets N from its setting N"),
    ("disorder-sweep", "case.disorder=-0.04", "case.disorder: this study sets disorder"),
    ("validation", "case.F=900.0", "case.F: this study sets F from its setting F"),
])
def test_a_case_key_the_study_sets_itself_is_an_error(study, key, needle, tmp_path):
    """The study would ignore it (robustness ran at Theta_hardening and stored case.Theta = 1,
    a singular frequency, as its config) and exit 0."""
    one_line_error(run("study", study, "--quick", "--out", tmp_path / "o", "--set", key), needle)
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_validation_keeps_the_case_Theta_of_its_profiles():
    """The validation study's profiles run at the case's Theta (its surface sweeps around it), so
    case.Theta is its to set."""
    from duffing_lattice.studies.validation import ValidationConfig

    assert ValidationConfig(case={"Theta": 0.334}).case == {"Theta": 0.334}


@pytest.mark.parametrize("kw, needle", [
    ({"alpha": 1, "C_l": [0.025, 0.01, 0.005]}, "C_l: has 3 entries (k = 1..3) but alpha = 1"),
    ({"alpha": 3, "C_l": [0.025]}, "C_l: has 1 entry (k = 1..1) but alpha = 3"),
    ({"C_nl": [0.1, 0.05]}, "C_nl: has 2 entries (k = 1..2) but alpha = 3"),
])
def test_an_explicit_coupling_list_must_have_alpha_entries(kw, needle):
    """Before, the list's length overrode alpha (alpha = 1 with three entries gave alpha = 3) and a
    short list was padded with zeros (the 2nd and 3rd neighbours silently uncoupled)."""
    from duffing_lattice.cases import preset

    with pytest.raises(ParameterError, match=needle.replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
        preset("paper-hardening", **kw)
    assert preset("paper-hardening", alpha=2, C_l=[0.02, 0.01]).chi_l == pytest.approx((2.0, 1.0))


def test_lattice_continuation_refuses_a_negative_max_points():
    """It ran one point and reported "max_points = -5 reached" (the order-2 path refused it)."""
    one_line_error(run("continue", "--preset", "paper-softening", "--set", "N=7", "--set", "disorder_site=3",
                       "--model", "lattice", "--from", "0.32", "--to", "0.31", "--max-points", "-5"),
                   "max_points: must be an integer >= 2, got -5")


@pytest.mark.parametrize("args, needle", [
    # beta's own message, under beta (it was under eps, with beta's message in parentheses)
    (["steady", "--set", "beta=0"], "beta: beta = 0 (linear chain) has no dimensionless form"),
    # the user's alpha (the preset's 3) and N (it named C_l, which the user had not given)
    (["steady", "--set", "N=1"], "alpha: coupling order alpha = 3 must be < N = 1: set alpha to at most 0"),
    # the option that asked for the memory (it named --periods)
    (["simulate", "--samples-per-period", "100000000000"], "--samples-per-period: --periods 500 --discard 200"),
])
def test_the_error_names_the_key_the_user_gave(args, needle):
    assert one_line_error(run(*args), needle).startswith("error: " + needle)


def test_an_A0_of_a_wrong_length_names_the_lengths_it_takes():
    """N (complex A, or Re A) and 2N are taken; the message named 2N alone."""
    import duffing_lattice as dl

    c = dl.preset("paper-hardening").replace(N=11, mu=0.0)
    with pytest.raises(ParameterError, match=r"A0: must have length N = 11 \(A, complex, or Re A\) or 2N = 22"):
        dl.steady_state(c, "order2", A0=np.zeros(3))
    assert dl.steady_state(c, "order2", A0=np.zeros(11), t_max=50.0).A.shape == (11,)


def test_a_forcing_at_the_float_range_is_diverged_without_warnings():
    """F = 1e308 overflows the packed coefficients: the run is diverged at once, which is the
    report; ~15 RuntimeWarnings of the generated pack were printed before it."""
    r = subprocess.run([sys.executable, "-m", "duffing_lattice", "steady", "--set", "F=1e308"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "status diverged" in r.stdout, r.stdout + r.stderr
    assert "Warning" not in r.stderr, r.stderr


# --- every bad option of a call in one error ------------------------------------------------------
def test_every_bad_option_is_named_in_one_error():
    """The options were checked one after another: the first bad one raised and the others were
    found only on the next tries."""
    import duffing_lattice as dl
    c = dl.preset("paper-hardening", N=5)
    with pytest.raises(ParameterError) as e:
        dl.steady_state(c, "order3", method="RK99", rtol=-1.0, terms="bogus", backend="gpu", bound=0.0,
                        max_steps=0, max_wall_s=-1.0, late_samples=0, criterion="strict")
    assert [n for n, _ in e.value.problems] == ["model", "backend", "terms", "method", "rtol", "bound", "max_steps",
                                                "max_wall_s", "late_samples", "criterion"]
    with pytest.raises(ParameterError) as e:
        dl.simulate(c, "lattice", rtol=0.0, atol=float("nan"), periods=-1.0, samples_per_period=2, max_steps=1.5)
    assert [n for n, _ in e.value.problems] == ["rtol", "atol", "periods", "discard", "samples_per_period",
                                                "max_steps"]
    with pytest.raises(ParameterError) as e:
        dl.newton_steady(c, "order2", tol=-1.0, max_iter=0, terms="bogus", throw=2)
    assert [n for n, _ in e.value.problems] == ["terms", "tol", "max_iter", "throw"]
    with pytest.raises(ParameterError) as e:
        dl.continuation(c, "Theta", 0.33, 0.34, model="order3", method="x", terms="bogus", options=3, ds=-1.0,
                        max_points=0, wrong=1)
    assert [n for n, _ in e.value.problems] == ["model", "method", "terms", "options", "wrong", "ds", "max_points"]
    one_line_error(run("steady", "--preset", "paper-hardening", "--model", "order3", "--rtol", "-1",
                       "--terms", "bogus"), "3 invalid parameters: model: ")


def test_a_double_well_site_is_refused_by_the_amplitude_models_only():
    """disorder = -5 (a site's stiffness 1 - 5 = -4 of k): order 2 ran there and gave numbers
    (not_converged), of an expansion about the linear oscillator that does not hold."""
    import duffing_lattice as dl
    c = dl.preset("paper-hardening", N=5)
    bad = c.replace(mu=np.array([0.0, 0.0, -400.0, 0.0, -100.0]))      # 1 + eps mu = -3 and 0
    for model in ("order1", "order2"):
        with pytest.raises(ParameterError) as e:
            dl.steady_state(bad, model)
        (name, msg), = e.value.problems
        assert name == "mu" and msg.startswith("sites 2, 4: the linear stiffness 1 + eps mu_n = -3 at site 2 ")
    dl.steady_state(c.replace(mu=np.array([0.0, 0.0, -99.0, 0.0, 0.0])), "order1", t_max=50.0)   # 0.01 > 0: runs
    # a batch (one pass over the stacked rows, or chain by chain for mixed N) raises the first bad
    # chain's own error
    from duffing_lattice.params import check_amplitude_chains
    worse = c.replace(mu=np.full(5, -500.0))
    with pytest.raises(ParameterError) as single:
        bad.check_amplitude_chain()
    for batch in ([c, bad, worse], [c, c.replace(N=7, mu=np.zeros(7)), bad, worse]):
        with pytest.raises(ParameterError) as e:
            check_amplitude_chains(batch)
        assert e.value.problems == single.value.problems
    check_amplitude_chains([c, c.replace(N=7, mu=np.zeros(7)), c.replace(eps=0.001, mu=np.full(5, -999.0))])
    r = dl.simulate(bad, periods=4, discard=1)                           # the lattice takes the double well
    assert np.all(np.isfinite(r.max_abs_u))
    one_line_error(run("steady", "--preset", "paper-hardening", "--set", "disorder=-5"),
                   "mu: site 20: the linear stiffness 1 + eps mu_n = -4 (", "disorder", "lattice model")


@pytest.mark.parametrize("args, needle", [
    (["study", "robustness", "--quick", "--set", "case.disorder=-5"], "case.disorder: site 20: the linear stiffness"),
    (["study", "robustness", "--quick", "--set", "case.f=" + str([-5.0] + [0.0] * 40)], "case.f: site 0: the linear"),
    (["study", "disorder-sweep", "--quick", "--set", "disorder_max=1.5"],
     "disorder_max: site 20: the linear stiffness 1 + eps mu_n = -0.5 "),
])
def test_a_study_refuses_a_double_well_before_it_runs(args, needle, tmp_path):
    """A study of the amplitude equations names the user's key (the case's disorder or f, or the
    sweep's disorder_max), not the chain's mu, and writes nothing."""
    one_line_error(run(*args, "--out", tmp_path / "o"), needle, "double well")
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())
