"""The public functions give the same answers on the fast (compiled) and scipy paths."""

import numpy as np
import pytest

import duffing_lattice as dl

from conftest import random_chain


@pytest.mark.parametrize("name", ["paper-hardening", "paper-softening"])
@pytest.mark.parametrize("model", ["order1", "order2"])
def test_steady_state_fast_equals_scipy(name, model):
    c = dl.preset(name)
    a = dl.steady_state(c, model, backend="scipy")
    b = dl.steady_state(c, model, backend="fast")
    assert a.status == b.status == "converged"
    np.testing.assert_allclose(b.A_abs, a.A_abs, rtol=1e-6)
    np.testing.assert_allclose(b.u_amplitude, a.u_amplitude, rtol=1e-6)
    assert abs(b.nfev - a.nfev) <= 0.01 * a.nfev and b.t_end == pytest.approx(a.t_end, rel=1e-9)


@pytest.mark.parametrize("name", ["paper-hardening", "paper-softening"])
def test_lattice_fast_equals_scipy(name):
    c = dl.preset(name)
    a = dl.simulate(c, backend="scipy", periods=120, discard=60)
    b = dl.simulate(c, backend="fast", periods=120, discard=60)
    assert a.status == b.status
    np.testing.assert_allclose(b.max_abs_u, a.max_abs_u, rtol=1e-6)
    for h in (1, 3):
        np.testing.assert_allclose(np.abs(b.harmonics[h]), np.abs(a.harmonics[h]), rtol=1e-6)
    # the same steps; the compiled window evaluates 2 dense-output stages where scipy's takes 3
    assert abs(b.n_steps - a.n_steps) <= 0.01 * a.n_steps
    assert 0 < a.nfev - b.nfev <= a.n_steps + 0.01 * a.nfev


def test_random_chains_and_labels_agree(rng):
    for boundary in ("fixed", "free", "periodic"):
        c = random_chain(rng, N=7, alpha=2, boundary=boundary, sign=-1).replace(K=0.8)
        a = dl.steady_state(c, "order2", backend="scipy", t_max=3000.0)
        b = dl.steady_state(c, "order2", backend="fast", t_max=3000.0)
        assert a.status == b.status
        np.testing.assert_allclose(b.A_abs, a.A_abs, rtol=1e-6, atol=1e-12)
    c = dl.preset("paper-softening", Theta=0.326)
    assert dl.steady_state(c, t_max=2e4, backend="fast").status == dl.steady_state(c, t_max=2e4, backend="scipy").status


def test_ensemble_dataset_and_batch_independence():
    base = dl.preset("paper-hardening", N=11)
    rng = np.random.default_rng(3)
    chains = [base.replace(K=base.K * (1 + 0.05 * rng.uniform(-1, 1, 11))) for _ in range(6)]
    ds = dl.ensemble(chains, "order2")
    assert ds.A_abs.dims == ("sample", "site") and ds.sizes["sample"] == 6
    one = dl.ensemble(chains[2:3], "order2")
    np.testing.assert_array_equal(ds.A_abs.values[2], one.A_abs.values[0])  # bitwise, whatever the batch
    assert set(ds.status.values) == {dl.Status.CONVERGED}
