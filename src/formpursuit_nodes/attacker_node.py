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
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped

from formpursuit.world.attacker import AttackerParams, attacker_input, nearest_defender
from formpursuit_msgs_py import POSE_QOS, PlanarPose, pose_topic
from formpursuit_nodes.common import (
    ParamSpec,
    auth_param_specs,
    health_param_specs,
    load_node_config,
    pose_param_specs,
    run_nodes,
    safety_param_specs,
)
from formpursuit_nodes.lifecycle import RobotNode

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
    *safety_param_specs(),
    *health_param_specs(),
    *auth_param_specs(),
]


class AttackerNode(RobotNode):
    """Eq. 1 against the nearest fresh defender, around ``RobotNode``'s life cycle (clock, episode status,
    fresh poses, commands, final zero)."""

    def __init__(self, node_name: str = "attacker", **node_kw: Any) -> None:
        super().__init__(node_name, PARAMS, **node_kw)
        p = self.p
        self.cfg = load_node_config(p["config"], p["scenario"])
        self.params = AttackerParams.from_config(self.cfg.attacker)
        self.controller = self.heading_controller()
        self.own: PlanarPose | None = None
        self.own_vel = self.velocity_estimator()
        self.defenders: dict[int, PlanarPose] = {}
        log = self.get_logger()
        self._dec_pose = self.pose_decoder("pose")
        tmpl = p["pose_topic_template"]
        self.create_subscription(PoseStamped, pose_topic(p["robot"], tmpl), self._on_own, POSE_QOS)
        for j in range(p["team_size"]):
            self.create_subscription(PoseStamped, pose_topic(f"{p['defender_prefix']}{j}", tmpl),
                                     functools.partial(self._on_defender, j), POSE_QOS)
        self.open_commands(p["robot"])
        self.open_health(p["robot"], "attacker",
                         others=[f"{p['defender_prefix']}{j}" for j in range(p["team_size"])])
        self._used_stamp = -math.inf  # own pose stamp of the last tick
        self.start_ticks()
        log.info(f"attacker {p['robot']} vs {p['team_size']} defenders, k_ap {self.params.k_ap:g}")

    def _on_own(self, msg: PoseStamped) -> None:
        pose = self._dec_pose(msg)
        if pose is not None:
            self.own = pose
            self.health_of_pose(pose)
            self.own_vel.update(pose.stamp, [pose.x, pose.y])
            self._tick_if_frame_complete()

    def _on_defender(self, j: int, msg: PoseStamped) -> None:
        pose = self._dec_pose(msg)
        if pose is not None:
            self.defenders[j] = pose
            self.health_of_pose(pose, f"{self.p['defender_prefix']}{j}")
            self._tick_if_frame_complete()

    def _tick_if_frame_complete(self) -> None:
        """A due tick runs once the own pose and every defender's pose (of those heard from) are newer than
        at the last tick: a whole mocap frame is in, whichever body came first."""
        own = self.own
        if own is None or own.stamp <= self._used_stamp:
            return
        now = self.now()
        fresh = [d.stamp for d in self.defenders.values() if self.fresh(d, now)]
        if not fresh or not all(self.schedule.same_frame(s, own.stamp) for s in fresh):
            return  # some defender's pose of this frame is still to come
        self.tick_if_due(own.stamp, now)

    def _on_tick(self) -> None:
        now = self.now()
        self._used_stamp = self.own.stamp if self.own is not None else -math.inf
        own = self.own
        if not self.fresh(own, now):  # also far in the future: clocks out of sync
            self.warn.warn("own", "no fresh own pose: zero command")
            self.publish_command(0.0, 0.0)
            return
        assert own is not None
        fresh = [(d.x, d.y) for d in self.defenders.values() if self.fresh(d, now)]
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
