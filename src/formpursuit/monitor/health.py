"""One robot's health from what its node already counts, and the team's readiness to start an episode.

A robot node feeds :class:`RobotHealthMonitor` with every arrival it hears (its own mocap pose, the other
bodies' poses, each neighbour's shape estimate, the base's battery) as ``(stamp, receive time)`` pairs on
its own ROS clock, and with every tick; once a second it asks for a :class:`HealthReport`: a level (the
``diagnostic_msgs/DiagnosticStatus`` levels), a message that says why, and key/value pairs a program can
read back (:data:`KEYS`).  Clock offsets are ``receive time - stamp``: for mocap the pose's stamp comes from
the mocap host's clock, for a neighbour from that robot's computer, so an offset that grows beyond the
network's latency is a clock that is off (chrony not running), not a slow network.

:class:`TeamHealth` collects the reports of every robot of a team (the referee and the simulator hear them
on ``/diagnostics``) and says what stops the episode from starting: a robot without a report, a report
that is old, a robot whose own level is ``ERROR`` (no pose, stale pose, empty battery), a defender that
some team-mate does not hear.

Thresholds (:class:`HealthThresholds`) are in seconds and fractions; every rule is in
:meth:`RobotHealthMonitor.report`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Final

__all__ = [
    "KEYS",
    "HealthReport",
    "HealthThresholds",
    "Level",
    "RobotHealthMonitor",
    "StreamStats",
    "TeamHealth",
    "base_report",
]


class Level(IntEnum):
    """The levels of ``diagnostic_msgs/DiagnosticStatus`` (same numbers)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


KEYS: Final = {
    "role": "defender, attacker or base",
    "robot": "the robot's name",
    "pose_age_s": "own pose: now - stamp of the newest [s] (empty: none yet)",
    "pose_rate_hz": "own poses received per second over the window",
    "pose_clock_offset_s": "own pose: receive time - stamp, mean over the window [s] (mocap clock vs this)",
    "tick_rate_hz": "ticks per second over the window",
    "neighbours_expected": "team-mates this robot should hear, comma-separated",
    "neighbours_heard": "team-mates heard within the neighbour timeout, comma-separated",
    "neighbour.<name>.age_s": "now - stamp of that team-mate's newest estimate [s]",
    "neighbour.<name>.clock_offset_s": "receive time - stamp of its estimates, mean over the window [s]",
    "others_fresh": "other bodies (attacker, or defenders) with a fresh pose, comma-separated",
    "rejected.<reason>": "messages dropped by this node since it started, per reason",
    "last_line": "defender: 1 while it has left its slot for the last line (docs/paper.md #13), else 0",
    "last_line_ticks": "defender: ticks it spent on the last line since it started",
    "battery_percent": "the base's battery_state percentage [%] (absent: no battery_state heard)",
    "battery_voltage_v": "the base's battery_state voltage [V]",
}
"""The keys of a report's values and what they mean (docs/ros.md, the health section)."""


@dataclass(frozen=True)
class HealthThresholds:
    """When a robot is unhealthy.

    Attributes:
        stale_timeout: a pose older than this (or stamped this far ahead) is stale: ``ERROR`` [s].
        neighbour_timeout: a team-mate whose newest estimate is older than this is not heard [s].
        pose_rate_hz: the mocap rate expected (0: do not check); below ``rate_fraction`` of it: ``WARN``.
        tick_rate_hz: the tick rate expected (0: do not check); below ``rate_fraction`` of it: ``WARN``.
        rate_fraction: see above.
        clock_offset_warn: a mean clock offset beyond this (either sign) is ``WARN`` [s].
        battery_warn: battery fraction (0..1) below which the level is ``WARN``.
        battery_error: battery fraction below which the level is ``ERROR``.
        battery_timeout: a battery heard once and silent for this long is ``WARN`` [s].
        window_s: rates and mean offsets are taken over the arrivals of the last ``window_s`` [s].
    """

    stale_timeout: float = 0.5
    neighbour_timeout: float = 0.5
    pose_rate_hz: float = 0.0
    tick_rate_hz: float = 0.0
    rate_fraction: float = 0.8
    clock_offset_warn: float = 0.05
    battery_warn: float = 0.2
    battery_error: float = 0.1
    battery_timeout: float = 5.0
    window_s: float = 2.0

    def __post_init__(self) -> None:
        for name in ("stale_timeout", "neighbour_timeout", "window_s", "clock_offset_warn",
                     "battery_timeout"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"HealthThresholds.{name} must be finite and > 0, got {value!r}")
        for name in ("pose_rate_hz", "tick_rate_hz"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"HealthThresholds.{name} must be finite and >= 0, got {value!r}")
        if not 0 < self.rate_fraction <= 1:
            raise ValueError(f"HealthThresholds.rate_fraction must lie in (0, 1], got {self.rate_fraction!r}")
        if not 0 <= self.battery_error <= self.battery_warn <= 1:
            raise ValueError("HealthThresholds: need 0 <= battery_error <= battery_warn <= 1")


class StreamStats:
    """Arrivals of one stream: newest stamp, receive times and offsets over a window of ``window_s``;
    ``t_start`` (when listening began) shortens the window of the rate until it is full."""

    def __init__(self, window_s: float, t_start: float | None = None) -> None:
        self.window_s = window_s
        self.t_start = t_start
        self.stamp: float | None = None
        self.t_recv: float | None = None
        self.count = 0
        self._arrivals: deque[tuple[float, float]] = deque()  # (t_recv, t_recv - stamp)

    def heard(self, stamp: float, t_recv: float) -> None:
        """A message stamped ``stamp`` arrived at ``t_recv`` [s]; non-finite values are ignored."""
        if not (math.isfinite(stamp) and math.isfinite(t_recv)):
            return
        if self.stamp is None or stamp >= self.stamp:
            self.stamp = stamp
        self.t_recv = t_recv if self.t_recv is None else max(self.t_recv, t_recv)
        self.count += 1
        self._arrivals.append((t_recv, t_recv - stamp))
        self._trim(t_recv)

    def _trim(self, now: float) -> None:
        while self._arrivals and self._arrivals[0][0] <= now - self.window_s:  # the window (now - w, now]
            self._arrivals.popleft()

    def age(self, now: float) -> float | None:
        """``now`` minus the newest stamp [s] (negative: stamped in the future); ``None`` if none yet."""
        return None if self.stamp is None else now - self.stamp

    def rate(self, now: float) -> float:
        """Arrivals per second over the last ``window_s`` before ``now`` (or since ``t_start``)."""
        self._trim(now)
        span = self.window_s if self.t_start is None else min(self.window_s, now - self.t_start)
        return len(self._arrivals) / span if span > 0 else 0.0

    def clock_offset(self, now: float) -> float | None:
        """Mean ``receive time - stamp`` over the window [s]; ``None`` without arrivals in it."""
        self._trim(now)
        if not self._arrivals:
            return None
        return sum(off for _, off in self._arrivals) / len(self._arrivals)


@dataclass(frozen=True)
class HealthReport:
    """One robot's health: ``level``, ``message`` (why; ``"OK"`` when nothing is wrong) and ``values``,
    ordered ``(key, text)`` pairs (:data:`KEYS`), as a ``DiagnosticStatus`` carries them."""

    name: str
    hardware_id: str
    level: Level
    message: str
    values: tuple[tuple[str, str], ...] = ()

    def value(self, key: str) -> str | None:
        return next((v for k, v in self.values if k == key), None)

    def names(self, key: str) -> list[str]:
        """A comma-separated list value as names (empty or absent: none)."""
        text = self.value(key)
        return [s for s in (text or "").split(",") if s]


def _fmt(x: float | None, digits: int = 3) -> str:
    return "" if x is None else f"{x:.{digits}f}"


@dataclass
class _Battery:
    percentage: float
    voltage: float
    t_recv: float


class RobotHealthMonitor:
    """The health of one robot from its arrivals and ticks (see the module doc).

    Args:
        robot: the robot's name (``d0``).
        role: ``defender`` or ``attacker`` (the report's ``role``).
        thresholds: the rules' numbers.
        neighbours: the team-mates whose estimates this robot should hear (a defender's; empty for the
            attacker).
        others: names of the other bodies whose poses it uses (the attacker for a defender, the defenders
            for the attacker); reported, and ``WARN`` while none of them is fresh.
        t_start: when the node began to listen (rates are taken over the time since, until a window is
            full; ``None``: always over a whole window).
    """

    def __init__(self, robot: str, role: str, thresholds: HealthThresholds,
                 neighbours: Sequence[str] = (), others: Sequence[str] = (),
                 t_start: float | None = None) -> None:
        self.robot, self.role, self.th = robot, role, thresholds
        self.neighbours = list(neighbours)
        self.others = list(others)
        w = thresholds.window_s
        self.pose = StreamStats(w, t_start)
        self.ticks = StreamStats(w, t_start)
        self.heard: dict[str, StreamStats] = {name: StreamStats(w, t_start) for name in self.neighbours}
        self.other_poses: dict[str, StreamStats] = {name: StreamStats(w, t_start) for name in self.others}
        self.battery: _Battery | None = None
        self._last_rejected: dict[str, int] = {}

    # -- feeding ------------------------------------------------------------------------------------
    def own_pose(self, stamp: float, t_recv: float) -> None:
        self.pose.heard(stamp, t_recv)

    def other_pose(self, name: str, stamp: float, t_recv: float) -> None:
        if name in self.other_poses:
            self.other_poses[name].heard(stamp, t_recv)

    def neighbour(self, name: str, stamp: float, t_recv: float) -> None:
        """A team-mate's estimate stamped ``stamp`` (its clock) arrived at ``t_recv`` (ours)."""
        stats = self.heard.get(name)
        if stats is not None:
            stats.heard(stamp, t_recv)

    def tick(self, t: float) -> None:
        self.ticks.heard(t, t)

    def battery_state(self, percentage: float, voltage: float, t_recv: float) -> None:
        """``sensor_msgs/BatteryState``: ``percentage`` in 0..1 (NaN: unknown), ``voltage`` [V]."""
        self.battery = _Battery(float(percentage), float(voltage), float(t_recv))

    # -- the report ---------------------------------------------------------------------------------
    def report(self, now: float, rejected: Mapping[str, int] | None = None, name: str = "",
               extra_values: Iterable[tuple[str, str]] = ()) -> HealthReport:
        """The report at ``now``; ``rejected`` is the node's count of dropped messages per reason since it
        started (new drops since the last report are a ``WARN``)."""
        th = self.th
        errors: list[str] = []
        warns: list[str] = []
        values: list[tuple[str, str]] = [("role", self.role), ("robot", self.robot)]

        age = self.pose.age(now)
        if age is None:
            errors.append(f"no pose of {self.robot} yet")
        elif age > th.stale_timeout:
            errors.append(f"pose of {self.robot} stale ({age:.2f} s old)")
        elif age < -th.stale_timeout:
            errors.append(f"pose of {self.robot} stamped {-age:.2f} s in the future: the clocks disagree")
        pose_rate = self.pose.rate(now)
        offset = self.pose.clock_offset(now)
        if age is not None and th.pose_rate_hz > 0 and pose_rate < th.rate_fraction * th.pose_rate_hz:
            warns.append(f"pose rate {pose_rate:.1f} Hz (expected {th.pose_rate_hz:g})")
        if offset is not None and abs(offset) > th.clock_offset_warn:
            warns.append(f"mocap clock offset {offset:+.3f} s")
        values += [("pose_age_s", _fmt(age)), ("pose_rate_hz", _fmt(pose_rate, 1)),
                   ("pose_clock_offset_s", _fmt(offset, 4))]

        tick_rate = self.ticks.rate(now)
        if th.tick_rate_hz > 0 and self.ticks.count > 0 and tick_rate < th.rate_fraction * th.tick_rate_hz:
            warns.append(f"tick rate {tick_rate:.1f} Hz (expected {th.tick_rate_hz:g})")
        values.append(("tick_rate_hz", _fmt(tick_rate, 1)))

        if self.neighbours:
            heard = []
            nb_values: list[tuple[str, str]] = []
            for nb, stats in self.heard.items():
                nb_age = stats.age(now)
                nb_off = stats.clock_offset(now)
                if nb_age is not None and abs(nb_age) <= th.neighbour_timeout:
                    heard.append(nb)
                if nb_off is not None and abs(nb_off) > th.clock_offset_warn:
                    warns.append(f"clock offset to {nb} {nb_off:+.3f} s")
                nb_values += [(f"neighbour.{nb}.age_s", _fmt(nb_age)),
                              (f"neighbour.{nb}.clock_offset_s", _fmt(nb_off, 4))]
            missing = [nb for nb in self.neighbours if nb not in heard]
            if missing:
                warns.append(f"not hearing {', '.join(missing)}")
            values += [("neighbours_expected", ",".join(self.neighbours)),
                       ("neighbours_heard", ",".join(heard)), *nb_values]

        if self.others:
            fresh = [o for o, s in self.other_poses.items()
                     if (a := s.age(now)) is not None and abs(a) <= th.stale_timeout]
            if not fresh:
                whom = " or ".join(self.others) if len(self.others) <= 2 else "any defender"
                warns.append(f"no fresh pose of {whom}")
            values.append(("others_fresh", ",".join(fresh)))

        rejected = {str(k): int(v) for k, v in (rejected or {}).items() if v}
        new = {k: v - self._last_rejected.get(k, 0) for k, v in rejected.items()}
        new = {k: v for k, v in new.items() if v > 0}
        if new:
            warns.append("dropped " + ", ".join(f"{v} {k}" for k, v in sorted(new.items())))
        self._last_rejected = rejected
        values += [(f"rejected.{k}", str(v)) for k, v in sorted(rejected.items())]

        if self.battery is not None:
            b = self.battery
            if math.isfinite(b.percentage):
                values.append(("battery_percent", f"{100.0 * b.percentage:.0f}"))
                if b.percentage < th.battery_error:
                    errors.append(f"battery {100 * b.percentage:.0f}%")
                elif b.percentage < th.battery_warn:
                    warns.append(f"battery {100 * b.percentage:.0f}%")
            if math.isfinite(b.voltage):
                values.append(("battery_voltage_v", f"{b.voltage:.2f}"))
            if now - b.t_recv > th.battery_timeout:
                warns.append(f"battery_state silent for {now - b.t_recv:.1f} s")
        values += list(extra_values)

        level = Level.ERROR if errors else Level.WARN if warns else Level.OK
        message = "; ".join(errors + warns) or "OK"
        return HealthReport(name or f"formpursuit/{self.robot}/{self.role}", self.robot, level, message,
                            tuple(values))


@dataclass
class _Heard:
    report: HealthReport
    t_recv: float


@dataclass
class TeamHealth:
    """The latest report of every robot of a team, and what keeps the episode from starting.

    Args:
        defenders: the defenders' names; each must be heard by every other defender.
        others: further robots that must report (the attacker; empty when nobody runs its node).
        max_report_age: a report older than this counts as missing (the robots report at ~1 Hz) [s].
    """

    defenders: Sequence[str]
    others: Sequence[str] = ()
    max_report_age: float = 3.0
    latest: dict[str, _Heard] = field(default_factory=dict)

    @property
    def robots(self) -> list[str]:
        return [*self.defenders, *self.others]

    def receive(self, report: HealthReport, t_recv: float) -> None:
        """A robot's report (the simulator's reports of its bases, role ``base``, are not robots' own)."""
        if report.value("role") in ("defender", "attacker") and report.hardware_id in self.robots:
            self.latest[report.hardware_id] = _Heard(report, t_recv)

    def problems(self, now: float) -> list[str]:
        """Why the team may not start (empty: every robot is healthy), one sentence per problem."""
        out: list[str] = []
        fresh: dict[str, HealthReport] = {}
        for robot in self.robots:
            got = self.latest.get(robot)
            if got is None:
                out.append(f"{robot}: no health report yet")
            elif now - got.t_recv > self.max_report_age:
                out.append(f"{robot}: last health report {now - got.t_recv:.1f} s ago")
            else:
                fresh[robot] = got.report
                if got.report.level >= Level.ERROR:
                    out.append(f"{robot}: {got.report.message}")
        for d in self.defenders:
            deaf = [o for o in self.defenders
                    if o != d and o in fresh and d not in fresh[o].names("neighbours_heard")]
            if deaf:
                out.append(f"{d}: not heard by {', '.join(deaf)}")
        return out

    def warnings(self, now: float) -> list[str]:
        """The ``WARN`` messages of the fresh reports (they do not hold the start)."""
        return [f"{r}: {h.report.message}" for r, h in self.latest.items()
                if now - h.t_recv <= self.max_report_age and h.report.level == Level.WARN]


def base_report(robot: str, cmd_age: float | None, commands: int, beyond_limits: int, running: bool,
                keeps_driving: bool, silence_warn: float = 0.5) -> HealthReport:
    """The simulator's report on one simulated base: ``cmd_age`` [s] since its last ``cmd_vel`` (``None``:
    none yet), how many it took and how many were beyond the commanded limits.  ``WARN`` while the episode
    runs and no command came for ``silence_warn`` (a base that ``keeps_driving`` drives its last one on)."""
    warns = []
    if running and (cmd_age is None or cmd_age > silence_warn):
        since = "ever" if cmd_age is None else f"for {cmd_age:.2f} s"
        warns.append(f"no cmd_vel {since}" + ("; the base keeps driving its last command" if keeps_driving
                                             else ""))
    if beyond_limits:
        warns.append(f"{beyond_limits} commands beyond the commanded limits")
    values = (("role", "base"), ("robot", robot), ("cmd_age_s", _fmt(cmd_age)), ("commands", str(commands)),
              ("beyond_limits", str(beyond_limits)))
    return HealthReport(f"formpursuit/{robot}/base", robot, Level.WARN if warns else Level.OK,
                        "; ".join(warns) or "OK", values)
