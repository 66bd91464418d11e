"""What a node that judges the episode shares (the simulator in simulation, the referee in a real run): the
episode's end parameters, the status it announces, and the recorder's ``ready`` that the start waits for.
The team's health, the other thing a start waits for, is ``kit.health``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from rclpy.node import Node

from formpursuit_nodes.kit.params import ParamSpec

if TYPE_CHECKING:  # names for annotations only
    from formpursuit.sim.referee import Announcement

__all__ = [
    "RecorderGate",
    "episode_param_specs",
    "status_announcer",
]


def episode_param_specs() -> list[ParamSpec]:
    """The episode's end and the recorder gate, shared by the nodes that judge an episode (simulator,
    referee)."""
    return [
        ParamSpec("wait_for_recorder", False, "also wait for the recorder's 'ready' (it hears every robot)"),
        ParamSpec("episode_timeout", 0.0, "episode length [s] (0: world.timeout_s of the config)", 0.0, 1e6),
        ParamSpec("exit_on_end", True, "exit (status 0) shortly after the episode ends"),
        ParamSpec("linger", 1.0, "keep running (and publishing) this long after the end before exiting [s]",
                  0.0, 60.0),
        ParamSpec("result_file", "", "write the outcome as JSON here (empty: do not)"),
    ]


def status_announcer(node: Node, stamp: Callable[[], float], signer: Any = None,
                     sender: str = "") -> Callable[[Announcement], None]:
    """The episode-status publisher of a node that judges episodes (simulator, referee): each
    ``formpursuit.sim.referee.Announcement`` goes out as a status message stamped ``stamp()`` [s];
    signed by ``signer`` (``formpursuit.security.auth.Signer``, schema version 2) when given."""
    from std_msgs.msg import String

    from formpursuit_msgs_py.qos import STATUS_QOS
    from formpursuit_msgs_py.status import EpisodeState, EpisodeStatus, encode_status, encode_status_v2
    from formpursuit_msgs_py.topics import EPISODE_STATUS_TOPIC

    pub = node.create_publisher(String, EPISODE_STATUS_TOPIC, STATUS_QOS)

    def announce(a: Announcement) -> None:
        status = EpisodeStatus(EpisodeState(a.state.value), stamp(), a.episode, a.capturer_id, a.detail)
        pub.publish(encode_status(status) if signer is None else encode_status_v2(status, sender, signer))

    return announce


class RecorderGate:
    """Whether the recorder has said ``ready`` (always true when not ``wanted``): an episode's start waits
    for it, so that a recording holds every robot's whole episode."""

    def __init__(self, node: Node, wanted: bool) -> None:
        from std_msgs.msg import String

        from formpursuit_msgs_py.qos import STATUS_QOS
        from formpursuit_msgs_py.topics import RECORDER_READY_TOPIC

        self._node = node
        self.ready = not wanted
        if wanted:
            node.create_subscription(String, RECORDER_READY_TOPIC, self._on_ready, STATUS_QOS)

    def _on_ready(self, msg: object) -> None:
        if getattr(msg, "data", None) == "ready" and not self.ready:
            self.ready = True
            self._node.get_logger().info("the recorder is ready")
