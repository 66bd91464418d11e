"""``ros2 launch`` files for apt ROS 2 installations, generated from the Python launcher's plan.

    python -m formpursuit_nodes.launch.bringup write     # regenerate ros2_ws/src/formpursuit_bringup/launch/
    python -m formpursuit_nodes.launch.bringup check     # exit 1 if a committed file differs from the plan

``formpursuit-launch`` decides which processes a run needs
(``formpursuit_nodes.launch.launcher.build_children``); this module turns that plan, for a few fixed command
lines (:data:`LAUNCH_FILES`), into launch files of the ``formpursuit_bringup`` package: each child becomes a
``launch_ros`` ``Node`` with the same package executable (found in the ``console_scripts`` of
``ros2_ws/src/*/setup.py``), name, namespace, executor argument, parameter files and parameters.  Paths into
``config/`` become paths into the installed ``share/formpursuit_bringup/config``; the launcher's temporary
result file is dropped (``ros2 launch`` reads no outcome: the node that decides the episode ends the launch
when it exits).  The files are plain data plus a fixed body, so a test compares them with a fresh generation
and reads them by AST without the ``launch`` package (``tests/ros/test_bringup.py``); when the plan changes,
``write`` brings them along.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import os
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from formpursuit.settings.config import config_dir
from formpursuit.settings.roster import load_roster
from formpursuit_nodes.launch.launcher import RECORDER, REFEREE, TEAM, Child, build_children, parse_args

REPO = Path(__file__).resolve().parents[3]  # src/formpursuit_nodes/launch/bringup.py
WORKSPACE = REPO / "ros2_ws" / "src"
LAUNCH_DIR = WORKSPACE / "formpursuit_bringup" / "launch"
RESULT_PLACEHOLDER = Path("/nonexistent-formpursuit-result/result.json")
"""The result file handed to ``build_children`` (its path never reaches a launch file)."""


@dataclass(frozen=True)
class LaunchFile:
    """One generated file: its name, the launcher's command line it mirrors, what it is for, and whether it
    starts one robot's nodes (chosen by the launch argument ``robot``) instead of the whole plan."""

    name: str
    argv: tuple[str, ...]
    doc: str
    per_robot: bool = False
    own_files: bool = False
    """A lab's own launch file (``write --roster``): files outside ``config/`` (its roster, its parameter
    files) are named by their paths on this machine instead of refused."""


LAUNCH_FILES: tuple[LaunchFile, ...] = (
    LaunchFile("sim_team.launch.py",
               ("--roster", "config/rosters/lab.yaml", "--policy", "actor", "--seed", "0"),
               "the simulated lab: simulator (TurtleBot3 Burger bases, motion capture), attacker, six "
               "defenders, live view; ends when the simulator ends the episode"),
    LaunchFile("real_team.launch.py", ("--roster", "config/rosters/lab_real.yaml", "--policy", "actor"),
               "the real team on one computer: referee, attacker, six defenders, live view; ends when the "
               "referee ends the episode"),
    LaunchFile("robot.launch.py", ("--roster", "config/rosters/lab_real.yaml", "--policy", "actor"),
               "one robot's own nodes on its own computer (launch argument robot:=d0..d5 or a): the "
               "processes of the real team's plan in that robot's namespace", per_robot=True),
)


def executables() -> dict[str, tuple[str, str]]:
    """``module -> (package, executable)`` from the ``console_scripts`` of every package in ``ros2_ws``."""
    out: dict[str, tuple[str, str]] = {}
    for setup in sorted(WORKSPACE.glob("*/setup.py")):
        tree = ast.parse(setup.read_text(), filename=str(setup))
        package = setup.parent.name
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and " = " in node.value:
                exe, _, target = node.value.partition(" = ")
                module = target.split(":", 1)[0].strip()
                if exe.strip().isidentifier() and "." in module:
                    out[module] = (package, exe.strip())
    return out


def _config_ref(text: str, cfg: Path) -> str | None:
    """The config file name of an absolute path inside ``cfg`` (``None``: not one)."""
    path = Path(text)
    if not path.is_absolute():
        return None
    try:
        return path.resolve().relative_to(cfg.resolve()).as_posix()
    except ValueError:
        return None


class _Keys:
    """The team's key directory, read when the launch file runs from ``FORMPURSUIT_KEYS_DIR`` (written as
    ``_keys()``; never a path in the package: keys are made per team with ``formpursuit keys init`` and stay
    on the robots' computers)."""

    def __repr__(self) -> str:
        return "_keys()"


class _Config:
    """A reference to a file of the installed ``config/`` (written as ``_config(name)``)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def __repr__(self) -> str:
        return f"_config({self.name!r})"


def node_spec(child: Child, exes: dict[str, tuple[str, str]], cfg: Path,
              own_files: bool = False) -> dict[str, Any]:
    """One child of the plan as the data of a launch ``Node`` (``own_files``:
    :attr:`LaunchFile.own_files`)."""
    argv = child.argv
    if argv[1:2] != ["-m"]:
        raise ValueError(f"{child.name}: not a 'python -m module' child: {argv[:3]}")
    module = argv[2]
    if module not in exes:
        raise ValueError(f"{child.name}: module {module} has no console_scripts entry in "
                         "ros2_ws/src/*/setup.py (add one so ros2 launch can start it)")
    package, exe = exes[module]
    ros_at = argv.index("--ros-args")
    arguments = argv[3:ros_at]
    name = namespace = ""
    params_files: list[_Config | str] = []
    params: dict[str, Any] = {}
    rest = argv[ros_at + 1:]
    for flag, value in zip(rest[::2], rest[1::2], strict=True):
        if flag == "-r" and value.startswith("__node:="):
            name = value.split(":=", 1)[1]
        elif flag == "-r" and value.startswith("__ns:="):
            namespace = value.split(":=", 1)[1]
        elif flag == "--params-file":
            ref = _config_ref(value, cfg)
            if ref is None and not own_files:
                raise ValueError(f"{child.name}: parameter file {value} is not in config/")
            params_files.append(value if ref is None else _Config(ref))
        elif flag == "-p":
            key, _, text = value.partition(":=")
            parsed = yaml.safe_load(text)
            if key == "result_file":
                continue  # the launcher's own temporary file
            if key == "keys_dir":
                params[key] = _Keys()  # this run's keys: the lab's own, named where the file is launched
                continue
            if isinstance(parsed, str) and (ref := _config_ref(parsed, cfg)) is not None:
                params[key] = _Config(ref)
            elif (isinstance(parsed, str) and Path(parsed).is_absolute() and Path(parsed).exists()
                  and not own_files):
                # a file of this machine (a topic name like /{robot}/cmd_vel_team is absolute too, not a file)
                raise ValueError(f"{child.name}: parameter {key} names a path outside config/: {parsed}")
            else:
                params[key] = parsed
        else:
            raise ValueError(f"{child.name}: unexpected ROS argument {flag} {value}")
    return {"label": child.name, "package": package, "executable": exe, "name": name, "namespace": namespace,
            "arguments": list(arguments), "params_files": params_files, "parameters": params}


def plan(entry: LaunchFile) -> list[Child]:
    """The launcher's children for ``entry``'s command line (no recorder: ``ros2 launch`` users record with
    the recorder executable or ``ros2 bag``)."""
    return _plan(entry)[1]


def robot_names(entry: LaunchFile) -> list[str]:
    """The robots of ``entry``'s command line: the defenders, then the attacker."""
    args = _plan(entry)[0]
    return [f"{args.robot_prefix}{i}" for i in range(args.defenders)] + [args.attacker_robot]


def _plan(entry: LaunchFile) -> tuple[argparse.Namespace, list[Child]]:
    cwd = Path.cwd()
    try:
        os.chdir(REPO)  # the command lines name config/ relative to the repository
        argv = list(entry.argv)
        with tempfile.TemporaryDirectory() as keys:  # --real needs keys: the file names them at launch
            roster = argv[argv.index("--roster") + 1] if "--roster" in argv else None
            real = "--real" in argv or (roster is not None and load_roster(roster).backend == "real")
            if real and not {"--keys", "--no-auth"} & set(argv):
                argv += ["--keys", keys]
            args = parse_args(argv)
            children = build_children(args, RESULT_PLACEHOLDER)
    finally:
        os.chdir(cwd)
    bad = [c.name for c in children if c.name in (RECORDER, TEAM)]
    if bad:
        raise ValueError(f"{entry.name}: the plan has {bad}, which launch files do not carry")
    return args, children


def _namespace_of(child: Child) -> str:
    ns = next((a for a in child.argv if a.startswith("__ns:=")), "__ns:=/")
    return ns.split(":=", 1)[1].strip("/")


def _fmt(value: Any, indent: int) -> str:
    pad = " " * indent
    if isinstance(value, dict):
        if not value:
            return "{}"
        items = [f"{pad}    {k!r}: {_fmt(v, indent + 4)}," for k, v in value.items()]
        return "{\n" + "\n".join(items) + f"\n{pad}}}"
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        items = [f"{pad}    {_fmt(v, indent + 4)}," for v in value]
        return "[\n" + "\n".join(items) + f"\n{pad}]"
    return repr(value)


HEADER = '''"""{doc}.

Generated by `python -m formpursuit_nodes.launch.bringup write` from the plan of
`formpursuit-launch {argv}`
(formpursuit_nodes.launch.launcher.build_children).  Do not edit: regenerate it; tests/ros/test_bringup.py
checks that it matches the plan.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _config(name):
    """A file of config/ as the formpursuit_bringup package installs it."""
    return os.path.join(get_package_share_directory("formpursuit_bringup"), "config", name)


def _keys():
    """The team's key directory (`formpursuit keys init DIR ...`), from the environment."""
    path = os.environ.get("FORMPURSUIT_KEYS_DIR", "")
    if not path:
        raise RuntimeError("set FORMPURSUIT_KEYS_DIR to the team's key directory (formpursuit keys init "
                           "DIR --names ...): a real team authenticates its messages")
    return path


'''

BODY = '''

def _node(spec):
    return Node(package=spec["package"], executable=spec["executable"], name=spec["name"],
                namespace=spec["namespace"], arguments=spec["arguments"],
                parameters=[*spec["params_files"], spec["parameters"]], output="screen",
                emulate_tty=True, sigterm_timeout="5", sigkill_timeout="5")


def _actions(specs):
    actions = []
    for spec in specs:
        node = _node(spec)
        actions.append(node)
        if spec["label"] == END_WITH:  # the node that decides the episode ends the launch
            actions.append(RegisterEventHandler(OnProcessExit(
                target_action=node, on_exit=[EmitEvent(event=Shutdown(reason=spec["label"] + " exited"))])))
    return actions
'''

TEAM_TAIL = '''

def generate_launch_description():
    return LaunchDescription(_actions(NODES))
'''

ROBOT_TAIL = '''

def _robot(context):
    robot = LaunchConfiguration("robot").perform(context)
    if robot not in ROBOTS:
        raise RuntimeError(f"robot:={robot} is none of {', '.join(ROBOTS)}")
    return _actions(ROBOTS[robot])


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("robot", default_value=DEFAULT_ROBOT,
                              description="this computer's robot: " + ", ".join(ROBOTS)),
        OpaqueFunction(function=_robot),
    ])
'''


def render(entry: LaunchFile) -> str:
    """The text of ``entry``'s launch file."""
    exes = executables()
    cfg = config_dir()
    children = plan(entry)
    deciding = next((c.name for c in children if c.name in ("sim", REFEREE)), None)
    head = HEADER.format(doc=entry.doc[0].upper() + entry.doc[1:], argv=" ".join(entry.argv))
    if not entry.per_robot:
        specs = [node_spec(c, exes, cfg, entry.own_files) for c in children]
        data = f"END_WITH = {deciding!r}\n\nNODES = {_fmt(specs, 0)}\n"
        return head + data + BODY + TEAM_TAIL
    # each robot's own processes: those in its namespace (its node, and e.g. its safety layer); the
    # team-wide ones (referee, view) stay on the operator's computer
    names = robot_names(entry)
    robots = {r: [node_spec(c, exes, cfg, entry.own_files) for c in children if _namespace_of(c) == r]
              for r in names}
    empty = [r for r, specs in robots.items() if not specs]
    if empty:
        raise ValueError(f"{entry.name}: no process of the plan runs in the namespace of {empty}")
    first = names[0]
    data = f"END_WITH = None\nDEFAULT_ROBOT = {first!r}\n\nROBOTS = {_fmt(robots, 0)}\n"
    return head + data + BODY + ROBOT_TAIL


def for_roster(roster: str | Path) -> tuple[LaunchFile, ...]:
    """:data:`LAUNCH_FILES` for a lab's own roster: the same command lines with that file, simulated for
    ``sim_team.launch.py`` (a rehearsal, ``--sim``) and real for the others (``--real``)."""
    out = []
    for entry in LAUNCH_FILES:
        argv = list(entry.argv)
        argv[argv.index("--roster") + 1] = str(Path(roster).resolve())
        argv.append("--sim" if entry.name == "sim_team.launch.py" else "--real")
        out.append(dataclasses.replace(entry, argv=tuple(argv), own_files=True))
    return tuple(out)


def write(out_dir: Path = LAUNCH_DIR, entries: Sequence[LaunchFile] = LAUNCH_FILES) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for entry in entries:
        path = out_dir / entry.name
        path.write_text(render(entry))
        paths.append(path)
    return paths


def check(out_dir: Path = LAUNCH_DIR) -> list[str]:
    """The launch files in ``out_dir`` that differ from a fresh generation (empty: all match)."""
    return [e.name for e in LAUNCH_FILES
            if not (out_dir / e.name).is_file() or (out_dir / e.name).read_text() != render(e)]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="formpursuit-bringup", description=__doc__.split("\n\n")[0])
    ap.add_argument("action", choices=("write", "check"))
    ap.add_argument("--out", default=str(LAUNCH_DIR), help="folder of the launch files")
    ap.add_argument("--roster", default="", metavar="FILE.yaml",
                    help="write: the launch files of this roster (a lab's own) instead of the shipped lab's; "
                         "give --out a folder of your own")
    ns = ap.parse_args(sys.argv[1:] if argv is None else argv)
    if ns.roster and (ns.action != "write" or Path(ns.out).resolve() == LAUNCH_DIR.resolve()):
        ap.error("--roster writes a lab's own launch files: use it with write and an --out folder of your "
                 "own")
    if ns.action == "write":
        entries = for_roster(ns.roster) if ns.roster else LAUNCH_FILES
        try:
            paths = write(Path(ns.out), entries)
        except SystemExit as exc:  # the launcher refused the roster's command line (its message is printed)
            return int(exc.code or 2)
        for path in paths:
            print(f"formpursuit-bringup: wrote {path}")
        return 0
    stale = check(Path(ns.out))
    if stale:
        print(f"formpursuit-bringup: {', '.join(stale)} differ from the launcher's plan; run "
              "`python -m formpursuit_nodes.launch.bringup write`", file=sys.stderr)
        return 1
    print("formpursuit-bringup: every launch file matches the launcher's plan")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
