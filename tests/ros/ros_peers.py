"""Child processes of the recording, commander and ``--real`` tests (run as scripts, not collected).

``listen``: subscribe to ``--topics`` (each decoded by its kind: pose, shape or cmd, with the contract's QoS)
and write every arrival ``[t_recv (monotonic s), topic, values...]`` to ``--out`` as JSON once ``--count``
messages arrived or at ``--max-seconds``.

``mocap``: play a fake vrpn_mocap for robots ``--robots`` (name=x,y,yaw; fixed poses stamped now, 30 Hz, on
``/vrpn_mocap/<robot>/pose``, best effort) and record every ``cmd_vel`` of the robots in ``--listen`` for
``--seconds``; writes the commands to ``--out``.

Both handle SIGINT/SIGTERM themselves and every loop is bounded.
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

    from formpursuit_msgs_py import (
        COMMAND_QOS,
        POSE_QOS,
        SHAPE_ESTIMATE_QOS,
        decode_command,
        decode_pose,
        decode_shape_estimate,
    )

    rclpy, flag = _init()
    node = rclpy.create_node("test_listener")
    got: list[list[Any]] = []

    def on_pose(topic: str, msg: PoseStamped) -> None:
        p = decode_pose(msg)
        got.append([time.monotonic(), topic, p.stamp, p.x, p.y, p.yaw])

    def on_shape(topic: str, msg: Float64MultiArray) -> None:
        e = decode_shape_estimate(msg)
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
    from geometry_msgs.msg import PoseStamped, TwistStamped

    from formpursuit_msgs_py import COMMAND_QOS, POSE_QOS, decode_command, encode_pose

    rclpy, flag = _init()
    node = rclpy.create_node("fake_vrpn_mocap")
    robots: dict[str, tuple[float, float, float]] = {}
    for item in args.robots.split(";"):
        name, values = item.split("=")
        x, y, yaw = (float(v) for v in values.split(","))
        robots[name] = (x, y, yaw)
    pubs = {r: node.create_publisher(PoseStamped, f"/vrpn_mocap/{r}/pose", POSE_QOS) for r in robots}
    cmds: list[list[Any]] = []
    t0 = time.monotonic()
    for r in args.listen.split(","):
        node.create_subscription(
            TwistStamped, f"/{r}/cmd_vel",
            lambda m, r=r: cmds.append([time.monotonic() - t0, r, *decode_command(m)]), COMMAND_QOS)
    t_pub = 0.0
    try:
        while not flag.stop and time.monotonic() - t0 < args.seconds:
            rclpy.spin_once(node, timeout_sec=0.005)
            now = time.monotonic()
            if now - t_pub >= 1 / 30:
                t_pub = now
                stamp = node.get_clock().now().nanoseconds * 1e-9
                for r, (x, y, yaw) in robots.items():
                    pubs[r].publish(encode_pose(stamp, x, y, yaw))
    finally:
        _write(args.out, {"cmds": cmds})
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
    args = parser.parse_args()
    return run_listen(args) if args.mode == "listen" else run_mocap(args)


if __name__ == "__main__":
    raise SystemExit(main())
