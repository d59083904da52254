"""The DOP853 tableau of solvers/dop853.py: scipy's numbers, and a method of order 8(5,3).

The order conditions are checked on every rooted tree up to order 8 (Butcher: the elementary
weight b . g(t) equals 1 / gamma(t)), the error estimators on the trees they must annihilate, and
the dense output on polynomial solutions it must reproduce.
"""

from __future__ import annotations

import itertools
from functools import lru_cache
from math import factorial

import numpy as np
import pytest
from scipy.integrate._ivp import dop853_coefficients as scipy_dop  # the oracle: tests only

from duffing_lattice.solvers import dop853
from duffing_lattice.solvers.dop853 import DOP853

NS, NSE = DOP853.N_STAGES, DOP853.N_STAGES_EXTENDED


def test_tableau_is_scipys_bitwise():
    for name in ("A", "B", "C", "E3", "E5", "D"):
        ours, theirs = getattr(DOP853, name), np.ascontiguousarray(getattr(scipy_dop, name))
        assert ours.dtype == theirs.dtype and ours.shape == theirs.shape, name
        assert ours.tobytes() == theirs.tobytes(), name
        assert getattr(dop853, name) is ours
        assert not ours.flags.writeable
    assert (DOP853.N_STAGES, DOP853.N_STAGES_EXTENDED, DOP853.INTERPOLATOR_POWER) == (
        scipy_dop.N_STAGES, scipy_dop.N_STAGES_EXTENDED, scipy_dop.INTERPOLATOR_POWER)


def test_step_constants_are_scipys():
    from scipy.integrate._ivp import rk
    assert (DOP853.SAFETY, DOP853.MIN_FACTOR, DOP853.MAX_FACTOR) == (rk.SAFETY, rk.MIN_FACTOR, rk.MAX_FACTOR)
    assert DOP853.ERROR_ESTIMATOR_ORDER == rk.DOP853.error_estimator_order
    assert DOP853.ERROR_EXPONENT == -1 / (rk.DOP853.error_estimator_order + 1)


def test_row_sums_of_A_are_C():
    A, C = DOP853.A, DOP853.C
    assert np.allclose(A.sum(axis=1), C, rtol=0, atol=1e-14)
    assert np.all(np.triu(A) == 0)                          # explicit
    assert C[0] == 0 and C[NS - 1] == 1 and C[NS] == 1
    # the FSAL stage: its row is B, so the 13th stage is f(t + h, y_new)
    assert np.array_equal(A[NS, :NS], DOP853.B) and np.all(A[NS, NS:] == 0)


# --- rooted trees, as sorted tuples of subtrees (the leaf is ()) --------------------------------------
@lru_cache(maxsize=None)
def trees(order: int) -> tuple:
    """All rooted trees with ``order`` nodes (1, 1, 2, 4, 9, 20, 48, 115 of them)."""
    if order == 1:
        return ((),)
    out = set()
    for parts in _partitions(order - 1):
        for combo in itertools.product(*(trees(p) for p in parts)):
            out.add(tuple(sorted(combo)))
    return tuple(sorted(out))


def _partitions(n: int, largest: int | None = None):
    largest = n if largest is None else largest
    if n == 0:
        yield ()
        return
    for k in range(min(n, largest), 0, -1):
        for rest in _partitions(n - k, k):
            yield (k, *rest)


def size(t: tuple) -> int:
    return 1 + sum(size(s) for s in t)


def gamma(t: tuple) -> int:
    out = size(t)
    for s in t:
        out *= gamma(s)
    return out


def stage_weights(t: tuple, A: np.ndarray) -> np.ndarray:
    """g(t)_i: the product over the root's subtrees s of (A g(s))_i."""
    g = np.ones(A.shape[0])
    for s in t:
        g = g * (A @ stage_weights(s, A))
    return g


def test_tree_counts():
    assert [len(trees(k)) for k in range(1, 9)] == [1, 1, 2, 4, 9, 20, 48, 115]


@pytest.mark.parametrize("order", range(1, 9))
def test_order_conditions_of_B(order):
    A, B = DOP853.A[:NS, :NS], DOP853.B
    for t in trees(order):
        phi = B @ stage_weights(t, A)
        assert phi == pytest.approx(1.0 / gamma(t), rel=1e-10, abs=1e-15), t


def test_bushy_and_named_conditions():
    A, B, C = DOP853.A[:NS, :NS], DOP853.B, DOP853.C[:NS]
    for k in range(1, 9):
        assert B @ C ** (k - 1) == pytest.approx(1.0 / k, rel=1e-12)
    assert B @ (A @ C) == pytest.approx(1 / 6, rel=1e-12)
    assert B @ (C * (A @ C)) == pytest.approx(1 / 8, rel=1e-12)
    assert B @ (A @ C ** 2) == pytest.approx(1 / 12, rel=1e-12)
    assert B @ (A @ (A @ C)) == pytest.approx(1 / 24, rel=1e-12)
    assert B @ np.linalg.matrix_power(A, 6) @ C == pytest.approx(1 / factorial(8), rel=1e-9)
    # not of order 9: a method that met every condition would be suspicious of a wrong test
    assert B @ C ** 8 != pytest.approx(1 / 9, rel=1e-6)


def test_error_estimators():
    """E5 . k and E3 . k vanish on the trees of order <= 5 and <= 3 (13 stages, FSAL included)."""
    A13 = DOP853.A[: NS + 1, : NS + 1]
    E3, E5 = DOP853.E3, DOP853.E5
    assert E3.shape == E5.shape == (NS + 1,) and E3[NS] == 0
    assert E5.sum() == pytest.approx(0, abs=1e-14) and E3.sum() == pytest.approx(0, abs=1e-14)
    scale = np.abs(E5).sum()
    for order in range(1, 6):
        for t in trees(order):
            assert abs(E5 @ stage_weights(t, A13)) <= 1e-13 * scale, t
    for order in range(1, 4):
        for t in trees(order):
            assert abs(E3 @ stage_weights(t, A13)) <= 1e-13 * np.abs(E3).sum(), t
    # ... and do not vanish on all trees of the next order (they estimate an error)
    assert max(abs(E5 @ stage_weights(t, A13)) for t in trees(6)) > 1e-8
    assert max(abs(E3 @ stage_weights(t, A13)) for t in trees(4)) > 1e-8


@pytest.mark.parametrize("degree", range(7))
def test_dense_output_reproduces_polynomials(degree):
    """One step of y' = (k + 1) t^k from y(t0) = t0^(k+1): the dense output is exact for k <= 6."""
    B, C, D = DOP853.B, DOP853.C, DOP853.D
    t0, h = 0.3, 0.7
    f = lambda t: (degree + 1) * t ** degree  # noqa: E731
    y0 = t0 ** (degree + 1)
    K = np.array([f(t0 + c * h) for c in C])        # y-independent: every stage is f(t + c h)
    y1 = y0 + h * (B @ K[:NS])
    dy = y1 - y0
    F = [dy, h * K[0] - dy, 2 * dy - h * (K[NS] + K[0]), *(h * (D @ K))]
    for x in np.linspace(0, 1, 11):
        v = 0.0
        for r in range(6, -1, -1):
            v = (v + F[r]) * (x if (6 - r) % 2 == 0 else 1 - x)
        assert v + y0 == pytest.approx((t0 + x * h) ** (degree + 1), rel=1e-13, abs=1e-15)


@pytest.mark.parametrize("W,n", [(1, 41), (1, 82), (3, 5), (32, 82)])
def test_compiled_dense_coefficients_equal_the_tableau_sums(W, n):
    """stepper.dense_coefficients against F_3+r = h sum_j D[r, j] K_j (zeros skipped), for the first
    n of 82 components; its one pass for the four rows relies on D having the same zeros in every
    row. It may fuse multiply-adds (fastmath "contract": only the dense output reads F), so the
    sums agree to the rounding of their terms: 8 eps sum_j |D[r, j] K_j| h, against differences of
    order 1 for a wrong or a missing term."""
    from duffing_lattice.solvers import stepper

    D = DOP853.D
    assert D.shape == (DOP853.INTERPOLATOR_POWER - 3, DOP853.N_STAGES_EXTENDED)
    assert all(np.array_equal(D[r] != 0, D[0] != 0) for r in range(D.shape[0]))
    rng = np.random.default_rng(W * 100 + n)
    y, y_new = rng.normal(size=(82, W)), rng.normal(size=(82, W))
    K = rng.normal(size=(DOP853.N_STAGES_EXTENDED, 82, W))
    h = rng.uniform(0.1, 1.0, size=W)
    F = np.full((DOP853.INTERPOLATOR_POWER, 82, W), np.nan)
    stepper.dense_coefficients(h, y, y_new, K, F, n, y.reshape(-1), y_new.reshape(-1), K.reshape(K.shape[0], -1),
                               F.reshape(F.shape[0], -1))
    eps = np.finfo(float).eps
    dy = y_new[:n] - y[:n]
    assert np.array_equal(F[0, :n], dy)
    np.testing.assert_array_less(np.abs(F[1, :n] - (h * K[0, :n] - dy)), 8 * eps * (np.abs(h * K[0, :n]) + np.abs(dy)))
    ref2, size2 = 2.0 * dy - h * (K[NS, :n] + K[0, :n]), 2 * np.abs(dy) + h * (np.abs(K[NS, :n]) + np.abs(K[0, :n]))
    np.testing.assert_array_less(np.abs(F[2, :n] - ref2), 8 * eps * size2)
    for r in range(D.shape[0]):
        s = np.zeros((n, W))
        size = np.zeros((n, W))
        for j in np.flatnonzero(D[r]):
            s = s + D[r, j] * K[j, :n]
            size = size + np.abs(D[r, j] * K[j, :n])
        np.testing.assert_array_less(np.abs(F[3 + r, :n] - h * s), 8 * eps * h * size, err_msg=str(r))
    assert not np.isnan(F[:, :n]).any()


@pytest.mark.parametrize("W,lo", [(8, 0), (8, 41), (5, 0)])
def test_packed_lane_pieces_equal_the_group_ones(W, lo):
    """The packed evaluation's pieces (solvers/stepper.py: combine_lanes, dense_coefficients_lanes,
    packed_rhs) give, on their lanes, bitwise what the group's combine, dense_coefficients and
    right-hand side give there, and leave the other lanes untouched."""
    from duffing_lattice.equations import kernels
    from duffing_lattice import preset
    from duffing_lattice.solvers import batched, stepper

    rng = np.random.default_rng(W + lo)
    n = 82
    lanes = np.zeros(W, dtype=np.int64)
    flags = np.zeros(W, dtype=bool)
    flags[[1, W - 1]] = True
    assert stepper.pack_lanes(flags, lanes) == (2 if stepper.PACK_DIVISOR * 2 <= W else -1)
    assert stepper.pack_lanes(np.ones(W, dtype=bool), lanes) == -1       # a full group is not packed
    k = int(flags.sum())
    stepper.pack_lanes(flags, lanes)
    y = rng.normal(size=(n, W))
    K = rng.normal(size=(NSE, n, W))
    h = rng.uniform(0.1, 1.0, W)
    for s in range(1, NSE):
        coef = np.asarray(dop853.A[s], dtype=float)
        full = np.full((n, W), np.nan)
        stepper.combine(coef, s, y, K, h, full, lo, y.reshape(-1), K.reshape(NSE, -1), full.reshape(-1))
        part = np.full((n, W), 7.0)
        stepper.combine_lanes(coef, s, y, K, h, part, lo, lanes, k)
        assert np.array_equal(part[lo:, flags], full[lo:, flags]), s
        assert np.all(part[:, ~flags] == 7.0) and np.all(part[:lo] == 7.0)
    y_new = rng.normal(size=(n, W))
    full = np.full((DOP853.INTERPOLATOR_POWER, n, W), np.nan)
    stepper.dense_coefficients(h, y, y_new, K, full, n, y.reshape(-1), y_new.reshape(-1), K.reshape(NSE, -1),
                               full.reshape(full.shape[0], -1))
    part = np.full_like(full, 7.0)
    stepper.dense_coefficients_lanes(h, y, y_new, K, part, n, lanes, k)
    assert np.array_equal(part[:, :, flags], full[:, :, flags]) and np.all(part[:, :, ~flags] == 7.0)
    # the right-hand side of k gathered lanes against the group's (order 2, N = 41: 82 components)
    c = preset("paper-softening")
    chains = [c.replace(mu=c.mu + 0.1 * rng.standard_normal(c.N)) for _ in range(W)]
    code = kernels.check_model("order2", "derived")
    P = np.ascontiguousarray(kernels.pack_parameters("order2", chains, "derived").transpose(1, 2, 0))
    shared = kernels.shared_arguments(chains[0], code)
    scratch = (np.zeros((kernels.N_SCRATCH, c.N, W)), np.zeros((kernels.N_WORK, W)))
    t = rng.uniform(0.0, 100.0, W)
    want = np.empty((n, W))
    kernels.KERNELS[code](t, y, P, shared, scratch, want)
    got = np.full((n, W), 7.0)
    P_k = stepper.pack_parameters(P, lanes, k, np.zeros(P.size))
    assert np.array_equal(P_k, P[:, :, flags])
    rhs = stepper.compile_rhs_for(batched.RHS_PLUGINS[code], t, y, P, shared, scratch, y)
    stepper.packed_rhs(rhs, lanes, k, t, y, P_k, shared, scratch, got, np.zeros(W), np.zeros(n * W),
                       np.zeros(n * W))
    assert np.array_equal(got[:, flags], want[:, flags]) and np.all(got[:, ~flags] == 7.0)
