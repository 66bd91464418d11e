"""The ``ros2 launch`` files of ``ros2_ws/src/formpursuit_bringup`` are the Python launcher's plan.

The ``launch`` package is not installed here, so the files are never run: they are regenerated and compared
with the committed text, and read by AST (the data tables ``NODES`` / ``ROBOTS``) and checked against
``formpursuit_nodes.launch.launcher.build_children`` child by child: executable, name, namespace, executor,
parameter files and every parameter.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import pytest
import yaml

pytest.importorskip("rclpy")

from formpursuit.settings.config import config_dir
from formpursuit_nodes.launch import bringup

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
REGENERATE = "python -m formpursuit_nodes.launch.bringup write"
PKG = REPO / "ros2_ws" / "src" / "formpursuit_bringup"


def test_committed_launch_files_are_the_generated_ones(tmp_path: Path) -> None:
    written = bringup.write(tmp_path)
    assert [p.name for p in written] == [e.name for e in bringup.LAUNCH_FILES]
    for path in written:
        committed = PKG / "launch" / path.name
        assert committed.is_file(), f"missing {committed}; run {REGENERATE}"
        assert committed.read_text() == path.read_text(), (
            f"{path.name} differs from the launcher's plan; run {REGENERATE}")
    assert bringup.check() == []
    (tmp_path / written[0].name).write_text(written[0].read_text().replace("'id': 0", "'id': 9"))
    assert bringup.check(tmp_path) == [written[0].name]  # a stale file is found


def test_a_lab_writes_the_launch_files_of_its_own_roster(tmp_path: Path) -> None:
    """``write --roster`` makes the three files from a lab's roster: its robots, its mocap bodies, its
    turn rates; the simulated team rehearses it (``--sim``), the simulator reading that roster."""
    roster = tmp_path / "our_lab.yaml"
    roster.write_text(f"config: {REPO / 'config' / 'lab.yaml'}\n"
                      f"params_files: [{REPO / 'config' / 'ros_lab.yaml'}]\n"
                      "defaults:\n  all: {backend: real, base: burger}\n  defender: {omega_max: 1.0}\n"
                      "  attacker: {omega_max: 2.0}\nrobots:\n  d0: {role: defender, body: tb3_07}\n"
                      "  d1: {role: defender}\n  a: {role: attacker}\n")
    out = tmp_path / "launch"
    assert bringup.main(["write", "--roster", str(roster), "--out", str(out)]) == 0
    sim = _table(out / "sim_team.launch.py", "NODES")
    by_label = {s["label"]: s for s in sim}
    assert by_label["sim"]["parameters"]["roster"] == str(roster)
    assert by_label["sim"]["parameters"]["base_model"] == "burger"
    assert by_label["d1"]["parameters"]["omega_max"] == 1.0
    assert by_label["a"]["parameters"]["omega_max"] == 2.0
    for label in ("sim", "d0", "d1", "a", "view"):  # every node that reads poses hears d0 at its body
        assert by_label[label]["parameters"]["mocap_bodies"] == "d0=tb3_07", label
    real = {s["label"] for s in _table(out / "real_team.launch.py", "NODES")}
    assert "ref" in real and "sim" not in real
    assert list(_table(out / "robot.launch.py", "ROBOTS")) == ["d0", "d1", "a"]
    with pytest.raises(SystemExit) as refused:  # never over the shipped files
        bringup.main(["write", "--roster", str(roster)])
    assert refused.value.code == 2


class _Ref:
    def __init__(self, name: str) -> None:
        self.name = name

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Ref) and other.name == self.name

    def __repr__(self) -> str:
        return f"_config({self.name!r})"


KEYS = "<the team's key directory, read at launch>"


def _literal(node: ast.AST) -> Any:
    """``ast.literal_eval`` that also reads ``_config('name')`` calls (as ``_Ref``)."""
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "_keys":
        assert not node.args
        return KEYS
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "_config":
        (arg,) = node.args
        assert isinstance(arg, ast.Constant)
        return _Ref(arg.value)
    if isinstance(node, ast.Dict):
        return {_literal(k): _literal(v)
                for k, v in zip(node.keys, node.values, strict=True) if k is not None}
    if isinstance(node, ast.List):
        return [_literal(v) for v in node.elts]
    return ast.literal_eval(node)


def _table(path: Path, name: str) -> Any:
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in tree.body:
        if isinstance(node, ast.Assign) and [getattr(t, "id", None) for t in node.targets] == [name]:
            return _literal(node.value)
    raise AssertionError(f"{path.name} has no {name}")


def _expected(child: bringup.Child) -> dict[str, Any]:
    """What the launch file must say about ``child``, read straight from its command line."""
    argv = child.argv
    ros = argv.index("--ros-args")
    rest = argv[ros + 1:]
    pairs = list(zip(rest[::2], rest[1::2], strict=True))
    cfg = config_dir().resolve()

    def ref(text: str) -> Any:
        path = Path(text)
        if path.is_absolute() and path.resolve().is_relative_to(cfg):
            return _Ref(path.resolve().relative_to(cfg).as_posix())
        return text

    params = {}
    for flag, value in pairs:
        if flag == "-p":
            key, _, text = value.partition(":=")
            if key == "keys_dir":
                params[key] = KEYS  # a launch file never carries a machine's key directory
            elif key != "result_file":
                parsed = yaml.safe_load(text)
                params[key] = ref(parsed) if isinstance(parsed, str) else parsed
    return {"module": argv[2], "arguments": argv[3:ros],
            "name": next(v.split(":=")[1] for f, v in pairs if v.startswith("__node:=")),
            "namespace": next(v.split(":=")[1] for f, v in pairs if v.startswith("__ns:=")),
            "params_files": [ref(v) for f, v in pairs if f == "--params-file"], "parameters": params}


def _check(spec: dict[str, Any], child: bringup.Child, exes: dict[str, tuple[str, str]]) -> None:
    want = _expected(child)
    assert spec["label"] == child.name
    assert (spec["package"], spec["executable"]) == exes[want["module"]]
    for key in ("arguments", "name", "namespace", "params_files", "parameters"):
        assert spec[key] == want[key], (child.name, key, spec[key], want[key])
    for r in spec["params_files"] + [v for v in spec["parameters"].values() if isinstance(v, _Ref)]:
        assert (REPO / "config" / r.name).is_file(), r  # installed with config/


def test_team_launch_files_hold_every_child_of_the_plan() -> None:
    exes = bringup.executables()
    for entry in bringup.LAUNCH_FILES:
        if entry.per_robot:
            continue
        children = bringup.plan(entry)
        specs = _table(PKG / "launch" / entry.name, "NODES")
        assert [s["label"] for s in specs] == [c.name for c in children]
        for spec, child in zip(specs, children, strict=True):
            _check(spec, child, exes)
        ends = _table(PKG / "launch" / entry.name, "END_WITH")
        assert ends == ("ref" if "lab_real.yaml" in " ".join(entry.argv) else "sim")  # a real roster: referee
    sim_team = _table(PKG / "launch" / "sim_team.launch.py", "NODES")
    assert {s["executable"] for s in sim_team} >= {"sim", "attacker", "defender", "view"}
    real = _table(PKG / "launch" / "real_team.launch.py", "NODES")
    assert "sim" not in {s["executable"] for s in real} and "referee" in {s["executable"] for s in real}


def test_robot_launch_file_holds_each_robots_own_processes() -> None:
    entry = next(e for e in bringup.LAUNCH_FILES if e.per_robot)
    children = bringup.plan(entry)
    robots = _table(PKG / "launch" / entry.name, "ROBOTS")
    assert list(robots) == [*(f"d{i}" for i in range(6)), "a"] == bringup.robot_names(entry)
    assert _table(PKG / "launch" / entry.name, "DEFAULT_ROBOT") == "d0"
    exes = bringup.executables()
    by_name = {c.name: c for c in children}
    for robot, specs in robots.items():
        # the robot's safety layer first (it guards the base before the robot commands), then the robot
        assert [s["label"] for s in specs] == [f"{robot}_safety", robot]
        assert all(s["namespace"] == f"/{robot}" for s in specs)
        assert specs[0]["executable"] == "safety"
        for spec in specs:
            _check(spec, by_name[spec["label"]], exes)
    assert robots["d3"][1]["parameters"]["id"] == 3 and robots["d3"][1]["executable"] == "defender"
    assert all("referee" != s["executable"] for specs in robots.values() for s in specs)


def test_bringup_package_installs_launch_files_and_config() -> None:
    xml = (PKG / "package.xml").read_text()
    assert "<name>formpursuit_bringup</name>" in xml and "<build_type>ament_python</build_type>" in xml
    for dep in ("formpursuit_nodes", "sim_bridge", "launch", "launch_ros", "ament_index_python"):
        assert f"<exec_depend>{dep}</exec_depend>" in xml, dep
    assert (PKG / "config").is_symlink() and (PKG / "config").resolve() == (REPO / "config").resolve()
    setup = (PKG / "setup.py").read_text()
    for target in ('"/launch", sorted(glob("launch/*.launch.py"))',
                   '"/config", sorted(glob("config/*.yaml"))',
                   '"/config/scenarios", sorted(glob("config/scenarios/*.yaml"))'):
        assert target in setup, target
    assert (PKG / "resource" / "formpursuit_bringup").is_file()


def test_a_module_without_an_executable_is_refused() -> None:
    child = bringup.Child("x", ["python", "-m", "formpursuit_nodes.nowhere", "--ros-args"])
    with pytest.raises(ValueError, match="no console_scripts entry"):
        bringup.node_spec(child, bringup.executables(), config_dir())
