"""The core stays free of ROS: no module under src/formpursuit imports rclpy or a ROS message package."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parents[1] / "src" / "formpursuit"
ROS_ROOTS = {"rclpy", "std_msgs", "geometry_msgs", "rosgraph_msgs", "builtin_interfaces", "formpursuit_nodes",
             "formpursuit_msgs_py", "sim_bridge"}


def test_core_sources_import_no_ros() -> None:
    offenders = []
    files = sorted(CORE.rglob("*.py"))
    assert files, "core sources not found"
    for path in files:
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names: list[str] = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            offenders += [f"{path.name}: {n}" for n in names if n.split(".")[0] in ROS_ROOTS]
    assert offenders == []


def test_core_import_loads_neither_rclpy_nor_torch() -> None:
    """Importing the simulation side of the core (what robots and evaluation use) pulls in no rclpy/torch."""
    code = (
        "import sys, formpursuit.sim.batched, formpursuit.policies.baselines, formpursuit.settings.config;"
        "print(sorted(m for m in ('rclpy', 'torch') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# The layers of the core, bottom to top (docs/architecture.md).  A module may import its own layer and the
# layers below it; layers of one rank do not import each other.
LAYERS: dict[str, int] = {
    "episode": 0,
    "progress": 0,
    "security": 0,
    "settings": 0,
    "world": 1,
    "policies": 2,
    "attackers": 2,
    "monitor": 2,
    "robot": 3,
    "sim": 3,
    "learn": 4,
    "evaluation": 4,
    "cli": 5,
    "__main__": 6,
}


def _layer_of(module: str) -> str:
    parts = module.split(".")
    assert parts[0] == "formpursuit"
    return parts[1] if len(parts) > 1 else ""


def _core_imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    out: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names if a.name.split(".")[0] == "formpursuit"]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module == "formpursuit":  # from formpursuit import sim
                out += [f"formpursuit.{a.name}" if a.name in LAYERS else "formpursuit" for a in node.names]
            elif node.module.split(".")[0] == "formpursuit":
                out.append(node.module)
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            out.append("formpursuit.<relative>")
    return out


def test_every_core_module_belongs_to_a_layer() -> None:
    """A new package or top-level module gets a place in LAYERS (and in docs/architecture.md)."""
    unplaced = []
    for path in sorted(CORE.rglob("*.py")):
        rel = path.relative_to(CORE).with_suffix("")
        top = rel.parts[0]
        if top != "__init__" and top not in LAYERS:
            unplaced.append(str(rel))
    assert unplaced == []


def test_imports_point_down_the_layers() -> None:
    offenders = []
    for path in sorted(CORE.rglob("*.py")):
        rel = path.relative_to(CORE).with_suffix("")
        own = rel.parts[0]
        if own == "__init__":
            continue
        for target in _core_imports(path):
            assert target != "formpursuit.<relative>", f"{rel}: use absolute imports"
            layer = _layer_of(target)
            if layer in ("", own):
                continue
            if layer not in LAYERS or LAYERS[layer] >= LAYERS[own]:
                offenders.append(f"{rel} ({own}) imports {target}")
    assert offenders == []


def test_the_layering_rule_sees_a_wrong_import(tmp_path: Path) -> None:
    """The checker itself: an import from a higher layer is reported."""
    bad = tmp_path / "bad.py"
    bad.write_text("from formpursuit.sim.batched import run_batch\nimport formpursuit.learn.nets\n")
    layers = [_layer_of(t) for t in _core_imports(bad)]
    assert layers == ["sim", "learn"]
    assert all(LAYERS[layer] > LAYERS["policies"] for layer in layers)
