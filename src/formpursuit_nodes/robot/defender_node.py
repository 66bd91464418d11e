"""One defender robot: mocap poses + neighbours' shape estimates in, ``cmd_vel`` + own estimate out.

At ``rate_hz`` (15 Hz; by default as soon as the own and the attacker's pose of a new mocap frame are in,
``formpursuit.robot.agent.TickScheduler``) the node runs ``formpursuit.robot.agent.DefenderAgent.tick`` on
its own pose and velocity estimate, the attacker's state and the latest estimates of the neighbours (senders
within ``r_com`` only, ids outside the team dropped), converts the tracking law's desired velocity to
``(v, omega)`` with ``formpursuit.world.unicycle.HeadingController`` and publishes the command and its new
``theta_i``.

Safety: a stale own or attacker pose (older than ``stale_timeout``, or stamped that far in the future: the
clocks disagree), a missing attacker, an episode not yet
started (``wait_for_start``) or already finished gives a zero command; SIGINT/SIGTERM publish a final zero
command before the node exits.  A tick or callback that raises gives a zero command and a throttled error,
and the node keeps running.

Trust (docs/security.md): with ``keys_dir`` every teammate's estimate and the episode status must carry a
valid code of its sender, a new counter and a stamp within the freshness window (``future_tolerance``
0.2 s ahead, ``neighbour_timeout`` behind); poses stamped beyond ``future_tolerance`` are dropped too.
Every accepted estimate must be physically possible (``formpursuit.robot.trust.PeerBounds``, against the
sender's own mocap pose with ``check_peer_mocap``); eq. 3 is W-MSR-trimmed (``trim_f``) and bounded.
Drops by reason and clock offsets per sender are ``self.trust`` (logged at exit).  Live membership
(``membership``): a teammate silent for ``membership_timeout`` leaves the team and the formation re-forms
with one slot fewer (``formpursuit.robot.membership``); it re-joins when heard again.

Run: ``python -m formpursuit_nodes.robot.defender_node --ros-args --params-file config/ros_defender.yaml -p
id:=0``.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from formpursuit.policies.adversary import adversarial_estimate
from formpursuit.policies.base import Policy
from formpursuit.policies.commanded import CommandedRatePolicy
from formpursuit.robot.agent import DefenderAgent, initial_guess
from formpursuit.robot.membership import Membership
from formpursuit.robot.trust import NeighbourTable, PeerBounds
from formpursuit.security.auth import Freshness, Verifier
from formpursuit_msgs_py.decoding import SafeDecoder, ThrottledWarner
from formpursuit_msgs_py.poses import PlanarPose, decode_pose
from formpursuit_msgs_py.qos import POSE_QOS, SHAPE_ESTIMATE_QOS, SHAPE_RATE_COMMAND_QOS
from formpursuit_msgs_py.shape_rates import decode_shape_rates
from formpursuit_msgs_py.shapes import SignedShape, decode_shape_any, encode_shape_estimate_v2
from formpursuit_msgs_py.topics import shape_estimate_topic, shape_rate_command_topic
from formpursuit_nodes.kit.auth import auth_param_specs, signer_for
from formpursuit_nodes.kit.config import build_policy, load_node_config
from formpursuit_nodes.kit.params import ParamSpec
from formpursuit_nodes.kit.poses import mocap_bodies, mocap_pose_topic, pose_param_specs
from formpursuit_nodes.kit.spin import run_nodes
from formpursuit_nodes.robot.robot_node import RobotNode, health_param_specs, safety_param_specs

PARAMS: list[ParamSpec] = [
    ParamSpec("id", 0, "this defender's id = its formation slot (0..team_size-1)", 0, 1023),
    ParamSpec("team_size", 6, "number of defenders n in the formation F(theta, n)", 1, 1024),
    ParamSpec("robot_prefix", "d", "robot names are <robot_prefix><id> (single ROS name token)"),
    ParamSpec("attacker_robot", "a", "robot name of the attacker (its mocap body)"),
    ParamSpec("config", "", "formpursuit YAML merged over the scenario (empty: none)"),
    ParamSpec("scenario", "paper", "formpursuit scenario name (config/scenarios)"),
    ParamSpec("policy", "schedule", "shape policy: a registry name (schedule, static_arc, ...), 'actor', or "
              "'commander' (the latest shape-rate command of the shape commander)"),
    ParamSpec("command_timeout", 1.0, "policy 'commander': a rate command older than this counts as zero [s]",
              0.01, 60.0),
    ParamSpec("weights", "", "exported actor .npz for policy 'actor'"),
    ParamSpec("seed", 0, "seed of the policy's random generator", 0, 2**31 - 1),
    ParamSpec("rate_hz", 15.0, "tick rate [Hz]; theta integrates over 1/rate_hz per tick", 1.0, 200.0),
    ParamSpec("stale_timeout", 0.5, "a pose older than this (or stamped this far ahead) gives a zero command "
              "[s]", 0.01, 10.0),
    ParamSpec("neighbour_timeout", 0.5, "neighbour estimates older than this are ignored [s]", 0.01, 10.0),
    ParamSpec("velocity_tau", 0.05, "smoothing time constant of the velocity estimate [s]", 0.0, 2.0),
    ParamSpec("stamped_cmd", True, "publish TwistStamped (true, TurtleBot3 on Jazzy) or Twist (false)"),
    ParamSpec("v_max", 2.0, "forward speed limit of the base [m/s]", 0.0, 10.0),
    ParamSpec("omega_max", 4.0, "turn-rate limit of the base [rad/s]", 0.0, 20.0),
    ParamSpec("k_w", 4.0, "heading gain of the unicycle conversion [1/s]", 0.01, 100.0),
    ParamSpec("allow_reverse", False, "drive backward toward a target behind the robot"),
    ParamSpec("wait_for_start", True, "hold still until the episode status says 'running'"),
    ParamSpec("tick_on_pose", True, "run a due tick as soon as the own and the attacker's pose of a new "
              "mocap frame are in (latency = compute time); the timer then only covers missing poses. "
              "false: ticks on the timer alone"),
    ParamSpec("debug_timing", False, "log tick periods, compute times and pose-to-command latencies at exit"),
    ParamSpec("trim_f", 1, "W-MSR F: per shape component the F largest and F smallest neighbour values are "
              "left out of eq. 3, so one misbehaving teammate cannot steer the estimate (0: plain eq. 3)",
              0, 64),
    ParamSpec("peer_margin", -1.0, "a teammate's centre and position must lie within the field plus this "
              "margin [m] (negative: a quarter of the field's smaller side)", -1.0, 1e3),
    ParamSpec("check_peer_mocap", True, "drop a teammate's estimate whose position disagrees with its own "
              "mocap pose (subscribes to the teammates' poses)"),
    ParamSpec("mocap_tolerance", 0.5, "largest distance of a teammate's broadcast position from its mocap "
              "pose, plus its top speed times their time apart [m]", 0.0, 100.0),
    ParamSpec("membership", True, "live membership: a teammate silent for membership_timeout leaves the "
              "team and the others re-form with fewer slots (rank among the alive ids); it re-joins "
              "when heard again"),
    ParamSpec("membership_timeout", 1.0, "silence after which a teammate leaves the team [s]", 0.05, 60.0),
    ParamSpec("rejoin_s", 0.5, "a returning teammate re-joins after being heard this long [s]", 0.0, 60.0),
    ParamSpec("adversary", "", "fault experiments only: 'away' makes this defender broadcast (signed) the "
              "most harmful possible estimate and drive by it (policies.adversary); empty: honest"),
    ParamSpec("pose_input_template", "", "template of the pose topics this node reads (empty: "
              "pose_topic_template); the fault relay's prefix goes here"),
    ParamSpec("shape_input_template", "", "template of the teammates' shape topics this node reads (empty: "
              "shape_topic_template)"),
    *auth_param_specs(),
    ParamSpec("initial_theta", Parameter.Type.DOUBLE_ARRAY, "initial estimate [p_cx, p_cy, phi, zeta, beta] "
              "(unset: centred on the robot, facing the attacker)"),
    *pose_param_specs(),
    *safety_param_specs(),
    *health_param_specs(),
]


class DefenderNode(RobotNode):
    """Wires the subscriptions, publishers and the tick around one ``DefenderAgent`` (the life cycle:
    clock, episode status, fresh poses, commands, final zero, is ``RobotNode``'s)."""

    def __init__(self, node_name: str = "defender", **node_kw: Any) -> None:
        """``node_kw`` goes to ``rclpy.node.Node`` (``namespace``, ``cli_args`` of a node hosted with
        others in one process)."""
        super().__init__(node_name, PARAMS, **node_kw)
        p = self.p
        self.id: int = p["id"]
        self.n: int = p["team_size"]
        if not 0 <= self.id < self.n:
            raise ValueError(f"id {self.id} is not a slot of a team of {self.n}")
        self.robot = f"{p['robot_prefix']}{self.id}"
        self.cfg = load_node_config(p["config"], p["scenario"])
        problems = self.cfg.robot_settings_problems(p["rate_hz"], p["v_max"])
        if problems:
            raise ValueError(
                f"the node parameters disagree with the configuration {p['config'] or '(the paper field)'}: "
                + "; ".join(problems) + ". Give the node parameters that go with it (rate_hz = 1 / world.dt, "
                "v_max = defender.u_max / defender.drag; formpursuit-launch sets both from the "
                "configuration)")
        self.commanded: CommandedRatePolicy | None = None
        if p["policy"] == "commander":
            self.commanded = CommandedRatePolicy(timeout_s=p["command_timeout"])
            self.policy: Policy = self.commanded
        else:
            self.policy = build_policy(p["policy"], self.cfg, p["weights"], warn=self.get_logger().warning)
        self.rng = np.random.default_rng(p["seed"])
        self.dt = 1.0 / p["rate_hz"]
        self.controller = self.heading_controller()
        theta0 = p["initial_theta"]
        if theta0 is not None and len(theta0) != 5:
            raise ValueError(f"initial_theta must have 5 numbers, got {list(theta0)}")
        self.theta0 = None if theta0 is None else np.asarray(theta0, dtype=np.float64)
        self.agent: DefenderAgent | None = None
        self.own: PlanarPose | None = None
        self.attacker: PlanarPose | None = None
        self.own_vel = self.velocity_estimator()
        self.att_vel = self.velocity_estimator()
        self.neighbours = NeighbourTable()
        """Accepted teammates' broadcasts (authenticated when ``keys_dir`` is set, within bounds)."""
        self.signer = signer_for(self.keyring, p, self.robot)
        margin = None if p["peer_margin"] < 0 else p["peer_margin"]
        self.bounds = PeerBounds.from_config(self.cfg, margin=margin, mocap_tolerance=p["mocap_tolerance"])
        window = Freshness(p["neighbour_timeout"], p["future_tolerance"])
        self._shape_verifier = Verifier(self.keyring, window, self.trust)
        self._peer_mocap: dict[int, tuple[float, float, float]] = {}
        if p["adversary"] not in ("", "away"):
            raise ValueError(f"adversary must be '' or 'away', got {p['adversary']!r}")
        self.membership = Membership(range(self.n), self.id, p["membership_timeout"], p["rejoin_s"])
        """Who is in the team as this defender sees it (``membership``)."""
        self._drop_warn = ThrottledWarner(self.get_logger(), 5.0)
        self.ticks = 0
        self.last_line = False  # the latest tick left the slot for the last line
        self.last_line_ticks = 0
        self.timing: dict[str, list[float]] | None = (
            {"tick_wall": [], "compute": [], "latency": []} if p["debug_timing"] else None)
        log = self.get_logger()
        self._dec_own = self.pose_decoder(f"pose of {self.robot}")
        self._dec_att = self.pose_decoder("attacker pose")
        team = [j for j in range(self.n) if j != self.id]
        self._dec_shape: SafeDecoder[Float64MultiArray, SignedShape] = SafeDecoder(
            lambda m: decode_shape_any(m, known_ids=team), log,
                                      what="shape estimate", counters=self.trust)
        self.count_rejections("shape_estimate", self._dec_shape)
        self.open_health(self.robot, "defender", neighbours=[f"{p['robot_prefix']}{j}" for j in team],
                         others=[p["attacker_robot"]])

        tmpl = p["pose_input_template"] or p["pose_topic_template"]
        shape_in = p["shape_input_template"] or p["shape_topic_template"]
        guard = self._guarded
        bodies = mocap_bodies(p["mocap_bodies"])

        def pose_topic(robot: str, template: str) -> str:
            return mocap_pose_topic(robot, template, bodies)

        self.create_subscription(PoseStamped, pose_topic(self.robot, tmpl), guard(self._on_own_pose),
                                 POSE_QOS)
        self.create_subscription(PoseStamped, pose_topic(p["attacker_robot"], tmpl),
                                 guard(self._on_attacker_pose), POSE_QOS)
        for j in team:
            topic = shape_estimate_topic(f"{p['robot_prefix']}{j}", shape_in)
            self.create_subscription(Float64MultiArray, topic, guard(self._on_shape), SHAPE_ESTIMATE_QOS)
            if p["check_peer_mocap"]:
                self.create_subscription(PoseStamped, pose_topic(f"{p['robot_prefix']}{j}", tmpl),
                                         guard(self._peer_pose_callback(j)), POSE_QOS)
        if self.commanded is not None:
            self._dec_rates = SafeDecoder(decode_shape_rates, log, what="shape-rate command",
                                          counters=self.trust)
            self.count_rejections("shape_rate_command", self._dec_rates)
            for topic in (shape_rate_command_topic(), shape_rate_command_topic(self.robot)):
                self.create_subscription(Float64MultiArray, topic, guard(self._on_rates),
                                         SHAPE_RATE_COMMAND_QOS)
        self.open_commands(self.robot)
        self.shape_pub = self.create_publisher(
            Float64MultiArray, shape_estimate_topic(self.robot, p["shape_topic_template"]), SHAPE_ESTIMATE_QOS
        )
        self._used_stamps = (-math.inf, -math.inf)  # own and attacker pose stamps of the last tick
        self.start_ticks()
        log.info(f"defender {self.robot} (slot {self.id} of {self.n}), policy {p['policy']}, "
                 f"{p['rate_hz']:g} Hz, limits v {p['v_max']:g} m/s omega {p['omega_max']:g} rad/s")

    # -- callbacks ------------------------------------------------------------------------------------
    def _on_own_pose(self, msg: PoseStamped) -> None:
        pose = self._dec_own(msg)
        if pose is None:
            return
        self.own = pose
        self.health_of_pose(pose)
        self.own_vel.update(pose.stamp, [pose.x, pose.y])
        self._tick_if_frame_complete()

    def _on_attacker_pose(self, msg: PoseStamped) -> None:
        pose = self._dec_att(msg)
        if pose is not None:
            self.attacker = pose
            self.health_of_pose(pose, self.p["attacker_robot"])
            self.att_vel.update(pose.stamp, [pose.x, pose.y])
            self._tick_if_frame_complete()

    def _tick_if_frame_complete(self) -> None:
        """``tick_on_pose``: once the own and the attacker's pose of one new mocap frame are both in (newer
        than at the last tick, and stamped together), a due tick runs at once, whichever came first."""
        own, att = self.own, self.attacker
        if own is None or att is None:
            return
        if own.stamp <= self._used_stamps[0] or att.stamp <= self._used_stamps[1]:
            return
        if not self.schedule.same_frame(own.stamp, att.stamp):  # the other body's pose of this frame is due
            return
        self.tick_if_due(max(own.stamp, att.stamp))

    def _peer_pose_callback(self, j: int) -> Callable[[PoseStamped], None]:
        def on_peer_pose(msg: PoseStamped) -> None:
            self._on_peer_pose(j, msg)

        return on_peer_pose

    def _on_peer_pose(self, j: int, msg: PoseStamped) -> None:
        """A teammate's mocap pose: what its broadcast position is checked against."""
        try:
            pose = decode_pose(msg, expected_frame_id=self.p["frame_id"] or None)
        except ValueError:
            return  # counted by that teammate's own node; here it only means no check
        if self.fresh(pose, self.now()):
            self._peer_mocap[j] = (pose.stamp, pose.x, pose.y)

    def _on_shape(self, msg: Float64MultiArray) -> None:
        signed = self._dec_shape(msg)
        if signed is None:
            return
        est = signed.estimate
        sender = f"{self.p['robot_prefix']}{est.sender_id}"
        now = self.now()
        why = signed.verify(self._shape_verifier, sender, now)
        if why is None:
            seen = self._peer_mocap.get(est.sender_id)
            if seen is not None and not self.fresh(PlanarPose(seen[0], seen[1], seen[2], 0.0), now):
                seen = None
            mocap = None if seen is None else seen[1:]
            dt = 0.0 if seen is None else seen[0] - est.stamp
            why = self.bounds.check(est.position, est.theta, mocap, dt)
            if why is not None:
                self.trust.drop(why, sender)
        if why is not None:
            self._drop_warn.warn(why.value, f"dropped shape estimate of {sender}: {why.value}")
            return
        if self.health is not None:
            self.health.neighbour(sender, est.stamp, now)
        self.neighbours.offer(est.sender_id, est.stamp, est.position, est.theta)
        self.membership.heard(est.sender_id, now)

    def on_episode_start(self) -> None:
        self.membership.start(self.now())

    def _reform(self, now: float) -> None:
        """Live membership: the formation's size and this defender's slot from the team it sees now."""
        assert self.agent is not None
        self.membership.start(now)  # wait_for_start false: the first tick starts the grace period
        view = self.membership.view(now)
        if (view.n, view.slot) != (self.agent.n, self.agent.slot):
            self.get_logger().info(f"team re-formed: members {list(view.members)}, n = {view.n}, "
                                   f"slot {view.slot}")
            self.agent.n, self.agent.slot = view.n, view.slot

    def _on_rates(self, msg: Float64MultiArray) -> None:
        rates = self._dec_rates(msg)
        if rates is not None and self.commanded is not None:
            self.commanded.receive(self.now(), rates)

    # -- the tick -------------------------------------------------------------------------------------
    def on_exit(self) -> None:
        self.get_logger().info(f"trust {json.dumps(self.trust.snapshot(), sort_keys=True)} "
                               f"tick_errors {self.tick_errors} ticks {self.ticks}")
        summary = self.timing_summary()
        if summary:
            self.get_logger().info(f"timing {summary}")

    def _on_tick(self) -> None:
        own, att = self.own, self.attacker
        self._used_stamps = (own.stamp if own else -math.inf, att.stamp if att else -math.inf)
        if self.timing is None:
            self._tick()
            return
        t0 = time.perf_counter()
        self.timing["tick_wall"].append(time.monotonic())
        moved = self._tick()
        if moved is not None:
            self.timing["compute"].append(time.perf_counter() - t0)
            self.timing["latency"].append(moved)

    def timing_summary(self) -> str | None:
        """``debug_timing``: JSON of tick periods, compute times and pose-stamp-to-command latencies [s]."""
        if self.timing is None:
            return None

        def stats(values: Sequence[float]) -> dict[str, float]:
            if len(values) == 0:
                return {"n": 0}
            arr = np.asarray(values)
            return {"n": int(arr.size), "p50": float(np.percentile(arr, 50)),
                    "p99": float(np.percentile(arr, 99)), "max": float(arr.max())}

        ticks = self.timing["tick_wall"]
        span = ticks[-1] - ticks[0] if len(ticks) > 1 else 0.0
        return json.dumps({"robot": self.robot, "rate_hz": (len(ticks) - 1) / span if span > 0 else 0.0,
                           "period": stats(np.diff(ticks).tolist()), "compute": stats(self.timing["compute"]),
                           "latency": stats(self.timing["latency"])})

    def _tick(self) -> float | None:
        """One tick; returns the own pose's age at the command [s] when the policy drove the command."""
        now = self.now()
        own, att = self.own, self.attacker
        if not self.fresh(own, now):
            self.warn.warn("own", f"no fresh pose of {self.robot}: zero command")
            self.publish_command(0.0, 0.0)
            return None
        assert own is not None
        pos = np.array([own.x, own.y])
        if not self.fresh(att, now):
            self.warn.warn("attacker", "no fresh attacker pose: zero command")
            self.publish_command(0.0, 0.0)
            self._broadcast(now, pos)
            return None
        assert att is not None
        if self.agent is None:
            theta0 = self.theta0 if self.theta0 is not None else initial_guess(pos, [att.x, att.y], self.cfg)
            self.agent = DefenderAgent(self.cfg, self.n, self.id, self.policy, theta0,
                                       trim_f=self.p["trim_f"], bound_negotiation=True)
            self.agent.reset(self.rng)
        if not self.started or self.finished:
            self.publish_command(0.0, 0.0)
            self._broadcast(now, pos)
            return None
        timeout = self.p["neighbour_timeout"]
        nbs = [(b.position, b.theta) for b in self.neighbours.recent(now, timeout)]
        s_a = np.concatenate([[att.x, att.y], self.att_vel.velocity])
        if self.commanded is not None:
            self.commanded.refresh(now)
        if self.p["membership"]:
            self._reform(now)
        res = self.agent.tick(pos, self.own_vel.velocity, s_a, nbs, self.dt, self.rng)
        self.last_line = res.last_line and not self.p["adversary"]
        self.last_line_ticks += int(self.last_line)
        v_des = res.v_cmd
        if self.p["adversary"]:  # the fault experiments' liar drives to its lie
            v_des = self.agent.track(adversarial_estimate([att.x, att.y], self.cfg), pos)
        v, omega = self.controller.command(v_des, own.yaw)
        self.publish_command(v, omega)
        latency = self.now() - own.stamp  # the pose's stamp to the command it caused
        self._broadcast(now, pos)
        self.ticks += 1
        return latency

    def health_values(self) -> list[tuple[str, str]]:
        return [("last_line", str(int(self.last_line))), ("last_line_ticks", str(self.last_line_ticks))]

    def _broadcast(self, now: float, pos: np.ndarray) -> None:
        if self.agent is not None:
            theta = self.agent.theta
        elif self.theta0 is not None:
            theta = self.theta0
        else:
            return
        self.shape_pub.publish(encode_shape_estimate_v2(self.id, now, pos, theta, self.signer))


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [DefenderNode()], args)


if __name__ == "__main__":
    raise SystemExit(main())
