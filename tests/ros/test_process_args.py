"""Process-level arguments of the node programs: ``--executor`` and the team host's ``--node-args``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from formpursuit_nodes.kit.spin import make_executor, split_executor_arg
from formpursuit_nodes.robot.team_node import load_node_args

pytestmark = pytest.mark.ros


def test_split_executor_arg_takes_it_out_before_ros_args_only() -> None:
    argv = ["prog", "--executor", "single", "--ros-args", "-p", "id:=1"]
    assert split_executor_arg(argv) == ("single", ["prog", "--ros-args", "-p", "id:=1"])
    assert split_executor_arg(["prog", "--executor=events"]) == ("events", ["prog"])
    assert split_executor_arg(["prog", "--ros-args", "-p", "x:=1"]) == ("events", ["prog", "--ros-args",
                                                                                   "-p", "x:=1"])
    # after --ros-args it is not ours (and rclpy will reject it there)
    after = ["prog", "--ros-args", "--executor", "single"]
    assert split_executor_arg(after) == ("events", after)


@pytest.mark.parametrize("argv", [["prog", "--executor"], ["prog", "--executor", "multi"],
                                  ["prog", "--executor=", "--ros-args"]])
def test_split_executor_arg_refuses_unknown_names(argv: list[str]) -> None:
    with pytest.raises(SystemExit, match="--executor takes one of events, single"):
        split_executor_arg(argv)


def test_make_executor_refuses_unknown_names() -> None:
    with pytest.raises(ValueError, match="unknown executor"):
        make_executor("multi")


def test_team_node_args_file_is_checked(tmp_path: Path) -> None:
    good = tmp_path / "good.json"
    good.write_text(json.dumps([["--ros-args", "-p", "id:=0"], ["--ros-args", "-p", "id:=1"]]))
    assert load_node_args(good)[1] == ["--ros-args", "-p", "id:=1"]
    for name, text in [("empty.json", "[]"), ("flat.json", '["--ros-args"]'), ("num.json", "[[1, 2]]"),
                       ("broken.json", "[[")]:
        (tmp_path / name).write_text(text)
        with pytest.raises(SystemExit, match=name):
            load_node_args(tmp_path / name)
    with pytest.raises(SystemExit, match="cannot read"):
        load_node_args(tmp_path / "missing.json")


def test_params_from_files_follows_the_ros_section_rules(tmp_path: Path) -> None:
    from formpursuit_nodes.kit.params import params_from_files

    a = tmp_path / "a.yaml"
    a.write_text("/**:\n  ros__parameters:\n    v_max: 2.0\n    rate_hz: 15.0\n"
                 "/**/attacker:\n  ros__parameters:\n    v_max: 2.5\n")
    b = tmp_path / "b.yaml"
    b.write_text("/**/defender:\n  ros__parameters:\n    v_max: 0.1\n/d3/defender:\n  ros__parameters:\n"
                 "    v_max: 0.05\n/*/attacker:\n  ros__parameters:\n    k_w: 1.0\n")
    assert params_from_files([a], "/d0/defender") == {"v_max": 2.0, "rate_hz": 15.0}
    assert params_from_files([a, b], "/d0/defender") == {"v_max": 0.1, "rate_hz": 15.0}
    assert params_from_files([a, b], "/d3/defender")["v_max"] == 0.05
    assert params_from_files([a, b], "/a/attacker") == {"v_max": 2.5, "rate_hz": 15.0, "k_w": 1.0}
    assert params_from_files([b, a], "/d0/defender")["v_max"] == 2.0  # later files win


def test_the_roster_gives_each_robot_its_speed_turn_rate_and_tick_from_one_source(
        capsys: pytest.CaptureFixture[str]) -> None:
    """The top speed and the tick are the configuration's, the turn rate the roster's: no second file says
    them (before the roster, the node parameter files did, and a mismatch had to be refused)."""
    from formpursuit.settings.config import config_dir
    from formpursuit_nodes.launch.launcher import build_children, parse_args

    lab = str(config_dir() / "lab.yaml")
    slow = config_dir() / "rosters" / "lab.yaml"
    args = parse_args(["--roster", str(slow), "--defenders", "2", "--config", str(config_dir() / "lab.yaml")])
    plan = {c.name: " ".join(c.argv) for c in build_children(args, Path("/nonexistent/r.json"), Path("/tmp"))}
    assert "v_max:=0.1 -p omega_max:=1.2" in plan["d0"] and "rate_hz:=15.0" in plan["d0"]
    assert "v_max:=0.15 -p omega_max:=2.4" in plan["a_safety"]
    paper = {c.name: " ".join(c.argv) for c in build_children(parse_args(["--defenders", "2"]),
                                                               Path("/nonexistent/r.json"), Path("/tmp"))}
    assert "v_max:=2.0 -p omega_max:=4.0" in paper["d0"] and "v_max:=2.5 -p omega_max:=6.0" in paper["a"]
    lab_run = parse_args(["--roster", str(slow)])
    assert lab_run.config == lab and lab_run.defenders == 6
    assert parse_args([]).config is None  # the paper field with its own roster
    with pytest.raises(SystemExit):
        parse_args(["--params-file", "/nonexistent/params.yaml"])
    assert "no such file" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parse_args(["--roster", "/nonexistent/roster.yaml"])
    assert "--roster: roster /nonexistent/roster.yaml: cannot read it" in capsys.readouterr().err
