"""The import graph of ratmotion: acyclic, and pointing one way.

The layers, each importing only itself and those before it::

    ratmotion (root: errors, field readers) <- motions <- geometry <- planning <- pictures <- cli

and inside planning: scene <- (planner, tasks) <- batch, with ``planning.spaces`` beside the
scene package.  Every ``import`` and ``from ... import`` of every module is read with
:mod:`ast`, those inside functions and classes included, and resolved to the ratmotion modules
it names (relative imports resolved against the importing package; ``from PACKAGE import NAME``
names the submodule ``PACKAGE.NAME`` when there is one).  Entry points that no import
statement shows count too: a string constant that is a module's dotted name (``python -m
ratmotion.cli``, ``importlib.import_module("...")``) and Python code in a string (``python -c
"from ratmotion... import ..."``).  Only the source is read: no module is imported.
"""

from __future__ import annotations

import ast
import functools
import re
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
#: layers in order: a module may import its own layer and those before it
LAYERS = ("ratmotion.errors", "ratmotion.motions", "ratmotion.geometry", "ratmotion.planning",
          "ratmotion.pictures", "ratmotion.cli")
#: the subsystems inside planning, in order (``spaces`` may use every one but batch)
PLANNING_LAYERS = ("ratmotion.planning.scene", "ratmotion.planning.planner",
                   "ratmotion.planning.tasks", "ratmotion.planning.batch")
_CODE = re.compile(r"(?:^|[;\n])\s*(?:from|import)\s+ratmotion\b")


def modules() -> dict[str, Path]:
    """Module name -> source file of every ratmotion module (subpackages included)."""
    out = {}
    for package, folder in PACKAGES.items():
        for path in sorted(folder.rglob("*.py")):
            rel = path.relative_to(folder).with_suffix("").parts
            if package == "ratmotion" and rel[0] not in ("cli", "pictures") and len(rel) > 1:
                continue
            if "__pycache__" in rel:
                continue
            parts = rel[:-1] if rel[-1] == "__init__" else rel
            out[".".join((package, *parts))] = path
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

    def read(tree: ast.AST, in_string: bool = False) -> None:
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("ratmotion"):
                        add(alias.name)
            elif isinstance(node, ast.ImportFrom):
                if node.level and not in_string:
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
            elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                text = node.value
                if text in known:  # python -m MODULE, importlib.import_module(MODULE)
                    add(text)
                elif _CODE.search(text):  # python -c "from ratmotion... import ..."
                    try:
                        read(ast.parse(text), in_string=True)
                    except SyntaxError:
                        pass

    read(ast.parse(path.read_text(encoding="utf-8"), str(path)))
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the ratmotion modules it imports (parsed once per test process: the sources
    do not change while the tests run)."""
    return {name: set(found) for name, found in _import_graph().items()}


@functools.lru_cache(maxsize=1)
def _import_graph() -> dict[str, frozenset[str]]:
    mods = modules()
    known = set(mods)
    return {name: frozenset(imported_names(name, path, known)) for name, path in mods.items()}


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


def _in(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def _layer(module: str, layers: tuple[str, ...]) -> int | None:
    for i, prefix in enumerate(layers):
        if _in(module, prefix):
            return i
    return None


def test_every_source_file_is_a_module_of_the_graph():
    mods = modules()
    assert "ratmotion.cli.main" in mods and "ratmotion.planning.scene.loader" in mods
    assert "ratmotion.planning.batch.workers" in mods and "ratmotion.pictures" in mods
    assert all(_layer(m, LAYERS) is not None or m.startswith("ratmotion._") or m == "ratmotion"
               for m in mods), sorted(m for m in mods if _layer(m, LAYERS) is None)


def test_the_reader_sees_imports_inside_functions_strings_and_relative_ones():
    graph = import_graph()
    # cli.batch imports the batch runner inside its run function only
    assert "ratmotion.planning.batch.runner" in graph["ratmotion.cli.batch"]
    known = set(modules())
    # a subprocess entry point given as a module name or as code in a string
    (tmp := ROOT / "tests" / "_graph_probe.py").write_text(
        "import subprocess, sys\n"
        "subprocess.run([sys.executable, '-m', 'ratmotion.cli'])\n"
        "subprocess.run([sys.executable, '-c', 'from ratmotion.planning.batch.runner import x; x()'])\n"
        "from .main import main\n")
    try:
        seen = imported_names("ratmotion.cli.x", tmp, known)
    finally:
        tmp.unlink()
    assert {"ratmotion.cli", "ratmotion.planning.batch.runner", "ratmotion.cli.main"} <= seen
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize("layer", LAYERS)
def test_imports_point_one_way(layer):
    later = LAYERS[LAYERS.index(layer) + 1:]
    wrong = sorted((m, t) for m, ts in import_graph().items() if _in(m, layer)
                   for t in ts if any(_in(t, p) for p in later))
    assert not wrong, f"{layer} imports a later layer: {wrong}"


def test_root_modules_import_no_layer():
    graph = import_graph()
    for m, ts in graph.items():
        if m == "ratmotion" or m.startswith("ratmotion._"):
            assert not [t for t in ts if _layer(t, LAYERS[1:]) is not None], (m, ts)


@pytest.mark.parametrize("layer", PLANNING_LAYERS)
def test_planning_subsystems_point_one_way(layer):
    later = PLANNING_LAYERS[PLANNING_LAYERS.index(layer) + 1:]
    if layer == "ratmotion.planning.planner":  # planner and tasks are side by side
        later = later[1:]
    later = (*later, "ratmotion.planning.spaces") if layer == "ratmotion.planning.scene" else later
    wrong = sorted((m, t) for m, ts in import_graph().items() if _in(m, layer)
                   for t in ts if any(_in(t, p) for p in later))
    assert not wrong, f"{layer} imports a later subsystem: {wrong}"


def test_the_library_imports_no_command_line_and_no_pictures():
    graph = import_graph()
    wrong = sorted((m, t) for m, ts in graph.items() if _layer(m, LAYERS) in (1, 2, 3)
                   for t in ts if _in(t, "ratmotion.cli") or _in(t, "ratmotion.pictures"))
    assert not wrong, wrong
