"""The window observers (lattice and amplitude) against a brute-force evaluation of the DOP853 dense output."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from duffing_lattice.solvers import observers as ob
from duffing_lattice.solvers.dop853 import INTERPOLATOR_POWER
from duffing_lattice.solvers.stepper import dense_value


def test_bernstein_table_reproduces_the_dense_output():
    rng = np.random.default_rng(3)
    x = np.linspace(0.0, 1.0, 17)
    basis = np.array([[math.comb(INTERPOLATOR_POWER, k) * t ** k * (1 - t) ** (INTERPOLATOR_POWER - k)
                       for k in range(INTERPOLATOR_POWER + 1)] for t in x])
    for _ in range(20):
        F = rng.standard_normal((INTERPOLATOR_POWER, 1, 1)) * rng.uniform(0.01, 10.0)
        y = rng.standard_normal((1, 1))
        beta = y[0, 0] + ob.BERNSTEIN @ F[:, 0, 0]
        u = np.array([dense_value(F, y, 0, 0, t) for t in x])
        np.testing.assert_allclose(basis @ beta, u, rtol=0, atol=1e-14 * (1 + np.abs(F).sum()))
        # the bound the maximum pass relies on
        assert np.max(np.abs(u)) <= np.max(np.abs(beta)) * (1 + 1e-15)


@njit
def _feed(win, obs, t_old, t_new, FS, YS):
    ob._window_reset(obs, 0, 0)
    for s in range(t_old.size):
        ob._lattice_window(win, 0, 0, t_old[s], t_new[s], FS[s], YS[s])


@pytest.mark.parametrize("harmonics", [(1, 3), (1, 2, 3)])
def test_lattice_window_equals_every_sample_evaluated(harmonics):
    """max_j |u_n(t_j)| bitwise and S_h[n] = sum_j u_n(t_j) exp(-i h Theta t_j) to rounding, for
    steps holding 0, 1, a few, exactly CHUNK, CHUNK + 1 and several chunks of samples, with the
    amplitude growing and shrinking (so that the bound both skips sites and lets them through)
    and more samples than ANCHOR (the phasors re-anchored); an odd number of harmonics too (they
    are summed two a pass)."""
    rng = np.random.default_rng(7)
    N, W, Theta = 5, 1, 0.336
    n = 2 * N
    dt = 0.01
    counts = [3, 0, 1, ob.CHUNK, ob.CHUNK + 1, 2, 150, 7, 0, 40, 3 * ob.CHUNK + 5, 12, 1, 90] * 3
    t_start = 1.0
    t_old, t_new, FS, YS = [], [], [], []
    t = t_start - 0.3 * dt
    for s, k in enumerate(counts):
        h = (k + 0.5) * dt if k else 0.4 * dt
        if s % 5 == 4 and k:
            # a step that ends on a sample: t_j <= t_new puts it in this step
            jj = math.floor((t + h - t_start) / dt)
            if t_start + jj * dt > t:
                h = t_start + jj * dt - t
        t_old.append(t)
        t_new.append(t + h)
        amp = 1.0 + 0.8 * math.sin(0.7 * s)
        F = np.zeros((INTERPOLATOR_POWER, n, W))
        F[:, :N, 0] = amp * rng.standard_normal((INTERPOLATOR_POWER, N)) * (0.5 ** np.arange(INTERPOLATOR_POWER))[:, None]
        y = np.zeros((n, W))
        y[:N, 0] = amp * rng.standard_normal(N)
        FS.append(F)
        YS.append(y)
        t += h
    t_old, t_new, FS, YS = map(np.array, (t_old, t_new, FS, YS))
    tj = t_start + np.arange(100000) * dt
    M = int(np.searchsorted(tj, t_new[-1], side="right"))
    tj = tj[:M]
    assert M > 2 * ob.ANCHOR
    assert np.isin(t_new, tj).sum() >= 5

    harm = np.array(harmonics)
    max_abs = np.zeros((1, N))
    re = np.zeros((1, harm.size, N))
    im = np.zeros((1, harm.size, N))
    win = ob.window_state(True, np.array([t_start]), np.array([dt]), M, np.zeros(1, dtype=np.int64), max_abs,
                          np.array([Theta]), harm, re, im, np.zeros((1, 0)), N, W)
    obs = (win, (np.array([np.nan]), np.zeros(W, dtype=np.bool_), np.zeros((1, 0)), np.zeros(W)),
           (np.zeros(0), np.zeros(W, dtype=np.int64), np.zeros((1, 0, n))))
    _feed(win, obs, t_old, t_new, FS, YS)

    # brute force: every sample through dense_value, in its step
    step = np.searchsorted(t_new, tj, side="left")
    u = np.array([[dense_value(FS[s], YS[s], i, 0, (t - t_old[s]) / (t_new[s] - t_old[s])) for i in range(N)]
                  for t, s in zip(tj, step, strict=True)])
    assert int(win[3][0]) == M
    np.testing.assert_array_equal(max_abs[0], np.max(np.abs(u), axis=0))
    scale = np.max(np.abs(u))
    for k, hh in enumerate(harm):
        S = u.T @ np.exp(-1j * hh * Theta * tj)
        assert np.max(np.abs(re[0, k] + 1j * im[0, k] - S)) <= 1e-13 * M * scale


@njit
def _feed_amplitude(win, obs, b, q, t_old, t_new, FS, YS):
    ob._window_reset(obs, b, q)
    for s in range(t_old.size):
        ob._amplitude_window(win, b, q, t_old[s], t_new[s], FS[s], YS[s])


def test_amplitude_window_equals_every_sample_evaluated():
    """max_j |A_n(t_j)|^2 and sum_n |A_n(t_j)|^2 bitwise equal to dense_value at every sample (its
    Horner steps, the power summed in site order), on lane 2 of a group of 4 (the other lanes'
    coefficients must not leak in), for steps holding 0, 1 and many samples, past the window's end."""
    rng = np.random.default_rng(11)
    N, W, b, q = 7, 4, 2, 1
    n = 2 * N
    dt, t_start, M = 0.01, 1.0, 300
    t_old, t_new, FS, YS = [], [], [], []
    t = t_start - 0.25 * dt
    for s, k in enumerate([2, 0, 1, 40, 3, 0, 120, 9, 77, 60]):
        h = (k + 0.5) * dt if k else 0.3 * dt
        t_old.append(t)
        t_new.append(t + h)
        amp = 1.0 + 0.8 * math.sin(0.9 * s)
        FS.append(amp * rng.standard_normal((INTERPOLATOR_POWER, n, W)) * (0.5 ** np.arange(INTERPOLATOR_POWER))[:, None, None])
        YS.append(amp * rng.standard_normal((n, W)))
        t += h
    t_old, t_new, FS, YS = map(np.array, (t_old, t_new, FS, YS))
    assert t_start + (M - 1) * dt < t_new[-1]            # the window ends inside the last step
    max_abs = np.zeros((2, N))
    power = np.full((2, M), np.nan)
    win = ob.window_state(False, np.array([0.0, t_start]), np.array([1.0, dt]), M, np.zeros(2, dtype=np.int64),
                          max_abs, np.array([0.3, 0.3]), np.zeros(0, np.int64), np.zeros((2, 0, N)),
                          np.zeros((2, 0, N)), power, N, W)
    obs = (win, (np.array([np.nan, np.nan]), np.zeros(W, dtype=np.bool_), np.zeros((2, n)), np.zeros(W)),
           (np.zeros(0), np.zeros(W, dtype=np.int64), np.zeros((2, 0, n))))
    _feed_amplitude(win, obs, b, q, t_old, t_new, FS, YS)

    tj = t_start + np.arange(M) * dt
    step = np.searchsorted(t_new, tj, side="left")
    a2 = np.empty((M, N))
    for j, (tt, s) in enumerate(zip(tj, step, strict=True)):
        x = (tt - t_old[s]) / (t_new[s] - t_old[s])
        for i in range(N):
            ar = dense_value(FS[s], YS[s], i, b, x)
            ai = dense_value(FS[s], YS[s], N + i, b, x)
            a2[j, i] = ar * ar + ai * ai
    pw = np.zeros(M)
    for i in range(N):                       # the site order of the observer's sum
        pw = pw + a2[:, i]
    assert int(win[3][b]) == M
    np.testing.assert_array_equal(power[q], pw)
    np.testing.assert_array_equal(max_abs[q], a2.max(axis=0))      # the square: integrate_batch takes the root
    np.testing.assert_array_equal(np.sqrt(max_abs[q]), np.sqrt(a2).max(axis=0))
    assert np.all(max_abs[0] == 0.0) and np.all(np.isnan(power[0]))      # the other trajectory untouched


def test_event_probe_count_from_python_equals_the_jitted_one():
    ev = ob.steady_state(True, 1e-7, 1e-7, 1e-6, 4)
    assert ob.STEADY.n_probes(ev) == ob.STEADY.probes(ev) == 2


def test_due_names_the_components_each_observer_reads():
    """The lattice window alone reads u_n (first half of the state); the record, the samples and an
    amplitude window read all of it; nothing due reads nothing (no dense output)."""
    N, W = 3, 1

    def obs(lattice, M, t_rec, t_eval):
        win = ob.window_state(lattice, np.array([1.0]), np.array([0.1]), M, np.zeros(1, dtype=np.int64),
                              np.zeros((1, N)), np.array([0.336]), np.array([1, 3]) if lattice else np.zeros(0, np.int64),
                              np.zeros((1, 2 if lattice else 0, N)), np.zeros((1, 2 if lattice else 0, N)),
                              np.zeros((1, 0 if lattice else M)), N, W)
        o = (win, (np.array([t_rec]), np.zeros(W, dtype=np.bool_), np.zeros((1, 2 * N)), np.zeros(W)),
             (np.array(t_eval, dtype=float), np.zeros(W, dtype=np.int64), np.zeros((1, len(t_eval), 2 * N))))
        _reset(o)
        return o

    assert _due(obs(True, 10, np.nan, []), 0.9, 1.05) == N
    assert _due(obs(True, 10, np.nan, []), 0.5, 0.9) == 0
    assert _due(obs(True, 10, 0.95, []), 0.9, 1.05) == 2 * N
    assert _due(obs(True, 0, np.nan, [0.7]), 0.5, 0.9) == 2 * N
    assert _due(obs(False, 10, np.nan, []), 0.9, 1.05) == 2 * N


@njit
def _reset(o):
    ob._window_reset(o, 0, 0)


@njit
def _due(o, t_old, t_new):
    return ob._due(o, 0, t_old, t_new)


def test_loop_arrays_are_aligned():
    from duffing_lattice.solvers.stepper import ALIGN, aligned_zeros, workspace
    for shape in ((82, 32), (3, 7, 5), (1,), (2, 1)):
        a = aligned_zeros(shape)
        assert a.shape == shape and a.ctypes.data % ALIGN == 0 and not a.any() and a.flags.c_contiguous
    ws = workspace(82, 32, 5, 41, 2)
    assert all(w.ctypes.data % ALIGN == 0 for w in ws[:10] if w.size)


def test_steady_test_is_max_hypot_below_tol_d1_and_fails_on_nan():
    # The first-derivative test decides most sites from max(|fr|, |fi|) <= hypot <= sqrt(2) max
    # and calls hypot between the bounds: the answer is max_n hypot(fr, fi) < tol_d1 exactly.
    tol = 1e-7
    rng = np.random.default_rng(5)
    N = 6
    for _ in range(400):
        f = np.zeros((2 * N, 1))
        f[:, 0] = rng.uniform(-1.0, 1.0, 2 * N) * tol * rng.choice([0.5, 0.75, 0.9, 1.2])
        y = np.ones((2 * N, 1))
        ev = (True, tol, 1e-8, 1e-6, np.zeros(1))
        expected = bool(np.max(np.hypot(f[:N, 0], f[N:, 0])) < tol)
        assert ob._steady_test(ev, 0, y, f) is expected
    f = np.full((2 * N, 1), 0.1 * tol)
    f[0, 0] = np.nan                       # a NaN derivative fails, whatever the other sites hold
    assert ob._steady_test((True, tol, 1e-8, 1e-6, np.zeros(1)), 0, np.ones((2 * N, 1)), f) is False
