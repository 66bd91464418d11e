"""Simulator node standing in for motion capture and TurtleBot3 bases.

Integrates one unicycle base per robot (``formpursuit.world.unicycle.integrate_pose``, exact arcs) from each
robot's ``cmd_vel``, publishes every robot's pose as ``geometry_msgs/PoseStamped`` on the mocap topic with
the vrpn_mocap QoS (``POSE_QOS``) at ``pose_rate``, optionally ``/clock``, decides capture (``r_cap``), breach
(``rho_p``) and timeout, and publishes the episode status (transient local).

Bases (``base_model``):

- ``ideal`` (the default, paper scale): the command, clamped to ``defender_*``/``attacker_*`` limits, is
  the velocity at once; a command older than ``cmd_timeout`` counts as zero (by default 0.5 s; 0: never).
- ``burger`` / ``waffle_pi``: a TurtleBot3 as its ROS 2 driver and OpenCR firmware treat a command
  (``formpursuit.world.lab_models.TurtleBot3Base``): truncated to ``cmd_resolution_*`` steps, clamped to the
  firmware's own limits, applied after ``cmd_latency`` at the firmware's 20 ms motor ticks as integer wheel
  speeds, optionally ramped (``accel_*``).  The base keeps driving its last command, as a real one does
  (no timeout unless ``cmd_timeout`` > 0 asks for one, e.g. to stand in for the firmware's heartbeat stop).
  The ``defender_*``/``attacker_*`` limits are then the lab's *commanded* limits: the base does not clamp to
  them (the robot nodes do), and a command beyond them is logged.

Bodies (``sim_bridge.contact``): every robot is a disc of its role's radius (the configuration's
``bodies``; a roster's ``radius`` or the ``body_radii`` parameter for one robot).  A base whose commanded
motion would take its body into another body or through a wall is stopped against it (it may slide along
or back away), and what overlap is left is pushed apart, so no published pose shows bodies overlapping.
Every contact is reported on ``/formpursuit/contacts`` (``formpursuit_msgs_py.contacts``: when it begins
and when it ends) and counted in the result file, which also holds the smallest separations of the episode
(``formpursuit.sim.separation``).  With every radius 0 the poses are what they were without bodies.

Motion capture (``formpursuit.world.lab_models.MocapModel``): Gaussian position and yaw noise, independent or
bursty message loss, and a delay can be switched on; stamps are the publication time, as vrpn_mocap does.
The result file also holds each robot's largest received |v| and |omega| (``command_peaks``).

Initial positions come from ``formpursuit.world.spawn.spawn`` for episode ``episode`` of ``seed``, so
a run starts where the batched simulator's episode starts (defenders face the attacker, the attacker faces the
protected disk).  The episode starts once every robot has sent a command (its node is up: on ``cmd_vel``, or
on ``ready_topic_template`` when a safety layer stands between the robot's node and the base), plus
``start_delay``; time runs at wall-clock speed.
"""

from __future__ import annotations

import functools
import math
import time
from collections import deque
from collections.abc import Sequence
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from formpursuit.monitor.health import base_report
from formpursuit.settings.roster import load_roster
from formpursuit.sim.referee import EpisodeState, Referee
from formpursuit.sim.separation import SeparationLog
from formpursuit.world.lab_models import MocapModel, TurtleBot3Base, drive
from formpursuit.world.spawn import episode_rngs, spawn
from formpursuit.world.unicycle import Pose2D, UnicycleLimits, clamp_command, integrate_pose
from formpursuit_msgs_py.clock import encode_clock
from formpursuit_msgs_py.commands import decode_command
from formpursuit_msgs_py.contacts import ContactReport, encode_contact
from formpursuit_msgs_py.decoding import SafeDecoder
from formpursuit_msgs_py.diagnostics import encode_health
from formpursuit_msgs_py.poses import encode_pose
from formpursuit_msgs_py.qos import CLOCK_QOS, COMMAND_QOS, CONTACTS_QOS, DIAGNOSTICS_QOS, POSE_QOS
from formpursuit_msgs_py.topics import CLOCK_TOPIC, CONTACTS_TOPIC, DIAGNOSTICS_TOPIC, command_topic
from formpursuit_nodes.kit.auth import signing_param_specs, status_signer
from formpursuit_nodes.kit.clock import clock_seconds
from formpursuit_nodes.kit.config import load_node_config
from formpursuit_nodes.kit.health import HealthGate
from formpursuit_nodes.kit.judge import RecorderGate, episode_param_specs, status_announcer
from formpursuit_nodes.kit.params import ParamSpec, declare_all
from formpursuit_nodes.kit.poses import mocap_bodies, mocap_pose_topic, pose_param_specs
from formpursuit_nodes.kit.roster import body_radii, sim_params, sim_robots, top_speed
from formpursuit_nodes.kit.spin import run_nodes
from sim_bridge.contact import ContactEvent, ContactTracker, resolve_contacts

IDEAL_CMD_TIMEOUT = 0.5
"""The ideal base's command timeout [s] when ``cmd_timeout`` is left to the model (paper-scale runs)."""

PARAMS: list[ParamSpec] = [
    ParamSpec("roster", "", "the deployment's roster file (formpursuit.settings.roster): every robot's name, "
              "base model, turn-rate limit, command topic and type and mocap body come from it, over the "
              "parameters below (empty: those parameters)"),
    ParamSpec("robot_prefix", "d", "defender robot names are <robot_prefix><id>"),
    ParamSpec("team_size", 6, "number of defenders", 1, 1024),
    ParamSpec("attacker_robot", "a", "robot name of the attacker"),
    ParamSpec("config", "", "formpursuit YAML merged over the scenario (empty: none)"),
    ParamSpec("scenario", "paper", "formpursuit scenario name"),
    ParamSpec("seed", 0, "seed of the initial state (as the batched simulator's --seed)", 0, 2**31 - 1),
    ParamSpec("episode", 0, "episode index within the seed", 0, 2**31 - 1),
    ParamSpec("physics_rate", 60.0, "integration rate [Hz]", 1.0, 1000.0),
    ParamSpec("pose_rate", 30.0, "mocap pose rate [Hz]", 1.0, 1000.0),
    ParamSpec("publish_clock", False, "publish /clock; stamps then use simulation time"),
    ParamSpec("base_model", "ideal", "'ideal' (clamped exact unicycle), 'burger' or 'waffle_pi' (TurtleBot3: "
              "driver steps, firmware limits and wheel units, latency; formpursuit.world.lab_models)"),
    ParamSpec("defender_v_max", 2.0, "defender speed limit [m/s]: ideal: the base's; TurtleBot3: the "
              "commanded limit (logged if exceeded; the Burger's own is 0.2108)", 0.0, 10.0),
    ParamSpec("defender_omega_max", 4.0, "defender turn-rate limit [rad/s] (as defender_v_max; Burger 2.635)",
              0.0, 20.0),
    ParamSpec("attacker_v_max", 2.5, "attacker speed limit [m/s] (as defender_v_max)", 0.0, 10.0),
    ParamSpec("attacker_omega_max", 6.0, "attacker turn-rate limit [rad/s] (as defender_v_max)", 0.0, 20.0),
    ParamSpec("cmd_timeout", -1.0, "a command older than this counts as zero [s]; 0: never; < 0: the base "
              "model's own (ideal: 0.5 s; TurtleBot3: never, as a real base)", -1.0, 10.0),
    ParamSpec("cmd_resolution_v", 0.01, "TurtleBot3: driver step of v [m/s] (turtlebot3_node: int(v * 100))",
              1e-6, 1.0),
    ParamSpec("cmd_resolution_omega", 0.01, "TurtleBot3: driver step of omega [rad/s]", 1e-6, 1.0),
    ParamSpec("cmd_latency", 0.0, "TurtleBot3: a command takes effect this long after it arrives [s]",
              0.0, 2.0),
    ParamSpec("accel_v", 0.0, "TurtleBot3: ramp of v [m/s^2] (0: none, as the firmware)", 0.0, 100.0),
    ParamSpec("accel_omega", 0.0, "TurtleBot3: ramp of omega [rad/s^2] (0: none)", 0.0, 1000.0),
    ParamSpec("stamped_cmd", True, "subscribe TwistStamped (true) or Twist (false)"),
    ParamSpec("ready_topic_template", "", "a robot is up once its node published here (empty: on its "
              "cmd_vel); with a safety layer, the team's command topic (/{robot}/cmd_vel_team), since the "
              "safety node sends zeros on cmd_vel before the robot's node is up"),
    ParamSpec("pose_noise_std", 0.0, "std of Gaussian noise on published x, y [m]", 0.0, 10.0),
    ParamSpec("pose_yaw_noise_std", 0.0, "std of Gaussian noise on the published yaw [rad]", 0.0, 3.0),
    ParamSpec("pose_delay", 0.0, "delay of published poses [s]", 0.0, 5.0),
    ParamSpec("pose_drop_prob", 0.0, "probability that a pose message is dropped", 0.0, 0.99),
    ParamSpec("pose_drop_burst", 0.0, "mean length of a run of dropped poses [frames] (0: independent drops)",
              0.0, 1000.0),
    ParamSpec("noise_seed", 0, "seed of the noise and loss generator", 0, 2**31 - 1),
    ParamSpec("start_delay", 1.0, "wait after every robot is up before starting [s]", 0.0, 60.0),
    ParamSpec("wait_for_health", False, "also hold the start until every robot's /diagnostics report is "
              "healthy (formpursuit-launch sets it)"),
    ParamSpec("health_report_age", 3.0, "a health report older than this counts as missing [s]", 0.1, 60.0),
    ParamSpec("diagnostics_period", 1.0, "period of the bases' report on /diagnostics [s] (0: none)",
              0.0, 60.0),
    ParamSpec("ready_timeout", 60.0, "abort if not every robot is up after this long [s]", 1.0, 3600.0),
    ParamSpec("body_radii", "", "robot=radius [m] pairs over the configuration's bodies section, e.g. "
              "d0=0.12,a=0 (empty: every robot its role's; a roster's radius fields say this)"),
    ParamSpec("contact_release", 0.002, "a contact ends once its gap exceeds this [m]", 0.0, 1.0),
    *episode_param_specs(),
    *pose_param_specs(),
    *signing_param_specs("sim"),
]


class SimNode(Node):
    def __init__(self, node_name: str = "sim_bridge") -> None:
        super().__init__(node_name)
        p = declare_all(self, PARAMS)
        self.cfg = load_node_config(p["config"], p["scenario"])
        roster = load_roster(p["roster"]) if p["roster"] else None
        if roster is not None:
            p = {**p, **sim_params(roster)}
        self.p = p
        n = p["team_size"]
        self.names = [f"{p['robot_prefix']}{i}" for i in range(n)] + [p["attacker_robot"]]
        self.n = n
        s0 = spawn(self.cfg, n, episode_rngs(p["seed"], 1, offset=p["episode"]))
        dp, ap = s0.defender_pos[0], s0.attacker_pos[0]
        self.poses = [Pose2D(float(x), float(y), math.atan2(ap[1] - y, ap[0] - x)) for x, y in dp]
        self.poses.append(Pose2D(float(ap[0]), float(ap[1]), math.atan2(-ap[1], -ap[0])))
        if roster is not None:  # each robot's own: the configuration's top speed, the roster's turn rate
            robots = sim_robots(roster)
            self.limits = [UnicycleLimits(top_speed(r, self.cfg), r.omega_max) for r in robots]
            self.cmd_topics = [r.base_command_topic for r in robots]
        else:
            self.limits = [UnicycleLimits(p["defender_v_max"], p["defender_omega_max"])] * n
            self.limits.append(UnicycleLimits(p["attacker_v_max"], p["attacker_omega_max"]))
            self.cmd_topics = [command_topic(name, p["command_topic_template"]) for name in self.names]
        if roster is not None:
            problems = roster.body_problems(self.cfg)
            if problems:
                raise ValueError(f"roster {roster.source}: {'; '.join(problems)}")
        self.radii = body_radii(p["body_radii"], self.names, self.cfg)
        w = self.cfg.world
        self.walls = (w.field_x / 2, w.field_y / 2) if w.walls else None
        self.bodies = any(r > 0 for r in self.radii)
        self.contacts = ContactTracker(self.radii, self.walls, p["contact_release"])
        self.separation = SeparationLog(self.names, self.radii, self.walls, count_from_poses=False)
        """The result's separations (from the poses the referee judges) and contacts (the model's)."""
        if self.bodies:  # bodies spawned overlapping (or through a wall) start apart
            xy, spawned = resolve_contacts(self._xy(), self._xy(), self.radii, self.walls)
            self._set_xy(xy)
            if spawned:
                self.get_logger().warning(f"{len(spawned)} bodies spawned overlapping (or through a wall): "
                                          "pushed apart to contact")
        bodies = mocap_bodies(p["mocap_bodies"])
        self.cmds: list[tuple[float, float, float]] = [(0.0, 0.0, -math.inf)] * (n + 1)  # v, omega, t_recv
        self.bases = self._make_bases(p, n + 1)
        self.over_limit = [0] * (n + 1)
        self.peaks = [(0.0, 0.0)] * (n + 1)  # largest |v|, |omega| received while running
        self._t_cmd = -math.inf
        self.seen = [False] * (n + 1)
        self.t_cmd_recv: list[float | None] = [None] * (n + 1)  # monotonic receive time of the last command
        self.n_cmds = [0] * (n + 1)
        self.recorder = RecorderGate(self, p["wait_for_recorder"])
        self.health = HealthGate(self, p["wait_for_health"], self.names[:-1], self.names[-1:],
                                 p["health_report_age"])
        self._t_hold_log = -math.inf
        self.rng = np.random.default_rng(p["noise_seed"])
        self.mocap = MocapModel(rng=self.rng, rate=p["pose_rate"], pos_std=p["pose_noise_std"],
                                yaw_std=p["pose_yaw_noise_std"], drop_prob=p["pose_drop_prob"],
                                burst_mean=p["pose_drop_burst"] or None)
        self.timeout = p["episode_timeout"] or self.cfg.world.timeout_s
        self.sim_time = 0.0
        self.t_created = time.monotonic()
        self.t_ready: float | None = None
        self._last_phys = time.monotonic()
        self._max_step = max(0.1, 2.0 / p["physics_rate"])
        """Longest wall-clock step integrated at once [s]: a longer stall (a loaded machine) is lost time."""
        self._delayed: deque[tuple[float, int, PoseStamped]] = deque()
        log = self.get_logger()
        self.referee = Referee(
            self.cfg.world, self.timeout, self.names[:-1], p["episode"],
            announce=status_announcer(self, self._stamp, *status_signer(self, p)),
            log=lambda text: log.info(text),
            result_file=p["result_file"],
            separation=self.separation,
            result_extra=lambda: {"seed": p["seed"], "attacker_pose": list(self.poses[-1]),
                                  "defender_poses": [list(q) for q in self.poses[:-1]],
                                  "command_peaks": self._command_peaks()})
        cmd_type = TwistStamped if p["stamped_cmd"] else Twist
        self._dec_cmd = SafeDecoder(decode_command, log, what="cmd_vel")
        self.pose_pubs = []
        for k, name in enumerate(self.names):
            self.create_subscription(cmd_type, self.cmd_topics[k], functools.partial(self._on_cmd, k),
                                     COMMAND_QOS)
            if p["ready_topic_template"]:
                self.create_subscription(cmd_type, command_topic(name, p["ready_topic_template"]),
                                         functools.partial(self._on_ready, k), COMMAND_QOS)
            topic = mocap_pose_topic(name, p["pose_topic_template"], bodies)
            self.pose_pubs.append(self.create_publisher(PoseStamped, topic, POSE_QOS))
        self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS) if p["publish_clock"] else None
        self.contact_pub = self.create_publisher(String, CONTACTS_TOPIC, CONTACTS_QOS)
        self.create_timer(1.0 / p["physics_rate"], self._on_physics)
        self.create_timer(1.0 / p["pose_rate"], self._on_pose_timer)
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS)
        if p["diagnostics_period"] > 0:
            self.create_timer(p["diagnostics_period"], self._on_diagnostics)
        log.info(f"simulating {n} defenders + attacker, seed {p['seed']} episode {p['episode']}, "
                 f"attacker at ({ap[0]:.2f}, {ap[1]:.2f}), timeout {self.timeout:g} s")
        if self.bodies:
            log.info("bodies: radii " + ", ".join(f"{nm} {r:g} m" for nm, r in zip(self.names, self.radii,
                                                                                 strict=True)))
        if self.bases is not None:
            b = self.bases[0]
            log.info(f"base model {p['base_model']}: limits {b.v_max:.4g} m/s {b.omega_max:.4g} rad/s, steps "
                     f"{b.resolution_v:g}/{b.resolution_omega:g}, latency {b.latency:g} s, timeout "
                     f"{'none' if b.cmd_timeout is None else f'{b.cmd_timeout:g} s'}")
            if b.cmd_timeout is not None:
                log.warning("cmd_timeout > 0 with a TurtleBot3 model: a real base has no command timeout")

    @staticmethod
    def _make_bases(p: dict[str, Any], count: int) -> list[TurtleBot3Base] | None:
        """One ``TurtleBot3Base`` per robot for ``base_model`` burger/waffle_pi; ``None`` for ideal."""
        model = p["base_model"]
        presets = {"burger": TurtleBot3Base.burger, "waffle_pi": TurtleBot3Base.waffle_pi}
        if model == "ideal":
            return None
        if model not in presets:
            raise ValueError(f"base_model must be 'ideal', 'burger' or 'waffle_pi', got {model!r}")
        kw = {"resolution_v": p["cmd_resolution_v"], "resolution_omega": p["cmd_resolution_omega"],
              "latency": p["cmd_latency"], "accel_v": p["accel_v"] or None,
              "accel_omega": p["accel_omega"] or None,
              "cmd_timeout": p["cmd_timeout"] if p["cmd_timeout"] > 0 else None}
        return [presets[model](**kw) for _ in range(count)]

    # -- time -----------------------------------------------------------------------------------------
    def _stamp(self) -> float:
        """Stamp of published messages: simulation time with ``/clock``, else this node's ROS clock."""
        if self.clock_pub is not None:
            return self.sim_time
        return clock_seconds(self)

    # -- inputs ---------------------------------------------------------------------------------------

    def _on_ready(self, k: int, msg: TwistStamped | Twist) -> None:
        self.seen[k] = True

    def _on_cmd(self, k: int, msg: TwistStamped | Twist) -> None:
        cmd = self._dec_cmd(msg)
        if cmd is None:
            return
        if not self.p["ready_topic_template"]:
            self.seen[k] = True
        self.t_cmd_recv[k] = time.monotonic()
        self.n_cmds[k] += 1
        if not self.referee.running:
            return
        self.peaks[k] = (max(self.peaks[k][0], abs(cmd.v)), max(self.peaks[k][1], abs(cmd.omega)))
        if self.bases is None:
            v, omega = clamp_command(cmd.v, cmd.omega, self.limits[k])
            self.cmds[k] = (v, omega, time.monotonic())
            return
        lim = self.limits[k]
        if abs(cmd.v) > lim.v_max + 1e-9 or abs(cmd.omega) > lim.omega_max + 1e-9:
            self.over_limit[k] += 1
            if self.over_limit[k] == 1:
                self.get_logger().warning(
                    f"{self.names[k]}: command ({cmd.v:g}, {cmd.omega:g}) beyond the commanded limits "
                    f"({lim.v_max:g}, {lim.omega_max:g}); the base takes it (logged once)")
        self._t_cmd = max(self._t_cmd, self._base_time())
        self.bases[k].receive(self._t_cmd, cmd.v, cmd.omega)

    def _command_peaks(self) -> dict[str, list[float]]:
        """Per robot: the largest |v| and |omega| received during the episode (before any clamp), and the
        robot's ``v_max``, ``omega_max`` parameters."""
        return {name: [*peak, lim.v_max, lim.omega_max]
                for name, peak, lim in zip(self.names, self.peaks, self.limits, strict=True)}

    def _base_time(self) -> float:
        """Arrival time of a command on the simulation's time axis: the last physics tick plus the wall time
        since (as the next physics step measures it), or the tick itself under ``/clock``."""
        if self.clock_pub is not None:
            return self.sim_time
        return self.sim_time + min(max(time.monotonic() - self._last_phys, 0.0), self._max_step)

    # -- physics --------------------------------------------------------------------------------------
    def _on_physics(self) -> None:
        now = time.monotonic()
        h_nominal = 1.0 / self.p["physics_rate"]
        h = h_nominal if self.clock_pub is not None else min(max(now - self._last_phys, 0.0), self._max_step)
        self._last_phys = now
        t_prev = self.sim_time
        self.sim_time += h
        if self.clock_pub is not None:
            self.clock_pub.publish(encode_clock(self.sim_time))
        if self.referee.state is None:
            self._maybe_start(now)
            return
        if not self.referee.running:
            return
        before = self._xy()
        if self.bases is not None:
            for k, base in enumerate(self.bases):
                self.poses[k] = drive(self.poses[k], base.advance(t_prev, h))
        else:
            stale = self.p["cmd_timeout"] if self.p["cmd_timeout"] >= 0 else IDEAL_CMD_TIMEOUT
            for k, (v, omega, t_recv) in enumerate(self.cmds):
                if stale > 0 and now - t_recv > stale:
                    v, omega = 0.0, 0.0
                self.poses[k] = integrate_pose(self.poses[k], v, omega, h)
        events: list[ContactEvent] = []
        if self.bodies or self.walls is not None:  # points in an open field: nothing to do
            xy, contacts = resolve_contacts(before, self._xy(), self.radii, self.walls)
            self._set_xy(xy)
            events = self.contacts.update(self.referee.t_episode + h, contacts, xy)
        self.referee.t_episode += h
        for e in events:  # counted before the judgement writes the result; the attacker's after it
            if e.event == "begin" and e.kind != "attacker":
                self.separation.count(e.kind)
        self.referee.decide([[q.x, q.y] for q in self.poses[:-1]], [self.poses[-1].x, self.poses[-1].y])
        for e in events:
            if e.event == "begin" and e.kind == "attacker" and self.referee.running:
                self.separation.count(e.kind)  # the episode goes on: not the capture
            self._publish_contact(e)

    def _xy(self) -> np.ndarray:
        return np.array([[q.x, q.y] for q in self.poses], dtype=np.float64)

    def _set_xy(self, xy: np.ndarray) -> None:
        self.poses = [Pose2D(float(x), float(y), q.yaw) for (x, y), q in zip(xy, self.poses, strict=True)]

    def _publish_contact(self, e: ContactEvent) -> None:
        wall = e.other if isinstance(e.other, str) else ""
        other = "" if wall else self.names[int(e.other)]
        report = ContactReport(e.event, max(self._stamp(), 0.0), e.t, self.names[e.a], other, wall, e.kind,
                               e.gap, e.depth, e.overlap, e.duration, e.steps)
        self.contact_pub.publish(encode_contact(report))
        if e.event == "begin":
            self.get_logger().info(f"contact at t = {e.t:.2f} s: {self.names[e.a]} with {report.touching} "
                                   f"({e.kind}; commanded depth {e.depth * 1000:.1f} mm)")

    def _on_diagnostics(self) -> None:
        now = time.monotonic()
        keeps_driving = self.bases is not None and self.bases[0].cmd_timeout is None
        reports = [base_report(name, None if t is None else now - t, self.n_cmds[k], self.over_limit[k],
                               self.referee.running, keeps_driving)
                   for k, (name, t) in enumerate(zip(self.names, self.t_cmd_recv, strict=True))]
        self.diag_pub.publish(encode_health(clock_seconds(self), reports))

    def _maybe_start(self, now: float) -> None:
        if self.t_ready is None:
            unhealthy = self.health.problems() if all(self.seen) else []
            if all(self.seen) and self.recorder.ready and not unhealthy:
                self.t_ready = now
                self.get_logger().info("every robot is up" + (" and healthy" if self.health.wanted else ""))
            elif now - self.t_created > self.p["ready_timeout"]:
                missing = [nm for nm, s in zip(self.names, self.seen, strict=True) if not s]
                missing += [] if self.recorder.ready else ["the recorder"]
                parts = [f"robots never came up: {', '.join(missing)}"] if missing else []
                parts += ["unhealthy: " + "; ".join(unhealthy)] if unhealthy else []
                why = "; ".join(parts)
                self.referee.end(EpisodeState.ABORTED, why)
            elif unhealthy and now - self._t_hold_log >= 2.0:
                self._t_hold_log = now
                self.get_logger().warning("holding the start: unhealthy: " + "; ".join(unhealthy))
            return
        if now - self.t_ready >= self.p["start_delay"]:
            self.referee.start()

    def on_stop(self, reason: str) -> None:
        self.referee.abort(f"stopped by {reason}")
        if self.bases is not None:
            rejected = sum(b.rejected for b in self.bases)
            self.get_logger().info(
                f"bases: {sum(b.accepted for b in self.bases)} commands taken, {rejected} rejected, "
                f"{sum(self.over_limit)} beyond the commanded limits; mocap: {self.mocap.published} poses "
                f"published, {self.mocap.dropped} dropped")

    def done(self) -> bool:
        return bool(self.p["exit_on_end"]) and self.referee.done(self.p["linger"])

    # -- mocap ----------------------------------------------------------------------------------------
    def _on_pose_timer(self) -> None:
        if self.clock_pub is None:
            self._on_physics()  # bring the robots to now: a frame shows the poses of its own instant
        stamp = self._stamp()
        now = time.monotonic()
        delay = self.p["pose_delay"]
        # the attacker's pose first: a defender's frame (own + attacker) is complete on its own pose, so each
        # defender can tick while the later poses are still going out
        order = (len(self.poses) - 1, *range(len(self.poses) - 1))
        frame = self.mocap.observe([self.poses[k] for k in order], self.sim_time)
        for k, q in zip(order, frame, strict=True):
            if q is None:
                continue
            msg = encode_pose(stamp, q.x, q.y, q.yaw, frame_id=self.p["frame_id"] or "world")
            if delay > 0:
                self._delayed.append((now + delay, k, msg))
            else:
                self.pose_pubs[k].publish(msg)
        while self._delayed and self._delayed[0][0] <= now:
            _, k, msg = self._delayed.popleft()
            self.pose_pubs[k].publish(msg)


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [SimNode()], args, flush_s=0.2)


if __name__ == "__main__":
    raise SystemExit(main())
