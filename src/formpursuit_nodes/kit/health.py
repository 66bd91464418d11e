"""The team's health as the node that starts an episode hears it (``/diagnostics``).

A robot's own report is published by ``formpursuit_nodes.robot.robot_node.RobotNode``; this is the
listening side, used by the simulator and the referee to hold the start until the team is healthy.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from rclpy.node import Node

__all__ = [
    "HealthGate",
]


class HealthGate:
    """The team's health reports on ``/diagnostics`` (``formpursuit.monitor.health.TeamHealth``), for a
    node that starts the episode (simulator, referee): :meth:`problems` says what holds the start (empty:
    nothing; always empty when not ``wanted``).  Receive times are this process's monotonic clock."""

    def __init__(self, node: Node, wanted: bool, defenders: Sequence[str], others: Sequence[str] = (),
                 max_report_age: float = 3.0) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from formpursuit.monitor.health import TeamHealth
        from formpursuit_msgs_py.decoding import SafeDecoder
        from formpursuit_msgs_py.diagnostics import decode_health
        from formpursuit_msgs_py.qos import DIAGNOSTICS_QOS
        from formpursuit_msgs_py.topics import DIAGNOSTICS_TOPIC

        self.wanted = wanted
        self.team = TeamHealth(list(defenders), list(others), max_report_age)
        self._dec = SafeDecoder(decode_health, node.get_logger(), what="diagnostics")
        if wanted:
            node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics,
                                     DIAGNOSTICS_QOS)

    def _on_diagnostics(self, msg: object) -> None:
        reports = self._dec(msg)
        now = time.monotonic()
        for report in reports or ():
            self.team.receive(report, now)

    def problems(self) -> list[str]:
        return self.team.problems(time.monotonic()) if self.wanted else []

    def warnings(self) -> list[str]:
        return self.team.warnings(time.monotonic()) if self.wanted else []
