"""No input crashes a defender: every decoder and a live defender node fed random and adversarial messages.

``test_decoders_never_raise_anything_but_decode_error``: every decoder of the wire contract, driven with
seeded random and hand-picked adversarial messages (NaN, inf, 1e300, 1.7e308, huge arrays, wrong lengths,
wrong versions, broken JSON, deep nesting), raises nothing but ``DecodeError``.

``test_defender_node_survives_fuzzed_inputs``: this file run as a script (``node`` mode, inside the
project's loopback network namespace) builds a real ``DefenderNode`` and calls its own subscription
callbacks (found by topic on the node) with thousands of fuzzed poses, shape estimates (unsigned, forged,
and signed by a teammate's real key with absurd values), statuses and objects of the wrong type, while a
valid own and attacker pose keep the tick running.  Every command and broadcast the node publishes is
captured: all must be finite and within the base's limits and the admissible set, the tick must never
raise, and the policy must really have run (the team moved), so the check cannot pass by doing nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ADVERSARIAL = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1.7e308, -1.7e308, 5e-324, 0.0, -0.0, 2.0**53,
               2.0**31, -1.0, 1.0, 2.0]


def _number(rng: np.random.Generator) -> float:
    if rng.uniform() < 0.5:
        return float(ADVERSARIAL[rng.integers(len(ADVERSARIAL))])
    return float(rng.normal() * 10.0 ** rng.integers(-3, 6))


def fuzz_array(rng: np.random.Generator, valid: list[float]) -> list[float]:
    """A Float64MultiArray payload: a valid one with some values replaced, or random of any length."""
    r = rng.uniform()
    if r < 0.45:
        data = list(valid)
        for k in rng.choice(len(data), size=int(rng.integers(1, 4)), replace=False):
            data[int(k)] = _number(rng)
        return data
    if r < 0.5:
        return [_number(rng) for _ in range(int(rng.integers(10_000, 100_000)))]  # huge
    return [_number(rng) for _ in range(int(rng.integers(0, 40)))]


def fuzz_json(rng: np.random.Generator, valid: str) -> str:
    r = rng.uniform()
    if r < 0.2:
        return "[" * 100_000 + "]" * 100_000  # deep nesting
    if r < 0.4:
        d = json.loads(valid)
        key = list(d)[int(rng.integers(len(d)))]
        d[key] = [None, 1e999, -1, "x" * 1000, {"a": 1}, [1], True, 2**70][int(rng.integers(8))]
        return json.dumps(d)
    if r < 0.6:
        return valid.replace("running", "breached").replace("captured", "running")  # forged content
    if r < 0.7:
        return valid[: int(rng.integers(len(valid)))]
    return "".join(chr(int(c)) for c in rng.integers(1, 0x2FF, size=int(rng.integers(0, 200))))


def _pose(rng: np.random.Generator, now: float) -> Any:
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.frame_id = ["world", "world", "map", ""][int(rng.integers(4))]
    ahead = float([0.0, 0.1, 0.3, 10.0, 1e6, -1e6, -5.0][int(rng.integers(7))])
    t = max(0.0, min(now + ahead, 2.0**31 - 2))
    msg.header.stamp.sec = int(t)
    msg.header.stamp.nanosec = int((t % 1) * 1e9) % 1_000_000_000
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (_number(rng) if rng.uniform() < 0.5 else float(rng.uniform(-5, 5)) for _ in range(3))
    q.x, q.y, q.z, q.w = (_number(rng) if rng.uniform() < 0.3 else float(rng.normal()) for _ in range(4))
    return msg


# ---------------------------------------------------------------------------------------------- decoders
@pytest.mark.slow
def test_decoders_never_raise_anything_but_decode_error() -> None:
    pytest.importorskip("rclpy")
    from geometry_msgs.msg import Twist, TwistStamped
    from std_msgs.msg import Float64MultiArray, String

    from formpursuit.security.auth import Signer
    from formpursuit_msgs_py.commands import decode_command
    from formpursuit_msgs_py.decoding import DecodeError
    from formpursuit_msgs_py.poses import decode_pose
    from formpursuit_msgs_py.shape_rates import decode_shape_rates
    from formpursuit_msgs_py.shapes import decode_shape_any, encode_shape_estimate, encode_shape_estimate_v2
    from formpursuit_msgs_py.status import EpisodeState, EpisodeStatus, decode_status_any, encode_status_v2

    rng = np.random.default_rng(12)
    signer = Signer("d1", bytes(range(32)))
    v1 = list(encode_shape_estimate(1, 5.0, [1.0, 2.0], [0.0, 1.0, 0.5, 1.5, -1.0]).data)
    v2 = list(encode_shape_estimate_v2(1, 5.0, [1.0, 2.0], [0.0, 1.0, 0.5, 1.5, -1.0], signer).data)
    running = EpisodeStatus(EpisodeState.RUNNING, 3.0)
    status = encode_status_v2(running, "d1", signer).data
    outcomes = {"ok": 0, "rejected": 0}

    def attempt(fn: Any, *args: Any) -> None:
        try:
            fn(*args)
            outcomes["ok"] += 1
        except DecodeError:
            outcomes["rejected"] += 1

    for _ in range(1500):
        arr = Float64MultiArray(data=fuzz_array(rng, v1 if rng.uniform() < 0.5 else v2))
        attempt(decode_shape_any, arr)
        attempt(decode_shape_any, arr, {1, 2})
        attempt(decode_shape_rates, Float64MultiArray(data=fuzz_array(rng, [0.1] * 5)))
        attempt(decode_status_any, String(data=fuzz_json(rng, status)))
        attempt(decode_pose, _pose(rng, float(rng.uniform(0, 1e4))))
        twist = Twist()
        twist.linear.x, twist.angular.z = _number(rng), _number(rng)
        attempt(decode_command, twist)
        attempt(decode_command, TwistStamped(twist=twist))
    assert outcomes["ok"] > 500 and outcomes["rejected"] > 2000, outcomes  # both paths really exercised


# ---------------------------------------------------------------------------------------------- the node
V_MAX, OMEGA_MAX = 2.0, 4.0


def run_node(out: Path, keys_dir: str, steps: int, seed: int) -> int:
    import time

    import rclpy
    from std_msgs.msg import Float64MultiArray, String

    from formpursuit.robot.trust import PeerBounds
    from formpursuit.security.auth import Signer
    from formpursuit.security.keys import load_keyring
    from formpursuit_msgs_py.poses import encode_pose
    from formpursuit_msgs_py.shapes import decode_shape_any, encode_shape_estimate, encode_shape_estimate_v2
    from formpursuit_msgs_py.status import EpisodeState, EpisodeStatus, encode_status_v2
    from formpursuit_nodes.robot.defender_node import DefenderNode

    rclpy.init(args=None)
    args = ["--ros-args", "-r", "__ns:=/d0", "-r", "__node:=defender", "-p", "id:=0", "-p", "team_size:=4",
            "-p", "wait_for_start:=false", "-p", "tick_on_pose:=true", "-p", "trim_f:=1",
            "-p", f"v_max:={V_MAX}", "-p", f"omega_max:={OMEGA_MAX}"]
    if keys_dir:
        args += ["-p", f"keys_dir:={keys_dir}"]
    node = DefenderNode(cli_args=args, use_global_arguments=False)
    cmds: list[tuple[float, float]] = []
    shapes: list[list[float]] = []
    node.cmd_pub.publish = lambda m: cmds.append((m.twist.linear.x, m.twist.angular.z))
    node.shape_pub.publish = lambda m: shapes.append(decode_shape_any(m).estimate.theta.tolist())
    callbacks = {sub.topic_name: sub.callback for sub in node.subscriptions}
    rng = np.random.default_rng(seed)
    ring = load_keyring(keys_dir) if keys_dir else None
    insider = Signer.from_ring(ring, "d2") if ring is not None else None
    forger = Signer("d3", bytes(32))  # the right name, the wrong key
    theta_ok = [0.0, 0.0, 1.0, 1.5, 0.0]
    t_sim = 0.0
    try:
        for k in range(steps):
            now = node.now()
            t_sim += 1 / 30
            # the valid frame that keeps the policy ticking: the robot walks, the attacker approaches
            callbacks["/vrpn_mocap/d0/pose"](encode_pose(now, 0.5 * math.sin(t_sim), -1.0, 0.0))
            callbacks["/vrpn_mocap/a/pose"](encode_pose(now, 8.0 - 0.1 * t_sim, 5.0, 3.0))
            kind = int(rng.integers(7))
            sender = int(rng.integers(1, 4))
            topic = f"/d{sender}/shape_estimate"
            if kind == 0:  # teammate's own estimate, signed by a real insider key, with absurd values
                bad = [_number(rng) if rng.uniform() < 0.5 else v for v in theta_ok]
                pos = [_number(rng), _number(rng)] if rng.uniform() < 0.5 else [0.3, -1.0]
                try:
                    msg = encode_shape_estimate_v2(2, max(0.0, now + float(rng.choice([0, 0.5, 1e6]))),
                                                   pos, bad, insider)
                except ValueError:  # the encoder refuses NaN: send the raw array instead
                    msg = Float64MultiArray(data=[2.0, 2.0, now, 1.0, *pos, *bad, *[0.0] * 8])
                callbacks["/d2/shape_estimate"](msg)
            elif kind == 1:  # forged or unsigned estimates and fuzzed arrays of any shape
                base = list(encode_shape_estimate_v2(sender, now, [0.3, -1.0], theta_ok,
                                                     forger if rng.uniform() < 0.5 else None).data)
                callbacks[topic](Float64MultiArray(data=fuzz_array(rng, base)))
            elif kind == 2:
                base = list(encode_shape_estimate(sender, now, [0.3, -1.0], theta_ok).data)
                callbacks[topic](Float64MultiArray(data=fuzz_array(rng, base)))
            elif kind == 3:  # poses of every body, fuzzed (future stamps, 1e308, zero quaternions)
                body = ["/vrpn_mocap/d0/pose", "/vrpn_mocap/a/pose", f"/vrpn_mocap/d{sender}/pose"]
                callbacks[body[int(rng.integers(3))]](_pose(rng, now))
            elif kind == 4 and ring is not None:  # statuses: forged, unsigned, broken (without keys anyone
                # may end the episode: that is what the keys are for)
                fake_sim = Signer("sim", bytes(32))
                st = encode_status_v2(EpisodeStatus(EpisodeState.BREACHED, now), "sim",
                                      fake_sim if rng.uniform() < 0.5 else None)
                callbacks["/formpursuit/episode_status"](String(data=fuzz_json(rng, st.data)))
            elif kind == 5 or kind == 4:  # objects of the wrong type
                victim = list(callbacks)[int(rng.integers(len(callbacks)))]
                wrong = [None, 3, "x", String(data="{}"), Float64MultiArray()][int(rng.integers(5))]
                callbacks[victim](wrong)
            else:  # an honest teammate, so that negotiation runs
                honest = Signer.from_ring(ring, "d1") if ring is not None else None
                msg = encode_shape_estimate_v2(1, now, [0.3, -1.0], theta_ok, honest)
                callbacks["/d1/shape_estimate"](msg)
            if k % 5 == 0:
                node._safe_tick()  # the timer's path as well
            time.sleep(0.0005)
        bounds = PeerBounds.from_config(node.cfg)
        out.write_text(json.dumps({
            "cmds": cmds, "shapes": shapes, "ticks": node.ticks, "tick_errors": node.tick_errors,
            "trust": node.trust.snapshot(),
            "in_bounds": [bounds.check([0.0, 0.0], th) is None for th in shapes],
            "started": node.started, "finished": node.finished}))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


@pytest.mark.ros
@pytest.mark.parametrize("auth", [True, pytest.param(False, marks=pytest.mark.slow)])
def test_defender_node_survives_fuzzed_inputs(tmp_path: Path, auth: bool) -> None:
    pytest.importorskip("rclpy")
    from formpursuit.security.keys import init_keys
    from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

    keys = tmp_path / "keys"
    if auth:
        init_keys(keys, ["d0", "d1", "d2", "d3", "sim"])
    out = tmp_path / "fuzz.json"
    argv = [sys.executable, __file__, "--out", str(out), "--keys", str(keys) if auth else "",
            "--steps", "2000", "--seed", "5"]
    spec = ProcessSpec("fuzz", argv, wait=True,
                       stderr=str(tmp_path / "fuzz.err"), stdout=str(tmp_path / "fuzz.log"))
    res = run_isolated_group([spec], timeout_s=240.0, grace_s=2.0, env=loopback_env(log_dir=tmp_path / "log"),
                             work_dir=tmp_path)
    assert res.returncode == 0 and not res.group.timed_out, (tmp_path / "fuzz.err").read_text()[-3000:]
    r = json.loads(out.read_text())
    cmds = np.array(r["cmds"])
    assert r["tick_errors"] == 0, r["trust"]
    assert np.all(np.isfinite(cmds)), "a non-finite command"
    assert np.all(np.abs(cmds[:, 0]) <= V_MAX) and np.all(np.abs(cmds[:, 1]) <= OMEGA_MAX)
    shapes = np.array(r["shapes"])
    assert np.all(np.isfinite(shapes)) and all(r["in_bounds"]), "a broadcast left the admissible set"
    # not vacuous: the policy ran (15 Hz of the node's clock) and drove the base; the fuzz was seen and
    # dropped by reason
    assert r["ticks"] > 200 and np.abs(cmds[:, 0]).max() > 0.1, (r["ticks"], np.abs(cmds).max(axis=0))
    dropped = r["trust"]["dropped"]
    assert dropped.get("error", 0) > 50  # wrong types were caught by the callbacks' guard
    assert dropped.get("out_of_bounds", 0) > 50
    assert dropped.get("future", 0) + dropped.get("stamp", 0) > 20
    if auth:
        assert dropped.get("bad_mac", 0) > 20 and dropped.get("unsigned", 0) > 20
        assert dropped.get("old_version", 0) > 50
        assert not r["finished"], "an unsigned or forged status ended the episode"
    assert r["trust"]["accepted"].get("d1", 0) > 100


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--keys", default="")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    ns = ap.parse_args()
    raise SystemExit(run_node(Path(ns.out), ns.keys, ns.steps, ns.seed))
