"""One QoS profile per stream of the wire contract; publishers and subscribers use the same constant.

Compatibility reminders (DDS request/offer rules): a best-effort subscriber accepts a reliable publisher,
but a reliable subscriber rejects a best-effort publisher, and a transient-local subscriber rejects a
volatile publisher. Using one constant on both sides makes every pair compatible by construction.

- ``POSE_QOS``: sensor-data QoS (best effort, volatile, keep last 5), field for field what the vrpn_mocap
  driver offers with its default ``sensor_data_qos: true`` (``rclcpp::SensorDataQoS``). A lost pose is
  replaced by the next one within one mocap frame; retransmitting it would only add latency.
- ``COMMAND_QOS``: reliable, volatile, keep last 10, the profile of the usual ``create_publisher(..., 10)``
  that TurtleBot3 bases and teleop tools use. Reliable matters for the final zero command on shutdown.
- ``SHAPE_ESTIMATE_QOS``: best effort, volatile, keep last 5. Each 15 Hz broadcast supersedes the previous
  one and the receiver only uses the newest, so a lost sample costs one period (67 ms) while reliable delivery
  would stall a reader behind retransmissions. Same settings as the sensor-data profile, so generic
  sensor-data tools read these topics too.
- ``SHAPE_RATE_COMMAND_QOS``: reliable, volatile, keep last 10: an operator's command must not be dropped.
- ``STATUS_QOS``: reliable, transient local, keep last 1: a node or checker that starts after the episode has
  ended still receives the final outcome. Subscribers must use this constant too (a volatile subscriber
  receives no history).
- ``ESTOP_QOS``: reliable, transient local, keep last 1: a safety node that starts (or restarts) while the
  sender of a stop is still up receives it; the latest message of each sender is what counts.
- ``DIAGNOSTICS_QOS``: reliable, volatile, keep last 10, what ``diagnostic_updater`` publishes with, so
  ``diagnostic_aggregator`` and monitors accept both.
- ``MARKERS_QOS``: reliable, volatile, keep last 5 (RViz's and Foxglove's MarkerArray subscribers are
  reliable by default); each array replaces the previous one.
- ``CONTACTS_QOS``: reliable, volatile, keep last 50: every contact report counts (the summary's figures
  are their sum), and several can come out of one physics step.
- ``BATTERY_QOS``: best effort, keep last 5 for the subscriber: it accepts ``turtlebot3_node``'s
  publisher whatever its reliability.
- ``CLOCK_QOS``: reliable publisher, keep last 1. rclpy's own ``/clock`` subscription (its time source) is
  best effort keep last 1, which accepts it.
"""

from __future__ import annotations

from typing import Final

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = [
    "BATTERY_QOS",
    "CLOCK_QOS",
    "COMMAND_QOS",
    "CONTACTS_QOS",
    "DIAGNOSTICS_QOS",
    "ESTOP_QOS",
    "MARKERS_QOS",
    "POSE_QOS",
    "SHAPE_ESTIMATE_QOS",
    "SHAPE_RATE_COMMAND_QOS",
    "STATUS_QOS",
]

POSE_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=5,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
"""Mocap poses: best effort, volatile, keep last 5 (ROS 2 sensor-data profile)."""

COMMAND_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Base commands ``cmd_vel``: reliable, volatile, keep last 10."""

SHAPE_ESTIMATE_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=5,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
"""Shape estimates between defenders: best effort, volatile, keep last 5."""

SHAPE_RATE_COMMAND_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Shape-rate commands of the shape commander: reliable, volatile, keep last 10."""

STATUS_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Episode status: reliable, transient local, keep last 1 (late joiners get the latest status)."""

CLOCK_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Simulation clock publisher: reliable, volatile, keep last 1."""

ESTOP_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
"""Emergency stop: reliable, transient local, keep last 1 (late joiners get each sender's latest)."""

DIAGNOSTICS_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Health reports on ``/diagnostics``: reliable, volatile, keep last 10."""

MARKERS_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=5,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""Live-view markers: reliable, volatile, keep last 5."""

CONTACTS_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=50,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
"""The simulator's contact reports: reliable, volatile, keep last 50."""

BATTERY_QOS: Final = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=5,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
"""Subscriber of the base's ``battery_state``: best effort accepts any publisher."""
