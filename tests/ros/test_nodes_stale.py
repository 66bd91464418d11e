"""A defender node gives a zero command when its own or the attacker's pose is stale (or stamped far in the
future), and on SIGINT.

One process (this file run as a script, ``peer`` mode) starts a defender node as its child inside the same
``unshare -n`` namespace, plays motion capture for it (own pose and attacker pose, switched off in phases)
and records every ``cmd_vel`` it receives; at the end it sends SIGINT to the node and records the final
command.  The test then checks the phases by causality, not by wall-clock windows: the node and the peer
stamp with one system clock, so a command stamped more than ``stale_timeout`` after the last pose of a body
(and before that body's next pose was even sent) was decided without a fresh pose of it and must be zero,
however late a loaded machine ran either process.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

STALE_S = 0.5
DECIDE_MARGIN_S = 0.3
"""A command's stamp is taken when it is published, a little after the node read its clock to decide it."""
PHASES = (("warm", 2.0, True, True), ("both", 2.0, True, True), ("no_attacker", 1.5, True, False),
          ("again", 1.5, True, True), ("no_own", 1.5, False, True), ("future", 1.5, True, True),
          ("end", 1.0, True, True))
"""(name, duration [s], publish own pose, publish attacker pose); in ``future`` the own pose is stamped 2 s
ahead of the clock (a mocap host out of sync)."""


def run_peer(out: Path, node_log: Path) -> int:
    import rclpy
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rclpy.signals import SignalHandlerOptions

    from formpursuit_msgs_py.commands import command_stamp, decode_command
    from formpursuit_msgs_py.poses import encode_pose
    from formpursuit_msgs_py.qos import COMMAND_QOS, POSE_QOS
    from formpursuit_msgs_py.topics import command_topic, pose_topic

    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("stale_peer")
    own_pub = node.create_publisher(PoseStamped, pose_topic("d0"), POSE_QOS)
    att_pub = node.create_publisher(PoseStamped, pose_topic("a"), POSE_QOS)
    cmds: list[tuple[float | None, float, float]] = []  # (stamp, v, omega) in the order received

    def now() -> float:
        return node.get_clock().now().nanoseconds * 1e-9

    def on_cmd(msg: TwistStamped) -> None:
        c = decode_command(msg)
        cmds.append((command_stamp(msg), c.v, c.omega))

    node.create_subscription(TwistStamped, command_topic("d0"), on_cmd, COMMAND_QOS)
    argv = [sys.executable, "-m", "formpursuit_nodes.robot.defender_node", "--ros-args", "-r", "__ns:=/d0",
            "-p", "id:=0", "-p", "team_size:=1", "-p", f"stale_timeout:={STALE_S}",
            "-p", "wait_for_start:=false"]
    with open(node_log, "w") as log:
        child = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    # per phase: the clock when it began, and when the first and last pose of each body was sent
    phases: dict[str, dict[str, float | None]] = {}
    before_sigint = None
    try:
        deadline = time.monotonic() + 30.0
        while not cmds and time.monotonic() < deadline and child.poll() is None:  # the node is up
            rclpy.spin_once(node, timeout_sec=0.02)
        t_pub = 0.0
        for name, duration, own_on, att_on in PHASES:
            mark: dict[str, float | None] = {"start": now(), "own_first": None, "own_last": None,
                                             "att_first": None, "att_last": None}
            phases[name] = mark
            start = time.monotonic()
            while time.monotonic() < start + duration:
                rclpy.spin_once(node, timeout_sec=0.005)
                if time.monotonic() - t_pub >= 1 / 30:
                    t_pub = time.monotonic()
                    stamp = now()
                    for body, on in (("own", own_on), ("att", att_on)):
                        if on:
                            mark[f"{body}_first"] = mark[f"{body}_first"] or stamp
                            mark[f"{body}_last"] = stamp
                    if own_on:
                        ahead = 2.0 if name == "future" else 0.0
                        own_pub.publish(encode_pose(stamp + ahead, 0.0, 0.0, 0.0))
                    if att_on:
                        att_pub.publish(encode_pose(stamp, 8.0, 0.5, 3.0))
        before_sigint = len(cmds)
        child.send_signal(signal.SIGINT)
        end = time.monotonic() + 5.0
        while time.monotonic() < end and child.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.02)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
    finally:
        if child.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(child.pid, signal.SIGKILL)
            child.wait(timeout=5)
        out.write_text(json.dumps({"cmds": cmds, "phases": phases, "before_sigint": before_sigint,
                                   "returncode": child.returncode}))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


@pytest.mark.ros
def test_stale_pose_gives_zero_command_and_sigint_a_final_zero(tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

    out = tmp_path / "peer.json"
    node_log = tmp_path / "defender.log"
    spec = ProcessSpec("peer", [sys.executable, __file__, "--out", str(out), "--node-log", str(node_log)],
                       wait=True, stderr=str(tmp_path / "peer.err"))
    env = loopback_env(log_dir=tmp_path / "ros_log")
    res = run_isolated_group([spec], timeout_s=60.0, grace_s=2.0, env=env, work_dir=tmp_path)
    logs = node_log.read_text() if node_log.is_file() else ""
    assert res.returncode == 0 and not res.group.timed_out, (res, logs, (tmp_path / "peer.err").read_text())
    report = json.loads(out.read_text())
    cmds, ph = report["cmds"], report["phases"]
    assert all(c[0] is not None for c in cmds), "commands are TwistStamped"

    def stamped(lo: float, hi: float) -> list[list[float]]:
        return [c for c in cmds if lo < c[0] < hi]

    # Moving: with both poses fresh some command in the phase drives the base (a command followed a pose).
    # A phase's poses stay fresh for STALE_S after it, so its commands may be stamped up to then.
    for name, until in (("both", ph["no_attacker"]["start"]), ("again", ph["no_own"]["start"]),
                        ("end", math.inf)):
        moving = stamped(ph[name]["start"], until + STALE_S)
        assert moving and max(abs(c[1]) + abs(c[2]) for c in moving) > 0.05, (name, moving[-5:], logs)
    # Held: from STALE_S after a body's last pose (plus the time to publish) until its next pose was sent,
    # every command is zero; and there were commands to check (the node kept ticking on the other pose).
    held = {
        "no_attacker": (ph["both"]["att_last"], ph["again"]["att_first"]),
        "no_own": (ph["again"]["own_last"], ph["future"]["own_first"]),
    }
    for name, (last_pose, next_pose) in held.items():
        window = stamped(last_pose + STALE_S + DECIDE_MARGIN_S, next_pose)
        assert len(window) >= 5, (name, window)
        assert all(c[1] == 0.0 and c[2] == 0.0 for c in window), (name, window)
    # Stamped 2 s ahead, the own pose is no more trusted than a stale one: zero until a true one was sent.
    future = stamped(ph["future"]["own_first"], ph["end"]["own_first"])
    assert len(future) >= 5, future
    assert all(c[1] == 0.0 and c[2] == 0.0 for c in future), future
    # SIGINT: the last command the node sent, after the signal, is zero.
    after = cmds[report["before_sigint"]:]
    assert after and after[-1][1] == 0.0 and after[-1][2] == 0.0, (after[-3:], logs)
    assert report["returncode"] == 0, logs


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--node-log", type=Path, required=True)
    a = parser.parse_args()
    raise SystemExit(run_peer(a.out, a.node_log))
