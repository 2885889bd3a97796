"""The package's import graph: layers that import only downward, no cycles, imports at module top.

Walks every module of ``lipmjax`` with ``ast`` (imports inside functions and under
``TYPE_CHECKING`` included: they are arrows of the graph too) and fails on a cycle, on an import
from a lower layer to a higher one or between two sibling layers, on a module that belongs to no
layer, and on an import of the package inside a function outside the places that defer one on
purpose (:data:`DEFERRED`). CONTRIBUTING.md ("Layers") describes the layers.
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "lipmjax"

# layer -> rank: a module may import its own layer and layers of a lower rank; two layers of
# the same rank are siblings that never import each other
LAYERS = {
    "runtime": 0,    # environment variables, XLA flags, the exported-program cache
    "core": 1,       # the paper's equations and the shared stages of a tick, pure JAX
    "methods": 2,    # the stepping methods, one plug-in module each
    "backends": 3,   # point mass, the one-kernel engine, the rigid body (MJX)
    "scenarios": 4,  # push axes, grid, jitter, the config schemas
    "io": 5,         # the host boundary: tables, columns, saved folders
    "sweep": 6,      # plan, program, references, store, run, boundary, limits, gap, report data
    "viz": 6,        # matplotlib (never imports sweep; sweep never imports it)
    "tune": 7,       # gain tuning on top of the sweep machinery
    "figures": 8,    # the paper's figures: data and drawing
    "explore": 8,    # the browser explorer
    "app": 9,        # the command line
}
# modules outside the layer folders, by layer
TOP = {"lipmjax": "runtime", "lipmjax.__main__": "app", "lipmjax.figures.__main__": "app"}

# where an import of the package inside a function is on purpose, and why
DEFERRED = {
    # the commands import JAX and the sweep machinery when they run, so that `lipmjax --help`,
    # the input checks and the first stage line answer before JAX starts (docs/sweeps.md)
    "lipmjax.app.": "the command line defers heavy imports until a command runs",
    "lipmjax.__main__": "the command line defers heavy imports until a command runs",
    "lipmjax.figures.__main__": "the command line defers heavy imports until a command runs",
    # the drawing processes import matplotlib in the worker, never in the sweep's process
    "lipmjax.viz.figure_pool": "matplotlib is imported in the drawing processes only",
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def layer_of(module: str) -> str:
    if module in TOP:
        return TOP[module]
    return module.split(".")[1]


def _target(module: str, node: ast.ImportFrom | ast.Import) -> list[str]:
    """The package modules one import statement imports (a name imported from a package that
    is itself a module counts as that module)."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:
            pkg = module.split(".")
            if MODULES[module].name != "__init__.py":
                pkg = pkg[:-1]
            base = ".".join(pkg[:len(pkg) - node.level + 1] + ([base] if base else []))
        names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
    out = []
    for name in names:
        while name and name not in MODULES:
            name = name.rpartition(".")[0]
        if name:
            out.append(name)
    return out


def _graph() -> tuple[dict[str, set[str]], list[tuple[str, str, int]]]:
    """The import graph (module -> imported package modules) and the imports of the package
    inside functions (module, imported module, line)."""
    edges: dict[str, set[str]] = defaultdict(set)
    inside: list[tuple[str, str, int]] = []
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(), str(path))
        parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            for target in _target(module, node):
                if target == module:
                    continue
                edges[module].add(target)
                up = parents.get(node)
                while up is not None and not isinstance(up, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    up = parents.get(up)
                if up is not None:
                    inside.append((module, target, node.lineno))
    return edges, inside


EDGES, INSIDE = _graph()


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(set(edges) | {w for ws in edges.values() for w in ws}):
        if v not in index:
            visit(v)
    return found


def test_every_module_is_in_a_layer():
    unknown = sorted(m for m in MODULES if layer_of(m) not in LAYERS)
    assert not unknown, f"modules in no layer (add the folder to LAYERS): {unknown}"


def test_no_import_cycles():
    assert _cycles(EDGES) == []


def test_arrows_only_point_down():
    wrong = []
    for a, targets in sorted(EDGES.items()):
        for b in sorted(targets):
            la, lb = layer_of(a), layer_of(b)
            if la != lb and LAYERS[lb] >= LAYERS[la]:
                kind = "sibling" if LAYERS[lb] == LAYERS[la] else "up"
                wrong.append(f"{a} ({la}) -> {b} ({lb}): {kind}")
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_imports_at_module_top():
    hidden = [f"{m}:{line} imports {t}" for m, t, line in INSIDE
              if not any(m == k or (k.endswith(".") and m.startswith(k)) for k in DEFERRED)]
    assert not hidden, "imports of the package inside functions:\n" + "\n".join(hidden)


def test_the_walk_sees_what_it_must():
    """The checks above fail where they must: the graph holds the known arrows, and a cycle,
    an upward arrow and a deferred import are found in a made-up graph."""
    assert "lipmjax.core.dynamics" in EDGES["lipmjax.core.controller"]
    assert "lipmjax.sweep.runner" in EDGES["lipmjax.app.sweep_cli"]
    assert any(m.startswith("lipmjax.app.") for m, _, _ in INSIDE)  # the CLI defers on purpose
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert LAYERS[layer_of("lipmjax.core.params")] < LAYERS[layer_of("lipmjax.methods.proposed")]
    assert layer_of("lipmjax.figures.__main__") == "app"


@pytest.mark.parametrize("module,absent", [
    ("lipmjax.viz.plotting", "jax"),  # the drawing processes never import JAX
    ("lipmjax.app.entry", "jax"),  # the first stage line comes before JAX
    ("lipmjax.backends.point_mass", "mujoco"),  # the point mass never imports MuJoCo
    ("lipmjax.sweep.runner", "mujoco"),  # nor does a point-mass sweep
])
def test_heavy_imports_stay_out(module, absent):
    import subprocess

    code = f"import sys, {module}; assert {absent!r} not in sys.modules, sorted(sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
