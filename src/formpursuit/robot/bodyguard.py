"""The robot's collision filter, as pure logic (no ROS): the last stage of its safety layer.

:class:`formpursuit.robot.safety.SafetyGate` decides *whether* a command may drive the base; this decides
*how*: every command the gate lets through, and the one the base is still holding, passes through the
collision filter of :func:`formpursuit.world.bodies.unicycle_filter`, computed from the motion-capture
poses of the robot itself and of the bodies it must not touch (its teammates; the capture, a defender
touching the attacker, is the one contact allowed, so a defender's guard does not list the attacker).
Whatever commands the robot (a policy, the commander, a bug upstream), it cannot drive its body into a
listed body or a wall.

Poses age: without a pose of its own younger than ``pose_timeout`` the robot cannot know where it is, and
the guard says zero.  A neighbour's last pose is kept however old (a body that vanished from motion capture
is still avoided where it was last seen: the cautious side).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from formpursuit.world.bodies import UnicycleBarrier, unicycle_filter
from formpursuit.world.unicycle import UnicycleLimits

DEFAULT_POSE_TIMEOUT_S = 0.5
"""A robot whose own pose is older than this [s] stops (its guard cannot place it)."""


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
    """

    rules: UnicycleBarrier
    limits: UnicycleLimits
    avoid: dict[str, float]
    pose_timeout: float = DEFAULT_POSE_TIMEOUT_S
    counts: dict[str, int] = field(default_factory=dict)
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

    def _count(self, why: str) -> None:
        self.counts[why] = self.counts.get(why, 0) + 1

    def apply(self, now: float, v: float, omega: float) -> Guarded:
        """The command ``(v, omega)`` as the base may run it at ``now``."""
        if v == 0.0 and omega == 0.0:
            return Guarded(0.0, 0.0)  # standing still meets every condition while the gaps are open
        if not self.has_pose(now):
            self._count("no_pose")
            return Guarded(0.0, 0.0, "no_pose")
        assert self._own is not None
        names = sorted(self._others)
        poses = np.array([self._others[k] for k in names]).reshape(-1, 3)
        radii = np.array([self.avoid[k] for k in names])
        _, x, y, yaw = self._own
        fv, fo, changed = unicycle_filter((x, y, yaw), v, omega, poses, radii, self.rules, self.limits.v_max,
                                          self.limits.omega_max)
        if not changed:
            return Guarded(v, omega)
        why = "no_safe_command" if fv == 0.0 and fo == 0.0 else "filtered"
        self._count(why)
        return Guarded(fv, fo, why)


__all__ = ["DEFAULT_POSE_TIMEOUT_S", "BodyGuard", "Guarded"]
