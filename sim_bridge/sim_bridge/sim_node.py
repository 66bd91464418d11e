"""Simulator node standing in for motion capture and TurtleBot3 bases.

Integrates one unicycle base per robot (``formpursuit.unicycle.integrate_pose``, exact arcs) from each
robot's ``cmd_vel`` (clamped to the base's limits; a command older than ``cmd_timeout`` counts as zero),
publishes every robot's pose as ``geometry_msgs/PoseStamped`` on the mocap topic with the vrpn_mocap QoS
(``POSE_QOS``) at ``pose_rate``, optionally ``/clock``, decides capture (``r_cap``), breach (``rho_p``) and
timeout, and publishes the episode status (transient local).  Pose noise, delay and loss can be switched on
for tests.

Initial positions come from ``formpursuit.sim.initial_state`` for episode ``episode`` of ``seed``, so a run
starts where the batched simulator's episode starts (defenders face the attacker, the attacker faces the
protected disk).  The episode starts once every robot has sent a command (its node is up), plus
``start_delay``; time runs at wall-clock speed.
"""

from __future__ import annotations

import functools
import math
import time
from collections import deque
from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from formpursuit.sim import episode_rngs, initial_state
from formpursuit.unicycle import Pose2D, UnicycleLimits, clamp_command, integrate_pose
from formpursuit_msgs_py import (
    CLOCK_QOS,
    CLOCK_TOPIC,
    COMMAND_QOS,
    EPISODE_STATUS_TOPIC,
    POSE_QOS,
    STATUS_QOS,
    EpisodeState,
    SafeDecoder,
    command_topic,
    decode_command,
    encode_clock,
    encode_pose,
    encode_status,
    pose_topic,
)
from formpursuit_nodes.common import (
    ParamSpec,
    RecorderGate,
    declare_all,
    episode_param_specs,
    load_node_config,
    pose_param_specs,
    run_nodes,
)
from formpursuit_nodes.referee import Referee

PARAMS: list[ParamSpec] = [
    ParamSpec("robot_prefix", "d", "defender robot names are <robot_prefix><id>"),
    ParamSpec("n_defenders", 6, "number of defenders", 1, 1024),
    ParamSpec("attacker_robot", "a", "robot name of the attacker"),
    ParamSpec("config", "", "formpursuit YAML merged over the scenario (empty: none)"),
    ParamSpec("scenario", "paper", "formpursuit scenario name"),
    ParamSpec("seed", 0, "seed of the initial state (as the batched simulator's --seed)", 0, 2**31 - 1),
    ParamSpec("episode", 0, "episode index within the seed", 0, 2**31 - 1),
    ParamSpec("physics_rate", 60.0, "integration rate [Hz]", 1.0, 1000.0),
    ParamSpec("pose_rate", 30.0, "mocap pose rate [Hz]", 1.0, 1000.0),
    ParamSpec("publish_clock", False, "publish /clock; stamps then use simulation time"),
    ParamSpec("defender_v_max", 2.0, "defender base speed limit [m/s] (TurtleBot3 Burger: 0.22)", 0.0, 10.0),
    ParamSpec("defender_omega_max", 4.0, "defender turn-rate limit [rad/s] (Burger: 2.84)", 0.0, 20.0),
    ParamSpec("attacker_v_max", 2.5, "attacker base speed limit [m/s]", 0.0, 10.0),
    ParamSpec("attacker_omega_max", 6.0, "attacker turn-rate limit [rad/s]", 0.0, 20.0),
    ParamSpec("cmd_timeout", 0.5, "a command older than this counts as zero [s]", 0.01, 10.0),
    ParamSpec("stamped_cmd", True, "subscribe TwistStamped (true) or Twist (false)"),
    ParamSpec("pose_noise_std", 0.0, "std of Gaussian noise on published x, y [m]", 0.0, 10.0),
    ParamSpec("pose_delay", 0.0, "delay of published poses [s]", 0.0, 5.0),
    ParamSpec("pose_drop_prob", 0.0, "probability that a pose message is dropped", 0.0, 1.0),
    ParamSpec("noise_seed", 0, "seed of the noise and loss generator", 0, 2**31 - 1),
    ParamSpec("start_delay", 1.0, "wait after every robot is up before starting [s]", 0.0, 60.0),
    ParamSpec("ready_timeout", 60.0, "abort if not every robot is up after this long [s]", 1.0, 3600.0),
    *episode_param_specs(),
    *pose_param_specs(),
]


class SimNode(Node):
    def __init__(self, node_name: str = "sim_bridge") -> None:
        super().__init__(node_name)
        p = declare_all(self, PARAMS)
        self.p = p
        self.cfg = load_node_config(p["config"], p["scenario"])
        n = p["n_defenders"]
        self.names = [f"{p['robot_prefix']}{i}" for i in range(n)] + [p["attacker_robot"]]
        self.n = n
        s0 = initial_state(self.cfg, n, episode_rngs(p["seed"], 1, offset=p["episode"]))
        dp, ap = s0.defender_pos[0], s0.attacker_pos[0]
        self.poses = [Pose2D(float(x), float(y), math.atan2(ap[1] - y, ap[0] - x)) for x, y in dp]
        self.poses.append(Pose2D(float(ap[0]), float(ap[1]), math.atan2(-ap[1], -ap[0])))
        self.limits = [UnicycleLimits(p["defender_v_max"], p["defender_omega_max"])] * n
        self.limits.append(UnicycleLimits(p["attacker_v_max"], p["attacker_omega_max"]))
        self.cmds: list[tuple[float, float, float]] = [(0.0, 0.0, -math.inf)] * (n + 1)  # v, omega, t_recv
        self.seen = [False] * (n + 1)
        self.recorder = RecorderGate(self, p["wait_for_recorder"])
        self.rng = np.random.default_rng(p["noise_seed"])
        self.timeout = p["episode_timeout"] or self.cfg.world.timeout_s
        self.sim_time = 0.0
        self.t_created = time.monotonic()
        self.t_ready: float | None = None
        self._last_phys = time.monotonic()
        self._delayed: deque[tuple[float, int, PoseStamped]] = deque()
        log = self.get_logger()
        self.status_pub = self.create_publisher(String, EPISODE_STATUS_TOPIC, STATUS_QOS)
        self.referee = Referee(
            self.cfg.world, self.timeout, self.names[:-1], p["episode"],
            publish=lambda st: self.status_pub.publish(encode_status(st)), stamp=self._stamp,
            log=lambda text: log.info(text), result_file=p["result_file"],
            result_extra=lambda: {"seed": p["seed"], "attacker_pose": list(self.poses[-1]),
                                  "defender_poses": [list(q) for q in self.poses[:-1]]})
        cmd_type = TwistStamped if p["stamped_cmd"] else Twist
        self._dec_cmd = SafeDecoder(decode_command, log, what="cmd_vel")
        self.pose_pubs = []
        for k, name in enumerate(self.names):
            self.create_subscription(cmd_type, command_topic(name, p["command_topic_template"]),
                                     functools.partial(self._on_cmd, k), COMMAND_QOS)
            topic = pose_topic(name, p["pose_topic_template"])
            self.pose_pubs.append(self.create_publisher(PoseStamped, topic, POSE_QOS))
        self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS) if p["publish_clock"] else None
        self.create_timer(1.0 / p["physics_rate"], self._on_physics)
        self.create_timer(1.0 / p["pose_rate"], self._on_pose_timer)
        log.info(f"simulating {n} defenders + attacker, seed {p['seed']} episode {p['episode']}, "
                 f"attacker at ({ap[0]:.2f}, {ap[1]:.2f}), timeout {self.timeout:g} s")

    # -- time -----------------------------------------------------------------------------------------
    def _stamp(self) -> float:
        """Stamp of published messages: simulation time with ``/clock``, else this node's ROS clock."""
        if self.clock_pub is not None:
            return self.sim_time
        return self.get_clock().now().nanoseconds * 1e-9

    # -- inputs ---------------------------------------------------------------------------------------

    def _on_cmd(self, k: int, msg: TwistStamped | Twist) -> None:
        cmd = self._dec_cmd(msg)
        if cmd is None:
            return
        self.seen[k] = True
        if self.referee.running:
            v, omega = clamp_command(cmd.v, cmd.omega, self.limits[k])
            self.cmds[k] = (v, omega, time.monotonic())

    # -- physics --------------------------------------------------------------------------------------
    def _on_physics(self) -> None:
        now = time.monotonic()
        h_nominal = 1.0 / self.p["physics_rate"]
        h = h_nominal if self.clock_pub is not None else min(max(now - self._last_phys, 0.0), 0.1)
        self._last_phys = now
        self.sim_time += h
        if self.clock_pub is not None:
            self.clock_pub.publish(encode_clock(self.sim_time))
        if self.referee.state is None:
            self._maybe_start(now)
            return
        if not self.referee.running:
            return
        stale = self.p["cmd_timeout"]
        for k, (v, omega, t_recv) in enumerate(self.cmds):
            if now - t_recv > stale:
                v, omega = 0.0, 0.0
            self.poses[k] = integrate_pose(self.poses[k], v, omega, h)
        if self.cfg.world.walls:
            hx, hy = self.cfg.world.field_x / 2, self.cfg.world.field_y / 2
            self.poses = [Pose2D(min(hx, max(-hx, q.x)), min(hy, max(-hy, q.y)), q.yaw) for q in self.poses]
        self.referee.t_episode += h
        self.referee.decide([[q.x, q.y] for q in self.poses[:-1]], [self.poses[-1].x, self.poses[-1].y])

    def _maybe_start(self, now: float) -> None:
        if self.t_ready is None:
            if all(self.seen) and self.recorder.ready:
                self.t_ready = now
                self.get_logger().info("every robot is up")
            elif now - self.t_created > self.p["ready_timeout"]:
                missing = [nm for nm, s in zip(self.names, self.seen, strict=True) if not s]
                missing += [] if self.recorder.ready else ["the recorder"]
                self.referee.end(EpisodeState.ABORTED, f"robots never came up: {', '.join(missing)}")
            return
        if now - self.t_ready >= self.p["start_delay"]:
            self.referee.start()

    def on_stop(self, reason: str) -> None:
        self.referee.abort(f"stopped by {reason}")

    def done(self) -> bool:
        return bool(self.p["exit_on_end"]) and self.referee.done(self.p["linger"])

    # -- mocap ----------------------------------------------------------------------------------------
    def _on_pose_timer(self) -> None:
        stamp = self._stamp()
        now = time.monotonic()
        noise, drop, delay = self.p["pose_noise_std"], self.p["pose_drop_prob"], self.p["pose_delay"]
        # the attacker's pose first: a defender's frame (own + attacker) is complete on its own pose, so each
        # defender can tick while the later poses are still going out
        for k in (len(self.poses) - 1, *range(len(self.poses) - 1)):
            q = self.poses[k]
            if drop > 0 and self.rng.uniform() < drop:
                continue
            x, y = q.x, q.y
            if noise > 0:
                x, y = x + self.rng.normal() * noise, y + self.rng.normal() * noise
            msg = encode_pose(stamp, x, y, q.yaw, frame_id=self.p["frame_id"] or "world")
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
