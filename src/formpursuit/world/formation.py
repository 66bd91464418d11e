"""The 5-parameter arc formation ``F(theta, n)`` (Section III-A, typo fixed: docs/paper.md #2), its Jacobian.

``theta = [p_cx, p_cy, phi, zeta, beta]``: centroid [m], direction [rad], spacing [m], opening [rad].

    psi_i = phi + pi/2 + (2 i - n - 2) beta / (2 (n - 1)),   i = 2..n
    q_1 = 0,  q_i = q_{i-1} + zeta [cos psi_i, sin psi_i]
    p_i* = p_c + q_i - mean_k q_k

Successive segments turn by ``beta / (n - 1)``.  ``beta = 0`` is a straight line across direction ``phi``
(perpendicular to it); **negative** ``beta`` bends the ends toward ``phi``, wrapping the arc around a target
that lies in direction ``phi``; ``beta = -2 pi (n - 1) / n`` closes a regular n-gon whose circumradius is
``zeta / (2 sin(pi / n))``.  ``p_c`` is the centroid of the slots, not the centre of the arc's circle.

The reference is :func:`formation` with :func:`formation_jacobian` and :func:`reference_velocity`.  Beside it,
two fast forms of the same numbers (``tests/test_equations.py`` holds them to the reference):
:func:`own_slot_reference` (each defender's own slot of its own estimate, without the ``n x n`` slots) and
:class:`ComplexFormation` (the slots as complex numbers, for the expert's rollout), with
:func:`slots_scalar`, its scalar form for the expert's compiled cost.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from formpursuit.world.compiled import scalar
from formpursuit.world.dynamics import Array

THETA_DIM = 5
PC, PHI, ZETA, BETA = slice(0, 2), 2, 3, 4

CArray = NDArray[np.complex128]


@functools.lru_cache(maxsize=64)
def _coefficients(n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``c_k = (2k - n - 2) / (2 (n - 1))`` for segments k = 2..n, and the centring matrix.

    Returns ``(c [n-1], M [n, n-1])`` with ``q_i - mean q = sum_k M[i, k] * seg_k``.
    """
    k = np.arange(2, n + 1)
    c = (2 * k - n - 2) / (2.0 * (n - 1))
    lower = np.tril(np.ones((n, n - 1)), k=-1)  # q_i = sum_{k < i} seg_k (segments indexed from 0)
    m = lower - lower.mean(axis=0, keepdims=True)
    c.setflags(write=False)
    m.setflags(write=False)
    return c, m


def closed_ring_beta(n: int) -> float:
    """The opening ``beta`` that closes the arc into a regular ring around direction ``phi`` [rad]."""
    return -2.0 * math.pi * (n - 1) / n


def ring_radius(zeta: float | Array, n: int) -> float | Array:
    """Circumradius of the closed ring of n slots with spacing ``zeta`` [m]."""
    return zeta / (2.0 * math.sin(math.pi / n))


def ring_spacing(radius: float | Array, n: int) -> float | Array:
    """The spacing ``zeta`` [m] of the closed ring of n slots with circumradius ``radius``: the inverse of
    :func:`ring_radius`."""
    return radius * 2.0 * np.sin(np.pi / n)


def formation(theta: Array, n: int) -> Array:
    """Reference positions ``F(theta, n)`` [m; world frame]: ``theta [..., 5]`` -> ``[..., n, 2]``."""
    pc = theta[..., None, PC]
    if n == 1:
        return np.broadcast_to(pc, (*theta.shape[:-1], 1, 2)).copy()
    c, m = _coefficients(n)
    psi = theta[..., PHI, None] + np.pi / 2 + c * theta[..., BETA, None]  # [..., n-1]
    seg = theta[..., ZETA, None, None] * np.stack([np.cos(psi), np.sin(psi)], axis=-1)  # [..., n-1, 2]
    return pc + np.matmul(m, seg)


def formation_slot(theta: Array, n: int, slot: np.ndarray) -> Array:
    """Reference of one slot per batch element: ``theta [..., 5]``, ``slot [...]`` (int) -> ``[..., 2]``."""
    full = formation(theta, n)
    return np.take_along_axis(full, slot[..., None, None], axis=-2)[..., 0, :]


def formation_jacobian(theta: Array, n: int) -> Array:
    """``dF_i / dtheta`` for every slot: ``theta [..., 5]`` -> ``[..., n, 2, 5]``."""
    out = np.zeros((*theta.shape[:-1], n, 2, THETA_DIM))
    out[..., 0, 0] = 1.0
    out[..., 1, 1] = 1.0
    if n == 1:
        return out
    c, m = _coefficients(n)
    psi = theta[..., PHI, None] + np.pi / 2 + c * theta[..., BETA, None]
    unit = np.stack([np.cos(psi), np.sin(psi)], axis=-1)  # d seg / d zeta
    perp = theta[..., ZETA, None, None] * np.stack([-np.sin(psi), np.cos(psi)], axis=-1)  # d seg / d psi
    out[..., PHI] = np.matmul(m, perp)
    out[..., ZETA] = np.matmul(m, unit)
    out[..., BETA] = np.matmul(m, perp * c[:, None])
    return out


def own_slot_reference(theta: Array, theta_dot: Array, slots: np.ndarray | None = None,
                       team: int | None = None) -> tuple[Array, Array]:
    """Slot ``i`` of ``F(theta_i, n)`` and its velocity, for estimates ``theta [..., n, 5]``.

    The same numbers as ``formation(theta, n)[..., i, i, :]`` and ``reference_velocity`` on the diagonal,
    without building the ``n x n`` slots every defender does not use; returns ``([..., n, 2], [..., n, 2])``.
    ``slots [n]`` (int) and ``team``: row ``r`` takes slot ``slots[r]`` of ``F(theta_r, team)`` instead (a
    robot that holds its own estimate among its neighbours', a team reformed after a loss); with
    ``slots = arange(n)`` and ``team = n`` the numbers are the same.
    """
    n = theta.shape[-2] if team is None else int(team)
    pc = theta[..., PC]
    if n == 1:
        return pc.copy(), theta_dot[..., PC].copy()
    c, m = _coefficients(n)
    if slots is not None:
        m = m[np.asarray(slots, dtype=np.int64)]
    psi = theta[..., PHI, None] + np.pi / 2 + c * theta[..., BETA, None]  # [..., n, n-1]
    unit = np.stack([np.cos(psi), np.sin(psi)], axis=-1)  # [..., n, n-1, 2]
    perp = np.stack([-unit[..., 1], unit[..., 0]], axis=-1)
    w = m[..., None]  # row i of M weighs defender i's own segments
    ref = pc + (w * theta[..., ZETA, None, None] * unit).sum(axis=-2)
    turn = theta_dot[..., PHI, None] + c * theta_dot[..., BETA, None]  # psi' per segment
    seg_dot = theta_dot[..., ZETA, None, None] * unit + (theta[..., ZETA, None] * turn)[..., None] * perp
    vel = theta_dot[..., PC] + (w * seg_dot).sum(axis=-2)
    return ref, vel


class ComplexFormation:
    """``F(theta, n)`` on complex points (``x + i y``) for the expert's rollout: fewer numpy calls.

    ``exp(i psi)`` is built from one ``cos`` and one ``sin`` written into the real and imaginary parts
    (cheaper than the complex ``exp``), and the centring matrix ``M`` is applied as one complex matmul.
    """

    def __init__(self, n: int) -> None:
        if n < 1:
            raise ValueError(f"need at least one slot, got n={n}")
        self.n = n
        if n > 1:
            self.c, m = _coefficients(n)
            self.mt = m.T.astype(np.complex128)  # [n-1, n]: slots = seg @ mt

    def __call__(self, theta: Array) -> tuple[CArray, CArray]:
        """Slots and centroid ``p_c``: ``theta [..., 5]`` -> ``([..., n], [...])`` complex [m]."""
        pc = theta[..., 0] + 1j * theta[..., 1]
        if self.n == 1:
            return pc[..., None], pc
        psi = (theta[..., 2:3] + np.pi / 2) + self.c * theta[..., 4:5]
        unit = np.empty(psi.shape, dtype=np.complex128)
        np.cos(psi, out=unit.real)
        np.sin(psi, out=unit.imag)
        return ((unit * theta[..., 3:4]) @ self.mt) + pc[..., None], pc


def reference_velocity(theta: Array, theta_dot: Array, n: int) -> Array:
    """Velocity of every slot ``dF/dtheta theta'`` [m/s]: ``[..., 5], [..., 5]`` -> ``[..., n, 2]``."""
    return np.einsum("...idk,...k->...id", formation_jacobian(theta, n), theta_dot)


@scalar
def own_slot_scalar(
    theta: Array, theta_dot: Array, i: int, c: Array, m: Array
) -> tuple[float, float, float, float]:
    """:func:`own_slot_reference` of defender ``i`` from its estimate and rate ``[5]``, with
    ``c, m = _coefficients(n)``: ``(x, y, vx, vy)`` of its slot, in the reference's order of operations."""
    n = m.shape[0]
    if n == 1:
        return theta[0], theta[1], theta_dot[0], theta_dot[1]
    zeta, zeta_dot = theta[ZETA], theta_dot[ZETA]
    sx = 0.0
    sy = 0.0
    wx = 0.0
    wy = 0.0
    for k in range(n - 1):
        psi = theta[PHI] + np.pi / 2 + c[k] * theta[BETA]
        cos, sin = math.cos(psi), math.sin(psi)
        w = m[i, k]
        sx += w * zeta * cos
        sy += w * zeta * sin
        spin = zeta * (theta_dot[PHI] + c[k] * theta_dot[BETA])
        wx += w * (zeta_dot * cos + spin * -sin)
        wy += w * (zeta_dot * sin + spin * cos)
    return theta[0] + sx, theta[1] + sy, theta_dot[0] + wx, theta_dot[1] + wy


@scalar
def slots_scalar(theta: Array, c: Array, m: Array, xs: Array, ys: Array) -> None:
    """:class:`ComplexFormation`'s slots of one estimate ``[5]`` written into ``xs, ys [n]``, with
    ``c, m = _coefficients(n)``: the segments ``zeta (cos psi_k, sin psi_k)``, then slot ``i`` as
    ``sum_k seg_k M[i, k]`` in segment order, plus ``p_c``.  (The complex form sums through a BLAS matmul,
    whose order is the library's, so the two agree to rounding.)"""
    n = xs.shape[0]
    if n == 1:
        xs[0] = theta[0]
        ys[0] = theta[1]
        return
    for i in range(n):
        xs[i] = 0.0
        ys[i] = 0.0
    for k in range(n - 1):
        psi = (theta[PHI] + np.pi / 2) + c[k] * theta[BETA]
        sx = math.cos(psi) * theta[ZETA]
        sy = math.sin(psi) * theta[ZETA]
        for i in range(n):
            xs[i] += sx * m[i, k]
            ys[i] += sy * m[i, k]
    for i in range(n):
        xs[i] += theta[0]
        ys[i] += theta[1]
