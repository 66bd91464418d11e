"""Child process of the collision-filter tests over ROS 2 (run as a script, not collected).

``scenario --setup NAME``: the test's conductor, run in one loopback network namespace.  It starts the real
safety node (``formpursuit_nodes.robot.safety_node``) of each robot of the setup, with the parameters the
launcher gives it for the lab (``formpursuit_nodes.kit.roster.guard_params`` over ``config/lab.yaml``), and
stands in for motion capture and the bases itself: it integrates each robot's pose from the last
``/<robot>/cmd_vel`` its safety node sent (a base keeps driving it; ``formpursuit.world.unicycle
.integrate_pose``, exact arcs, at ``PHYSICS_HZ`` of the monotonic clock) and publishes every pose on
``/vrpn_mocap/<robot>/pose`` at ``POSE_HZ`` (sensor-data QoS, stamped with its ROS clock, as vrpn_mocap
does).  It plays the robots' own nodes too, publishing their team commands on ``/<robot>/cmd_vel_team``
at ``--command-rate``:

- ``head_on``: d0 and d1 face each other on one line, both commanded straight ahead at full speed;
- ``capture``: d0 is steered (heading controller) onto the attacker ``a``, which stands still, past its
  teammate d1, which stands beside the path; the run ends at the capture (``r_cap``), as the referee ends it.

Team commands start once every pose topic is matched by every safety node that reads it and every base
heard its safety node (conditions, bounded by ``READY_TIMEOUT_S``); the run lasts ``--seconds`` from then
(or ends at the capture).  ``--out`` gets the poses ``[t, robot, x, y, yaw]``, the base commands ``[t,
robot, v, omega]``, the team commands sent per robot and the settings.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

PHYSICS_HZ = 100.0
POSE_HZ = 30.0
READY_TIMEOUT_S = 30.0
REPO = Path(__file__).resolve().parents[2]

SETUPS: dict[str, dict[str, tuple[float, float, float]]] = {
    "head_on": {"d0": (-0.4, 0.0, 0.0), "d1": (0.4, 0.0, math.pi)},
    "capture": {"d0": (0.0, 0.0, 0.0), "d1": (0.4, 0.28, 0.0), "a": (0.8, 0.0, math.pi)},
}
"""Each setup's robots and where they start ``(x, y, yaw)`` [m, rad], in the lab's arena."""


def _flag() -> Any:
    class Flag:
        stop = False

        def __call__(self, signum: int, frame: object) -> None:
            self.stop = True

    flag = Flag()
    signal.signal(signal.SIGINT, flag)
    signal.signal(signal.SIGTERM, flag)
    return flag


def run_scenario(args: argparse.Namespace) -> int:
    import rclpy
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rclpy.signals import SignalHandlerOptions

    from formpursuit.robot.bodyguard import parse_avoid
    from formpursuit.settings.config import load_config
    from formpursuit.settings.roster import team_roster
    from formpursuit.world.unicycle import HeadingController, Pose2D, UnicycleLimits, integrate_pose
    from formpursuit_msgs_py.commands import decode_command, encode_command
    from formpursuit_msgs_py.poses import encode_pose
    from formpursuit_msgs_py.qos import COMMAND_QOS, POSE_QOS
    from formpursuit_nodes.kit.roster import guard_params, robot_params
    from formpursuit_nodes.launch.launcher import _ros_args

    flag = _flag()
    cfg = load_config(REPO / "config" / "lab.yaml")
    roster = team_roster(2, attacker="a", defender_omega_max=1.2, attacker_omega_max=2.4)
    start = SETUPS[args.setup]
    names = list(start)
    params: dict[str, dict[str, object]] = {}
    for r in names:
        lim = {k: v for k, v in robot_params(roster, r, cfg).items() if k != "rate_hz"}
        params[r] = {**lim, **guard_params(roster, r, cfg), "robot": r, "start_hold": 0.0}
    poses = {r: Pose2D(*p) for r, p in start.items()}
    held = {r: (0.0, 0.0) for r in names}  # what each base drives: its last cmd_vel
    record_pose: list[list[Any]] = []
    record_cmd: list[list[Any]] = []
    team_sent = {r: 0 for r in names}
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("bodyguard_scenario")

    def on_cmd(robot: str, msg: TwistStamped) -> None:
        cmd = decode_command(msg)
        held[robot] = (cmd.v, cmd.omega)
        record_cmd.append([time.monotonic(), robot, cmd.v, cmd.omega])

    pose_pubs = {r: node.create_publisher(PoseStamped, f"/vrpn_mocap/{r}/pose", POSE_QOS) for r in names}
    team_pubs = {r: node.create_publisher(TwistStamped, f"/{r}/cmd_vel_team", COMMAND_QOS) for r in names}
    for r in names:
        node.create_subscription(TwistStamped, f"/{r}/cmd_vel", lambda m, r=r: on_cmd(r, m), COMMAND_QOS)
    # each pose topic is read by its robot's safety node and by every one that avoids that robot
    readers = {r: sum(1 for o in names if o == r or r in parse_avoid(str(params[o].get("avoid", ""))))
               for r in names}
    procs = {r: subprocess.Popen([sys.executable, "-m", "formpursuit_nodes.robot.safety_node",
                                  *_ros_args([], "safety", r, params[r])]) for r in names}

    def now_ros() -> float:
        return node.get_clock().now().nanoseconds * 1e-9

    def publish_poses() -> None:
        stamp = now_ros()
        for r, p in poses.items():
            pose_pubs[r].publish(encode_pose(stamp, p.x, p.y, p.yaw))

    ctl = HeadingController(UnicycleLimits(cfg.defender.v_max, 1.2))

    def team_command(robot: str) -> tuple[float, float]:
        if args.setup == "head_on":
            return cfg.defender.v_max, 0.0
        if robot != "d0":
            return 0.0, 0.0  # d1 and the attacker stand still (their safety nodes say zero)
        p, target = poses["d0"], poses["a"]
        dx, dy = target.x - p.x, target.y - p.y
        norm = max(math.hypot(dx, dy), 1e-9)
        return ctl.command((cfg.defender.v_max * dx / norm, cfg.defender.v_max * dy / norm), p.yaw)

    ready = False
    t_ready = math.inf
    ready_end = time.monotonic() + READY_TIMEOUT_S
    last = t_pose = t_team = time.monotonic()
    captured_at: float | None = None
    try:
        while not flag.stop:
            rclpy.spin_once(node, timeout_sec=1.0 / PHYSICS_HZ)
            t = time.monotonic()
            for r in names:  # the bases drive what they hold
                poses[r] = integrate_pose(poses[r], *held[r], t - last)
            last = t
            if t >= t_pose:
                publish_poses()
                t_pose += 1.0 / POSE_HZ
                record_pose.extend([t, r, p.x, p.y, p.yaw] for r, p in poses.items())
            if not ready:
                ready = (all(pose_pubs[r].get_subscription_count() >= readers[r] for r in names)
                         and all(any(c[1] == r for c in record_cmd) for r in names))
                if ready:
                    t_ready = t_team = t
                elif t > ready_end:
                    break
                continue
            if t >= t_team:
                for r in names:
                    v, omega = team_command(r)
                    if v != 0.0 or omega != 0.0:
                        team_pubs[r].publish(encode_command(v, omega, stamped=True, stamp=now_ros()))
                        team_sent[r] += 1
                t_team += 1.0 / args.command_rate
            if args.setup == "capture" and math.hypot(poses["d0"].x - poses["a"].x,
                                                      poses["d0"].y - poses["a"].y) < cfg.world.r_cap:
                captured_at = t
                record_pose.extend([t, r, p.x, p.y, p.yaw] for r, p in poses.items())  # the capture's poses
                break
            if t - t_ready >= args.seconds:
                break
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in procs.values():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        node.destroy_node()
        rclpy.try_shutdown()
        tmp = Path(str(args.out) + ".tmp")
        tmp.write_text(json.dumps({
            "ready": ready, "t_ready": t_ready if ready else None, "captured_at": captured_at,
            "poses": record_pose, "commands": record_cmd, "team_sent": team_sent,
            "params": params, "start": start, "r_cap": cfg.world.r_cap,
            "returncodes": {r: p.returncode for r, p in procs.items()}}))
        tmp.replace(args.out)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="mode", required=True)
    s = sub.add_parser("scenario")
    s.add_argument("--setup", choices=sorted(SETUPS), required=True)
    s.add_argument("--seconds", type=float, default=8.0, help="run this long once the team commands start")
    s.add_argument("--command-rate", type=float, default=5.0, help="team commands per second [Hz]")
    s.add_argument("--out", type=Path, required=True)
    return run_scenario(ap.parse_args())


if __name__ == "__main__":
    raise SystemExit(main())
