"""The public API: one surface, one answer whatever the backend, every option on every path."""

import json
import pickle

import numpy as np
import pytest

import duffing_lattice as dl
from duffing_lattice.solvers.backends import Request, batch_groups, fast_path_reason
from duffing_lattice.solvers.run import simulate, steady_batch, steady_state, steady_states
from duffing_lattice.status import Status

from conftest import random_chain

API = ["simulate", "steady_state", "steady_states", "ensemble", "continuation", "newton_steady",
       "SimulationResult", "SteadyState", "BatchResult", "Branch", "SpecialPoint", "NewtonResult", "Status",
       "ParameterError", "SolverError"]


def test_public_names_come_from_the_root():
    for name in API:
        assert name in dl.__all__, name
        assert getattr(dl, name) is not None
    assert not [n for n in dl.__all__ if n.startswith("_") and n != "__version__"]
    assert not hasattr(dl, "_steady")
    assert issubclass(dl.SolverError, RuntimeError) and issubclass(dl.ParameterError, ValueError)
    assert isinstance(dl.__version__, str) and dl.__version__


# --- D1: A0s reach every path ------------------------------------------------------------------
def test_ensemble_honours_A0s_when_chains_cannot_share_a_batch(softening):
    # Theta differs: two batches. Before: the fallback dropped A0s and gave the from-rest answer 1.3121.
    chains = [softening.replace(Theta=0.318), softening.replace(Theta=0.3181)]
    ds = dl.ensemble(chains, "order2", A0s=["zero", "zero"])
    one = dl.steady_state(chains[0], A0="zero")
    assert one.A_abs[20] == pytest.approx(0.2310, abs=1e-4)
    np.testing.assert_array_equal(ds.A_abs.values[0], one.A_abs)
    np.testing.assert_array_equal(ds.A_abs.values[1], dl.steady_state(chains[1], A0="zero").A_abs)
    rest = dl.steady_state(chains[0])
    assert rest.A_abs[20] == pytest.approx(1.3121, abs=1e-4)   # the other branch: the test can fail


def test_ensemble_arrays_equal_the_per_chain_results(hardening):
    """ensemble builds its Dataset from the batch's arrays; the same numbers as steady_states'
    per-chain results (and as the throw=True path, which goes through them), options checked."""
    chains = [hardening.replace(Theta=th) for th in (0.33, 0.335, 0.34)]
    ds = dl.ensemble(chains, "order1")
    ss = steady_states(chains, "order1")
    assert all(r.status is Status.CONVERGED for r in ss)
    thrown = dl.ensemble(chains, "order1", throw=True)
    np.testing.assert_array_equal(ds.status.values, [int(r.status) for r in ss])
    np.testing.assert_array_equal(ds.A_abs.values, np.abs([r.A for r in ss]))
    np.testing.assert_array_equal(ds.u_amplitude.values, [r.u_amplitude for r in ss])
    np.testing.assert_array_equal(ds.E_c.values, [r.E_c for r in ss])
    np.testing.assert_array_equal(ds.t_end.values, [r.t_end for r in ss])
    np.testing.assert_array_equal(ds.nfev.values, [r.nfev for r in ss])
    for v in ds.data_vars:
        np.testing.assert_array_equal(ds[v].values, thrown[v].values)
    assert ds.attrs == thrown.attrs and ds.status.attrs == thrown.status.attrs
    with pytest.raises(TypeError, match="unexpected options \\['tmax'\\]"):
        dl.ensemble(chains, "order1", tmax=3000.0)
    with pytest.raises(dl.SolverError):
        dl.ensemble(chains, "order1", t_max=10.0, throw=True)


@pytest.mark.parametrize("model, options", [("order1", {}), ("order2", {"throw": True}),
                                            ("lattice", {"periods": 20, "discard": 5})])
def test_ensemble_dataset_says_what_it_holds(hardening, model, options):
    """Every variable has its long name and units (the one table, results.OBSERVABLE_ATTRS), the
    Dataset the run's settings and its provenance."""
    from duffing_lattice.solvers.results import OBSERVABLE_ATTRS
    c = hardening.replace(N=5, mu=0.0)
    ds = dl.ensemble([c, c.replace(Theta=0.337)], model, **options)
    for name, var in ds.data_vars.items():
        expected = Status.cf_attrs() if name == "status" else dict(OBSERVABLE_ATTRS[name])
        assert var.attrs == expected, name
        assert name == "status" or var.attrs["units"] in ("1", "rad", "1 (t = omega0 t_f)")
    settings = json.loads(ds.attrs["settings"])
    assert settings["rtol"] == 1e-6 and settings["atol"] == 1e-8 and settings["backend"] == "fast"
    assert settings.get("terms") == "derived" and ds.attrs["model"] == model and ds.attrs["backend"] == "fast"
    assert ds.attrs["package"] == "duffing-lattice" and ds.attrs["version"] and ds.attrs["git_revision"]


def test_steady_batch_is_steady_states_as_arrays(hardening):
    c = hardening.replace(N=11, mu=np.where(np.arange(11) == 5, -5.0, 0.0))
    chains = [c, c.replace(K=0.9 * c.K), c.replace(Theta=c.Theta + 1e-3)]
    t_max = [None, 50.0, None]                                  # the second ends not converged
    run = steady_batch(chains, "order2", t_max=t_max, terms="paper", max_steps=20000)
    ss = steady_states(chains, "order2", t_max=t_max, terms="paper", max_steps=20000)
    assert [st for st in run.status] == [r.status for r in ss]
    assert run.status[0] is Status.CONVERGED and run.status[1] is not Status.CONVERGED
    np.testing.assert_array_equal(run.A, [r.A for r in ss])
    np.testing.assert_array_equal(run.u_amplitude, [r.u_amplitude for r in ss])
    np.testing.assert_array_equal(run.E_c, [r.E_c for r in ss])
    assert [raw.nfev for raw in run.raws] == [r.nfev for r in ss]
    with pytest.raises(dl.ParameterError, match="throw"):
        steady_batch(chains, "order2", throw=True)
    with pytest.raises(dl.ParameterError, match="must share N"):
        steady_batch([c, hardening], "order2")
    with pytest.raises(dl.ParameterError, match="at least one Chain"):
        steady_batch([], "order2")
    with pytest.raises(TypeError, match="tmax"):
        steady_batch(chains, "order2", tmax=1.0)


def test_steady_states_groups_batches_and_keeps_every_option(hardening):
    c = hardening.replace(N=11, mu=np.where(np.arange(11) == 5, -5.0, 0.0))
    chains = [c, c.replace(K=0.9 * c.K), c.replace(Theta=c.Theta + 1e-3)]
    A0s = ["rest", "zero", 0.1 * np.ones(11, complex)]
    got = steady_states(chains, A0s=A0s, t_max=4000.0, terms="paper")
    for ch, a0, g in zip(chains, A0s, got, strict=True):
        one = steady_state(ch, A0=a0, t_max=4000.0, terms="paper")
        np.testing.assert_array_equal(g.A, one.A)
        assert g.status == one.status and g.settings["terms"] == "paper" and g.settings["t_max"] == 4000.0


def test_batch_groups_say_why():
    c = random_chain(np.random.default_rng(1), N=7)
    y = np.zeros(14)

    def req(ch):
        return Request(ch, "order2", "derived", y, 10.0, 1e-6, 1e-8, "DOP853", 1e2)

    # Theta, eps and the per-site arrays are per trajectory (issue 14): only the shared fields split
    groups = batch_groups([req(c), req(c.replace(K=2.0)), req(c.replace(Theta=0.35)), req(c.replace(eps=0.02)),
                           req(c.replace(sign=-c.sign)), req(c.replace(Theta=0.35, K=0.5))])
    assert [g.indices for g in groups] == [(0, 1, 2, 3, 5), (4,)]
    assert groups[0].reason == "" and "sign" in groups[1].reason
    assert "K" not in groups[1].reason and "Theta" not in groups[1].reason
    assert fast_path_reason("fast", "order2", "DOP853") == ""
    assert "RK45" in fast_path_reason("fast", "order2", "RK45")
    assert "scipy" in fast_path_reason("scipy", "lattice", "DOP853")
    assert "not compiled" in fast_path_reason("fast", "resonance_3_1", "DOP853")


# --- D2: one status on both backends -------------------------------------------------------------
def test_simulate_amplitude_without_store_has_the_same_status_on_both_backends(hardening):
    a = simulate(hardening, "order2", store=False, backend="fast")
    b = simulate(hardening, "order2", store=False, backend="scipy")
    assert a.status == b.status == Status.CONVERGED      # before: scipy said not_converged
    assert a.y is None and b.y is None                     # store=False is honoured on both
    np.testing.assert_allclose(a.y_end, b.y_end, rtol=1e-6, atol=1e-12)
    assert a.settings["backend"] == "fast" and b.settings["backend"] == "scipy"


# --- a table of calls on both backends ----------------------------------------------------------
def _small(hardening):
    return hardening.replace(N=9, mu=np.where(np.arange(9) == 4, -5.0, 0.0))


def _table():
    rng = np.random.default_rng(7)
    periodic = random_chain(rng, N=7, alpha=2, boundary="periodic", sign=-1).replace(K=0.8)
    h = dl.preset("paper-hardening")
    small = _small(h)
    sited = small.replace(K=np.linspace(0.8, 1.2, 9))
    A_guess = 0.05 * np.exp(1j * np.arange(9))
    soft = dl.preset("paper-softening")
    soft21 = soft.replace(N=21, mu=np.where(np.arange(21) == 10, soft.mu.min(), 0.0), Theta=0.326)
    lat = dict(periods=24, discard=16, samples_per_period=100)
    amp = dict(periods=60, samples_per_period=8)
    return {
        "steady order2 rest derived": lambda b: steady_state(small, "order2", t_max=4000.0, backend=b),
        "steady order2 zero paper": lambda b: steady_state(small, "order2", A0="zero", terms="paper",
                                                           t_max=4000.0, backend=b),
        "steady order1 array": lambda b: steady_state(sited, "order1", A0=A_guess, t_max=4000.0, backend=b),
        "steady periodic boundary": lambda b: steady_state(periodic, "order2", t_max=3000.0, backend=b),
        "steady periodic label": lambda b: steady_state(soft21, "order2", t_max=6000.0, backend=b),
        "steady diverged": lambda b: steady_state(small.replace(Theta=0.3), bound=0.05, t_max=3000.0, backend=b),
        "steady_states mixed": lambda b: steady_states([small, sited, small.replace(Theta=0.337)],
                                                       A0s=["rest", "zero", A_guess], t_max=3000.0, backend=b),
        "ensemble order2": lambda b: dl.ensemble([small, sited], "order2", A0s=["zero", "rest"], t_max=3000.0,
                                                 backend=b),
        "simulate lattice": lambda b: simulate(small, **lat, backend=b),
        "simulate lattice converged": lambda b: simulate(small, periods=150, discard=140, samples_per_period=20,
                                                         backend=b),
        "simulate lattice store": lambda b: simulate(sited, **lat, store=True, backend=b),
        "simulate lattice periodic": lambda b: simulate(periodic, **lat, backend=b),
        "simulate order2 store": lambda b: simulate(small, "order2", **amp, backend=b),
        "simulate order2 no store paper": lambda b: simulate(small, "order2", **amp, store=False, terms="paper",
                                                             backend=b),
        "simulate order1 zero": lambda b: simulate(sited, "order1", **amp, y0="zero", backend=b),
        "ensemble lattice": lambda b: dl.ensemble([small, sited], "lattice", **lat, backend=b),
    }


def _same(a, b, name):
    if isinstance(a, list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _same(x, y, name)
        return
    if hasattr(a, "data_vars"):   # an ensemble Dataset
        np.testing.assert_array_equal(a.status.values, b.status.values, err_msg=name)
        for v in a.data_vars:
            if v in ("status", "nfev", "A_phase"):
                continue
            np.testing.assert_allclose(a[v].values, b[v].values, rtol=1e-6, atol=1e-12, err_msg=f"{name}: {v}")
        return
    assert a.status == b.status, (name, a.status, b.status, a.message, b.message)
    assert a.t_end == pytest.approx(b.t_end, rel=1e-9), name
    assert abs(a.n_steps - b.n_steps) <= 0.01 * b.n_steps + 1, name
    # the compiled lattice window spares one of the three dense-output evaluations in a step that
    # samples u alone (stepper n_q), scipy's dense output evaluates all three
    spared = b.n_steps if a.model == "lattice" else 0
    assert -spared - 0.01 * b.nfev - 4 <= a.nfev - b.nfev <= 0.01 * b.nfev + 4, name
    if isinstance(a, dl.SteadyState):
        np.testing.assert_allclose(a.A_abs, b.A_abs, rtol=1e-6, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(a.u_amplitude, b.u_amplitude, rtol=1e-6, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(a.E_c, b.E_c, rtol=1e-6, atol=1e-12, err_msg=name)
        return
    np.testing.assert_allclose(a.y_end, b.y_end, rtol=1e-6, atol=1e-10, err_msg=name)
    if a.model == "lattice":
        np.testing.assert_allclose(a.max_abs_u, b.max_abs_u, rtol=1e-6, err_msg=name)
        for h in (1, 3):
            np.testing.assert_allclose(np.abs(a.harmonics[h]), np.abs(b.harmonics[h]), rtol=1e-6, atol=1e-12,
                                       err_msg=name)
    assert (a.y is None) == (b.y is None), name
    if a.y is not None:
        np.testing.assert_array_equal(a.t, b.t)
        np.testing.assert_allclose(a.y, b.y, rtol=1e-6, atol=1e-10, err_msg=name)


def test_both_backends_give_the_same_answer_for_a_table_of_calls():
    statuses = set()
    for name, call in _table().items():
        fast, ref = call("fast"), call("scipy")
        _same(fast, ref, name)
        for r in fast if isinstance(fast, list) else [fast]:
            if not hasattr(r, "data_vars"):
                assert r.settings["backend"] == "fast", name
                statuses.add(r.status)
        for r in ref if isinstance(ref, list) else [ref]:
            if not hasattr(r, "data_vars"):
                assert r.settings["backend"] == "scipy", name
    # The table covers several outcomes (the comparison is of statuses, not only of numbers).
    assert {Status.CONVERGED, Status.NOT_CONVERGED, Status.PERIODIC, Status.DIVERGED} <= statuses


def test_other_methods_run_on_scipy_and_say_why(hardening):
    c = _small(hardening)
    r = steady_state(c, "order2", method="RK45", t_max=2000.0)
    assert r.settings["backend"] == "scipy" and "RK45" in r.settings["fallback"]


# --- results: immutable, one base, errors only where asked -------------------------------------
def test_results_are_frozen_and_read_only(hardening):
    c = _small(hardening)
    s = steady_state(c, t_max=4000.0)
    r = simulate(c, periods=6, discard=2, samples_per_period=50)
    for res in (s, r):
        assert isinstance(res, dl.solvers.results.Result) and isinstance(res.status, Status)
        with pytest.raises(AttributeError):
            res.status = Status.FAILED
        with pytest.raises(TypeError):
            res.settings["rtol"] = 1.0
        assert res.provenance["package"] == "duffing-lattice"
    with pytest.raises(ValueError):
        s.A[0] = 0.0
    with pytest.raises(TypeError):
        r.harmonics[1] = 0
    with pytest.raises(ValueError):
        r.max_abs_u[0] = 0.0
    back = pickle.loads(pickle.dumps(r))
    np.testing.assert_array_equal(back.harmonics[3], r.harmonics[3])
    assert back.settings == dict(r.settings) and back.status == r.status


def test_throw_raises_solver_error_and_the_default_returns_the_status(softening):
    diverging = dict(bound=1.0, t_max=2e4)
    s = steady_state(softening, **diverging)
    assert s.status == Status.DIVERGED and not s.ok
    with pytest.raises(dl.SolverError, match="diverged") as info:
        steady_state(softening, throw=True, **diverging)
    assert info.value.status == Status.DIVERGED
    with pytest.raises(dl.SolverError):
        s.raise_for_status()
    ok = steady_state(softening.replace(Theta=0.318), A0="zero", throw=True)
    assert ok.ok


def test_bad_input_is_a_parameter_error(hardening):
    with pytest.raises(dl.ParameterError, match="backend"):
        steady_state(hardening, backend="gpu")
    with pytest.raises(dl.ParameterError, match="terms"):
        simulate(hardening, terms="printed")
    with pytest.raises(dl.ParameterError, match="A0s"):
        steady_states([hardening, hardening], A0s=["rest"])
    with pytest.raises(dl.ParameterError, match="model"):
        simulate(hardening, model="order3")
    with pytest.raises(dl.ParameterError, match="N"):
        dl.ensemble([hardening, dl.preset("paper-hardening", N=11)])


def test_steady_state_from_simulation_is_the_reconstruction_at_t_end(hardening):
    c = _small(hardening)
    sim = simulate(c, "order2", periods=60, samples_per_period=8)
    ss = dl.SteadyState.from_simulation(sim)
    np.testing.assert_array_equal(ss.A, sim.A[-1])
    assert ss.status == sim.status and ss.t_end == sim.t_end and ss.settings == sim.settings
    one = steady_state(c, t_max=sim.t_end, criterion=dl.solvers.steady.SteadyCriterion(tol_d1=1e-30, tol_d2=1e-30))
    np.testing.assert_allclose(ss.A, one.A, rtol=1e-9)
    np.testing.assert_allclose(ss.u_amplitude, one.u_amplitude, rtol=1e-9)
    np.testing.assert_allclose(ss.E_c, one.E_c, rtol=1e-9)
    with pytest.raises(TypeError):
        dl.SteadyState.from_simulation(simulate(c, periods=4, discard=2, samples_per_period=20))


def test_no_exception_is_swallowed_in_the_api():
    import ast
    import inspect

    from duffing_lattice.solvers import backends, continuation, reference, run, steady, time_results

    for mod in (backends, continuation, reference, run, steady, time_results):
        for node in ast.walk(ast.parse(inspect.getsource(mod))):
            if isinstance(node, ast.ExceptHandler):
                assert node.type is not None, f"bare except in {mod.__name__}"
                names = {n.id for n in ast.walk(node.type) if isinstance(n, ast.Name)}
                assert not names & {"Exception", "BaseException"}, f"{mod.__name__}:{node.lineno}"


def test_a_programming_error_in_the_integrator_propagates(monkeypatch, hardening):
    from duffing_lattice.solvers import backends

    def broken(*args, **kwargs):
        raise TypeError("bug")

    monkeypatch.setattr(backends, "integrate_batch", broken)
    with pytest.raises(TypeError, match="bug"):
        dl.ensemble([hardening, hardening.replace(Theta=0.34)], "order2")


# --- continuation: one vocabulary, immutable branch, named constants ----------------------------
@pytest.fixture(scope="module")
def one_dof_branch():
    return dl.continuation(dl.preset("one-dof-hardening"), "Theta", 0.3405, 0.3425, ds=1e-2)


def test_branch_is_a_result_with_status_and_end_state(one_dof_branch):
    br = one_dof_branch
    assert isinstance(br, dl.solvers.results.Result) and br.status is Status.COMPLETED and br.ok
    assert br.end_state is not None and br.end_state.shape == (1,) and "end_state" not in br.settings
    assert br.settings["terms"] == "derived" and br.provenance["package"] == "duffing-lattice"
    with pytest.raises(TypeError):
        br.settings["terms"] = "paper"
    with pytest.raises(ValueError):
        br.p[0] = 0.0
    assert np.max(np.abs(br.end_state)) == pytest.approx(br.max_abs_A[-1], rel=1e-12)
    assert [sp.kind for sp in br.special_points] == [dl.SpecialKind.FOLD] * 2
    assert all(sp.kind == "fold" and sp.kind.code == 0 for sp in br.special_points)


def test_special_kinds_have_one_mapping_for_the_study():
    K = dl.SpecialKind
    assert [(k.label, k.code) for k in K] == [("fold", 0), ("hopf", 1), ("bp", 2)]
    assert K("bp") is K.BP and K.from_code(2) is K.BP
    assert K.cf_attrs()["flag_meanings"] == "none fold hopf bp" and K.cf_attrs()["flag_values"] == [-1, 0, 1, 2]


def test_max_points_is_not_converged_with_a_message():
    br = dl.continuation(dl.preset("one-dof-hardening"), "Theta", 0.3405, 0.3425, ds=1e-3, max_points=3)
    assert br.status is Status.NOT_CONVERGED and "max_points" in br.message and len(br) == 3
    with pytest.raises(dl.SolverError, match="max_points"):
        br.raise_for_status()
    # throw=True raises where the branch stops short, and returns a branch that reaches the end
    with pytest.raises(dl.SolverError, match="max_points") as info:
        dl.continuation(dl.preset("one-dof-hardening"), "Theta", 0.3405, 0.3425, ds=1e-3, max_points=3, throw=True)
    assert info.value.status is Status.NOT_CONVERGED
    whole = dl.continuation(dl.preset("one-dof-hardening"), "Theta", 0.3405, 0.3425, ds=1e-3, throw=True)
    assert whole.status is Status.COMPLETED
    with pytest.raises(dl.ParameterError, match="throw"):
        dl.continuation(dl.preset("one-dof-hardening"), "Theta", 0.3405, 0.3425, throw="yes")


def test_step_adaptation_constants_are_options():
    c = dl.preset("one-dof-hardening")
    base = dl.continuation(c, "Theta", 0.3405, 0.3425, ds=1e-3)
    slow = dl.continuation(c, "Theta", 0.3405, 0.3425, ds=1e-3, grow=1.1)
    assert slow.status is Status.COMPLETED and len(slow) > len(base)   # the option is used
    for bad in (dict(grow=1.0), dict(shrink=1.2), dict(fail_shrink=0.0), dict(fast_corrector=6, slow_corrector=6),
                dict(max_bisections=0)):
        with pytest.raises(dl.ParameterError):
            dl.ContinuationOptions(**bad)


def test_default_start_is_the_time_domain_steady_state_polished_by_newton(hardening):
    c = hardening.replace(N=11, mu=np.where(np.arange(11) == 5, -5.0, 0.0))
    br = dl.continuation(c, "Theta", c.Theta, c.Theta + 2e-4, ds=1e-4, max_points=2, save_states=True)
    td = dl.steady_state(c)
    assert td.converged
    polished = dl.newton_steady(c, A0=td.A, tol=1e-11, step_tol=1e-9, max_iter=50)
    np.testing.assert_allclose(br.states[0], polished.A, rtol=0, atol=1e-12)


def test_a_newton_result_cannot_change_under_its_status():
    """Its arrays were writable: residuals[-1] = 1e9 made a converged result's residual 1e9, and
    A[3] = 42 changed its state (every other result's arrays are read-only)."""
    c = dl.preset("paper-hardening").replace(N=9, mu=np.where(np.arange(9) == 4, -5.0, 0.0))
    n = dl.newton_steady(c, "order2")
    for name in ("A", "residuals", "steps", "damping"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(n, name)[0] = 1.0


def test_numpy_scalars_are_numbers_for_every_option():
    """t_max = np.int64(100), rtol = np.float32(1e-6), a per-chain t_max array, and periods /
    discard / samples_per_period / late_samples as np.int64 were refused as bad input (max_steps
    and workers took numpy integers)."""
    c = dl.preset("paper-hardening").replace(N=9, mu=np.where(np.arange(9) == 4, -5.0, 0.0))
    a = dl.steady_state(c, t_max=np.int64(300), rtol=np.float32(1e-6), late_samples=np.int64(64))
    b = dl.steady_state(c, t_max=300.0, rtol=float(np.float32(1e-6)), late_samples=64)
    assert a.status == b.status and np.array_equal(a.A, b.A)
    two = dl.steady_states([c, c], t_max=np.array([300, 400]))
    assert [(r.status, r.t_end) for r in two] == [(r.status, r.t_end) for r in dl.steady_states([c, c], t_max=[300.0, 400.0])]
    s = dl.simulate(c, periods=np.int64(20), discard=np.int64(5), samples_per_period=np.int64(40))
    assert s.status == dl.simulate(c, periods=20, discard=5, samples_per_period=40).status


def test_a_criterion_that_is_not_one_is_a_parameter_error():
    c = dl.preset("paper-hardening").replace(N=9, mu=np.where(np.arange(9) == 4, -5.0, 0.0))
    with pytest.raises(dl.ParameterError, match="criterion: must be a SteadyCriterion or None, got 'strict'"):
        dl.steady_state(c, criterion="strict")


def test_a_spent_wall_budget_fails_on_both_backends():
    """max_wall_s = 1e-9 ended converged on the fast path (the budget was checked only after a
    slice of 2000 steps, which held the whole run) and failed on scipy's."""
    c = dl.preset("paper-hardening").replace(N=9, mu=np.where(np.arange(9) == 4, -5.0, 0.0))
    for backend in ("fast", "scipy"):
        r = dl.steady_state(c, max_wall_s=1e-9, backend=backend)
        assert r.status == "failed" and "max_wall_s" in r.message, (backend, r.status, r.message)


def test_newton_steady_throw_raises_what_the_result_reports():
    # as steady_state(..., throw=True): a solve that does not converge raises SolverError with its
    # status, one that converges returns its result
    from duffing_lattice.errors import ParameterError, SolverError
    c = dl.preset("paper-hardening", N=11)
    short = dl.newton_steady(c, "order2", max_iter=1)
    assert short.status == Status.NOT_CONVERGED
    with pytest.raises(SolverError, match="not converged in max_iter = 1") as info:
        dl.newton_steady(c, "order2", max_iter=1, throw=True)
    assert info.value.status == Status.NOT_CONVERGED
    ok = dl.newton_steady(c, "order2", throw=True)
    assert ok.status == Status.CONVERGED and np.array_equal(ok.A, dl.newton_steady(c, "order2").A)
    with pytest.raises(ParameterError, match="throw"):
        dl.newton_steady(c, "order2", throw="yes")
