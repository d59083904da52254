"""The full lattice: coupling operator, scaling, conservation, linear limit, symmetry, methods."""

import numpy as np
import pytest

import duffing_lattice as dl
from duffing_lattice.cases import case_to_physical, merge_case, preset_case
from duffing_lattice.equations.coupling import delta
from duffing_lattice.equations.lattice import DimensionalLattice, Lattice
from duffing_lattice.solvers.reference import WindowStats, integrate
from duffing_lattice.status import Status

from conftest import random_chain


def stiffness_matrix(N, C, boundary):
    """Dense Laplacian-like matrix of sum_k C_k Delta_k, built independently by loops."""
    M = np.zeros((N, N))
    for k, c in enumerate(C, start=1):
        for n in range(N):
            for m in (n + k, n - k):
                if 0 <= m < N:
                    M[n, n] += c
                    M[n, m] -= c
                elif boundary == "fixed":
                    M[n, n] += c
                elif boundary == "periodic":
                    M[n, n] += c
                    M[n, m % N] -= c
    return M


@pytest.mark.parametrize("boundary", ["fixed", "free", "periodic"])
def test_delta_matches_matrix(boundary, rng):
    N, C = 11, (1.0, 0.3, 0.1)
    X = rng.normal(size=N)
    got = sum(c * delta(X, k, boundary) for k, c in enumerate(C, start=1))
    np.testing.assert_allclose(got, stiffness_matrix(N, C, boundary) @ X, rtol=1e-14, atol=1e-14)
    # Batch axis carried along.
    Xb = rng.normal(size=(N, 4))
    np.testing.assert_allclose(delta(Xb, 2, boundary)[:, 3], delta(Xb[:, 3], 2, boundary), rtol=0, atol=0)


def test_delta_of_constant_vanishes_in_the_bulk():
    X = np.ones(9)
    np.testing.assert_array_equal(delta(X, 2, "periodic"), 0.0)
    np.testing.assert_array_equal(delta(X, 2, "free"), 0.0)
    d = delta(X, 2, "fixed")
    assert np.all(d[2:-2] == 0) and np.all(d[:2] == 1) and np.all(d[-2:] == 1)


def test_dimensional_and_dimensionless_agree_after_scaling(rng):
    case = merge_case(preset_case("paper-hardening"), {"N": 7, "C_nl1": 0.3, "alpha": 2,
                                                      "zeta": list(rng.uniform(0.002, 0.004, 7))})
    p = case_to_physical(case)
    chain = p.to_chain()
    y = rng.normal(size=14)
    t = 1.7
    L = p.length_scale
    Y = np.concatenate([y[:7] * L, y[7:] * L * p.omega0])   # U = L u, dU/dt_f = L omega0 du/dt
    dY = DimensionalLattice(p).rhs(t / p.omega0, Y)
    dy = Lattice(chain).rhs(t, y)
    np.testing.assert_allclose(dY[:7] / (L * p.omega0), dy[:7], rtol=1e-12)
    np.testing.assert_allclose(dY[7:] / (L * p.omega0**2), dy[7:], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("boundary", ["fixed", "free", "periodic"])
def test_undamped_unforced_energy_is_conserved(boundary, rng):
    c = random_chain(rng, N=8, alpha=2, boundary=boundary).replace(zeta_eps=0.0, K=0.0, eps=0.05)
    eq = Lattice(c)
    y0 = 0.5 * rng.normal(size=16)
    E0 = eq.energy(y0)

    class Energy:
        drift = 0.0

        def wants(self, t_old, t_new):
            return True

        def update(self, t_old, t_new, sol):
            Energy.drift = max(Energy.drift, abs(eq.energy(sol(t_new)) - E0) / E0)

    out = integrate(eq.rhs, 0.0, y0, 200.0, method="DOP853", rtol=1e-11, atol=1e-12, observers=[Energy()])
    assert out.status == Status.COMPLETED
    assert Energy.drift < 1e-8
    # The test can fail: damping breaks it by far more.
    damped = Lattice(c.replace(zeta_eps=0.3))
    out2 = integrate(damped.rhs, 0.0, y0, 200.0, rtol=1e-11, atol=1e-12)
    assert abs(damped.energy(out2.y) - E0) / E0 > 1e-3


def test_linear_chain_matches_complex_linear_system():
    # Dimensional, beta = 0: (K - Omega^2 I + i Omega C) U = -F, u = Re(U e^{i Omega t}).
    N, w = 6, 2 * np.pi * 100.0
    rng = np.random.default_rng(7)
    zeta = rng.uniform(0.04, 0.06, N)
    f = rng.uniform(-0.05, 0.05, N) * w**2
    C_l = (0.025 * w**2, 0.025 * w**2 / 4)
    F = rng.uniform(500, 900, N)
    Omega = 0.8 * w
    p = dl.PhysicalParameters(N=N, omega0=w, zeta=zeta, beta=0.0, sign=1, eps=0.01, C_l=C_l, C_nl=(),
                              f=f, F=F, Omega=Omega, boundary="fixed")
    Kmat = np.diag(w**2 + f) + stiffness_matrix(N, C_l, "fixed")
    Cmat = np.diag(2 * zeta * w)
    U = np.linalg.solve(Kmat - Omega**2 * np.eye(N) + 1j * Omega * Cmat, -F)
    T = 2 * np.pi / Omega
    periods, keep, spp = 60, 4, 1000
    stats = WindowStats(N, (periods - keep) * T, T / spp, keep * spp, Omega, harmonics=(1,))
    eq = DimensionalLattice(p)
    out = integrate(eq.rhs, 0.0, np.zeros(2 * N), periods * T, rtol=1e-10, atol=1e-16, observers=[stats])
    assert out.status == Status.COMPLETED
    np.testing.assert_allclose(stats.harmonic(1), U, rtol=1e-6)
    # A sampled maximum lies below the true one by at most ~(pi/spp)^2/2 = 4.9e-6.
    np.testing.assert_allclose(stats.max_abs, np.abs(U), rtol=6e-6)


def test_mirror_symmetry(rng):
    N = 15
    mu = np.zeros(N)
    mu[3] = -5.0
    c = dl.preset("paper-hardening").replace(N=N, mu=mu)
    c_rev = c.replace(mu=mu[::-1].copy())
    r = dl.simulate(c, periods=40, discard=20, samples_per_period=200)
    r_rev = dl.simulate(c_rev, periods=40, discard=20, samples_per_period=200)
    np.testing.assert_allclose(r_rev.max_abs_u, r.max_abs_u[::-1], rtol=1e-7)
    np.testing.assert_allclose(r_rev.harmonics[3], r.harmonics[3][::-1], rtol=1e-6, atol=1e-9)
    assert not np.allclose(r.max_abs_u, r.max_abs_u[::-1], rtol=1e-3)  # the chain itself is not symmetric


@pytest.mark.parametrize("name", ["paper-hardening", "paper-softening"])
def test_methods_agree_at_tight_tolerance(name):
    c = dl.preset(name).replace(N=11, mu=np.where(np.arange(11) == 5, -5.0, 0.0))
    eq = Lattice(c)
    t_end = 6 * 2 * np.pi / c.Theta
    finals = {m: integrate(eq.rhs, 0.0, np.zeros(22), t_end, method=m, rtol=1e-10, atol=1e-12).y
              for m in ("DOP853", "LSODA", "Radau")}
    scale = np.max(np.abs(finals["DOP853"]))
    for m in ("LSODA", "Radau"):
        assert np.max(np.abs(finals[m] - finals["DOP853"])) / scale < 1e-7, m


def test_paper_protocol_localizes_at_the_centre(hardening):
    r = dl.simulate(hardening)
    assert r.status == "converged" and r.periodicity_residual < 1e-5
    a3 = np.abs(r.harmonics[3]) / 2
    assert np.argmax(a3) == 20 and a3[20] > 2 * np.median(a3)
    # Mirror-symmetric chain, mirror-symmetric answer.
    np.testing.assert_allclose(r.max_abs_u, r.max_abs_u[::-1], rtol=1e-6)


def test_lattice_accepts_theta_one_but_amplitude_equations_do_not(hardening):
    c = hardening.replace(N=5, mu=0.0, Theta=1.0)
    r = dl.simulate(c, periods=3, discard=1, samples_per_period=50)
    assert r.status in ("converged", "not_converged")
    with pytest.raises(dl.ParameterError, match="Theta.*singularity"):
        dl.steady_state(c)
    with pytest.raises(dl.ParameterError, match="Theta.*singularity"):
        dl.steady_state(c.replace(Theta=3.0))
