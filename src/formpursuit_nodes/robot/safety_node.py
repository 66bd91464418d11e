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
- SIGINT, SIGTERM, SIGHUP and the end of the launcher (its watchdog pipe) send zero before the node exits;
- collision filter (``collision_filter``, docs/bodies.md "On the robot"): every command the gate forwards
  passes last through ``formpursuit.robot.bodyguard.BodyGuard``, computed from the mocap poses of the robot
  itself and of the bodies in ``avoid`` (``name:radius,...``; read on the same topics as every pose-reading
  node, ``pose_topic_template`` and ``mocap_bodies``), and on its timer the command the base still holds is
  guarded again (``HeldCommand``): when the guard would now send something else, that goes to the base.
  Without an own pose stamped within ``pose_timeout`` of this node's clock the base gets zero.  A zero of
  the gate stays zero.

Run: ``formpursuit-safety --ros-args -p robot:=d0 -p v_max:=0.1 -p omega_max:=1.2``
(``formpursuit-launch`` starts one per robot).
"""

from __future__ import annotations

import functools
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rclpy.node import Node
from std_msgs.msg import String

from formpursuit.robot.bodyguard import DEFAULT_POSE_TIMEOUT_S, BodyGuard, HeldCommand, parse_avoid
from formpursuit.robot.safety import DEFAULT_CMD_TIMEOUT_S, EstopAction, GateOutput, Reason, SafetyGate
from formpursuit.security.auth import Freshness, TrustCounters, Verifier
from formpursuit.world.bodies import UnicycleBarrier
from formpursuit.world.unicycle import UnicycleLimits
from formpursuit_msgs_py.commands import command_stamp, decode_command, encode_command
from formpursuit_msgs_py.decoding import DecodeError, SafeDecoder, ThrottledWarner
from formpursuit_msgs_py.estop import EstopCommand, decode_estop, verify_estop
from formpursuit_msgs_py.poses import PlanarPose, decode_pose
from formpursuit_msgs_py.qos import COMMAND_QOS, ESTOP_QOS, POSE_QOS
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
from formpursuit_nodes.kit.poses import mocap_bodies, mocap_pose_topic, pose_is_fresh, pose_param_specs
from formpursuit_nodes.kit.spin import run_nodes

POSE_PARAMS = ("pose_topic_template", "frame_id", "mocap_bodies")
"""The shared pose parameters the collision filter reads (``command_topic_template`` is the base's here)."""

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
    # the collision filter (formpursuit.robot.bodyguard; docs/bodies.md, "On the robot")
    ParamSpec("collision_filter", False, "pass every command last through the collision filter, from the "
              "mocap poses of this robot and of the bodies in avoid (false: the gate alone)"),
    ParamSpec("radius", 0.0, "this robot's body [m]", 0.0, 10.0),
    ParamSpec("avoid", "", "the bodies to keep clear of, name:radius [m],... (a defender: its teammates, not "
              "the attacker; the attacker: the defenders)"),
    ParamSpec("margin", 0.0, "clearance kept beyond contact [m]", 0.0, 10.0),
    ParamSpec("barrier_rate", 1.0, "how fast a gap may close, relative to its size [1/s]", 1e-3, 1000.0),
    ParamSpec("sense_range", 1.0, "bodies whose centres are within this enter the filter [m]", 1e-3, 1000.0),
    ParamSpec("lead", 0.05, "the filtered point lies this far ahead of the axle [m]", 1e-4, 10.0),
    ParamSpec("pair_share", 0.5, "part of each pair's allowed closing rate this robot takes (0.5: the other "
              "body filters too; 1: it does not, as for the attacker against the defenders)", 0.01, 1.0),
    ParamSpec("arena_half_x", 0.0, "walls at x = +-arena_half_x [m] (0 and arena_half_y 0: no walls)",
              0.0, 1000.0),
    ParamSpec("arena_half_y", 0.0, "walls at y = +-arena_half_y [m]", 0.0, 1000.0),
    ParamSpec("pose_timeout", DEFAULT_POSE_TIMEOUT_S, "without an own mocap pose stamped within this of the "
              "node's clock the base gets zero [s]", 0.01, 10.0),
    *(spec for spec in pose_param_specs() if spec.name in POSE_PARAMS),
]


def body_guard(p: dict[str, Any], limits: UnicycleLimits) -> BodyGuard | None:
    """The collision filter the parameters ``p`` ask for (``None``: off); a clear error for bad ones."""
    if not p["collision_filter"]:
        return None
    hx, hy = p["arena_half_x"], p["arena_half_y"]
    if (hx > 0) != (hy > 0):
        raise ValueError(f"arena_half_x {hx:g} and arena_half_y {hy:g}: both 0 (no walls) or both > 0")
    avoid = parse_avoid(p["avoid"], own=p["robot"])
    rules = UnicycleBarrier(p["barrier_rate"], p["lead"], p["radius"], p["margin"], p["sense_range"], hx, hy)
    return BodyGuard(rules, limits, avoid, pose_timeout=p["pose_timeout"], share=p["pair_share"])


class _AsInfo:
    """A logger whose ``warning`` is ``info``: throttled notes of normal operation (a filtered command)."""

    def __init__(self, log: Any) -> None:
        self._log = log

    def warning(self, message: str, /) -> object:
        return self._log.info(message)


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
        limits = UnicycleLimits(p["v_max"], p["omega_max"])
        self.gate = SafetyGate(limits, cmd_timeout=p["cmd_timeout"], check_stamps=p["check_stamps"],
                               start_hold_until=clock_seconds(self) + p["start_hold"])
        self.guard = body_guard(p, limits)
        self.held = None if self.guard is None else HeldCommand(self.guard)
        self.guarded: Counter[str] = Counter()
        """Commands the collision filter changed on their way to the base, by why (``filtered``, ``no_pose``,
        ``no_safe_command``), and own poses ignored for their stamp (``stale_pose``)."""
        self.log = self.get_logger()
        self.warn = ThrottledWarner(self.log, 2.0)
        self.note = ThrottledWarner(_AsInfo(self.log), 5.0)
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
        if self.guard is not None:
            self._subscribe_poses(self.guard)
        self.create_timer(1.0 / p["rate_hz"], self._on_timer)
        self.log.info(f"safety layer of {self.robot}: {self.team_topic} -> {self.base_topic}, limits "
                      f"{p['v_max']:g} m/s {p['omega_max']:g} rad/s, zero after {p['cmd_timeout']:g} s "
                      f"without a fresh command, e-stop on {', '.join(self.estop_topics)}")
        if self.guard is not None:
            r = self.guard.rules
            walls = f"walls at +-{r.half_x:g} x +-{r.half_y:g} m" if r.half_x > 0 else "no walls"
            avoid = ", ".join(f"{k} ({v:g} m)" for k, v in self.guard.avoid.items()) or "no bodies"
            self.log.info(f"collision filter: radius {r.radius:g} m, margin {r.margin:g} m, keeps clear of "
                          f"{avoid}, {walls}; poses on {self._pose_topics[0]} ...")

    def _subscribe_poses(self, guard: BodyGuard) -> None:
        p = self.p
        frame = p["frame_id"] or None
        self._pose_dec: SafeDecoder[PoseStamped, PlanarPose] = SafeDecoder(
            lambda m: decode_pose(m, expected_frame_id=frame), self.log, what="mocap pose")
        bodies = mocap_bodies(p["mocap_bodies"])
        self._pose_topics = [mocap_pose_topic(name, p["pose_topic_template"], bodies)
                             for name in (self.robot, *guard.avoid)]
        self.create_subscription(PoseStamped, self._pose_topics[0], self._on_own_pose, POSE_QOS)
        for name, topic in zip(guard.avoid, self._pose_topics[1:], strict=True):
            self.create_subscription(PoseStamped, topic, functools.partial(self._on_other_pose, name),
                                     POSE_QOS)

    def _on_own_pose(self, msg: PoseStamped) -> None:
        pose = self._pose_dec(msg)
        if pose is None or self.guard is None:
            return
        if not pose_is_fresh(pose, self.now(), self.p["pose_timeout"]):  # its age is its stamp's (clocks)
            self.guarded["stale_pose"] += 1
            self.warn.warn("stale_pose", f"own mocap pose stamped {self.now() - pose.stamp:+.3f} s from this "
                           "node's clock: ignored")
            return
        self.guard.own_pose(pose.stamp, pose.x, pose.y, pose.yaw)

    def _on_other_pose(self, name: str, msg: PoseStamped) -> None:
        pose = self._pose_dec(msg)
        if pose is not None and self.guard is not None:
            self.guard.other_pose(name, pose.x, pose.y, pose.yaw)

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

    def _publish(self, v: float, omega: float) -> None:
        self.pub.publish(encode_command(v, omega, stamped=self.stamped, stamp=self.now()))
        self.sent += 1

    def _guarded(self, v: float, omega: float, why: str) -> None:
        """Send the collision filter's version of a command; count and note why it changed it."""
        self._publish(v, omega)
        if not why:
            return
        self.guarded[why] += 1
        if why == "filtered":
            self.note.warn(why, f"collision filter: command changed to {v:.3f} m/s {omega:.3f} rad/s "
                           f"({self.guarded[why]} so far)")
        elif why == "no_pose":
            self.warn.warn(why, f"no own mocap pose within {self.p['pose_timeout']:g} s: zero to the base")
        elif why == "unseen_body":
            self.warn.warn(why, "a body to avoid has no mocap pose yet: zero to the base")
        else:
            self.warn.warn(why, f"collision filter: no safe command ({why}): zero to the base")

    def _send(self, out: GateOutput | None) -> None:
        if out is None:
            return
        if self.held is None:
            self._publish(out.v, out.omega)
        else:  # last: the collision filter (a zero of the gate stays zero)
            g = self.held.command(self.now(), out.v, out.omega)
            self._guarded(g.v, g.omega, g.why)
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
        now = self.now()
        out = self.gate.tick(now)
        if out is not None or self.held is None:
            self._send(out)
            return
        again = self.held.recheck(now)  # a fresh command drives the base: is it still safe as it holds it?
        if again is not None:
            self._guarded(again.v, again.omega, again.why)

    def on_stop(self, reason: str) -> None:
        self.log.info(f"stopping ({reason}): zero to the base")
        self._send(self.gate.shutdown())

    def on_exit(self) -> None:
        counts = {r.value: n for r, n in sorted(self.gate.counts.items())}
        guarded = f"; collision filter {dict(sorted(self.guarded.items()))}" if self.guard is not None else ""
        self.log.info(f"{self.sent} commands to the base; {counts}{guarded}")


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [SafetyNode()], args)


if __name__ == "__main__":
    raise SystemExit(main())
