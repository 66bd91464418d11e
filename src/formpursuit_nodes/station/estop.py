"""``formpursuit-estop``: stop or release the robots' safety layers (``formpursuit_nodes.robot.safety_node``).

    formpursuit-estop stop                  # every robot (the team-wide /estop)
    formpursuit-estop stop --robot d3       # one robot (/d3/estop); repeatable
    formpursuit-estop release               # clears the team-wide stop (a robot's own stop stays)
    formpursuit-estop release --robot d3

Publishes one ``formpursuit_estop_v1`` message (``formpursuit_msgs_py.estop.encode_estop``) on each topic with
the e-stop QoS (reliable, transient local), waits up to ``--discovery`` seconds (5) for ``--expect`` safety
nodes to be matched, then until every matched subscriber acknowledged it (``--ack-timeout``), and exits:
status 0 if at least ``--expect`` subscribers (default 1) were matched on every topic, else 1.  A stop
latches in each safety node until a release on the same topic; ``--hold`` keeps the publisher up until
Ctrl-C, so that a safety node that starts later also receives the stop (transient local delivers only while
its publisher lives).
"""

from __future__ import annotations

import argparse
import os
import socket
import sys
import time
from collections.abc import Sequence

from formpursuit_msgs_py.estop import EstopAction, EstopCommand, encode_estop
from formpursuit_msgs_py.qos import ESTOP_QOS
from formpursuit_msgs_py.topics import estop_topic, validate_robot_name
from formpursuit_nodes.kit.spin import init_ros


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="formpursuit-estop", description=__doc__.split("\n\n")[0])
    ap.add_argument("action", choices=[a.value for a in EstopAction], help="stop or release")
    ap.add_argument("--robot", action="append", default=[],
                    help="address this robot's own e-stop (repeatable; default: every robot, /estop)")
    ap.add_argument("--all", action="store_true", help="the team-wide /estop (the default without --robot)")
    ap.add_argument("--discovery", type=float, default=5.0,
                    help="wait this long for safety nodes to be matched before publishing [s]")
    ap.add_argument("--expect", type=int, default=1,
                    help="subscribers each topic must reach for exit status 0 (and to publish sooner)")
    ap.add_argument("--ack-timeout", type=float, default=3.0,
                    help="wait at most this long for every subscriber's acknowledgement [s]")
    ap.add_argument("--hold", action="store_true", help="stay up (until Ctrl-C) for late joiners")
    ap.add_argument("--keys", default="", metavar="DIR",
                    help="the team's key directory: sign the message (safety layers with keys obey only a "
                         "signed release; a stop is obeyed either way)")
    ap.add_argument("--key-name", default="operator", help="the principal to sign as (its key in --keys)")
    args = ap.parse_args(argv)
    for name in args.robot:
        try:
            validate_robot_name(name)
        except ValueError as exc:
            ap.error(str(exc))
    if args.discovery < 0 or args.ack_timeout < 0 or args.expect < 0:
        ap.error("--discovery, --ack-timeout and --expect must be >= 0")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(list(sys.argv[1:] if argv is None else argv))
    import rclpy
    from rclpy.duration import Duration
    from std_msgs.msg import String

    targets: list[str | None] = [*args.robot] if args.robot else []
    if args.all or not targets:
        targets.insert(0, None)
    signer = None
    if args.keys:
        from formpursuit.security.auth import Signer
        from formpursuit.security.keys import load_keyring

        try:
            signer = Signer.from_ring(load_keyring(args.keys), args.key_name)
        except (OSError, ValueError) as exc:
            hint = f"formpursuit keys add {args.keys} {args.key_name}"
            print(f"formpursuit-estop: {exc} (add it with `{hint}`)", file=sys.stderr)
            return 2
    flag = init_ros(None)
    node = rclpy.create_node("estop", namespace="/formpursuit")
    try:
        pubs = {t: node.create_publisher(String, estop_topic(t), ESTOP_QOS) for t in targets}
        end = time.monotonic() + args.discovery
        while time.monotonic() < end and not flag.stop:
            if args.expect and all(p.get_subscription_count() >= args.expect for p in pubs.values()):
                break
            rclpy.spin_once(node, timeout_sec=0.05)
        sender = f"formpursuit-estop@{socket.gethostname()}:{os.getpid()}"
        stamp = time.time()
        reached = {}
        for k, (target, pub) in enumerate(pubs.items()):
            msg = EstopCommand(EstopAction(args.action), robot=target or "", stamp=stamp, sender=sender,
                               seq=k)
            pub.publish(encode_estop(msg, signer))
        for target, pub in pubs.items():
            acked = pub.wait_for_all_acked(Duration(seconds=args.ack_timeout))
            reached[estop_topic(target)] = (pub.get_subscription_count(), acked)
        for topic, (count, acked) in reached.items():
            print(f"formpursuit-estop: {args.action} on {topic}: {count} subscriber(s)"
                  f"{'' if acked else ', NOT all acknowledged'}; stamp {stamp:.6f}", flush=True)
        ok = all(count >= args.expect and acked for count, acked in reached.values())
        if args.hold:
            print("formpursuit-estop: holding the message for late joiners until Ctrl-C")
            while not flag.stop:
                rclpy.spin_once(node, timeout_sec=0.1)
        return 0 if ok else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
