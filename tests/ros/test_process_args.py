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


def test_launcher_refuses_node_parameters_that_do_not_fit_the_configuration(
        capsys: pytest.CaptureFixture[str]) -> None:
    from formpursuit.settings.config import config_dir
    from formpursuit_nodes.launch.launcher import parse_args

    lab = str(config_dir() / "lab.yaml")
    with pytest.raises(SystemExit) as stop:
        parse_args(["--config", lab])  # the lab's world with the paper's robots (2 m/s)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "speed limit 2 m/s but the team's top speed defender.v_max = 0.1 m/s" in err
    assert "--params-file config/ros_lab.yaml" in err
    assert parse_args(["--config", lab, "--params-file", str(config_dir() / "ros_lab.yaml")]).config == lab
    assert parse_args([]).config is None  # the paper field with its own parameters
    with pytest.raises(SystemExit):
        parse_args(["--params-file", str(config_dir() / "ros_lab.yaml")])
    assert "defender.v_max = 2 m/s" in capsys.readouterr().err  # lab robots in the paper's field
    with pytest.raises(SystemExit):
        parse_args(["--params-file", "/nonexistent/params.yaml"])
    assert "no such file" in capsys.readouterr().err
