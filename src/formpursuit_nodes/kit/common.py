"""Wiring shared by the formpursuit nodes: typed parameters with ranges, signals, the spin loop.

Nothing here is an algorithm: parameters are declared from a table (``ParamSpec``), read once at start-up
into plain values, and handed to the core.  Every process runs its node(s) with :func:`run_nodes`: one
executor (``--executor events``, the default, is rclpy's C++ events executor; ``--executor single`` the
pure-Python ``SingleThreadedExecutor``), spun under the process's own SIGINT/SIGTERM handlers (rclpy is
initialised with ``SignalHandlerOptions.NO``), so that each node can publish its final message (a zero
command, an aborted status) before the process exits.

A node class takes part in that life cycle through three optional methods:

- ``done() -> bool``: the process ends once any of its nodes is done (the simulator after the episode);
- ``on_stop(reason: str)``: called after spinning ends and every timer is cancelled (final zero command);
- ``on_exit()``: called after the last messages were flushed, before the node is destroyed (close a file,
  log a summary).

The robot nodes inherit their ``on_stop`` (the final zero command), their clock and their episode status
from ``formpursuit_nodes.kit.lifecycle``.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node

from formpursuit_nodes.launch.processes import StopFlag, watch_parent

if TYPE_CHECKING:  # names for annotations only: the safety node imports this module and none of these
    from formpursuit.policies.base import Policy
    from formpursuit.settings.config import Config
    from formpursuit.sim.referee import Announcement

__all__ = [
    "EXECUTORS",
    "HealthGate",
    "ParamSpec",
    "RecorderGate",
    "StopFlag",
    "auth_param_specs",
    "build_policy",
    "clock_seconds",
    "declare_all",
    "episode_param_specs",
    "health_param_specs",
    "init_ros",
    "load_auth",
    "load_node_config",
    "make_executor",
    "pose_param_specs",
    "run_nodes",
    "signer_for",
    "signing_param_specs",
    "split_executor_arg",
    "status_announcer",
    "status_signer",
]


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter: name, default (its Python type fixes the ROS type), description, optional range.

    ``default`` may be a ``Parameter.Type`` for a parameter without a default (its value is then ``None``
    unless set from a YAML file or the command line).
    """

    name: str
    default: Any
    description: str
    lo: float | None = None
    hi: float | None = None

    def descriptor(self) -> ParameterDescriptor:
        desc = ParameterDescriptor(name=self.name, description=self.description, read_only=True)
        if self.lo is not None and self.hi is not None:
            if isinstance(self.default, bool):
                raise TypeError(f"{self.name}: a bool parameter has no range")
            if isinstance(self.default, int):
                desc.integer_range = [IntegerRange(from_value=int(self.lo), to_value=int(self.hi), step=0)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [FloatingPointRange(from_value=float(self.lo),
                                                                to_value=float(self.hi), step=0.0)]
            else:
                raise TypeError(f"{self.name}: only int and float parameters take a range")
        return desc


def declare_all(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare every parameter (an out-of-range or wrongly typed override fails here) and return the values.

    Floats accept integers in YAML (``2`` for ``2.0``) only if written as floats; rclpy enforces the type.
    """
    values: dict[str, Any] = {}
    for spec in specs:
        param = node.declare_parameter(spec.name, spec.default, spec.descriptor())
        values[spec.name] = param.value
        if isinstance(param.value, float) and not math.isfinite(param.value):
            raise ValueError(f"parameter {spec.name}: must be finite, got {param.value}")
    return values


def clock_seconds(node: Node) -> float:
    """The node's ROS clock [s] (simulation time when the node uses ``/clock``)."""
    return node.get_clock().now().nanoseconds * 1e-9


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals that end a node process in order (its final messages first); SIGHUP is an SSH session that
dropped."""

LAUNCHER_GONE = "launcher gone"
"""The stop reason when the watchdog pipe of the launcher reports EOF (``processes.watch_parent``)."""


def init_ros(args: Sequence[str] | None) -> StopFlag:
    """``rclpy.init`` without rclpy's signal handlers; our own handlers set the returned flag, and so does
    the end of the launcher that started this process (its watchdog pipe, if it gave one)."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    flag = StopFlag()
    for sig in STOP_SIGNALS:
        signal.signal(sig, flag)

    def gone() -> None:
        flag.signal_name = flag.signal_name or LAUNCHER_GONE
        flag.stop = True

    watch_parent(gone)
    rclpy.init(args=list(args) if args is not None else None, signal_handler_options=SignalHandlerOptions.NO)
    return flag


EXECUTORS = ("events", "single")
"""``events``: rclpy's C++ events executor (``rclpy.experimental``; far less CPU per message);
``single``: the pure-Python ``SingleThreadedExecutor``."""


def split_executor_arg(args: Sequence[str]) -> tuple[str, list[str]]:
    """Take ``--executor NAME`` (before ``--ros-args``) out of ``args``: ``(name, remaining args)``."""
    out = list(args)
    end = out.index("--ros-args") if "--ros-args" in out else len(out)
    for k in range(end):
        if out[k] == "--executor" or out[k].startswith("--executor="):
            if "=" in out[k]:
                name, width = out[k].split("=", 1)[1], 1
            else:
                name, width = (out[k + 1] if k + 1 < end else ""), 2
            if name not in EXECUTORS:
                raise SystemExit(f"--executor takes one of {', '.join(EXECUTORS)}, got {name!r}")
            del out[k : k + width]
            return name, out
    return "events", out


def make_executor(name: str) -> Executor:
    """The executor named ``name`` (see :data:`EXECUTORS`) on the default context."""
    if name == "events":
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an older rclpy (an early Jazzy sync on a robot): the Python one still works
            print("formpursuit: this rclpy has no rclpy.experimental.EventsExecutor; using the "
                  "SingleThreadedExecutor", file=sys.stderr)
            return SingleThreadedExecutor()
        return EventsExecutor()
    if name == "single":
        return SingleThreadedExecutor()
    raise ValueError(f"unknown executor {name!r}; choose from {', '.join(EXECUTORS)}")


def run_nodes(make: Callable[[], Sequence[Node]], args: Sequence[str] | None, *, flush_s: float = 0.3,
              period_s: float = 0.02) -> int:
    """The whole life of a node process: init, build the nodes, spin until a signal or ``done()``, then
    ``on_stop``, flush the last messages for ``flush_s``, ``on_exit``, destroy, shut down.

    ``args`` is the process's argv (``--executor NAME`` before ``--ros-args`` picks the executor).  An
    exception while building the nodes (a bad parameter) propagates after rclpy is shut down.
    """
    import rclpy

    kind, ros_argv = split_executor_arg(sys.argv if args is None else args)
    flag: StopFlag = init_ros(ros_argv)
    nodes: list[Node] = []
    executor: Executor | None = None
    reason = "done"
    try:
        executor = make_executor(kind)
        # an executor may install signal handlers of its own (early EventsExecutor releases did): ours rule
        for sig in STOP_SIGNALS:
            signal.signal(sig, flag)
        nodes = list(make())
        for node in nodes:
            executor.add_node(node)
        dones = [done for node in nodes if callable(done := getattr(node, "done", None))]
        while not flag.stop and rclpy.ok() and not any(done() for done in dones):
            executor.spin_once(timeout_sec=period_s)
        reason = flag.signal_name or ("done" if rclpy.ok() else "ROS shutdown")
        return 0
    except BaseException as exc:
        reason = f"error ({type(exc).__name__})"
        raise
    finally:
        for node in nodes:
            for timer in list(node.timers):  # no callback of ours may follow the final messages
                timer.cancel()
        for node in nodes:  # every node gets its final message, whatever another one's hook raised
            on_stop = getattr(node, "on_stop", None)
            if callable(on_stop):
                try:
                    on_stop(reason)
                except Exception as exc:
                    print(f"formpursuit: {node.get_name()}.on_stop failed: {exc!r}", file=sys.stderr)
        if executor is not None and nodes:
            end = time.monotonic() + flush_s
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=period_s)
        for node in nodes:
            on_exit = getattr(node, "on_exit", None)
            if callable(on_exit):
                on_exit()
        for node in nodes:
            if executor is not None:
                executor.remove_node(node)
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()


def params_from_files(paths: Sequence[Path | str | None], node: str) -> dict[str, Any]:
    """The parameters that ROS 2 parameter files give the node of fully qualified name ``node``
    (``/d0/defender``): sections ``/**``, ``/**/defender``, ``/d0/defender`` (``*`` one name, ``**`` any
    names), later files and later sections winning, as ``--params-file`` does.  For checks before a launch."""
    import re

    import yaml

    def matches(pattern: str) -> bool:
        rx = "".join(".*" if tok == "**" else "[^/]*" if tok == "*" else re.escape(tok)
                     for tok in re.split(r"(\*\*|\*)", pattern.strip()))
        return re.fullmatch(rx.replace("/.*/", "(/.*)?/"), node) is not None

    out: dict[str, Any] = {}
    for path in paths:
        if path is None:
            continue
        data = yaml.safe_load(Path(path).read_text()) or {}
        if not isinstance(data, dict):
            continue
        for key, section in data.items():
            if isinstance(section, dict) and matches(str(key)):
                params = section.get("ros__parameters")
                if isinstance(params, dict):
                    out.update(params)
    return out


def load_node_config(path: str, scenario: str) -> Config:
    """The core configuration named by the node parameters ``config`` (file or empty) and ``scenario``."""
    from formpursuit.settings.config import load_config

    return load_config(path or None, scenario=scenario or None)


def build_policy(name: str, cfg: Config, weights: str, warn: Callable[[str], None] | None = None) -> Policy:
    """The shape policy named by the node parameter ``policy``.

    Every name goes through ``formpursuit.policies.registry.make_policy``: ``actor`` and ``expert+actor``
    load the exported actor ``weights`` (an ``.npz``; empty: the one shipped with formpursuit) with numpy
    only, the baselines (``schedule``, ``static_arc``) and ``expert`` need no file.  A direct policy such as
    ``direct`` is refused by the agent's first tick.  ``warn`` hears the policy's start-up warnings (a
    world not similar to the one it was made for) instead of stderr.
    """
    import warnings

    from formpursuit.policies.registry import make_policy

    kwargs = {"weights": weights} if weights and name in ("actor", "expert+actor") else {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        policy = make_policy(name, cfg, **kwargs)
    for w in caught:
        if warn is not None:
            warn(str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    policy.prepare()  # e.g. the expert's compilation, before the first tick rather than in it
    return policy


def episode_param_specs() -> list[ParamSpec]:
    """The episode's end and the recorder gate, shared by the nodes that judge an episode (simulator,
    referee)."""
    return [
        ParamSpec("wait_for_recorder", False, "also wait for the recorder's 'ready' (it hears every robot)"),
        ParamSpec("episode_timeout", 0.0, "episode length [s] (0: world.timeout_s of the config)", 0.0, 1e6),
        ParamSpec("exit_on_end", True, "exit (status 0) shortly after the episode ends"),
        ParamSpec("linger", 1.0, "keep running (and publishing) this long after the end before exiting [s]",
                  0.0, 60.0),
        ParamSpec("result_file", "", "write the outcome as JSON here (empty: do not)"),
    ]


def status_announcer(node: Node, stamp: Callable[[], float], signer: Any = None,
                     sender: str = "") -> Callable[[Announcement], None]:
    """The episode-status publisher of a node that judges episodes (simulator, referee): each
    ``formpursuit.sim.referee.Announcement`` goes out as a status message stamped ``stamp()`` [s];
    signed by ``signer`` (``formpursuit.security.auth.Signer``, schema version 2) when given."""
    from std_msgs.msg import String

    from formpursuit_msgs_py import (
        EPISODE_STATUS_TOPIC,
        STATUS_QOS,
        EpisodeState,
        EpisodeStatus,
        encode_status,
        encode_status_v2,
    )

    pub = node.create_publisher(String, EPISODE_STATUS_TOPIC, STATUS_QOS)

    def announce(a: Announcement) -> None:
        status = EpisodeStatus(EpisodeState(a.state.value), stamp(), a.episode, a.capturer_id, a.detail)
        pub.publish(encode_status(status) if signer is None else encode_status_v2(status, sender, signer))

    return announce


class RecorderGate:
    """Whether the recorder has said ``ready`` (always true when not ``wanted``): an episode's start waits
    for it, so that a recording holds every robot's whole episode."""

    def __init__(self, node: Node, wanted: bool) -> None:
        from std_msgs.msg import String

        from formpursuit_msgs_py import RECORDER_READY_TOPIC, STATUS_QOS

        self._node = node
        self.ready = not wanted
        if wanted:
            node.create_subscription(String, RECORDER_READY_TOPIC, self._on_ready, STATUS_QOS)

    def _on_ready(self, msg: object) -> None:
        if getattr(msg, "data", None) == "ready" and not self.ready:
            self.ready = True
            self._node.get_logger().info("the recorder is ready")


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


def auth_param_specs() -> list[ParamSpec]:
    """Message authentication (README, "Security"): the key directory and the freshness window."""
    return [
        ParamSpec("keys_dir", "", "directory of key files (formpursuit keys init); empty: team messages are "
                  "not authenticated"),
        ParamSpec("key_name", "", "this node's principal name in keys_dir (empty: the node's default)"),
        ParamSpec("status_senders", "sim,ref", "principals whose signed episode status is obeyed "
                  "(comma list)"),
        ParamSpec("future_tolerance", 0.2, "a message or pose stamped further ahead of this node's clock is "
                  "dropped [s]", 0.0, 10.0),
        ParamSpec("status_max_age", 60.0, "an authenticated status older than this is dropped [s]", 0.1, 1e6),
    ]


def signing_param_specs(default_name: str) -> list[ParamSpec]:
    """What a node that only signs (the simulator, the referee: they publish the episode status) reads."""
    return [
        ParamSpec("keys_dir", "", "directory of key files (formpursuit keys init); empty: the status is not "
                  "signed"),
        ParamSpec("key_name", default_name, "the principal this node signs as (its key file in keys_dir)"),
    ]


def status_signer(node: Node, p: dict[str, Any]) -> tuple[Any, str]:
    """``(Signer | None, principal name)`` of a status publisher (:func:`signing_param_specs`)."""
    ring = load_auth(node, p)
    return signer_for(ring, p, p["key_name"]), p["key_name"]


def load_auth(node: Node, p: dict[str, Any]) -> Any:
    """The ``KeyRing`` of ``keys_dir`` (``None`` when it is empty); a clear error for unusable key files."""
    from formpursuit.security.keys import load_keyring

    if not p.get("keys_dir"):
        return None
    ring = load_keyring(p["keys_dir"])
    node.get_logger().info(f"authenticated team messages: keys of {', '.join(ring)}")
    return ring


def signer_for(ring: Any, p: dict[str, Any], default_name: str) -> Any:
    """The ``Signer`` of this node (``key_name``, else ``default_name``) when ``ring`` holds its key."""
    from formpursuit.security.auth import Signer

    if ring is None:
        return None
    name = p.get("key_name") or default_name
    if name not in ring:
        raise ValueError(f"no key named {name!r} in {p['keys_dir']} to sign with (add it with "
                         f"`formpursuit keys add {p['keys_dir']} {name}`)")
    return Signer.from_ring(ring, name)


def pose_param_specs() -> list[ParamSpec]:
    """Topic templates every robot-facing node shares."""
    from formpursuit_msgs_py.topics import (
        DEFAULT_COMMAND_TOPIC_TEMPLATE,
        DEFAULT_POSE_TOPIC_TEMPLATE,
        DEFAULT_SHAPE_ESTIMATE_TOPIC_TEMPLATE,
    )

    return [
        ParamSpec("pose_topic_template", DEFAULT_POSE_TOPIC_TEMPLATE, "mocap pose topic template"),
        ParamSpec("command_topic_template", DEFAULT_COMMAND_TOPIC_TEMPLATE, "cmd_vel topic template"),
        ParamSpec("shape_topic_template", DEFAULT_SHAPE_ESTIMATE_TOPIC_TEMPLATE, "shape topic template"),
        ParamSpec("frame_id", "world", "expected frame of mocap poses (empty: accept any)"),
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


class HealthGate:
    """The team's health reports on ``/diagnostics`` (``formpursuit.monitor.health.TeamHealth``), for a
    node that starts the episode (simulator, referee): :meth:`problems` says what holds the start (empty:
    nothing; always empty when not ``wanted``).  Receive times are this process's monotonic clock."""

    def __init__(self, node: Node, wanted: bool, defenders: Sequence[str], others: Sequence[str] = (),
                 max_report_age: float = 3.0) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        from formpursuit.monitor.health import TeamHealth
        from formpursuit_msgs_py import DIAGNOSTICS_QOS, DIAGNOSTICS_TOPIC, SafeDecoder
        from formpursuit_msgs_py.diagnostics import decode_health

        self.wanted = wanted
        self.team = TeamHealth(list(defenders), list(others), max_report_age)
        self._dec = SafeDecoder(decode_health, node.get_logger(), what="diagnostics")
        if wanted:
            node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics,
                                     DIAGNOSTICS_QOS)

    def _on_diagnostics(self, msg: object) -> None:
        reports = self._dec(msg)
        now = time.monotonic()
        for report in reports or ():
            self.team.receive(report, now)

    def problems(self) -> list[str]:
        return self.team.problems(time.monotonic()) if self.wanted else []

    def warnings(self) -> list[str]:
        return self.team.warnings(time.monotonic()) if self.wanted else []
