"""Wiring shared by the formpursuit nodes: typed parameters with ranges, signals, the spin loop.

Nothing here is an algorithm: parameters are declared from a table (``ParamSpec``), read once at start-up
into plain values, and handed to the core.  Every node spins with ``spin_once`` under its own SIGINT/SIGTERM
handlers (rclpy is initialised with ``SignalHandlerOptions.NO``) so that it can publish a final zero
command before it exits.
"""

from __future__ import annotations

import math
import signal
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import FrameType
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

from formpursuit.config import Config, load_config
from formpursuit.policy import Policy

__all__ = [
    "ParamSpec",
    "StopFlag",
    "build_policy",
    "declare_all",
    "flush",
    "init_ros",
    "load_node_config",
    "pose_param_specs",
    "spin_until_stopped",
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


class StopFlag:
    """Set by SIGINT/SIGTERM; the spin loop checks it."""

    def __init__(self) -> None:
        self.stop = False
        self.signal_name = ""

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.stop = True
        self.signal_name = signal.Signals(signum).name


def init_ros(args: Sequence[str] | None) -> StopFlag:
    """``rclpy.init`` without rclpy's signal handlers; our own handlers set the returned flag."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    flag = StopFlag()
    signal.signal(signal.SIGINT, flag)
    signal.signal(signal.SIGTERM, flag)
    rclpy.init(args=list(args) if args is not None else None, signal_handler_options=SignalHandlerOptions.NO)
    return flag


def spin_until_stopped(node: Node, flag: StopFlag, done: Callable[[], bool] | None = None,
                       period_s: float = 0.02) -> None:
    """Spin ``node`` until a stop signal arrives or ``done()`` is true."""
    import rclpy

    while not flag.stop and not (done is not None and done()):
        rclpy.spin_once(node, timeout_sec=period_s)


def flush(node: Node, seconds: float) -> None:
    """Keep spinning briefly so that the last (reliable) messages leave before shutdown."""
    import rclpy

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)


def load_node_config(path: str, scenario: str) -> Config:
    """The core configuration named by the node parameters ``config`` (file or empty) and ``scenario``."""
    return load_config(path or None, scenario=scenario or None)


def build_policy(name: str, cfg: Config, weights: str) -> Policy:
    """The shape policy named by the node parameter ``policy``.

    Every name goes through ``formpursuit.policies.make_policy``: ``actor`` and ``expert+actor`` load the
    exported actor ``weights`` (an ``.npz``; empty: the one shipped with formpursuit) with numpy only, the
    baselines (``schedule``, ``static_arc``) and ``expert`` need no file.  A direct policy such as
    ``direct`` is refused by the agent's first tick.
    """
    from formpursuit.policies import make_policy

    kwargs = {"weights": weights} if weights and name in ("actor", "expert+actor") else {}
    return make_policy(name, cfg, **kwargs)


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

