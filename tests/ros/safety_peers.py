"""Child processes of the safety-layer tests (run as scripts, not collected).

``command``: a stand-in for a robot's node: publish ``TwistStamped`` ``(--v, --omega)`` stamped now on
``/<robot>/cmd_vel_team`` for each robot of ``--robots`` at 15 Hz until signalled (or killed).

``scenario``: the test's conductor, run in one loopback namespace: start one safety node per robot
(``formpursuit_nodes.robot.safety_node``) and one ``command`` process, record every ``/<robot>/cmd_vel`` the
safety nodes send (``[arrival monotonic s, robot, header stamp s, v, omega]``), and play ``--events``, each
``D:what`` ``D`` seconds after the previous one finished (the first after every robot's base first moved):
``kill`` SIGKILL of the commander, ``estop ARGS`` a ``formpursuit-estop ARGS`` run, ``safety ROBOT`` a late
safety node; ``--seconds`` after the last event (and once each ``--until-moving`` robot's base was driven
again, stamped more than 0.5 s after that event ended: a late joiner's discovery takes its time on a loaded
machine) it writes the record, the events' wall times and the tools' output to ``--out``.

All loops are bounded (``--seconds``, plus 60 s for the events and the wait for motion).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

COMMAND_RATE_HZ = 15.0
READY_TIMEOUT_S = 20.0


def _flag() -> Any:
    class Flag:
        stop = False

        def __call__(self, signum: int, frame: object) -> None:
            self.stop = True

    flag = Flag()
    signal.signal(signal.SIGINT, flag)
    signal.signal(signal.SIGTERM, flag)
    return flag


def run_command(args: argparse.Namespace) -> int:
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from rclpy.signals import SignalHandlerOptions

    from formpursuit_msgs_py.commands import encode_command
    from formpursuit_msgs_py.qos import COMMAND_QOS

    flag = _flag()
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("fake_commander")
    pubs = [node.create_publisher(TwistStamped, f"/{r}/cmd_vel_team", COMMAND_QOS)
            for r in args.robots.split(",")]
    end = time.monotonic() + args.seconds
    nxt = time.monotonic()
    while not flag.stop and time.monotonic() < end:
        now = node.get_clock().now().nanoseconds * 1e-9
        for pub in pubs:
            pub.publish(encode_command(args.v, args.omega, stamped=True, stamp=now))
        nxt += 1.0 / COMMAND_RATE_HZ
        rclpy.spin_once(node, timeout_sec=max(0.0, nxt - time.monotonic()))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def _safety_argv(robot: str, extra: list[str]) -> list[str]:
    return [sys.executable, "-m", "formpursuit_nodes.robot.safety_node", "--ros-args", "-r", "__node:=safety",
            "-r", f"__ns:=/{robot}", "-p", f"robot:={robot}", "-p", "v_max:=0.1", "-p", "omega_max:=1.2",
            *extra]


def run_scenario(args: argparse.Namespace) -> int:
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from rclpy.signals import SignalHandlerOptions

    from formpursuit_msgs_py.commands import command_stamp, decode_command
    from formpursuit_msgs_py.qos import COMMAND_QOS

    flag = _flag()
    robots = args.robots.split(",")
    extra = ["-p", f"cmd_timeout:={args.cmd_timeout}", "-p", f"rate_hz:={args.rate}"]
    procs: dict[str, subprocess.Popen[bytes]] = {}
    tools: list[dict[str, Any]] = []
    record: list[list[Any]] = []
    events: list[list[Any]] = []
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("safety_scenario")

    def on_cmd(robot: str, msg: TwistStamped) -> None:
        cmd = decode_command(msg)
        record.append([time.monotonic(), robot, command_stamp(msg), cmd.v, cmd.omega])

    for r in robots:
        node.create_subscription(TwistStamped, f"/{r}/cmd_vel", lambda m, r=r: on_cmd(r, m), COMMAND_QOS)
    late = {e.split(":", 1)[1].split()[1] for e in args.events if e.split(":", 1)[1].startswith("safety ")}
    for r in robots:
        if r not in late:
            procs[f"{r}_safety"] = subprocess.Popen(_safety_argv(r, extra))
    procs["commander"] = subprocess.Popen([sys.executable, __file__, "command", "--robots", args.robots,
                                           "--v", "0.08", "--omega", "0.5", "--seconds", "120"])
    plan = [(float(e.split(":", 1)[0]), e.split(":", 1)[1]) for e in args.events]
    # the events' times count from the moment every (early) robot's base moved: start-up and discovery
    # take seconds on a loaded machine
    early = [r for r in robots if r not in late]
    ready_end = time.monotonic() + READY_TIMEOUT_S
    while not flag.stop and time.monotonic() < ready_end:
        rclpy.spin_once(node, timeout_sec=0.01)
        if all(any(rec[1] == r and rec[3] != 0.0 for rec in record) for r in early):
            break
    t0 = time.monotonic()
    t_prev, t_prev_wall = t0, time.time()  # the end of the previous event
    until_moving = [r for r in args.until_moving.split(",") if r]

    def moved_since_last_event() -> bool:  # every --until-moving robot driven, stamped 0.5 s after it
        return all(any(rec[1] == r and rec[3] != 0.0 and rec[2] > t_prev_wall + 0.5 for rec in record)
                   for r in until_moving)

    end = t0 + sum(d for d, _ in plan) + args.seconds + 60.0  # a bound; the tail comes after the last event
    try:
        while not flag.stop and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
            if not plan and time.monotonic() - t_prev >= args.seconds and moved_since_last_event():
                break
            while plan and time.monotonic() - t_prev >= plan[0][0]:
                _, what = plan.pop(0)
                wall = time.time()
                if what == "kill":
                    procs["commander"].send_signal(signal.SIGKILL)
                    events.append([wall, what, procs["commander"].pid])
                elif what.startswith("safety "):
                    r = what.split()[1]
                    procs[f"{r}_safety"] = subprocess.Popen(_safety_argv(r, extra))
                    events.append([wall, what, procs[f"{r}_safety"].pid])
                elif what.startswith("estop "):
                    cmd = [sys.executable, "-m", "formpursuit_nodes.station.estop", *what.split()[1:]]
                    tool = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
                    if "--hold" in cmd:  # keeps running; its output is read at the end
                        procs[f"estop_{len(tools)}"] = tool
                        tools.append({"argv": cmd[3:], "held": True})
                        events.append([wall, what, tool.pid])
                        t_prev, t_prev_wall = time.monotonic(), time.time()
                        continue
                    # spin while it runs, so the recording misses nothing
                    while tool.poll() is None and time.monotonic() < end:
                        rclpy.spin_once(node, timeout_sec=0.01)
                    out = tool.communicate(timeout=10)[0].decode(errors="replace")
                    tools.append({"argv": cmd[3:], "returncode": tool.returncode, "output": out})
                    events.append([wall, what, tool.pid])
                t_prev, t_prev_wall = time.monotonic(), time.time()
    finally:
        for name, proc in reversed(list(procs.items())):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            if name == "commander":
                continue
        end_flush = time.monotonic() + 0.5
        while time.monotonic() < end_flush:
            rclpy.spin_once(node, timeout_sec=0.01)
        codes = {name: p.returncode for name, p in procs.items()}
        node.destroy_node()
        rclpy.try_shutdown()
        tmp = Path(str(args.out) + ".tmp")
        tmp.write_text(json.dumps({"record": record, "events": events, "tools": tools, "returncodes": codes,
                                   "t0_wall": time.time() - (time.monotonic() - t0), "pid": os.getpid()}))
        tmp.replace(args.out)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="mode", required=True)
    c = sub.add_parser("command")
    c.add_argument("--robots", required=True)
    c.add_argument("--v", type=float, default=0.08)
    c.add_argument("--omega", type=float, default=0.5)
    c.add_argument("--seconds", type=float, default=30.0)
    s = sub.add_parser("scenario")
    s.add_argument("--robots", required=True)
    s.add_argument("--events", nargs="*", default=[])
    s.add_argument("--cmd-timeout", type=float, default=0.5)
    s.add_argument("--rate", type=float, default=20.0)
    s.add_argument("--seconds", type=float, default=12.0)
    s.add_argument("--until-moving", default="",
                   help="robots to be driven again after the last event before it ends (bounded)")
    s.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    return run_command(args) if args.mode == "command" else run_scenario(args)


if __name__ == "__main__":
    raise SystemExit(main())
