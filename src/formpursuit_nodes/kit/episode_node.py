"""A node that follows the episode: its parameter table, its ROS clock and the episode status.

``EpisodeNode`` declares its parameter table (``self.p``), reads its clock (:meth:`EpisodeNode.now`) and
listens to the episode status, so that ``started`` turns true when the episode runs (at once if
``wait_for_start`` is false) and ``finished`` when it has an outcome; signed statuses are checked against
the key ring of ``keys_dir``.  The shape commander is one; every robot node is one through
``formpursuit_nodes.robot.robot_node.RobotNode``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from rclpy.node import Node
from std_msgs.msg import String

from formpursuit.security.auth import Drop, Freshness, TrustCounters, Verifier
from formpursuit.security.keys import KeyRing
from formpursuit_msgs_py.decoding import SafeDecoder, ThrottledWarner
from formpursuit_msgs_py.qos import STATUS_QOS
from formpursuit_msgs_py.status import EpisodeState, EpisodeStatus, decode_status_any
from formpursuit_msgs_py.topics import EPISODE_STATUS_TOPIC
from formpursuit_nodes.kit.auth import load_auth
from formpursuit_nodes.kit.clock import clock_seconds
from formpursuit_nodes.kit.params import ParamSpec, declare_all

__all__ = [
    "EpisodeNode",
]


class EpisodeNode(Node):
    """A node with a parameter table (``self.p``), a clock and the episode's status (``started``,
    ``finished``); the table must hold ``wait_for_start``.

    ``node_kw`` goes to ``rclpy.node.Node`` (``namespace``, ``cli_args`` of a node hosted with others in
    one process).  Subclasses may override :meth:`on_episode_start` and :meth:`on_episode_end`, called
    once each when the state changes.
    """

    end_note = ""
    """Appended to the log line of the episode's end (what the node does then)."""

    def __init__(self, node_name: str, params: Sequence[ParamSpec], **node_kw: Any) -> None:
        super().__init__(node_name, **node_kw)
        self.p: dict[str, Any] = declare_all(self, params)
        self.started = not self.p["wait_for_start"]
        self.finished = False
        self.trust = TrustCounters()
        """What this node dropped (by reason) and accepted, and the clock offset per sender (read-only)."""
        self.keyring: KeyRing | None = load_auth(self, self.p)
        names = str(self.p.get("status_senders", "sim,ref")).split(",")
        senders = frozenset(s.strip() for s in names if s.strip())
        self._status_verifier = Verifier(
            self.keyring, Freshness(self.p.get("status_max_age", 60.0), self.p.get("future_tolerance", 0.2)),
            self.trust, allowed=senders if self.keyring is not None else None)
        self._dec_status = SafeDecoder(decode_status_any, self.get_logger(), what="episode status",
                                       counters=self.trust)
        self._status_warn = ThrottledWarner(self.get_logger(), 5.0)
        self.create_subscription(String, EPISODE_STATUS_TOPIC, self._guarded(self._on_status), STATUS_QOS)

    def now(self) -> float:
        """This node's ROS clock [s]."""
        return clock_seconds(self)

    def _guarded(self, callback: Callable[[Any], None]) -> Callable[[Any], None]:
        """``callback`` for a subscription: an exception it raises is logged (throttled) and counted as
        ``error``, and the node keeps running."""
        warner = ThrottledWarner(self.get_logger(), 5.0)
        name = getattr(getattr(callback, "func", callback), "__name__", "callback")  # a partial's function

        def run(msg: Any) -> None:
            try:
                callback(msg)
            except Exception as exc:  # no input may end the node
                self.trust.drop(Drop.ERROR)
                warner.warn(type(exc).__name__, f"{name} failed on a message: {exc!r}")

        return run

    def _on_status(self, msg: String) -> None:
        signed = self._dec_status(msg)
        if signed is None:
            return
        why = signed.verify(self._status_verifier, self.now())
        if why is not None:
            who = signed.sender or "?"
            self._status_warn.warn(why.value, f"dropped episode status from {who}: {why.value}")
            return
        status = signed.status
        if status.state is EpisodeState.RUNNING and not self.started:
            self.get_logger().info("episode running")
            self.started = True
            self.on_episode_start()
        if status.finished and not self.finished:
            self.get_logger().info(f"episode ended: {status.state.value}{self.end_note}")
            self.finished = True
            self.on_episode_end(status)

    def on_episode_start(self) -> None:
        """The status said ``running`` for the first time (not called when ``wait_for_start`` is false)."""

    def on_episode_end(self, status: EpisodeStatus) -> None:
        """The status reported the episode's outcome for the first time."""
