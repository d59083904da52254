"""The order in which a first run compiles the lane loop's helpers: leaf first, each on its own.

Numba compiles a function that the lane loop calls (``combine``, ``error_sums``, the window's
``_lattice_max`` ...) while it types the loop, nested in the loop's own compilation, deep in
Python's stack. There the twenty helpers cost 2-5 s more than compiled alone beforehand, leaf
first, with the argument types the loop gives them (README, "Speed", 2026-12-22 afternoon: the
bench's first call 20.0-20.8 s against 23.2-24.1 s, three alternating pairs), mostly because
CPython 3.11 frees and maps again a chunk of its frame stack whenever a hot call crosses a chunk's
edge (295 000 mmap calls in that first call, 2 000-3 000 with the plan). Those types cannot be
known without typing the loop, so they are recorded from a cold compile into
:mod:`.compile_plan_generated` and replayed by :func:`precompile` before the loop is compiled.

A recorded argument type is written as the place where the same type sits in the loop's own
signature (a path into its argument tuples), as a scalar type's name, or as a readonly array's
description, so that the plan holds no pickled numba object. It is replayed only for the loop
signature it was recorded for (:data:`.compile_plan_generated.LOOP_SIGNATURE`, a digest of the
signature's text) and numba version (:data:`.compile_plan_generated.NUMBA_VERSION`: another
numba may type or order things otherwise, so it gets no plan) and changes nothing but the order
of compilation: each helper is compiled for
the types the loop then asks for, and found compiled. tests/test_compile_plan.py records the plan
again from an empty cache and compares it with the committed one, and checks that a cold compile
with it compiles no helper inside the loop and none twice.

``python -m duffing_lattice.solvers.compile_plan`` records it (a cold compile in a subprocess with
an empty numba cache) and prints the module; ``--write`` writes it.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

#: Set False to compile as numba does unaided (the recording itself runs so).
ENABLED = True

#: Argument spec: a path into the loop's signature (a list of indices), a scalar type's name, or
#: ``["readonly array", dtype, ndim, layout]``.
Spec = Any


def signature_digest(signature: Any) -> str:
    """The digest the plan is keyed by: SHA-256 of the loop signature's text, 16 hex digits."""
    return hashlib.sha256(str(signature).encode()).hexdigest()[:16]


def numba_version() -> str:
    """The installed numba's version (the plan is kept per version)."""
    import numba

    return str(numba.__version__)


def _resolve(spec: Spec, loop_args: tuple[Any, ...]) -> Any:
    from numba.core import types as nbt

    if isinstance(spec, str):
        return getattr(nbt, spec)
    if spec and spec[0] == "readonly array":
        return nbt.Array(getattr(nbt, spec[1]), int(spec[2]), spec[3], readonly=True)
    t = loop_args[spec[0]]
    for i in spec[1:]:
        t = t.types[i]
    return t


def precompile(signature: Any) -> int:
    """Compile (or load from the cache) the planned helpers of the loop of this numba signature,
    leaf first, each for its recorded argument types; nothing when the plan was recorded for
    another signature or :data:`ENABLED` is False. Returns how many were compiled or loaded."""
    if not ENABLED:
        return 0
    from numba.core.errors import NumbaError

    from . import compile_plan_generated as plan

    if signature_digest(signature) != plan.LOOP_SIGNATURE or numba_version() != plan.NUMBA_VERSION:
        return 0
    done = 0
    for module, name, specs in plan.HELPERS:
        dispatcher = getattr(importlib.import_module(module), name, None)
        if dispatcher is None:      # renamed since the plan was recorded (the test flags it)
            continue
        try:
            dispatcher.compile(tuple(_resolve(s, signature.args) for s in specs))
        except NumbaError:
            # Only an order of compilation is at stake: the loop's own typing compiles the
            # helper for the types it needs, and reports a real typing error itself.
            continue
        done += 1
    return done


def _spec(t: Any, loop_args: tuple[Any, ...]) -> Spec | None:
    from numba.core import types as nbt

    if isinstance(t, (nbt.Integer, nbt.Float, nbt.Boolean)) and getattr(nbt, str(t), None) == t:
        return str(t)
    todo: list[tuple[list[int], Any]] = [([i], a) for i, a in enumerate(loop_args)]
    while todo:
        path, a = todo.pop(0)
        if a == t:
            return path
        if isinstance(a, nbt.BaseTuple):
            members: Any = a        # numba carries no annotations
            todo += [(path + [j], x) for j, x in enumerate(members.types)]
    if isinstance(t, nbt.Array) and not t.mutable and t.aligned:
        return ["readonly array", str(t.dtype), t.ndim, t.layout]
    return None


def record(trigger: Callable[[], None]) -> dict[str, Any]:
    """Run ``trigger`` (a call that compiles the lane loop once; the cache must be empty and
    :data:`ENABLED` False) and return the plan: the loop signature's digest and, in the order their
    compilation ended (leaf first), the package's helpers compiled inside the loop with their
    argument specs; ``skipped`` lists those with a type the specs cannot express."""
    from numba.core import event as numba_event

    event: Any = numba_event        # numba carries no annotations
    stack: list[Any] = []
    nested: list[tuple[str, str, tuple[Any, ...]]] = []
    loops: list[tuple[Any, ...]] = []

    class Listener(numba_event.Listener):
        def on_start(self, ev: Any) -> None:
            stack.append(ev.data["dispatcher"].py_func)

        def on_end(self, ev: Any) -> None:
            py = stack.pop()
            if py.__qualname__.startswith("_run_lanes"):
                loops.append(ev.data["args"])
            elif any(s.__qualname__.startswith("_run_lanes") for s in stack):
                nested.append((py.__module__, py.__qualname__, ev.data["args"]))

    listener = Listener()
    event.register("numba:compile", listener)
    try:
        trigger()
    finally:
        event.unregister("numba:compile", listener)
    if len(loops) != 1:
        raise RuntimeError(f"expected one cold compile of the lane loop, saw {len(loops)} (is the cache empty?)")
    from numba.core import types as nbt

    loop_args = loops[0]
    # the digest of the signature as Integrator.loop builds it (boolean return)
    digest = signature_digest(nbt.boolean(*loop_args))
    helpers, skipped = [], []
    for module, name, args in nested:
        if not module.startswith("duffing_lattice."):
            continue                                 # numba's own overloads (max, min, int)
        specs = [_spec(a, loop_args) for a in args]
        if any(s is None for s in specs):
            skipped.append(f"{module}.{name}")
        else:
            helpers.append([module, name, specs])
    return {"loop_signature": digest, "numba": numba_version(), "helpers": helpers, "skipped": skipped}


HEADER = "# GENERATED by `python -m duffing_lattice.solvers.compile_plan --write` from a cold compile; do not edit."


def render(plan: dict[str, Any]) -> str:
    """The text of :mod:`.compile_plan_generated` for a recorded plan."""
    lines = [HEADER,
             '"""The lane loop\'s helpers in the order a cold compile finished them, with their argument specs',
             '(see :mod:`duffing_lattice.solvers.compile_plan`)."""',
             "",
             "#: Digest of the loop signature the plan was recorded for.",
             f"LOOP_SIGNATURE = {plan['loop_signature']!r}",
             "",
             "#: The numba it was recorded with (another gets no plan).",
             f"NUMBA_VERSION = {plan['numba']!r}",
             "",
             "#: (module, function, argument specs), leaf first.",
             "HELPERS: tuple[tuple[str, str, tuple[object, ...]], ...] = ("]
    for module, name, specs in plan["helpers"]:
        lines.append(f"    ({module!r}, {name!r}, {tuple(_tupled(s) for s in specs)!r}),")
    lines.append(")")
    lines.append("")
    lines.append("#: Compiled inside the loop with a type no spec expresses (left to numba).")
    lines.append(f"SKIPPED: tuple[str, ...] = {tuple(plan['skipped'])!r}")
    return "\n".join(lines) + "\n"


def _tupled(spec: Spec) -> Spec:
    return tuple(spec) if isinstance(spec, list) else spec


#: The program :func:`record_cold` runs: one tiny lattice run, which compiles the loop (one loop
#: serves every model; the signature is the same for the amplitude equations).
RECORDING = """
import json
import duffing_lattice.solvers.compile_plan as cp
from duffing_lattice.cases import preset
from duffing_lattice.solvers.batched import integrate_batch
cp.ENABLED = False
chain = preset("paper-hardening").replace(N=5, mu=0.0)
print(json.dumps(cp.record(lambda: integrate_batch("lattice", [chain], "rest", 1.0, workers=1))))
"""


def record_cold() -> dict[str, Any]:
    """:func:`record` in a fresh interpreter with an empty numba cache (its JSON on stdout)."""
    code = RECORDING
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
    plan: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return plan


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = render(record_cold())
    if "--write" in argv:
        from ..atomic import write_text

        write_text(Path(__file__).with_name("compile_plan_generated.py"), text)
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
