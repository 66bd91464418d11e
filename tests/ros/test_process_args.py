"""Process-level arguments of the node programs: ``--executor`` and the team host's ``--node-args``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from formpursuit_nodes.common import make_executor, split_executor_arg
from formpursuit_nodes.team_node import load_node_args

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
