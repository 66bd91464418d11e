"""The node's clock in seconds: what every stamp and freshness check of the nodes is measured on."""

from __future__ import annotations

from rclpy.node import Node

__all__ = [
    "clock_seconds",
]


def clock_seconds(node: Node) -> float:
    """The node's ROS clock [s] (simulation time when the node uses ``/clock``)."""
    return node.get_clock().now().nanoseconds * 1e-9
