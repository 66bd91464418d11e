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
        "import sys, formpursuit.sim, formpursuit.baselines, formpursuit.config;"
        "print(sorted(m for m in ('rclpy', 'torch') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
