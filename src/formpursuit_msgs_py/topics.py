"""Topic names of the formpursuit wire contract.

Every name is absolute (starts with ``/``) so that a node's namespace never changes what it talks to.
Per-robot names come from templates with one ``{robot}`` field; the templates are node parameters, these are
their defaults. Robot names must be single ROS name tokens (letters, digits, underscores; not starting with a
digit), because the vrpn_mocap driver uses the tracked object's name as a node name, and a token that
contains ``/`` would silently move a topic into another namespace.

| stream | default name | message type | QoS (see ``qos.py``) |
| --- | --- | --- | --- |
| mocap pose | ``/vrpn_mocap/{robot}/pose`` | ``geometry_msgs/PoseStamped`` | ``POSE_QOS`` |
| base command | ``/{robot}/cmd_vel`` | ``geometry_msgs/TwistStamped`` (or ``Twist``) | ``COMMAND_QOS`` |
| team command | ``/{robot}/cmd_vel_team`` | as the base command | ``COMMAND_QOS`` |
| e-stop (team) | ``/estop`` | ``std_msgs/String`` (JSON) | ``ESTOP_QOS`` |
| e-stop (robot) | ``/{robot}/estop`` | ``std_msgs/String`` (JSON) | ``ESTOP_QOS`` |
| shape estimate | ``/{robot}/shape_estimate`` | ``std_msgs/Float64MultiArray`` | ``SHAPE_ESTIMATE_QOS`` |
| shape-rate command | ``/formpursuit/shape_rate_cmd`` | ``Float64MultiArray`` | ``SHAPE_RATE_COMMAND_QOS`` |
| episode status | ``/formpursuit/episode_status`` | ``std_msgs/String`` (JSON) | ``STATUS_QOS`` |
| simulation clock | ``/clock`` | ``rosgraph_msgs/Clock`` | ``CLOCK_QOS`` |
| health | ``/diagnostics`` | ``diagnostic_msgs/DiagnosticArray`` | ``DIAGNOSTICS_QOS`` |
| live view | ``/formpursuit/markers`` | ``visualization_msgs/MarkerArray`` | ``MARKERS_QOS`` |
| contacts | ``/formpursuit/contacts`` | ``std_msgs/String`` (JSON) | ``CONTACTS_QOS`` |
| base battery | ``/{robot}/battery_state`` | ``sensor_msgs/BatteryState`` | ``BATTERY_QOS`` |
"""

from __future__ import annotations

import re
from typing import Final

from rclpy.exceptions import NameValidationException
from rclpy.validate_full_topic_name import validate_full_topic_name

__all__ = [
    "CLOCK_TOPIC",
    "CONTACTS_TOPIC",
    "DEFAULT_BATTERY_TOPIC_TEMPLATE",
    "DEFAULT_COMMAND_TOPIC_TEMPLATE",
    "DEFAULT_POSE_TOPIC_TEMPLATE",
    "DEFAULT_SHAPE_ESTIMATE_TOPIC_TEMPLATE",
    "DEFAULT_SHAPE_RATE_COMMAND_TOPIC_TEMPLATE",
    "DEFAULT_TEAM_COMMAND_TOPIC_TEMPLATE",
    "DIAGNOSTICS_TOPIC",
    "EPISODE_STATUS_TOPIC",
    "ESTOP_TOPIC",
    "MARKERS_TOPIC",
    "RECORDER_READY_TOPIC",
    "SHAPE_RATE_COMMAND_TOPIC",
    "battery_topic",
    "command_topic",
    "estop_topic",
    "pose_topic",
    "shape_estimate_topic",
    "shape_rate_command_topic",
    "validate_robot_name",
]

DEFAULT_POSE_TOPIC_TEMPLATE: Final = "/vrpn_mocap/{robot}/pose"
"""Mocap pose of one rigid body, as the vrpn_mocap driver names it (``/vrpn_mocap/<tracker>/pose``)."""

DEFAULT_COMMAND_TOPIC_TEMPLATE: Final = "/{robot}/cmd_vel"
"""Unicycle command of one base (TurtleBot3 convention, under the robot's namespace)."""

DEFAULT_TEAM_COMMAND_TOPIC_TEMPLATE: Final = "/{robot}/cmd_vel_team"
"""The team's command to one robot when a safety layer (``formpursuit_nodes.robot.safety_node``) stands
between the team and the base: the robot's node publishes here, the safety node forwards fresh commands to
``cmd_vel``."""

ESTOP_TOPIC: Final = "/estop"
"""Team-wide emergency stop (``estop.encode_estop``); ``/{robot}/estop`` addresses one robot."""

DEFAULT_ESTOP_TOPIC_TEMPLATE: Final = "/{robot}/estop"
"""One robot's emergency stop."""

DEFAULT_SHAPE_ESTIMATE_TOPIC_TEMPLATE: Final = "/{robot}/shape_estimate"
"""One defender's broadcast of its own shape estimate ``theta_i`` (see ``shapes.encode_shape_estimate``)."""

DEFAULT_SHAPE_RATE_COMMAND_TOPIC_TEMPLATE: Final = "/{robot}/shape_rate_cmd"
"""Shape-rate command addressed to one defender (see ``shape_rate_command_topic``)."""

SHAPE_RATE_COMMAND_TOPIC: Final = "/formpursuit/shape_rate_cmd"
"""Shape-rate command of the shape commander, addressed to the whole team."""

EPISODE_STATUS_TOPIC: Final = "/formpursuit/episode_status"
"""Episode status (running / captured / breached / timeout / aborted) as JSON in ``std_msgs/String``."""

RECORDER_READY_TOPIC: Final = "/formpursuit/recorder_ready"
"""The recorder's ``std_msgs/String`` ``"ready"`` (with ``STATUS_QOS``) once it hears every robot's
topics: the simulator (or referee) waits for it before the start, so that a recording misses nothing."""

CLOCK_TOPIC: Final = "/clock"
"""Simulation time published by the simulator node; nodes follow it when ``use_sim_time`` is true."""

DIAGNOSTICS_TOPIC: Final = "/diagnostics"
"""Every robot node's health (``diagnostic_msgs/DiagnosticArray``, one status per robot, ~1 Hz), the topic
``diagnostic_aggregator``, ``rqt_robot_monitor`` and Foxglove's diagnostics panels read."""

MARKERS_TOPIC: Final = "/formpursuit/markers"
"""The live view (``visualization_msgs/MarkerArray`` in the mocap frame): each defender's arc and slot,
the protected disk, capture and communication radii (``formpursuit_nodes.station.view_node``)."""

CONTACTS_TOPIC: Final = "/formpursuit/contacts"
"""The simulator's contact reports (``contacts.encode_contact``): a body stopped against another body or a
wall, when the contact begins and when it ends."""

DEFAULT_BATTERY_TOPIC_TEMPLATE: Final = "/{robot}/battery_state"
"""The base's ``sensor_msgs/BatteryState`` (``turtlebot3_node`` publishes ``battery_state`` in its
namespace)."""

_ROBOT_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def validate_robot_name(robot: str) -> str:
    """Return ``robot`` unchanged if it is one ROS name token, else raise ``ValueError``.

    Allowed: ASCII letters, digits and underscores, not starting with a digit, no ``__`` (ROS reserves it)
    and no trailing underscore.
    """
    if not isinstance(robot, str) or _ROBOT_TOKEN.fullmatch(robot) is None:
        raise ValueError(f"robot name {robot!r} is not a ROS name token ([A-Za-z_][A-Za-z0-9_]*)")
    if "__" in robot or robot.endswith("_"):
        raise ValueError(f"robot name {robot!r} must not contain '__' or end with '_'")
    return robot


def _full_topic(template: str, robot: str | None) -> str:
    if robot is None:
        name = template
    else:
        if "{robot}" not in template:
            raise ValueError(f"topic template {template!r} has no '{{robot}}' field")
        name = template.format(robot=validate_robot_name(robot))
    if not name.startswith("/"):
        raise ValueError(f"topic {name!r} must be absolute (start with '/')")
    try:
        validate_full_topic_name(name)
    except NameValidationException as exc:
        raise ValueError(str(exc)) from exc
    return name


def pose_topic(robot: str, template: str = DEFAULT_POSE_TOPIC_TEMPLATE) -> str:
    """Mocap pose topic of ``robot`` (``geometry_msgs/PoseStamped``; world frame)."""
    return _full_topic(template, robot)


def command_topic(robot: str, template: str = DEFAULT_COMMAND_TOPIC_TEMPLATE) -> str:
    """Velocity command topic of ``robot`` (``TwistStamped`` or ``Twist``; body frame)."""
    return _full_topic(template, robot)


def shape_estimate_topic(robot: str, template: str = DEFAULT_SHAPE_ESTIMATE_TOPIC_TEMPLATE) -> str:
    """Shape estimate topic on which ``robot`` publishes its own ``theta_i`` (``Float64MultiArray``)."""
    return _full_topic(template, robot)


def battery_topic(robot: str, template: str = DEFAULT_BATTERY_TOPIC_TEMPLATE) -> str:
    """Battery topic of ``robot``'s base (``sensor_msgs/BatteryState``)."""
    return _full_topic(template, robot)


def shape_rate_command_topic(
    robot: str | None = None, template: str = DEFAULT_SHAPE_RATE_COMMAND_TOPIC_TEMPLATE
) -> str:
    """Shape-rate command topic: the team-wide one if ``robot`` is None, else the one for ``robot``."""
    if robot is None:
        return _full_topic(SHAPE_RATE_COMMAND_TOPIC, None)
    return _full_topic(template, robot)


def estop_topic(robot: str | None = None, template: str = DEFAULT_ESTOP_TOPIC_TEMPLATE) -> str:
    """Emergency-stop topic: the team-wide one if ``robot`` is None, else the one of ``robot``."""
    if robot is None:
        return _full_topic(ESTOP_TOPIC, None)
    return _full_topic(template, robot)
