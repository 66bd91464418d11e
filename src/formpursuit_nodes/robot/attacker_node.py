"""The attacker robot: its strategy (``formpursuit.world.strategy``; eq. 1 by default) from mocap poses, as a
unicycle.

At ``rate_hz`` (by default on the own pose that makes a tick due) the node takes its own pose and velocity
estimate and every fresh defender's pose and velocity estimate, calls the same strategy object the batched
simulator uses with a batch of one (``cfg.attacker.strategy``, or the ``strategy`` parameter: a registered
name, ``module:Class`` or ``file.py:Class``), and steers its base toward the velocity the damped double
integrator relaxes to, ``u_a / C_a`` (at most ``v_a_max``), with
``formpursuit.world.unicycle.HeadingController``.  The strategy's memory starts when the episode does, with
the generator of episode ``episode`` of ``seed`` (the batched simulator's for the same episode).

Safety as for the defenders: a stale own pose, no fresh defender pose, an episode not started
(``wait_for_start``) or finished, or a strategy that fails or returns a non-finite input gives a zero
command; SIGINT/SIGTERM publish a final zero command.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped

from formpursuit.attackers.registry import attacker_rngs, make_strategy
from formpursuit.robot.agent import VelocityEstimator
from formpursuit.world.strategy import AttackerView, StrategyError, checked_input
from formpursuit_msgs_py.poses import PlanarPose
from formpursuit_msgs_py.qos import POSE_QOS
from formpursuit_nodes.kit.auth import auth_param_specs
from formpursuit_nodes.kit.config import load_node_config
from formpursuit_nodes.kit.params import ParamSpec
from formpursuit_nodes.kit.poses import mocap_bodies, mocap_pose_topic, pose_param_specs
from formpursuit_nodes.kit.spin import run_nodes
from formpursuit_nodes.robot.robot_node import RobotNode, health_param_specs, safety_param_specs

PARAMS: list[ParamSpec] = [
    ParamSpec("robot", "a", "this attacker's robot name (its mocap body)"),
    ParamSpec("defender_prefix", "d", "defender robot names are <defender_prefix><id>"),
    ParamSpec("team_size", 6, "number of defenders (ids 0..team_size-1)", 1, 1024),
    ParamSpec("config", "", "formpursuit YAML merged over the scenario (empty: none)"),
    ParamSpec("scenario", "paper", "formpursuit scenario name (config/scenarios)"),
    ParamSpec("strategy", "", "attacker strategy: a registered name, module:Class or file.py:Class (empty: "
              "the configuration's attacker.strategy with its attacker.params)"),
    ParamSpec("seed", 0, "seed of the strategy's random stream (the batched simulator's episode seed)",
              0, 2**31 - 1),
    ParamSpec("episode", 0, "episode index within the seed", 0, 2**31 - 1),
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
    """The attacker's strategy against the fresh defenders, around ``RobotNode``'s life cycle (clock,
    episode status, fresh poses, commands, final zero)."""

    def __init__(self, node_name: str = "attacker", **node_kw: Any) -> None:
        super().__init__(node_name, PARAMS, **node_kw)
        p = self.p
        self.cfg = load_node_config(p["config"], p["scenario"])
        spec = p["strategy"] or None
        self.strategy = make_strategy(self.cfg, spec, {} if spec else None)  # StrategyError: a clear exit
        self.strategy.begin(1, p["team_size"])
        self._t0: float | None = None
        if self.started:  # no start to wait for
            self._restart_strategy()
        self.def_vel: dict[int, VelocityEstimator] = {}
        self.controller = self.heading_controller()
        self.own: PlanarPose | None = None
        self.own_vel = self.velocity_estimator()
        self.defenders: dict[int, PlanarPose] = {}
        log = self.get_logger()
        self._dec_pose = self.pose_decoder("pose")
        tmpl = p["pose_topic_template"]
        bodies = mocap_bodies(p["mocap_bodies"])
        self.create_subscription(PoseStamped, mocap_pose_topic(p["robot"], tmpl, bodies),
                                 self._guarded(self._on_own), POSE_QOS)
        for j in range(p["team_size"]):  # no input may end the node (a guarded callback logs and counts)
            topic = mocap_pose_topic(f"{p['defender_prefix']}{j}", tmpl, bodies)
            self.create_subscription(PoseStamped, topic,
                                     self._guarded(functools.partial(self._on_defender, j)), POSE_QOS)
        self.open_commands(p["robot"])
        self.open_health(p["robot"], "attacker",
                         others=[f"{p['defender_prefix']}{j}" for j in range(p["team_size"])])
        self._used_stamp = -math.inf  # own pose stamp of the last tick
        self.start_ticks()
        log.info(f"attacker {p['robot']} vs {p['team_size']} defenders, strategy {self.strategy.name}")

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
            self.def_vel.setdefault(j, self.velocity_estimator()).update(pose.stamp, [pose.x, pose.y])
            self._tick_if_frame_complete()

    def _restart_strategy(self) -> None:
        p = self.p
        self.strategy.restart([0], attacker_rngs(p["seed"], 1, p["episode"]))
        self._t0 = None  # the episode's time starts at the first tick that acts

    def on_episode_start(self) -> None:
        self._restart_strategy()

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
        ids = sorted(j for j, d in self.defenders.items() if self.fresh(d, now))
        if not ids or not self.started or self.finished:
            if not ids:
                self.warn.warn("defenders", "no fresh defender pose: zero command")
            self.publish_command(0.0, 0.0)
            return
        u = self.strategy_input(own, ids, now)
        if u is None:
            self.publish_command(0.0, 0.0)
            return
        v, omega = self.controller.command(u / self.cfg.attacker.drag, own.yaw)
        self.publish_command(v, omega)

    def strategy_input(self, own: PlanarPose, ids: list[int], now: float) -> np.ndarray | None:
        """The strategy's input ``[2]`` for this tick (a batch of one), or ``None`` (with a throttled
        warning) when it fails or returns a non-finite input."""
        if self._t0 is None:
            self._t0 = now
        view = AttackerView(
            position=np.array([[own.x, own.y]]),
            velocity=self.own_vel.velocity[None, :],
            defender_pos=np.array([[[self.defenders[j].x, self.defenders[j].y] for j in ids]]),
            defender_vel=np.array([[self.def_vel[j].velocity for j in ids]]),
            time_s=np.array([now - self._t0]),
            episode=np.zeros(1, dtype=np.int64),
        )
        try:
            u = checked_input(self.strategy.name, self.strategy.act(view), 1, self.cfg.attacker.u_max)
        except StrategyError as exc:
            self.warn.warn("strategy", f"{exc}: zero command")
            return None
        except Exception as exc:  # a user's strategy may fail in any way: the robot stops, the node lives
            self.warn.warn("strategy", f"attacker strategy {self.strategy.name!r} failed "
                                       f"({type(exc).__name__}: {exc}): zero command")
            return None
        out: np.ndarray = u[0]
        return out


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [AttackerNode()], args)


if __name__ == "__main__":
    raise SystemExit(main())
