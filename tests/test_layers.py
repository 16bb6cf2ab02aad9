"""The package's layers: imports point one way only, and no module imports itself back.

Every import of a blocksim module is read from the source (function-level ones included)
and checked against the layer order the layout in docs/internals.md gives, lowest first.
"""

import ast
import re
from pathlib import Path

import networkx as nx
import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "blocksim"
LAYOUT = PACKAGE.parent / "docs" / "internals.md"
LAYERS = [("errors", "atomic", "version"), ("solvers",), ("simulation",), ("framework",),
          ("backends",), ("robotics",), ("library",), ("files",), ("analysis",), ("present",),
          ("serve",), ("progress",), ("cli",), ("__init__",)]
LEVEL = {name: level for level, names in enumerate(LAYERS) for name in names}
UPWARD = {  # lazy imports of an engine, an analysis or a picture: the only ones that point up
    ("blocksim.framework.diagram", "blocksim.backends.engine"),
    ("blocksim.framework.diagram", "blocksim.analysis.linearize"),
    ("blocksim.framework.diagram", "blocksim.analysis.tune"),
    ("blocksim.framework.diagram", "blocksim.analysis.sensitivity"),
    ("blocksim.framework.diagram", "blocksim.present.notebook"),
    ("blocksim.simulation.result", "blocksim.present.plotting"),
    ("blocksim.simulation.result", "blocksim.present.painting"),
    ("blocksim.simulation.result", "blocksim.present.notebook"),
}
FORBIDDEN_IN_FRAMEWORK = ("numba", "matplotlib", "yaml", "blocksim.robotics", "blocksim.files",
                          "blocksim.library", "blocksim.present", "blocksim.analysis")


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports(name: str):
    """(imported module, at module level?) for every import in module `name`."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text())
    top = set(map(id, tree.body))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base
                       for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            continue
        for target in targets:
            yield target, id(node) in top


def layer(name: str) -> int | None:
    parts = name.split(".")
    return LEVEL.get("__init__" if len(parts) == 1 else parts[1])


def test_every_module_has_a_layer():
    assert {name for name in MODULES if layer(name) is None} == set()


def test_no_import_cycle_between_modules_function_level_imports_included():
    graph = nx.DiGraph()
    for name in MODULES:
        for target, _ in imports(name):
            if target in MODULES and target != name and not name.startswith(target + "."):
                graph.add_edge(name, target)
    cycles = list(nx.simple_cycles(graph))
    assert cycles == [], " ; ".join(" -> ".join(c + c[:1]) for c in cycles)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_point_down_the_layers(name):
    up = [target for target, top in imports(name) if target in MODULES
          and layer(target) > layer(name) and (top or (name, target) not in UPWARD)]
    assert up == []


@pytest.mark.parametrize("name", [n for n in MODULES if n.startswith("blocksim.framework")])
def test_the_framework_knows_no_robot_file_format_backend_or_plotting(name):
    found = [t for t, _ in imports(name) if t.startswith(FORBIDDEN_IN_FRAMEWORK)
             and (name, t) not in UPWARD]
    assert found == []


def test_the_documented_layout_lists_every_module():
    text = LAYOUT.read_text()
    layout = text[text.index("## Layout of the code"):]
    layout = layout[:layout.index("```", layout.index("```text") + 7)]
    listed, folder = set(), ""
    for line in layout.splitlines():
        match = re.match(r"^(\s*)([\w/]+?\.py|[\w]+/)\s", line + " ")
        if not match:
            continue
        indent, entry = match.groups()
        if entry.endswith("/"):
            folder = entry[:-1] if len(indent) <= 2 else folder
        else:
            listed.add(f"blocksim.{folder}.{entry[:-3]}" if len(indent) > 2 and folder
                       else f"blocksim.{entry[:-3]}")
    expected = {n for n in MODULES if not MODULES[n].name == "__init__.py"}
    assert sorted(expected - listed) == []
