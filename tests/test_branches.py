"""Fold accuracy of the amplitude equations against the lattice (analysis/branches.py)."""

import duffing_lattice as dl
from duffing_lattice.analysis.branches import fold_accuracy


def test_fold_errors_fall_faster_at_order_two():
    # the isolated oscillator (N = 1): zeta_eps, K, sigma fixed while eps halves
    base = dl.preset("one-dof-hardening")
    out = fold_accuracy(base, [0.01, 0.005], sigma_start=0.8, sigma_stop=5.0)
    r1 = out["err1"][0] / out["err1"][1]
    r2 = out["err2"][0] / out["err2"][1]
    assert 1.5 < r1 < 2.5            # O(eps) in sigma at order 1
    assert r2 > 2.8                  # about O(eps^2) at order 2 (2^1.5 and more)
    assert out["err2"][1] < 0.1 * out["err1"][1]
