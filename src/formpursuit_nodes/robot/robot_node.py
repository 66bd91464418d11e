"""The life cycle every robot's node shares, written once: the tick, fresh poses, health, commands.

``RobotNode`` is a ``kit.episode_node.EpisodeNode`` (parameter table, clock, episode status) with what
every robot's node (defender, attacker) does around its own algorithm:

- a tick at ``rate_hz``, run by ``formpursuit.robot.agent.TickScheduler`` as soon as a pose makes it due
  (``tick_on_pose``) or by the fallback timer when the poses stop; subclasses write ``_on_tick``;
- poses decoded in the expected mocap frame, and trusted only while fresh (:func:`pose_is_fresh`);
- ``cmd_vel`` as ``TwistStamped`` or ``Twist`` (``stamped_cmd``), stamped with the node's clock;
- a health report on ``/diagnostics`` every ``diagnostics_period`` (:meth:`RobotNode.open_health`;
  ``formpursuit.monitor.health``): the node feeds arrivals in, ticks and rejected messages are counted
  here;
- at the end of the process (``run_nodes`` calls ``on_stop`` after cancelling every timer) the scheduler
  stops and one final zero command goes out, so a base never keeps the last velocity it was given.

The parameters these read (``wait_for_start``, ``rate_hz``, ``stale_timeout``, ``tick_on_pose``,
``stamped_cmd``, ``command_topic_template``, ``frame_id``, ``velocity_tau`` and the heading controller's
``v_max``, ``omega_max``, ``k_w``, ``allow_reverse``) stay in each node's own table, with that node's
defaults and descriptions.

Here, not in ``kit``: only the robot nodes use it (the station's nodes and the simulator follow the episode
with ``EpisodeNode`` or the kit's pieces), and so do the two parameter tables of a robot's node below.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from sensor_msgs.msg import BatteryState

from formpursuit.monitor.health import HealthThresholds, RobotHealthMonitor
from formpursuit.robot.agent import TickScheduler, VelocityEstimator
from formpursuit.robot.trust import stamp_is_plausible
from formpursuit.security.auth import Drop
from formpursuit.world.unicycle import HeadingController, UnicycleLimits
from formpursuit_msgs_py.commands import encode_command
from formpursuit_msgs_py.decoding import DecodeError, DecodeReason, SafeDecoder, ThrottledWarner
from formpursuit_msgs_py.diagnostics import encode_health
from formpursuit_msgs_py.poses import PlanarPose, decode_pose
from formpursuit_msgs_py.qos import BATTERY_QOS, COMMAND_QOS, DIAGNOSTICS_QOS
from formpursuit_msgs_py.topics import DIAGNOSTICS_TOPIC, battery_topic, command_topic
from formpursuit_nodes.kit.episode_node import EpisodeNode
from formpursuit_nodes.kit.params import ParamSpec
from formpursuit_nodes.kit.poses import pose_is_fresh

__all__ = [
    "RobotNode",
    "health_param_specs",
    "safety_param_specs",
]


_TRUST_REASONS = frozenset(d.value for d in Drop)
"""The trust counters' own drop reasons (authentication, bounds, errors); decoders' reasons are counted per
stream by the decoders themselves."""


def safety_param_specs() -> list[ParamSpec]:
    """A robot node's way to its base when a safety layer stands between
    (``formpursuit_nodes.robot.safety_node``): its commands then go to ``team_topic_template``, and the safety
    node forwards them to the base's ``command_topic_template``.  Separate parameters (not an override of
    ``command_topic_template``), because a parameter file's section for the node outranks a launcher's
    ``-p``."""
    from formpursuit_msgs_py.topics import DEFAULT_TEAM_COMMAND_TOPIC_TEMPLATE

    return [
        ParamSpec("via_safety", False, "publish commands on team_topic_template for the robot's safety layer "
                  "(true: formpursuit-launch sets it) instead of on the base's command_topic_template"),
        ParamSpec("team_topic_template", DEFAULT_TEAM_COMMAND_TOPIC_TEMPLATE, "the safety layer's input"),
    ]


def health_param_specs() -> list[ParamSpec]:
    """The health report of a robot node (``formpursuit.monitor.health``; published on ``/diagnostics``)."""
    from formpursuit_msgs_py.topics import DEFAULT_BATTERY_TOPIC_TEMPLATE

    return [
        ParamSpec("diagnostics_period", 1.0, "period of the health report on /diagnostics [s]", 0.05, 60.0),
        ParamSpec("battery_topic_template", DEFAULT_BATTERY_TOPIC_TEMPLATE,
                  "the base's sensor_msgs/BatteryState topic template (empty: none)"),
        ParamSpec("expected_pose_rate", 0.0, "mocap rate the health report expects [Hz] (0: not checked)",
                  0.0, 1000.0),
        ParamSpec("clock_offset_warn", 0.05, "a mean clock offset (receive time - stamp) to mocap or a "
                  "team-mate beyond this is a warning [s]", 1e-4, 10.0),
        ParamSpec("battery_warn", 0.2, "battery fraction below which the report warns", 0.0, 1.0),
        ParamSpec("battery_error", 0.1, "battery fraction below which the report is an error", 0.0, 1.0),
    ]


class RobotNode(EpisodeNode):
    """One robot's node: the tick, fresh poses, ``cmd_vel`` and the final zero command.

    ``schedule`` runs the tick at ``rate_hz``: a subclass calls :meth:`tick_if_due` when a pose completes a
    frame, :meth:`open_commands` with its robot name and :meth:`start_ticks` once its subscriptions exist,
    and implements :meth:`_on_tick` (one tick: decide and publish a command).
    """

    end_note = "; holding still"

    def __init__(self, node_name: str, params: Sequence[ParamSpec], **node_kw: Any) -> None:
        super().__init__(node_name, params, **node_kw)
        self.warn = ThrottledWarner(self.get_logger(), 2.0)
        self.schedule = TickScheduler(1.0 / self.p["rate_hz"], pose_driven=self.p["tick_on_pose"])
        self.cmd_pub: Any = None
        self.health: RobotHealthMonitor | None = None
        self._decoders: list[tuple[str, SafeDecoder[Any, Any]]] = [("episode_status", self._dec_status)]

    # -- inputs ---------------------------------------------------------------------------------------
    def pose_decoder(self, what: str) -> SafeDecoder[PoseStamped, PlanarPose]:
        """A never-raising decoder of mocap poses in the frame ``frame_id`` (empty: any frame); its
        rejections are counted in the health report."""
        frame = self.p["frame_id"] or None
        tolerance = float(self.p.get("future_tolerance", 0.2))

        def decode(m: PoseStamped) -> PlanarPose:
            pose = decode_pose(m, expected_frame_id=frame)
            if not stamp_is_plausible(pose.stamp, self.now(), tolerance):  # it would freeze the estimates
                raise DecodeError(DecodeReason.STAMP, f"pose stamped {pose.stamp - self.now():.3g} s ahead")
            return pose

        dec: SafeDecoder[PoseStamped, PlanarPose] = SafeDecoder(decode, self.get_logger(), what=what,
                                                              counters=self.trust)
        self.count_rejections("pose", dec)
        return dec

    def count_rejections(self, what: str, decoder: SafeDecoder[Any, Any]) -> None:
        """Count ``decoder``'s rejected messages in the health report as ``rejected.<what>.<reason>``."""
        self._decoders.append((what.replace(" ", "_"), decoder))

    def rejected(self) -> Counter[str]:
        """Messages dropped since the start, per ``<what>.<reason>``."""
        out: Counter[str] = Counter()
        for what, dec in self._decoders:
            for reason, count in dec.rejected.items():
                out[f"{what}.{reason.value}"] += count
        for why, n in self.trust.dropped.items():  # authentication, bounds, errors (not decoding)
            if why in _TRUST_REASONS:
                out[f"trust.{why}"] += n
        return out

    # -- health ---------------------------------------------------------------------------------------
    def open_health(self, robot: str, role: str, neighbours: Sequence[str] = (),
                    others: Sequence[str] = ()) -> RobotHealthMonitor:
        """Start the health report of ``robot`` (``role`` defender or attacker) on ``/diagnostics``:
        ``neighbours`` are the team-mates it should hear, ``others`` the bodies whose poses it uses.  The
        node feeds ``self.health`` with its own arrivals; ticks, rejections and the base's battery
        (``battery_topic_template``) are fed here."""
        p = self.p
        th = HealthThresholds(stale_timeout=p["stale_timeout"],
                              neighbour_timeout=p.get("neighbour_timeout", p["stale_timeout"]),
                              pose_rate_hz=p["expected_pose_rate"], tick_rate_hz=p["rate_hz"],
                              clock_offset_warn=p["clock_offset_warn"],
                              battery_warn=max(p["battery_warn"], p["battery_error"]),
                              battery_error=p["battery_error"])
        self.health = RobotHealthMonitor(robot, role, th, neighbours, others, t_start=self.now())
        self._health_name = f"formpursuit/{robot}/{role}"
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        if p["battery_topic_template"]:
            self.create_subscription(BatteryState, battery_topic(robot, p["battery_topic_template"]),
                                     self._guarded(self._on_battery), BATTERY_QOS)
        self.create_timer(p["diagnostics_period"], self.publish_health)
        return self.health

    def health_of_pose(self, pose: PlanarPose, other: str | None = None) -> None:
        """A decoded mocap pose arrived now: the own one (``other`` None) or that of body ``other``."""
        if self.health is None:
            return
        if other is None:
            self.health.own_pose(pose.stamp, self.now())
        else:
            self.health.other_pose(other, pose.stamp, self.now())

    def _on_battery(self, msg: BatteryState) -> None:
        if self.health is not None:
            self.health.battery_state(msg.percentage, msg.voltage, self.now())

    def publish_health(self) -> None:
        """Publish the health report now."""
        if self.health is None:
            return
        now = self.now()
        report = self.health.report(now, self.rejected(), name=self._health_name,
                                    extra_values=self.health_values())
        self._diag_pub.publish(encode_health(now, [report]))

    def health_values(self) -> list[tuple[str, str]]:
        """Values of this node's own for its health report (none by default)."""
        return []

    def fresh(self, pose: PlanarPose | None, now: float) -> bool:
        """:func:`pose_is_fresh` with this node's ``stale_timeout``."""
        return pose_is_fresh(pose, now, self.p["stale_timeout"])

    def velocity_estimator(self) -> VelocityEstimator:
        """A velocity estimate from poses, smoothed over ``velocity_tau``, reset after a ``stale_timeout``
        gap."""
        return VelocityEstimator(tau=self.p["velocity_tau"], max_gap=self.p["stale_timeout"])

    def heading_controller(self) -> HeadingController:
        """The unicycle conversion within this base's limits (``v_max``, ``omega_max``, ``k_w``,
        ``allow_reverse``)."""
        p = self.p
        return HeadingController(UnicycleLimits(p["v_max"], p["omega_max"]), k_w=p["k_w"],
                                 allow_reverse=p["allow_reverse"])

    # -- outputs --------------------------------------------------------------------------------------
    def open_commands(self, robot: str) -> None:
        """The ``cmd_vel`` publisher of ``robot`` (its safety layer's input with ``via_safety``)."""
        cmd_type = TwistStamped if self.p["stamped_cmd"] else Twist
        key = "team_topic_template" if self.p.get("via_safety") else "command_topic_template"
        self.cmd_pub = self.create_publisher(cmd_type, command_topic(robot, self.p[key]), COMMAND_QOS)

    def publish_command(self, v: float, omega: float) -> None:
        self.cmd_pub.publish(encode_command(v, omega, stamped=self.p["stamped_cmd"], stamp=self.now()))

    # -- the tick -------------------------------------------------------------------------------------
    def start_ticks(self) -> None:
        """Start the fallback timer of the tick schedule (``rate_hz``; the schedule stops in
        :meth:`on_stop`, so no tick follows the final zero)."""
        self.create_timer(self.schedule.timer_period, self._on_timer)

    def _on_timer(self) -> None:
        now = self.now()
        if self.schedule.on_timer(now):  # pose-driven: only when the poses stop
            self._ticked(now)
            self._safe_tick()

    def _ticked(self, now: float) -> None:
        if self.health is not None:
            self.health.tick(now)

    def tick_if_due(self, stamp: float, now: float | None = None) -> None:
        """A pose of a complete frame stamped ``stamp`` arrived (at ``now``; default: the clock): run the
        tick at once if it is due."""
        t = self.now() if now is None else now
        if self.schedule.on_pose(t, stamp):
            self._ticked(t)
            self._safe_tick()

    tick_errors = 0
    """Ticks that raised (each gave a zero command)."""

    def _safe_tick(self) -> None:
        """:meth:`_on_tick`; if it raises, a zero command and a throttled error, and the node keeps
        running (no input may stop a robot's node and leave its base on the last command)."""
        try:
            self._on_tick()
        except Exception as exc:
            self.tick_errors += 1
            self.trust.drop(Drop.ERROR)
            self.warn.warn("tick_error", f"tick failed ({exc!r}): zero command")
            try:
                self.publish_command(0.0, 0.0)
            except Exception as exc2:  # a failing publisher: nothing more to do
                self.warn.warn("zero_failed", f"zero command failed: {exc2!r}")

    def _on_tick(self) -> None:
        raise NotImplementedError

    # -- the end --------------------------------------------------------------------------------------
    def on_stop(self, reason: str) -> None:
        """The process is ending: the final zero command (timers are already cancelled)."""
        self.schedule.stop()
        self.get_logger().info(f"stopping ({reason}): final zero command")
        self.publish_command(0.0, 0.0)
