"""Python launcher (no ``ros2 launch`` in the wheels): simulator, attacker, one process per defender.

    formpursuit-launch --defenders 6 --policy schedule --seed 0 --timeout 60

Everything runs inside ONE network namespace (``unshare -n``, only ``lo``) with a loopback environment
(``formpursuit_nodes.processes``: unique ``ROS_DOMAIN_ID``, loopback Fast DDS profile); the launcher re-runs
itself inside the namespace.  Robots are ``d0..d{N-1}`` and ``a``; each process gets its own namespace and a
log prefix ``[name]``.  The run ends when the simulator reports the episode's end, at the wall-time bound,
or on Ctrl-C; every child is stopped by PID (SIGINT, SIGTERM, SIGKILL to its own process group).
Exit status 0 iff the attacker was captured.  ``--record FILE.mcap`` adds a recorder node (started first,
stopped last) that writes every topic of the run to an MCAP file (``formpursuit-replay``,
``formpursuit-plot-run`` and Foxglove read it).

``--single-process`` hosts every defender node in one process (``formpursuit_nodes.team_node``, one
executor), as the paper's laptop ran them; ``--executor events|single`` picks every node's rclpy executor
(``events``, rclpy's C++ events executor, by default: it needs about half the CPU of the Python one, see
``bench/bench_ros.py``).  ``--plot DIR`` draws the recorded run (trajectories, shape parameters) at the end.

``--commander SCRIPT.yaml`` adds the shape commander (``formpursuit_nodes.commander_node``) and makes the
defenders' policy ``commander``.

Real robots (``--real``; the paper's experiment: TurtleBot3 bases tracked by motion capture):

    formpursuit-launch --real --defenders 6 --config config/lab.yaml --params-file config/ros_lab.yaml

starts no simulator and no network namespace: the nodes run in this shell's ROS environment (its
``ROS_DOMAIN_ID``, the lab network), read ``/vrpn_mocap/<robot>/pose`` (``geometry_msgs/PoseStamped``, best
effort, as the vrpn_mocap driver publishes them; run the driver with one tracker per robot, named like the
robots) and publish ``/<robot>/cmd_vel`` (``geometry_msgs/TwistStamped``, reliable, TurtleBot3 on Jazzy).
Robot names are ``--robot-prefix`` + index and ``--attacker-robot`` (mocap body names must match); the
limits come from ``config/ros_lab.yaml``.  The referee node (``formpursuit_nodes.referee_node``) stands in
for the simulator's judgement: it announces the start once every robot's mocap pose is fresh, decides
capture, breach and timeout from the poses with the simulator's rule, and the robots hold still at the end;
the exit status says whether the attacker was captured.  ``--no-referee``: nobody announces the start, the
robots move as soon as their poses are fresh and run until Ctrl-C or ``--timeout``.  Each node sends a final
zero command; initial estimates are each robot's own guess (centred on itself, facing the attacker).

Initial estimates (simulation): defender ``i`` starts from ``theta_i`` of episode ``--episode`` of
``--seed`` in ``formpursuit.sim.batched.initial_state`` (the simulator node places the robots from the same
call).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from formpursuit.settings.config import config_dir, load_config
from formpursuit.sim.batched import episode_rngs, initial_state
from formpursuit_nodes.processes import (
    caught_stop_signals,
    loopback_env,
    netns_argv,
    probe_netns,
    run_bounded,
    stop_processes,
)

INNER_FLAG = "--inside-namespace"
REFEREE = "ref"
"""Name of the referee child of a real run (it decides the episode, as the simulator does in simulation)."""
RECORDER = "rec"
"""Name of the recorder child; it starts first and is stopped last, so it sees the final commands."""
STARTUP_MARGIN_S = 60.0
"""Wall time allowed on top of the episode timeout for start-up (imports, discovery) [s]."""


@dataclass(frozen=True)
class Child:
    name: str
    argv: list[str]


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


def build_children(args: argparse.Namespace, result_file: Path, workdir: Path | None = None) -> list[Child]:
    """The simulator, the attacker and the defenders, in start order.  ``--single-process`` puts the
    defenders' arguments in ``workdir/team_nodes.json`` (default: beside ``result_file``) for one child."""
    cfg = load_config(args.config, scenario=args.scenario)
    n = args.defenders
    s0 = initial_state(cfg, n, episode_rngs(args.seed, 1, offset=args.episode))
    pdir = Path(args.params_dir) if args.params_dir else config_dir()

    extra = [Path(f).resolve() for f in args.params_file]

    def pfile(name: str) -> list[Path | None]:
        path = pdir / name
        return [path if path.is_file() else None, *extra]

    common: dict[str, object] = {"scenario": args.scenario}
    if args.config:
        common["config"] = str(Path(args.config).resolve())
    py = sys.executable
    ex = ["--executor", args.executor]
    dp, att = args.robot_prefix, args.attacker_robot
    sim_params = {**common, "team_size": n, "seed": args.seed, "episode": args.episode,
                  "result_file": str(result_file), "wait_for_recorder": bool(args.record)}
    if args.timeout:
        sim_params["episode_timeout"] = float(args.timeout)
    children: list[Child] = []  # the commander and the recorder (if any) first: they wait for the start
    if args.commander:
        cmd_params = {**common, "script": str(Path(args.commander).resolve())}
        children.append(Child("cmdr", [py, "-m", "formpursuit_nodes.commander_node", *ex,
                                       *_ros_args(extra, "shape_commander", "commander", cmd_params)]))
    if args.record:
        info = {"scenario": args.scenario, "config": common.get("config", ""), "seed": args.seed,
                "episode": args.episode, "defenders": n, "policy": args.policy, "robot_prefix": dp,
                "attacker_robot": att, "real": bool(args.real)}
        rec_params = {"output": str(Path(args.record).resolve()), "team_size": n, "robot_prefix": dp,
                      "attacker_robot": att,
                      "run_info": "'" + json.dumps(info).replace("'", "''") + "'"}  # a YAML string
        children.append(Child(RECORDER, [py, "-m", "formpursuit_nodes.recorder_node", *ex,
                                         *_ros_args(extra, "recorder", "recorder", rec_params)]))
    # --real: no simulator (mocap and bases are real); the referee judges the mocap poses and announces the
    # start, or (--no-referee) nobody does and the robots start at once.
    start = {"wait_for_start": False} if args.real and args.no_referee else {}
    if args.real and not args.no_referee:
        ref_params = {**common, "team_size": n, "robot_prefix": dp, "attacker_robot": att,
                      "result_file": str(result_file), "ready_timeout": STARTUP_MARGIN_S,
                      "attacker_commands": not args.no_attacker, "wait_for_recorder": bool(args.record)}
        if args.timeout:
            ref_params["episode_timeout"] = float(args.timeout)
        children.append(Child(REFEREE, [py, "-m", "formpursuit_nodes.referee_node", *ex,
                                        *_ros_args(extra, "referee", "referee", ref_params)]))
    if not args.real:
        sim_params.update({"robot_prefix": dp, "attacker_robot": att})
        children.append(Child("sim", [py, "-m", "sim_bridge.sim_node", *ex,
                                      *_ros_args(pfile("ros_sim.yaml"), "sim_bridge", "sim", sim_params)]))
    if not args.no_attacker:
        att_params = {**common, **start, "team_size": n, "robot": att, "defender_prefix": dp,
                      "seed": args.seed, "episode": args.episode}
        if args.attacker:
            where, sep, cls = args.attacker.rpartition(":")
            att_params["strategy"] = (f"{Path(where).resolve()}:{cls}" if sep and where.endswith(".py")
                                      else args.attacker)
        children.append(Child(att, [py, "-m", "formpursuit_nodes.attacker_node", *ex,
                                    *_ros_args(pfile("ros_attacker.yaml"), "attacker", att, att_params)]))
    team: list[list[str]] = []
    for i in range(n):
        params = {**common, **start, "id": i, "team_size": n, "policy": args.policy, "seed": args.seed + i,
                  "robot_prefix": dp, "attacker_robot": att}
        if not args.real:  # the simulator places the robots where episode --episode of --seed starts
            params["initial_theta"] = s0.theta[0, i].tolist()
        if args.weights:
            params["weights"] = str(Path(args.weights).resolve())
        team.append(_ros_args(pfile("ros_defender.yaml"), "defender", f"{dp}{i}", params))
    if args.single_process:
        spec = (workdir or result_file.parent) / "team_nodes.json"
        spec.write_text(json.dumps(team, indent=1))
        children.append(Child(TEAM, [py, "-m", "formpursuit_nodes.team_node", *ex, "--node-args", str(spec)]))
    else:
        children += [Child(f"{dp}{i}", [py, "-m", "formpursuit_nodes.defender_node", *ex, *ros])
                     for i, ros in enumerate(team)]
    return children


def child_env(base: dict[str, str]) -> dict[str, str]:
    """``base`` plus ``sim_bridge`` on ``PYTHONPATH`` when it is not installed (a source checkout)."""
    env = dict(base)
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    try:
        found = importlib.util.find_spec("sim_bridge.sim_node") is not None
    except ImportError:
        found = False
    if not found:
        outer = Path(__file__).resolve().parents[2] / "sim_bridge"
        if (outer / "sim_bridge" / "__init__.py").is_file():
            env["PYTHONPATH"] = os.pathsep.join(p for p in (str(outer), env.get("PYTHONPATH", "")) if p)
    return env


def _pump(name: str, stream: IO[bytes], out: IO[str], lock: threading.Lock) -> None:
    for raw in iter(stream.readline, b""):
        line = raw.decode(errors="replace").rstrip("\n")
        with lock:
            out.write(f"[{name}] {line}\n")
            out.flush()
    stream.close()


def run_inside(args: argparse.Namespace, env: dict[str, str]) -> int:
    """Start every process here (already isolated), wait for the episode's end, stop all, report."""
    procs: dict[str, subprocess.Popen[bytes]] = {}
    threads: list[threading.Thread] = []
    lock = threading.Lock()
    with caught_stop_signals() as flag, tempfile.TemporaryDirectory(prefix="formpursuit_launch_") as tmp:
        result_file = Path(args.result_file) if args.result_file else Path(tmp) / "result.json"
        with contextlib.suppress(FileNotFoundError):
            result_file.unlink()
        children = build_children(args, result_file, Path(tmp))
        bound = (args.timeout or load_config(args.config, scenario=args.scenario).world.timeout_s)
        deadline = time.monotonic() + bound + STARTUP_MARGIN_S
        t0 = time.monotonic()
        try:
            for child in children:
                proc = subprocess.Popen(child.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        env=child_env(env), start_new_session=True)
                procs[child.name] = proc
                assert proc.stdout is not None
                th = threading.Thread(target=_pump, args=(child.name, proc.stdout, sys.stdout, lock),
                                      daemon=True)
                th.start()
                threads.append(th)
            sim = procs.get("sim") or procs.get(REFEREE)  # whoever decides the episode's end
            if sim is None:  # --real --no-referee: nobody decides the end: run until Ctrl-C or --timeout
                deadline = time.monotonic() + bound
            while not flag.stop and (sim is None or sim.poll() is None) and time.monotonic() < deadline:
                time.sleep(0.1)
            sim_done = sim is not None and sim.poll() is not None
            reason = ("interrupted" if flag.stop else "episode ended" if sim_done
                      else "wall-time bound reached")
        finally:  # a second signal only sets the flag again: it cannot interrupt this clean-up
            stop_processes([p for k, p in procs.items() if k != RECORDER], args.grace, whole_group=True)
            stop_processes([p for k, p in procs.items() if k == RECORDER], args.grace, whole_group=True)
            for th in threads:
                th.join(timeout=2.0)
        wall = time.monotonic() - t0
        result = json.loads(result_file.read_text()) if result_file.is_file() else None
    codes = {name: p.returncode for name, p in procs.items()}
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
    with caught_stop_signals() as flag:
        log_dir = Path(tempfile.mkdtemp(prefix="formpursuit_roslog_"))
        env = loopback_env(log_dir=log_dir, domain_id=args.domain_id or None)
        inner = [sys.executable, "-m", "formpursuit_nodes.launch", *argv, INNER_FLAG]
        probe = probe_netns()
        if probe.available and not args.no_netns:
            bound = (args.timeout or load_config(args.config, scenario=args.scenario).world.timeout_s)
            # a signal here is forwarded once as SIGINT: the inner launcher stops its children itself
            run = run_bounded(netns_argv(inner), env=env, stop=flag,
                              timeout_s=bound + STARTUP_MARGIN_S + 4 * args.grace + 10.0)
            return run.returncode if run.returncode is not None else 3
    if not args.no_netns:
        print(f"formpursuit-launch: WARNING no network namespace ({probe.note}); loopback profile only",
              file=sys.stderr)
    return run_inside(args, env)


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="formpursuit-launch", description=__doc__.split("\n\n")[0])
    ap.add_argument("--defenders", type=int, default=6, help="team size N (robots d0..d{N-1})")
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
                    help="run the shape commander with this script (formpursuit_nodes.commander_node); "
                         "defenders then default to --policy commander")
    ap.add_argument("--record", default="", metavar="FILE.mcap",
                    help="record every topic of the run to this MCAP file (formpursuit_nodes.recorder_node)")
    ap.add_argument("--plot", default="", metavar="DIR",
                    help="after the run, draw its trajectories and shape parameters into DIR (from --record, "
                         "or from DIR/ros_run.mcap recorded for the purpose)")
    ap.add_argument("--real", action="store_true",
                    help="real robots: no simulator, no network namespace or loopback profile (the nodes use "
                         "this shell's ROS environment); poses from vrpn_mocap, commands to the TurtleBot3 "
                         "bases; the referee node starts the episode once every robot is ready and judges "
                         "it (--no-referee: robots start at once and run until Ctrl-C or --timeout)")
    ap.add_argument("--no-referee", action="store_true",
                    help="--real without the referee node: nobody judges the episode, the robots start at "
                         "once and run until Ctrl-C or --timeout (exit status 0)")
    ap.add_argument("--robot-prefix", default="d", help="defender robot names <prefix><i> (mocap bodies)")
    ap.add_argument("--attacker-robot", default="a", help="robot name of the attacker (its mocap body)")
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
    ap.add_argument(INNER_FLAG, dest="inner", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.defenders < 1:
        ap.error("--defenders must be >= 1")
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
    if args.policy is None:
        args.policy = "commander" if args.commander else "schedule"
    problem = robot_settings_problem(args)
    if problem:
        ap.error(problem)
    return args


def robot_settings_problem(args: argparse.Namespace) -> str:
    """Why the defenders' node parameters (their files, as ``d0`` would read them) do not fit the core
    configuration of the run (empty: they do).  Checked before anything starts, so that a lab
    configuration without the lab's node parameters is an error at once, not robots at the wrong speed."""
    from formpursuit.settings.config import ConfigError
    from formpursuit_nodes.common import params_from_files
    from formpursuit_nodes.defender_node import PARAMS as DEFENDER_PARAMS

    try:
        cfg = load_config(args.config, scenario=args.scenario)
    except ConfigError as exc:
        return f"--config/--scenario: {exc}"
    pdir = Path(args.params_dir) if args.params_dir else config_dir()
    files = [pdir / "ros_defender.yaml", *(Path(f) for f in args.params_file)]
    missing = [str(f) for f in files if not f.is_file() and f != pdir / "ros_defender.yaml"]
    if missing:
        return f"--params-file: no such file {missing[0]}"
    given = params_from_files([f for f in files if f.is_file()], f"/{args.robot_prefix}0/defender")
    defaults = {spec.name: spec.default for spec in DEFENDER_PARAMS}
    rate_hz, v_max = (float(given.get(k, defaults[k])) for k in ("rate_hz", "v_max"))
    problems = cfg.robot_settings_problems(rate_hz, v_max)
    if not problems:
        return ""
    hint = " (for config/lab.yaml: --params-file config/ros_lab.yaml)" if args.config else ""
    return ("the defenders' node parameters do not fit the configuration: " + "; ".join(problems)
            + f"; give the node parameters that go with it{hint}")


def plot_recording(recording: Path, out_dir: Path) -> None:
    """``--plot``: the trajectory and shape figures of the recorded run (``formpursuit-plot-run``)."""
    from formpursuit_nodes.plot_run import plot_run

    if not recording.is_file():
        print(f"formpursuit-launch: no recording {recording}; nothing to plot", file=sys.stderr)
        return
    for png in plot_run(recording, out_dir):
        print(f"formpursuit-launch: wrote {png}")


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
    if args.real:  # the robots are on the lab network: no namespace, the caller's ROS environment as it is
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
