"""Recorder: every topic of a run into one MCAP file that ROS 2 tools and Foxglove open.

Subscribes to the wire contract's topics of a run (``recording.run_topics``: poses, ``cmd_vel``, shape
estimates, shape-rate commands, episode status, ``/clock``, the health reports on ``/diagnostics`` and
the live view on ``/formpursuit/markers``), each with its contract QoS, and every second also to any
other topic of a contract message type that discovery shows.  Subscriptions are raw: the CDR
bytes are written as they arrived (what ``rclpy.serialization.serialize_message`` of the message gives), so
the recorder never deserialises.  Schemas (``ros2msg``) and channels are registered on a topic's first
message; the file is finished (summary, index) on SIGINT/SIGTERM.  Once every robot's pose, command and
shape topic and the episode status have a matched publisher it publishes ``ready`` on
``RECORDER_READY_TOPIC``; the simulator (``wait_for_recorder``, set by ``formpursuit-launch --record``)
starts the episode only then, so a recording holds the whole episode of every robot.

Run: ``python -m formpursuit_nodes.station.recorder_node --ros-args -p output:=run.mcap -p team_size:=6``
(``formpursuit-launch --record run.mcap`` starts it for you).
"""

from __future__ import annotations

import functools
import json
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

from rclpy.node import Node
from std_msgs.msg import String

from formpursuit_msgs_py.msgdefs import message_definition, type_name
from formpursuit_msgs_py.qos import STATUS_QOS
from formpursuit_msgs_py.topics import RECORDER_READY_TOPIC
from formpursuit_nodes.kit.params import ParamSpec, declare_all
from formpursuit_nodes.kit.poses import mocap_bodies, pose_param_specs
from formpursuit_nodes.kit.spin import run_nodes
from formpursuit_nodes.station.recording import KNOWN_TYPES, RUN_METADATA, TopicSpec, qos_yaml, run_topics

PARAMS: list[ParamSpec] = [
    ParamSpec("output", "", "MCAP file to write (required)"),
    ParamSpec("team_size", 6, "number of defenders of the run", 1, 1024),
    ParamSpec("robot_prefix", "d", "defender robot names are <robot_prefix><id>"),
    ParamSpec("attacker_robot", "a", "robot name of the attacker"),
    ParamSpec("stamped_cmd", True, "cmd_vel topics carry TwistStamped (true) or Twist (false)"),
    ParamSpec("record_clock", True, "record /clock if anything publishes it"),
    ParamSpec("discover", True, "also record other topics of the contract's message types"),
    ParamSpec("compression", "zstd", "chunk compression: zstd, lz4 or none"),
    ParamSpec("run_info", "{}", "JSON object stored as the MCAP metadata record 'formpursuit_run'"),
    *pose_param_specs(),
]

_IGNORED_TOPICS = frozenset({"/rosout", "/parameter_events", RECORDER_READY_TOPIC})
READY_KINDS = frozenset({"pose", "cmd", "shape", "status"})
"""Kinds of topic that must have a matched publisher before the recorder says ``ready``."""


class RecorderNode(Node):
    def __init__(self, node_name: str = "recorder") -> None:
        super().__init__(node_name)
        from mcap.writer import CompressionType, Writer

        p = declare_all(self, PARAMS)
        self.p = p
        if not p["output"]:
            raise ValueError("parameter 'output' (the MCAP file) is required")
        self.path = Path(p["output"])
        self.path.parent.mkdir(parents=True, exist_ok=True)
        compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                       "none": CompressionType.NONE}[p["compression"]]
        self._stream: IO[bytes] = open(self.path, "wb")  # closed in close()
        self.writer = Writer(self._stream, compression=compression)
        self.writer.start(profile="ros2", library="formpursuit recorder (mcap python)")
        info = json.loads(p["run_info"] or "{}")
        if not isinstance(info, dict):
            raise ValueError("run_info must be a JSON object")
        self.writer.add_metadata(RUN_METADATA, {str(k): v if isinstance(v, str) else json.dumps(v)
                                                for k, v in info.items()})
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence: Counter[str] = Counter()
        self.counts: Counter[str] = Counter()
        self._specs: dict[str, TopicSpec] = {}
        self._closed = False
        specs = run_topics(p["team_size"], robot_prefix=p["robot_prefix"],
                           attacker_robot=p["attacker_robot"], pose_template=p["pose_topic_template"],
                           bodies=mocap_bodies(p["mocap_bodies"]),
                           command_template=p["command_topic_template"],
                           shape_template=p["shape_topic_template"], stamped_cmd=p["stamped_cmd"],
                           clock=p["record_clock"])
        self._required: dict[str, Any] = {}  # topic -> subscription that must hear a publisher
        for spec in specs:
            sub = self._subscribe(spec)
            if spec.kind in READY_KINDS:
                self._required[spec.topic] = sub
        self.ready_pub = self.create_publisher(String, RECORDER_READY_TOPIC, STATUS_QOS)
        self._ready = False
        self.create_timer(0.1, self._check_ready)
        self._known = {type_name(t): t for t in KNOWN_TYPES}
        if p["discover"]:
            self.create_timer(1.0, self._discover)
        self.get_logger().info(f"recording {len(specs)} topics to {self.path}")

    def _subscribe(self, spec: TopicSpec) -> Any:
        self._specs[spec.topic] = spec
        return self.create_subscription(spec.msg_type, spec.topic, functools.partial(self._on_message, spec),
                                        spec.qos, raw=True)

    def _check_ready(self) -> None:
        """Say ``ready`` once every robot's pose, command and shape topic and the status have a matched
        publisher: from then on nothing of theirs is lost (the simulator waits for this to start)."""
        if self._ready:
            return
        if all(sub.get_publisher_count() > 0 for sub in self._required.values()):
            self._ready = True
            self.ready_pub.publish(String(data="ready"))
            self.get_logger().info(f"every robot's topics are matched ({len(self._required)} topics): ready")

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._specs or topic in _IGNORED_TOPICS:
                continue
            if len(types) != 1 or types[0] not in self._known:
                continue
            self.get_logger().info(f"also recording {topic} ({types[0]})")
            self._subscribe(TopicSpec(topic, self._known[types[0]], "other"))

    def _channel(self, spec: TopicSpec) -> int:
        channel = self._channels.get(spec.topic)
        if channel is not None:
            return channel
        name = type_name(spec.msg_type)
        schema = self._schemas.get(name)
        if schema is None:
            schema = self.writer.register_schema(name=name, encoding="ros2msg",
                                                 data=message_definition(name).encode())
            self._schemas[name] = schema
        metadata = {"offered_qos_profiles": qos_yaml(spec.qos), "formpursuit_kind": spec.kind,
                    "formpursuit_robot": spec.robot}
        channel = self.writer.register_channel(topic=spec.topic, message_encoding="cdr", schema_id=schema,
                                               metadata=metadata)
        self._channels[spec.topic] = channel
        return channel

    def _on_message(self, spec: TopicSpec, data: Any) -> None:
        if self._closed:
            return
        now = time.time_ns()
        channel = self._channel(spec)
        seq = self._sequence[spec.topic]
        self._sequence[spec.topic] += 1
        self.writer.add_message(channel_id=channel, log_time=now, data=bytes(data), publish_time=now,
                                sequence=seq % 2**32)
        self.counts[spec.topic] += 1

    def on_exit(self) -> None:
        self.close()

    def close(self) -> None:
        """Finish the MCAP file (summary and index); idempotent."""
        if self._closed:
            return
        self._closed = True
        self.writer.finish()
        self._stream.close()
        total = sum(self.counts.values())
        self.get_logger().info(f"wrote {total} messages on {len(self.counts)} topics to {self.path}")


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [RecorderNode()], args, flush_s=0.2)  # the flush takes what is queued


if __name__ == "__main__":
    raise SystemExit(main())
