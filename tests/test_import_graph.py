"""The import graph of ratmotion: acyclic, and pointing one way (motions <- geometry <- planning).

Every ``import`` and ``from ... import`` of every module is read with :mod:`ast`, those inside
functions and classes included, and resolved to the ratmotion modules it names (relative
imports resolved against the importing package; ``from PACKAGE import NAME`` names the
submodule ``PACKAGE.NAME`` when there is one).  Only the source is read: no module is imported.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: package name -> source folder (as pyproject's package-dir maps them)
PACKAGES = {
    "ratmotion": ROOT / "ratmotion",
    "ratmotion.motions": ROOT / "motions",
    "ratmotion.geometry": ROOT / "geometry",
    "ratmotion.planning": ROOT / "planning",
}
#: subpackages in layer order: a module may import its own layer and those before it
LAYERS = ("ratmotion.motions", "ratmotion.geometry", "ratmotion.planning")


def modules() -> dict[str, Path]:
    """Module name -> source file of every ratmotion module."""
    out = {}
    for package, folder in PACKAGES.items():
        for path in sorted(folder.glob("*.py")):
            out[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
    return out


def imported_names(name: str, path: Path, known: set[str]) -> set[str]:
    """The ratmotion modules that module ``name`` (source ``path``) imports anywhere in it."""
    package = name if path.stem == "__init__" else name.rpartition(".")[0]
    out: set[str] = set()

    def add(target: str) -> None:
        while target and target not in known:  # ratmotion.x.y.NAME -> the module holding it
            target = target.rpartition(".")[0]
        if target and target != name:
            out.add(target)

    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("ratmotion"):
                    add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if not source.startswith("ratmotion"):
                continue
            for alias in node.names:
                sub = f"{source}.{alias.name}"
                add(sub if sub in known else source)
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the ratmotion modules it imports."""
    mods = modules()
    known = set(mods)
    return {name: imported_names(name, path, known) for name, path in mods.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of modules (first repeated last), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_reader_sees_imports_inside_functions_and_relative_ones():
    graph = import_graph()
    # cmd_batch imports batch inside its run function only
    assert "ratmotion.planning.batch" in graph["ratmotion.planning.cmd_batch"]
    # motions.interpolate imports .errors relatively
    assert "ratmotion.motions.errors" in graph["ratmotion.motions.interpolate"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize("layer", LAYERS)
def test_imports_point_one_way(layer):
    later = LAYERS[LAYERS.index(layer) + 1:]
    wrong = sorted((m, t) for m, ts in import_graph().items()
                   if m == layer or m.startswith(layer + ".")
                   for t in ts if any(t == p or t.startswith(p + ".") for p in later))
    assert not wrong, f"{layer} imports a later layer: {wrong}"


def test_batch_imports_no_command_module():
    graph = import_graph()
    for module in ("ratmotion.planning.batch", "ratmotion.planning.rows",
                   "ratmotion.planning.results"):
        commands = sorted(t for t in graph.get(module, ()) if t.startswith("ratmotion.planning.cmd_"))
        assert not commands, f"{module} imports {commands}"
