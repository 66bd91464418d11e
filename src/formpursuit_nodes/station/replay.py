"""Replay a recording's topics on their original timing (rehearse defender nodes against a real session).

    formpursuit-replay run.mcap                      # mocap poses only (the default: --topics mocap)
    formpursuit-replay run.mcap --topics all --rate 0.5
    formpursuit-replay run.mcap --topics /vrpn_mocap/a/pose,/vrpn_mocap/d0/pose

Messages go out in log-time order, spaced as they were received (divided by ``--rate``), each on its
recorded topic with the wire contract's QoS of its kind.  Header stamps are shifted by default
(``--stamps shift``) so that the first message carries the replay's start time and the spacing of stamps is
kept: the nodes' staleness checks compare stamps with their own clock, so poses with the original stamps
(``--stamps original``) would all be stale unless the clocks are shifted too.

Runs in the caller's ROS environment (domain, profile): start it where the nodes under rehearsal run, e.g.
inside the same loopback group.  It waits up to ``--wait`` s for a subscriber on every replayed topic.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from formpursuit_nodes.station.recording import KIND_QOS, RecordedMessage, iter_recording


def select(messages: Sequence[RecordedMessage], topics: str) -> list[RecordedMessage]:
    """``mocap``: pose topics; ``all``: everything but ``/clock``; else a comma-separated list of topics."""
    if topics == "mocap":
        return [m for m in messages if m.kind == "pose"]
    if topics == "all":
        return [m for m in messages if m.kind != "clock"]
    wanted = {t.strip() for t in topics.split(",") if t.strip()}
    return [m for m in messages if m.topic in wanted]


def _set_stamp(msg: Any, seconds: float) -> None:
    from formpursuit_msgs_py.clock import seconds_to_time

    msg.header.stamp = seconds_to_time(max(seconds, 0.0))


def replay(path: Path, topics: str = "mocap", rate: float = 1.0, stamps: str = "shift", wait_s: float = 5.0,
           args: Sequence[str] | None = None) -> int:
    """Publish the selected messages of ``path``; returns the number published."""
    import rclpy

    from formpursuit_msgs_py.clock import time_to_seconds
    from formpursuit_msgs_py.msgdefs import message_class
    from formpursuit_nodes.kit.clock import clock_seconds
    from formpursuit_nodes.kit.spin import init_ros

    if rate <= 0:
        raise ValueError("rate must be > 0")
    chosen = select(list(iter_recording(path)), topics)
    if not chosen:
        print(f"formpursuit-replay: nothing to replay in {path} for --topics {topics}", file=sys.stderr)
        return 0
    flag = init_ros(args)
    node = rclpy.create_node("replay")
    sent = 0
    try:
        pubs: dict[str, Any] = {}
        classes: dict[str, Any] = {}
        for m in chosen:
            if m.topic not in pubs:
                classes[m.topic] = message_class(m.schema)
                pubs[m.topic] = node.create_publisher(classes[m.topic], m.topic, KIND_QOS.get(m.kind,
                                                                                              KIND_QOS["other"]))
        end_wait = time.monotonic() + wait_s
        while (not flag.stop and time.monotonic() < end_wait
               and any(p.get_subscription_count() == 0 for p in pubs.values())):
            rclpy.spin_once(node, timeout_sec=0.05)
        first_log = chosen[0].log_time_ns
        first_stamp: float | None = None
        t0_wall = time.monotonic()
        t0_ros = clock_seconds(node)
        for m in chosen:
            if flag.stop:
                break
            target = t0_wall + (m.log_time_ns - first_log) * 1e-9 / rate
            while not flag.stop and (delay := target - time.monotonic()) > 0:
                time.sleep(min(delay, 0.05))
            if stamps != "original" and hasattr(classes[m.topic], "header"):
                msg = m.decode()
                stamp = time_to_seconds(msg.header.stamp)
                if first_stamp is None:
                    first_stamp = stamp
                if stamps == "shift":
                    _set_stamp(msg, t0_ros + (stamp - first_stamp) / rate)
                else:
                    _set_stamp(msg, clock_seconds(node))
                pubs[m.topic].publish(msg)
            else:
                pubs[m.topic].publish(m.data)  # the recorded CDR bytes as they are
            sent += 1
        end = time.monotonic() + 0.3  # let the last messages leave
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    span = (chosen[-1].log_time_ns - chosen[0].log_time_ns) * 1e-9
    n_topics = len({m.topic for m in chosen})
    print(f"formpursuit-replay: published {sent} of {len(chosen)} messages on {n_topics} "
          f"topics ({span:.1f} s recorded, rate {rate:g})")
    return sent


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="formpursuit-replay", description=__doc__.split("\n\n")[0])
    ap.add_argument("recording", type=Path, help="MCAP file written by formpursuit-launch --record")
    ap.add_argument("--topics", default="mocap", help="mocap (pose topics), all, or topic1,topic2,...")
    ap.add_argument("--rate", type=float, default=1.0, help="replay speed factor (2: twice as fast)")
    ap.add_argument("--stamps", choices=("shift", "original", "now"), default="shift",
                    help="header stamps: shifted to the replay's start (default), as recorded, or now")
    ap.add_argument("--wait", type=float, default=5.0, help="wait this long for subscribers [s]")
    args, ros_args = ap.parse_known_args(sys.argv[1:] if argv is None else argv)
    replay(args.recording, args.topics, args.rate, args.stamps, args.wait, ["formpursuit-replay", *ros_args])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
