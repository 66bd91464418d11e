"""Damped double integrators with input saturation (Section II), integrated exactly over a step.

``p' = v``, ``v' = u - C v`` with ``u`` held constant over the step.  The linear part has the closed form

    v(t) = u/C + (v0 - u/C) e^{-C t}
    p(t) = p0 + (u/C) t + (v0 - u/C) (1 - e^{-C t}) / C

so no sub-steps are needed, and a speed below ``u_max / C`` stays below it (``v(t)`` is a convex
combination of ``v0`` and ``u / C``).  All arrays carry any leading batch shape and a last axis of 2.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

EPS = 1e-9


def saturate(u: Array, u_max: float) -> Array:
    """Scale each 2-vector down to norm ``u_max`` if longer (input saturation, Section II)."""
    norm = np.linalg.norm(u, axis=-1, keepdims=True)
    scale = np.minimum(1.0, u_max / np.maximum(norm, EPS))
    return u * scale


def integrate(p: Array, v: Array, u: Array, drag: float, dt: float) -> tuple[Array, Array]:
    """Exact step of ``p' = v, v' = u - C v`` with constant ``u``: returns ``(p_next, v_next)`` [m, m/s]."""
    decay = math.exp(-drag * dt)
    v_inf = u / drag
    dv = v - v_inf
    v_next = v_inf + dv * decay
    p_next = p + v_inf * dt + dv * ((1.0 - decay) / drag)
    return p_next, v_next


def clamp_to_field(p: Array, v: Array, half_x: float, half_y: float) -> tuple[Array, Array]:
    """Keep positions in ``[-half_x, half_x] x [-half_y, half_y]``; zero the outward velocity at a wall."""
    lim = np.array([half_x, half_y])
    over = p > lim
    under = p < -lim
    p_out = np.clip(p, -lim, lim)
    v_out = np.where((over & (v > 0)) | (under & (v < 0)), 0.0, v)
    return p_out, v_out


def wrap_angle(a: Array | float) -> Array:
    """Wrap angles to ``[-pi, pi)`` [rad]."""
    return np.mod(np.asarray(a) + np.pi, 2 * np.pi) - np.pi
