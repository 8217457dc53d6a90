"""The import graph of the package: no cycles, and no module imports from a higher layer.

The graph is read with ``ast`` from every ``spraysolver/**/*.py``: every ``import`` and
``from ... import`` statement, at module level or inside a function (a function-local import
is still a dependency, only a later one). Imports under ``if TYPE_CHECKING:`` are left out:
they never run. ``from spraysolver.a import b`` is an edge to ``spraysolver.a.b`` when that is
a module, else to ``spraysolver.a``.

Layers, lowest first; a module may import from its own layer or a lower one only:

0. ``spraysolver`` (the version) and ``registry``: the contract of the model families.
1. ``jit``, ``vecmath``, ``grid``, the registries ``<package>.models``, the air and the fuel
   data (``materials.air``, ``materials.fuel_library``) and ``spray.scaling`` (the parcel
   rule's arithmetic): no kernel in them, so that the case schema above them loads no numba.
2. ``materials`` (the fuels' property kernels and the film rules, used by both phases).
3. ``gas`` (the finite-volume solver and its kernels).
4. ``spray`` (parcels, injection and the droplet models; they read the gas state).
5. ``coupling`` (gas <-> parcels).
6. ``case`` (schema < errors < rules < load < build, docs).
7. ``output``, ``checkpoint``, ``dirlock``, ``outdir`` (files of a run), and
   ``analysis.outputs``, the names of the files of a set, which the writer takes from the
   readers' side (it imports nothing of the package).
8. ``simulation`` (the state and the step).
9. ``run`` (the run loop and its handlers).
10. ``campaign``, ``analysis``, ``baselines``, ``bench``, ``example`` (the shipped cases).
11. ``cli``, ``__main__``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import spraysolver

PACKAGE = Path(spraysolver.__file__).resolve().parent

LAYERS: tuple[tuple[str, ...], ...] = (
    ("spraysolver", "registry"),
    (
        "jit",
        "threads",
        "vecmath",
        "grid",
        "gas.models",
        "spray.models",
        "coupling.models",
        "materials.air",
        "materials.fuel_library",
        "spray.scaling",
        "signing",
        "startup",
    ),
    ("materials",),
    ("gas",),
    ("spray",),
    ("coupling",),
    ("case",),
    ("output", "checkpoint", "dirlock", "outdir", "analysis.outputs"),
    ("simulation",),
    ("run", "restore_checks"),
    ("campaign", "analysis", "baselines", "bench", "example"),
    ("cli", "__main__"),
)
KERNEL_LAYERS = (2, 5)
"""The layers that hold numba kernels: ``materials``, ``gas``, ``spray``, ``coupling``."""


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in PACKAGE.rglob("*.py")}


def _type_checking_lines(tree: ast.Module) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                lines.update(range(child.lineno, child.end_lineno + 1))
    return lines


def _imports(name: str, path: Path) -> set[str]:
    """The package modules ``name`` imports (anywhere in the file but TYPE_CHECKING blocks)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = _type_checking_lines(tree)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skip:
            continue
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(
                    package.split(".")[: len(package.split(".")) - node.level + 1]
                    + ([base] if base else [])
                )
            targets = [
                f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names
            ]
        else:
            continue
        out.update(t for t in targets if t in MODULES and t != name)
    return out


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def layer_of(module: str) -> int:
    """The layer of a module: the longest entry of ``LAYERS`` it is or lies under."""
    relative = module.removeprefix("spraysolver").removeprefix(".") or "spraysolver"
    best, found = -1, None
    for level, names in enumerate(LAYERS):
        for entry in names:
            if relative == entry or relative.startswith(entry + "."):
                if len(entry) > best:
                    best, found = len(entry), level
    assert found is not None, f"{module} is in no layer of LAYERS"
    return found


def test_every_module_has_a_layer():
    for module in MODULES:
        layer_of(module)


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every edge of ``graph`` from a module to one of a higher layer, in words."""
    return sorted(
        f"{a} (layer {layer_of(a)}) imports {b} (layer {layer_of(b)})"
        for a, targets in graph.items()
        for b in targets
        if layer_of(b) > layer_of(a)
    )


def test_no_upward_imports():
    upward = upward_imports(GRAPH)
    assert not upward, "\n".join(upward)


def test_gas_and_spray_are_separate_layers_above_the_materials():
    materials, gas, spray = (layer_of(f"spraysolver.{m}") for m in ("materials", "gas", "spray"))
    assert materials < gas < spray
    assert (
        layer_of("spraysolver.simulation")
        < layer_of("spraysolver.run")
        < layer_of("spraysolver.cli")
    )
    # the film rules the gas transport uses are materials, not spray
    assert "spraysolver.materials.film" in GRAPH["spraysolver.gas.transport"]
    assert not [m for m in GRAPH["spraysolver.gas.transport"] if m.startswith("spraysolver.spray")]


def test_an_arrow_back_up_is_found():
    """The check itself: a gas module importing a spray module would be reported."""
    graph = {"spraysolver.gas.transport": {"spraysolver.spray.droplet"}}
    assert upward_imports(graph) == [
        "spraysolver.gas.transport (layer 3) imports spraysolver.spray.droplet (layer 4)"
    ]


def _cycles() -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(GRAPH[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles():
    cycles = _cycles()
    assert not cycles, cycles


def test_the_graph_sees_function_local_imports():
    # cli imports the simulation only inside its verbs: still an edge
    assert "spraysolver.simulation" in GRAPH["spraysolver.cli"]
    assert "spraysolver.case.build" in GRAPH["spraysolver.simulation"]


def test_registries_and_the_case_schema_import_no_kernel():
    """What ``spraysolver validate`` loads reaches no module of the kernel layers
    (``materials`` to ``coupling``), except through ``case.build``."""
    seen, todo = set(), ["spraysolver.case.load"]
    while todo:
        module = todo.pop()
        if module in seen or module == "spraysolver.case.build":
            continue
        seen.add(module)
        todo.extend(GRAPH[module])
    low, high = KERNEL_LAYERS
    kernels = sorted(m for m in seen if low <= layer_of(m) <= high)
    assert not kernels, kernels
