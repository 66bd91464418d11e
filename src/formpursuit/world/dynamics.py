"""Damped double integrators with input saturation (Section II), integrated exactly over a step.

``p' = v``, ``v' = u - C v`` with ``u`` held constant over the step.  The linear part has the closed form

    v(t) = u/C + (v0 - u/C) e^{-C t}
    p(t) = p0 + (u/C) t + (v0 - u/C) (1 - e^{-C t}) / C

so no sub-steps are needed, and a speed below ``u_max / C`` stays below it (``v(t)`` is a convex
combination of ``v0`` and ``u / C``).  All arrays carry any leading batch shape and a last axis of 2.

This module is also where the world's equations get the few array operations they need.  ``saturate``,
``integrate`` and ``scaled_unit`` here, and eq. 1 in :mod:`formpursuit.world.attacker`, take a namespace
argument ``xp``: :data:`NUMPY` (the default) or :func:`torch_ops` (the structured model network trains
through the same formulas).  So each formula is written once and runs on numpy arrays or torch tensors.
Torch is imported only when :func:`torch_ops` is first called, so the simulator never loads it.

The one rule for a direction at a zero vector (docs/paper.md #12): a norm that a vector is divided by is
floored at :data:`EPS`, so ``x / max(|x|, EPS)`` is zero at ``x = 0`` and goes to zero continuously below
``EPS``.  Every path (numpy, torch, the expert's complex-number fast path) uses it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from formpursuit.world.compiled import scalar

if TYPE_CHECKING:
    from torch import Tensor

Array = NDArray[np.float64]

A = TypeVar("A", NDArray[np.float64], "Tensor")
"""A numpy array or a torch tensor (what a function with an ``xp`` argument takes and returns)."""

EPS = 1e-9
"""Floor of a norm before it divides a vector [m, m/s, m/s^2]: far below every length of the problem."""


class ArrayOps(NamedTuple):
    """The array operations the equations use, for one array library.

    ``norm(x)``: Euclidean norm over the last axis, kept as an axis of length 1; ``maximum(x, y)`` and
    ``minimum(x, y)``: elementwise, ``y`` an array or a float; ``cos``; ``where(cond, value, x)``: ``value``
    (a float) where ``cond`` holds, else ``x``.
    """

    name: str
    norm: Callable[[Any], Any]
    maximum: Callable[[Any, Any], Any]
    minimum: Callable[[Any, Any], Any]
    cos: Callable[[Any], Any]
    where: Callable[[Any, float, Any], Any]


NUMPY = ArrayOps(
    "numpy",
    functools.partial(np.linalg.norm, axis=-1, keepdims=True),
    np.maximum,
    np.minimum,
    np.cos,
    np.where,
)
"""The numpy namespace (the ufuncs themselves: no wrapper on the simulator's path)."""


@functools.cache
def torch_ops() -> ArrayOps:
    """The torch namespace (imports torch); the same operations, differentiable."""
    import torch

    def maximum(x: Any, y: Any) -> Any:
        return torch.clamp(x, min=y) if isinstance(y, float | int) else torch.maximum(x, y)

    def minimum(x: Any, y: Any) -> Any:
        return torch.clamp(x, max=y) if isinstance(y, float | int) else torch.minimum(x, y)

    return ArrayOps(
        "torch",
        functools.partial(torch.linalg.vector_norm, dim=-1, keepdim=True),
        maximum,
        minimum,
        torch.cos,
        torch.where,
    )


def scaled_unit(x: A, gain: Any, norm: Any = None, xp: ArrayOps = NUMPY) -> A:
    """``gain x / max(|x|, EPS)`` over the last axis (``norm``: ``|x|`` when already known)."""
    if norm is None:
        norm = xp.norm(x)
    out: A = gain * x / xp.maximum(norm, EPS)
    return out


def saturate(u: A, u_max: float, xp: ArrayOps = NUMPY) -> A:
    """Scale each 2-vector down to norm ``u_max`` if longer (input saturation, Section II)."""
    norm = xp.norm(u)
    scale = xp.minimum(u_max / xp.maximum(norm, EPS), 1.0)
    out: A = u * scale
    return out


class StepGains(NamedTuple):
    """The coefficients of one exact step of ``p' = v, v' = u - C v`` (module doc)."""

    decay: float
    """``e^{-C dt}``: the part of the velocity kept over the step."""
    one_minus_decay: float
    """``1 - e^{-C dt}``."""
    b_v: float
    """``(1 - e^{-C dt}) / C`` [s]: position per unit velocity, and velocity per unit input, over the step."""
    b_p: float
    """``(dt - b_v) / C`` [s^2]: position per unit input over the step."""


@functools.lru_cache(maxsize=64)
def step_gains(drag: float, dt: float, expm1: bool = False) -> StepGains:
    """:class:`StepGains` of drag ``C`` [1/s] and step ``dt`` [s].

    ``expm1=False`` is the form :func:`integrate` and the expert's fast path use (``1 - e^{-C dt}``, the
    numbers every recorded trajectory was made with); ``expm1=True`` forms ``1 - e^{-C dt}`` as
    ``-expm1(-C dt)``, more accurate for small ``C dt``, which the model network's loss weights use.  The two
    differ by at most an ulp or so (``tests/test_equations.py``).
    """
    decay = math.exp(-drag * dt)
    one_minus = -math.expm1(-drag * dt) if expm1 else 1.0 - decay
    b_v = one_minus / drag
    return StepGains(decay, one_minus, b_v, (dt - b_v) / drag)


def integrate(p: A, v: A, u: A, drag: float, dt: float) -> tuple[A, A]:
    """Exact step of ``p' = v, v' = u - C v`` with constant ``u``: returns ``(p_next, v_next)`` [m, m/s].

    Plain arithmetic, so numpy arrays and torch tensors alike.
    """
    g = step_gains(drag, dt)
    v_inf = u / drag
    dv = v - v_inf
    v_next = v_inf + dv * g.decay
    p_next = p + v_inf * dt + dv * g.b_v
    return p_next, v_next


def clamp_position(p: Array, half_x: float, half_y: float) -> Array:
    """Positions ``[..., 2]`` clamped to the field ``[-half_x, half_x] x [-half_y, half_y]`` [m]."""
    lim = np.array([half_x, half_y])
    out: Array = np.clip(p, -lim, lim)
    return out


def clamp_to_field(p: Array, v: Array, half_x: float, half_y: float) -> tuple[Array, Array]:
    """Keep positions in ``[-half_x, half_x] x [-half_y, half_y]``; zero the outward velocity at a wall."""
    lim = np.array([half_x, half_y])
    over = p > lim
    under = p < -lim
    p_out = clamp_position(p, half_x, half_y)
    v_out = np.where((over & (v > 0)) | (under & (v < 0)), 0.0, v)
    return p_out, v_out


def wrap_angle(a: Array | float) -> Array:
    """Wrap angles to ``[-pi, pi)`` [rad]."""
    return np.mod(np.asarray(a) + np.pi, 2 * np.pi) - np.pi


# ---------------------------------------------------------------------------------------------------------
# Scalar forms for the simulator's compiled kernel (formpursuit.world.compiled): one coordinate at a time
# ---------------------------------------------------------------------------------------------------------


@scalar
def integrate_scalar(p: float, v: float, u: float, drag: float, dt: float, decay: float,
                     b_v: float) -> tuple[float, float]:
    """:func:`integrate` for one coordinate, with ``decay`` and ``b_v`` of :func:`step_gains`."""
    v_inf = u / drag
    dv = v - v_inf
    return p + v_inf * dt + dv * b_v, v_inf + dv * decay


@scalar
def saturate_scalar(ux: float, uy: float, u_max: float) -> tuple[float, float]:
    """:func:`saturate` of one 2-vector."""
    scale = min(u_max / max(math.sqrt(ux * ux + uy * uy), EPS), 1.0)
    return ux * scale, uy * scale


@scalar
def clamp_scalar(p: float, v: float, half: float) -> tuple[float, float]:
    """:func:`clamp_to_field` for one coordinate of half-width ``half``."""
    if p > half:
        return half, (0.0 if v > 0.0 else v)
    if p < -half:
        return -half, (0.0 if v < 0.0 else v)
    return p, v


@scalar
def wrap_scalar(a: float) -> float:
    """:func:`wrap_angle` of one angle."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
