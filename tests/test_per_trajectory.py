"""Issue 14: per-trajectory Theta / eps / per-site arrays in one compiled batch, mu schedules,
the step cap, the wall-time budget and Ctrl-C on the compiled path, equal to scipy's."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import duffing_lattice as dl
from duffing_lattice import preset
from duffing_lattice.equations.amplitude import make_equation
from duffing_lattice.equations.lattice import Lattice
from duffing_lattice.errors import ParameterError
from duffing_lattice.solvers.batched import integrate_batch
from duffing_lattice.solvers.reference import integrate
from duffing_lattice.status import Status

SRC = str(Path(__file__).resolve().parents[1] / "src")


@pytest.fixture(scope="module")
def small():
    c = preset("paper-hardening")
    return c.replace(N=9, mu=np.where(np.arange(9) == 4, -5.0, 0.0))


def _mixed(c):
    """Chains that differ in Theta (so sigma, Lambda), eps, K, zeta and mu."""
    return [c, c.replace(Theta=c.Theta + 0.004), c.replace(eps=0.9 * c.eps), c.replace(K=0.8 * c.K, Theta=0.33),
            c.replace(mu=np.zeros(9)), c.replace(zeta_eps=1.5 * c.zeta_eps, Theta=c.Theta - 0.003)]


@pytest.mark.parametrize("model", ["order1", "order2"])
def test_steady_states_with_per_trajectory_Theta_equal_scipy(small, model):
    chains = _mixed(small)
    fast = dl.steady_states(chains, model, t_max=3000.0)
    assert all(r.settings["backend"] == "fast" for r in fast)
    for ch, f in zip(chains, fast, strict=True):
        s = dl.steady_state(ch, model, t_max=3000.0, backend="scipy")
        assert f.status == s.status, (ch.Theta, f.status, s.status)
        np.testing.assert_allclose(f.A, s.A, atol=1e-6)
        assert f.nfev == s.nfev and f.n_steps == s.n_steps          # the same steps, batch or not
        one = dl.steady_state(ch, model, t_max=3000.0)
        np.testing.assert_array_equal(one.A, f.A)                   # lanes never exchange numbers
    assert len({round(r.chain.Theta, 6) for r in fast}) >= 4


def test_steady_states_of_chains_of_different_N_in_the_chains_order(small):
    """One run per N (the post-processing stacks sites); each result is the chain's own, bitwise,
    with its own A0 and t_max. Before, the stacking raised a ValueError (base, round 2's start) or
    refused the call."""
    c7 = small.replace(N=7, mu=np.where(np.arange(7) == 3, -5.0, 0.0))
    chains = [small, c7, small.replace(Theta=small.Theta + 0.004), c7.replace(eps=0.9 * c7.eps)]
    A0s = ["rest", "zero", "zero", "rest"]
    t_max = [3000.0, 2500.0, 2000.0, 3000.0]
    res = dl.steady_states(chains, "order2", A0s=A0s, t_max=t_max)
    assert [r.chain for r in res] == chains
    for ch, a0, tm, r in zip(chains, A0s, t_max, res, strict=True):
        one = dl.steady_state(ch, "order2", A0=a0, t_max=tm)
        assert r.A.shape == (ch.N,) and r.status == one.status and r.nfev == one.nfev
        np.testing.assert_array_equal(r.A, one.A)
        np.testing.assert_array_equal(r.u_amplitude, one.u_amplitude)
        assert r.settings["A0"] == a0 and r.settings["t_max"] == tm
    with pytest.raises(dl.ParameterError, match="A0s"):
        dl.steady_states(chains, "order2", A0s=A0s[:3])
    # throw=True raises for the first failure in the chains' order, not in the batches' order
    trio = [small, c7, small]
    got = dl.steady_states(trio, "order2", A0s=["rest", "rest", np.full(small.N, 1e9 + 0j)],
                           t_max=[10000.0, 10.0, 3000.0])
    assert [r.status for r in got] == [dl.Status.CONVERGED, dl.Status.NOT_CONVERGED, dl.Status.DIVERGED]
    with pytest.raises(dl.SolverError) as info:
        dl.steady_states(trio, "order2", A0s=["rest", "rest", np.full(small.N, 1e9 + 0j)],
                         t_max=[10000.0, 10.0, 3000.0], throw=True)
    assert info.value.status == dl.Status.NOT_CONVERGED


def test_a_Theta_sweep_is_one_batch(small):
    from duffing_lattice.solvers import backends

    calls = []
    real = backends.integrate_batch

    def spy(*a, **k):
        calls.append(len(a[1]))
        return real(*a, **k)

    chains = [small.replace(Theta=th) for th in np.linspace(0.33, 0.345, 7)]
    backends.integrate_batch = spy
    try:
        got = dl.steady_states(chains, "order2", t_max=2000.0)
    finally:
        backends.integrate_batch = real
    assert calls == [7]
    assert [r.chain.Theta for r in got] == [c.Theta for c in chains]


def test_lattice_with_per_trajectory_Theta_equals_scipy(small):
    chains = [small, small.replace(Theta=0.33, eps=0.9 * small.eps), small.replace(K=0.5 * small.K, Theta=0.35)]
    kw = dict(periods=12, discard=4, samples_per_period=50)
    fast = dl.ensemble(chains, "lattice", **kw)
    sims = dl.simulations(chains, **kw)
    for b, ch in enumerate(chains):
        s = dl.simulate(ch, backend="scipy", **kw)
        assert int(fast.status[b]) == int(s.status)
        np.testing.assert_allclose(fast.max_abs_u.values[b], s.max_abs_u, atol=1e-6)
        np.testing.assert_allclose(fast.harmonic_Theta_abs.values[b], np.abs(s.harmonics[1]), atol=1e-6)
        np.testing.assert_allclose(fast.harmonic_3Theta_abs.values[b], np.abs(s.harmonics[3]), atol=1e-6)
        # the same steps; the compiled window spares one dense-output evaluation in a step that
        # samples u alone (tests/test_batched.py counts them exactly), scipy's evaluates three
        assert int(fast.nfev[b]) == sims[b].nfev and sims[b].n_steps == s.n_steps
        assert 0 < s.nfev - sims[b].nfev <= s.n_steps


# --- time-dependent disorder ----------------------------------------------------------------------
def _scipy_segments(rhs_of, chain, schedule, y0, t_end):
    """solve_ivp(DOP853) restarted at every breakpoint, as the compiled schedule promises."""
    ends = [t for t, _ in schedule] + [t_end]
    chains = [chain] + [chain.replace(mu=np.broadcast_to(mu, (chain.N,)).copy()) for _, mu in schedule]
    t0, y, nfev = 0.0, np.asarray(y0, float), 0
    for t1, ch in zip(ends, chains, strict=True):
        sol = solve_ivp(rhs_of(ch), (t0, t1), y, method="DOP853", rtol=1e-6, atol=1e-8)
        assert sol.status == 0
        t0, y, nfev = t1, sol.y[:, -1], nfev + sol.nfev
    return y, nfev


def test_lattice_mu_schedule_equals_restarted_scipy(small):
    off = small.replace(mu=0.0)
    T = 2 * np.pi / off.Theta
    schedule = [(5 * T, small.mu), (11 * T, 0.0)]
    r = integrate_batch("lattice", [off, off.replace(Theta=0.33)], "rest", [16 * T, 16 * 2 * np.pi / 0.33],
                        schedule=schedule, workers=1)
    for b, ch in enumerate([off, off.replace(Theta=0.33)]):
        y, nfev = _scipy_segments(lambda c: Lattice(c).rhs, ch, schedule, np.zeros(18), float(r.t[b]))
        assert r.status_names[b] == "not_converged"
        np.testing.assert_allclose(r.y[b], y, atol=1e-6)
        assert int(r.nfev[b]) == nfev                      # restarted at each breakpoint, step for step
    # without the schedule the answer differs (the test can fail)
    plain = integrate_batch("lattice", [off], "rest", 16 * T, workers=1)
    assert np.max(np.abs(plain.y[0] - r.y[0])) > 1e-3


def test_amplitude_mu_schedule_equals_restarted_scipy(small):
    off = small.replace(mu=0.0)
    schedule = [(300.0, small.mu), (900.0, 0.5 * small.mu)]
    for model in ("order1", "order2"):
        r = integrate_batch(model, [off], "rest", 1500.0, schedule=schedule, workers=1)
        eq0 = make_equation(off, model)
        y, nfev = _scipy_segments(lambda c, m=model: make_equation(c, m).rhs, off, schedule, eq0.initial_state("rest"),
                                  1500.0)
        np.testing.assert_allclose(r.y[0], y, atol=1e-6)
        assert int(r.nfev[0]) == nfev


def test_schedule_through_the_scipy_backend_matches(small):
    from duffing_lattice.solvers.backends import Request, run_fast, run_scipy

    off = small.replace(mu=0.0)
    T = 2 * np.pi / off.Theta
    req = Request(off, "lattice", "derived", np.zeros(18), 14 * T, 1e-6, 1e-8, "DOP853", 1e3,
                  schedule=((4 * T, small.mu), (9 * T, 0.0)))
    f, s = run_fast([req])[0], run_scipy(req)
    assert f.status == s.status and f.nfev == s.nfev
    np.testing.assert_allclose(f.y, s.y, atol=1e-6)


def test_bad_schedule_is_a_parameter_error(small):
    with pytest.raises(ParameterError, match="schedule"):
        integrate_batch("lattice", [small], "rest", 10.0, schedule=[(5.0, 0.0), (3.0, 0.0)])
    with pytest.raises(ParameterError, match="schedule"):
        integrate_batch("lattice", [small], "rest", 10.0, schedule=[(5.0, np.zeros(4))])


# --- budgets: a step cap, a wall-time budget, diverged at once, Ctrl-C -----------------------------
def test_initial_state_beyond_the_bound_is_diverged_at_once_on_both_backends():
    c = preset("paper-hardening")
    for backend in ("fast", "scipy"):
        start = time.perf_counter()
        r = dl.steady_state(c, A0=np.full(c.N, 1e100), backend=backend)
        assert r.status == Status.DIVERGED and r.n_steps == 0, (backend, r.status)
        assert time.perf_counter() - start < 30


def test_step_cap_and_wall_budget_fail_with_a_message(small):
    r = integrate_batch("order2", [small, small], "rest", 1e5, max_steps=50, workers=1)
    assert list(r.status_names) == ["failed", "failed"] and list(r.n_accepted) == [50, 50]
    r = integrate_batch("lattice", [small] * 3, "rest", 1e7, max_wall_s=0.2, workers=1)
    assert list(r.status_names) == ["failed"] * 3 and r.stopped.all()
    assert r.wall_s < 5
    out = integrate(Lattice(small).rhs, 0.0, np.zeros(18), 1e7, max_wall_s=0.2)
    assert out.status == Status.FAILED and "wall-time" in out.message


#: Ctrl-C as an interactive Python has it, whatever the suite was started from: a job a
#: non-interactive shell starts with ``&`` (``make test &``) has SIGINT ignored, every child
#: inherits that, and Python then installs no KeyboardInterrupt handler.
_INTERACTIVE_SIGINT = ("import signal\n"
                       "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
                       "signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})\n")


def test_ctrl_c_that_lands_on_a_worker_thread_stops_a_compiled_run():
    """A process-directed SIGINT (Ctrl-C) may be delivered to any thread; Python raises it in the
    main thread only when that thread next runs Python, so a main thread asleep in an untimed wait
    on the workers would sleep through it until every trajectory had ended. Here the signal is
    sent to a worker thread itself: the run must still stop within seconds."""
    code = ("import signal, threading, time\n" + _INTERACTIVE_SIGINT +
            "import duffing_lattice as dl\n"
            "from duffing_lattice.solvers.batched import integrate_batch\n"
            "c = dl.preset('paper-hardening')\n"
            "integrate_batch('lattice', [c], 'rest', 10.0, workers=1)\n"
            "def hit_a_worker():\n"
            "    time.sleep(1.0)\n"
            "    w = [t for t in threading.enumerate() if t.name.startswith('ThreadPoolExecutor')]\n"
            "    signal.pthread_kill(w[0].ident, signal.SIGINT)\n"
            "threading.Thread(target=hit_a_worker, daemon=True).start()\n"
            "t = time.perf_counter()\n"
            "try:\n"
            "    integrate_batch('lattice', [c] * 64, 'rest', 1e8, workers=2, max_steps=10**9)\n"
            "except KeyboardInterrupt:\n"
            "    print('interrupted after', round(time.perf_counter() - t, 1))\n")
    env = dict(os.environ, PYTHONPATH=SRC)
    try:
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("a Ctrl-C delivered to a worker thread did not stop the run within 60 s")
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("interrupted after"), out.stdout
    assert float(out.stdout.split()[-1]) < 5.0


def test_ctrl_c_stops_a_compiled_run():
    code = (_INTERACTIVE_SIGINT + "import numpy as np, duffing_lattice as dl\n"
            "from duffing_lattice.solvers.batched import integrate_batch\n"
            "c = dl.preset('paper-hardening')\n"
            "integrate_batch('lattice', [c], 'rest', 10.0, workers=1)\n"          # compile first
            "print('ready', flush=True)\n"
            # a run that cannot end by itself before the signal (1e5 accepted steps, the default
            # cap, took ~1 s once the kernels got faster), on two worker threads
            "integrate_batch('lattice', [c] * 64, 'rest', 1e8, workers=2, max_steps=10**9)\n")
    env = dict(os.environ, PYTHONPATH=SRC)
    p = subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    try:
        assert p.stdout is not None
        assert p.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=20)
    finally:
        if p.poll() is None:
            p.kill()
    assert "KeyboardInterrupt" in err


def test_disorder_toggle_compiled_equals_scipy_segments():
    from duffing_lattice.studies.disorder_toggle import DisorderToggle

    study = DisorderToggle()
    cfg = study.config({"regimes": ["hardening"], "on_period": 10, "off_period": 25, "periods": 40}, quick=True)
    assert cfg.method == "DOP853"
    task = study.tasks(cfg)[0]
    fast = study.compute(cfg, task)
    study.compiled = False
    ref = study.compute(cfg, task)
    assert int(fast.values["status"][0]) == int(ref.values["status"][0]) == int(Status.COMPLETED)
    np.testing.assert_allclose(fast.values["envelope"], ref.values["envelope"], atol=1e-6)
    np.testing.assert_allclose(fast.values["u_probe"], ref.values["u_probe"], atol=1e-6)
    # the disorder is felt: the envelope at the impurity differs before, during and after
    env = fast.values["envelope"][0]
    assert np.max(np.abs(env[24] - env[9])) > 1e-3


# --- hangs: every run ends, with a status or one error line --------------------------------------
def _cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=SRC)
    return subprocess.run([sys.executable, "-m", "duffing_lattice", *args], env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize("args, status", [
    (("steady", "--set", "F=1e100"), "diverged"),
    (("steady", "--model", "order1", "--set", "F=1e300"), "diverged"),
    (("steady", "--set", "F=1e60"), "diverged"),
    (("steady", "--set", "C_nl1=1e6"), "failed"),
])
def test_runaway_runs_end_with_a_status(args, status):
    p = _cli(*args, timeout=90)
    assert p.returncode == 0, p.stderr
    assert f"status {status}" in p.stdout and "Traceback" not in p.stderr


def test_a_window_that_cannot_be_sampled_is_refused_up_front():
    p = _cli("simulate", "--periods", "10", "--discard", "1", "--samples-per-period", "100000000000", timeout=60)
    # refused before any work, naming what the user asked for and the memory it would need
    assert p.returncode == 2 and "samples per period" in p.stderr and "GiB" in p.stderr, p.stderr
    with pytest.raises(ParameterError, match="samples_per_period"):
        dl.simulate(preset("paper-hardening"), periods=10, discard=1, samples_per_period=10**11)
    with pytest.raises(ParameterError, match="GiB"):
        dl.simulate(preset("paper-hardening"), periods=10, discard=1, samples_per_period=10**8, store=True)


def test_api_budget_options_are_checked_and_applied(small):
    with pytest.raises(ParameterError, match="max_steps"):
        dl.steady_state(small, max_steps=0)
    with pytest.raises(ParameterError, match="max_wall_s"):
        dl.simulate(small, max_wall_s=-1.0)
    for backend in ("fast", "scipy"):
        r = dl.steady_state(small, t_max=1e5, max_steps=20, backend=backend)
        assert r.status == Status.FAILED and r.n_steps == 20, backend


# --- batched post-processing ---------------------------------------------------------------------
def test_batched_max_abs_u_equals_the_one_max_abs_u():
    from duffing_lattice.equations import reconstruct
    from duffing_lattice.solvers.time_results import _max_abs_u

    S = 10000
    for seed, r3 in ((0, 0.1), (1, 1.0), (2, 2.0), (3, 0.0), (4, 0.3), (5, 0.5)):
        rng = np.random.default_rng(seed)
        C = np.stack([rng.standard_normal(S) + 1j * rng.standard_normal(S),
                      r3 * (rng.standard_normal(S) + 1j * rng.standard_normal(S))])
        ref = reconstruct.amplitude({1: C[0], 3: C[1]}, 0.336)
        np.testing.assert_allclose(_max_abs_u(C, np.array([1.0, 3.0])), ref, rtol=1e-13, atol=0)
    # an even harmonic (no half-period symmetry) and a higher one go through the same recurrence
    rng = np.random.default_rng(6)
    C = rng.standard_normal((2, 2000)) + 1j * rng.standard_normal((2, 2000))
    for hs in ((1, 2), (1, 5)):
        ref = reconstruct.amplitude({hs[0]: C[0], hs[1]: C[1]}, 0.336)
        np.testing.assert_allclose(_max_abs_u(C, np.array(hs, float)), ref, rtol=1e-13, atol=0)
    # the refinement builds cos / sin of h s as powers of exp(i s): whole harmonics only
    for hs in ([1.0, 2.5], [0.0, 1.0], []):
        with pytest.raises(ValueError, match="whole numbers"):
            _max_abs_u(np.ones((len(hs), 3), complex), np.array(hs))


def test_batched_max_abs_u_is_exact_to_rounding():
    """Against 40-digit maxima (mpmath): within a few units of rounding (the Newton iterates' cos / sin
    come from the sample table and a Taylor series, the last step from a Taylor series)."""
    import mpmath as mp

    from duffing_lattice.solvers.time_results import MIN_SAMPLES, _max_abs_u

    with mp.workdps(40):          # the context's precision, restored after (sympy shares it)
        rng = np.random.default_rng(11)
        for hs in ((1, 3), (1, 5)):
            C = rng.standard_normal((2, 30)) + 1j * rng.standard_normal((2, 30))
            C[1] *= rng.uniform(0.0, 1.5, 30)
            got = _max_abs_u(C, np.array(hs, float))
            s = np.linspace(0.0, 2.0 * np.pi, 4096, endpoint=False)
            for k in range(C.shape[1]):
                c = [mp.mpc(complex(v)) for v in C[:, k]]

                def u(x, c=c, hs=hs):
                    return mp.re(c[0] * mp.expj(hs[0] * x) + c[1] * mp.expj(hs[1] * x))

                def du(x, c=c, hs=hs):
                    return mp.re(1j * (hs[0] * c[0] * mp.expj(hs[0] * x) + hs[1] * c[1] * mp.expj(hs[1] * x)))

                samples = np.abs(np.real(C[0, k] * np.exp(1j * hs[0] * s) + C[1, k] * np.exp(1j * hs[1] * s)))
                ref = max(abs(u(mp.findroot(du, float(s[m])))) for m in np.argsort(samples)[-4:])
                assert abs(got[k] - float(ref)) <= 8e-16 * float(ref), (hs, k, got[k], ref)
    with pytest.raises(ValueError, match="samples must be"):
        _max_abs_u(np.ones((2, 3), complex), np.array([1.0, 3.0]), samples=MIN_SAMPLES - 2)


def test_batched_observables_equal_the_per_chain_ones(small):
    from duffing_lattice.solvers.time_results import amplitude_observables, amplitude_observables_batch

    chains = _mixed(small)
    res = dl.steady_states(chains, "order2", t_max=3000.0)
    A = np.array([r.A for r in res])
    A[2] = np.nan
    u, E = amplitude_observables_batch(A, chains, "order2", "derived")
    for b, c in enumerate(chains):
        u1, E1 = amplitude_observables(A[b], c, "order2", "derived")
        np.testing.assert_allclose(u[b], u1, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(E[b], E1, rtol=1e-12, atol=1e-15)
    assert np.all(np.isnan(u[2])) and np.all(np.isnan(E[2]))


def test_time_domain_sweeps_batch_branches_and_equal_one_branch_at_a_time(small):
    from duffing_lattice.studies.common import time_domain_sweep, time_domain_sweeps

    Th = np.linspace(0.33, 0.345, 4)
    up = [small.replace(Theta=float(t)) for t in Th]
    down = up[::-1]
    other = [small.replace(Theta=float(t), eps=0.9 * small.eps) for t in Th[:3]]
    got = time_domain_sweeps([up, down, other], t_max=3000.0)
    for br, g in zip([up, down, other], got, strict=True):
        one = time_domain_sweep(br, t_max=3000.0)
        np.testing.assert_array_equal(g["status"], one["status"])
        np.testing.assert_allclose(g["A"], one["A"], atol=1e-12)


def test_the_compile_message_is_printed_once_and_only_when_the_cache_lacks_the_code(tmp_path):
    code = ("import duffing_lattice as dl\n"
            "c = dl.preset('paper-hardening').replace(N=5, mu=0.0)\n"
            "dl.simulate(c, periods=3, discard=1)\n"
            "dl.simulate(c, 'order2', periods=3)\n")
    env = dict(os.environ, PYTHONPATH=SRC, NUMBA_CACHE_DIR=str(tmp_path))
    cold = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert cold.returncode == 0, cold.stderr
    assert cold.stderr.count("compiling kernels (first run only)") == 1      # a loop and two kernels
    warm = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert warm.returncode == 0 and "compiling kernels" not in warm.stderr
    assert any(tmp_path.rglob("*_run_lanes_*.nbi")) and any(tmp_path.rglob("*order2_derived_rhs_*.nbi"))


# --- ISSUE16 M3: valid runs accepted, API errors are ParameterError naming the field ---------------
@pytest.mark.parametrize("periods", [5, 7, 10, 13, 20])
def test_amplitude_simulate_accepts_any_number_of_periods(periods):
    r = dl.simulate(preset("paper-hardening"), "order1", periods=periods)
    assert r.t_end == pytest.approx(periods * 2 * np.pi / 0.336)
    assert r.status not in (Status.FAILED, Status.DIVERGED)        # the lattice's discard of 200 is not applied


@pytest.mark.parametrize("call, field", [
    (lambda c: dl.steady_state(c, late_samples=0), "late_samples"),
    (lambda c: dl.ensemble([]), "chains"),
    (lambda c: dl.ensemble([c, c.replace(N=11, mu=0.0)]), "chains"),
    (lambda c: dl.simulate("x"), "chain"),
])
def test_api_errors_are_parameter_errors_naming_the_field(call, field):
    with pytest.raises(ParameterError) as e:
        call(preset("paper-hardening"))
    assert field in {p[0] for p in e.value.problems}


def test_simulations_with_one_start_each_equal_simulate():
    """``simulations`` runs chains of different Theta from their own initial states in one batch;
    each result equals its own ``simulate`` (lanes never exchange numbers), settings included."""
    c = preset("one-dof-hardening")
    chains = [c.replace(Theta=float(t)) for t in (0.33, 0.336, 0.34)]
    y0s = ["rest", np.array([0.1, 0.0]), np.array([1.0, 0.2])]
    many = dl.simulations(chains, y0s=y0s, periods=20, discard=5)
    for ch, y0, got in zip(chains, y0s, many, strict=True):
        one = dl.simulate(ch, y0=y0, periods=20, discard=5)
        assert got.status == one.status and got.settings["y0"] == one.settings["y0"]
        np.testing.assert_array_equal(got.max_abs_u, one.max_abs_u)
        np.testing.assert_array_equal(got.y_end, one.y_end)
    assert many[0].settings["y0"] == "rest" and many[1].settings["y0"] != "rest"
    with pytest.raises(ParameterError, match="y0s"):
        dl.simulations(chains, y0s=y0s[:2])


def test_initial_amplitude_states_equal_the_per_chain_ones(small):
    """The batched initial states (the "rest" rows from one array, each frequency checked once)
    equal initial_amplitude_state chain by chain, signed zeros included; a singular Theta in the
    batch is refused by name."""
    from duffing_lattice.equations.amplitude import initial_amplitude_state, initial_amplitude_states
    from duffing_lattice.errors import ParameterError

    chains = [small.replace(Theta=th) for th in (0.33, 0.34, 0.33, 0.35)]
    kinds = ["rest", "zero", np.full(small.N, 0.1 + 0.2j), "rest"]
    for got, c, k in zip(initial_amplitude_states(chains, kinds), chains, kinds, strict=True):
        want = initial_amplitude_state(c, k)
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
    with pytest.raises(ParameterError, match="Theta"):
        initial_amplitude_states(chains + [small.replace(Theta=1.0)], kinds + ["rest"])
