"""The colcon workspace ``ros2_ws`` builds (``scripts/colcon_check.sh``: temporary build/install bases)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def test_workspace_packages_link_to_the_sources() -> None:
    for pkg, target in (("formpursuit_msgs_py", "src/formpursuit_msgs_py"),
                        ("formpursuit_nodes", "src/formpursuit_nodes"),
                        ("sim_bridge", "sim_bridge/sim_bridge")):
        root = REPO / "ros2_ws" / "src" / pkg
        assert (root / pkg).is_symlink() and (root / pkg).resolve() == (REPO / target).resolve()
        assert (root / "resource" / pkg).is_file() and (root / "setup.cfg").is_file()
        xml = (root / "package.xml").read_text()
        assert '<package format="3">' in xml and "<build_type>ament_python</build_type>" in xml
        for dep in ("rclpy", "std_msgs", "geometry_msgs", "rosgraph_msgs"):
            assert f"<exec_depend>{dep}</exec_depend>" in xml, (pkg, dep)


def test_colcon_build_succeeds(tmp_path: Path) -> None:
    if not (REPO / ".venv" / "bin" / "colcon").exists() and shutil.which("colcon") is None:
        pytest.skip("colcon is not installed")
    done = subprocess.run([str(REPO / "scripts" / "colcon_check.sh")], capture_output=True, text=True,
                          timeout=120, check=False, env={"PATH": "/usr/bin:/bin", "TMPDIR": str(tmp_path)})
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "colcon_check: OK" in done.stdout
