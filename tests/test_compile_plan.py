"""The compile plan of the lane loop (solvers/compile_plan.py): current, exact, harmless when stale."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from numba.core import types as nbt

from duffing_lattice.solvers import compile_plan as cp
from duffing_lattice.solvers import compile_plan_generated as plan

GENERATED = Path(cp.__file__).with_name("compile_plan_generated.py")

COLD_WITH_PLAN = """
import json
from numba.core import event
from duffing_lattice.cases import preset
from duffing_lattice.solvers import compile_plan as cp
from duffing_lattice.solvers import compile_plan_generated as plan
from duffing_lattice.solvers.batched import integrate_batch
import importlib
stack, nested, applied = [], [], []
real = cp.precompile
cp.precompile = lambda sig: applied.append(real(sig)) or applied[-1]
class L(event.Listener):
    def on_start(self, ev):
        stack.append(ev.data["dispatcher"].py_func)
    def on_end(self, ev):
        py = stack.pop()
        if py.__module__.startswith("duffing_lattice.") and any(s.__qualname__.startswith("_run_lanes") for s in stack):
            nested.append(py.__qualname__)
event.register("numba:compile", L())
chain = preset("paper-hardening").replace(N=5, mu=0.0)
integrate_batch("lattice", [chain], "rest", 1.0, workers=1)
integrate_batch("order2", [chain], "rest", 1.0, steady=True, workers=1, terms="derived")
overloads = {f"{m}.{n}": len(getattr(importlib.import_module(m), n).overloads) for m, n, _ in plan.HELPERS}
print(json.dumps({"nested": nested, "applied": applied, "overloads": overloads}))
"""


# The plan is recorded with one numba; with another it is not applied, and these two say so.
same_numba = pytest.mark.skipif(cp.numba_version() != plan.NUMBA_VERSION,
                                reason=f"the plan was recorded with numba {plan.NUMBA_VERSION}, this is "
                                       f"{cp.numba_version()}: run python -m duffing_lattice.solvers.compile_plan --write")


@same_numba
def test_the_committed_plan_is_the_one_a_cold_compile_records():
    """Regenerates the plan (a cold compile in a fresh interpreter) and compares the text."""
    recorded = cp.record_cold()
    assert recorded["skipped"] == [], recorded["skipped"]
    assert cp.render(recorded) == GENERATED.read_text(), (
        "the lane loop's compile plan is stale: run python -m duffing_lattice.solvers.compile_plan --write")
    assert GENERATED.read_text().splitlines()[0] == cp.HEADER


@same_numba
def test_a_cold_compile_with_the_plan_compiles_no_helper_inside_the_loop_and_none_twice(tmp_path):
    """With the plan, every helper is compiled beforehand for exactly the types the loop asks for:
    none is compiled inside the loop's typing, each has one compiled signature, and the order-2
    run finds the same loop (the plan was applied once, to all of its helpers)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", COLD_WITH_PLAN], env=env, check=True, capture_output=True,
                         text=True).stdout
    got = json.loads(out.strip().splitlines()[-1])
    assert got["nested"] == []
    assert got["applied"] == [len(plan.HELPERS)]
    assert set(got["overloads"].values()) == {1}, got["overloads"]


def _signature():
    arr2 = nbt.Array(nbt.float64, 2, "C")
    inner = nbt.Tuple((nbt.Array(nbt.int64, 1, "C"), arr2))
    return nbt.boolean(arr2, nbt.Tuple((nbt.float64, inner)), nbt.int64)


def test_specs_name_the_place_of_a_type_in_the_loop_signature_and_resolve_back():
    sig = _signature()
    ro = nbt.Array(nbt.float64, 1, "C", readonly=True)
    types_ = [nbt.Array(nbt.float64, 2, "C"), nbt.Array(nbt.int64, 1, "C"), nbt.int64, nbt.float64, ro, sig.args[1]]
    specs = [cp._spec(t, sig.args) for t in types_]
    assert specs == [[0], [1, 1, 0], "int64", "float64", ["readonly array", "float64", 1, "C"], [1]]
    assert [cp._resolve(s, sig.args) for s in specs] == types_
    assert cp._spec(nbt.Array(nbt.float32, 3, "F"), sig.args) is None       # nowhere in the signature


def test_the_plan_applies_only_to_its_signature_and_a_bad_entry_is_left_to_numba(monkeypatch):
    """Another loop signature, or the plan disabled: nothing is compiled. An entry whose types do
    not type-check, or whose function is gone (a stale plan), is skipped, not raised: the loop's
    own typing compiles what it needs and reports a real error itself."""
    sig = _signature()
    calls = []

    class Helper:
        def compile(self, args):
            calls.append(args)

    module = type(sys)("fake_helpers")
    module.ok = Helper()
    monkeypatch.setitem(sys.modules, "fake_helpers", module)
    monkeypatch.setattr(plan, "HELPERS", (("fake_helpers", "ok", ((0,), "int64")),
                                          ("fake_helpers", "renamed", ("int64",)),
                                          ("duffing_lattice.solvers.stepper", "combine", ("int64",) * 10)))
    monkeypatch.setattr(plan, "LOOP_SIGNATURE", "0" * 16)
    monkeypatch.setattr(plan, "NUMBA_VERSION", cp.numba_version())
    assert cp.precompile(sig) == 0 and calls == []
    monkeypatch.setattr(plan, "LOOP_SIGNATURE", cp.signature_digest(sig))
    monkeypatch.setattr(plan, "NUMBA_VERSION", "0.0.0")                  # another numba's plan
    assert cp.precompile(sig) == 0 and calls == []
    monkeypatch.setattr(plan, "NUMBA_VERSION", cp.numba_version())
    from duffing_lattice.solvers import stepper

    before = len(stepper.combine.overloads)
    assert cp.precompile(sig) == 1
    assert calls == [(sig.args[0], nbt.int64)] and len(stepper.combine.overloads) == before
    monkeypatch.setattr(cp, "ENABLED", False)
    assert cp.precompile(sig) == 0 and len(calls) == 1


def test_the_module_prints_the_plan_it_records(monkeypatch, capsys):
    import ast

    monkeypatch.setattr(cp, "record_cold", lambda: {"loop_signature": "ab" * 8, "skipped": [], "numba": "9.9",
                                                    "helpers": [["m", "f", [[1, 2], "int64"]]]})
    assert cp.main([]) == 0
    text = capsys.readouterr().out
    assert text.splitlines()[0] == cp.HEADER and "('m', 'f', ((1, 2), 'int64'))," in text
    values = {}
    for node in ast.parse(text).body:           # valid Python whose values are plain literals
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            target = node.targets[0] if isinstance(node, ast.Assign) else node.target
            values[target.id] = ast.literal_eval(node.value)
    assert values == {"LOOP_SIGNATURE": "ab" * 8, "NUMBA_VERSION": "9.9", "HELPERS": (("m", "f", ((1, 2), "int64")),),
                      "SKIPPED": ()}
