"""Parameter files, parameter tables and the launcher's command lines (no processes started)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy")

from formpursuit.settings.config import Config, config_dir, load_config
from formpursuit.sim.batched import episode_rngs, initial_state
from formpursuit_nodes.kit.config import build_policy
from formpursuit_nodes.kit.params import ParamSpec
from formpursuit_nodes.launch import launcher as launch
from formpursuit_nodes.robot import attacker_node, defender_node
from formpursuit_nodes.station import referee_node

pytestmark = pytest.mark.ros

TABLES = {"ros_defender.yaml": defender_node.PARAMS, "ros_attacker.yaml": attacker_node.PARAMS}


def _sim_params() -> list[ParamSpec]:
    import importlib
    import sys

    outer = Path(__file__).resolve().parents[2] / "sim_bridge"
    if str(outer) not in sys.path:
        sys.path.insert(0, str(outer))
    return list(importlib.import_module("sim_bridge.sim_node").PARAMS)


def _check_file(path: Path, table: list[ParamSpec], section: str = "/**") -> None:
    data = yaml.safe_load(path.read_text())
    values = data[section]["ros__parameters"]
    specs = {s.name: s for s in table}
    for key, value in values.items():
        assert key in specs, f"{path.name}: {key} is not a parameter"
        default = specs[key].default
        if isinstance(default, bool):
            assert isinstance(value, bool), key
        elif isinstance(default, int):
            assert isinstance(value, int) and not isinstance(value, bool), key
        elif isinstance(default, float):
            assert isinstance(value, float), f"{path.name}: {key} must be written as a float"
        elif isinstance(default, str):
            assert isinstance(value, str), key
        spec = specs[key]
        if spec.lo is not None and spec.hi is not None:
            assert spec.lo <= value <= spec.hi, key


@pytest.mark.parametrize("name", ["ros_defender.yaml", "ros_attacker.yaml", "ros_sim.yaml"])
def test_parameter_files_match_the_tables(name: str) -> None:
    table = _sim_params() if name == "ros_sim.yaml" else TABLES[name]
    _check_file(config_dir() / name, table)


def test_lab_files_load() -> None:
    cfg = load_config(config_dir() / "lab.yaml")
    assert math.isclose(cfg.defender.v_max, 0.1) and math.isclose(cfg.attacker.v_max, 0.15)
    data = yaml.safe_load((config_dir() / "ros_lab.yaml").read_text())
    _check_file(config_dir() / "ros_lab.yaml", defender_node.PARAMS, "/**/defender")
    _check_file(config_dir() / "ros_lab.yaml", attacker_node.PARAMS, "/**/attacker")
    _check_file(config_dir() / "ros_lab.yaml", _sim_params(), "/**/sim_bridge")
    _check_file(config_dir() / "ros_lab.yaml", referee_node.PARAMS, "/**/referee")
    assert set(data) == {"/**/defender", "/**/attacker", "/**/sim_bridge", "/**/referee"}


def test_ranges_become_descriptors() -> None:
    d = ParamSpec("x", 1.0, "x", 0.0, 2.0).descriptor()
    assert d.floating_point_range[0].to_value == 2.0 and d.read_only
    i = ParamSpec("k", 3, "k", 1, 9).descriptor()
    assert i.integer_range[0].from_value == 1
    with pytest.raises(TypeError):
        ParamSpec("b", True, "b", 0, 1).descriptor()


def test_launcher_command_lines(tmp_path: Path, cfg: Config) -> None:
    args = launch.parse_args(["--defenders", "4", "--seed", "7", "--timeout", "20"])
    children = launch.build_children(args, tmp_path / "r.json")
    # each base guarded first
    assert [c.name for c in children] == ["sim", "a_safety", "a", "d0_safety", "d1_safety", "d2_safety",
                                          "d3_safety", "d0", "d1", "d2", "d3", "view"]
    s0 = initial_state(cfg, 4, episode_rngs(7, 1))
    for i, child in enumerate(children[-5:-1]):
        argv = child.argv
        assert "formpursuit_nodes.robot.defender_node" in argv and f"__ns:=/d{i}" in argv
        theta = next(a for a in argv if a.startswith("initial_theta:="))
        values = [float(v) for v in theta.split(":=", 1)[1].strip("[]").split(",")]
        np.testing.assert_array_equal(values, s0.theta[0, i])  # repr round-trips floats exactly
    sim = children[0].argv
    assert "sim_bridge.sim_node" in sim and "seed:=7" in sim and "episode_timeout:=20.0" in sim
    assert "wait_for_health:=true" in sim  # the simulator starts only a healthy team
    assert "formpursuit_nodes.station.view_node" in children[-1].argv and "team_size:=4" in children[-1].argv
    env = launch.child_env({"PATH": "/bin"})
    assert env["RCUTILS_COLORIZED_OUTPUT"] == "0"


def test_actor_policy_weights(cfg: Config, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no actor file"):
        build_policy("actor", cfg, str(tmp_path / "none.npz"))
    assert build_policy("actor", cfg, "").name == "actor"  # the policy shipped with formpursuit
    assert build_policy("schedule", cfg, "").name == "schedule"
