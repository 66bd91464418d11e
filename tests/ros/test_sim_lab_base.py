"""The simulator with the TurtleBot3 Burger model: commands are quantised as the real driver does, and a base
keeps driving its last command after the commander goes silent (a real base has no command timeout).

Two processes in one loopback network namespace: the simulator node (1 defender + attacker, lab scale,
``base_model: burger``, no ``cmd_timeout`` given, 100 Hz poses) and a peer (this file run as a script) that
sends ``d0`` a forward command of 0.0999 m/s and ``a`` a turn of 0.5999 rad/s at 15 Hz for 1 s after the
episode starts, then nothing, and records every pose. The driver truncates those to 0.09 m/s and 0.59 rad/s
and the wheels turn at whole Dynamixel units (0.0894 m/s; 0.5836 rad/s); a base that did not quantise would
move about 10 % (v) and 3 % (omega) faster, and one that timed out would stop. The simulator publishes
``/clock`` and steps its physics by a fixed step, so pose stamps are simulation time: the rates fitted over
seconds of poses by their stamps do not depend on how fast a loaded machine ran it (the wall-clock mode's
figures are printed by ``bench/bench_ros.py --suites lab-base``).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path
from types import FrameType

import numpy as np
import pytest

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
V_CMD, OMEGA_CMD = 0.0999, 0.5999
DRIVE_S = 1.0  # commands after the start; then silence
EPISODE_S = 5.5


def run_peer(out: Path) -> int:
    import rclpy
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    from formpursuit_msgs_py.commands import encode_command
    from formpursuit_msgs_py.poses import decode_pose
    from formpursuit_msgs_py.qos import COMMAND_QOS, POSE_QOS, STATUS_QOS
    from formpursuit_msgs_py.status import EpisodeState, decode_status
    from formpursuit_msgs_py.topics import EPISODE_STATUS_TOPIC, command_topic, pose_topic

    stop = {"flag": False}

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop["flag"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("lab_base_peer")
    cmd_pubs = {r: node.create_publisher(TwistStamped, command_topic(r), COMMAND_QOS) for r in ("d0", "a")}
    poses: dict[str, list[list[float]]] = {"d0": [], "a": []}
    states: list[list[object]] = []
    t0 = time.monotonic()

    def on_pose(robot: str, msg: PoseStamped) -> None:
        p = decode_pose(msg)
        poses[robot].append([time.monotonic() - t0, p.stamp, p.x, p.y, p.yaw])

    def on_status(msg: String) -> None:
        states.append([time.monotonic() - t0, decode_status(msg).state.value])

    for r in poses:
        node.create_subscription(PoseStamped, pose_topic(r), lambda m, r=r: on_pose(r, m), POSE_QOS)
    node.create_subscription(String, EPISODE_STATUS_TOPIC, on_status, STATUS_QOS)
    t_running = t_silent = None
    stamp_silent = None  # the newest pose stamp (simulation time) when the commander fell silent
    t_pub = 0.0
    try:
        deadline = t0 + 25.0
        while not stop["flag"] and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.005)
            now = time.monotonic()
            if t_running is None and any(s == EpisodeState.RUNNING.value for _, s in states):
                t_running = now - t0
            if states and states[-1][1] not in (EpisodeState.RUNNING.value,):
                break  # the episode ended
            if t_running is not None and now - t0 > t_running + DRIVE_S:
                if t_silent is None:
                    t_silent = now - t0
                    stamp_silent = max((p[1] for p in poses["d0"]), default=None)
                continue  # the commander has gone silent
            if now - t_pub >= 1 / 15:
                t_pub = now
                stamp = node.get_clock().now().nanoseconds * 1e-9
                cmd_pubs["d0"].publish(encode_command(V_CMD, 0.0, stamp=stamp))
                cmd_pubs["a"].publish(encode_command(0.0, OMEGA_CMD, stamp=stamp))
    finally:
        tmp = Path(str(out) + ".tmp")
        tmp.write_text(json.dumps({"poses": poses, "states": states, "t_running": t_running,
                                   "t_silent": t_silent, "stamp_silent": stamp_silent}))
        tmp.replace(out)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _fit_rate(t: np.ndarray, y: np.ndarray) -> float:
    return float(np.polyfit(t - t[0], y, 1)[0])


def test_lab_base_quantises_and_keeps_driving(tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

    out = tmp_path / "peer.json"
    sim = ProcessSpec("sim", [sys.executable, "-m", "sim_bridge.sim_node", "--ros-args",
                              "-r", "__node:=sim_bridge", "-r", "__ns:=/sim",
                              "-p", "team_size:=1", "-p", f"config:={REPO / 'config' / 'lab.yaml'}",
                              "-p", "base_model:=burger",
                              "-p", "pose_rate:=100.0", "-p", "physics_rate:=200.0",
                              "-p", "publish_clock:=true",
                              "-p", "start_delay:=0.2", "-p", f"episode_timeout:={EPISODE_S}",
                              "-p", "linger:=0.5", "-p", "ready_timeout:=20.0"],
                      wait=True, stdout=str(tmp_path / "sim.log"), stderr=str(tmp_path / "sim.err"))
    peer = ProcessSpec("peer", [sys.executable, __file__, "--out", str(out)], wait=True,
                       stderr=str(tmp_path / "peer.err"))
    env = loopback_env(log_dir=tmp_path / "ros_log")
    res = run_isolated_group([sim, peer], timeout_s=40.0, grace_s=2.0, env=env, work_dir=tmp_path)
    logs = "".join((tmp_path / f).read_text() for f in ("sim.log", "sim.err", "peer.err")
                   if (tmp_path / f).is_file())
    assert not res.group.timed_out and res.group.returncodes == {"sim": 0, "peer": 0}, (res, logs[-3000:])
    report = json.loads(out.read_text())
    assert report["t_running"] is not None and report["stamp_silent"] is not None, (report["states"], logs)
    assert report["states"][-1][1] == "timeout", report["states"]
    assert "base model burger" in logs and "timeout none" in logs, logs[-3000:]

    # poses from 0.6 s (simulated) after the commander fell silent (an ideal base with the 0.5 s timeout
    # would be standing still by then) until the end of the episode
    s_from = report["stamp_silent"] + 0.6
    d0 = np.array([p for p in report["poses"]["d0"] if p[1] >= s_from])
    att = np.array([p for p in report["poses"]["a"] if p[1] >= s_from])
    assert len(d0) > 100 and len(att) > 100, (len(d0), len(att))
    assert d0[-1, 1] - d0[0, 1] > 2.0  # seconds of silence, by the stamps
    travelled = np.hypot(d0[:, 2] - d0[0, 2], d0[:, 3] - d0[0, 3])
    speed = _fit_rate(d0[:, 1], travelled)
    turn = _fit_rate(att[:, 1], np.unwrap(att[:, 4]))
    # simulated time makes the fit exact: 0.0894 (0.09 with the driver's steps alone, 0.0999 unquantised,
    # 0 if it had timed out) and 0.5836 (0.59 with the driver's steps alone, 0.5999 unquantised)
    assert abs(speed - 0.0894) < 5e-4, speed
    assert abs(turn - 0.5836) < 3e-3, turn
    last = d0[d0[:, 1] >= d0[-1, 1] - 0.5]
    assert np.hypot(*(last[-1, 2:4] - last[0, 2:4])) > 0.02  # still driving at the very end
    print(f"burger base after the commander fell silent: v {speed:.4f} m/s (0.0894 expected), "
          f"omega {turn:.4f} rad/s (0.5836 expected), over {d0[-1, 1] - d0[0, 1]:.1f} s simulated")


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", type=Path, required=True)
    raise SystemExit(run_peer(parser.parse_args().out))
