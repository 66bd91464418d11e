"""The launcher's plan with safety layers, its ``--only`` hosts, and the guards of ``--real``.

``--real`` refuses (exit status 2, before anything starts) unless the robots' limits come from a parameter
file given on the command line and lie within the base's, and the world is an arena; the message names the
files to pass.  Run as ``python -m formpursuit_nodes.launch.launcher`` so the message is the one a user reads.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from formpursuit_nodes.launch.launcher import SAFETY_SUFFIX, STATION, build_children, parse_args

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
LAB = str(REPO / "config" / "lab.yaml")
ROS_LAB = str(REPO / "config" / "ros_lab.yaml")
FIX = "--config config/lab.yaml --params-file config/ros_lab.yaml"


def _refusal(*argv: str) -> str:
    """The launcher's refusal of ``argv`` (with ``--no-auth``: the key directory ``--real`` asks for is
    another guard, whose message would come first)."""
    done = subprocess.run([sys.executable, "-m", "formpursuit_nodes.launch.launcher", *argv, "--no-auth"],
                          capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode == 2, (done.returncode, done.stdout[-2000:], done.stderr[-2000:])
    assert "[d0]" not in done.stdout and "started" not in done.stdout  # nothing ran
    return done.stderr


def _write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_real_without_a_config_names_the_lab_files() -> None:
    err = _refusal("--real", "--defenders", "2", "--params-file", ROS_LAB)
    assert "--real needs an arena configuration" in err and FIX in err, err


def test_real_with_the_paper_world_is_not_an_arena(tmp_path: Path) -> None:
    open_field = _write(tmp_path, "open.yaml", "world:\n  walls: false\n")
    err = _refusal("--real", "--defenders", "2", "--config", open_field)
    assert "is not an arena configuration" in err and "world.walls is false" in err and FIX in err, err
    assert "world.r_cap 1 m is not within 0.05..0.5 m" in err, err


def test_real_refuses_the_paper_field_for_its_capture_radius_and_size(tmp_path: Path) -> None:
    walls = _write(tmp_path, "walls.yaml", "world:\n  walls: true\n")  # the paper's field, with walls
    err = _refusal("--real", "--defenders", "2", "--config", walls, "--params-file", ROS_LAB)
    assert "is not an arena configuration" in err and "world.r_cap 1 m is not within 0.05..0.5 m" in err, err


def test_real_without_explicit_limits_refuses(tmp_path: Path) -> None:
    # the lab world with the lab's tick rate and speed, but no omega_max given: the defaults would apply
    partial = _write(tmp_path, "partial.yaml", "/**/defender:\n  ros__parameters:\n    v_max: 0.1\n"
                     "/**/attacker:\n  ros__parameters:\n    v_max: 0.15\n    omega_max: 2.4\n")
    err = _refusal("--real", "--defenders", "2", "--config", LAB, "--params-file", partial)
    assert "the defenders' limits (omega_max) were not given explicitly" in err and FIX in err, err


def test_real_refuses_limits_beyond_the_base(tmp_path: Path) -> None:
    fast = _write(tmp_path, "fast.yaml", "/**/defender:\n  ros__parameters:\n    omega_max: 3.0\n")
    err = _refusal("--real", "--defenders", "2", "--config", LAB, "--params-file", ROS_LAB,
                   "--params-file", fast)
    assert "the defenders' limits 0.1 m/s 3 rad/s are not within the burger's 0.22 m/s 2.84 rad/s" in err
    # a Waffle turns slower still: the lab's attacker (2.4 rad/s) is beyond it
    err = _refusal("--real", "--defenders", "2", "--config", LAB, "--params-file", ROS_LAB,
                   "--base", "waffle")
    assert "the attacker' limits 0.15 m/s 2.4 rad/s are not within the waffle's 0.26 m/s 1.82 rad/s" in err


def test_real_with_the_lab_files_is_accepted(tmp_path: Path) -> None:
    from formpursuit.security.keys import init_keys

    keys = tmp_path / "keys"
    init_keys(keys, ["d0", "d1", "a", "ref"])
    args = parse_args(["--real", "--defenders", "2", "--config", LAB, "--params-file", ROS_LAB,
                       "--keys", str(keys)])
    assert args.real and args.base == "burger"
    args = parse_args(["--real", "--defenders", "2", "--config", LAB, "--params-file", ROS_LAB, "--keys",
                       str(keys), "--no-attacker", "--base", "waffle"])  # no attacker: the defenders' limits
    assert args.no_attacker


def test_the_plan_puts_a_safety_layer_before_each_robot_node(tmp_path: Path) -> None:
    args = parse_args(["--defenders", "3", "--config", LAB, "--params-file", ROS_LAB, "--cmd-timeout", "0.4"])
    plan = build_children(args, tmp_path / "result.json", tmp_path)
    names = [c.name for c in plan]
    for robot in ("a", "d0", "d1", "d2"):
        assert names.index(f"{robot}{SAFETY_SUFFIX}") < names.index(robot), names
        safety = next(c for c in plan if c.name == f"{robot}{SAFETY_SUFFIX}")
        node = next(c for c in plan if c.name == robot)
        assert safety.host == node.host == robot
        text = " ".join(safety.argv)
        lim = "-p v_max:=0.15 -p omega_max:=2.4" if robot == "a" else "-p v_max:=0.1 -p omega_max:=1.2"
        assert "formpursuit_nodes.robot.safety_node" in text, text
        assert lim in text and "cmd_timeout:=0.4" in text, text
        assert "command_topic_template:=/{robot}/cmd_vel " in text + " "  # the base's topic, from the files
        assert "via_safety:=true" in " ".join(node.argv)
    sim = next(c for c in plan if c.name == "sim")
    assert sim.host == STATION and "ready_topic_template:=/{robot}/cmd_vel_team" in " ".join(sim.argv)


def test_only_selects_one_computers_processes(tmp_path: Path) -> None:
    base = ["--defenders", "6", "--config", LAB, "--params-file", ROS_LAB]
    whole = build_children(parse_args(base), tmp_path / "r.json", tmp_path)
    one = build_children(parse_args([*base, "--only-robot", "d3"]), tmp_path / "r.json", tmp_path)
    assert [c.name for c in one] == ["d3_safety", "d3"]
    assert [c.argv for c in one] == [c.argv for c in whole if c.host == "d3"]  # the team's very parameters
    station = build_children(parse_args([*base, "--only", "station,a"]), tmp_path / "r.json", tmp_path)
    assert sorted(c.name for c in station) == ["a", "a_safety", "sim", "view"]  # the live view: station
    with pytest.raises(SystemExit):
        parse_args([*base, "--only", "d6"])  # not a robot of a team of 6
