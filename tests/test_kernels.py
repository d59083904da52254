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
    # every generated kernel uses exactly the scratch rows it declares (numba checks no bounds), and
    # the integrator allocates the largest of them
    import inspect
    import re
    for kname in compiled.SCRATCH_ROWS:
        for suffix in ("_rhs", "_rhs_one_lane"):
            src = inspect.getsource(getattr(compiled, kname + suffix).py_func)
            s_rows = {int(r) for r in re.findall(r"\bS\[(\d+), ", src)}
            w_rows = {int(r) for r in re.findall(r"\bwork\[(\d+)\]", src)}
            assert s_rows == set(range(compiled.SCRATCH_ROWS[kname])), (kname, sorted(s_rows))
            assert w_rows == set(range(compiled.WORK_ROWS[kname])), (kname, sorted(w_rows))
    from duffing_lattice.equations import lattice_terms
    src = inspect.getsource(lattice_terms.lattice_rhs.py_func)
    assert {int(r) for r in re.findall(r"\bwork\[(\d+)\]", src)} == set(range(lattice_terms.WORK_ROWS))
    assert kernels.N_SCRATCH == max(compiled.SCRATCH_ROWS.values())
    assert kernels.N_WORK == max(*compiled.WORK_ROWS.values(), lattice_terms.WORK_ROWS)
    for code, n in kernels.N_PAR.items():
        c = dl.preset("paper-hardening", N=5)
        model = {0: "lattice", 1: "order1", 2: "order2", 3: "order2"}[code]
        terms = "derived" if code == kernels.MODEL_ORDER2_DERIVED else "paper"
        assert kernels.pack_parameters(model, [c], terms).shape == (1, n, 5)


def test_source_digest_covers_every_inlined_kernel():
    names = {p.name for p in kernels.KERNEL_SOURCES}
    assert names == {"kernels.py", "compiled.py", "lattice_terms.py", "lanes.py"}
    assert len(kernels.source_digest()) == 64


def test_check_batch_names_every_shared_field_that_differs():
    """kernels.check_batch: chains that differ only in eps, Theta or per-site arrays share a batch;
    a difference in a shared field (one pass over shared_key, then the fields by name) is named."""
    import pytest

    from duffing_lattice.errors import ParameterError

    c = dl.preset("paper-hardening")
    ok = [c, c.replace(Theta=c.Theta * 1.001, mu=c.mu * 0.9), c.replace(eps=c.eps * 2)]
    assert kernels.check_batch(ok, "order2") is ok[0]
    assert kernels.shared_key(ok[1]) == kernels.shared_key(c)
    bad = [c, c.replace(boundary="periodic"), c.replace(chi_l=(c.chi_l[0] * 2,) + tuple(c.chi_l[1:]))]
    with pytest.raises(ParameterError) as info:
        kernels.check_batch(bad, "order2")
    fields = [name for name, _ in info.value.problems]
    assert fields == ["chi_l", "boundary"]
    assert "chains [2] differ" in str(info.value) and "chains [1] differ" in str(info.value)
