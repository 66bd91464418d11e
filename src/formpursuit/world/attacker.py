"""The attacker's strategy (eq. 1, corrected, docs/paper.md #1) and a pluggable one-step attacker model.

    u_a = k_ap (p_p - p_a)/|p_p - p_a| + k_ad (p_a - p_d')/|p_a - p_d'| g(|p_a - p_d'|, r_safe, r_avo)

with ``p_d'`` the defender nearest to the attacker and ``g(r) = (1 + cos(pi (r - r1)/(r2 - r1))) / (r - r1)``
on ``(r1, r2]``, 0 beyond.  ``g`` is undefined for ``r <= r1`` (the attacker is captured there); this code
evaluates it at ``r1 (1 + 1e-3)`` so the input stays finite, and the result is saturated at ``u_a_max``.
The floor is relative to ``r1`` so that eq. 1 is the same in every dynamically similar world.
The protected disk is centred at the origin.  A direction at a zero vector follows the one rule of
:mod:`formpursuit.world.dynamics` (docs/paper.md #12): the attacker at the disk's centre feels no pull, one
on top of its nearest defender no push.

The reference is :func:`eq1` (numpy or torch through ``xp``; :func:`attacker_input` is its numpy form with
:class:`AttackerParams`).  :class:`ComplexAttacker` beside it is the expert's fast path: the same eq. 1 and
exact step on complex points (``x + i y``), regrouped to fewer numpy calls; ``tests/test_equations.py``
holds it to the reference.  Its scalar form (:func:`complex_step_scalar`, with :func:`nearest_scalar`) is
what the expert's compiled cost runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from formpursuit.settings.config import AttackerConfig
from formpursuit.world.compiled import scalar
from formpursuit.world.dynamics import (
    EPS,
    NUMPY,
    A,
    Array,
    ArrayOps,
    integrate,
    saturate,
    scaled_unit,
    step_gains,
)

CArray = NDArray[np.complex128]

G_FLOOR = 1e-3
"""How far above ``r1``, as a fraction of ``r1``, the avoidance weight ``g`` is evaluated when ``r <= r1``."""


def avoidance_weight(r: A, r1: Any, r2: Any, xp: ArrayOps = NUMPY) -> A:
    """``g(r, r1, r2)`` of eq. 1, finite for every ``r`` (``r <= r1`` is treated as ``r1 (1 + G_FLOOR)``).

    With torch every branch is finite (``x >= G_FLOOR r1``), so ``where`` never mixes a NaN gradient in; the
    cos-window makes ``g`` and its derivative vanish at ``r = r2``, so ``g`` is C1 in ``r``, ``r1``, ``r2``.
    """
    x = xp.maximum(r - r1, G_FLOOR * r1)
    span = xp.maximum(r2 - r1, EPS)
    g = (1.0 + xp.cos(math.pi * xp.minimum(x / span, 1.0))) / x
    out: A = xp.where(r > r2, 0.0, g)
    return out


@dataclass(frozen=True)
class AttackerParams:
    """The four numbers of the attacker's strategy that a structured model network learns
    (docs/paper.md #7)."""

    k_ap: float
    k_ad: float
    r_safe: float
    r_avo: float

    @classmethod
    def from_config(cls, cfg: AttackerConfig) -> AttackerParams:
        return cls(cfg.k_ap, cfg.k_ad, cfg.r_safe, cfg.r_avo)


def eq1(p_a: A, p_d_nearest: A, k_ap: Any, k_ad: Any, r_safe: Any, r_avo: Any, u_max: float,
        xp: ArrayOps = NUMPY) -> A:
    """Eq. 1 (corrected): attacker input [m/s^2] from its and the nearest defender's position ``[..., 2]``.

    The four numbers may be floats or (torch) tensors, so the structured model network learns them through
    this very formula.
    """
    pull = scaled_unit(-p_a, k_ap, xp=xp)  # toward the protected disk at the origin
    away = p_a - p_d_nearest
    r = xp.norm(away)
    push = scaled_unit(away, k_ad, r, xp) * avoidance_weight(r, r_safe, r_avo, xp)
    return saturate(pull + push, u_max, xp)


def attacker_input(p_a: Array, p_d_nearest: Array, params: AttackerParams, u_max: float) -> Array:
    """:func:`eq1` on numpy arrays with the numbers of ``params``."""
    return eq1(p_a, p_d_nearest, params.k_ap, params.k_ad, params.r_safe, params.r_avo, u_max)


def nearest_defender(p_a: Array, p_d: Array) -> tuple[np.ndarray, Array]:
    """Index and distance ``[...]`` of the defender nearest to the attacker; ``p_d`` is ``[..., n, 2]``."""
    d = np.linalg.norm(p_d - p_a[..., None, :], axis=-1)
    idx = np.argmin(d, axis=-1)
    return idx, np.take_along_axis(d, idx[..., None], axis=-1)[..., 0]


class AttackerModel(Protocol):
    """Predicts the attacker's next state ``s_a = [p, v]`` from its state and the nearest defender's.

    The expert's prediction calls this, so a learned model network (structured or fully connected) can
    replace the analytic one.  Shapes: ``s_a [..., 4]``, ``s_d [..., 4]`` -> ``[..., 4]``.
    """

    def predict(self, s_a: Array, s_d: Array) -> Array: ...


@dataclass(frozen=True)
class AnalyticAttackerModel:
    """The attacker's known dynamics (``C_a``, ``u_a_max``, step) around given strategy parameters."""

    params: AttackerParams
    u_max: float
    drag: float
    dt: float

    @classmethod
    def from_config(cls, cfg: AttackerConfig, dt: float) -> AnalyticAttackerModel:
        return cls(AttackerParams.from_config(cfg), cfg.u_max, cfg.drag, dt)

    def predict(self, s_a: Array, s_d: Array) -> Array:
        u = attacker_input(s_a[..., :2], s_d[..., :2], self.params, self.u_max)
        p, v = integrate(s_a[..., :2], s_a[..., 2:], u, self.drag, self.dt)
        return np.concatenate([p, v], axis=-1)


@dataclass(frozen=True)
class ConstantVelocityModel:
    """The attacker keeps its velocity: ``p' = p + v dt``, ``v' = v``.  It assumes nothing about the
    strategy, so it serves an attacker whose strategy is unknown (docs/attackers.md: against the suite's
    strategies it predicts the next ``N_p`` steps far better than eq. 1 with the paper's numbers)."""

    dt: float

    def predict(self, s_a: Array, s_d: Array) -> Array:
        return np.concatenate([s_a[..., :2] + s_a[..., 2:] * self.dt, s_a[..., 2:]], axis=-1)


class ComplexAttacker:
    """The expert's fast path of :meth:`AnalyticAttackerModel.predict` against the nearest of ``n`` slots.

    Points are complex numbers (``x + i y``), which halves the count of numpy calls: at the sizes of one PSO
    decision the time is numpy's per-call overhead, not arithmetic.  The arithmetic is eq. 1 and the exact
    step regrouped: ``g(r) / r`` in one factor, saturation and ``1 / C_a`` in one scale
    (``min(1, u_max / |u|) / C_a = v_max / max(|u|, u_max)``), the step as
    ``p' = p + v b_v + v_inf (dt - b_v)``, ``v' = v e^{-C dt} + v_inf (1 - e^{-C dt})``
    (:func:`formpursuit.world.dynamics.step_gains`); the same ``EPS`` floor of the norms as :func:`eq1`.
    Equal to the reference to rounding, not bit for bit.
    """

    def __init__(self, model: AnalyticAttackerModel, n: int) -> None:
        p = model.params
        g = step_gains(model.drag, model.dt)
        self.n = n
        self.consts = (
            p.k_ap,
            p.k_ad,
            p.r_safe,
            math.pi / max(p.r_avo - p.r_safe, EPS),
            model.u_max / model.drag,
            model.u_max,
            g.decay,
            g.one_minus_decay,
            g.b_v,
            model.dt - g.b_v,
        )
        self._bases: dict[tuple[int, ...], np.ndarray] = {}

    def _flat_base(self, shape: tuple[int, ...]) -> np.ndarray:
        """Offsets ``k * n`` of each batch element's first slot in a flattened ``[..., n]`` array."""
        base = self._bases.get(shape)
        if base is None:
            base = np.arange(math.prod(shape)).reshape(shape) * self.n
            self._bases[shape] = base
        return base

    def steps(
        self, pa: CArray, va: CArray, pd: CArray, steps: int, out: CArray | None = None, first: int = 0
    ) -> tuple[CArray, CArray]:
        """``steps`` attacker steps from ``pa, va [...]`` against the nearest slot of ``pd[..., m, :]``.

        ``pd [..., >= steps, n]``: the slots during step ``m``.  Writes the position after step ``m`` to
        ``out[..., first + m]`` when ``out`` is given; returns the final ``(pa, va)``.
        """
        k_ap, k_ad, r1, c_pi, vmax, u_max, decay, one_m_decay, k1, dt_m_k1 = self.consts
        batch = np.broadcast_shapes(pa.shape, pd.shape[:-2])
        base = self._flat_base(batch) if self.n > 1 else None
        for m in range(steps):
            away = pa[..., None] - pd[..., m, :]  # [..., n] defender -> attacker
            if base is None:
                away = away[..., 0]
            else:
                away = away.ravel()[np.abs(away).argmin(axis=-1) + base]
            r = np.abs(away)
            x = np.maximum(r - r1, G_FLOOR * r1)
            # 1 + cos(min(x pi / span, pi)) is 0 beyond r_avo (to rounding just above it): eq. 1 sets g = 0.
            g = (np.cos(np.minimum(x * c_pi, math.pi)) + 1.0) * (k_ad / (x * np.maximum(r, EPS)))
            u = away * g - pa * (k_ap / np.maximum(np.abs(pa), EPS))
            vinf = u * (vmax / np.maximum(np.abs(u), u_max))
            pa = pa + va * k1 + vinf * dt_m_k1
            va = va * decay + vinf * one_m_decay
            if out is not None:
                out[..., first + m] = pa
        return pa, va


# ---------------------------------------------------------------------------------------------------------
# Scalar forms for the expert's compiled cost (formpursuit.world.compiled, formpursuit.policies.cost_kernel)
# ---------------------------------------------------------------------------------------------------------


@scalar
def nearest_scalar(pax: float, pay: float, xs: Array, ys: Array, r: Array) -> int:
    """Distances ``r [n]`` from the attacker at ``(pax, pay)`` to the points ``xs, ys [n]`` and the index of
    the nearest (the first of equals, as ``argmin``)."""
    best = 0
    for i in range(xs.shape[0]):
        dx = pax - xs[i]
        dy = pay - ys[i]
        r[i] = math.sqrt(dx * dx + dy * dy)
        if r[i] < r[best]:
            best = i
    return best


@scalar
def complex_step_scalar(pax: float, pay: float, vax: float, vay: float, qx: float, qy: float, r: float,
                        consts: Array) -> tuple[float, float, float, float]:
    """One step of :meth:`ComplexAttacker.steps` against its nearest slot ``(qx, qy)`` at distance ``r``:
    ``consts`` is :attr:`ComplexAttacker.consts` as an array; returns the attacker's ``(x, y, vx, vy)``.
    The same operations in the same order, on the two coordinates of each complex number."""
    k_ap, k_ad, r1, c_pi, vmax, u_max = consts[0], consts[1], consts[2], consts[3], consts[4], consts[5]
    decay, one_m_decay, k1, dt_m_k1 = consts[6], consts[7], consts[8], consts[9]
    ax = pax - qx
    ay = pay - qy
    x = max(r - r1, G_FLOOR * r1)
    g = (math.cos(min(x * c_pi, math.pi)) + 1.0) * (k_ad / (x * max(r, EPS)))
    pull = k_ap / max(math.sqrt(pax * pax + pay * pay), EPS)
    ux = ax * g - pax * pull
    uy = ay * g - pay * pull
    scale = vmax / max(math.sqrt(ux * ux + uy * uy), u_max)
    vix = ux * scale
    viy = uy * scale
    return (pax + vax * k1 + vix * dt_m_k1, pay + vay * k1 + viy * dt_m_k1,
            vax * decay + vix * one_m_decay, vay * decay + viy * one_m_decay)
