"""The live view: each defender's formation, the protected disk, capture and communication radii as
``visualization_msgs/MarkerArray`` on ``/formpursuit/markers`` (frame: the mocap frame), for Foxglove or
RViz, and for the recording.

The node hears what the team says on the wire (each defender's shape estimate, which carries the defender's
position, and the attacker's mocap pose; not the defenders' 30 Hz poses, to stay cheap) and publishes at
``rate_hz``, per defender ``<robot>``: namespace ``<robot>/arc`` (its own estimate's arc from the first slot
to the last, ``formpursuit.monitor.view.arc_of``: centre, radius and angular span from ``theta``),
``<robot>/slots`` (the n slots of that estimate), ``<robot>/own_slot`` (the slot it tracks, its id),
``<robot>/capture`` (a flat disk of radius ``r_cap`` around the position in its estimate) and
``<robot>/comm`` (``r_com``); namespace ``protected_disk`` (``rho_p`` around the origin) and ``<attacker>``
(its pose). Every marker lives ``lifetime`` s, so a robot that falls silent drops out of the view. Nothing
here decides anything.

Run: ``python -m formpursuit_nodes.station.view_node --ros-args -p team_size:=6 -p config:=config/lab.yaml``.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import Marker, MarkerArray

from formpursuit.monitor.view import arc_of, arc_points
from formpursuit_msgs_py.decoding import SafeDecoder
from formpursuit_msgs_py.markers import cylinder, line_strip, sphere, sphere_list
from formpursuit_msgs_py.poses import PlanarPose, decode_pose
from formpursuit_msgs_py.qos import MARKERS_QOS, POSE_QOS, SHAPE_ESTIMATE_QOS
from formpursuit_msgs_py.shapes import ShapeEstimate, ShapeEstimateFilter
from formpursuit_msgs_py.topics import MARKERS_TOPIC, shape_estimate_topic
from formpursuit_nodes.kit.clock import clock_seconds
from formpursuit_nodes.kit.config import load_node_config
from formpursuit_nodes.kit.params import ParamSpec, declare_all
from formpursuit_nodes.kit.poses import mocap_bodies, mocap_pose_topic, pose_param_specs
from formpursuit_nodes.kit.spin import run_nodes

PARAMS: list[ParamSpec] = [
    ParamSpec("team_size", 6, "number of defenders (robots <robot_prefix>0..)", 1, 1024),
    ParamSpec("robot_prefix", "d", "defender robot names are <robot_prefix><id>"),
    ParamSpec("attacker_robot", "a", "robot name of the attacker"),
    ParamSpec("config", "", "formpursuit YAML merged over the scenario (r_cap, r_com, rho_p)"),
    ParamSpec("scenario", "paper", "formpursuit scenario name"),
    ParamSpec("rate_hz", 5.0, "marker rate [Hz]", 0.1, 60.0),
    ParamSpec("lifetime", 1.0, "each marker's lifetime [s]", 0.05, 60.0),
    ParamSpec("stale_timeout", 1.0, "a pose or estimate older than this is not drawn [s]", 0.01, 60.0),
    *pose_param_specs(),
]

# sizes in units of r_cap, so the view reads the same at paper and at lab scale
ARC_WIDTH, SLOT_SIZE, OWN_SLOT_SIZE, ATTACKER_SIZE, DISK_HEIGHT = 0.1, 0.3, 0.5, 0.6, 0.02
ARC_SAMPLES = 24
"""Points of each arc's line strip (every point is a message object: the view's cost is mostly these; the
circles are flat cylinders, which cost none)."""
DEFENDER = (0.1, 0.45, 0.9, 1.0)
SLOTS = (0.1, 0.45, 0.9, 0.5)
CAPTURE = (0.9, 0.6, 0.0, 0.35)
COMM = (0.5, 0.5, 0.5, 0.08)
DISK = (0.85, 0.1, 0.1, 0.3)
ATTACKER = (0.85, 0.1, 0.1, 1.0)


class ViewNode(Node):
    def __init__(self, node_name: str = "view") -> None:
        super().__init__(node_name)
        p = declare_all(self, PARAMS)
        self.p = p
        self.world = load_node_config(p["config"], p["scenario"]).world
        n = p["team_size"]
        self.n = n
        self.defenders = [f"{p['robot_prefix']}{i}" for i in range(n)]
        self.frame = p["frame_id"] or "world"
        self.poses: dict[str, PlanarPose] = {}
        self.estimates: dict[int, ShapeEstimate] = {}
        log = self.get_logger()
        frame = p["frame_id"] or None
        self._dec_pose: SafeDecoder[PoseStamped, PlanarPose] = SafeDecoder(
            lambda m: decode_pose(m, expected_frame_id=frame), log, what="mocap pose")
        self._dec_shape = ShapeEstimateFilter(log, known_ids=range(n))
        att = p["attacker_robot"]
        topic = mocap_pose_topic(att, p["pose_topic_template"], mocap_bodies(p["mocap_bodies"]))
        self.create_subscription(PoseStamped, topic, functools.partial(self._on_pose, att), POSE_QOS)
        for name in self.defenders:
            self.create_subscription(Float64MultiArray, shape_estimate_topic(name, p["shape_topic_template"]),
                                     self._on_shape, SHAPE_ESTIMATE_QOS)
        self.pub = self.create_publisher(MarkerArray, MARKERS_TOPIC, MARKERS_QOS)
        self.create_timer(1.0 / p["rate_hz"], self._on_timer)
        log.info(f"live view of {n} defenders on {MARKERS_TOPIC} (frame {self.frame})")

    def _on_pose(self, name: str, msg: PoseStamped) -> None:
        pose = self._dec_pose(msg)
        if pose is not None:
            self.poses[name] = pose

    def _on_shape(self, msg: Float64MultiArray) -> None:
        est = self._dec_shape(msg)
        if est is not None:
            old = self.estimates.get(est.sender_id)
            if old is None or est.stamp >= old.stamp:
                self.estimates[est.sender_id] = est

    def markers(self, now: float) -> list[Marker]:
        """The markers at ``now`` from what was heard (fresh poses and estimates only)."""
        p, w, fr, life = self.p, self.world, self.frame, self.p["lifetime"]
        u = w.r_cap
        stale = p["stale_timeout"]
        out = [cylinder("protected_disk", 0, fr, now, (0.0, 0.0), w.rho_p, 0.01, DISK, life)]
        for i, name in enumerate(self.defenders):
            est = self.estimates.get(i)
            if est is not None and abs(now - est.stamp) <= stale:
                arc = arc_of(est.theta, self.n)
                xy = (float(est.position[0]), float(est.position[1]))
                out += [line_strip(f"{name}/arc", 0, fr, now, arc_points(arc, ARC_SAMPLES), ARC_WIDTH * u,
                                   DEFENDER, life),
                        sphere_list(f"{name}/slots", 0, fr, now, arc.slots, SLOT_SIZE * u, SLOTS, life),
                        sphere(f"{name}/own_slot", 0, fr, now, arc.slots[i], OWN_SLOT_SIZE * u, DEFENDER,
                               life),
                        cylinder(f"{name}/capture", 0, fr, now, xy, w.r_cap, DISK_HEIGHT * u, CAPTURE, life),
                        cylinder(f"{name}/comm", 0, fr, now, xy, w.r_com, DISK_HEIGHT * u, COMM, life)]
        att = self.poses.get(p["attacker_robot"])
        if att is not None and abs(now - att.stamp) <= stale:
            out.append(sphere(p["attacker_robot"], 0, fr, now, (att.x, att.y), ATTACKER_SIZE * u, ATTACKER,
                              life))
        return out

    def _on_timer(self) -> None:
        self.pub.publish(MarkerArray(markers=self.markers(clock_seconds(self))))


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [ViewNode()], args, flush_s=0.1)


if __name__ == "__main__":
    raise SystemExit(main())
