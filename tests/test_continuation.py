"""Newton steady states and numerical continuation of the amplitude equations (Eq. "soliton").

Reference values: the 1-DOF folds of ``analysis.one_dof.find_folds`` (analytic polynomial of
Eqs. "seno_fase" / "coseno_fase"), the time-domain steady state of ``steady_state`` (Eq.
"critério de regime permanente"), and the Floquet multipliers of the full lattice
(``solvers.shooting.periodic_orbit``).
"""

import dataclasses

import numpy as np
import pytest

import duffing_lattice as dl
from duffing_lattice.analysis.one_dof import find_folds
from duffing_lattice.equations import reconstruct as rc
from duffing_lattice.equations.amplitude import AmplitudeEquation
from duffing_lattice.equations.lattice import Lattice
from duffing_lattice.equations.state import join_complex, split_complex
from duffing_lattice.params import ParameterError
from duffing_lattice.solvers.continuation import (ContinuationOptions, continuation, disordered_site,
                                                  parameter_setter)
from duffing_lattice.solvers.newton import eigenvalues, jacobian, newton_steady, residual, rhs_jacobian
from duffing_lattice.solvers.results import Result
from duffing_lattice.status import Status
from duffing_lattice.solvers.shooting import periodic_orbit
from duffing_lattice.solvers.steady import SteadyCriterion

from conftest import random_chain


def fd_jacobian(fun, y, h=1e-6):
    return np.column_stack([(fun(y + h * e) - fun(y - h * e)) / (2 * h) for e in np.eye(y.size)])


# --- the analytic Jacobian ----------------------------------------------------------------------
@pytest.mark.parametrize("terms", ["derived", "paper"])
@pytest.mark.parametrize("boundary", ["fixed", "free", "periodic"])
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("N, alpha", [(9, 2), (5, 2), (7, 3)])
def test_analytic_jacobian_matches_finite_differences(rng, terms, boundary, order, N, alpha):
    # N = 5, alpha = 2 (and 7, 3) on a periodic chain: Delta_(k+j) wraps around more than once
    c = random_chain(rng, N=N, alpha=alpha, boundary=boundary, chi_nl=True)
    eq = AmplitudeEquation(c, order, terms=terms)
    A = rng.normal(size=N) + 1j * rng.normal(size=N)
    y = split_complex(A)
    J_fd = fd_jacobian(lambda v: split_complex(eq.G(join_complex(v))), y)
    J = jacobian(eq, A)
    assert np.max(np.abs(J - J_fd)) < 1e-8 * np.max(np.abs(J_fd))
    Jr_fd = fd_jacobian(lambda v: eq.rhs(0.0, v), y)
    assert np.max(np.abs(jacobian(eq, A, of="rhs") - Jr_fd)) < 1e-8 * np.max(np.abs(Jr_fd))
    # the interleaved layout is the same matrix, permuted; the sparse one the same entries
    perm = np.ravel(np.column_stack([np.arange(N), np.arange(N) + N]))
    np.testing.assert_array_equal(jacobian(eq, A, layout="interleaved"), J[np.ix_(perm, perm)])
    np.testing.assert_array_equal(jacobian(eq, A, sparse=True).toarray(), J)


@pytest.mark.parametrize("boundary", ["fixed", "free", "periodic"])
def test_linear_solvers_agree(rng, boundary):
    c = random_chain(rng, N=11, alpha=3, boundary=boundary)
    A0 = -c.Lambda + 0.1 * rng.normal(size=11)
    solvers = ["sparse", "dense"] + ([] if boundary == "periodic" else ["banded"])
    out = {s: newton_steady(c, A0=A0, solver=s, max_iter=1) for s in solvers}
    for s in solvers[1:]:
        np.testing.assert_allclose(out[s].A, out["sparse"].A, rtol=0, atol=1e-12)


# --- Newton ---------------------------------------------------------------------------------------
def test_newton_converges_quadratically_near_a_regular_solution(hardening):
    exact = newton_steady(hardening, A0="rest")
    assert exact.converged and exact.residual < 1e-14
    rng = np.random.default_rng(7)
    A0 = exact.A + 2e-3 * (rng.normal(size=hardening.N) + 1j * rng.normal(size=hardening.N))
    r = newton_steady(hardening, A0=A0, tol=1e-15, step_tol=1e-13)
    assert r.converged and r.iterations <= 5
    assert np.all(r.damping == 1.0)                     # full Newton steps near the solution
    e = r.residuals
    e = e[e > 1e-15]                                    # above the rounding floor of |G| ~ 1e-2
    assert e.size >= 3
    ratios = e[1:] / e[:-1] ** 2
    assert np.all(ratios < 100.0)                       # e_{k+1} <= C e_k^2, measured C = 2.3, 32
    d = r.steps[r.steps > 1e-14]                        # the steps (~ the errors) square too
    assert d.size >= 3 and np.all(d[1:] / d[:-1] ** 2 < 5.0)   # measured 0.5, 1.1
    np.testing.assert_allclose(r.A, exact.A, atol=1e-13, rtol=0)


def test_newton_statuses_and_validation(hardening):
    assert newton_steady(hardening, A0="rest", max_iter=1).status is Status.NOT_CONVERGED
    far = newton_steady(hardening, A0=np.full(hardening.N, 50.0 + 0j), bound=5.0)
    assert far.status is Status.DIVERGED and not far.converged and "max|A|" in far.message
    # site 1 decoupled, unforced, undamped, with mu = 2 sigma: its rows of J vanish at A_1 = 0
    c = dl.Chain(zeta_eps=0.0, mu=[0.0, 0.0], K=0.0, eps=0.01, Theta=0.34)
    c = c.replace(mu=[0.0, 2.0 * c.sigma])
    for solver in ("banded", "sparse", "dense"):
        sing = newton_steady(c, "order1", A0=np.array([0.5, 0.0j]), solver=solver)
        assert sing.status is Status.FAILED and sing.iterations == 0
        assert sing.message.startswith("singular Jacobian")
    with pytest.raises(ParameterError, match="tol"):
        newton_steady(hardening, tol=-1.0)
    with pytest.raises(ParameterError, match="max_iter"):
        newton_steady(hardening, max_iter=0)
    with pytest.raises(ParameterError, match="solver"):
        newton_steady(hardening, solver="bandd")
    with pytest.raises(ParameterError, match="banded"):
        newton_steady(hardening.replace(boundary="periodic"), solver="banded")
    with pytest.raises(ParameterError, match="model"):
        newton_steady(hardening, model="lattice")


def test_newton_result_is_a_result(hardening):
    r = newton_steady(hardening)
    assert isinstance(r, Result) and r.ok and r.status is Status.CONVERGED and r.nfev >= r.iterations + 1
    assert r.settings["tol"] == 1e-12 and r.settings["terms"] == "derived"
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.iterations = 0  # type: ignore[misc]


def test_backtracking_does_at_most_ten_halvings_and_keeps_the_last_accepted_iterate(hardening, monkeypatch):
    # an ascent direction (minus the Newton step): no step fraction decreases ||G||
    import duffing_lattice.solvers.newton as nw
    solve = nw._solve
    monkeypatch.setattr(nw, "_solve", lambda eq, A, g, solver: -solve(eq, A, g, solver))
    A0 = -hardening.Lambda.astype(complex)
    r = newton_steady(hardening, A0=A0)
    assert r.status is Status.FAILED and "no decrease" in r.message and "10 halvings" in r.message
    assert r.nfev == 1 + (nw.MAX_HALVINGS + 1) == 12          # lam = 1, 1/2, ..., 1/1024
    assert r.iterations == 0 and np.array_equal(r.A, A0)      # the rejected trial point is not adopted


def test_rhs_jacobian_is_one_transform_for_every_layout(rng):
    c = random_chain(rng, N=6, alpha=2, boundary="periodic")
    eq = AmplitudeEquation(c, 2)
    A = rng.normal(size=6) + 1j * rng.normal(size=6)
    want = jacobian(eq, A, of="rhs")
    for layout in ("split", "interleaved"):
        JG = jacobian(eq, A, layout=layout)
        perm = np.arange(12) if layout == "split" else np.ravel(np.column_stack([np.arange(6), np.arange(6) + 6]))
        np.testing.assert_array_equal(rhs_jacobian(JG, layout), want[np.ix_(perm, perm)])
        np.testing.assert_array_equal(rhs_jacobian(jacobian(eq, A, layout=layout, sparse=True), layout).toarray(),
                                      want[np.ix_(perm, perm)])


def test_newton_equals_the_time_domain_steady_state(hardening):
    # The paper's criterion (|dA/dt| < 1e-7) leaves an error ~ 1e-5 in A; Newton from that state
    # converges in two steps; a time integration at a 1e-12 criterion agrees with Newton to 1e-10.
    td = dl.steady_state(hardening)
    assert td.converged
    r = newton_steady(hardening, A0=td.A)
    assert r.converged and r.iterations <= 3 and r.residual < 1e-14
    assert 1e-7 < np.max(np.abs(r.A - td.A)) < 1e-4
    tight = dl.steady_state(hardening, rtol=1e-11, atol=1e-13,
                            criterion=SteadyCriterion(tol_d1=1e-12, tol_d2=1e-13))
    assert tight.converged
    assert np.max(np.abs(r.A - tight.A)) < 1e-8


# --- continuation ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def one_dof():
    return dl.preset("one-dof-hardening")


@pytest.fixture(scope="module")
def one_dof_branch(one_dof):
    return continuation(one_dof, "Theta", 0.3405, 0.3425, ds=1e-2, save_states=True, save_eigenvalues=True)


def test_one_dof_folds_match_the_analytic_ones(one_dof, one_dof_branch):
    br = one_dof_branch
    assert br.status == "completed" and br.p[-1] == 0.3425
    analytic = find_folds(one_dof, 0.3410, 0.3420, n=21)
    assert len(analytic) == 2 and 0.34137 < analytic[0] < analytic[1] < 0.34152
    folds = sorted(br.folds, key=lambda f: f.param)
    assert [f.kind for f in br.special_points] == ["fold", "fold"]
    for f, a in zip(folds, analytic, strict=True):
        lo, hi = f.interval
        assert lo <= a <= hi
        assert hi - lo < 1e-9
        assert abs(f.param - a) < 1e-10
        assert abs(f.eigenvalue) < 1e-9          # a real eigenvalue ~ 0 at the fold
    # the middle (saddle) branch between the folds is unstable, the outer ones stable
    assert br.n_unstable.max() == 1
    assert np.all(br.n_unstable[br.p < folds[0].param - 1e-6] == 0)


def test_stability_flags_equal_recomputed_eigenvalues(one_dof, one_dof_branch):
    br = one_dof_branch
    for i in range(0, len(br), 3):
        c = br.chain_at(br.p[i])
        eq = AmplitudeEquation(c, 2)
        A = br.states[i]
        ev = np.linalg.eigvals(fd_jacobian(lambda v: eq.rhs(0.0, v), split_complex(A)))  # noqa: B023 - independent of ours
        assert br.n_unstable[i] == np.sum(ev.real > 0)
        np.testing.assert_allclose(np.sort_complex(br.eigenvalues[i]), np.sort_complex(ev), atol=1e-8)
        assert residual(eq, A) < 1e-11
        assert br.max_abs_A[i] == pytest.approx(np.max(np.abs(A)), rel=1e-14)


def test_observables_are_the_reconstruction_at_the_disordered_site(hardening):
    br = continuation(hardening, "Theta", 0.336, 0.3365, ds=1e-2, A0="rest", save_states=True)
    k = disordered_site(hardening)
    assert k == 20 and br.site == k
    i = len(br) - 1
    c = br.chain_at(br.p[i])
    A = br.states[i]
    u = rc.amplitude(rc.harmonics(A, c, order=1), c.Theta)[k]
    assert br.u_amplitude[i] == pytest.approx(u, rel=1e-9)
    assert br.E_c[i] == pytest.approx(rc.kinetic_energy(A, c)[k], rel=1e-12)
    assert br.A_site[i] == A[k]


def test_reverse_direction_gives_the_same_branch(one_dof, one_dof_branch):
    fwd = one_dof_branch
    rev = continuation(one_dof, "Theta", 0.3425, 0.3405, ds=1e-2, A0=fwd.end_state, save_states=True)
    assert rev.status == "completed" and rev.p[-1] == 0.3405
    np.testing.assert_allclose(rev.states[-1], fwd.states[0], atol=1e-10)
    np.testing.assert_allclose(sorted(f.param for f in rev.folds), sorted(f.param for f in fwd.folds),
                               rtol=0, atol=1e-10)
    # every reverse point lies on the forward branch: Newton at its p from the forward chord
    X = np.column_stack([fwd.p, fwd.states.real, fwd.states.imag])
    fold_p = [f.param for f in fwd.folds]
    checked = 0
    for p, A in zip(rev.p, rev.states, strict=True):
        if min(abs(p - q) for q in fold_p) < 2e-6:
            continue
        x = np.concatenate([[p], A.real, A.imag])
        seg = [i for i in range(len(fwd) - 1) if (fwd.p[i] - p) * (fwd.p[i + 1] - p) <= 0]
        d = [np.linalg.norm(0.5 * (X[i] + X[i + 1]) - x) for i in seg]
        i = seg[int(np.argmin(d))]
        f = (p - fwd.p[i]) / (fwd.p[i + 1] - fwd.p[i]) if fwd.p[i + 1] != fwd.p[i] else 0.0
        guess = fwd.states[i] + f * (fwd.states[i + 1] - fwd.states[i])
        r = newton_steady(rev.chain_at(p), A0=guess, damped=False)
        assert r.converged
        assert np.max(np.abs(r.A - A)) < 1e-9
        checked += 1
    assert checked > 0.8 * len(rev)


def test_natural_continuation_stops_at_the_fold(one_dof):
    br = continuation(one_dof, "Theta", 0.3405, 0.3425, method="natural", ds=1e-4, ds_min=1e-9)
    assert br.status == "failed" and "fold" in br.message
    assert 0.34151 < br.p[-1] < 0.341518712521   # just below the upper analytic fold
    assert np.all(np.diff(br.p) > 0) and np.all(br.stable)
    grid = continuation(one_dof, "Theta", 0.3405, 0.3410, method="natural", ds=1e-4, ds_min=1e-4, ds_max=1e-4)
    np.testing.assert_allclose(grid.p, np.linspace(0.3405, 0.3410, 6), atol=1e-15)


def test_softening_chain_hopf_search(softening):
    # Time domain: converged at Theta = 0.322, periodic / not converged at 0.324, irregular at 0.326.
    br = continuation(softening, "Theta", 0.320, 0.328, ds=1e-2)
    assert br.status == "completed"
    between = [s for s in br.special_points if 0.322 < s.param < 0.324]
    # No Hopf point on this branch: the stable branch ends at a fold (with a symmetry-breaking
    # branch point 1e-11 away: the two halves of the chain beside the defect fold together).
    assert not [s for s in between if s.kind == "hopf"]
    folds = [s for s in between if s.kind == "fold"]
    assert len(folds) == 1
    assert folds[0].param == pytest.approx(0.3239665, abs=2e-7)
    i_f = int(np.argmax(br.n_unstable > 0))
    assert folds[0].index == i_f - 1
    assert np.all(br.n_unstable[:i_f] == 0)                  # stable up to the fold ...
    assert np.all(br.n_unstable[i_f:] == 2)                  # ... saddle (fold + bp) beyond it
    assert np.all(br.n_unstable_complex == 0)


def test_floquet_multipliers_agree_with_amplitude_stability():
    c = dl.preset("paper-hardening", N=5, alpha=1)
    r = newton_steady(c, A0="rest")
    assert r.converged
    lam = eigenvalues(c, r.A)
    assert np.all(lam.real < 0)
    co = rc.harmonics(r.A, c, order=1, nrt=True)
    y0 = np.concatenate([sum(np.real(v) for v in co.values()),
                         sum(np.real(1j * h * c.Theta * v) for h, v in co.items())])
    orb = periodic_orbit(Lattice(c), y0)
    assert orb.converged and orb.stable
    assert np.all(np.abs(orb.floquet) < 1.0)
    # Over one forcing period T a perturbation dA e^{3 i Theta t} grows by e^{lambda T}: the
    # multipliers are e^{lambda T} up to the O(eps) error of the amplitude equation.
    T = 2 * np.pi / c.Theta
    np.testing.assert_allclose(np.sort(np.abs(orb.floquet)), np.sort(np.exp(lam.real * T)), rtol=1e-3)
    np.testing.assert_allclose(np.sort(np.angle(orb.floquet)), np.sort(np.angle(np.exp(lam * T))), atol=2e-2)


@pytest.mark.parametrize("param, start, stop", [("mu", -5.0, -4.9), ("K", 1.411, 1.40), ("chi_l", 2.5, 2.45)])
def test_continuation_in_other_parameters(param, start, stop):
    c = dl.preset("paper-hardening", N=11)
    br = continuation(c, param, start, stop, ds=1e-2, A0="rest", save_states=True)
    assert br.status == "completed" and br.p[0] == start and br.p[-1] == stop
    for p, A in zip(br.p[::4], br.states[::4], strict=True):
        ch = br.chain_at(p)
        assert residual(AmplitudeEquation(ch, 2), A) < 1e-11
    end = br.chain_at(stop)
    if param == "mu":
        assert end.mu[disordered_site(c)] == stop and np.all(np.delete(end.mu, 5) == 0)
    elif param == "K":
        np.testing.assert_allclose(end.K, stop)
    else:
        np.testing.assert_allclose(np.array(end.chi_l) / end.chi_l[0], np.array(c.chi_l) / c.chi_l[0])
        assert end.chi_l[0] == stop


def test_continuation_validation(one_dof, hardening):
    with pytest.raises(ParameterError, match="param.*Theta"):
        continuation(one_dof, "Thetaa", 0.34, 0.35)
    with pytest.raises(ParameterError, match="method"):
        continuation(one_dof, "Theta", 0.34, 0.35, method="arc")
    with pytest.raises(ParameterError, match="stop"):
        continuation(one_dof, "Theta", 0.34, 0.34)
    with pytest.raises(ParameterError, match="ds"):
        continuation(one_dof, "Theta", 0.34, 0.35, ds=1.0, ds_max=0.1)
    with pytest.raises(ParameterError, match="bisect_tl"):
        continuation(one_dof, "Theta", 0.34, 0.35, bisect_tl=1e-3)
    with pytest.raises(ParameterError, match="chi_l"):
        parameter_setter(one_dof, "chi_l")
    with pytest.raises(ParameterError, match="Theta"):
        continuation(one_dof, "Theta", 0.34, 1.0)          # Theta = 1 is singular
    with pytest.raises(ParameterError) as err:
        ContinuationOptions(ds=-1.0, max_points=1)
    assert {n for n, _ in err.value.problems} == {"ds", "max_points"}


def test_softening_hopf_points_on_the_lower_branch(softening):
    # From the converged time-domain state at Theta = 0.328, downwards: the branch loses
    # stability at Hopf points near 0.3269-0.3270 (the time domain is irregular at 0.326).
    br = continuation(softening, "Theta", 0.328, 0.3265, ds=1e-2, save_eigenvalues=True)
    assert br.status == "completed" and br.n_unstable[0] == 0
    hopf = sorted(br.hopfs, key=lambda h: -h.param)
    assert len(hopf) >= 2
    first = hopf[0]
    assert 0.3268 < first.param < 0.3271
    assert first.interval[0] <= first.param <= first.interval[1]
    assert first.interval[1] - first.interval[0] < 1e-8
    assert abs(first.eigenvalue.real) < 1e-9 and first.eigenvalue.imag > 1e-3   # a pair +-i omega
    i = first.index
    assert br.n_unstable[i] == 0 and br.n_unstable_complex[i + 1] == 2 and br.n_unstable[i + 1] == 2
    assert np.all(br.n_unstable[br.p < 0.3267] >= 2)                             # unstable at 0.326..


def test_periodic_chain_branch_uses_the_corner_terms():
    c = dl.preset("paper-hardening", N=13, boundary="periodic")
    br = continuation(c, "Theta", 0.336, 0.3375, A0="rest", ds=1e-2, save_states=True)
    assert br.status == "completed"
    for p, A in zip(br.p[::5], br.states[::5], strict=True):
        assert residual(AmplitudeEquation(br.chain_at(p), 2), A) < 1e-11


@pytest.mark.parametrize("boundary", ["fixed", "free", "periodic"])
def test_the_jacobian_assembly_shortcuts_are_the_band_products(boundary):
    """The Wirtinger assembly takes N_(k, side) x from coupling.neighbour_difference and lets a
    coefficient that is a number scale a band directly: both give the band products' values
    bitwise (a wrong neighbour or side, or a dropped scale, fails)."""
    from duffing_lattice.equations.coupling import neighbour_difference
    from duffing_lattice.solvers import newton
    rng = np.random.default_rng(4)
    N, w = 9, 4
    x = rng.standard_normal(N) + 1j * rng.standard_normal(N)
    for k in (1, 2, 3):
        for side in (1, -1):
            band = newton._bond_band(N, k, boundary, side, w)
            assert not band.D.flags.writeable                      # shared between assemblies
            assert neighbour_difference(x, k, boundary, side).tobytes() == band.matvec(x).tobytes()
            left = rng.standard_normal(N) + 1j * rng.standard_normal(N)
            for right in (0.7 - 0.2j, 0.0):
                a = newton.Band(N, boundary == "periodic", w)
                b = newton.Band(N, boundary == "periodic", w)
                a.add_scaled(band, left=left, right=newton._vec(right, N, full=False), c=1.5)
                b.add_scaled(band, left=left, right=np.full(N, right), c=1.5)
                assert a.D.tobytes() == b.D.tobytes()
