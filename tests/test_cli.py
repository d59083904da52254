"""Command line: JSON keys, stores with provenance, one-line errors with exit code 2."""

import json
import subprocess
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from duffing_lattice.cli import app
from duffing_lattice.store import open_zarr

runner = CliRunner()


def run(*args):
    return runner.invoke(app, list(args))


def test_simulate_json_has_the_documented_keys():
    r = run("simulate", "--preset", "paper-hardening", "--set", "N=11", "--periods", "30", "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    for key in ("max_abs_u", "harmonic_Theta_abs", "harmonic_3Theta_abs", "status", "nfev", "wall_s"):
        assert key in d
    assert len(d["max_abs_u"]) == 11 and d["nfev"] > 100


@pytest.mark.parametrize("command, model", [("simulate", "order2"), ("steady", "order1")])
def test_amplitude_json_keys(command, model):
    r = run(command, "--preset", "paper-softening", "--model", model, "--json", "--set", "N=9")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    for key in ("A_abs", "u_amplitude", "E_c", "t_end", "status"):
        assert key in d
    assert len(d["A_abs"]) == 9


def test_steady_writes_a_store_with_provenance(tmp_path):
    cfg = tmp_path / "case.toml"
    cfg.write_text('preset = "paper-softening"\nN = 21\nboundary = "free"\n')
    r = run("steady", "--config", str(cfg), "--set", "Theta=0.315", "--out", str(tmp_path / "out"))
    assert r.exit_code == 0, r.output
    ds = open_zarr(tmp_path / "out" / "steady.zarr")
    assert ds.sizes["site"] == 21
    cfg_attr = json.loads(ds.attrs["config"])
    assert cfg_attr["case"]["Theta"] == 0.315 and cfg_attr["case"]["boundary"] == "free"
    assert cfg_attr["case"]["sign"] == -1
    assert ds.attrs["package_version"] and ds.attrs["git_revision"]
    assert ds["E_c"].attrs["long_name"]
    np.testing.assert_allclose(ds["A_abs"].values, ds["A_abs"].values[::-1], rtol=1e-6)


@pytest.mark.parametrize("args, message", [
    (["steady", "--set", "N=0"], "N: must be an integer >= 1"),
    (["steady", "--set", "zeta=-0.1"], "zeta: damping ratio must be >= 0"),
    (["steady", "--set", "beta=-1.0"], "beta: must be a finite number >= 0"),
    (["steady", "--set", "sign=2"], "sign: must be +1"),
    (["steady", "--set", "eps=1.0"], "eps: must satisfy 0 < eps < 1"),
    (["steady", "--set", "Theta=-0.3"], "Theta: must be a finite number > 0, got -0.3"),
    (["steady", "--set", "Theta=1.0"], "Theta = 1.0 is a singularity"),
    (["steady", "--set", "F=nan"], "F: must be finite"),
    (["steady", "--set", "F=[1.0, 2.0]"], "F: must be a scalar or have length N = 41"),
    (["steady", "--set", "alpha=41"], "coupling order alpha = 41 must be < N = 41"),
    (["steady", "--set", "Thta=0.3"], "Thta: unknown case parameter (did you mean 'Theta'?)"),
    (["steady", "--preset", "nope"], "unknown preset 'nope'"),
    (["simulate", "--model", "order3"], "model: unknown model 'order3'"),
    (["steady", "--method", "Euler"], "method: unknown method 'Euler'"),
    (["steady", "--set", "boundary=open"], "boundary: must be one of"),
    (["steady", "--config", "/nonexistent.toml"], "--config: file not found"),
    (["steady", "--set", "Theta"], "expected key=value"),
])
def test_bad_input_is_one_line_and_exit_code_2(args, message):
    r = run(*args)
    assert r.exit_code == 2
    assert message in r.output
    assert "Traceback" not in r.output


def test_several_bad_fields_in_one_message():
    r = run("steady", "--set", "zeta=-1", "--set", "sign=0", "--set", "Thta=1")
    assert r.exit_code == 2
    assert "3 invalid parameters" in r.output
    assert all(s in r.output for s in ("zeta", "sign", "Thta"))


def test_module_entry_point_and_exit_code():
    p = subprocess.run([sys.executable, "-m", "duffing_lattice", "steady", "--set", "N=-3"],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert p.stderr.strip().startswith("error: N: must be an integer >= 1")
    assert "Traceback" not in p.stderr


# --- D8: the summary's centre is Chain.disordered_site ------------------------------------------
def test_summary_centre_is_the_disordered_site():
    from duffing_lattice.cli import _summary
    from duffing_lattice.params import Chain
    values = np.arange(9, dtype=float) + 1.0
    uniform = Chain(zeta_eps=0.3, mu=-2.0, K=1.0, N=9)          # uniform non-zero mu: no impurity
    assert "centre (site 4) 5" in _summary(values, uniform, "x")
    positive = Chain(zeta_eps=0.3, mu=[0, 0, 0, 0, 0, 0, 3.0, 0, 0], K=1.0)   # a positive impurity
    assert "centre (site 6) 7" in _summary(values, positive, "x")
    # localization ratio max/median: 9 / 5
    assert "max/median 1.8" in _summary(values, uniform, "x")


# --- D7: the amplitude models' sample cap is visible --------------------------------------------
def test_amplitude_samples_cap_is_stated_and_noted():
    from duffing_lattice.cli import AMPLITUDE_SAMPLES_PER_PERIOD, amplitude_samples
    assert AMPLITUDE_SAMPLES_PER_PERIOD == (4, 20)
    assert amplitude_samples(None) == (20, None)
    assert amplitude_samples(10) == (10, None)
    used, note = amplitude_samples(1000)
    assert used == 20 and "1000 -> 20" in note
    used, note = amplitude_samples(2)
    assert used == 4 and "2 -> 4" in note
    import typer.main
    params = {p.name: p for p in typer.main.get_command(app).commands["simulate"].params}
    assert "at most 20" in params["samples_per_period"].help


def test_amplitude_simulate_prints_the_cap_note(monkeypatch):
    from duffing_lattice.solvers import run as run_mod
    seen = {}
    real = run_mod.simulate

    def spy(chain, model, **kw):
        seen.update(kw)
        return real(chain, model, **kw)

    monkeypatch.setattr(run_mod, "simulate", spy)
    r = run("simulate", "--preset", "paper-softening", "--model", "order2", "--set", "N=5", "--periods", "20",
            "--samples-per-period", "1000", "--json")
    assert r.exit_code == 0, r.output
    assert seen["samples_per_period"] == 20
    assert "note: --samples-per-period 1000 -> 20" in r.stderr
    json.loads(r.stdout)                         # the note stays off stdout
    seen.clear()
    r = run("simulate", "--preset", "paper-softening", "--model", "order2", "--set", "N=5", "--periods", "20", "--json")
    assert r.exit_code == 0 and "note" not in r.stderr and seen["samples_per_period"] == 20


# --- store and executor errors are one line and exit code 2 --------------------------------------
@pytest.mark.parametrize("error", ["StoreError", "ExecutorError", "ParameterError"])
def test_store_and_executor_errors_are_one_line(monkeypatch, error):
    from duffing_lattice import cli, errors
    exc = getattr(errors, error)
    message = "resume mismatch: the store was written by another configuration"

    def boom(*args, **kwargs):
        raise exc([("x", message)]) if error == "ParameterError" else exc(message)

    monkeypatch.setattr(cli, "load_case", boom)
    r = run("steady")
    assert r.exit_code == 2
    assert message in r.stderr and "Traceback" not in r.output
    assert len(r.stderr.strip().splitlines()) == 1


def test_compile_command_leaves_every_kernel_cached():
    """`duffing-lattice compile` (run by make's install step) compiles the lane loop and every
    model's kernel; afterwards a run of each model compiles nothing new."""
    from duffing_lattice.solvers import batched, stepper

    r = runner.invoke(app, ["compile"])
    assert r.exit_code == 0, r.output
    assert "kernels ready" in r.output
    loops = dict(stepper.make_integrator(batched.observers.WINDOW, batched.observers.STEADY)._loops)
    kernels = stepper.compile_rhs.cache_info().currsize
    assert len(loops) == 1 and kernels >= len(batched.RHS_PLUGINS)
    batched.precompile()
    assert stepper.compile_rhs.cache_info().currsize == kernels
    assert dict(stepper.make_integrator(batched.observers.WINDOW, batched.observers.STEADY)._loops) == loops
