"""The compiled kernels' defaults and layout (equations/kernels.py, equations/compiled.py)."""

import inspect

import numpy as np

import duffing_lattice as dl
from duffing_lattice.defaults import DEFAULT_TERMS
from duffing_lattice.equations import compiled, kernels
from duffing_lattice.equations.amplitude import AmplitudeEquation, make_equation
from duffing_lattice.equations.lanes import BC_FIXED, BC_FREE, BC_PERIODIC, BOUNDARY_CODES


def test_kernel_defaults_are_the_equation_defaults():
    # D3: the kernels defaulted to terms="paper" while the equations use "derived" (0.73 % apart)
    eq_default = inspect.signature(AmplitudeEquation).parameters["terms"].default
    assert eq_default == DEFAULT_TERMS == inspect.signature(make_equation).parameters["terms"].default
    for fn in (kernels.check_model, kernels.pack_parameters, kernels.rhs_batch):
        assert inspect.signature(fn).parameters["terms"].default == eq_default, fn.__name__
    c = dl.preset("paper-softening", N=7)
    Y = np.random.default_rng(3).normal(size=(1, 14))
    got = kernels.rhs_batch("order2", [c], 0.0, Y)
    want = make_equation(c, "order2").rhs(0.0, Y[0])
    assert np.max(np.abs(got[0] - want)) <= 1e-13 * np.max(np.abs(want))


def test_named_codes_and_scratch_rows():
    assert (BC_FIXED, BC_FREE, BC_PERIODIC) == (0, 1, 2)
    assert BOUNDARY_CODES == {"fixed": BC_FIXED, "free": BC_FREE, "periodic": BC_PERIODIC}
    assert kernels.check_model("order2", "derived") == kernels.MODEL_ORDER2_DERIVED
    assert kernels.check_model("order2", "paper") == kernels.MODEL_ORDER2_PAPER
    assert kernels.check_model("lattice") == kernels.MODEL_LATTICE
    # the generated kernels' fields fit the scratch array the integrator allocates
    assert max(compiled.N_FIELD_ROWS.values()) <= kernels.N_SCRATCH
    for code, n in kernels.N_PAR.items():
        c = dl.preset("paper-hardening", N=5)
        model = {0: "lattice", 1: "order1", 2: "order2", 3: "order2"}[code]
        terms = "derived" if code == kernels.MODEL_ORDER2_DERIVED else "paper"
        assert kernels.pack_parameters(model, [c], terms).shape == (1, n, 5)


def test_source_digest_covers_every_inlined_kernel():
    names = {p.name for p in kernels.KERNEL_SOURCES}
    assert names == {"kernels.py", "compiled.py", "lattice_terms.py", "lanes.py"}
    assert len(kernels.source_digest()) == 64
