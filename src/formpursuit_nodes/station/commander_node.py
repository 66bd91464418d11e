"""Shape commander: broadcast shape-parameter rate commands to the whole team from a YAML script.

The paper's shape-manipulation experiment (Sec. V): a central node distributes the same shape-rate command
``theta_dot = [p_cx', p_cy', phi', zeta', beta']`` to every defender, and the team rotates, deforms and scales
its arc.  Defenders run with ``policy: commander`` (``formpursuit.policies.commanded.CommandedRatePolicy``):
the latest received command is their policy output, still combined with the negotiation over their
neighbours.

Script (``config/shape_manipulation.yaml``)::

    rate_hz: 15.0                 # optional, overrides the node parameter
    segments:                     # run in order once the episode is running
      - {name: hold, duration: 2.0, rates: [0, 0, 0, 0, 0]}
      - {name: rotate, duration: 8.0, rates: [0, 0, 0.2, 0, 0]}   # [m/s, m/s, rad/s, m/s, rad/s]

Before the first segment and after the last one the commander publishes zero rates (the formation holds).
Rates beyond the configuration's ``a_max`` are refused when the script is loaded (the agents would clip them).

Run: ``python -m formpursuit_nodes.station.commander_node --ros-args -p
script:=config/shape_manipulation.yaml`` (``formpursuit-launch --commander SCRIPT`` starts it and sets every
defender's policy to ``commander``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from std_msgs.msg import Float64MultiArray

from formpursuit_msgs_py.qos import SHAPE_RATE_COMMAND_QOS
from formpursuit_msgs_py.shape_rates import encode_shape_rates
from formpursuit_msgs_py.topics import shape_rate_command_topic
from formpursuit_nodes.kit.auth import auth_param_specs
from formpursuit_nodes.kit.config import load_node_config
from formpursuit_nodes.kit.episode_node import EpisodeNode
from formpursuit_nodes.kit.params import ParamSpec
from formpursuit_nodes.kit.spin import run_nodes

__all__ = ["Segment", "ShapeScript", "load_script"]


@dataclass(frozen=True)
class Segment:
    """One step of a script: ``rates`` ``(5,)`` held for ``duration`` [s]."""

    name: str
    duration: float
    rates: tuple[float, float, float, float, float]


@dataclass(frozen=True)
class ShapeScript:
    segments: tuple[Segment, ...]
    rate_hz: float | None = None

    @property
    def duration(self) -> float:
        return sum(s.duration for s in self.segments)

    def at(self, t: float) -> tuple[int, Segment | None]:
        """Index and segment active at time ``t`` [s] since the start (``(len, None)`` once it is over)."""
        start = 0.0
        for k, seg in enumerate(self.segments):
            if t < start + seg.duration:
                return k, seg
            start += seg.duration
        return len(self.segments), None


def load_script(path: str | Path, a_max: Sequence[float] | None = None) -> ShapeScript:
    """Parse and check a script file; with ``a_max`` ``(5,)``, refuse rates whose magnitude exceeds it."""
    data: Any = yaml.safe_load(Path(path).read_text())
    if not isinstance(data, dict) or not isinstance(data.get("segments"), list) or not data["segments"]:
        raise ValueError(f"{path}: expected a mapping with a non-empty list 'segments'")
    unknown = set(data) - {"segments", "rate_hz"}
    if unknown:
        raise ValueError(f"{path}: unknown keys {sorted(unknown)}")
    segments = []
    for k, item in enumerate(data["segments"]):
        if not isinstance(item, dict) or set(item) - {"name", "duration", "rates"}:
            raise ValueError(f"{path}: segment {k} must have keys name (optional), duration, rates")
        duration = float(item.get("duration", math.nan))
        rates = [float(r) for r in item.get("rates", [])]
        if not (math.isfinite(duration) and duration > 0):
            raise ValueError(f"{path}: segment {k}: duration must be > 0 s")
        if len(rates) != 5 or not all(math.isfinite(r) for r in rates):
            raise ValueError(f"{path}: segment {k}: rates must be 5 finite numbers")
        if a_max is not None:
            over = [i for i in range(5) if abs(rates[i]) > a_max[i] + 1e-12]
            if over:
                raise ValueError(f"{path}: segment {k}: rates {rates} exceed a_max {list(a_max)} "
                                 f"at index {over}")
        segments.append(Segment(str(item.get("name", f"segment{k}")), duration, tuple(rates)))  # type: ignore[arg-type]
    rate_hz = data.get("rate_hz")
    return ShapeScript(tuple(segments), None if rate_hz is None else float(rate_hz))


PARAMS: list[ParamSpec] = [
    ParamSpec("script", "", "YAML script of segments (required)"),
    ParamSpec("rate_hz", 15.0, "publishing rate [Hz] (the script's rate_hz wins)", 1.0, 200.0),
    ParamSpec("wait_for_start", True, "start the script when the episode status says 'running'"),
    ParamSpec("exit_when_done", False, "exit after the script (and a short zero-rate tail)"),
    ParamSpec("config", "", "formpursuit YAML merged over the scenario (for the a_max check)"),
    ParamSpec("scenario", "paper", "formpursuit scenario name"),
    *auth_param_specs(),
]


class CommanderNode(EpisodeNode):
    """Plays the script once the episode runs (``EpisodeNode``: clock and episode status)."""

    end_note = "; zero rates"

    def __init__(self, node_name: str = "shape_commander") -> None:
        super().__init__(node_name, PARAMS)
        p = self.p
        if not p["script"]:
            raise ValueError("parameter 'script' is required")
        cfg = load_node_config(p["config"], p["scenario"])
        self.script = load_script(p["script"], cfg.rates.a_max)
        self.pub = self.create_publisher(Float64MultiArray, shape_rate_command_topic(),
                                         SHAPE_RATE_COMMAND_QOS)
        self.t_start: float | None = self.now() if self.started else None
        self._segment = -1
        self.create_timer(1.0 / (self.script.rate_hz or p["rate_hz"]), self._on_tick)
        self.get_logger().info(f"shape commander: {len(self.script.segments)} segments, "
                               f"{self.script.duration:g} s, from {p['script']}")

    def on_episode_start(self) -> None:
        if self.t_start is None:
            self.t_start = self.now()

    def _on_tick(self) -> None:
        rates: Sequence[float] = (0.0,) * 5
        if self.t_start is not None and not self.finished:
            k, seg = self.script.at(self.now() - self.t_start)
            if k != self._segment:
                self._segment = k
                what = f"segment {k} '{seg.name}' rates {list(seg.rates)}" if seg else "script done: zero"
                self.get_logger().info(what)
            if seg is not None:
                rates = seg.rates
        self.pub.publish(encode_shape_rates(rates))

    def on_stop(self, reason: str) -> None:
        self.pub.publish(encode_shape_rates([0.0] * 5))  # leave the team holding its shape

    def done(self) -> bool:
        if not self.p["exit_when_done"] or self.t_start is None:
            return False
        return self.now() - self.t_start > self.script.duration + 1.0


def main(args: Sequence[str] | None = None) -> int:
    return run_nodes(lambda: [CommanderNode()], args)


if __name__ == "__main__":
    raise SystemExit(main())
