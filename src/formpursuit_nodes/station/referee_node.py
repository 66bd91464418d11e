"""The referee of a real run: motion-capture poses in, the episode's status out.

With real robots (``formpursuit-launch --real``) no simulator decides the episode; this node does, from
the mocap poses (``/vrpn_mocap/<robot>/pose``) of every defender and the attacker, with the rule of the
batched simulator and the simulator node (``formpursuit.sim.referee.Referee``).  It announces the start
once every robot's pose is fresh, every robot's node is up (it has published on its ``cmd_vel``: the
nodes send zero commands while they wait) and every robot's health report on ``/diagnostics`` says it is
healthy (``wait_for_health``; ``formpursuit.monitor.health.TeamHealth``: a recent report from each robot,
none at ``ERROR``, every defender heard by its team-mates; until then it logs why every 2 s), plus
``start_delay`` (the robots hold still until then); judges capture (``r_cap``), breach (``rho_p``) and
timeout at ``rate_hz`` from the fresh poses; publishes the status (the robots stop at the end), writes the
outcome to ``result_file`` and exits ``linger`` s later.  The outcome also holds how close the bodies came
(every robot a disc of its role's radius in the configuration's ``bodies``, or its ``body_radii``) and how
often they touched, judged from the same poses (``formpursuit.sim.separation``: a contact begins at a gap
of ``contact_gap`` and ends once the gap is ``contact_release`` wider, so mocap noise does not count one
touch many times).

Run: ``python -m formpursuit_nodes.station.referee_node --ros-args -p team_size:=6 -p
config:=config/lab.yaml``.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Sequence

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rclpy.node import Node

from formpursuit.sim.referee import EpisodeState, Referee
from formpursuit.sim.separation import SeparationLog
from formpursuit_msgs_py.decoding import SafeDecoder, ThrottledWarner
from formpursuit_msgs_py.poses import PlanarPose, decode_pose
from formpursuit_msgs_py.qos import COMMAND_QOS, POSE_QOS
from formpursuit_msgs_py.topics import command_topic
from formpursuit_nodes.kit.auth import signing_param_specs, status_signer
from formpursuit_nodes.kit.clock import clock_seconds
from formpursuit_nodes.kit.config import load_node_config
from formpursuit_nodes.kit.health import HealthGate
from formpursuit_nodes.kit.judge import RecorderGate, episode_param_specs, status_announcer
from formpursuit_nodes.kit.params import ParamSpec, declare_all
from formpursuit_nodes.kit.poses import mocap_bodies, mocap_pose_topic, pose_is_fresh, pose_param_specs
from formpursuit_nodes.kit.roster import body_radii
from formpursuit_nodes.kit.spin import run_nodes

PARAMS: list[ParamSpec] = [
    ParamSpec("team_size", 6, "number of defenders (robots <robot_prefix>0..)", 1, 1024),
    ParamSpec("robot_prefix", "d", "defender robot names are <robot_prefix><id> (mocap bodies)"),
    ParamSpec("attacker_robot", "a", "robot name of the attacker (its mocap body)"),
    ParamSpec("config", "", "formpursuit YAML merged over the scenario (empty: none)"),
    ParamSpec("scenario", "paper", "formpursuit scenario name (r_cap, rho_p, timeout)"),
    ParamSpec("rate_hz", 30.0, "judging rate [Hz]", 1.0, 1000.0),
    ParamSpec("stale_timeout", 0.5, "a pose older than this is not judged [s]", 0.01, 10.0),
    ParamSpec("start_delay", 1.0, "wait after every robot is ready before starting [s]", 0.0, 60.0),
    ParamSpec("wait_for_commands", True, "a robot is ready once its node has published on its cmd_vel too"),
    ParamSpec("attacker_commands", True, "wait for the attacker's commands as well (false: a driver the "
              "referee does not hear, e.g. a human with a joystick)"),
    ParamSpec("stamped_cmd", True, "the robots' cmd_vel type: TwistStamped (true) or Twist (false)"),
    ParamSpec("ready_topic_template", "", "a robot's node is up once it published here (empty: on its "
              "cmd_vel); with a safety layer, the team's command topic (/{robot}/cmd_vel_team)"),
    ParamSpec("wait_for_health", True, "hold the start until every robot's /diagnostics report is healthy"),
    ParamSpec("health_report_age", 3.0, "a health report older than this counts as missing [s]", 0.1, 60.0),
    ParamSpec("ready_timeout", 120.0, "abort if not every pose is fresh after this long [s]", 1.0, 3600.0),
    ParamSpec("episode", 0, "episode number in the status messages", 0, 2**31 - 1),
    ParamSpec("body_radii", "", "robot=radius [m] pairs over the configuration's bodies section, e.g. "
              "d0=0.12,a=0 (empty: every robot its role's; a roster's radius fields say this)"),
    ParamSpec("contact_gap", 0.0, "a gap between two bodies (or a body and a wall) at or below this is a "
              "contact [m] (the poses' noise and the discs' fit to the robots are not corrected)", -0.1, 0.1),
    ParamSpec("contact_release", 0.01, "a contact ends once its gap exceeds contact_gap by this [m]",
              0.0, 1.0),
    *episode_param_specs(),
    *pose_param_specs(),
    *signing_param_specs("ref"),
]


_NUMBERS = re.compile(r"\d+\.\d+")
"""Decimal figures in a hold reason (an age: "last health report 1.3 s ago"; robot names have none): a
reason that differs only in them is the same reason, throttled; any other change is said at once."""


class RefereeNode(Node):
    def __init__(self, node_name: str = "referee") -> None:
        super().__init__(node_name)
        p = declare_all(self, PARAMS)
        self.p = p
        cfg = load_node_config(p["config"], p["scenario"])
        n = p["team_size"]
        self.names = [f"{p['robot_prefix']}{i}" for i in range(n)] + [p["attacker_robot"]]
        self.poses: list[PlanarPose | None] = [None] * (n + 1)
        log = self.get_logger()
        self.warn = ThrottledWarner(log, 2.0)
        frame = p["frame_id"] or None
        self._dec: SafeDecoder[PoseStamped, PlanarPose] = SafeDecoder(
            lambda m: decode_pose(m, expected_frame_id=frame), log, what="mocap pose")
        bodies = mocap_bodies(p["mocap_bodies"])
        for k, name in enumerate(self.names):
            self.create_subscription(PoseStamped, mocap_pose_topic(name, p["pose_topic_template"], bodies),
                                     functools.partial(self._on_pose, k), POSE_QOS)
        # which nodes are up: the first message on each cmd_vel (the attacker's only if asked)
        self.commanded = [not p["wait_for_commands"]] * (n + 1)
        if not p["attacker_commands"]:
            self.commanded[-1] = True
        self.recorder = RecorderGate(self, p["wait_for_recorder"])
        self.health = HealthGate(self, p["wait_for_health"], self.names[:-1],
                                 [p["attacker_robot"]] if p["attacker_commands"] else [],
                                 p["health_report_age"])
        cmd_type = TwistStamped if p["stamped_cmd"] else Twist
        for k, name in enumerate(self.names):
            if not self.commanded[k]:
                ready = p["ready_topic_template"] or p["command_topic_template"]
                self.create_subscription(cmd_type, command_topic(name, ready),
                                         functools.partial(self._on_cmd, k), COMMAND_QOS)
        timeout = p["episode_timeout"] or cfg.world.timeout_s
        w = cfg.world
        walls = (w.field_x / 2, w.field_y / 2) if w.walls else None
        separation = SeparationLog(self.names, body_radii(p["body_radii"], self.names, cfg), walls,
                                   touch_gap=p["contact_gap"], release_gap=p["contact_release"])
        self.referee = Referee(cfg.world, timeout, self.names[:-1], p["episode"],
                               announce=status_announcer(self, self._now, *status_signer(self, p)),
                               log=lambda text: log.info(text),
                               result_file=p["result_file"], separation=separation)
        self.t_created = self._now()
        self.t_ready: float | None = None
        self.t_start = 0.0
        self.create_timer(1.0 / p["rate_hz"], self._on_timer)
        log.info(f"refereeing {n} defenders + attacker {p['attacker_robot']} (r_cap {cfg.world.r_cap:g} m, "
                 f"rho_p {cfg.world.rho_p:g} m, timeout {timeout:g} s)")

    def _now(self) -> float:
        return clock_seconds(self)

    def _on_pose(self, k: int, msg: PoseStamped) -> None:
        pose = self._dec(msg)
        if pose is not None:
            self.poses[k] = pose

    def _on_cmd(self, k: int, msg: TwistStamped | Twist) -> None:
        self.commanded[k] = True

    def _fresh(self, now: float) -> list[bool]:
        return [pose_is_fresh(q, now, self.p["stale_timeout"]) for q in self.poses]

    def _on_timer(self) -> None:
        now = self._now()
        fresh = self._fresh(now)
        ref = self.referee
        if ref.state is None:
            ready = [f and c for f, c in zip(fresh, self.commanded, strict=True)]
            unhealthy = self.health.problems()
            if not all(ready) or not self.recorder.ready or unhealthy:
                self.t_ready = None
                missing = [f"{nm} ({'no fresh pose' if not f else 'node not up'})"
                           for nm, f, r in zip(self.names, fresh, ready, strict=True) if not r]
                missing += [] if self.recorder.ready else ["the recorder"]
                why = "; ".join([*([f"not ready: {', '.join(missing)}"] if missing else []),
                                 *(["unhealthy: " + "; ".join(unhealthy)] if unhealthy else [])])
                if now - self.t_created > self.p["ready_timeout"]:
                    ref.end(EpisodeState.ABORTED, why)
                else:  # a new reason at once, the same one again at most every 2 s
                    self.warn.warn("hold: " + _NUMBERS.sub("#", why), f"holding the start: {why}")
                return
            if self.t_ready is None:
                self.t_ready = now
                warnings = self.health.warnings()
                self.get_logger().info("every robot is ready (fresh pose, node up); health reports "
                                       + ("OK" if not warnings else "warn: " + "; ".join(warnings)))
            if now - self.t_ready >= self.p["start_delay"]:
                self.t_start = now
                ref.start()
            return
        if not ref.running:
            return
        ref.t_episode = now - self.t_start
        att = self.poses[-1]
        defenders = [q for q, f in zip(self.poses[:-1], fresh[:-1], strict=True) if f and q is not None]
        if att is None or not fresh[-1] or not defenders:
            self.warn.warn("stale", "no fresh attacker or defender pose: judging the timeout only")
            ref.check_timeout()
            return
        ids = [k for k, f in enumerate(fresh[:-1]) if f]
        ref.decide([[q.x, q.y] for q in defenders], [att.x, att.y], ids=ids)

    def on_stop(self, reason: str) -> None:
        self.referee.abort(f"stopped by {reason}")

    def done(self) -> bool:
        return bool(self.p["exit_on_end"]) and self.referee.done(self.p["linger"])


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [RefereeNode()], args, flush_s=0.3)


if __name__ == "__main__":
    raise SystemExit(main())
