"""What a run's recording holds, and how to read it back (shared by recorder, replay and plot-run).

A recording is an MCAP file in the ROS 2 convention (profile ``ros2``): one schema per message type with
encoding ``ros2msg`` (the dependency-expanded ``.msg`` text, ``formpursuit_msgs_py.msgdefs``), one channel per
topic with message encoding ``cdr`` (the serialized message exactly as it travelled) and the rosbag2 channel
metadata ``offered_qos_profiles``, plus two formpursuit keys per channel: ``formpursuit_kind`` (``pose``,
``cmd``, ``shape``, ``shape_rate``, ``status``, ``clock``,
``diagnostics``, ``markers``, ``contacts`` or ``other``) and ``formpursuit_robot`` (the robot
name for per-robot topics, else empty).  A metadata record ``formpursuit_run`` carries the launcher's settings
(scenario, seed, defenders, policy, ...).  Log times are the recorder's wall-clock receive times [ns].
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, String
from visualization_msgs.msg import MarkerArray

from formpursuit_msgs_py.qos import (
    CLOCK_QOS,
    COMMAND_QOS,
    CONTACTS_QOS,
    DIAGNOSTICS_QOS,
    MARKERS_QOS,
    POSE_QOS,
    SHAPE_ESTIMATE_QOS,
    SHAPE_RATE_COMMAND_QOS,
    STATUS_QOS,
)
from formpursuit_msgs_py.topics import (
    CLOCK_TOPIC,
    CONTACTS_TOPIC,
    DEFAULT_COMMAND_TOPIC_TEMPLATE,
    DEFAULT_POSE_TOPIC_TEMPLATE,
    DEFAULT_SHAPE_ESTIMATE_TOPIC_TEMPLATE,
    DIAGNOSTICS_TOPIC,
    EPISODE_STATUS_TOPIC,
    MARKERS_TOPIC,
    SHAPE_RATE_COMMAND_TOPIC,
    command_topic,
    pose_topic,
    shape_estimate_topic,
    shape_rate_command_topic,
)

__all__ = [
    "KIND_QOS",
    "KNOWN_TYPES",
    "RUN_METADATA",
    "RecordedMessage",
    "TopicSpec",
    "iter_recording",
    "qos_yaml",
    "read_run_info",
    "run_topics",
]

RUN_METADATA: Final = "formpursuit_run"
"""Name of the MCAP metadata record holding the launcher's settings."""

KNOWN_TYPES: Final = (PoseStamped, TwistStamped, Twist, Float64MultiArray, String, Clock, DiagnosticArray,
                      MarkerArray)
"""Message types of the wire contract (the recorder also picks up other topics of these types)."""

DISCOVERY_QOS: Final = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                                  reliability=ReliabilityPolicy.BEST_EFFORT,
                                  durability=DurabilityPolicy.VOLATILE)
"""QoS for topics found by discovery: best effort + volatile accepts every publisher."""

KIND_QOS: Final[dict[str, QoSProfile]] = {
    "pose": POSE_QOS,
    "cmd": COMMAND_QOS,
    "shape": SHAPE_ESTIMATE_QOS,
    "shape_rate": SHAPE_RATE_COMMAND_QOS,
    "status": STATUS_QOS,
    "clock": CLOCK_QOS,
    "diagnostics": DIAGNOSTICS_QOS,
    "markers": MARKERS_QOS,
    "contacts": CONTACTS_QOS,
    "other": DISCOVERY_QOS,
}
"""The wire contract's QoS of each kind of topic (used to record and to replay)."""


@dataclass(frozen=True)
class TopicSpec:
    """One recorded topic: name, message class, kind (see the module doc) and robot name (or empty)."""

    topic: str
    msg_type: Any
    kind: str
    robot: str = ""

    @property
    def qos(self) -> QoSProfile:
        return KIND_QOS[self.kind]


def run_topics(
    team_size: int,
    *,
    robot_prefix: str = "d",
    attacker_robot: str = "a",
    pose_template: str = DEFAULT_POSE_TOPIC_TEMPLATE,
    command_template: str = DEFAULT_COMMAND_TOPIC_TEMPLATE,
    shape_template: str = DEFAULT_SHAPE_ESTIMATE_TOPIC_TEMPLATE,
    stamped_cmd: bool = True,
    clock: bool = True,
    bodies: dict[str, str] | None = None,
) -> list[TopicSpec]:
    """Every topic of a run with ``team_size`` defenders and one attacker, per the wire contract."""
    cmd_type = TwistStamped if stamped_cmd else Twist
    defenders = [f"{robot_prefix}{i}" for i in range(team_size)]
    out: list[TopicSpec] = []
    for robot in [*defenders, attacker_robot]:
        out.append(TopicSpec(pose_topic((bodies or {}).get(robot, robot), pose_template), PoseStamped, "pose",
                             robot))
        out.append(TopicSpec(command_topic(robot, command_template), cmd_type, "cmd", robot))
    for robot in defenders:
        out.append(TopicSpec(shape_estimate_topic(robot, shape_template), Float64MultiArray, "shape", robot))
        out.append(TopicSpec(shape_rate_command_topic(robot), Float64MultiArray, "shape_rate", robot))
    out.append(TopicSpec(SHAPE_RATE_COMMAND_TOPIC, Float64MultiArray, "shape_rate"))
    out.append(TopicSpec(EPISODE_STATUS_TOPIC, String, "status"))
    out.append(TopicSpec(DIAGNOSTICS_TOPIC, DiagnosticArray, "diagnostics"))
    out.append(TopicSpec(MARKERS_TOPIC, MarkerArray, "markers"))
    out.append(TopicSpec(CONTACTS_TOPIC, String, "contacts"))
    if clock:
        out.append(TopicSpec(CLOCK_TOPIC, Clock, "clock"))
    return out


def qos_yaml(qos: QoSProfile) -> str:
    """``offered_qos_profiles`` channel metadata as rosbag2 (Jazzy) writes it: a YAML list of one profile."""
    def dur(d: Any) -> str:
        ns = int(d.nanoseconds)
        if ns <= 0:  # "default"/infinite: rosbag2 writes the maximum
            return "{sec: 2147483647, nsec: 4294967295}"
        return f"{{sec: {ns // 1_000_000_000}, nsec: {ns % 1_000_000_000}}}"

    lines = [
        f"- history: {qos.history.name.lower()}",
        f"  depth: {qos.depth}",
        f"  reliability: {qos.reliability.name.lower()}",
        f"  durability: {qos.durability.name.lower()}",
        f"  deadline: {dur(qos.deadline)}",
        f"  lifespan: {dur(qos.lifespan)}",
        f"  liveliness: {qos.liveliness.name.lower()}",
        f"  liveliness_lease_duration: {dur(qos.liveliness_lease_duration)}",
        f"  avoid_ros_namespace_conventions: {str(qos.avoid_ros_namespace_conventions).lower()}",
    ]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class RecordedMessage:
    """One message of a recording: topic, schema name (``pkg/msg/Type``), channel metadata, log time [ns],
    publish time [ns] and the CDR bytes."""

    topic: str
    schema: str
    metadata: dict[str, str]
    log_time_ns: int
    publish_time_ns: int
    data: bytes

    @property
    def kind(self) -> str:
        return self.metadata.get("formpursuit_kind", "other")

    @property
    def robot(self) -> str:
        return self.metadata.get("formpursuit_robot", "")

    def decode(self) -> Any:
        """The message object (``rclpy.serialization.deserialize_message`` with the schema's class)."""
        from rclpy.serialization import deserialize_message

        from formpursuit_msgs_py.msgdefs import message_class

        return deserialize_message(self.data, message_class(self.schema))


def iter_recording(path: str | Path, topics: Sequence[str] | None = None) -> Iterator[RecordedMessage]:
    """Messages of an MCAP recording in log-time order (only ``topics`` if given)."""
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages(topics=list(topics) if topics else None,
                                                             log_time_order=True):
            yield RecordedMessage(
                topic=channel.topic,
                schema=schema.name if schema is not None else "",
                metadata=dict(channel.metadata),
                log_time_ns=int(message.log_time),
                publish_time_ns=int(message.publish_time),
                data=bytes(message.data),
            )


def read_run_info(path: str | Path) -> dict[str, Any]:
    """The ``formpursuit_run`` metadata of a recording (values JSON-decoded where possible), or ``{}``."""
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        reader = make_reader(stream)
        for record in reader.iter_metadata():
            if record.name == RUN_METADATA:
                out: dict[str, Any] = {}
                for key, value in record.metadata.items():
                    try:
                        out[key] = json.loads(value)
                    except ValueError:
                        out[key] = value
                return out
    return {}
