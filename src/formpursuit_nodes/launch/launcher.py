"""Python launcher (no ``ros2 launch`` in the wheels): simulator, attacker, one process per defender.

    formpursuit-launch --defenders 6 --policy schedule --seed 0 --timeout 60

Everything runs inside ONE network namespace (``unshare -n``, only ``lo``) with a loopback environment
(``formpursuit_nodes.launch.processes``: unique ``ROS_DOMAIN_ID``, loopback Fast DDS profile); the launcher
re-runs itself inside the namespace.  Robots are ``d0..d{N-1}`` and ``a``; each process gets its own namespace
and a log prefix ``[name]``.  The run ends when the simulator reports the episode's end, at the wall-time
bound, or on Ctrl-C; every child is stopped by PID (SIGINT, SIGTERM, SIGKILL to its own process group).
Exit status 0 iff the attacker was captured.  ``--record FILE.mcap`` adds a recorder node (started first,
stopped last) that writes every topic of the run to an MCAP file (``formpursuit-replay``,
``formpursuit-plot-run`` and Foxglove read it).

Every robot (defenders and attacker) gets a safety layer (``formpursuit_nodes.robot.safety_node``, child
``<robot>_safety``, started before the robot's node): the robot's node publishes on
``/<robot>/cmd_vel_team`` (``via_safety``), the safety node forwards fresh, clamped commands to the base's
``/<robot>/cmd_vel`` and sends zero when they stop (``--cmd-timeout``), on an e-stop
(``formpursuit-estop``) and when it ends.  Children die with the launcher whatever ends it: a parent-death
signal and a watchdog pipe (``formpursuit_nodes.launch.processes.child_guard``, ``watchdog_pipe``); SIGHUP
stops the run as Ctrl-C does.  At the end the robots' nodes stop first, then the safety layers, then the
recorder.

``--only HOST[,HOST]`` starts only the children of those computers (``Child.host``: a robot's name for its
node and safety layer, ``station`` for the simulator, referee, recorder and commander), in this shell's ROS
environment like ``--real``: one robot computer of a team (``docs/architecture.md``).

``--single-process`` hosts every defender node in one process (``formpursuit_nodes.robot.team_node``, one
executor), as the paper's laptop ran them; ``--executor events|single`` picks every node's rclpy executor
(``events``, rclpy's C++ events executor, by default: it needs about half the CPU of the Python one, see
``bench/bench_ros.py``).  ``--plot DIR`` draws the recorded run (trajectories, shape parameters) at the end.

A live-view node (``formpursuit_nodes.station.view_node``) publishes every defender's formation, the protected
disk and the capture and communication radii as markers on ``/formpursuit/markers``; every robot node
reports its health on ``/diagnostics``, and the simulator (or the referee) starts the episode only once
every report is healthy.

``--commander SCRIPT.yaml`` adds the shape commander (``formpursuit_nodes.station.commander_node``) and makes
the defenders' policy ``commander``.

The team comes from a roster (``--roster FILE``, :mod:`formpursuit.settings.roster`; default
``config/rosters/paper.yaml``): every robot's name, role, backend, mocap body, base model, command topic and
type and turn-rate limit, and the configuration and parameter files of the deployment.  The launcher hands
each node what the roster says of its robot (``formpursuit_nodes.kit.roster``), the top speeds of the
configuration and its tick rate ``1 / world.dt``, and refuses a parameter file that sets any of them
(``roster_key_problem``).  ``--defenders``, ``--robot-prefix``, ``--attacker-robot``, ``--base`` and
``--real`` override the roster for one run.

Real robots (a real roster, or ``--real``; the paper's experiment: TurtleBot3 bases under motion capture):

    formpursuit-launch --roster config/rosters/lab_real.yaml --keys lab_keys

starts no simulator and no network namespace: the nodes run in this shell's ROS environment (its
``ROS_DOMAIN_ID``, the lab network), read ``/vrpn_mocap/<body>/pose`` (``geometry_msgs/PoseStamped``, best
effort, as the vrpn_mocap driver publishes them; run the driver with one tracker per robot, named like the
robots unless the roster gives a body) and drive each base's command topic (``geometry_msgs/TwistStamped``,
reliable, TurtleBot3 on Jazzy, unless the roster says ``Twist``).  The referee node
(``formpursuit_nodes.station.referee_node``) stands in for the simulator's judgement: it announces the start
once every robot's mocap pose is fresh, decides capture, breach and timeout from the poses with the
simulator's rule, and the robots hold still at the end; the exit status says whether the attacker was
captured.  A real run refuses to start with a robot on the simulator's ideal base, a base that cannot drive
the planned speed or turn rate, or without an arena configuration (``real_problem``).  ``--no-referee``:
nobody announces the start, the robots move as soon as their poses are fresh and run until Ctrl-C or
``--timeout``.  Each node sends a final zero command; initial estimates are each robot's own guess (centred
on itself, facing the attacker).

Authentication (docs/security.md): ``--keys DIR`` (made by ``formpursuit keys init``) gives every node
the key directory, so shape estimates and the episode status are signed and verified; ``--auth`` makes
fresh keys for a simulated run; ``--real`` refuses to start without ``--keys`` unless ``--no-auth``.
Fault experiments (simulation only): ``--rogue MODES[:ID]`` (a publisher without keys,
``formpursuit_nodes.station.rogue_node``), ``--rogue-defender ID`` (a teammate that lies with its valid key),
``--kill NAME@T`` (SIGKILL a robot T s after the start), ``--faults SPEC`` (a relay with loss, delay,
jitter, reordering and duplication between the poses and shape topics and the defenders,
``formpursuit_nodes.station.relay_node``); ``--trim-f F`` sets the defenders' W-MSR trimming.

Initial estimates (simulation): defender ``i`` starts from ``theta_i`` of episode ``--episode`` of
``--seed`` in ``formpursuit.world.spawn.spawn`` (the simulator node places the robots from the same
call).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from formpursuit.settings.config import Config, config_dir, load_config
from formpursuit.settings.roster import BASE_LIMITS, Roster, RosterRobot
from formpursuit.world.spawn import episode_rngs, spawn
from formpursuit_msgs_py.topics import (
    DEFAULT_POSE_TOPIC_TEMPLATE,
    DEFAULT_SHAPE_ESTIMATE_TOPIC_TEMPLATE,
    DEFAULT_TEAM_COMMAND_TOPIC_TEMPLATE,
)
from formpursuit_nodes.kit.shutdown import WATCHDOG_FD_VARIABLE, watch_parent
from formpursuit_nodes.launch.processes import (
    caught_stop_signals,
    child_guard,
    loopback_env,
    netns_argv,
    probe_netns,
    run_bounded,
    stop_processes,
    watchdog_pipe,
)

INNER_FLAG = "--inside-namespace"
FAULTY_PREFIX = "/faulty"
"""``--faults``: the relay republishes every pose and shape topic under this prefix for the defenders."""
REFEREE = "ref"
"""Name of the referee child of a real run (it decides the episode, as the simulator does in simulation)."""
RECORDER = "rec"
"""Name of the recorder child; it starts first and is stopped last, so it sees the final commands."""
VIEW = "view"
"""Name of the live-view child (``formpursuit_nodes.station.view_node``: markers on
``/formpursuit/markers``)."""
STARTUP_MARGIN_S = 60.0
"""Wall time allowed on top of the episode timeout for start-up (imports, discovery) [s]."""


STATION = "station"
"""Host of the children that belong to no robot (simulator, referee, recorder, commander):
``--only station``."""
SAFETY_SUFFIX = "_safety"
"""A robot's safety layer is the child ``<robot>_safety`` (node ``/<robot>/safety``)."""
ARENA_FIELD_M = (1.0, 20.0)
"""``--real``: each side of the world's field must lie in this range [m] (a lab room)."""
ARENA_R_CAP_M = (0.05, 0.5)
"""``--real``: the capture radius must lie in this range [m] (robot-sized, not the paper's 1 m)."""


@dataclass(frozen=True)
class Child:
    """One process of the plan: its name (log prefix), its command line and the computer it belongs to
    (a robot's name, or ``STATION``: ``--only`` selects by it)."""

    name: str
    argv: list[str]
    host: str = STATION


def _ros_args(
    params_files: Sequence[Path | None], node: str, ns: str, params: dict[str, object]
) -> list[str]:
    """``--ros-args``: node name, namespace, parameter files (later ones win), then ``-p`` overrides."""
    out = ["--ros-args", "-r", f"__node:={node}", "-r", f"__ns:=/{ns}"]
    for path in params_files:
        if path is not None:
            out += ["--params-file", str(path)]
    for key, value in params.items():
        if isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, list):
            text = "[" + ",".join(repr(float(v)) for v in value) + "]"
        else:
            text = str(value)
        out += ["-p", f"{key}:={text}"]
    return out


TEAM = "team"
"""Name of the child that hosts every defender with ``--single-process``."""


ROSTER_KEYS: dict[str, tuple[str, ...]] = {
    "defender": ("v_max", "omega_max", "stamped_cmd", "command_topic_template", "rate_hz", "team_size",
                 "robot_prefix", "attacker_robot", "mocap_bodies"),
    "attacker": ("v_max", "omega_max", "stamped_cmd", "command_topic_template", "rate_hz", "team_size",
                 "robot", "defender_prefix", "mocap_bodies"),
    "safety": ("v_max", "omega_max", "stamped_cmd", "command_topic_template", "robot", "mocap_bodies",
               "collision_filter", "radius", "avoid", "margin", "barrier_rate", "sense_range", "lead",
               "pair_share", "arena_half_x", "arena_half_y"),
    "sim_bridge": ("base_model", "defender_v_max", "defender_omega_max", "attacker_v_max",
                   "attacker_omega_max", "stamped_cmd", "command_topic_template", "team_size",
                   "robot_prefix", "attacker_robot", "mocap_bodies", "roster", "body_radii"),
    "referee": ("stamped_cmd", "command_topic_template", "team_size", "robot_prefix", "attacker_robot",
                "mocap_bodies", "body_radii"),
    "recorder": ("stamped_cmd", "command_topic_template", "team_size", "robot_prefix", "attacker_robot",
                 "mocap_bodies"),
    "view": ("team_size", "robot_prefix", "attacker_robot", "mocap_bodies"),
}
"""Node parameters whose one source is the roster (or, for speeds, the tick rate and the bodies, the
configuration): a parameter file that sets one is refused (:func:`roster_key_problem`), so no file says
otherwise unseen."""


def roster_key_problem(args: argparse.Namespace) -> str:
    """Why the parameter files of the run must not be used (empty: they may): one of them sets a key the
    roster owns (:data:`ROSTER_KEYS`) for a node of the run."""
    from formpursuit_nodes.kit.params import params_from_files

    pdir = Path(args.params_dir) if args.params_dir else config_dir()
    files = [*(pdir / f"ros_{n}.yaml" for n in ("defender", "attacker", "sim")), *map(Path, args.params_file)]
    missing = [str(f) for f in files[3:] if not f.is_file()]
    if missing:
        return f"--params-file: no such file {missing[0]}"
    roster = args.roster
    nodes = [("sim_bridge", "/sim/sim_bridge"), ("referee", "/referee/referee"),
             ("recorder", "/recorder/recorder"), ("view", "/view/view")]
    for r in roster.robots:  # every robot's own node and safety layer (a file may name one robot's section)
        nodes += [(r.role, f"/{r.name}/{r.role}"), ("safety", f"/{r.name}/safety")]
    for path in (f for f in files if f.is_file()):
        for node, fqn in nodes:
            owned = sorted(set(params_from_files([path], fqn)) & set(ROSTER_KEYS[node]))
            if owned:
                return (f"{path} sets {', '.join(owned)} for the {node} node: the roster says these (each "
                        f"robot's turn rate, base, command topic and type, mocap body; the top speeds, "
                        f"the tick rate and the bodies are the configuration's): edit the roster "
                        f"({roster.source}) instead")
    return ""


def roster_path(args: argparse.Namespace, workdir: Path) -> Path:
    """The file the simulator node reads the run's roster from: the roster file itself when the flags left
    its robots as they are (a rehearsal's ``--sim`` changes only the backend, which the simulator does not
    read), else the run's own copy in ``workdir``."""
    from dataclasses import replace

    from formpursuit.settings.roster import load_roster

    def robots(roster: Roster) -> list[RosterRobot]:
        return [replace(r, backend="sim") for r in roster.robots]

    if args.roster.source != "flags" and Path(args.roster.source).is_file():
        if robots(load_roster(args.roster.source)) == robots(args.roster):
            return Path(args.roster.source).resolve()
    return args.roster.write(workdir / "roster.yaml").resolve()


def build_children(args: argparse.Namespace, result_file: Path, workdir: Path | None = None) -> list[Child]:
    """The simulator, the attacker and the defenders, in start order.  ``--single-process`` puts the
    defenders' arguments in ``workdir/team_nodes.json`` (default: beside ``result_file``) for one child."""
    from formpursuit_nodes.kit.roster import (
        bodies_param,
        command_template,
        guard_params,
        radii_param,
        robot_params,
    )
    from formpursuit_nodes.kit.roster import sim_params as roster_sim_params

    cfg = load_config(args.config, scenario=args.scenario)
    roster = args.roster
    n = roster.team_size
    s0 = spawn(cfg, n, episode_rngs(args.seed, 1, offset=args.episode))
    pdir = Path(args.params_dir) if args.params_dir else config_dir()

    extra = [Path(f).resolve() for f in args.params_file]

    def pfile(name: str) -> list[Path | None]:
        path = pdir / name
        return [path if path.is_file() else None, *extra]

    common: dict[str, object] = {"scenario": args.scenario}
    bodies = bodies_param(roster)  # when a robot's mocap body is not its name: every node that reads poses
    tracked: dict[str, object] = {"mocap_bodies": bodies} if bodies else {}
    stamped = roster.robots[0].stamped  # one command type and topic pattern for the team (the roster checks)
    cmd_template = command_template(roster.robots[0])
    if args.config:
        common["config"] = str(Path(args.config).resolve())
    keys = keys_dir_of(args, workdir or result_file.parent)
    if keys is not None:
        common["keys_dir"] = str(keys)
    py = sys.executable
    ex = ["--executor", args.executor]
    dp, att = args.robot_prefix, args.attacker_robot
    sim_params = {**common, "team_size": n, "seed": args.seed, "episode": args.episode,
                  "result_file": str(result_file), "wait_for_recorder": bool(args.record),
                  "wait_for_health": True}
    if args.timeout:
        sim_params["episode_timeout"] = float(args.timeout)
    children: list[Child] = []  # the commander and the recorder (if any) first: they wait for the start
    if args.commander:
        cmd_params = {**common, "script": str(Path(args.commander).resolve())}
        children.append(Child("cmdr", [py, "-m", "formpursuit_nodes.station.commander_node", *ex,
                                       *_ros_args(extra, "shape_commander", "commander", cmd_params)]))
    if args.record:
        info = {"scenario": args.scenario, "config": common.get("config", ""), "seed": args.seed,
                "episode": args.episode, "defenders": n, "policy": args.policy, "robot_prefix": dp,
                "attacker_robot": att, "real": bool(args.real), "radii": roster.radii(cfg)}
        rec_params = {"output": str(Path(args.record).resolve()), "team_size": n, "robot_prefix": dp,
                      "attacker_robot": att, "stamped_cmd": stamped, "command_topic_template": cmd_template,
                      **tracked,
                      "run_info": "'" + json.dumps(info).replace("'", "''") + "'"}  # a YAML string
        children.append(Child(RECORDER, [py, "-m", "formpursuit_nodes.station.recorder_node", *ex,
                                         *_ros_args(extra, "recorder", "recorder", rec_params)]))
    # --real: no simulator (mocap and bases are real); the referee judges the mocap poses and announces the
    # start, or (--no-referee) nobody does and the robots start at once.
    start: dict[str, object] = {"wait_for_start": False} if args.real and args.no_referee else {}
    team_topic = DEFAULT_TEAM_COMMAND_TOPIC_TEMPLATE  # robots command their safety layer, it the base
    start["via_safety"] = True
    start["team_topic_template"] = team_topic

    def safety(robot: str, attacker: bool) -> Child:
        lim = {k: v for k, v in robot_params(roster, robot, cfg).items() if k != "rate_hz"}
        guard = guard_params(roster, robot, cfg)  # the collision filter, where the robots have bodies
        params = {**lim, **guard, **(tracked if guard else {}), "robot": robot,
                  "team_topic_template": team_topic, "cmd_timeout": float(args.cmd_timeout)}
        if "keys_dir" in common:  # with keys, only a signed e-stop release frees the base
            params["keys_dir"] = common["keys_dir"]
        return Child(f"{robot}{SAFETY_SUFFIX}", [py, "-m", "formpursuit_nodes.robot.safety_node", *ex,
                                               *_ros_args(extra, "safety", robot, params)], host=robot)
    if args.real and not args.no_referee:
        ref_params = {**common, "team_size": n, "robot_prefix": dp, "attacker_robot": att,
                      "stamped_cmd": stamped, "command_topic_template": cmd_template, **tracked,
                      "ready_topic_template": team_topic,  # a robot's node is up once it commands
                      "result_file": str(result_file), "ready_timeout": STARTUP_MARGIN_S,
                      "attacker_commands": not args.no_attacker, "wait_for_recorder": bool(args.record)}
        if radii_param(roster):  # robots with a radius of their own (the others: the configuration's)
            ref_params["body_radii"] = radii_param(roster)
        if args.timeout:
            ref_params["episode_timeout"] = float(args.timeout)
        children.append(Child(REFEREE, [py, "-m", "formpursuit_nodes.station.referee_node", *ex,
                                        *_ros_args(extra, "referee", "referee", ref_params)]))
    if not args.real:
        sim_params.update({**roster_sim_params(roster), "ready_topic_template": team_topic,
                           "roster": str(roster_path(args, workdir or result_file.parent))})
        children.append(Child("sim", [py, "-m", "sim_bridge.sim_node", *ex,
                                      *_ros_args(pfile("ros_sim.yaml"), "sim_bridge", "sim", sim_params)]))
    if not args.no_attacker:
        att_params = {**common, **start, **robot_params(roster, att, cfg), "team_size": n, "robot": att,
                      "defender_prefix": dp, **tracked, "seed": args.seed, "episode": args.episode}
        if args.attacker:
            where, sep, cls = args.attacker.rpartition(":")
            att_params["strategy"] = (f"{Path(where).resolve()}:{cls}" if sep and where.endswith(".py")
                                      else args.attacker)
        children.append(safety(att, attacker=True))
        children.append(Child(att, [py, "-m", "formpursuit_nodes.robot.attacker_node", *ex,
                                    *_ros_args(pfile("ros_attacker.yaml"), "attacker", att, att_params)],
                              host=att))
    if args.faults:
        relay = {"team_size": n, "robot_prefix": dp, "attacker_robot": att, **tracked,
                 "prefix": FAULTY_PREFIX, "faults": args.faults, "seed": args.seed}
        children.append(Child("relay", [py, "-m", "formpursuit_nodes.station.relay_node", *ex,
                                        *_ros_args(extra, "fault_relay", "relay", relay)]))
    if args.rogue:
        modes, _, victim = args.rogue.partition(":")
        rogue = {**{k: v for k, v in common.items() if k != "keys_dir"}, "mode": modes,
                 "victim": int(victim or 0), "team_size": n, "robot_prefix": dp, "attacker_robot": att,
                 **tracked}
        children.append(Child("rogue", [py, "-m", "formpursuit_nodes.station.rogue_node", *ex,
                                        *_ros_args(extra, "rogue", "rogue", rogue)]))
    team: list[list[str]] = []
    for i in range(n):
        params = {**common, **start, **robot_params(roster, f"{dp}{i}", cfg), "id": i, "team_size": n,
                  "policy": args.policy, "seed": args.seed + i, "robot_prefix": dp, "attacker_robot": att,
                  **tracked}
        if args.trim_f is not None:
            params["trim_f"] = args.trim_f
        if args.faults:
            params["pose_input_template"] = FAULTY_PREFIX + DEFAULT_POSE_TOPIC_TEMPLATE
            params["shape_input_template"] = FAULTY_PREFIX + DEFAULT_SHAPE_ESTIMATE_TOPIC_TEMPLATE
        if args.rogue_defender == i:
            params["adversary"] = "away"
        if not args.real:  # the simulator places the robots where episode --episode of --seed starts
            params["initial_theta"] = s0.theta[0, i].tolist()
        if args.weights:
            params["weights"] = str(Path(args.weights).resolve())
        team.append(_ros_args(pfile("ros_defender.yaml"), "defender", f"{dp}{i}", params))
    children += [safety(f"{dp}{i}", attacker=False) for i in range(n)]
    if args.single_process:
        spec = (workdir or result_file.parent) / "team_nodes.json"
        spec.write_text(json.dumps(team, indent=1))
        children.append(Child(TEAM, [py, "-m", "formpursuit_nodes.robot.team_node",
                                     *ex, "--node-args", str(spec)]))
    else:
        children += [Child(f"{dp}{i}", [py, "-m", "formpursuit_nodes.robot.defender_node", *ex, *ros],
                           host=f"{dp}{i}") for i, ros in enumerate(team)]
    # the live view (markers of every defender's formation, for Foxglove / RViz and the recording)
    view_params = {**common, "team_size": n, "robot_prefix": dp, "attacker_robot": att, **tracked}
    children.append(Child(VIEW, [py, "-m", "formpursuit_nodes.station.view_node", *ex,
                                 *_ros_args(extra, "view", "view", view_params)]))
    if args.only:
        children = [c for c in children if c.host in args.only]
    return children


KEY_NAMES_EXTRA = ("sim", "ref", "cmdr", "operator")
"""Principals of a run besides the robots: the simulator and the referee (they sign the episode status),
the shape commander and the operator (``formpursuit-estop --keys``: a release must be signed)."""


def keys_dir_of(args: argparse.Namespace, workdir: Path) -> Path | None:
    """The run's key directory: ``--keys DIR``; with ``--auth`` alone a fresh one in ``workdir`` (keys for
    every robot and for :data:`KEY_NAMES_EXTRA`, gone with the run); else ``None`` (no authentication)."""
    if args.no_auth:
        return None
    if args.keys:
        return Path(args.keys).resolve()
    if not args.auth:
        return None
    from formpursuit.security.keys import init_keys

    d = workdir / "keys"
    if not d.is_dir():
        names = [f"{args.robot_prefix}{i}" for i in range(args.defenders)]
        init_keys(d, [*names, args.attacker_robot, *KEY_NAMES_EXTRA])
    return d.resolve()


def child_env(base: dict[str, str]) -> dict[str, str]:
    """``base`` plus ``sim_bridge`` on ``PYTHONPATH`` when it is not installed (a source checkout)."""
    env = dict(base)
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    try:
        found = importlib.util.find_spec("sim_bridge.sim_node") is not None
    except ImportError:
        found = False
    if not found:
        outer = Path(__file__).resolve().parents[3] / "sim_bridge"  # <repo>/src/formpursuit_nodes/launch/
        if (outer / "sim_bridge" / "__init__.py").is_file():
            env["PYTHONPATH"] = os.pathsep.join(p for p in (str(outer), env.get("PYTHONPATH", "")) if p)
    return env


def _pump(name: str, stream: IO[bytes], out: IO[str], lock: threading.Lock,
          started: threading.Event | None = None) -> None:
    for raw in iter(stream.readline, b""):
        line = raw.decode(errors="replace").rstrip("\n")
        if started is not None and name in ("sim", REFEREE) and "episode running" in line:
            started.set()
        with lock:
            out.write(f"[{name}] {line}\n")
            out.flush()
    stream.close()


def _kill_later(procs: dict[str, subprocess.Popen[bytes]], name: str, after_s: float,
                started: threading.Event, stop: threading.Event, out: IO[str], lock: threading.Lock) -> None:
    """``--kill``: SIGKILL ``name``'s process group ``after_s`` after the episode started (no final command:
    the robot died)."""
    import signal

    while not started.wait(0.05):
        if stop.is_set():
            return
    if stop.wait(after_s) or name not in procs:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(procs[name].pid, signal.SIGKILL)
    with lock:
        out.write(f"formpursuit-launch: killed {name} {after_s:.2f} s after the start\n")
        out.flush()


def run_inside(args: argparse.Namespace, env: dict[str, str]) -> int:
    """Start every process here (already isolated), wait for the episode's end, stop all, report."""
    procs: dict[str, subprocess.Popen[bytes]] = {}
    threads: list[threading.Thread] = []
    lock = threading.Lock()
    started, stopping = threading.Event(), threading.Event()
    with caught_stop_signals(hangup=True) as flag, \
            tempfile.TemporaryDirectory(prefix="formpursuit_launch_") as tmp:
        watch_parent(lambda: flag(signal.SIGHUP, None))  # the outer launcher is gone: stop as on a hang-up
        read_fd, write_fd = watchdog_pipe()  # children watch it: EOF = this launcher is gone, however
        result_file = Path(args.result_file) if args.result_file else Path(tmp) / "result.json"
        with contextlib.suppress(FileNotFoundError):
            result_file.unlink()
        children = build_children(args, result_file, Path(tmp))
        bound = (args.timeout or load_config(args.config, scenario=args.scenario).world.timeout_s)
        deadline = time.monotonic() + bound + STARTUP_MARGIN_S
        t0 = time.monotonic()
        try:
            for child in children:
                cenv = {**child_env(env), WATCHDOG_FD_VARIABLE: str(read_fd)}
                proc = subprocess.Popen(child.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        env=cenv, start_new_session=True, pass_fds=(read_fd,),
                                        preexec_fn=child_guard)
                procs[child.name] = proc
                print(f"formpursuit-launch: started {child.name} (pid {proc.pid})", flush=True)
                assert proc.stdout is not None
                th = threading.Thread(target=_pump, args=(child.name, proc.stdout, sys.stdout, lock, started),
                                      daemon=True)
                th.start()
                threads.append(th)
            if args.kill_at is not None:
                kill_args = (procs, *args.kill_at, started, stopping, sys.stdout, lock)
                threading.Thread(target=_kill_later, args=kill_args, daemon=True).start()
            sim = procs.get("sim") or procs.get(REFEREE)  # whoever decides the episode's end
            if sim is None and not args.only:  # --real --no-referee: nobody decides the end: run until
                deadline = time.monotonic() + bound  # Ctrl-C or --timeout (a robot computer: + start-up)
            while not flag.stop and (sim is None or sim.poll() is None) and time.monotonic() < deadline:
                time.sleep(0.1)
            sim_done = sim is not None and sim.poll() is not None
            reason = ("interrupted" if flag.stop else "episode ended" if sim_done
                      else "wall-time bound reached")
        finally:  # a second signal only sets the flag again: it cannot interrupt this clean-up
            stopping.set()
            # the robots' nodes first, then their safety layers (the last word to a base is theirs: zero),
            # the recorder last (it hears both)
            last = {k for k in procs if k.endswith(SAFETY_SUFFIX)} | {RECORDER}
            stop_processes([p for k, p in procs.items() if k not in last], args.grace, whole_group=True)
            stop_processes([p for k, p in procs.items() if k.endswith(SAFETY_SUFFIX)], args.grace,
                           whole_group=True)
            stop_processes([p for k, p in procs.items() if k == RECORDER], args.grace, whole_group=True)
            for th in threads:
                th.join(timeout=2.0)
            os.close(read_fd)
            os.close(write_fd)
        wall = time.monotonic() - t0
        result = json.loads(result_file.read_text()) if result_file.is_file() else None
    codes = {name: p.returncode for name, p in procs.items()}
    if args.only and "station" not in args.only:
        print(f"formpursuit-launch: {', '.join(sorted(procs))} on this computer stopped ({reason}, "
              f"{wall:.1f} s wall); exit codes {codes}")
        return 0
    if args.real and args.no_referee:
        print(f"formpursuit-launch: real run of {args.defenders} defenders stopped ({reason}, "
              f"{wall:.1f} s wall); exit codes {codes}")
        return 0
    if result is None:
        print(f"formpursuit-launch: no outcome ({reason}, {wall:.1f} s wall); exit codes {codes}")
        return 3
    where = "real run" if args.real else f"seed {result.get('seed')}"
    print(f"formpursuit-launch: {result['state']} at t = {result['time_s']:.2f} s "
          f"(capturer {result['capturer_id']}, {where}, {result['team_size']} defenders, "
          f"policy {args.policy}); {reason}, {wall:.1f} s wall")
    return 0 if result["state"] == "captured" else 1


def run_isolated(args: argparse.Namespace, argv: Sequence[str]) -> int:
    """Re-run this launcher inside a new network namespace with a loopback environment."""
    with caught_stop_signals(hangup=True) as flag:
        log_dir = Path(tempfile.mkdtemp(prefix="formpursuit_roslog_"))
        env = loopback_env(log_dir=log_dir, domain_id=args.domain_id or None)
        inner = [sys.executable, "-m", "formpursuit_nodes.launch.launcher", *argv, INNER_FLAG]
        probe = probe_netns()
        if probe.available and not args.no_netns:
            bound = (args.timeout or load_config(args.config, scenario=args.scenario).world.timeout_s)
            # a signal here is forwarded once as SIGINT: the inner launcher stops its children itself
            run = run_bounded(netns_argv(inner), env=env, stop=flag, guard=True,
                              timeout_s=bound + STARTUP_MARGIN_S + 4 * args.grace + 10.0)
            return run.returncode if run.returncode is not None else 3
    if not args.no_netns:
        print(f"formpursuit-launch: WARNING no network namespace ({probe.note}); loopback profile only",
              file=sys.stderr)
    return run_inside(args, env)


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="formpursuit-launch", description=__doc__.split("\n\n")[0])
    ap.add_argument("--roster", default="", metavar="FILE.yaml",
                    help="the deployment's roster: every robot's name, role, backend, mocap body, base, "
                         "command topic and type and turn-rate limit, and the configuration and parameter "
                         "files to run it with (default: config/rosters/paper.yaml; the lab: "
                         "config/rosters/lab.yaml, config/rosters/lab_real.yaml); the flags below override "
                         "it for one run")
    ap.add_argument("--defenders", type=int, default=None,
                    help="team size N for this run: the roster's first N defenders, or more made like its "
                         "last one (default: the roster's)")
    ap.add_argument("--policy", default=None,
                    help="shape policy of every defender (default: schedule; commander with --commander)")
    ap.add_argument("--weights", default="", help="exported actor .npz for --policy actor")
    ap.add_argument("--config", default=None, help="formpursuit YAML merged over the scenario")
    ap.add_argument("--scenario", default="paper", help="scenario name (config/scenarios)")
    ap.add_argument("--attacker", default="", metavar="NAME|module:Class|file.py:Class",
                    help="the attacker node's strategy (default: the configuration's attacker.strategy)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the initial state")
    ap.add_argument("--episode", type=int, default=0, help="episode index within the seed")
    ap.add_argument("--timeout", type=float, default=0.0,
                    help="episode timeout [s] (0: world.timeout_s); the run is bounded by it + start-up")
    ap.add_argument("--params-dir", default="", help="folder of ros_{sim,attacker,defender}.yaml (config/)")
    ap.add_argument("--params-file", action="append", default=[],
                    help="extra ROS parameter YAML for every node, after the per-node files (repeatable)")
    ap.add_argument("--result-file", default="", help="write the simulator's JSON outcome here")
    ap.add_argument("--commander", default="", metavar="SCRIPT.yaml",
                    help="run the shape commander with this script "
                         "(formpursuit_nodes.station.commander_node); defenders then default to --policy "
                         "commander")
    ap.add_argument("--record", default="", metavar="FILE.mcap",
                    help="record every topic of the run to this MCAP file "
                         "(formpursuit_nodes.station.recorder_node)")
    ap.add_argument("--plot", default="", metavar="DIR",
                    help="after the run, draw its trajectories and shape parameters into DIR (from --record, "
                         "or from DIR/ros_run.mcap recorded for the purpose)")
    ap.add_argument("--real", action="store_true",
                    help="real robots: no simulator, no network namespace or loopback profile (the nodes use "
                         "this shell's ROS environment); poses from vrpn_mocap, commands to the TurtleBot3 "
                         "bases; the referee node starts the episode once every robot is ready and judges "
                         "it (--no-referee: robots start at once and run until Ctrl-C or --timeout)")
    ap.add_argument("--sim", action="store_true",
                    help="simulate a real roster's robots for one run (its bases, turn rates and bodies, the "
                         "simulator standing in for them): a rehearsal")
    ap.add_argument("--no-referee", action="store_true",
                    help="--real without the referee node: nobody judges the episode, the robots start at "
                         "once and run until Ctrl-C or --timeout (exit status 0)")
    ap.add_argument("--robot-prefix", default=None,
                    help="defender robot names <prefix><i> for this run (default: the roster's)")
    ap.add_argument("--attacker-robot", default=None,
                    help="robot name of the attacker for this run (default: the roster's)")
    ap.add_argument("--no-attacker", action="store_true",
                    help="start no attacker node (a human or another program drives the attacker)")
    ap.add_argument("--single-process", action="store_true",
                    help="host every defender node in one process (one executor), as the paper's laptop did")
    ap.add_argument("--executor", default="events", choices=("events", "single"),
                    help="rclpy executor of every node: events (C++, default) or single (pure Python)")
    ap.add_argument("--grace", type=float, default=3.0, help="time each stop signal is given [s]")
    ap.add_argument("--no-netns", action="store_true", help="do not use a network namespace")
    ap.add_argument("--domain-id", type=int, default=0,
                    help="ROS_DOMAIN_ID of the run, 1..101 (default: a free one); with --no-netns it lets "
                         "other processes of this machine's loopback join the run (tests, tools)")
    ap.add_argument("--only", default="", metavar="HOST[,HOST...]",
                    help="start only the processes of these computers: a robot's name (d3: its defender and "
                         "its safety layer; a: the attacker and its safety layer) or 'station' (simulator, "
                         "referee, recorder, commander); in this shell's ROS environment, no namespace (one "
                         "robot computer of a team, docs/architecture.md)")
    ap.add_argument("--only-robot", dest="only_robot", default="", metavar="NAME",
                    help="the same as --only NAME")
    ap.add_argument("--cmd-timeout", type=float, default=0.5,
                    help="safety layer: a team command drives a base for at most this long [s]")
    ap.add_argument("--base", default=None, choices=sorted(BASE_LIMITS),
                    help="every robot's base model for this run (default: the roster's): ideal (the "
                         "simulator's unicycle) or a TurtleBot3, whose top speed and turn rate bound the "
                         "robots' (burger 0.22 m/s 2.84 rad/s; waffle, waffle_pi 0.26 m/s 1.82 rad/s)")
    ap.add_argument("--auth", action="store_true",
                    help="authenticate the team's messages (shape estimates, episode status) with fresh keys "
                         "made for this run (default with --real, which needs --keys)")
    ap.add_argument("--keys", default="", metavar="DIR",
                    help="key directory of the run (formpursuit keys init DIR --names ...); implies --auth")
    ap.add_argument("--no-auth", action="store_true",
                    help="no message authentication, even with --real (anyone on the domain can then steer "
                         "and start or stop the team: docs/security.md)")
    ap.add_argument("--trim-f", type=int, default=None, metavar="F",
                    help="W-MSR F of every defender: the F most extreme neighbour values per shape component "
                         "on each side are left out of eq. 3 (default: the node's, 0)")
    ap.add_argument("--faults", default="", metavar="SPEC",
                    help="fault-injection relay between the poses and shape topics and the defenders: "
                         "loss=P,burst=L,delay=S,jitter=S,reorder=P,duplicate=P "
                         "(formpursuit.evaluation.link_faults)")
    ap.add_argument("--rogue", default="", metavar="MODES[:ID]",
                    help="a rogue publisher without the team's keys: spoof, replay, absurd, status (comma "
                         "list), impersonating defender ID (formpursuit_nodes.station.rogue_node)")
    ap.add_argument("--rogue-defender", type=int, default=-1, metavar="ID",
                    help="defender ID misbehaves with a valid key: it broadcasts the most harmful possible "
                         "estimate and drives by it (defender parameter adversary)")
    ap.add_argument("--kill", default="", metavar="NAME@T",
                    help="SIGKILL robot NAME's process T s after the episode started (a robot that dies)")
    ap.add_argument(INNER_FLAG, dest="inner", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    problem = apply_roster(args)
    if problem:
        ap.error(problem)
    if args.domain_id and not 1 <= args.domain_id <= 101:
        ap.error("--domain-id must lie in 1..101")
    if args.real and args.domain_id:
        ap.error("--real uses this shell's ROS_DOMAIN_ID; drop --domain-id")
    if args.real and args.no_netns:
        ap.error("--real never uses a network namespace; drop --no-netns")
    if args.no_referee and not args.real:
        ap.error("--no-referee needs --real (in simulation the simulator judges the episode)")
    if not args.real and args.no_attacker:
        ap.error("--no-attacker needs --real (the simulator waits for the attacker node)")
    if args.no_auth and (args.auth or args.keys):
        ap.error("--no-auth contradicts --auth/--keys")
    if args.real and not args.no_auth and not args.keys:
        ap.error("a real run (--real, or a real roster) authenticates the team's messages: give --keys DIR "
                 "(make it with `formpursuit keys init DIR --names d0,d1,...,a,ref`) or, knowing what it "
                 "means (docs/security.md), --no-auth")
    if args.keys and not Path(args.keys).is_dir():
        ap.error(f"--keys {args.keys}: no such directory (make it with `formpursuit keys init`)")
    if args.trim_f is not None and args.trim_f < 0:
        ap.error("--trim-f must be >= 0")
    if args.faults:
        from formpursuit.evaluation.link_faults import FaultSpec

        try:
            FaultSpec.parse(args.faults)
        except ValueError as exc:
            ap.error(f"--faults: {exc}")
    if args.kill:
        name, _, when = args.kill.partition("@")
        try:
            args.kill_at = (name, float(when))
        except ValueError:
            ap.error("--kill wants NAME@SECONDS, e.g. d2@1.5")
        if args.single_process:
            ap.error("--kill needs one process per robot (drop --single-process)")
    else:
        args.kill_at = None
    if args.real and (args.faults or args.rogue or args.rogue_defender >= 0 or args.kill):
        ap.error("the fault experiments (--faults, --rogue, --rogue-defender, --kill) are for simulation")
    if args.policy is None:
        args.policy = "commander" if args.commander else "schedule"
    hosts = [h.strip() for h in f"{args.only},{args.only_robot}".split(",") if h.strip()]
    known = {f"{args.robot_prefix}{i}" for i in range(args.defenders)} | {args.attacker_robot, STATION}
    if [h for h in hosts if h not in known]:
        ap.error(f"--only: unknown host(s) {[h for h in hosts if h not in known]}; choose from robot names "
                 f"{args.robot_prefix}0..{args.robot_prefix}{args.defenders - 1}, {args.attacker_robot} "
                 f"and {STATION}")
    args.only = frozenset(hosts)
    if args.only and args.single_process:
        ap.error("--only starts one computer's processes; drop --single-process")
    if not 0.01 <= args.cmd_timeout <= 10.0:
        ap.error("--cmd-timeout must lie in 0.01..10 s")
    problem = (real_problem(args) if args.real else "") or roster_key_problem(args)
    if problem:
        ap.error(problem)
    return args


def apply_roster(args: argparse.Namespace) -> str:
    """Read ``--roster`` (or the default, the paper's team), apply the flags that override it for this run,
    and set from it what the rest of the launcher reads (``args.roster``, the team's names and size, the
    configuration, parameter files and keys it names; a real roster makes the run ``--real``).  Returns
    why the run cannot start (empty: it can)."""
    from formpursuit.settings.config import ConfigError
    from formpursuit.settings.roster import load_roster
    from formpursuit_nodes.kit.roster import sim_robots

    if args.real and args.sim:
        return "--real and --sim contradict each other"
    path = Path(args.roster) if args.roster else config_dir() / "rosters" / "paper.yaml"
    try:
        read = load_roster(path)
    except ConfigError as exc:
        return f"--roster: {exc}"
    flags = {"--defenders": args.defenders, "--robot-prefix": args.robot_prefix,
             "--attacker-robot": args.attacker_robot, "--base": args.base}
    try:
        roster = read.overridden(defenders=args.defenders, base=args.base, prefix=args.robot_prefix,
                                 attacker=args.attacker_robot,
                                 backend="real" if args.real else "sim" if args.sim else None)
    except ConfigError as exc:
        given = " ".join(f"{k} {v}" for k, v in flags.items() if v is not None)
        return f"{given or 'the flags'} with roster {path}: {str(exc).split(': ', 1)[-1]}"
    if roster.attacker is None:
        return (f"roster {path} lists no attacker: list it (its mocap body, its base) even when nobody runs "
                "its node (--no-attacker: a person or another program drives it)")
    args.roster = roster
    args.real = roster.backend == "real"
    args.defenders, args.robot_prefix = roster.team_size, roster.prefix
    args.attacker_robot = roster.attacker_name
    if args.config is None and roster.config:
        args.config = roster.config
    args.params_file = [*roster.params_files, *args.params_file]
    if roster.keys and not args.keys and not args.no_auth:
        args.keys = roster.keys
    try:
        cfg = load_config(args.config, scenario=args.scenario)
    except ConfigError as exc:
        return f"--config/--scenario: {exc}"
    if args.real:  # real_problem checks the arena first, then base_problem
        return ""
    try:
        sim_robots(roster)
    except ValueError as exc:
        return str(exc)
    if all(BASE_LIMITS[r.base] is None for r in roster.robots) and not arena_problems(cfg):
        return (f"the configuration {args.config} is a lab's arena but every robot of roster {roster.source} "
                "is on the simulator's ideal base: for the lab pass --roster config/rosters/lab.yaml (or "
                "--base burger)")
    return base_problem(args, cfg)


def base_problem(args: argparse.Namespace, cfg: Config) -> str:
    """Why a robot of the run cannot do what the configuration plans (``Roster.problems``: its base too
    slow for the top speed, or its turn rate beyond the base's), empty if none; a robot whose node does
    not run (``--no-attacker``) is not asked."""
    roster = args.roster
    drives = {r.name for r in roster.robots if not (args.no_attacker and r.role == "attacker")}
    problems = [p for p in roster.problems(cfg) if p.split(":", 1)[0] in drives]
    if not problems:
        return ""
    return (f"{'; '.join(problems)}: edit the roster ({roster.source}), or give --base or a configuration "
            "that fits the robots")


def arena_problems(cfg: Config) -> list[str]:
    """Why the configuration's world is not a lab's arena (empty: it is one): walls, each field side within
    ``ARENA_FIELD_M``, a capture radius within ``ARENA_R_CAP_M``; what a real run needs (``real_problem``)."""
    w = cfg.world
    lo, hi = ARENA_FIELD_M
    rlo, rhi = ARENA_R_CAP_M
    wrong = []
    if not w.walls:
        wrong.append("world.walls is false")
    if not (lo <= w.field_x <= hi and lo <= w.field_y <= hi):
        wrong.append(f"the field {w.field_x:g} m x {w.field_y:g} m is not within {lo:g}..{hi:g} m a side")
    if not rlo <= w.r_cap <= rhi:
        wrong.append(f"world.r_cap {w.r_cap:g} m is not within {rlo:g}..{rhi:g} m")
    return wrong


def real_problem(args: argparse.Namespace) -> str:
    """Why ``--real`` must not start (empty: it may).  Real robots need, explicitly:

    - real bases: every robot of the roster on a TurtleBot3 model (not the simulator's ideal unicycle),
      whose top speed and turn rate bound the robot's (``Roster.problems``: the configuration's top speed
      and the roster's ``omega_max`` within ``BASE_LIMITS``);
    - an arena: a configuration whose world has walls, each field side within ``ARENA_FIELD_M`` and a capture
      radius within ``ARENA_R_CAP_M`` (the paper-scale defaults, a 1 m capture radius in an open 12 m field,
      would judge nothing a lab can see)."""
    fix = ("pass the lab's roster: --roster config/rosters/lab_real.yaml (or your own roster, naming an "
           "arena configuration)")
    roster = args.roster
    drives = [r for r in roster.robots if not (args.no_attacker and r.role == "attacker")]
    ideal = [r.name for r in drives if BASE_LIMITS[r.base] is None]  # a person driving the attacker: any
    if ideal:
        return (f"--real: {', '.join(ideal)} {'is' if len(ideal) == 1 else 'are'} on the simulator's ideal "
                f"base in roster {roster.source}; real robots need their TurtleBot3 model (--base or the "
                f"roster's base): {fix}")
    if not args.config:
        return f"--real needs an arena configuration: {fix}"
    cfg = load_config(args.config, scenario=args.scenario)  # loads: apply_roster checked it
    wrong = arena_problems(cfg)
    if wrong:
        return f"--real: {args.config} is not an arena configuration ({'; '.join(wrong)}): {fix}"
    b = cfg.bodies
    if b.defender_radius <= 0 or (b.attacker_radius <= 0 and not args.no_attacker):
        return (f"--real: {args.config} gives the robots no bodies (bodies.defender_radius "
                f"{b.defender_radius:g} m, bodies.attacker_radius {b.attacker_radius:g} m): real robots "
                "collide as discs; set their radii (a TurtleBot3 Burger: 0.105 m, config/lab.yaml; "
                "docs/bodies.md)")
    return base_problem(args, cfg)


def plot_recording(recording: Path, out_dir: Path) -> None:
    """``--plot``: the trajectory and shape figures of the recorded run (``formpursuit-plot-run``)."""
    from formpursuit_nodes.station.plot_run import plot_run, summary_lines

    if not recording.is_file():
        print(f"formpursuit-launch: no recording {recording}; nothing to plot", file=sys.stderr)
        return
    summary: dict[str, object] = {}
    for png in plot_run(recording, out_dir, summary=summary):
        print(f"formpursuit-launch: wrote {png}")
    for line in summary_lines(summary):
        print(f"formpursuit-launch: {line}")


def main(argv: Sequence[str] | None = None) -> int:
    raw = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(raw)
    if args.inner:
        return run_inside(args, dict(os.environ))
    if args.plot and not args.record:  # a plot needs a recording: keep it beside the figures
        Path(args.plot).mkdir(parents=True, exist_ok=True)
        args.record = str(Path(args.plot) / "ros_run.mcap")
        raw += ["--record", args.record]
    if args.record:
        Path(args.record).resolve().parent.mkdir(parents=True, exist_ok=True)
    if args.real or args.only:  # on the lab network: no namespace, the caller's ROS environment as it is
        if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE"):
            print("formpursuit-launch: note: ROS_AUTOMATIC_DISCOVERY_RANGE is set in this shell",
                  file=sys.stderr)
        status = run_inside(args, dict(os.environ))
    else:
        status = run_isolated(args, [a for a in raw if a != INNER_FLAG])
    if args.plot:
        try:
            plot_recording(Path(args.record), Path(args.plot))
        except Exception as exc:  # the run's outcome (the exit status) matters more than its figure
            print(f"formpursuit-launch: could not plot {args.record}: {exc!r}", file=sys.stderr)
    return status


if __name__ == "__main__":
    raise SystemExit(main())
