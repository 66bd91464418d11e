"""A foreign episode-status publisher can neither start nor stop an authenticated team.

Two defender processes (``keys_dir`` set, ``wait_for_start`` true) and a peer process (this file run as
a script) in one loopback namespace.  The peer plays motion capture and, in phases, publishes statuses:
``running`` unsigned and signed with a key that is not the team's (``foreign_start``), the simulator's
genuine signed ``running`` (``start``), ``breached`` unsigned, forged and replayed, and a stale genuine
one (``foreign_stop``), then the genuine ``captured`` (``stop``).  It records every command.  The robots
must hold still until the genuine start, keep driving through the foreign stops, and stop at the genuine
end; causality is by the commands' stamps against the phases' start times, with a margin for the
decision in flight.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import pytest

PHASES = (("warm", 4.0), ("foreign_start", 3.0), ("start", 2.5), ("foreign_stop", 3.0), ("stop", 1.5))
MARGIN_S = 0.3


def run_peer(out: Path, keys: Path) -> int:
    import rclpy
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from std_msgs.msg import String

    from formpursuit.security.auth import Signer
    from formpursuit.security.keys import load_keyring
    from formpursuit_msgs_py.commands import command_stamp, decode_command
    from formpursuit_msgs_py.poses import encode_pose
    from formpursuit_msgs_py.qos import COMMAND_QOS, POSE_QOS, STATUS_QOS
    from formpursuit_msgs_py.status import EpisodeState, EpisodeStatus, encode_status, encode_status_v2
    from formpursuit_msgs_py.topics import EPISODE_STATUS_TOPIC, command_topic, pose_topic

    rclpy.init(args=None)
    node = rclpy.create_node("status_peer")
    pubs = {r: node.create_publisher(PoseStamped, pose_topic(r), POSE_QOS) for r in ("d0", "d1", "a")}
    status_pub = node.create_publisher(String, EPISODE_STATUS_TOPIC, STATUS_QOS)
    cmds: list[list[float | str | None]] = []
    for r in ("d0", "d1"):
        node.create_subscription(TwistStamped, command_topic(r),
                                 lambda m, r=r: cmds.append([r, command_stamp(m), decode_command(m).v]),
                                 COMMAND_QOS)
    sim = Signer.from_ring(load_keyring(keys), "sim")
    foreign = Signer("sim", bytes(32))
    defender_key = Signer.from_ring(load_keyring(keys), "d1")  # a team key, but not a status sender's

    def now() -> float:
        return node.get_clock().now().nanoseconds * 1e-9

    def status(state: EpisodeState, stamp: float) -> EpisodeStatus:
        return EpisodeStatus(state, stamp, 0, None, "test")

    starts: dict[str, float] = {}
    replayed: String | None = None
    t_pose = 0.0
    for name, duration in PHASES:
        starts[name] = now()
        end = time.monotonic() + duration
        k = 0
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.005)
            if time.monotonic() - t_pose < 1 / 30:
                continue
            t_pose = time.monotonic()
            t = now()
            pubs["d0"].publish(encode_pose(t, 0.0, -1.0, 0.0))
            pubs["d1"].publish(encode_pose(t, 1.0, -1.0, 0.0))
            pubs["a"].publish(encode_pose(t, 0.5, 9.0, -1.57))
            k += 1
            if k % 5:
                continue
            if name == "foreign_start":
                msgs = [encode_status(status(EpisodeState.RUNNING, t)),
                        encode_status_v2(status(EpisodeState.RUNNING, t), "sim", foreign),
                        encode_status_v2(status(EpisodeState.RUNNING, t), "d1", defender_key)]
                status_pub.publish(msgs[(k // 5) % 3])
            elif name == "start" and k == 5:
                replayed = encode_status_v2(status(EpisodeState.RUNNING, t), "sim", sim)
                status_pub.publish(replayed)
            elif name == "foreign_stop":
                stop = status(EpisodeState.BREACHED, t)
                msgs = [encode_status(stop), encode_status_v2(stop, "sim", foreign),
                        encode_status_v2(stop, "d1", defender_key),
                        encode_status_v2(status(EpisodeState.BREACHED, t - 120.0), "sim", sim)]  # stale
                if replayed is not None:
                    msgs.append(replayed)  # the genuine start, again: a replay
                status_pub.publish(msgs[(k // 5) % len(msgs)])
            elif name == "stop" and k == 5:
                status_pub.publish(encode_status_v2(status(EpisodeState.CAPTURED, t), "sim", sim))
    out.write_text(json.dumps({"cmds": cmds, "starts": starts}))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


@pytest.mark.ros
@pytest.mark.slow
def test_foreign_status_neither_starts_nor_stops_the_team(tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    from formpursuit.security.keys import init_keys
    from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

    keys = tmp_path / "keys"
    init_keys(keys, ["d0", "d1", "sim"])
    specs = []
    for i in (0, 1):
        argv = [sys.executable, "-m", "formpursuit_nodes.robot.defender_node",
                "--ros-args", "-r", f"__ns:=/d{i}",
                "-r", "__node:=defender", "-p", f"id:={i}", "-p", "team_size:=2", "-p", f"keys_dir:={keys}",
                "-p", "stale_timeout:=0.5"]
        specs.append(ProcessSpec(f"d{i}", argv, stdout=str(tmp_path / f"d{i}.log"),
                                 stderr=str(tmp_path / f"d{i}.err")))
    out = tmp_path / "peer.json"
    specs.append(ProcessSpec("peer", [sys.executable, __file__, "--out", str(out), "--keys", str(keys)],
                             wait=True, start_delay_s=1.0, stderr=str(tmp_path / "peer.err")))
    res = run_isolated_group(specs, timeout_s=60.0, grace_s=2.0, env=loopback_env(log_dir=tmp_path / "log"),
                             work_dir=tmp_path)
    assert not res.group.timed_out and res.group.returncodes["peer"] == 0, (tmp_path / "peer.err").read_text()
    r = json.loads(out.read_text())
    starts, cmds = r["starts"], r["cmds"]
    order = [name for name, _ in PHASES]

    def moving(phase: str, skip: float = MARGIN_S) -> list[float]:
        lo = starts[phase] + skip
        nxt = order.index(phase) + 1
        hi = starts[order[nxt]] if nxt < len(order) else float("inf")
        return [abs(c[2]) for c in cmds if lo <= c[1] < hi]

    assert max(moving("warm"), default=0.0) == 0.0, "moved before any status"
    foreign = moving("foreign_start")
    assert foreign and max(foreign) == 0.0, "a foreign status started the team"
    assert max(moving("start", skip=1.0)) > 0.1, "the genuine status did not start the team"
    late = moving("foreign_stop", skip=1.0)
    assert late and max(late) > 0.1, "a foreign status stopped the team"
    assert max(moving("stop", skip=0.8)) == 0.0, "the genuine end did not stop the team"
    logs = (tmp_path / "d0.log").read_text() + (tmp_path / "d0.err").read_text()
    trust = json.loads(logs.split(": trust ", 1)[1].split(" tick_errors", 1)[0])  # the exit report
    drops = trust["dropped_by_sender"]
    for key in ("?/old_version", "sim/bad_mac", "d1/not_allowed", "sim/replay", "sim/stale"):
        assert drops.get(key, 0) >= 1, (key, drops)
    assert trust["accepted"].get("sim") == 2  # the genuine start and end, nothing else

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", required=True)
    ap.add_argument("--keys", required=True)
    ns = ap.parse_args()
    raise SystemExit(run_peer(Path(ns.out), Path(ns.keys)))
