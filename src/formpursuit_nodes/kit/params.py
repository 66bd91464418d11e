"""Node parameters from a table: typed, with ranges, declared read-only and read once at start-up.

A node declares its table of ``ParamSpec`` with :func:`declare_all` and hands the plain values to the core;
:func:`params_from_files` reads what ROS 2 parameter files would give a node, for checks before a launch.
The tables that several nodes share sit with what they configure (``auth``, ``judge``, ``poses``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node

__all__ = [
    "ParamSpec",
    "declare_all",
    "params_from_files",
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
