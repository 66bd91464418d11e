"""The safety layer between a team's command and a robot's base, as pure logic (no ROS).

A TurtleBot3 base keeps driving its last ``cmd_vel`` when whoever sent it falls silent: its driver writes
each command to the OpenCR board, which stops the wheels only when the driver itself stops talking.  So a
small gate runs on each robot's own computer (``formpursuit_nodes.robot.safety_node``) between the team's
command and the base, and this module is what it decides:

- **fresh commands only**: a command is forwarded if it arrived now and, when it carries a stamp, the stamp
  is at most ``cmd_timeout`` old (or ahead: clocks that disagree are refused too).  Once no command was
  forwarded for ``cmd_timeout`` the gate says *zero*, every period, until a fresh command comes;
- **clamped** to the robot's limits; a non-finite command becomes zero;
- **emergency stop**: each source (the team-wide and the robot's own e-stop topic, or a malformed message
  on either) latches a stop that only a ``release`` from the same source clears.  The robot moves only while
  no source holds a stop, and after a release only commands that *arrived after it* are forwarded (nothing
  sent before or during the stop is replayed);
- **starting**: for a while after it starts (``start_hold_until``) the gate forwards nothing, so that a stop
  still held by its sender reaches it first;
- **shutting down**: once stopped the gate says zero for ever.

Every method takes the time ``now`` [s] of one monotonic clock (the node's), so the state machine is tested
without a clock or a network.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

from formpursuit.episode import EstopAction
from formpursuit.world.unicycle import UnicycleLimits, clamp_command

__all__ = [
    "DEFAULT_CMD_TIMEOUT_S",
    "EstopAction",
    "GateOutput",
    "Reason",
    "SafetyGate",
]

DEFAULT_CMD_TIMEOUT_S = 0.5
"""A command older than this no longer drives the base [s]."""


class Reason(StrEnum):
    """Why the gate said what it said (logged by the node; counted in ``SafetyGate.counts``)."""

    FORWARDED = "forwarded"
    CLAMPED = "clamped"
    NON_FINITE = "non_finite"
    STALE_STAMP = "stale_stamp"
    NO_FRESH_COMMAND = "no_fresh_command"
    ESTOP = "estop"
    STARTING = "starting"
    SHUTDOWN = "shutdown"


@dataclass(frozen=True)
class GateOutput:
    """One command for the base: ``v`` [m/s], ``omega`` [rad/s] and why."""

    v: float
    omega: float
    reason: Reason

    @property
    def is_zero(self) -> bool:
        return self.v == 0.0 and self.omega == 0.0


@dataclass
class SafetyGate:
    """The safety layer's state machine for one robot.

    Args:
        limits: the robot's ``v_max`` [m/s] and ``omega_max`` [rad/s]; commands are clamped to them.
        cmd_timeout: a command drives the base for at most this long after its arrival (and a stamped one is
            refused if its stamp is this far from ``now``) [s], > 0.
        check_stamps: refuse stamped commands whose stamp is stale (``False``: arrival time only, for a
            commander whose clock is not the gate's).
    """

    limits: UnicycleLimits
    cmd_timeout: float = DEFAULT_CMD_TIMEOUT_S
    check_stamps: bool = True
    start_hold_until: float = -math.inf
    """Before this time every command gives zero: a gate that just started has not yet heard the e-stop
    topics (a stop held by a running sender reaches it only once discovery matched them) [s]."""
    holds: dict[str, str] = field(default_factory=dict)
    """The e-stop sources that hold a stop now, with their reason (empty: free to move)."""
    counts: dict[Reason, int] = field(default_factory=dict)
    """How often each reason was given."""
    _last_forward: float = field(default=-math.inf, repr=False)
    _released_at: float = field(default=-math.inf, repr=False)
    _shutdown: bool = field(default=False, repr=False)
    _joining_stamps: dict[str, float] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cmd_timeout) and self.cmd_timeout > 0.0):
            raise ValueError(f"cmd_timeout must be finite and > 0 s, got {self.cmd_timeout!r}")
        v_max, omega_max = (float(x) for x in self.limits)
        if not (math.isfinite(v_max) and math.isfinite(omega_max) and v_max >= 0.0 and omega_max >= 0.0):
            raise ValueError(f"limits must be finite and >= 0, got {tuple(self.limits)}")

    # -- state ----------------------------------------------------------------------------------------
    @property
    def stopped(self) -> bool:
        """True while an e-stop holds or after :meth:`shutdown`: the base gets zero whatever comes."""
        return self._shutdown or bool(self.holds)

    def _out(self, v: float, omega: float, reason: Reason) -> GateOutput:
        self.counts[reason] = self.counts.get(reason, 0) + 1
        return GateOutput(v, omega, reason)

    def _zero(self, reason: Reason) -> GateOutput:
        return self._out(0.0, 0.0, reason)

    # -- inputs ---------------------------------------------------------------------------------------
    def command(self, now: float, v: float, omega: float, stamp: float | None = None) -> GateOutput | None:
        """A team command arrived at ``now``: what to send the base, or ``None`` to send nothing (a stale
        command while already stopping: the periodic zero of :meth:`tick` covers it).

        Non-finite values give zero at once; during an e-stop or after shutdown every command gives zero.
        """
        if self.stopped:
            return self._zero(Reason.SHUTDOWN if self._shutdown else Reason.ESTOP)
        v, omega = float(v), float(omega)
        if not (math.isfinite(v) and math.isfinite(omega)):
            self._last_forward = -math.inf
            return self._zero(Reason.NON_FINITE)
        if now < self.start_hold_until:
            return self._zero(Reason.STARTING)
        if stamp is not None and self.check_stamps:
            if math.isfinite(stamp) and stamp < self._released_at:  # sent before the release: not replayed
                return None
            if not (math.isfinite(stamp) and abs(now - stamp) <= self.cmd_timeout):
                return self._zero(Reason.STALE_STAMP) if self._driving(now) else None
        cv, comega = clamp_command(v, omega, self.limits)
        self._last_forward = now
        return self._out(cv, comega, Reason.CLAMPED if (cv, comega) != (v, omega) else Reason.FORWARDED)

    def _driving(self, now: float) -> bool:
        """Whether the last forwarded command may still drive the base at ``now``."""
        return now - self._last_forward <= self.cmd_timeout

    def tick(self, now: float) -> GateOutput | None:
        """The gate's own period: zero when stopped or when no fresh command came for ``cmd_timeout``
        (every period, so a base that missed one zero gets the next); ``None`` while a fresh command
        drives the base."""
        if self.stopped:
            return self._zero(Reason.SHUTDOWN if self._shutdown else Reason.ESTOP)
        if self._driving(now):
            return None
        return self._zero(Reason.NO_FRESH_COMMAND)

    def estop(self, now: float, source: str, action: EstopAction | str,
              reason: str = "", stamp: float | None = None) -> GateOutput | None:
        """An e-stop message from ``source`` (a topic, say): ``stop`` latches a hold and gives zero at once;
        ``release`` clears this source's hold (others stay) and forgets every command forwarded before it.
        Returns the zero to send now for a stop, ``None`` for a release (or an ignored message).

        ``stamp`` (the sender's) orders only what arrives while the gate is starting: a gate that joins
        late receives the history of *every* sender on the topic at once (transient local keeps each
        sender's last message), in no defined order, so there the newest stamp per source is the state (a
        stop released later by another sender is not re-applied).  After the start every message counts
        in the order it arrives: a live stop is never ignored, whatever its sender's clock says."""
        act = EstopAction(action)
        if stamp is not None and math.isfinite(stamp) and now < self.start_hold_until:
            if stamp < self._joining_stamps.get(source, -math.inf):
                return None
            self._joining_stamps[source] = stamp
        if act is EstopAction.STOP:
            self.holds[source] = reason or "e-stop"
            self._last_forward = -math.inf
            return self._zero(Reason.ESTOP)
        if self.holds.pop(source, None) is not None:
            self._released_at = now
            self._last_forward = -math.inf
        return None

    def shutdown(self) -> GateOutput:
        """The node is stopping: zero now and for ever."""
        self._shutdown = True
        self._last_forward = -math.inf
        return self._zero(Reason.SHUTDOWN)
