"""The attacker robot: eq. 1 (``formpursuit.world.attacker.attacker_input``) from mocap poses, as a unicycle.

At ``rate_hz`` (by default on the own pose that makes a tick due) the node takes its own pose and the
defenders' poses, computes the attacker input ``u_a`` against the nearest defender, and steers its base
toward the velocity the damped double integrator relaxes to, ``u_a / C_a`` (at most ``v_a_max``), with
``formpursuit.world.unicycle.HeadingController``.

Safety as for the defenders: a stale own pose, no fresh defender pose, an episode not started
(``wait_for_start``) or finished gives a zero command; SIGINT/SIGTERM publish a final zero command.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rclpy.node import Node
from std_msgs.msg import String

from formpursuit.robot.agent import TickScheduler, VelocityEstimator
from formpursuit.world.attacker import AttackerParams, attacker_input, nearest_defender
from formpursuit.world.unicycle import HeadingController, UnicycleLimits
from formpursuit_msgs_py import (
    COMMAND_QOS,
    EPISODE_STATUS_TOPIC,
    POSE_QOS,
    STATUS_QOS,
    EpisodeState,
    PlanarPose,
    SafeDecoder,
    ThrottledWarner,
    command_topic,
    decode_pose,
    decode_status,
    encode_command,
    pose_topic,
)
from formpursuit_nodes.common import ParamSpec, declare_all, load_node_config, pose_param_specs, run_nodes

PARAMS: list[ParamSpec] = [
    ParamSpec("robot", "a", "this attacker's robot name (its mocap body)"),
    ParamSpec("defender_prefix", "d", "defender robot names are <defender_prefix><id>"),
    ParamSpec("team_size", 6, "number of defenders (ids 0..team_size-1)", 1, 1024),
    ParamSpec("config", "", "formpursuit YAML merged over the scenario (empty: none)"),
    ParamSpec("scenario", "paper", "formpursuit scenario name (config/scenarios)"),
    ParamSpec("rate_hz", 15.0, "tick rate [Hz]", 1.0, 200.0),
    ParamSpec("stale_timeout", 0.5, "a pose older than this is ignored; own stale pose: zero command [s]",
              0.01, 10.0),
    ParamSpec("velocity_tau", 0.05, "smoothing time constant of the velocity estimate [s]", 0.0, 2.0),
    ParamSpec("stamped_cmd", True, "publish TwistStamped (true) or Twist (false)"),
    ParamSpec("v_max", 2.5, "forward speed limit of the base [m/s]", 0.0, 10.0),
    ParamSpec("omega_max", 6.0, "turn-rate limit of the base [rad/s]", 0.0, 20.0),
    ParamSpec("k_w", 6.0, "heading gain of the unicycle conversion [1/s]", 0.01, 100.0),
    ParamSpec("allow_reverse", False, "drive backward toward a target behind the robot"),
    ParamSpec("wait_for_start", True, "hold still until the episode status says 'running'"),
    ParamSpec("tick_on_pose", True, "run a due tick as soon as the own pose arrives (the simulator publishes "
              "it after the defenders' of the same frame); false: ticks on the timer alone"),
    *pose_param_specs(),
]


class AttackerNode(Node):
    def __init__(self, node_name: str = "attacker") -> None:
        super().__init__(node_name)
        p = declare_all(self, PARAMS)
        self.p = p
        self.cfg = load_node_config(p["config"], p["scenario"])
        self.params = AttackerParams.from_config(self.cfg.attacker)
        self.controller = HeadingController(UnicycleLimits(p["v_max"], p["omega_max"]), k_w=p["k_w"],
                                            allow_reverse=p["allow_reverse"])
        self.own: PlanarPose | None = None
        self.own_vel = VelocityEstimator(tau=p["velocity_tau"], max_gap=p["stale_timeout"])
        self.defenders: dict[int, PlanarPose] = {}
        self.started = not p["wait_for_start"]
        self.finished = False
        log = self.get_logger()
        self.warn = ThrottledWarner(log, 2.0)
        frame = p["frame_id"] or None
        self._dec_pose: SafeDecoder[PoseStamped, PlanarPose] = SafeDecoder(
            functools.partial(decode_pose, expected_frame_id=frame), log, what="pose"
        )
        self._dec_status = SafeDecoder(decode_status, log, what="episode status")
        tmpl = p["pose_topic_template"]
        self.create_subscription(PoseStamped, pose_topic(p["robot"], tmpl), self._on_own, POSE_QOS)
        for j in range(p["team_size"]):
            self.create_subscription(PoseStamped, pose_topic(f"{p['defender_prefix']}{j}", tmpl),
                                     functools.partial(self._on_defender, j), POSE_QOS)
        self.create_subscription(String, EPISODE_STATUS_TOPIC, self._on_status, STATUS_QOS)
        cmd_type = TwistStamped if p["stamped_cmd"] else Twist
        self.cmd_pub = self.create_publisher(cmd_type, command_topic(p["robot"], p["command_topic_template"]),
                                             COMMAND_QOS)
        self._used_stamp = -math.inf  # own pose stamp of the last tick
        self.schedule = TickScheduler(1.0 / p["rate_hz"], pose_driven=p["tick_on_pose"])  # stopped by on_stop
        self.create_timer(self.schedule.timer_period, self._on_timer)
        log.info(f"attacker {p['robot']} vs {p['team_size']} defenders, k_ap {self.params.k_ap:g}")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_own(self, msg: PoseStamped) -> None:
        pose = self._dec_pose(msg)
        if pose is not None:
            self.own = pose
            self.own_vel.update(pose.stamp, [pose.x, pose.y])
            self._tick_if_frame_complete()

    def _on_timer(self) -> None:
        if self.schedule.on_timer(self._now()):  # pose-driven: only when the poses stop
            self._on_tick()

    def _on_defender(self, j: int, msg: PoseStamped) -> None:
        pose = self._dec_pose(msg)
        if pose is not None:
            self.defenders[j] = pose
            self._tick_if_frame_complete()

    def _tick_if_frame_complete(self) -> None:
        """A due tick runs once the own pose and every defender's pose (of those heard from) are newer than
        at the last tick: a whole mocap frame is in, whichever body came first."""
        own = self.own
        if own is None or own.stamp <= self._used_stamp:
            return
        now = self._now()
        fresh = [d.stamp for d in self.defenders.values() if abs(now - d.stamp) <= self.p["stale_timeout"]]
        if not fresh or not all(self.schedule.same_frame(s, own.stamp) for s in fresh):
            return  # some defender's pose of this frame is still to come
        if self.schedule.on_pose(now, own.stamp):
            self._on_tick()

    def _on_status(self, msg: String) -> None:
        status = self._dec_status(msg)
        if status is None:
            return
        if status.state is EpisodeState.RUNNING:
            self.started = True
        if status.finished:
            self.finished = True

    def on_stop(self, reason: str) -> None:
        """The process is ending: the final zero command (timers are already cancelled)."""
        self.schedule.stop()
        self.get_logger().info(f"stopping ({reason}): final zero command")
        self.publish_command(0.0, 0.0)

    def publish_command(self, v: float, omega: float) -> None:
        self.cmd_pub.publish(encode_command(v, omega, stamped=self.p["stamped_cmd"], stamp=self._now()))

    def _on_tick(self) -> None:
        now = self._now()
        self._used_stamp = self.own.stamp if self.own is not None else -math.inf
        stale = self.p["stale_timeout"]
        own = self.own
        if own is None or abs(now - own.stamp) > stale:  # far in the future: clocks out of sync
            self.warn.warn("own", "no fresh own pose: zero command")
            self.publish_command(0.0, 0.0)
            return
        fresh = [(d.x, d.y) for d in self.defenders.values() if abs(now - d.stamp) <= stale]
        if not fresh or not self.started or self.finished:
            if not fresh:
                self.warn.warn("defenders", "no fresh defender pose: zero command")
            self.publish_command(0.0, 0.0)
            return
        p_a = np.array([own.x, own.y])
        p_d = np.array(fresh)
        near, _ = nearest_defender(p_a, p_d)
        u = attacker_input(p_a, p_d[int(near)], self.params, self.cfg.attacker.u_max)
        v, omega = self.controller.command(u / self.cfg.attacker.drag, own.yaw)
        self.publish_command(v, omega)


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [AttackerNode()], args)


if __name__ == "__main__":
    raise SystemExit(main())
