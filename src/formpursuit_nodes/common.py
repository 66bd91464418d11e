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
from ``formpursuit_nodes.lifecycle``.
"""

from __future__ import annotations

import math
import signal
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node

from formpursuit.policies.base import Policy
from formpursuit.settings.config import Config, load_config
from formpursuit.sim.referee import Announcement
from formpursuit_nodes.processes import StopFlag

__all__ = [
    "EXECUTORS",
    "ParamSpec",
    "RecorderGate",
    "StopFlag",
    "build_policy",
    "declare_all",
    "episode_param_specs",
    "init_ros",
    "load_node_config",
    "make_executor",
    "pose_param_specs",
    "run_nodes",
    "split_executor_arg",
    "status_announcer",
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


def init_ros(args: Sequence[str] | None) -> StopFlag:
    """``rclpy.init`` without rclpy's signal handlers; our own handlers set the returned flag."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    flag = StopFlag()
    signal.signal(signal.SIGINT, flag)
    signal.signal(signal.SIGTERM, flag)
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
        signal.signal(signal.SIGINT, flag)
        signal.signal(signal.SIGTERM, flag)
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


def status_announcer(node: Node, stamp: Callable[[], float]) -> Callable[[Announcement], None]:
    """The episode-status publisher of a node that judges episodes (simulator, referee): each
    ``formpursuit.sim.referee.Announcement`` goes out as a status message stamped ``stamp()`` [s]."""
    from std_msgs.msg import String

    from formpursuit_msgs_py import (
        EPISODE_STATUS_TOPIC,
        STATUS_QOS,
        EpisodeState,
        EpisodeStatus,
        encode_status,
    )

    pub = node.create_publisher(String, EPISODE_STATUS_TOPIC, STATUS_QOS)

    def announce(a: Announcement) -> None:
        status = EpisodeStatus(EpisodeState(a.state.value), stamp(), a.episode, a.capturer_id, a.detail)
        pub.publish(encode_status(status))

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

