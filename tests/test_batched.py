"""The fast path against the numpy/scipy reference: kernels, DOP853 steps, observables, batching."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
from numba.core import types
import pytest
from scipy.integrate import DOP853, solve_ivp

from duffing_lattice import Chain, ParameterError, preset
from duffing_lattice.equations.amplitude import make_equation
from duffing_lattice.equations import kernels
from duffing_lattice.equations.kernels import rhs_batch
from duffing_lattice.solvers.batched import integrate_batch
from duffing_lattice.solvers.reference import STATUSES
from duffing_lattice.solvers.steady import SteadyCriterion, classify_late
from duffing_lattice.status import CONVERGED, DIVERGED, FAILED, NOT_CONVERGED, Status

RTOL, ATOL = 1e-6, 1e-8


def random_chains(rng, B, N, alpha, boundary, sign, nonlinear=True, Theta=0.336):
    chi_l = tuple(rng.uniform(0.3, 3.0, alpha))
    chi_nl = tuple(rng.uniform(0.1, 1.0, alpha)) if nonlinear else ()
    return [Chain(zeta_eps=rng.uniform(0.1, 0.5, N), mu=rng.uniform(-6.0, 1.0, N), K=rng.uniform(0.5, 2.0, N),
                  chi_l=chi_l, chi_nl=chi_nl, sign=sign, eps=0.01, Theta=Theta, boundary=boundary)
            for _ in range(B)]


# --- kernels -----------------------------------------------------------------------------------
MODELS = [("lattice", "paper"), ("order1", "paper"), ("order2", "paper"), ("order2", "derived")]


@pytest.mark.parametrize("model,terms", MODELS)
@pytest.mark.parametrize("boundary", ["fixed", "free", "periodic"])
@pytest.mark.parametrize("alpha", [1, 2, 3])
def test_kernel_equals_numpy_rhs(model, terms, boundary, alpha):
    rng = np.random.default_rng([alpha, len(boundary), len(model), len(terms)])
    for N, sign in ((alpha + 1, 1), (2 * alpha + 1, -1), (11, 1)):   # 2 alpha >= N included
        chains = random_chains(rng, 6, N, alpha, boundary, sign)
        Y = rng.normal(scale=1.5, size=(6, 2 * N))
        t = rng.uniform(0.0, 200.0, 6)
        got = rhs_batch(model, chains, t, Y, terms=terms)
        want = np.array([make_equation(c, model, terms).rhs(t[b], Y[b]) for b, c in enumerate(chains)])
        assert np.max(np.abs(got - want)) <= 1e-13 * np.max(np.abs(want))
        # each row is exact whatever the other rows: evaluate one lane alone, also by the one-lane kernel
        one = rhs_batch(model, chains[3:4], t[3:4], Y[3:4], terms=terms)
        assert np.array_equal(one[0], got[3])
        assert np.array_equal(_one_lane_rhs(model, chains[3], t[3], Y[3], terms), got[3])


def _one_lane_rhs(model, chain, t, y, terms):
    """The one-lane kernel (``kernels.ONE_LANE_KERNELS``) at one state, packed as rhs_batch packs."""
    from duffing_lattice.equations import kernels

    code = kernels.check_model(model, terms)
    P = np.ascontiguousarray(kernels.pack_parameters(model, [chain], terms).transpose(1, 2, 0))
    out = np.empty((y.size, 1))
    scratch = (np.empty((kernels.N_SCRATCH, chain.N, 1)), np.empty((kernels.N_WORK, 1)))
    kernels.ONE_LANE_KERNELS[code](np.array([float(t)]), np.ascontiguousarray(y[:, None]), P,
                                   kernels.shared_arguments(chain, code), scratch, out)
    return out[:, 0]


# --- the same steps as scipy's DOP853 ------------------------------------------------------------
def scipy_run(model, chain, y0, t_end, terms="paper", **kw):
    eq = make_equation(chain, model, terms)
    return solve_ivp(eq.rhs, (0.0, t_end), y0, method="DOP853", rtol=RTOL, atol=ATOL, **kw)


@pytest.mark.parametrize("case", ["paper", "nonlinear-free", "periodic-softening"])
def test_lattice_takes_scipys_steps(case):
    c = preset("paper-hardening")
    if case == "nonlinear-free":
        c = c.replace(chi_nl=(0.5, 0.2, 0.1), boundary="free")
    elif case == "periodic-softening":
        c = c.replace(sign=-1, Theta=0.312, boundary="periodic")
    T = 2 * np.pi / c.Theta
    t_end = 30 * T
    r = integrate_batch("lattice", [c], "rest", t_end, workers=1)
    s = scipy_run("lattice", c, np.zeros(2 * c.N), t_end)
    assert r.status[0] == NOT_CONVERGED and r.t[0] == t_end
    assert r.nfev[0] == s.nfev
    assert r.n_accepted[0] == len(s.t) - 1
    assert r.nfev[0] == 2 + 12 * (r.n_accepted[0] + r.n_rejected[0])
    assert np.max(np.abs(r.y[0] - s.y[:, -1])) <= 1e-10 * np.max(np.abs(s.y[:, -1]))


@pytest.mark.parametrize("model,terms", MODELS[1:])
def test_amplitude_takes_scipys_steps(model, terms):
    rng = np.random.default_rng(7)
    c = random_chains(rng, 1, 15, 3, "fixed", 1)[0]
    y0 = make_equation(c, model, terms).initial_state("rest") + rng.normal(scale=0.05, size=30)
    r = integrate_batch(model, [c], y0, 4000.0, workers=1, terms=terms)
    s = scipy_run(model, c, y0, 4000.0, terms)
    assert r.status[0] == NOT_CONVERGED
    assert r.nfev[0] == s.nfev
    assert r.n_accepted[0] == len(s.t) - 1
    assert np.max(np.abs(r.y[0] - s.y[:, -1])) <= 1e-10 * np.max(np.abs(s.y[:, -1]))


def test_window_record_and_samples_match_scipy_dense_output():
    c = preset("paper-hardening").replace(N=21, mu=np.where(np.arange(21) == 10, -5.0, 0.0))
    T = 2 * np.pi / c.Theta
    t_end = 12 * T
    M = 4 * 40
    dt = T / 40
    t_start = t_end - (M - 1) * dt - 0.3 * dt
    t_rec = t_end - T
    t_eval = np.linspace(0.0, t_end, 7)
    r = integrate_batch("lattice", [c], "rest", t_end, window=(t_start, dt, M), harmonics=(1, 3),
                        t_record=t_rec, t_eval=t_eval, workers=1)
    tj = t_start + np.arange(M) * dt
    times = np.union1d(np.union1d(tj, [t_rec]), t_eval)
    s = scipy_run("lattice", c, np.zeros(2 * c.N), t_end, t_eval=times)
    # same evaluations: 12 per step + 3 in each step holding a requested time, but 2 in a step
    # holding window samples alone (it reads u only: see the next test)
    edges = scipy_run("lattice", c, np.zeros(2 * c.N), t_end).t       # the steps, t_eval aside
    full = np.union1d([t_rec], t_eval)

    def holds(ts):
        return np.isin(np.arange(edges.size - 1), np.searchsorted(edges, ts, side="left") - 1)

    window_only = holds(tj) & ~holds(full)
    assert 0 < window_only.sum() < holds(tj).sum()
    assert r.nfev[0] == s.nfev - window_only.sum()
    assert r.n_window[0] == M
    u = s.y[: c.N, np.searchsorted(times, tj)]
    scale = np.max(np.abs(u))
    assert np.max(np.abs(r.max_abs[0] - np.max(np.abs(u), axis=1))) <= 1e-10 * scale
    for h in (1, 3):
        S = u @ np.exp(-1j * h * c.Theta * tj)
        assert np.max(np.abs(r.harmonic_sums[h][0] - S)) <= 1e-10 * M * scale
        assert np.allclose(r.harmonic(h)[0], 2 * S / M, rtol=0, atol=1e-10 * scale)
    yrec = s.y[:, np.searchsorted(times, t_rec)]
    assert np.max(np.abs(r.y_record[0] - yrec)) <= 1e-10 * np.max(np.abs(yrec))
    res = np.max(np.abs(s.y[:, -1] - yrec)) / np.max(np.abs(s.y[:, -1]))
    assert r.periodicity_residual[0] == pytest.approx(res, rel=1e-6)
    ys = s.y[:, np.searchsorted(times, t_eval)].T
    assert np.max(np.abs(r.samples[0] - ys)) <= 1e-10 * np.max(np.abs(ys))
    # the harmonic at Theta is the forced response 2 Lambda (Eq. "solu_u0"), to O(eps)
    for n in (0, 5, 20):
        assert abs(abs(r.harmonic(1)[0][n]) - 2 * abs(c.Lambda[n])) < 0.1 * 2 * abs(c.Lambda[n])


def test_window_of_u_alone_spares_the_last_dense_stage_exactly(monkeypatch):
    """A lattice window reads u only: the last dense-output stage's du/dt is u' of its stage state
    (no evaluation). Same numbers, bitwise, as with the evaluation (positions() = 0), two
    evaluations per window step instead of three; the amplitude models have no such structure."""
    from duffing_lattice.solvers import batched

    c = preset("paper-hardening").replace(N=21, mu=np.where(np.arange(21) == 10, -5.0, 0.0))
    T = 2 * np.pi / c.Theta
    t_end = 12 * T
    M, dt = 4 * 40, T / 40
    kw = dict(window=(t_end - (M - 1) * dt - 0.3 * dt, dt, M), harmonics=(1, 3), workers=1)
    r = integrate_batch("lattice", [c], "rest", t_end, **kw)
    monkeypatch.setattr(batched, "positions", lambda code, N: 0)
    s = integrate_batch("lattice", [c], "rest", t_end, **kw)
    assert np.array_equal(r.max_abs, s.max_abs) and np.array_equal(r.y, s.y)
    assert all(np.array_equal(r.harmonic_sums[h], s.harmonic_sums[h]) for h in (1, 3))
    assert np.array_equal(r.n_accepted, s.n_accepted) and np.array_equal(r.n_rejected, s.n_rejected)
    plain = 2 + 12 * (r.n_accepted[0] + r.n_rejected[0])
    dense_steps = s.nfev[0] - r.nfev[0]
    assert dense_steps > 0 and r.nfev[0] == plain + 2 * dense_steps and s.nfev[0] == plain + 3 * dense_steps
    assert batched.positions(kernels.MODEL_ORDER2_DERIVED, 21) == 0


# --- steady state (Eq. "critério de regime permanente") ----------------------------------------
def reference_steady_run(model, chain, y0, t_end, terms):
    """scipy's DOP853 stepped by hand, stopped by the reference path's SteadyCriterion."""
    eq = make_equation(chain, model, terms)
    crit = SteadyCriterion()
    solver = DOP853(eq.rhs, 0.0, y0, t_end, rtol=RTOL, atol=ATOL)
    extra = 0
    while solver.status == "running":
        solver.step()
        met, used = crit.met(eq.rhs, solver.t, solver.y, solver.f)
        extra += used
        if met:
            return solver.t, solver.y, solver.nfev + extra, "converged"
    return solver.t, solver.y, solver.nfev + extra, solver.status


@pytest.mark.parametrize("model,terms", MODELS[1:])
def test_steady_state_stop_matches_reference(model, terms):
    c = preset("paper-hardening").replace(N=21, mu=np.where(np.arange(21) == 10, -5.0, 0.0))
    y0 = make_equation(c, model, terms).initial_state("rest")
    r = integrate_batch(model, [c], "rest", 1e6, steady=True, workers=1, terms=terms)
    t, y, nfev, st = reference_steady_run(model, c, y0, 1e6, terms)
    assert st == "converged" and r.status_names[0] == "converged"
    assert r.t[0] == pytest.approx(t, rel=1e-8)
    assert r.nfev[0] == nfev
    assert np.max(np.abs(r.y[0] - y)) <= 1e-9 * np.max(np.abs(y))
    f = make_equation(c, model, terms).rhs(0.0, r.y[0])
    assert np.max(np.hypot(f[:21], f[21:])) < 1e-7
    # localized at the impurity (negative disorder at the centre)
    A = np.hypot(r.y[0][:21], r.y[0][21:])
    assert np.argmax(A) == 10


def test_amplitude_window_and_late_label_match_scipy():
    # softening preset driven 1.5 times harder: order 1 settles on a limit cycle (no steady state)
    base = preset("paper-softening")
    c = base.replace(K=1.5 * base.K)
    t_max = 500 * 2 * np.pi / c.Theta
    t_late = 0.7 * t_max
    M = 2000
    dt = (t_max - t_late) / M
    r = integrate_batch("order1", [c], "rest", t_max, steady=True, window=(t_late, dt, M), workers=1)
    tj = t_late + np.arange(M) * dt
    s = scipy_run("order1", c, make_equation(c, "order1").initial_state("rest"), t_max, t_eval=tj)
    assert r.status_names[0] == "not_converged" and r.nfev[0] == s.nfev
    A = s.y[:41] + 1j * s.y[41:]
    power = np.sum(np.abs(A) ** 2, axis=0)
    # 1e-7: this limit cycle amplifies rounding. scipy against itself from y0 (1 +- 1e-15) moves
    # the power by 1.2-1.9e-8 and max|A| by 4-7e-9 relative (numpy 2.4.6, scipy 1.17.1), and the
    # compiled run sits at 1.6e-8 / 5.7e-9; a wrong interpolant or step would be off by far more
    # (a different step changes nfev, checked above)
    assert np.max(np.abs(r.window_power[0] - power)) <= 1e-7 * np.max(power)
    assert np.max(np.abs(r.max_abs[0] - np.max(np.abs(A), axis=1))) <= 1e-7 * np.max(np.abs(A))
    assert r.labels()[0] == classify_late(power) == "periodic"


# --- batching: bitwise independent of batch size, order, lanes and workers ----------------------
@pytest.mark.parametrize("model", ["lattice", "order2"])
def test_results_independent_of_batching(model):
    rng = np.random.default_rng(3)
    N = 13
    chains = random_chains(rng, 11, N, 2, "fixed", 1, nonlinear=False)
    if model == "lattice":
        y0 = rng.normal(scale=0.3, size=(11, 2 * N))
        T = 2 * np.pi / chains[0].Theta
        kw = dict(t_end=15 * T, window=(10 * T, T / 16, 80), t_record=14 * T)
    else:
        y0 = np.array([make_equation(c, model).initial_state("rest") for c in chains])
        y0 += rng.normal(scale=0.2, size=y0.shape)
        kw = dict(t_end=2e5, steady=True, window=(0.0, 50.0, 400))
    base = integrate_batch(model, chains, y0, workers=1, lanes=8, **kw)
    perm = rng.permutation(11)
    runs = [
        (np.arange(11), integrate_batch(model, chains, y0, workers=2, lanes=3, **kw)),
        (perm, integrate_batch(model, [chains[i] for i in perm], y0[perm], workers=2, lanes=8, **kw)),
        (np.array([4]), integrate_batch(model, [chains[4]], y0[4:5], workers=1, lanes=1, **kw)),
        (np.arange(2, 9), integrate_batch(model, chains[2:9], y0[2:9], workers=1, lanes=16, **kw)),
    ]
    fields = ["status", "t", "nfev", "n_accepted", "n_rejected", "y", "max_abs", "y_record", "n_window",
              "window_power"]
    for idx, r in runs:
        for name in fields:
            a, b = getattr(base, name), getattr(r, name)
            if a is None:
                assert b is None
                continue
            assert np.array_equal(a[idx], b, equal_nan=True), name
        if model == "lattice":
            for h in (1, 3):
                assert np.array_equal(base.harmonic_sums[h][idx], r.harmonic_sums[h])
    if model == "order2":
        assert np.all(base.status == CONVERGED) and np.all(base.labels() == "converged")
        early = base.n_window < 400
        assert early.sum() >= 5 and np.all(np.isnan(base.window_power[early, -1]))
        assert np.all(np.isfinite(base.window_power[np.arange(11), base.n_window - 1]))
        assert len(set(base.nfev.tolist())) > 1          # lanes really finished at different times


@pytest.mark.parametrize("model", ["lattice", "order2"])
def test_packed_evaluations_equal_single_runs(model):
    """Windows staggered so that one lane of the eight is in its window at a time: the group
    evaluates the dense output's extra stages on packed lanes (stepper.packed_rhs), as it does
    every stage once the queue is empty and few lanes are busy, and every trajectory ends bitwise
    as when it runs alone."""
    rng = np.random.default_rng(5)
    N, B = 9, 11
    chains = random_chains(rng, B, N, 1, "fixed", 1, nonlinear=False)
    T = 2 * np.pi / chains[0].Theta
    if model == "lattice":
        y0 = rng.normal(scale=0.3, size=(B, 2 * N))
        t_end = T * (3.0 + 2.0 * np.arange(B))
        kw = dict(window=(t_end - 1.5 * T, np.full(B, T / 16), 24))
    else:
        y0 = np.array([make_equation(c, model).initial_state("rest") for c in chains])
        y0 += rng.normal(scale=0.2, size=y0.shape)
        t_end = 400.0 + 300.0 * np.arange(B)
        kw = dict(window=(t_end - 200.0, np.full(B, 1.0), 200), steady=True, steady_tol=(1e-5, 1e-5))
    batch = integrate_batch(model, chains, y0, t_end, workers=1, lanes=8, **kw)
    for q in range(B):
        one_kw = {**kw, "window": (kw["window"][0][q:q + 1], kw["window"][1][q:q + 1], kw["window"][2])}
        one = integrate_batch(model, [chains[q]], y0[q:q + 1], t_end[q:q + 1], workers=1, lanes=1, **one_kw)
        for name in ("status", "t", "nfev", "n_accepted", "y", "max_abs", "n_window", "window_power"):
            a = getattr(batch, name)
            if a is not None:
                assert np.array_equal(a[q:q + 1], getattr(one, name), equal_nan=True), (q, name)
        if model == "lattice":
            for h in (1, 3):
                assert np.array_equal(batch.harmonic_sums[h][q:q + 1], one.harmonic_sums[h]), (q, h)
    if model == "order2":
        assert np.any(batch.status == CONVERGED) and np.any(batch.n_window > 0)


# --- termination ---------------------------------------------------------------------------------
def test_diverged_failed_and_max_steps():
    c = preset("paper-hardening").replace(N=9, mu=np.where(np.arange(9) == 4, -5.0, 0.0))
    T = 2 * np.pi / c.Theta
    r = integrate_batch("lattice", [c, c], "rest", 50 * T, bound=0.5, workers=1)
    assert list(r.status_names) == ["diverged", "diverged"]
    assert 0 < r.t[0] < 50 * T and np.max(np.abs(r.y[0])) > 0.5
    r = integrate_batch("lattice", [c], "rest", 50 * T, max_steps=5, workers=1)
    assert r.status[0] == FAILED and r.n_accepted[0] == 5
    # softening escape (u -> infinity in finite time): scipy stops with "Required step size is
    # less than spacing between numbers" at the same time and evaluation count
    soft = c.replace(sign=-1, Theta=0.312, K=3.0)
    r = integrate_batch("lattice", [soft], "rest", 500.0, bound=np.inf, workers=1)
    s = scipy_run("lattice", soft, np.zeros(18), 500.0)
    assert s.status == -1 and "step size" in s.message
    assert r.status_names[0] == "failed"
    assert r.nfev[0] == s.nfev and r.t[0] == pytest.approx(s.t[-1], rel=1e-10)
    r = integrate_batch("lattice", [soft], "rest", 500.0, bound=10.0, workers=1)
    assert r.status[0] == DIVERGED and r.t[0] < s.t[-1] and np.max(np.abs(r.y[0])) > 10.0
    # the integrator's statuses are the one vocabulary's, named as on the reference path
    codes = (CONVERGED, NOT_CONVERGED, DIVERGED, FAILED)
    assert codes == (0, 1, 4, 5) and r.status.dtype == np.int8
    assert {Status(c).label for c in codes} <= set(STATUSES)


# --- validation ----------------------------------------------------------------------------------
def test_bad_input_is_reported():
    c = preset("paper-hardening").replace(N=9, mu=np.where(np.arange(9) == 4, -5.0, 0.0))
    with pytest.raises(ParameterError, match="sign: must be the same"):     # Theta and eps may differ now
        integrate_batch("lattice", [c, c.replace(sign=-1)], "rest", 10.0)
    with pytest.raises(ParameterError, match="boundary: must be the same"):
        integrate_batch("order2", [c, c.replace(boundary="free")], "rest", 10.0)
    with pytest.raises(ParameterError, match="did you mean 'order2'"):
        integrate_batch("ordr2", [c], "rest", 10.0)
    with pytest.raises(ParameterError, match="steady"):
        integrate_batch("lattice", [c], "rest", 10.0, steady=True)
    with pytest.raises(ParameterError, match="window"):
        integrate_batch("lattice", [c], "rest", 10.0, window=(5.0, 1.0, 20))
    with pytest.raises(ParameterError, match=r"y0: must have shape \(B, 2N\)"):
        integrate_batch("lattice", [c, c], np.zeros((3, 18)), 10.0)
    with pytest.raises(ParameterError, match="complex y0"):
        integrate_batch("lattice", [c], np.zeros(9, dtype=complex), 10.0)
    A0 = np.linspace(0.1, 0.5, 9) * (1 + 1j)
    r1 = integrate_batch("order2", [c, c], A0, 10.0)
    r2 = integrate_batch("order2", [c, c], np.concatenate([A0.real, A0.imag]), 10.0)
    assert np.array_equal(r1.y, r2.y)
    with pytest.raises(ParameterError, match="t_end"):
        integrate_batch("lattice", [c], "rest", -1.0)
    with pytest.raises(ParameterError, match="rtol") as e:
        integrate_batch("lattice", [c], "rest", 10.0, rtol=0.0, atol=-1.0)
    assert {p[0] for p in e.value.problems} == {"rtol", "atol"}
    with pytest.raises(ParameterError, match="t_record"):
        integrate_batch("lattice", [c], "rest", 10.0, t_record=20.0)


# --- compiled code: nothing at import, no stale cache after a kernel edit ------------------------
SRC = str(Path(__file__).resolve().parents[1] / "src")


def _python(code, cwd, extra_path=()):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([*map(str, extra_path), SRC]))
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=cwd, env=env, capture_output=True,
                         text=True, check=True)
    return out.stdout.split()


def test_import_compiles_nothing(tmp_path):
    out = _python("""
        import duffing_lattice.solvers.batched as b
        from duffing_lattice.solvers import stepper
        print(stepper.make_integrator.cache_info().currsize, stepper.compile_rhs.cache_info().currsize)
        """, tmp_path)
    assert out == ["0", "0"]


def test_edited_callee_never_runs_from_a_stale_cache(tmp_path):
    """A plug-in bound into a template (as an observer into the lane loop) that calls a kernel in a
    third file: editing the kernel recompiles; an unchanged tree loads the cache."""
    (tmp_path / "toykern.py").write_text(textwrap.dedent("""
        from numba import njit

        @njit(cache=True)
        def inner(x):
            return x + 1.0
        """))
    (tmp_path / "toyplug.py").write_text(textwrap.dedent("""
        from numba import njit
        from toykern import inner
        SCALE = 2.0

        @njit(cache=True, inline="always")
        def plug(x):
            return inner(x) * SCALE
        """))
    (tmp_path / "toyloop.py").write_text(textwrap.dedent("""
        plug = None

        def loop(x):
            return plug(x) + 0.5
        """))
    run = """
        import toyloop, toyplug
        from duffing_lattice.solvers.stepper import bind_plugins
        f = bind_plugins(toyloop.loop, {"plug": toyplug.plug})
        print(f(1.0), sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values()))
        """
    assert _python(run, tmp_path, [tmp_path]) == ["4.5", "0", "1"]        # compiled, cached
    assert _python(run, tmp_path, [tmp_path]) == ["4.5", "1", "0"]        # loaded from the cache
    kern = tmp_path / "toykern.py"
    kern.write_text(kern.read_text().replace("x + 1.0", "x + 2.0"))      # same size, new content
    assert _python(run, tmp_path, [tmp_path]) == ["6.5", "0", "1"]        # recompiled, not stale
    assert _python(run, tmp_path, [tmp_path]) == ["6.5", "1", "0"]


def test_package_njit_leaves_out_the_c_wrapper_but_keeps_python_and_first_class_calls():
    """duffing_lattice.jit.njit: this numba accepts ``no_cfunc_wrapper``; a function compiled
    without the wrapper is still called from Python and from compiled code, and one compiled
    ``first_class`` is passed to compiled code as a function value."""
    from numba import types as nbtypes

    from duffing_lattice import jit

    @jit.njit(cache=False)          # (nothing written to the tests' folder)
    def inner(x):
        return 2.0 * x

    @jit.njit(cache=False)
    def outer(f, x):
        return f(x) + inner(x)

    plugin = jit.njit(nbtypes.float64(nbtypes.float64), first_class=True, cache=False)(lambda x: x + 1.0)
    assert inner.targetoptions["no_cfunc_wrapper"] is True and plugin.targetoptions["no_cfunc_wrapper"] is False
    assert inner.targetoptions["nogil"] is True and inner.targetoptions["fastmath"] is False
    assert inner(1.5) == 3.0 and outer(plugin, 1.5) == 5.5
    assert jit.OPTIONS["cache"] is True


def test_compiling_pauses_full_collections_and_restores_the_callers_thresholds():
    """jit.compiling: inside, the oldest generation never collects on its own (young collections
    still do); nested and concurrent uses share one pause; the caller's thresholds come back at
    the last exit, also when the body raises; bind_plugins compiles under it when the cache has
    no entry."""
    import gc
    import threading

    from duffing_lattice import jit

    saved = gc.get_threshold()
    try:
        gc.set_threshold(500, 7, 9)
        with jit.compiling():
            assert gc.get_threshold() == (500, 7, jit.NO_FULL_COLLECTIONS)
            with jit.compiling():
                assert gc.get_threshold()[2] == jit.NO_FULL_COLLECTIONS
            assert gc.get_threshold()[2] == jit.NO_FULL_COLLECTIONS     # the outer use still holds it
        assert gc.get_threshold() == (500, 7, 9)
        with pytest.raises(ZeroDivisionError), jit.compiling():
            1 / 0
        assert gc.get_threshold() == (500, 7, 9)
        # two threads whose pauses overlap: the first in saves, the last out restores
        inside, leave = threading.Event(), threading.Event()

        def worker():
            with jit.compiling():
                inside.set()
                leave.wait(10)

        t = threading.Thread(target=worker)
        t.start()
        inside.wait(10)
        with jit.compiling():
            leave.set()
            t.join(10)
            assert gc.get_threshold()[2] == jit.NO_FULL_COLLECTIONS
        assert gc.get_threshold() == (500, 7, 9)
    finally:
        gc.set_threshold(*saved)


def test_bind_plugins_compiles_under_the_collector_pause(monkeypatch):
    """A compilation the cache cannot spare runs inside jit.compiling; a cache hit does not."""
    import gc

    from duffing_lattice import jit
    from duffing_lattice.solvers import stepper

    seen = []

    def template(x):
        seen.append(gc.get_threshold()[2])
        return x

    class Dispatcher:
        def compile(self, signature):
            template(signature)

        def disable_compile(self):
            pass

    monkeypatch.setattr(stepper, "njit", lambda **kw: lambda f: Dispatcher())
    for hit in (False, True):
        monkeypatch.setattr(stepper, "cache_exists", lambda d, hit=hit: hit)
        stepper.bind_plugins(template, {}, "sig")
    assert seen[0] == jit.NO_FULL_COLLECTIONS and seen[1] != jit.NO_FULL_COLLECTIONS


def test_package_njit_without_refcount_counts_no_references_and_refuses_to_allocate():
    """duffing_lattice.jit.njit(refcount=False) (numba's ``_nrt=False``): the stepper's stage
    combination compiled by default counts references to its array arguments (NRT_incref /
    NRT_decref in its code), compiled without does not, and gives the same numbers from Python and
    from compiled code; a function that allocates, or returns an array it was not given, does not
    compile without (so no reference can leak)."""
    from numba.core.errors import TypingError

    from duffing_lattice import jit
    from duffing_lattice.solvers import stepper

    def own(dispatcher):                # the function's own code, not its Python wrapper
        ir = dispatcher.inspect_llvm(dispatcher.signatures[0])
        return "".join(part for part in ir.split("\ndefine ") if "cpython" not in part.split("(")[0])

    counted = jit.njit(cache=False)(stepper.combine.py_func)
    bare = jit.njit(cache=False, refcount=False)(stepper.combine.py_func)

    @jit.njit(cache=False, refcount=False)
    def caller(coef, s, y, K, h, out, lo, yf, Kf, of):
        bare(coef, s, y, K, h, out, lo, yf, Kf, of)

    rng = np.random.default_rng(1)
    n, W, S = 6, 4, 5
    coef, y, K, h = rng.standard_normal(S), rng.standard_normal((n, W)), rng.standard_normal((S, n, W)), rng.random(W)
    outs = []
    for fn in (counted, bare, caller):
        out = np.zeros((n, W))
        fn(coef, 3, y, K, h, out, 1, y.reshape(-1), K.reshape(S, -1), out.reshape(-1))
        outs.append(out)
    expected = y + np.einsum("j,jib->ib", coef[:3], K[:3]) * h
    np.testing.assert_allclose(outs[0][1:], expected[1:], rtol=1e-14)
    np.testing.assert_array_equal(outs[1], outs[0])
    np.testing.assert_array_equal(outs[2], outs[0])
    assert "NRT_incref" in own(counted) and "NRT_decref" in own(counted)
    assert "NRT_incref" not in own(bare) and "NRT_decref" not in own(bare)
    # called from Python, it keeps no reference to its arguments (no leak through the wrapper)
    import sys
    out = np.zeros((n, W))
    args = (coef, 3, y, K, h, out, 1, y.reshape(-1), K.reshape(S, -1), out.reshape(-1))
    before = [sys.getrefcount(a) for a in (y, K, out)]
    for _ in range(50):
        bare(*args)
    assert [sys.getrefcount(a) for a in (y, K, out)] == before

    @jit.njit(cache=False, refcount=False)
    def allocates(n):
        return np.zeros(n)

    @jit.njit(cache=False, refcount=False)
    def returns_a_view(x):
        return x[1:]
    for fn, arg in ((allocates, 3), (returns_a_view, np.arange(3.0))):
        with pytest.raises(TypingError):
            fn(arg)


def test_the_lane_loop_and_kernels_are_compiled_without_refcounting():
    """Every compiled function of the stepper, the observers and the kernels goes without NRT
    (jit.njit(refcount=False)); the loop and the right-hand sides are compiled through
    bind_plugins, which asks for the same."""
    import inspect as _inspect

    from duffing_lattice.equations import compiled, kernels, lanes, lattice_terms
    from duffing_lattice.solvers import observers, stepper
    from numba.extending import is_jitted

    seen = 0
    for mod in (stepper, observers, compiled, lattice_terms, lanes, kernels):
        for name, fn in vars(mod).items():
            if is_jitted(fn) and _inspect.getmodule(fn.py_func) is mod and fn is not stepper.pack_parameters:
                assert fn.targetoptions.get("_nrt") is False, f"{mod.__name__}.{name} counts references"
                seen += 1
    assert seen > 40
    # returns a view (counted from Python); only ever inlined into the loop, which goes without
    assert stepper.pack_parameters.targetoptions.get("inline") == "always"
    loop = stepper.bind_plugins(_identity_template, {})
    assert loop.targetoptions.get("_nrt") is False


def _identity_template(x):
    return x


def test_one_loop_serves_every_model_and_names_carry_the_digests():
    """One compiled lane loop for every model (the right-hand side is its first-class argument);
    the loop's and each kernel's cache names carry the digest of what is compiled into them."""
    from duffing_lattice.equations import kernels, lattice_terms
    from duffing_lattice.solvers import batched, dop853, observers, stepper

    c = preset("paper-hardening").replace(N=5, mu=0.0)
    for model, terms in (("lattice", "derived"), ("order1", "derived"), ("order2", "paper"), ("order2", "derived")):
        integrate_batch(model, [c], "rest", 1.0, workers=1, terms=terms)
    integrator = stepper.make_integrator(observers.WINDOW, observers.STEADY)
    assert len(integrator._loops) == 1
    (loop,) = integrator._loops.values()
    assert loop.py_func.__qualname__.startswith("_run_lanes_") and len(loop.signatures) == 1
    rhs_type = loop.signatures[0][0]
    # the four one-chain runs compiled the one-lane kernels (the lattice's is its lane kernel)
    assert set(batched.RHS_ONE_LANE.values()) <= {key[0] for key in stepper._RHS_BY_TYPES}
    assert {p.__name__ for p in batched.RHS_ONE_LANE.values()} == {
        "lattice_rhs", "order1_rhs_one_lane", "order2_printed_rhs_one_lane", "order2_derived_rhs_one_lane"}
    all_names = set()
    for plugins in (batched.RHS_ONE_LANE, batched.RHS_PLUGINS):
        kernels_compiled = [stepper.compile_rhs(p, types.void(*rhs_type.signature.args)) for p in plugins.values()]
        names = [f.py_func.__qualname__ for f in kernels_compiled]
        assert [n.rsplit("_", 1)[0] for n in names] == [p.__name__ for p in plugins.values()]
        all_names |= set(names)
    assert len(all_names) == 7          # a compiled copy each, the lattice's shared by both tables
    # what the digests cover: the loop's files and the tableau's values, but no kernel; a kernel's
    # digest covers the files of what it calls
    roots = [stepper._run_lanes, *observers.WINDOW, *observers.STEADY]
    files, constants = stepper.compiled_sources(roots)
    assert {stepper.__file__, observers.__file__} <= files and kernels.__file__ not in files
    assert dop853.__file__ not in files and any(c.startswith("duffing_lattice.solvers.stepper.E5=") for c in constants)
    kernel_files, _ = stepper.compiled_sources([batched.RHS_PLUGINS[kernels.MODEL_LATTICE]])
    assert {lattice_terms.__file__} <= kernel_files and stepper.__file__ not in kernel_files
    assert stepper.source_digest(roots) != stepper.source_digest(roots[:1])


def test_result_is_read_only_and_pickles():
    import pickle
    c = preset("paper-hardening").replace(N=5, mu=0.0)
    T = 2 * np.pi / c.Theta
    r = integrate_batch("lattice", [c, c], "rest", 3 * T, window=(T, T / 8, 8), workers=1)
    with pytest.raises(TypeError):
        r.options["rtol"] = 1.0
    with pytest.raises(TypeError):
        r.harmonic_sums[1] = None
    with pytest.raises(ValueError):
        r.y[0, 0] = 1.0
    assert r.status.dtype == np.int8 and list(r.status_names) == ["not_converged"] * 2
    back = pickle.loads(pickle.dumps(r))
    assert dict(back.options) == dict(r.options) and np.array_equal(back.harmonic(1), r.harmonic(1))
    assert not back.y.flags.writeable and isinstance(back.options, type(r.options))


def test_window_power_is_nan_past_the_samples_taken_and_samples_are_views():
    """The late-window buffer is written up to n_window only (np.empty: an early stop touches none
    of its row); window_power fills the rest with NaN, window_samples reads the taken part."""
    rng = np.random.default_rng(5)
    chains = random_chains(rng, 6, 9, 2, "fixed", 1, nonlinear=False)
    y0 = np.array([make_equation(c, "order2").initial_state("rest") for c in chains])
    r = integrate_batch("order2", chains, y0, 2e5, steady=True, window=(0.0, 50.0, 400), workers=1)
    assert np.any(r.n_window < 400)
    for b in range(6):
        k = int(r.n_window[b])
        np.testing.assert_array_equal(r.window_samples(b), r.window_power[b, :k])
        assert np.all(np.isfinite(r.window_samples(b))) and np.all(np.isnan(r.window_power[b, k:]))
    assert not r.window_power.flags.writeable and r.window_power is r.window_power
