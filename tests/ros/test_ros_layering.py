"""The ROS side keeps its layers (docs/architecture.md, "The ROS side"): what runs on a robot never needs the
station's or the launcher's code, the shared kit needs none of the nodes, and only the launch package (and
the console scripts and tests) imports the launch package.

Imports are read with ``ast`` (every ``import`` in a module, also inside functions and ``TYPE_CHECKING``
blocks), so nothing is imported and no ROS installation is needed.  The launcher starts the other layers'
nodes as ``python -m`` module strings, which are not imports.
"""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
NODES = REPO / "src" / "formpursuit_nodes"
SOURCES = {
    "formpursuit_nodes": NODES,
    "formpursuit_msgs_py": REPO / "src" / "formpursuit_msgs_py",
    "sim_bridge": REPO / "sim_bridge" / "sim_bridge",
    "formpursuit": REPO / "src" / "formpursuit",
}

LAYERS = ("kit", "robot", "station", "launch")
"""The subpackages of ``formpursuit_nodes``; every module of it belongs to one (the package's ``__init__``
aside)."""

FORBIDDEN: dict[str, frozenset[str]] = {
    "kit": frozenset({"robot", "station", "launch"}),
    "robot": frozenset({"station", "launch"}),
    "station": frozenset({"robot", "launch"}),
    "launch": frozenset(),  # the launcher plans every layer's processes (and reads their parameter tables)
    "sim_bridge": frozenset({"robot", "station", "launch"}),  # the simulator node is built on the kit alone
    "formpursuit_msgs_py": frozenset({"kit", "robot", "station", "launch"}),  # the wire contract is below
    "formpursuit": frozenset({"kit", "robot", "station", "launch"}),  # the core (test_layering.py: no ROS)
}
"""Which layers of ``formpursuit_nodes`` the code of each place may not import."""


def imported_modules(path: Path) -> list[str]:
    """Every module that ``path`` imports, as absolute dotted names (``from formpursuit_nodes import kit``
    gives ``formpursuit_nodes.kit``); a relative import gives ``<relative>``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            out.append("<relative>")
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.module == "formpursuit_nodes":
                out += [f"formpursuit_nodes.{a.name}" for a in node.names]
            else:
                out.append(node.module)
    return out


def node_layer(module: str) -> str | None:
    """The layer of ``formpursuit_nodes`` that ``module`` names (``None``: not a module of that package;
    ``""``: the package itself, which imports nothing)."""
    parts = module.split(".")
    if parts[0] != "formpursuit_nodes":
        return None
    return parts[1] if len(parts) > 1 else ""


def violations(place: str, imports: list[str]) -> list[str]:
    """The imports among ``imports`` that code of ``place`` (a layer or a key of :data:`FORBIDDEN`) may not
    make."""
    bad = []
    for module in imports:
        layer = node_layer(module)
        if module == "<relative>" or (layer and layer in FORBIDDEN[place]):
            bad.append(module)
    return bad


def _place_of(package: str, path: Path) -> str:
    if package != "formpursuit_nodes":
        return package
    return path.relative_to(NODES).parts[0]


def test_every_node_module_belongs_to_a_layer() -> None:
    """A new module goes into one of the subpackages (and gets a line in docs/architecture.md), not beside
    them."""
    rels = [p.relative_to(NODES) for p in sorted(NODES.rglob("*.py"))]
    unplaced = [str(rel) for rel in rels if rel != Path("__init__.py") and rel.parts[0] not in LAYERS]
    assert unplaced == []
    assert {p.name for p in NODES.iterdir() if p.is_dir() and (p / "__init__.py").is_file()} == set(LAYERS)


def test_no_layer_imports_what_it_must_not() -> None:
    offenders = []
    checked = 0
    for package, root in SOURCES.items():
        files = sorted(root.rglob("*.py"))
        assert files, f"no sources under {root}"
        for path in files:
            if package == "formpursuit_nodes" and path.parent == NODES:
                continue  # the package's __init__: a docstring
            place = _place_of(package, path)
            checked += 1
            offenders += [f"{path.relative_to(REPO)} ({place}) imports {m}"
                          for m in violations(place, imported_modules(path))]
    assert checked > 40
    assert offenders == []


def test_the_kit_and_the_harness_import_no_rclpy_where_they_promise_not_to() -> None:
    """The process harness runs without ROS (``launch/processes.py``, its docstring), and so does the part of
    the kit it uses."""
    for rel in ("launch/processes.py", "kit/shutdown.py"):
        roots = {m.split(".")[0] for m in imported_modules(NODES / rel)}
        assert not roots & {"rclpy", "std_msgs", "rcl_interfaces"}, (rel, roots)


def test_the_layering_rule_sees_a_wrong_import(tmp_path: Path) -> None:
    """The checker itself: a robot module that imports the station's or the launcher's code is reported, and
    so is the kit importing a robot node; what each may import passes."""
    bad = tmp_path / "bad_robot_node.py"
    bad.write_text(
        "from formpursuit_nodes.station.recorder_node import RecorderNode\n"
        "from formpursuit_nodes import launch\n"
        "from formpursuit_nodes.kit.params import ParamSpec\n"
        "def main() -> None:\n"
        "    import formpursuit_nodes.launch.processes\n"
        "    from . import sibling\n"
    )
    found = imported_modules(bad)
    assert found == ["formpursuit_nodes.station.recorder_node", "formpursuit_nodes.launch",
                     "formpursuit_nodes.kit.params", "formpursuit_nodes.launch.processes", "<relative>"]
    assert violations("robot", found) == [found[0], found[1], found[3], "<relative>"]
    kit = ["formpursuit_nodes.robot.robot_node", "formpursuit_nodes.kit.clock", "formpursuit_nodes"]
    assert violations("kit", kit) == ["formpursuit_nodes.robot.robot_node"]
    launcher = ["formpursuit_nodes.launch.launcher"]
    assert violations("sim_bridge", launcher) == violations("formpursuit_msgs_py", launcher) == launcher
    anything = ["formpursuit_nodes.robot.defender_node", "formpursuit_nodes.station.replay"]
    assert violations("launch", anything) == []
