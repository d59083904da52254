"""The package's layers hold: imports only go downward (earlier), and there is no import cycle.

Every module of ``src/duffing_lattice`` is parsed (``ast``), and every import is read, including
the lazy ones inside functions. The layer order (README, COMMON.md):

    errors, status, defaults, provenance -> params -> cases, config -> equations -> derive ->
    solvers -> analysis -> store -> studies -> execution, executors, dask_executor -> plots, report -> cli

and the package root (the public API) and ``__main__`` above all: nothing inside the package
imports the root. Within a layer, imports are free as long as the module graph has no cycle.
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
ROOT = "duffing_lattice"

LAYERS = [
    {"errors", "status", "defaults", "provenance", "atomic", "jit"},
    {"params"},
    {"cases", "config"},
    {"equations"},
    {"derive"},
    {"solvers"},
    {"analysis"},
    {"store"},
    {"studies"},
    {"execution", "executors", "dask_executor"},
    {"plots", "report"},
    {"cli"},
    {"__init__", "__main__"},      # the root package (the public API) and the entry point
]

#: Known violations on this branch, each with why it is there and who removes it. An entry that no
#: longer occurs fails the test: delete it.
ALLOWED: dict[tuple[str, str], str] = {
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted((SRC / ROOT).rglob("*.py"))}


def _resolve(importer: str, is_package: bool, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = importer.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """Modules of the package that ``name`` imports (anywhere in the file, lazy imports included)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_package = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = _resolve(name, is_package, node)
            # ``from pkg import sub`` imports the submodule pkg.sub; ``from pkg import attr`` reads pkg
            subs = [f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in modules]
            targets = subs + ([mod] if len(subs) < len(node.names) else [])
        for t in targets:
            if t == ROOT or t.startswith(ROOT + "."):
                # the nearest enclosing module that exists (``pkg.mod.attr`` -> pkg.mod)
                while t not in modules and "." in t:
                    t = t.rsplit(".", 1)[0]
                # a module's own packages are initialised before it: not a dependency (the root is:
                # nothing inside the package may import it)
                if t != name and (t == ROOT or not name.startswith(t + ".")):
                    out.add(t)
    return out


def _layer(module: str) -> int:
    parts = module.split(".")
    key = "__init__" if len(parts) == 1 else parts[1]
    if module == f"{ROOT}.__main__":
        key = "__main__"
    for i, layer in enumerate(LAYERS):
        if key in layer:
            return i
    raise AssertionError(f"module {module} is in no layer: add it to LAYERS in tests/test_layers.py")


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    modules = _modules()
    g = {name: _imports(name, path, modules) for name, path in modules.items()}
    # Importing a.b.c runs the packages a.b first (not the root, which imports everything by design).
    for name in list(g):
        for dep in list(g[name]):
            parts = dep.split(".")
            for k in range(2, len(parts)):
                parent = ".".join(parts[:k])
                if parent in g and parent != name and not name.startswith(parent + "."):
                    g[name].add(parent)
    return g


def test_every_module_has_a_layer(graph):
    for name in graph:
        _layer(name)


def test_imports_only_go_down(graph):
    bad = []
    for name, deps in graph.items():
        for dep in deps:
            if _layer(dep) > _layer(name) and (name, dep) not in ALLOWED:
                bad.append(f"{name} imports {dep} (layer {_layer(name)} -> {_layer(dep)})")
    assert not bad, "imports that go up a layer:\n" + "\n".join(sorted(bad))


def test_no_import_cycle(graph):
    g = {n: {d for d in deps if (n, d) not in ALLOWED} for n, deps in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(n: str) -> None:
        state[n] = 1
        stack.append(n)
        for d in sorted(g.get(n, ())):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[n] = 2

    for n in sorted(g):
        if n not in state:
            visit(n)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_algebraic_solvers_do_not_call_the_time_domain_api(graph):
    # continuation and Newton sit below the API: they take their start from the integrator.
    for low in ("duffing_lattice.solvers.continuation", "duffing_lattice.solvers.newton"):
        assert not graph[low] & {"duffing_lattice.solvers.run", "duffing_lattice"}, low


def test_the_allowlist_is_not_stale(graph):
    stale = [f"{a} -> {b}: {why}" for (a, b), why in ALLOWED.items() if b not in graph.get(a, set())]
    assert not stale, "fixed violations still allowed (delete them from ALLOWED):\n" + "\n".join(stale)


def test_the_walker_sees_lazy_and_relative_imports(tmp_path):
    # The test can fail: a lazy upward import inside a function is found.
    modules = {"duffing_lattice.solvers.x": tmp_path / "x.py", "duffing_lattice.solvers.run": tmp_path / "r.py",
               "duffing_lattice.studies": tmp_path / "s.py", "duffing_lattice": tmp_path / "i.py"}
    src = tmp_path / "x.py"
    src.write_text("def f():\n    from ..studies import common\n    from .run import simulate\n"
                   "    from .. import __version__\n")
    deps = _imports("duffing_lattice.solvers.x", src, modules)
    assert deps == {"duffing_lattice.studies", "duffing_lattice.solvers.run", "duffing_lattice"}
    assert _layer("duffing_lattice.studies") > _layer("duffing_lattice.solvers.x")
