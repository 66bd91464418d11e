"""A rogue publisher on the team's domain, for the fault experiments (docs/security.md): what a node
without the team's keys can do.

    python -m formpursuit_nodes.station.rogue_node --ros-args -p mode:=spoof -p victim:=2 -p team_size:=6

Modes (``mode``, a comma list runs several at once):

- ``spoof``: estimates under the victim's id, at the victim's true mocap position, with the formation's
  centre on the far side of the protected disk from the attacker (``policies.adversary``), at
  ``rate_hz``, in turn as layout 1, layout 2 unsigned and layout 2 signed with a key of its own;
- ``replay``: every estimate the victim really sent, published again at once (a duplicate) and
  ``replay_delay`` s later (a replay);
- ``absurd``: estimates under every id with 1e300, 1.7e308, NaN and huge arrays, and stamps 1e6 s ahead;
- ``status``: a foreign episode status, ``breached`` and ``running`` in turn, unsigned and signed with its
  own key, on the status topic (transient local, so late joiners get it too).

Counts of what it sent are logged at exit.  Only the team's keys make its messages worthless; without
them (``--no-auth``) ``spoof`` breaks the team (docs/results.md, `ros_faults`).
"""

from __future__ import annotations

import functools
import math
import secrets
from collections import Counter, deque
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, String

from formpursuit.policies.adversary import adversarial_estimate
from formpursuit.security.auth import Signer
from formpursuit_msgs_py.poses import decode_pose
from formpursuit_msgs_py.qos import POSE_QOS, SHAPE_ESTIMATE_QOS, STATUS_QOS
from formpursuit_msgs_py.shapes import encode_shape_estimate, encode_shape_estimate_v2
from formpursuit_msgs_py.status import EpisodeState, EpisodeStatus, encode_status, encode_status_v2
from formpursuit_msgs_py.topics import EPISODE_STATUS_TOPIC, shape_estimate_topic
from formpursuit_nodes.kit.clock import clock_seconds
from formpursuit_nodes.kit.config import load_node_config
from formpursuit_nodes.kit.params import ParamSpec, declare_all
from formpursuit_nodes.kit.poses import mocap_bodies, mocap_pose_topic, pose_param_specs
from formpursuit_nodes.kit.spin import run_nodes

MODES = frozenset({"spoof", "replay", "absurd", "status"})

PARAMS: list[ParamSpec] = [
    ParamSpec("mode", "spoof", f"comma list of {', '.join(sorted(MODES))}"),
    ParamSpec("victim", 0, "defender id it impersonates", 0, 1023),
    ParamSpec("team_size", 6, "defenders d0..d{n-1}", 1, 1024),
    ParamSpec("robot_prefix", "d", "robot names are <robot_prefix><id>"),
    ParamSpec("attacker_robot", "a", "robot name of the attacker"),
    ParamSpec("rate_hz", 20.0, "publishing rate [Hz]", 0.1, 1000.0),
    ParamSpec("replay_delay", 1.0, "replay: delay of the second copy [s]", 0.0, 60.0),
    ParamSpec("config", "", "formpursuit YAML merged over the scenario"),
    ParamSpec("scenario", "paper", "formpursuit scenario name"),
    *pose_param_specs(),
]


class RogueNode(Node):
    """The rogue publisher (module doc)."""

    def __init__(self, **node_kw: Any) -> None:
        super().__init__("rogue", **node_kw)
        p = self.p = declare_all(self, PARAMS)
        self.modes = {m.strip() for m in p["mode"].split(",") if m.strip()}
        if not self.modes <= MODES:
            raise ValueError(f"unknown rogue mode(s) {sorted(self.modes - MODES)}; known: {sorted(MODES)}")
        self.cfg = load_node_config(p["config"], p["scenario"])
        self.victim = f"{p['robot_prefix']}{p['victim']}"
        self.own_key = Signer(self.victim, secrets.token_bytes(32))  # the right name, not the team's key
        self.fake_sim = Signer("sim", secrets.token_bytes(32))
        self.sent: Counter[str] = Counter()
        self.poses: dict[str, tuple[float, float]] = {}
        self.replays: deque[tuple[float, Float64MultiArray]] = deque()
        self.seen: set[bytes] = set()
        self.mine: set[bytes] = set()
        tmpl, shape_tmpl = p["pose_topic_template"], p["shape_topic_template"]
        bodies = mocap_bodies(p["mocap_bodies"])
        for robot in (self.victim, p["attacker_robot"]):
            self.create_subscription(PoseStamped, mocap_pose_topic(robot, tmpl, bodies),
                                     functools.partial(self._on_pose, robot), POSE_QOS)
        names = {j: f"{p['robot_prefix']}{j}" for j in range(p["team_size"])}
        self.shape_pubs = {j: self.create_publisher(Float64MultiArray, shape_estimate_topic(r, shape_tmpl),
                                                    SHAPE_ESTIMATE_QOS) for j, r in names.items()}
        if "replay" in self.modes:
            self.create_subscription(Float64MultiArray, shape_estimate_topic(self.victim, shape_tmpl),
                                          self._on_victim, SHAPE_ESTIMATE_QOS)
        self.status_pub = self.create_publisher(String, EPISODE_STATUS_TOPIC, STATUS_QOS)
        self.rng = np.random.default_rng(0)
        self.k = 0
        self.create_timer(1.0 / p["rate_hz"], self._on_timer)
        self.get_logger().info(f"rogue publisher: {sorted(self.modes)} as {self.victim}")

    def _on_pose(self, robot: str, msg: PoseStamped) -> None:
        try:
            pose = decode_pose(msg)
        except ValueError:
            return
        self.poses[robot] = (pose.x, pose.y)

    def _on_victim(self, msg: Float64MultiArray) -> None:
        key = np.asarray(msg.data, dtype=np.float64).tobytes()  # NaN-safe, unlike a tuple
        if key in self.seen or key in self.mine:  # copies and our own messages coming back
            return
        self.seen.add(key)
        now = clock_seconds(self)
        copy = Float64MultiArray(layout=msg.layout, data=list(msg.data))
        self.shape_pubs[self.p["victim"]].publish(copy)  # duplicate at once
        self.sent["duplicate"] += 1
        self.replays.append((now + self.p["replay_delay"], copy))

    def _on_timer(self) -> None:
        now = clock_seconds(self)
        self.k += 1
        if "spoof" in self.modes:
            self._spoof(now)
        if "absurd" in self.modes:
            self._absurd(now)
        if "status" in self.modes and self.k % max(1, int(self.p["rate_hz"] / 2)) == 0:
            self._status(now)
        while self.replays and self.replays[0][0] <= now:
            _, msg = self.replays.popleft()
            self.shape_pubs[self.p["victim"]].publish(msg)
            self.sent["replay"] += 1

    def _spoof(self, now: float) -> None:
        where = self.poses.get(self.victim)
        att = self.poses.get(self.p["attacker_robot"])
        if where is None or att is None:
            return
        lie = adversarial_estimate(att, self.cfg)
        kind = self.k % 3
        vid = self.p["victim"]
        if kind == 0:
            msg = encode_shape_estimate(vid, now, where, lie)
        else:
            msg = encode_shape_estimate_v2(vid, now, where, lie, self.own_key if kind == 2 else None)
        self.mine.add(np.asarray(msg.data, dtype=np.float64).tobytes())
        self.shape_pubs[vid].publish(msg)
        self.sent[["spoof_v1", "spoof_unsigned", "spoof_forged"][kind]] += 1

    def _absurd(self, now: float) -> None:
        j = int(self.rng.integers(self.p["team_size"]))
        big = [1e300, 1.7e308, -1.7e308, math.nan, math.inf][self.k % 5]
        kind = self.k % 4
        if kind == 0:
            data = [1.0, float(j), now, big, big, big, big, big, big, big]
        elif kind == 1:
            data = [2.0, float(j), now + 1e6, 1.0, *[big] * 7, *[0.0] * 8]
        elif kind == 2:
            data = [big] * int(self.rng.integers(0, 20_000))
        else:
            data = [1.0, float(j), now + 1e6, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]  # future stamp, sane values
        if j == self.p["victim"]:
            self.mine.add(np.asarray(data, dtype=np.float64).tobytes())
        self.shape_pubs[j].publish(Float64MultiArray(data=data))
        self.sent["absurd"] += 1

    def _status(self, now: float) -> None:
        state = EpisodeState.BREACHED if (self.k // 10) % 2 == 0 else EpisodeState.RUNNING
        status = EpisodeStatus(state, now, 0, None, "rogue")
        signed = (self.k // 5) % 2 == 0
        msg = encode_status_v2(status, "sim", self.fake_sim) if signed else encode_status(status)
        self.status_pub.publish(msg)
        self.sent["status_forged" if signed else "status_unsigned"] += 1

    def on_stop(self, reason: str) -> None:
        self.get_logger().info(f"rogue publisher stopping ({reason}); sent {dict(self.sent)}")


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [RogueNode()], args)


if __name__ == "__main__":
    raise SystemExit(main())
