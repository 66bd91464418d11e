"""Child processes of the recording, commander and ``--real`` tests (run as scripts, not collected).

``listen``: subscribe to ``--topics`` (each decoded by its kind: pose, shape or cmd, with the contract's QoS)
and write every arrival ``[t_recv (monotonic s), topic, values...]`` to ``--out`` as JSON once ``--count``
messages arrived or at ``--max-seconds``.

``mocap``: play a fake vrpn_mocap for robots ``--robots`` (name=x,y,yaw; fixed poses stamped now, 30 Hz, on
``/vrpn_mocap/<robot>/pose``, best effort) and record every ``cmd_vel`` of the robots in ``--listen`` for
``--seconds``; writes the commands to ``--out``.  ``--late name=seconds`` starts that robot's poses that
long after its node first reported an error on ``/diagnostics`` (it has no pose yet), however late the
node came up; ``--seconds`` then counts from that start.

``jam``: publish malformed shape estimates (wrong length, wrong layout version, a NaN, an unknown sender)
on ``--topics`` at 15 Hz for ``--seconds``; writes how many of each it sent to ``--out``.

``far``: fake vrpn_mocap (as ``mocap``) plus a fake defender ``--sender`` that broadcasts the shape estimate
``--theta`` on its topic from ``--far`` for ``--far-seconds``, then from ``--near`` for ``--near-seconds``;
records the shape estimates of ``--listen`` with their phase and writes them to ``--out``.

All handle SIGINT/SIGTERM themselves and every loop is bounded.
"""

from __future__ import annotations

import argparse
import json
import signal
import time
from pathlib import Path
from types import FrameType
from typing import Any


class _Flag:
    def __init__(self) -> None:
        self.stop = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.stop = True


def _init() -> tuple[Any, _Flag]:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    flag = _Flag()
    signal.signal(signal.SIGINT, flag)
    signal.signal(signal.SIGTERM, flag)
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    return rclpy, flag


def _write(out: Path, payload: object) -> None:
    tmp = Path(str(out) + ".tmp")
    tmp.write_text(json.dumps(payload))
    tmp.replace(out)


def run_listen(args: argparse.Namespace) -> int:
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from std_msgs.msg import Float64MultiArray

    from formpursuit_msgs_py.commands import decode_command
    from formpursuit_msgs_py.poses import decode_pose
    from formpursuit_msgs_py.qos import COMMAND_QOS, POSE_QOS, SHAPE_ESTIMATE_QOS
    from formpursuit_msgs_py.shapes import decode_shape_any

    rclpy, flag = _init()
    node = rclpy.create_node("test_listener")
    got: list[list[Any]] = []

    def on_pose(topic: str, msg: PoseStamped) -> None:
        p = decode_pose(msg)
        got.append([time.monotonic(), topic, p.stamp, p.x, p.y, p.yaw])

    def on_shape(topic: str, msg: Float64MultiArray) -> None:
        e = decode_shape_any(msg).estimate
        got.append([time.monotonic(), topic, e.stamp, e.sender_id, *e.theta.tolist()])

    def on_cmd(topic: str, msg: TwistStamped) -> None:
        c = decode_command(msg)
        got.append([time.monotonic(), topic, c.v, c.omega])

    table = {"pose": (PoseStamped, on_pose, POSE_QOS),
             "shape": (Float64MultiArray, on_shape, SHAPE_ESTIMATE_QOS),
             "cmd": (TwistStamped, on_cmd, COMMAND_QOS)}
    msg_type, callback, qos = table[args.kind]
    for topic in args.topics.split(","):
        node.create_subscription(msg_type, topic, lambda m, t=topic: callback(t, m), qos)
    deadline = time.monotonic() + args.max_seconds
    try:
        while not flag.stop and time.monotonic() < deadline and len(got) < args.count:
            rclpy.spin_once(node, timeout_sec=0.02)
    finally:
        _write(args.out, {"messages": got})
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_mocap(args: argparse.Namespace) -> int:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped, TwistStamped

    from formpursuit.monitor.health import Level
    from formpursuit_msgs_py.commands import decode_command
    from formpursuit_msgs_py.diagnostics import decode_health
    from formpursuit_msgs_py.poses import encode_pose
    from formpursuit_msgs_py.qos import COMMAND_QOS, DIAGNOSTICS_QOS, POSE_QOS
    from formpursuit_msgs_py.topics import DIAGNOSTICS_TOPIC

    rclpy, flag = _init()
    node = rclpy.create_node("fake_vrpn_mocap")
    robots = _poses(args.robots)
    pubs = {r: node.create_publisher(PoseStamped, f"/vrpn_mocap/{r}/pose", POSE_QOS) for r in robots}
    cmds: list[list[Any]] = []
    t0 = time.monotonic()
    for r in args.listen.split(","):
        node.create_subscription(
            TwistStamped, f"/{r}/cmd_vel",
            lambda m, r=r: cmds.append([time.monotonic() - t0, r, *decode_command(m)]), COMMAND_QOS)
    t_pub = 0.0
    late = {name: float(sec) for name, sec in (item.split("=") for item in args.late.split(";") if item)}
    start = {r: t0 for r in robots if r not in late}  # when each robot's poses begin [monotonic s]

    def on_health(msg: DiagnosticArray) -> None:
        for report in decode_health(msg):
            r = report.hardware_id
            if r in late and r not in start and report.level >= Level.ERROR:
                start[r] = time.monotonic() + late[r]

    node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, on_health, DIAGNOSTICS_QOS)
    try:
        while not flag.stop and time.monotonic() - max([t0, *start.values()]) < args.seconds:
            rclpy.spin_once(node, timeout_sec=0.005)
            now = time.monotonic()
            if now - t_pub >= 1 / 30:
                t_pub = now
                stamp = node.get_clock().now().nanoseconds * 1e-9
                for r, (x, y, yaw) in robots.items():
                    if r in start and now >= start[r]:
                        pubs[r].publish(encode_pose(stamp, x, y, yaw))
    finally:
        _write(args.out, {"cmds": cmds})
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _poses(spec: str) -> dict[str, tuple[float, float, float]]:
    robots: dict[str, tuple[float, float, float]] = {}
    for item in spec.split(";"):
        name, values = item.split("=")
        x, y, yaw = (float(v) for v in values.split(","))
        robots[name] = (x, y, yaw)
    return robots


def run_jam(args: argparse.Namespace) -> int:
    from std_msgs.msg import Float64MultiArray

    from formpursuit_msgs_py.qos import SHAPE_ESTIMATE_QOS
    from formpursuit_msgs_py.shapes import encode_shape_estimate

    rclpy, flag = _init()
    node = rclpy.create_node("shape_jammer")
    topics = args.topics.split(",")
    pubs = [node.create_publisher(Float64MultiArray, t, SHAPE_ESTIMATE_QOS) for t in topics]
    sent = {"length": 0, "version": 0, "nan": 0, "unknown_sender": 0}
    kinds = list(sent)
    t0, t_pub, k = time.monotonic(), 0.0, 0
    try:
        while not flag.stop and time.monotonic() - t0 < args.seconds:
            rclpy.spin_once(node, timeout_sec=0.005)
            now = time.monotonic()
            if now - t_pub < 1 / 15:
                continue
            t_pub = now
            stamp = node.get_clock().now().nanoseconds * 1e-9
            for pub in pubs:
                kind = kinds[k % len(kinds)]
                k += 1
                msg = encode_shape_estimate(99 if kind == "unknown_sender" else 1, stamp, [0.0, 0.0],
                                            [50.0, 50.0, 1.0, 2.0, 0.5])
                data = list(msg.data)
                if kind == "length":
                    data = data[:-1]
                elif kind == "version":
                    data[0] = 7.0
                elif kind == "nan":
                    data[-3] = float("nan")
                msg.data = data
                pub.publish(msg)
                sent[kind] += 1
    finally:
        _write(args.out, {"sent": sent})
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_far(args: argparse.Namespace) -> int:
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Float64MultiArray

    from formpursuit_msgs_py.poses import encode_pose
    from formpursuit_msgs_py.qos import POSE_QOS, SHAPE_ESTIMATE_QOS
    from formpursuit_msgs_py.shapes import decode_shape_any, encode_shape_estimate

    rclpy, flag = _init()
    node = rclpy.create_node("far_defender")
    robots = _poses(args.robots)
    pose_pubs = {r: node.create_publisher(PoseStamped, f"/vrpn_mocap/{r}/pose", POSE_QOS) for r in robots}
    sender = int(args.sender)
    shape_pub = node.create_publisher(Float64MultiArray, f"/d{sender}/shape_estimate", SHAPE_ESTIMATE_QOS)
    theta = [float(v) for v in args.theta.split(",")]
    far = [float(v) for v in args.far.split(",")]
    near = [float(v) for v in args.near.split(",")]
    got: list[list[Any]] = []
    t0 = time.monotonic()
    phase = ["far"]
    for r in args.listen.split(","):
        node.create_subscription(
            Float64MultiArray, f"/{r}/shape_estimate",
            lambda m, r=r: got.append([time.monotonic() - t0, phase[0], r,
                                       *decode_shape_any(m).estimate.theta.tolist()]), SHAPE_ESTIMATE_QOS)
    t_pose = t_shape = 0.0
    total = args.far_seconds + args.near_seconds
    try:
        while not flag.stop and time.monotonic() - t0 < total:
            rclpy.spin_once(node, timeout_sec=0.005)
            now = time.monotonic()
            phase[0] = "far" if now - t0 < args.far_seconds else "near"
            stamp = node.get_clock().now().nanoseconds * 1e-9
            if now - t_pose >= 1 / 30:
                t_pose = now
                for r, (x, y, yaw) in robots.items():
                    pose_pubs[r].publish(encode_pose(stamp, x, y, yaw))
            if now - t_shape >= 1 / 15:
                t_shape = now
                where = far if phase[0] == "far" else near
                shape_pub.publish(encode_shape_estimate(sender, stamp, where, theta))
    finally:
        _write(args.out, {"estimates": got})
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="mode", required=True)
    listen = sub.add_parser("listen")
    listen.add_argument("--topics", required=True)
    listen.add_argument("--kind", choices=("pose", "shape", "cmd"), required=True)
    listen.add_argument("--out", type=Path, required=True)
    listen.add_argument("--count", type=int, default=10**9)
    listen.add_argument("--max-seconds", type=float, default=15.0)
    mocap = sub.add_parser("mocap")
    mocap.add_argument("--robots", required=True, help="name=x,y,yaw;name=x,y,yaw")
    mocap.add_argument("--listen", required=True, help="robots whose cmd_vel to record")
    mocap.add_argument("--out", type=Path, required=True)
    mocap.add_argument("--seconds", type=float, default=10.0)
    mocap.add_argument("--late", default="",
                       help="name=seconds;...: poses begin that long after the first error report")
    jam = sub.add_parser("jam")
    jam.add_argument("--topics", required=True)
    jam.add_argument("--out", type=Path, required=True)
    jam.add_argument("--seconds", type=float, default=10.0)
    far = sub.add_parser("far")
    far.add_argument("--robots", required=True, help="name=x,y,yaw;name=x,y,yaw")
    far.add_argument("--sender", required=True)
    far.add_argument("--theta", required=True)
    far.add_argument("--far", required=True, help="x,y of the fake defender in the first phase")
    far.add_argument("--near", required=True, help="x,y of the fake defender in the second phase")
    far.add_argument("--far-seconds", type=float, default=4.0)
    far.add_argument("--near-seconds", type=float, default=3.0)
    far.add_argument("--listen", required=True, help="robots whose shape estimates to record")
    far.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    run = {"listen": run_listen, "mocap": run_mocap, "jam": run_jam, "far": run_far}[args.mode]
    return run(args)


if __name__ == "__main__":
    raise SystemExit(main())
