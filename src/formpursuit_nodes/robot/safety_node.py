"""One robot's safety layer: the team's command in, the base's ``cmd_vel`` out, only while it is safe.

Runs on the robot's own computer, between whatever commands the robot (its defender or attacker node,
publishing on ``/<robot>/cmd_vel_team``) and the base (listening on ``/<robot>/cmd_vel``).  What it decides
is ``formpursuit.robot.safety.SafetyGate``; this node only converts messages:

- a team command is forwarded at once if fresh (arrived now; a ``TwistStamped`` also stamped within
  ``cmd_timeout`` of this node's clock unless ``check_stamps`` is false), clamped to ``v_max`` and
  ``omega_max``; a non-finite one becomes zero;
- at ``rate_hz`` it publishes zero whenever no fresh command came for ``cmd_timeout`` (0.5 s) or a stop
  holds, so a defender killed with SIGKILL leaves its base at zero within ``cmd_timeout`` plus one period;
- e-stop: a ``stop`` on ``/estop`` (every robot) or ``/<robot>/estop`` (this one) gives zero at once and
  latches until a ``release`` on the same topic (``formpursuit-estop``; transient-local QoS, so a node that
  starts while the sender is up sees its last message); a message on either topic that does not decode
  is taken as a stop from that topic;
- for ``start_hold`` (1.5 s) after it starts it forwards nothing: a stop held by a running
  ``formpursuit-estop --hold`` reaches a (re)started node once discovery matched them, and its first
  command must not come before;
- SIGINT, SIGTERM, SIGHUP and the end of the launcher (its watchdog pipe) send zero before the node exits.

Run: ``formpursuit-safety --ros-args -p robot:=d0 -p v_max:=0.1 -p omega_max:=1.2``
(``formpursuit-launch`` starts one per robot).
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from typing import Any

from geometry_msgs.msg import Twist, TwistStamped
from rclpy.node import Node
from std_msgs.msg import String

from formpursuit.robot.safety import DEFAULT_CMD_TIMEOUT_S, EstopAction, GateOutput, Reason, SafetyGate
from formpursuit.security.auth import Freshness, TrustCounters, Verifier
from formpursuit.world.unicycle import UnicycleLimits
from formpursuit_msgs_py.commands import command_stamp, decode_command, encode_command
from formpursuit_msgs_py.decoding import DecodeError, ThrottledWarner
from formpursuit_msgs_py.estop import EstopCommand, decode_estop, verify_estop
from formpursuit_msgs_py.qos import COMMAND_QOS, ESTOP_QOS
from formpursuit_msgs_py.topics import (
    DEFAULT_COMMAND_TOPIC_TEMPLATE,
    DEFAULT_ESTOP_TOPIC_TEMPLATE,
    DEFAULT_TEAM_COMMAND_TOPIC_TEMPLATE,
    command_topic,
    estop_topic,
)
from formpursuit_nodes.kit.auth import load_auth
from formpursuit_nodes.kit.clock import clock_seconds
from formpursuit_nodes.kit.params import ParamSpec, declare_all
from formpursuit_nodes.kit.spin import run_nodes

PARAMS: list[ParamSpec] = [
    ParamSpec("robot", "d0", "the robot this layer guards (single ROS name token)"),
    ParamSpec("v_max", 0.1, "forward speed limit [m/s]: commands are clamped to it", 0.0, 10.0),
    ParamSpec("omega_max", 1.2, "turn-rate limit [rad/s]: commands are clamped to it", 0.0, 20.0),
    ParamSpec("cmd_timeout", DEFAULT_CMD_TIMEOUT_S, "a command drives the base for at most this long [s]",
              0.01, 10.0),
    ParamSpec("rate_hz", 20.0, "rate of the zero commands while no fresh command comes [Hz]", 1.0, 1000.0),
    ParamSpec("check_stamps", True, "refuse TwistStamped commands stamped more than cmd_timeout from this "
              "node's clock (false: arrival time only)"),
    ParamSpec("stamped_cmd", True, "both topics carry TwistStamped (true, TurtleBot3 on Jazzy) or Twist"),
    ParamSpec("team_topic_template", DEFAULT_TEAM_COMMAND_TOPIC_TEMPLATE, "where the team's command comes"),
    ParamSpec("command_topic_template", DEFAULT_COMMAND_TOPIC_TEMPLATE, "the base's cmd_vel"),
    ParamSpec("estop_topic_template", DEFAULT_ESTOP_TOPIC_TEMPLATE, "this robot's e-stop topic"),
    ParamSpec("team_estop", True, "also obey the team-wide /estop"),
    ParamSpec("keys_dir", "", "the team's key directory (formpursuit keys init): a release must then be "
              "signed by an allowed principal; a stop is obeyed signed or not"),
    ParamSpec("estop_senders", "operator,ref,sim", "principals whose signed release is obeyed (comma list)"),
    ParamSpec("estop_max_age", 10.0, "a signed release stamped longer ago than this (sender's wall clock "
              "against this computer's) is ignored [s]", 0.1, 3600.0),
    ParamSpec("start_hold", 1.5, "forward nothing for this long after start, so that a stop still held by "
              "its sender (transient local) arrives first [s]", 0.0, 60.0),
]


class SafetyNode(Node):
    def __init__(self, node_name: str = "safety", **node_kw: Any) -> None:
        super().__init__(node_name, **node_kw)
        p = declare_all(self, PARAMS)
        self.p = p
        self.trust = TrustCounters()
        """Refused releases by reason."""
        ring = load_auth(self, p)
        senders = frozenset(x.strip() for x in str(p["estop_senders"]).split(",") if x.strip())
        self._estop_verifier = None if ring is None else Verifier(
            ring, Freshness(p["estop_max_age"], 0.2), self.trust, allowed=senders)
        self.robot: str = p["robot"]
        self.gate = SafetyGate(UnicycleLimits(p["v_max"], p["omega_max"]), cmd_timeout=p["cmd_timeout"],
                               check_stamps=p["check_stamps"],
                               start_hold_until=clock_seconds(self) + p["start_hold"])
        self.log = self.get_logger()
        self.warn = ThrottledWarner(self.log, 2.0)
        self.stamped: bool = p["stamped_cmd"]
        cmd_type = TwistStamped if self.stamped else Twist
        self.team_topic = command_topic(self.robot, p["team_topic_template"])
        self.base_topic = command_topic(self.robot, p["command_topic_template"])
        if self.team_topic == self.base_topic:
            raise ValueError(f"team_topic_template and command_topic_template both give {self.base_topic}")
        self.pub = self.create_publisher(cmd_type, self.base_topic, COMMAND_QOS)
        self.create_subscription(cmd_type, self.team_topic, self._on_command, COMMAND_QOS)
        self.estop_topics = [estop_topic(self.robot, p["estop_topic_template"])]
        if p["team_estop"]:
            self.estop_topics.insert(0, estop_topic())
        for topic in self.estop_topics:
            self.create_subscription(String, topic, functools.partial(self._on_estop, topic), ESTOP_QOS)
        self.sent = 0
        self._was_zero: bool | None = None
        self.create_timer(1.0 / p["rate_hz"], self._on_timer)
        self.log.info(f"safety layer of {self.robot}: {self.team_topic} -> {self.base_topic}, limits "
                      f"{p['v_max']:g} m/s {p['omega_max']:g} rad/s, zero after {p['cmd_timeout']:g} s "
                      f"without a fresh command, e-stop on {', '.join(self.estop_topics)}")

    def now(self) -> float:
        return clock_seconds(self)

    def _release_refused(self, topic: str, est: EstopCommand) -> bool:
        """With keys: whether a release must be ignored (unsigned, forged, replayed, stale, not allowed)."""
        if self._estop_verifier is None:
            return False
        why = verify_estop(est, self._estop_verifier, time.time())  # the tool stamps with its wall clock
        if why is None:
            return False
        self.log.error(f"release on {topic} from {est.principal or est.sender!r} ignored ({why.value}): the "
                       "stop holds")
        return True

    def _send(self, out: GateOutput | None) -> None:
        if out is None:
            return
        self.pub.publish(encode_command(out.v, out.omega, stamped=self.stamped, stamp=self.now()))
        self.sent += 1
        if out.reason in (Reason.NO_FRESH_COMMAND, Reason.STALE_STAMP) and self._was_zero is False:
            self.log.warning(f"no fresh command for {self.p['cmd_timeout']:g} s ({out.reason.value}): "
                             "zero to the base")
        if out.reason is Reason.NON_FINITE:
            self.warn.warn("non_finite", "non-finite command: zero to the base")
        self._was_zero = out.is_zero

    def _on_command(self, msg: TwistStamped | Twist) -> None:
        now = self.now()
        try:
            cmd = decode_command(msg)
        except DecodeError:  # NaN or inf: the gate turns it into zero
            self._send(self.gate.command(now, float("nan"), 0.0))
            return
        self._send(self.gate.command(now, cmd.v, cmd.omega, command_stamp(msg)))

    def _on_estop(self, topic: str, msg: String) -> None:
        now = self.now()
        try:
            est = decode_estop(msg)
        except DecodeError as exc:
            self.log.error(f"undecodable message on {topic} ({exc}): taken as a stop")
            self._send(self.gate.estop(now, topic, EstopAction.STOP, f"malformed message: {exc}"))
            return
        if topic != estop_topic() and est.robot != self.robot:
            self.log.error(f"{topic}: an e-stop addressed to {est.robot!r}: taken as a stop")
            self._send(self.gate.estop(now, topic, EstopAction.STOP, "misaddressed message"))
            return
        if est.action is EstopAction.RELEASE and self._release_refused(topic, est):
            return
        was = self.gate.stopped
        self._send(self.gate.estop(now, topic, est.action, f"{est.sender} #{est.seq}", est.stamp))
        if est.action is EstopAction.STOP:
            self.log.warning(f"E-STOP from {topic} ({est.sender} #{est.seq}): holding zero until released")
        elif was and self.gate.stopped:
            self.log.warning(f"released on {topic}; still held by {', '.join(sorted(self.gate.holds))}")
        elif was:
            self.log.warning(f"released on {topic}: fresh commands drive the base again")

    def _on_timer(self) -> None:
        self._send(self.gate.tick(self.now()))

    def on_stop(self, reason: str) -> None:
        self.log.info(f"stopping ({reason}): zero to the base")
        self._send(self.gate.shutdown())

    def on_exit(self) -> None:
        counts = {r.value: n for r, n in sorted(self.gate.counts.items())}
        self.log.info(f"{self.sent} commands to the base; {counts}")


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [SafetyNode()], args)


if __name__ == "__main__":
    raise SystemExit(main())
