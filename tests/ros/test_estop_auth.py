"""Signed e-stops (``formpursuit_estop_v2``): with the team's keys a safety layer obeys every stop, signed or
not, and only a release that verifies for an allowed principal and is fresh; without keys both count.

The codec cases run here; the safety node's are fed in a process of their own (``run_isolated_group``: a
network namespace with only ``lo`` and the loopback profile), calling its e-stop callback directly.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from formpursuit.security.auth import Drop, Freshness, Signer, TrustCounters, Verifier
from formpursuit.security.keys import init_keys, load_keyring
from formpursuit_msgs_py.estop import (
    ESTOP_SIGNED_SCHEMA,
    EstopAction,
    EstopCommand,
    decode_estop,
    encode_estop,
    verify_estop,
)

pytestmark = pytest.mark.ros


def _verifier(keys: Path, allowed: frozenset[str] = frozenset({"operator"})) -> Verifier:
    return Verifier(load_keyring(keys), Freshness(10.0, 0.2), TrustCounters(), allowed=allowed)


def test_a_signed_estop_round_trips_and_verifies_once(tmp_path: Path) -> None:
    init_keys(tmp_path / "k", ["operator", "d0"])
    ring = load_keyring(tmp_path / "k")
    now = time.time()
    cmd = EstopCommand(EstopAction.RELEASE, "d3", now, "formpursuit-estop@host:1", 0)
    msg = encode_estop(cmd, Signer.from_ring(ring, "operator"))
    payload = json.loads(msg.data)
    assert payload["schema"] == ESTOP_SIGNED_SCHEMA and payload["principal"] == "operator"
    got = decode_estop(msg)
    assert (got.action, got.robot, got.stamp, got.sender, got.seq) == (cmd.action, "d3", now, cmd.sender, 0)
    v = _verifier(tmp_path / "k")
    assert verify_estop(got, v, now + 0.1) is None
    assert verify_estop(decode_estop(msg), v, now + 0.2) is Drop.REPLAY  # the same message again


def test_forged_unsigned_stale_and_foreign_releases_are_refused(tmp_path: Path) -> None:
    init_keys(tmp_path / "k", ["operator", "d0"])
    ring = load_keyring(tmp_path / "k")
    now = time.time()
    op = Signer.from_ring(ring, "operator")
    stop = encode_estop(EstopCommand(EstopAction.STOP, "", now, "op", 0), op)
    tampered = decode_estop(type(stop)(data=stop.data.replace('"stop"', '"release"')))  # same code
    assert verify_estop(tampered, _verifier(tmp_path / "k"), now) is Drop.BAD_MAC
    unsigned = decode_estop(encode_estop(EstopCommand(EstopAction.RELEASE, "", now, "op", 0)))
    assert verify_estop(unsigned, _verifier(tmp_path / "k"), now) is Drop.NOT_ALLOWED  # no principal
    assert verify_estop(unsigned, _verifier(tmp_path / "k", frozenset({""})), now) is Drop.UNSIGNED
    wrong_key = Signer("operator", bytes(32))
    forged = decode_estop(encode_estop(EstopCommand(EstopAction.RELEASE, "", now, "op", 1), wrong_key))
    assert verify_estop(forged, _verifier(tmp_path / "k"), now) is Drop.BAD_MAC
    old = decode_estop(encode_estop(EstopCommand(EstopAction.RELEASE, "", now - 60.0, "op", 2), op))
    assert verify_estop(old, _verifier(tmp_path / "k"), now) is Drop.STALE
    robot = decode_estop(encode_estop(EstopCommand(EstopAction.RELEASE, "", now, "d0", 3),
                                      Signer.from_ring(ring, "d0")))
    assert verify_estop(robot, _verifier(tmp_path / "k"), now) is Drop.NOT_ALLOWED  # a robot may not release


# ------------------------------------------------------------------------------------------ the node
def run_node(out: Path, keys_dir: str) -> int:
    import rclpy
    from std_msgs.msg import String

    from formpursuit_nodes.robot.safety_node import SafetyNode

    rclpy.init(args=None)
    args = ["--ros-args", "-r", "__ns:=/d0", "-r", "__node:=safety", "-p", "robot:=d0",
            "-p", "start_hold:=0.0"]
    if keys_dir:
        args += ["-p", f"keys_dir:={keys_dir}"]
    node = SafetyNode(cli_args=args, use_global_arguments=False)
    ring = load_keyring(keys_dir) if keys_dir else None
    op = Signer.from_ring(ring, "operator") if ring is not None else None
    states: dict[str, bool] = {}

    def send(label: str, action: EstopAction, signer: Signer | None) -> None:
        msg = encode_estop(EstopCommand(action, "", time.time(), "test", 0), signer)
        node._on_estop("/estop", String(data=msg.data))
        states[label] = node.gate.stopped

    try:
        send("stop_unsigned", EstopAction.STOP, None)  # a stop counts whoever sends it
        send("release_unsigned", EstopAction.RELEASE, None)
        send("release_forged", EstopAction.RELEASE, Signer("operator", bytes(32)))
        send("release_signed", EstopAction.RELEASE, op)
        out.write_text(json.dumps({"states": states, "refused": dict(node.trust.dropped)}))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


@pytest.mark.parametrize("auth", [True, False])
def test_the_safety_layer_obeys_only_a_signed_release_when_it_has_keys(tmp_path: Path, auth: bool) -> None:
    from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

    keys = tmp_path / "keys"
    init_keys(keys, ["d0", "operator"])
    out = tmp_path / "estop.json"
    argv = [sys.executable, __file__, "--out", str(out), "--keys", str(keys) if auth else ""]
    spec = ProcessSpec("estop", argv, wait=True, stderr=str(tmp_path / "node.err"),
                       stdout=str(tmp_path / "node.log"))
    res = run_isolated_group([spec], timeout_s=120.0, grace_s=2.0, env=loopback_env(log_dir=tmp_path / "log"),
                             work_dir=tmp_path)
    assert res.returncode == 0, (tmp_path / "node.err").read_text()[-3000:]
    r = json.loads(out.read_text())
    s = r["states"]
    assert s["stop_unsigned"]  # stopped by an unsigned stop in both cases
    if auth:
        assert s["release_unsigned"] and s["release_forged"], s  # neither frees the base
        assert not s["release_signed"], s  # the operator's signed release does
        assert r["refused"].get("not_allowed", 0) == 1 and r["refused"].get("bad_mac", 0) == 1, r
    else:
        assert not s["release_unsigned"], s  # without keys anyone on the domain may release


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--keys", default="")
    ns = ap.parse_args()
    raise SystemExit(run_node(Path(ns.out), ns.keys))
