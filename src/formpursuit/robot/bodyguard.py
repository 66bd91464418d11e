"""The robot's collision filter, as pure logic (no ROS): the last stage of its safety layer.

:class:`formpursuit.robot.safety.SafetyGate` decides *whether* a command may drive the base; this decides
*how*: every command the gate lets through, and the one the base is still holding, passes through the
collision filter of :func:`formpursuit.world.bodies.unicycle_filter`, computed from the motion-capture
poses of the robot itself and of the bodies it must not touch (its teammates; the capture, a defender
touching the attacker, is the one contact allowed, so a defender's guard does not list the attacker).
Whatever commands the robot (a policy, the commander, a bug upstream), it cannot drive its body into a
listed body or a wall.

Poses age: without a pose of its own younger than ``pose_timeout`` the robot cannot know where it is, and
the guard says zero.  Until every body it must avoid has been seen once it says zero too (an unseen body
could stand anywhere).  A neighbour's last pose is kept however old (a body that vanished from motion
capture is still avoided where it was last seen: the cautious side).

A base keeps driving its last command, so the guard is asked again while a command is held, not only
when one arrives: :class:`HeldCommand` remembers what the gate let through and says when the guard, with
the newer poses, would now send the base something else (a neighbour came closer, the own pose went stale,
or a neighbour moved away and the command may run unfiltered again).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from formpursuit.world.bodies import UnicycleBarrier, unicycle_filter
from formpursuit.world.unicycle import UnicycleLimits

DEFAULT_POSE_TIMEOUT_S = 0.5
"""A robot whose own pose is older than this [s] stops (its guard cannot place it)."""

_NAME = re.compile(r"[A-Za-z0-9_]+\Z")


def parse_avoid(text: str, own: str = "") -> dict[str, float]:
    """The bodies to avoid as the safety node's parameter gives them, ``"d1:0.105,d2:0.105"``, as
    ``{name: radius [m]}``; empty text: none.  A clear :class:`ValueError` for a malformed entry, a name
    given twice, a radius that is not a finite number >= 0, or the robot ``own`` itself."""
    out: dict[str, float] = {}
    for part in (p.strip() for p in text.split(",") if p.strip()):
        name, sep, radius = (s.strip() for s in part.partition(":"))
        try:
            r = float(radius) if sep else math.nan
        except ValueError:
            r = math.nan
        if not sep or not _NAME.match(name) or not (math.isfinite(r) and r >= 0.0):
            raise ValueError(f"avoid {text!r}: expected name:radius pairs (a name of letters, digits, '_'; a "
                             f"radius >= 0 in m), e.g. d1:0.105,d2:0.105; got {part!r}")
        if name in out:
            raise ValueError(f"avoid {text!r}: {name} is given twice")
        if own and name == own:
            raise ValueError(f"avoid {text!r}: {own} cannot avoid itself")
        out[name] = r
    return out


@dataclass(frozen=True)
class Guarded:
    """What the guard made of a command: ``v`` [m/s], ``omega`` [rad/s], and whether it changed it
    (``why``: ``""`` unchanged, ``"filtered"``, ``"no_pose"``, ``"no_safe_command"``)."""

    v: float
    omega: float
    why: str = ""

    @property
    def changed(self) -> bool:
        return bool(self.why)


@dataclass
class BodyGuard:
    """One robot's collision filter over the poses it hears.

    Args:
        rules: the filter's numbers (:class:`formpursuit.world.bodies.UnicycleBarrier`).
        limits: the base's limits; a filtered command stays within them.
        avoid: the bodies to keep clear of, name -> radius [m].
        pose_timeout: without an own pose this recent the guard says zero [s].
        share: the part of each pair's condition this robot takes (0.5 between robots that all filter;
            1 against bodies that do not filter against it, as the attacker's guard against the defenders).
    """

    rules: UnicycleBarrier
    limits: UnicycleLimits
    avoid: dict[str, float]
    pose_timeout: float = DEFAULT_POSE_TIMEOUT_S
    share: float = 0.5
    _own: tuple[float, float, float, float] | None = field(default=None, repr=False)  # t, x, y, yaw
    _others: dict[str, tuple[float, float, float]] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        r = self.rules
        for name, value in (("gamma", r.gamma), ("lead", r.lead), ("sense_range", r.sense_range),
                            ("pose_timeout", self.pose_timeout)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        for name, value in (("radius", r.radius), ("margin", r.margin), ("half_x", r.half_x),
                            ("half_y", r.half_y), *((f"radius of {k}", v) for k, v in self.avoid.items())):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not (math.isfinite(self.share) and 0.0 < self.share <= 1.0):
            raise ValueError(f"share must be in (0, 1], got {self.share!r}")

    def own_pose(self, now: float, x: float, y: float, yaw: float) -> None:
        """The robot's own pose, heard at ``now`` [s]; a non-finite one is ignored (the old one ages)."""
        if all(math.isfinite(c) for c in (x, y, yaw)):
            self._own = (now, float(x), float(y), float(yaw))

    def other_pose(self, name: str, x: float, y: float, yaw: float) -> None:
        """The pose of body ``name`` (ignored unless listed in ``avoid``, or non-finite)."""
        if name in self.avoid and all(math.isfinite(c) for c in (x, y, yaw)):
            self._others[name] = (float(x), float(y), float(yaw))

    def has_pose(self, now: float) -> bool:
        return self._own is not None and now - self._own[0] <= self.pose_timeout

    def apply(self, now: float, v: float, omega: float) -> Guarded:
        """The command ``(v, omega)`` as the base may run it at ``now``."""
        if v == 0.0 and omega == 0.0:
            return Guarded(0.0, 0.0)  # standing still meets every condition while the gaps are open
        if not self.has_pose(now):
            return Guarded(0.0, 0.0, "no_pose")
        if len(self._others) < len(self.avoid):  # a body never seen could stand anywhere
            return Guarded(0.0, 0.0, "unseen_body")
        assert self._own is not None
        names = sorted(self._others)
        poses = np.array([self._others[k] for k in names]).reshape(-1, 3)
        radii = np.array([self.avoid[k] for k in names])
        _, x, y, yaw = self._own
        fv, fo, changed = unicycle_filter((x, y, yaw), v, omega, poses, radii, self.rules, self.limits.v_max,
                                          self.limits.omega_max, self.share)
        if not changed:
            return Guarded(v, omega)
        why = "no_safe_command" if fv == 0.0 and fo == 0.0 else "filtered"
        return Guarded(fv, fo, why)


@dataclass
class HeldCommand:
    """The command a base is holding, kept under its guard.

    The safety layer hands over every command of its gate (:meth:`command`), and asks on its own timer
    (:meth:`recheck`) whether the base should now get another one.  A zero from the gate (e-stop, timeout,
    shutdown) stays zero and ends the hold (:meth:`clear`): nothing is re-sent until the gate forwards a
    new command.
    """

    guard: BodyGuard
    _asked: tuple[float, float] | None = field(default=None, repr=False)
    """What the gate let through and still drives the base (``None``: nothing, or zero)."""
    _sent: tuple[float, float] = field(default=(0.0, 0.0), repr=False)
    """What the base was last sent."""

    def command(self, now: float, v: float, omega: float) -> Guarded:
        """The gate forwarded ``(v, omega)`` at ``now``: what to send the base."""
        if v == 0.0 and omega == 0.0:
            self.clear()
            return Guarded(0.0, 0.0)
        out = self.guard.apply(now, v, omega)
        self._asked, self._sent = (v, omega), (out.v, out.omega)
        return out

    def clear(self) -> None:
        """The gate said zero (or nothing drives the base any more): no command is held."""
        self._asked, self._sent = None, (0.0, 0.0)

    def recheck(self, now: float) -> Guarded | None:
        """The held command through the guard again at ``now``: what to send if it differs from what the
        base holds, else ``None``."""
        if self._asked is None:
            return None
        out = self.guard.apply(now, *self._asked)
        if (out.v, out.omega) == self._sent:
            return None
        self._sent = (out.v, out.omega)
        return out


__all__ = ["DEFAULT_POSE_TIMEOUT_S", "BodyGuard", "Guarded", "HeldCommand", "parse_avoid"]
