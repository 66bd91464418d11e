"""The geometry of the live view: each defender's arc from its own shape estimate, and circles.

``F(theta, n)`` (``formpursuit.world.formation``) puts the n slots on a circular arc: successive segments
of length ``zeta`` turn by ``delta = beta / (n - 1)``, so they are chords of one circle of radius
``zeta / (2 sin(|delta| / 2))``, each subtending the central angle ``delta``, and the arc from the first
slot to the last spans ``beta`` (signed, counter-clockwise positive).  ``beta = 0`` is a straight line.
:func:`arc_of` gives that circle (centre, radius, start angle, span) and the slots; :func:`arc_points`
samples the arc for a line strip; :func:`circle_points` samples a circle (protected disk, capture and
communication radii).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formpursuit.world.formation import BETA, PHI, THETA_DIM, ZETA, formation

__all__ = ["Arc", "arc_of", "arc_points", "circle_points"]

STRAIGHT = 1e-9
"""``|beta / (n - 1)|`` below this is a straight line [rad]."""


@dataclass(frozen=True)
class Arc:
    """The arc of one estimate: ``slots [n, 2]``; for a bent arc ``centre``, ``radius`` [m], the angle of
    the first slot about the centre ``start`` and the signed ``span`` [rad] to the last slot; a straight
    arc (``beta`` = 0 or n = 1) has ``radius`` = inf and ``centre`` None."""

    slots: NDArray[np.float64]
    centre: NDArray[np.float64] | None
    radius: float
    start: float
    span: float

    @property
    def straight(self) -> bool:
        return self.centre is None


def arc_of(theta: ArrayLike, n: int) -> Arc:
    """The arc of the estimate ``theta = [p_cx, p_cy, phi, zeta, beta]`` for a team of ``n``."""
    th = np.asarray(theta, dtype=np.float64).reshape(THETA_DIM)
    if not np.all(np.isfinite(th)):
        raise ValueError(f"theta must be finite, got {th.tolist()}")
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    slots = np.asarray(formation(th, n), dtype=np.float64)
    if n == 1:
        return Arc(slots, None, math.inf, 0.0, 0.0)
    delta = float(th[BETA]) / (n - 1)
    if abs(delta) < STRAIGHT:
        return Arc(slots, None, math.inf, 0.0, 0.0)
    zeta = float(th[ZETA])
    radius = abs(zeta) / (2.0 * math.sin(abs(delta) / 2.0))
    # the first chord: q_1 -> q_2 along psi_2; the centre lies to its left when the arc turns left
    psi2 = float(th[PHI]) + math.pi / 2 + (2 * 2 - n - 2) / (2.0 * (n - 1)) * float(th[BETA])
    mid = 0.5 * (slots[0] + slots[1])
    sign = math.copysign(1.0, delta) * math.copysign(1.0, zeta)
    normal = np.array([math.cos(psi2 + math.pi / 2), math.sin(psi2 + math.pi / 2)])
    centre = mid + sign * radius * math.cos(abs(delta) / 2.0) * normal
    start = math.atan2(slots[0, 1] - centre[1], slots[0, 0] - centre[0])
    return Arc(slots, centre, radius, start, float(th[BETA]))


def arc_points(arc: Arc, samples: int = 32) -> NDArray[np.float64]:
    """``[samples, 2]`` points along the arc from the first slot to the last (a straight arc: the segment
    between them)."""
    if samples < 2:
        raise ValueError(f"samples must be >= 2, got {samples}")
    t = np.linspace(0.0, 1.0, samples)
    if arc.centre is None:
        return arc.slots[0] + t[:, None] * (arc.slots[-1] - arc.slots[0])
    ang = arc.start + t * arc.span
    return arc.centre + arc.radius * np.stack([np.cos(ang), np.sin(ang)], axis=-1)


def circle_points(centre: ArrayLike, radius: float, samples: int = 48) -> NDArray[np.float64]:
    """``[samples + 1, 2]`` points of a closed circle (the last repeats the first)."""
    if samples < 3:
        raise ValueError(f"samples must be >= 3, got {samples}")
    c = np.asarray(centre, dtype=np.float64).reshape(2)
    ang = np.linspace(0.0, 2.0 * math.pi, samples + 1)
    return c + radius * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
