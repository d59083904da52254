"""Deflated Newton (solvers/deflation.py) and the coexistence scan (analysis/coexistence.py).

Known answer: every steady state of the 1-DOF oscillator is a positive root of the amplitude
polynomial of ``analysis.one_dof`` (three of physical size inside the fold interval).
"""

import numpy as np
import pytest

import duffing_lattice as dl
from duffing_lattice.analysis.coexistence import coexistence_scan, is_localized
from duffing_lattice.analysis.one_dof import response_roots
from duffing_lattice.equations.state import split_complex
from duffing_lattice.params import ParameterError
from duffing_lattice.solvers.deflation import coexisting_states, deflated_newton
from duffing_lattice.solvers.newton import as_equation


def test_deflation_finds_every_one_dof_state():
    c = dl.preset("one-dof-hardening").replace(Theta=0.3414)      # between the folds: three states
    cs = coexisting_states(c, n_random=10, scale=0.5)
    a, g = response_roots(c, a_max=5.0)
    assert a.size == 3
    want = a * np.exp(-1j * g) / 2                                 # A = a e^{-i gamma} / 2
    assert len(cs) == 3
    for w in want:
        assert cs.match(np.array([w]), tol=1e-9) >= 0
    # the middle one is the saddle
    order = np.argsort(np.abs(cs.A[:, 0]))
    assert list(cs.stable[order]) == [True, False, True]
    assert np.all(cs.residual < 1e-11)


def test_deflation_does_not_return_to_a_deflated_root():
    c = dl.preset("one-dof-hardening").replace(Theta=0.3414)
    eq = as_equation(c)
    a, g = response_roots(c, a_max=5.0)
    roots = [split_complex(np.array([x * np.exp(-1j * y) / 2])) for x, y in zip(a, g, strict=True)]
    start = roots[2] + 0.05
    y, _ = deflated_newton(eq, start, roots[:2])           # the other two deflated: converges to the third
    assert y is not None and np.max(np.abs(y - roots[2])) < 1e-8
    y, _ = deflated_newton(eq, start, roots)              # all three deflated: never returns to one
    assert y is None or min(np.max(np.abs(y - r)) for r in roots) > 1e-3
    with pytest.raises(ParameterError):
        coexisting_states(c, n_random=-1)


def test_coexistence_scan_matches_the_time_domain_ends():
    c = dl.preset("paper-softening", N=11)
    out = coexistence_scan(c, [0.316], n_random=8, n_deflation_random=2, max_attempts=20)
    # every distinct end state of the time integrations is one of the Newton / deflation states
    assert out["n_time_domain"][0] == 2 and out["time_domain_matched"][0] == 2
    assert out["n_stable"][0] >= 2 and out["n_stable_localized"][0] == 1
    cs = out["states"][0]
    loc = [is_localized(A, c.disordered_site) for A in cs.A]
    assert sum(loc) >= 1
