"""The attacker's strategy (eq. 1, corrected, docs/paper.md #1) and a pluggable one-step attacker model.

    u_a = k_ap (p_p - p_a)/|p_p - p_a| + k_ad (p_a - p_d')/|p_a - p_d'| g(|p_a - p_d'|, r_safe, r_avo)

with ``p_d'`` the defender nearest to the attacker and ``g(r) = (1 + cos(pi (r - r1)/(r2 - r1))) / (r - r1)``
on ``(r1, r2]``, 0 beyond.  ``g`` is undefined for ``r <= r1`` (the attacker is captured there); this code
evaluates it at ``r1 (1 + 1e-3)`` so the input stays finite, and the result is saturated at ``u_a_max``.
The floor is relative to ``r1`` so that eq. 1 is the same in every dynamically similar world.
The protected disk is centred at the origin.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from formpursuit.settings.config import AttackerConfig
from formpursuit.world.dynamics import EPS, Array, integrate, saturate

G_FLOOR = 1e-3
"""How far above ``r1``, as a fraction of ``r1``, the avoidance weight ``g`` is evaluated when ``r <= r1``."""


def avoidance_weight(r: Array, r1: float | Array, r2: float | Array) -> Array:
    """``g(r, r1, r2)`` of eq. 1, finite for every ``r`` (``r <= r1`` is treated as ``r1 (1 + G_FLOOR)``)."""
    r1 = np.asarray(r1)
    r2 = np.asarray(r2)
    x = np.maximum(r - r1, G_FLOOR * r1)
    span = np.maximum(r2 - r1, EPS)
    g = (1.0 + np.cos(np.pi * np.minimum(x / span, 1.0))) / x
    return np.where(r > r2, 0.0, g)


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


def attacker_input(p_a: Array, p_d_nearest: Array, params: AttackerParams, u_max: float) -> Array:
    """Eq. 1 (corrected): attacker input [m/s^2] from its and the nearest defender's position ``[..., 2]``."""
    to_p = -p_a
    dist_p = np.linalg.norm(to_p, axis=-1, keepdims=True)
    pull = params.k_ap * to_p / np.maximum(dist_p, EPS)
    away = p_a - p_d_nearest
    r = np.linalg.norm(away, axis=-1, keepdims=True)
    push = params.k_ad * away / np.maximum(r, EPS) * avoidance_weight(r, params.r_safe, params.r_avo)
    return saturate(pull + push, u_max)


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
