"""The simulator node with bodies: two Burgers driven into each other stop in contact, the attacker backed
into a wall stops at it, every contact is reported on ``/formpursuit/contacts`` and the result file counts
them and holds the episode's separations.

Two processes in one loopback network namespace: the simulator node (two defenders and the attacker at lab
scale, ``config/lab.yaml``: every robot a disc of 0.105 m, walls, Burger bases, ``/clock`` with a fixed
physics step, no mocap noise) and a peer (this file run as a script) that, once the episode runs, steers
each defender at the other (0.2 m/s when facing it) and backs the attacker up at 0.2 m/s (it spawns near
the edge, facing the protected disk, so it backs into a wall), recording every pose and contact report until
the episode's end.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from pathlib import Path
from types import FrameType

import pytest

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
ROBOTS = ("d0", "d1", "a")
EPISODE_S = 8.0
"""Simulated episode [s]: the defenders start at most 1.8 m apart (the spawn annulus) and close at 0.4 m/s
once they face each other, the attacker is within 0.4 m of a wall: both touch within a few seconds."""
CONTACT = 0.21
"""Two Burgers' centres at contact [m]."""
OVERLAP_TOL = 1e-9
"""How far a published pose may show bodies overlapping [m]: the model resolves to contact exactly up to
rounding (~1e-16 m per operation), and the pose message carries float64."""
TOUCH_TOL = 1e-4
"""How far apart bodies in contact may be [m]: sliding along another body at 0.2 m/s for one 1/60 s physics
step opens a gap of (3.3 mm)^2 / (2 x 0.21 m) = 2.6e-5 m (the motion along the contact is kept)."""


def run_peer(out: Path) -> int:
    import rclpy
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    from formpursuit_msgs_py.commands import encode_command
    from formpursuit_msgs_py.contacts import decode_contact
    from formpursuit_msgs_py.poses import decode_pose
    from formpursuit_msgs_py.qos import COMMAND_QOS, CONTACTS_QOS, POSE_QOS, STATUS_QOS
    from formpursuit_msgs_py.status import EpisodeState, decode_status
    from formpursuit_msgs_py.topics import CONTACTS_TOPIC, EPISODE_STATUS_TOPIC, command_topic, pose_topic

    stop = {"flag": False}

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop["flag"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("contact_peer")
    cmd_pubs = {r: node.create_publisher(TwistStamped, command_topic(r), COMMAND_QOS) for r in ROBOTS}
    poses: dict[str, list[list[float]]] = {r: [] for r in ROBOTS}
    latest: dict[str, tuple[float, float, float]] = {}
    contacts: list[dict[str, object]] = []
    states: list[str] = []

    def on_pose(robot: str, msg: PoseStamped) -> None:
        p = decode_pose(msg)
        poses[robot].append([p.stamp, p.x, p.y])
        latest[robot] = (p.x, p.y, p.yaw)

    def on_contact(msg: String) -> None:
        c = decode_contact(msg)
        contacts.append({"event": c.event, "robot": c.robot, "touching": c.touching, "kind": c.kind,
                         "gap_m": c.gap_m, "depth_m": c.depth_m})

    for r in ROBOTS:
        node.create_subscription(PoseStamped, pose_topic(r), lambda m, r=r: on_pose(r, m), POSE_QOS)
    node.create_subscription(String, CONTACTS_TOPIC, on_contact, CONTACTS_QOS)
    node.create_subscription(String, EPISODE_STATUS_TOPIC,
                             lambda m: states.append(decode_status(m).state.value), STATUS_QOS)

    def toward(me: str, other: str) -> tuple[float, float]:
        if me not in latest or other not in latest:
            return 0.0, 0.0
        x, y, yaw = latest[me]
        err = math.atan2(latest[other][1] - y, latest[other][0] - x) - yaw
        err = math.atan2(math.sin(err), math.cos(err))
        return (0.2 if abs(err) < 0.3 else 0.0), max(-2.5, min(2.5, 3.0 * err))

    t_pub = 0.0
    try:
        deadline = time.monotonic() + 40.0
        while not stop["flag"] and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.005)
            if states and states[-1] != EpisodeState.RUNNING.value:
                break  # the episode ended
            now = time.monotonic()
            if now - t_pub < 1 / 15:
                continue
            t_pub = now
            running = bool(states) and states[-1] == EpisodeState.RUNNING.value
            cmds = {"d0": toward("d0", "d1"), "d1": toward("d1", "d0"), "a": (-0.2, 0.0)} if running else {}
            stamp = node.get_clock().now().nanoseconds * 1e-9
            for r in ROBOTS:  # zeros until the start: the simulator waits for every robot's command
                v, omega = cmds.get(r, (0.0, 0.0))
                cmd_pubs[r].publish(encode_command(v, omega, stamp=stamp))
        for _ in range(50):  # reports of the last step may still be on their way
            rclpy.spin_once(node, timeout_sec=0.01)
    finally:
        tmp = Path(str(out) + ".tmp")
        tmp.write_text(json.dumps({"poses": poses, "contacts": contacts, "states": states}))
        tmp.replace(out)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def test_bodies_driven_into_each_other_and_a_wall_are_stopped_reported_and_summed(tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

    out, result_file = tmp_path / "peer.json", tmp_path / "result.json"
    sim = ProcessSpec("sim", [sys.executable, "-m", "sim_bridge.sim_node", "--ros-args",
                              "-r", "__node:=sim_bridge", "-r", "__ns:=/sim",
                              "-p", "team_size:=2", "-p", f"config:={REPO / 'config' / 'lab.yaml'}",
                              "-p", "seed:=13", "-p", "base_model:=burger",
                              "-p", "publish_clock:=true", "-p", "start_delay:=0.2",
                              "-p", f"episode_timeout:={EPISODE_S}", "-p", f"result_file:={result_file}",
                              "-p", "linger:=0.5", "-p", "ready_timeout:=20.0"],
                      wait=True, stdout=str(tmp_path / "sim.log"), stderr=str(tmp_path / "sim.err"))
    peer = ProcessSpec("peer", [sys.executable, __file__, "--out", str(out)], wait=True,
                       stderr=str(tmp_path / "peer.err"))
    env = loopback_env(log_dir=tmp_path / "ros_log")
    res = run_isolated_group([sim, peer], timeout_s=45.0, grace_s=2.0, env=env, work_dir=tmp_path)
    logs = "".join((tmp_path / f).read_text() for f in ("sim.log", "sim.err", "peer.err")
                   if (tmp_path / f).is_file())
    assert not res.group.timed_out and res.group.returncodes == {"sim": 0, "peer": 0}, (res, logs[-3000:])
    report = json.loads(out.read_text())
    result = json.loads(result_file.read_text())
    assert result["state"] == "timeout", (result, logs[-3000:])

    begins = [c for c in report["contacts"] if c["event"] == "begin"]
    pairs = [c for c in begins if c["kind"] == "defender_defender"]
    walls = [c for c in begins if c["kind"] == "wall"]
    assert pairs and {(c["robot"], c["touching"]) for c in pairs} == {("d0", "d1")}, report["contacts"]
    assert any(c["robot"] == "a" and str(c["touching"]).startswith("wall") for c in walls), report["contacts"]
    assert all(float(c["depth_m"]) > 0 for c in pairs)  # the commanded motion went into the other body
    # the summary counts what was reported (reliable stream, subscribed before the start)
    counts = result["contacts"]
    assert counts["from"] == "contact model"
    assert (counts["defender_defender"], counts["wall"]) == (len(pairs), len(walls)), (counts, begins)
    assert counts["attacker"] == 0

    sep = result["separation"]
    assert sep["radii"] == {"d0": 0.105, "d1": 0.105, "a": 0.105}
    assert sep["defenders_min_centre_pair"] == ["d0", "d1"]
    assert -OVERLAP_TOL <= sep["defenders_min_gap_m"] <= TOUCH_TOL, sep  # they touched, never overlapped
    assert sep["defenders_min_centre_m"] == pytest.approx(CONTACT + sep["defenders_min_gap_m"], abs=1e-12)
    assert -OVERLAP_TOL <= sep["min_wall_gap_m"] <= OVERLAP_TOL, sep  # against the wall, not through it

    # what motion capture showed: never two bodies overlapping
    d0, d1 = report["poses"]["d0"], report["poses"]["d1"]
    by_stamp = {p[0]: p for p in d1}
    shared = [(p, by_stamp[p[0]]) for p in d0 if p[0] in by_stamp]
    assert len(shared) > 100, len(shared)
    closest = min(math.hypot(p[1] - q[1], p[2] - q[2]) for p, q in shared)
    assert CONTACT - OVERLAP_TOL <= closest <= CONTACT + TOUCH_TOL, closest
    print(f"contacts: {len(pairs)} defender-defender, {len(walls)} wall; closest defenders {closest:.6f} m")


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", type=Path, required=True)
    raise SystemExit(run_peer(parser.parse_args().out))
