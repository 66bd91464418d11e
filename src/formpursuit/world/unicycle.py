"""Differential-drive (unicycle) bases: planar velocity -> ``(v, omega)``, and the exact pose update.

The paper's robots are damped double integrators; TurtleBot3 bases take a forward speed ``v`` and a turn
rate ``omega`` (docs/paper.md #10; the paper cites Zhao 2017 for the conversion).  The conversion used here
is the usual heading controller: with the heading error ``e = wrap(atan2(v_des) - yaw)``,

    omega = clip(k_w e, -omega_max, omega_max)
    v     = clip(|v_des| max(0, cos e), 0, v_max)

so a robot facing its desired direction drives straight at ``min(|v_des|, v_max)`` and one facing away
turns in place.  With ``allow_reverse`` the robot may instead back up when the desired direction lies
behind it (the error is then measured from ``yaw + pi``).

The forward model integrates ``x' = v cos yaw, y' = v sin yaw, yaw' = omega`` exactly over a step with
constant ``(v, omega)`` (an arc of a circle, or a straight segment when ``omega = 0``).
No ROS import: the simulator node and the robot nodes call these functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from formpursuit.world.dynamics import wrap_angle

OMEGA_EPS = 1e-9
"""Below this turn rate [rad/s] the arc integration uses the straight-line limit."""


class UnicycleLimits(NamedTuple):
    """Command limits of one base: ``|v| <= v_max`` [m/s], ``|omega| <= omega_max`` [rad/s]."""

    v_max: float
    omega_max: float


TURTLEBOT3_BURGER = UnicycleLimits(0.22, 2.84)
"""TurtleBot3 Burger's nominal limits (its teleop's); its firmware clamps a little lower, at 0.2108 m/s and
2.635 rad/s (:meth:`formpursuit.world.lab_models.TurtleBot3Base.burger`)."""
PAPER_LAB_DEFENDER = UnicycleLimits(0.1, 1.2)
"""The paper's experiment (Sec. V): defenders."""
PAPER_LAB_ATTACKER = UnicycleLimits(0.15, 2.4)
"""The paper's experiment (Sec. V): attacker."""


@dataclass(frozen=True)
class HeadingController:
    """Converts a desired planar velocity [m/s; world frame] into a unicycle command.

    Attributes:
        limits: ``v_max`` [m/s] and ``omega_max`` [rad/s] of the base.
        k_w: heading gain [1/s]: ``omega = k_w e`` before the clip.
        allow_reverse: drive backward when the desired direction is behind the robot.
        v_deadband: below this desired speed [m/s] the robot stops (no turning on noise).
    """

    limits: UnicycleLimits
    k_w: float = 4.0
    allow_reverse: bool = False
    v_deadband: float = 1e-3

    def __post_init__(self) -> None:
        for name, value in (("v_max", self.limits.v_max), ("omega_max", self.limits.omega_max),
                            ("k_w", self.k_w)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.v_deadband) and self.v_deadband >= 0):
            raise ValueError(f"v_deadband must be finite and >= 0, got {self.v_deadband!r}")

    def command(self, v_des: ArrayLike, yaw: float) -> tuple[float, float]:
        """``(v, omega)`` [m/s, rad/s] that steer heading ``yaw`` [rad] toward ``v_des`` ``[2]`` [m/s]."""
        vx, vy = (float(c) for c in np.asarray(v_des, dtype=np.float64).reshape(2))
        if not (math.isfinite(vx) and math.isfinite(vy) and math.isfinite(yaw)):
            raise ValueError(f"non-finite input v_des=({vx}, {vy}), yaw={yaw}")
        speed = math.hypot(vx, vy)
        if speed <= self.v_deadband:
            return 0.0, 0.0
        err = float(wrap_angle(math.atan2(vy, vx) - yaw))
        sign = 1.0
        if self.allow_reverse and math.cos(err) < 0:
            sign = -1.0
            err = float(wrap_angle(err + math.pi))
        om = self.limits.omega_max
        omega = min(om, max(-om, self.k_w * err))
        v = min(self.limits.v_max, speed * max(0.0, math.cos(err)))
        return sign * v, omega


def clamp_command(v: float, omega: float, limits: UnicycleLimits) -> tuple[float, float]:
    """Clip a command to the base's limits (what a base does with a command beyond them)."""
    return (min(limits.v_max, max(-limits.v_max, float(v))),
            min(limits.omega_max, max(-limits.omega_max, float(omega))))


class Pose2D(NamedTuple):
    """Planar pose: position [m; world frame] and heading [rad]."""

    x: float
    y: float
    yaw: float


def integrate_pose(pose: Pose2D, v: float, omega: float, dt: float) -> Pose2D:
    """Exact pose after ``dt`` [s] of constant ``(v, omega)``: an arc of radius ``v / omega``.

    The heading of the result is wrapped to ``[-pi, pi)``.
    """
    x, y, yaw = pose
    if abs(omega) < OMEGA_EPS:
        # The arc's limit; the midpoint heading keeps the error second order in omega.
        mid = yaw + 0.5 * omega * dt
        return Pose2D(x + v * dt * math.cos(mid), y + v * dt * math.sin(mid),
                      float(wrap_angle(yaw + omega * dt)))
    yaw1 = yaw + omega * dt
    r = v / omega
    return Pose2D(x + r * (math.sin(yaw1) - math.sin(yaw)), y - r * (math.cos(yaw1) - math.cos(yaw)),
                  float(wrap_angle(yaw1)))


__all__ = [
    "PAPER_LAB_ATTACKER",
    "PAPER_LAB_DEFENDER",
    "TURTLEBOT3_BURGER",
    "HeadingController",
    "Pose2D",
    "UnicycleLimits",
    "clamp_command",
    "integrate_pose",
]
