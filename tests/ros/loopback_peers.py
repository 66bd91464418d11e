"""Child processes of ``test_loopback_pubsub.py`` (run as scripts, not collected by pytest).

``pub``: publishes shape estimates through the codec at ``--rate`` Hz; every ``--bad-every``-th tick it sends
a message with a wrong layout version instead, which the subscriber must drop without crashing.
``sub``: decodes with ``ShapeEstimateFilter``, and when it has ``--count`` valid estimates (or at
``--max-seconds``) writes what it received to ``--out`` as JSON.

Both handle SIGINT/SIGTERM themselves (rclpy is initialised without its signal handlers) and spin with
``spin_once(timeout_sec=...)`` until asked to stop or a deadline passes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
from pathlib import Path
from types import FrameType

import numpy as np
import numpy.typing as npt

SENDER_ID = 3
ROBOT = "defender_3"


def expected_estimate(tick: int) -> tuple[float, npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The stamp [s], position (2,) [m] and theta (5,) that ``pub`` sends at ``tick`` (a 15 Hz clock)."""
    stamp = tick / 15.0
    position = np.array([0.1 * tick, -0.2 * tick + 1.5])
    theta = np.array([1.0 + tick, -2.0 * tick, math.sin(0.1 * tick), 0.5 + 0.01 * tick, -0.3 * tick])
    return stamp, position, theta


def tick_from_stamp(stamp: float) -> int:
    return round(stamp * 15.0)


class _StopFlag:
    def __init__(self) -> None:
        self.stop = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.stop = True


def _init_ros() -> _StopFlag:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    flag = _StopFlag()
    signal.signal(signal.SIGINT, flag)
    signal.signal(signal.SIGTERM, flag)
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    return flag


def run_pub(args: argparse.Namespace) -> int:
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from formpursuit_msgs_py.qos import SHAPE_ESTIMATE_QOS
    from formpursuit_msgs_py.shapes import encode_shape_estimate
    from formpursuit_msgs_py.topics import shape_estimate_topic

    flag = _init_ros()
    node = rclpy.create_node("loopback_pub")
    pub = node.create_publisher(Float64MultiArray, shape_estimate_topic(ROBOT), SHAPE_ESTIMATE_QOS)
    state = {"tick": 0}

    def on_timer() -> None:
        tick = state["tick"]
        state["tick"] += 1
        stamp, position, theta = expected_estimate(tick)
        msg = encode_shape_estimate(SENDER_ID, stamp, position, theta)
        if args.bad_every > 0 and tick % args.bad_every == args.bad_every - 1:
            data = list(msg.data)
            data[0] = 2.0  # a future layout version this receiver does not understand
            msg.data = data
        pub.publish(msg)

    node.create_timer(1.0 / args.rate, on_timer)
    deadline = time.monotonic() + args.max_seconds
    try:
        while not flag.stop and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        print(f"pub: {state['tick']} ticks", file=sys.stderr)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


class _ListLogger:
    def __init__(self) -> None:
        self.messages: list[str] = []

    def warning(self, message: str, /) -> None:
        self.messages.append(message)
        print(f"sub warning: {message}", file=sys.stderr)


def run_sub(args: argparse.Namespace) -> int:
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from formpursuit_msgs_py.qos import SHAPE_ESTIMATE_QOS
    from formpursuit_msgs_py.shapes import ShapeEstimateFilter
    from formpursuit_msgs_py.topics import shape_estimate_topic

    flag = _init_ros()
    node = rclpy.create_node("loopback_sub")
    logger = _ListLogger()
    decode = ShapeEstimateFilter(logger, known_ids={SENDER_ID}, throttle_period_s=args.throttle_s)
    received: list[dict[str, object]] = []

    def on_msg(msg: Float64MultiArray) -> None:
        est = decode(msg)
        if est is not None:
            received.append(
                {
                    "sender_id": est.sender_id,
                    "stamp": est.stamp,
                    "position": est.position.tolist(),
                    "theta": est.theta.tolist(),
                }
            )

    node.create_subscription(Float64MultiArray, shape_estimate_topic(ROBOT), on_msg, SHAPE_ESTIMATE_QOS)
    start = time.monotonic()
    deadline = start + args.max_seconds
    try:
        while not flag.stop and time.monotonic() < deadline and len(received) < args.count:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        result = {
            "received": received,
            "accepted": decode.accepted,
            "rejected": {reason.value: n for reason, n in decode.rejected.items()},
            "warnings": logger.messages,
            "elapsed_s": time.monotonic() - start,
            "env": {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "RMW_IMPLEMENTATION")},
        }
        tmp = Path(str(args.out) + ".tmp")
        tmp.write_text(json.dumps(result))
        tmp.replace(args.out)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="mode", required=True)
    pub = sub.add_parser("pub")
    pub.add_argument("--rate", type=float, default=15.0)
    pub.add_argument("--bad-every", type=int, default=10)
    pub.add_argument("--max-seconds", type=float, default=25.0)
    sb = sub.add_parser("sub")
    sb.add_argument("--out", type=Path, required=True)
    sb.add_argument("--count", type=int, default=30)
    sb.add_argument("--max-seconds", type=float, default=15.0)
    sb.add_argument("--throttle-s", type=float, default=5.0)
    args = parser.parse_args()
    return run_pub(args) if args.mode == "pub" else run_sub(args)


if __name__ == "__main__":
    raise SystemExit(main())
