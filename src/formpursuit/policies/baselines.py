"""Baseline policies a user compares against, through the same :class:`Policy` interface.

- ``direct``: every defender heads straight for the attacker at full input (no formation).
- ``static_arc``: an arc parked on the protected disk's rim, turned to face the attacker.
- ``schedule``: a hand-designed shape schedule: assemble a line in front of the attacker, wrap it into a
  closed ring around it, then shrink the ring (docs/paper.md, "Why the suite of scenarios").

The shape baselines act on each defender's own estimate ``theta_i`` and the attacker state only, like the
actor: ``theta_i' = K (theta_target(theta_i, s_a) - theta_i)``, bounded by the rate limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.settings.config import Config
from formpursuit.world.control import clip_rates, theta_difference
from formpursuit.world.dynamics import Array, scaled_unit
from formpursuit.world.formation import BETA, PC, PHI, ZETA, closed_ring_beta, ring_radius, ring_spacing


class DirectPursuit(Policy):
    """Each defender applies its full input toward the attacker's current position."""

    name = "direct"

    def __init__(self, cfg: Config) -> None:
        self.u_max = cfg.defender.u_max

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        u = scaled_unit(obs.attacker[:, None, :2] - obs.defender_pos, self.u_max)
        return PolicyAction(theta_dot=None, u=u)


def _toward(theta: Array, target: Array, gain: Array, a_max: Array) -> Array:
    """Proportional rate toward a target shape, ``phi`` error wrapped, bounded by ``a_max``."""
    return clip_rates(gain * theta_difference(target, theta), a_max)


class StaticArc(Policy):
    """A concave arc centred on the protected disk's rim at radius ``guard_radius``, facing the attacker."""

    name = "static_arc"

    def __init__(self, cfg: Config, guard_radius: float = 4.0, zeta: float = 1.2, beta: float = -2.0) -> None:
        self.cfg = cfg
        self.guard_radius = guard_radius
        self.zeta = zeta
        self.beta = beta
        self.gain = np.array([2.0, 2.0, 2.0, 2.0, 2.0])
        self.a_max = np.asarray(cfg.rates.a_max)

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        pa = obs.attacker[:, :2]
        bearing = np.arctan2(pa[:, 1], pa[:, 0])  # from p_p to the attacker
        target = np.empty_like(obs.theta)
        target[..., 0] = (self.guard_radius * np.cos(bearing))[:, None]
        target[..., 1] = (self.guard_radius * np.sin(bearing))[:, None]
        target[..., PHI] = bearing[:, None]
        target[..., ZETA] = self.zeta
        target[..., BETA] = self.beta
        return PolicyAction(theta_dot=_toward(obs.theta, target, self.gain, self.a_max), u=None)


@dataclass(frozen=True)
class ScheduleParams:
    """Knobs of the hand-designed schedule (distances [m], spacings [m])."""

    zeta_line: float = 1.6
    zeta_final: float = 0.5
    wrap_far: float = 5.0  # start wrapping when p_c is this close to the attacker
    wrap_near: float = 2.0  # fully wrapped at this distance
    lead: float = 0.0  # aim p_c this far ahead of the attacker along its velocity [s]
    enclose: float = 2.5  # ring radius kept at least this multiple of the attacker's offset from p_c
    gain: float = 3.0


class ShapeSchedule(Policy):
    """Assemble a line across the attacker's approach, wrap into a ring around it, shrink the ring."""

    name = "schedule"

    def __init__(self, cfg: Config, params: ScheduleParams | None = None) -> None:
        self.cfg = cfg
        self.p = params or ScheduleParams()
        self.a_max = np.asarray(cfg.rates.a_max)

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        p = self.p
        theta = obs.theta
        pa = obs.attacker[:, None, :2] + p.lead * obs.attacker[:, None, 2:]
        to_a = pa - theta[..., PC]
        dist = np.linalg.norm(to_a, axis=-1)
        bearing = np.arctan2(to_a[..., 1], to_a[..., 0])
        n = max(obs.team_size, 2)
        wrap = np.clip((p.wrap_far - dist) / (p.wrap_far - p.wrap_near), 0.0, 1.0)
        beta_ring = closed_ring_beta(n)
        wrapped = np.clip(theta[..., BETA] / beta_ring, 0.0, 1.0)
        # Shrink only around an enclosed attacker: the ring's radius stays well above the attacker's
        # offset from p_c, else a small ring parks beside it and herds it away.
        radius_line = float(ring_radius(p.zeta_line, n))
        radius = np.clip(p.enclose * dist, float(ring_radius(p.zeta_final, n)), radius_line)
        zeta_ring = ring_spacing(radius, n)
        target = np.empty_like(theta)
        target[..., PC] = pa
        # Hold the direction once p_c sits on the attacker: the bearing is meaningless there.
        target[..., PHI] = np.where(dist > 0.5, bearing, theta[..., PHI])
        target[..., BETA] = beta_ring * wrap
        target[..., ZETA] = p.zeta_line + (zeta_ring - p.zeta_line) * wrapped**2
        gain = np.full(5, p.gain)
        return PolicyAction(theta_dot=_toward(theta, target, gain, self.a_max), u=None)
