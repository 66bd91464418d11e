"""A defender node running an actor that sees the team size feeds it its live team size from membership.

The node runs in its own process on loopback (the project's harness), with its callbacks called directly:
its own and the attacker's poses, and the shape estimates of two of its five teammates.  The actor
(``phi_sincos_n``) must see ``team_size`` (6) while every teammate is still presumed present, then 3 once
the silent three have left the team.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pytest


def run_node(out: Path, weights: str, seconds: float) -> int:
    import time

    import rclpy

    from formpursuit.policies.base import Observation, PolicyAction
    from formpursuit_msgs_py.poses import encode_pose
    from formpursuit_msgs_py.shapes import encode_shape_estimate
    from formpursuit_nodes.robot.defender_node import DefenderNode

    rclpy.init(args=None)
    args = ["--ros-args", "-r", "__ns:=/d0", "-r", "__node:=defender", "-p", "id:=0", "-p", "team_size:=6",
            "-p", "wait_for_start:=false", "-p", "tick_on_pose:=true", "-p", "policy:=actor",
            "-p", f"weights:={weights}", "-p", "membership_timeout:=0.3", "-p", "check_peer_mocap:=false"]
    node = DefenderNode(cli_args=args, use_global_arguments=False)
    seen: list[tuple[int, list[float], list[float], list[float]]] = []
    inner_act = node.policy.act

    def spy(obs: Observation, rng: np.random.Generator) -> PolicyAction:
        action = inner_act(obs, rng)
        assert action.theta_dot is not None
        theta, s_a = np.asarray(obs.theta)[0, 0].tolist(), np.asarray(obs.attacker)[0].tolist()
        seen.append((obs.team_size, theta, s_a, np.asarray(action.theta_dot)[0, 0].tolist()))
        return action

    node.policy.act = spy  # type: ignore[method-assign]
    node.cmd_pub.publish = lambda m: None
    node.shape_pub.publish = lambda m: None
    callbacks = {sub.topic_name: sub.callback for sub in node.subscriptions}
    theta_mate = [0.0, 0.0, 1.0, 1.5, 0.0]
    start = time.monotonic()
    try:
        while time.monotonic() - start < seconds:
            now = node.now()
            callbacks["/vrpn_mocap/d0/pose"](encode_pose(now, 0.0, -1.0, 0.0))
            callbacks["/vrpn_mocap/a/pose"](encode_pose(now, 8.0, 5.0, 3.0))
            for mate in (1, 2):  # two teammates speak, three stay silent
                msg = encode_shape_estimate(mate, now, [0.3, -1.0], theta_mate)
                callbacks[f"/d{mate}/shape_estimate"](msg)
            node._safe_tick()
            time.sleep(1 / 30)
        out.write_text(json.dumps({"seen": seen, "tick_errors": node.tick_errors}))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


@pytest.mark.ros
def test_the_node_feeds_its_live_team_size_to_the_actor(tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    torch = pytest.importorskip("torch")
    from formpursuit.learn import nets
    from formpursuit.policies.actor import NumpyActor
    from formpursuit.settings.config import load_config
    from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

    cfg = load_config(overrides=["train.team_sizes=[3,10]"])
    actor = nets.ActorNet.from_config(cfg, input_transform="phi_sincos_n", seed=2)
    with torch.no_grad():
        for layer in actor.linears():
            layer.weight.mul_(3.0)
    weights = tmp_path / "actor_n.npz"
    nets.save_actor(actor, weights)
    out = tmp_path / "seen.json"
    argv = [sys.executable, __file__, "--out", str(out), "--weights", str(weights), "--seconds", "1.5"]
    spec = ProcessSpec("node", argv, wait=True, stderr=str(tmp_path / "node.err"),
                       stdout=str(tmp_path / "node.log"))
    res = run_isolated_group([spec], timeout_s=120.0, grace_s=2.0, env=loopback_env(log_dir=tmp_path / "log"),
                             work_dir=tmp_path)
    assert res.returncode == 0 and not res.group.timed_out, (tmp_path / "node.err").read_text()[-3000:]
    r = json.loads(out.read_text())
    assert r["tick_errors"] == 0
    sizes = [row[0] for row in r["seen"]]
    assert sizes[0] == 6 and sizes[-1] == 3, sizes  # the parameter first, then the live team
    assert set(sizes) == {6, 3} and sizes == sorted(sizes, reverse=True)
    # the node's actor gave the rates of that size, not those of the other one
    exported = NumpyActor.load(weights)
    for n, theta, s_a, rate in r["seen"]:
        np.testing.assert_allclose(rate, exported(theta, s_a, n), atol=1e-12)
        assert np.abs(np.asarray(rate) - exported(theta, s_a, 9 - n)).max() > 1e-4  # 6 <-> 3

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--weights", required=True)
    ap.add_argument("--seconds", type=float, default=1.5)
    ns = ap.parse_args()
    raise SystemExit(run_node(Path(ns.out), ns.weights, ns.seconds))
