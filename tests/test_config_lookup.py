"""Where the configuration files are found: the environment, the source tree, a ROS 2 installation."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from formpursuit.settings.config import INSTALLED_CONFIG, config_dir, installed_config_dir

REPO = Path(__file__).resolve().parents[1]


def _install(prefix: Path) -> Path:
    """``config/`` copied where the bringup package installs it under ``prefix``."""
    dest = prefix / INSTALLED_CONFIG
    shutil.copytree(REPO / "config", dest)
    return dest


def test_source_tree_first() -> None:
    assert config_dir() == REPO / "config"


def test_installed_config_is_found_under_a_prefix(tmp_path: Path) -> None:
    empty, inst = tmp_path / "empty", tmp_path / "inst"
    (empty / "share").mkdir(parents=True)
    (empty / INSTALLED_CONFIG).mkdir(parents=True)  # a folder without paper.yaml does not count
    dest = _install(inst)
    assert installed_config_dir([empty, inst]) == dest
    assert installed_config_dir([empty]) is None
    assert installed_config_dir([]) is None


def test_a_copy_of_the_core_outside_the_source_tree_finds_the_installed_config(tmp_path: Path) -> None:
    """The core copied out of the checkout (as a non-editable install would place it) reads its scenarios
    from ``AMENT_PREFIX_PATH``, and says where it looked when nothing is there."""
    site = tmp_path / "lib" / "python3" / "site-packages"
    shutil.copytree(REPO / "src" / "formpursuit", site / "formpursuit",
                    ignore=shutil.ignore_patterns("__pycache__", "shipped"))
    dest = _install(tmp_path / "prefix")
    code = ("import formpursuit.settings.config as c; print(c.__file__); print(c.config_dir()); "
            "print(c.load_config(None, scenario='arena').world.walls)")
    env = {k: v for k, v in os.environ.items() if k not in ("FORMPURSUIT_CONFIG_DIR", "PYTHONPATH")}
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         env={**env, "PYTHONPATH": str(site), "AMENT_PREFIX_PATH": str(tmp_path / "prefix")},
                         timeout=60, check=False)
    assert run.returncode == 0, run.stderr[-2000:]
    where, found, walls = run.stdout.split()
    assert where.startswith(str(site)) and Path(found) == dest and walls == "True"
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         env={**env, "PYTHONPATH": str(site), "AMENT_PREFIX_PATH": ""}, timeout=60,
                         check=False)
    assert run.returncode != 0 and "paper.yaml" in run.stderr
