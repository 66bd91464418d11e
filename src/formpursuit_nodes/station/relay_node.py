"""The fault-injection relay: every pose and shape-estimate topic of the team, republished under a prefix
with loss (independent or bursty), delay, jitter, reordering and duplication
(``formpursuit.evaluation.link_faults``).

    python -m formpursuit_nodes.station.relay_node --ros-args -p team_size:=6 \
        -p faults:="loss=0.2,burst=5,delay=0.1,jitter=0.03"

The defenders then read ``<prefix><topic>`` (their ``pose_input_template`` and ``shape_input_template``;
``formpursuit-launch --faults SPEC`` sets both), while the simulator, the attacker and the recorder see
the true topics.  Each topic has its own fault chain; every receiver of a topic gets the same fate of a
message (one relay, not one per link).  Counts per topic are logged at exit.
"""

from __future__ import annotations

import functools
import heapq
import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from formpursuit.evaluation.link_faults import FaultSpec, LinkFaults
from formpursuit_msgs_py.qos import POSE_QOS, SHAPE_ESTIMATE_QOS
from formpursuit_msgs_py.topics import shape_estimate_topic
from formpursuit_nodes.kit.params import ParamSpec, declare_all
from formpursuit_nodes.kit.poses import mocap_bodies, mocap_pose_topic, pose_param_specs
from formpursuit_nodes.kit.spin import run_nodes

PARAMS: list[ParamSpec] = [
    ParamSpec("team_size", 6, "defenders d0..d{n-1}", 1, 1024),
    ParamSpec("robot_prefix", "d", "robot names are <robot_prefix><id>"),
    ParamSpec("attacker_robot", "a", "robot name of the attacker"),
    ParamSpec("prefix", "/faulty", "the relayed topics are <prefix><topic>"),
    ParamSpec("faults", "", "loss, burst, delay, jitter, reorder, reorder_hold, duplicate (key=value list)"),
    ParamSpec("seed", 0, "seed of the fault draws", 0, 2**31 - 1),
    *pose_param_specs(),
]


class RelayNode(Node):
    def __init__(self, **node_kw: Any) -> None:
        super().__init__("fault_relay", **node_kw)
        p = declare_all(self, PARAMS)
        spec = FaultSpec.parse(p["faults"])
        seeds = np.random.SeedSequence(p["seed"])
        robots = [f"{p['robot_prefix']}{i}" for i in range(p["team_size"])]
        pose_t, shape_t = p["pose_topic_template"], p["shape_topic_template"]
        bodies = mocap_bodies(p["mocap_bodies"])
        streams: list[tuple[type, str, Any]] = [
            (PoseStamped, mocap_pose_topic(r, pose_t, bodies), POSE_QOS)
            for r in [*robots, p["attacker_robot"]]]
        streams += [(Float64MultiArray, shape_estimate_topic(r, shape_t), SHAPE_ESTIMATE_QOS) for r in robots]
        self.links: dict[str, LinkFaults] = {}
        self.queue: list[tuple[float, int, Any, Any]] = []
        self._order = itertools.count()
        for (msg_type, topic, qos), seq in zip(streams, seeds.spawn(len(streams)), strict=True):
            out = self.create_publisher(msg_type, p["prefix"] + topic, qos)
            self.links[topic] = LinkFaults(spec, np.random.default_rng(seq))
            self.create_subscription(msg_type, topic, functools.partial(self._on_msg, topic, out), qos)
        self.create_timer(0.002, self._on_timer)
        self.get_logger().info(f"fault relay {spec} on {len(streams)} topics -> {p['prefix']}/...")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_msg(self, topic: str, out: Any, msg: Any) -> None:
        now = self._now()
        for t in self.links[topic].deliveries(now):
            if t <= now:
                out.publish(msg)
            else:
                heapq.heappush(self.queue, (t, next(self._order), out, msg))

    def _on_timer(self) -> None:
        now = self._now()
        while self.queue and self.queue[0][0] <= now:
            _, _, out, msg = heapq.heappop(self.queue)
            out.publish(msg)

    def on_stop(self, reason: str) -> None:
        sent = sum(link.sent for link in self.links.values())
        lost = sum(link.lost for link in self.links.values())
        dup = sum(link.duplicated for link in self.links.values())
        self.get_logger().info(f"fault relay stopping ({reason}): {sent} messages, {lost} lost "
                               f"({lost / max(sent, 1):.3f}), {dup} duplicated")


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [RelayNode()], args)


if __name__ == "__main__":
    raise SystemExit(main())
