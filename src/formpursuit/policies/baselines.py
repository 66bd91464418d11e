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


def _sight(obs: Observation, lead: float) -> tuple[Array, Array, Array, Array, int]:
    """Where each defender's estimate sees the attacker: its lead point ``pa [B, 1, 2]`` (``lead`` s ahead
    along its velocity), the offset from ``p_c`` to it ``[B, n, 2]``, its distance and bearing ``[B, n]``
    and the formation's size (at least 2)."""
    pa = obs.attacker[:, None, :2] + lead * obs.attacker[:, None, 2:]
    to_a = pa - obs.theta[..., PC]
    dist = np.linalg.norm(to_a, axis=-1)
    bearing = np.arctan2(to_a[..., 1], to_a[..., 0])
    return pa, to_a, dist, bearing, max(obs.team_size, 2)


def _ring_shape(theta: Array, dist: Array, n: int, p: ScheduleParams, widest: float) -> tuple[float, Array]:
    """The closed ring's ``beta`` and the spacing to aim at: ``zeta_line`` while the arc is open, the
    ring's spacing as it wraps, the ring's radius kept ``enclose`` x the attacker's offset from ``p_c``
    (between ``zeta_final``'s ring and ``widest``'s): a ring shrinks only around an enclosed attacker, else
    a small ring parks beside it and herds it away."""
    beta_ring = closed_ring_beta(n)
    wrapped = np.clip(theta[..., BETA] / beta_ring, 0.0, 1.0)
    radius = np.clip(p.enclose * dist, float(ring_radius(p.zeta_final, n)), float(ring_radius(widest, n)))
    zeta_ring = ring_spacing(radius, n)
    return beta_ring, p.zeta_line + (zeta_ring - p.zeta_line) * wrapped**2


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
        pa, _, dist, bearing, n = _sight(obs, p.lead)
        wrap = np.clip((p.wrap_far - dist) / (p.wrap_far - p.wrap_near), 0.0, 1.0)
        beta_ring, zeta = _ring_shape(theta, dist, n, p, p.zeta_line)
        target = np.empty_like(theta)
        target[..., PC] = pa
        # Hold the direction once p_c sits on the attacker: the bearing is meaningless there.
        target[..., PHI] = np.where(dist > 0.5, bearing, theta[..., PHI])
        target[..., BETA] = beta_ring * wrap
        target[..., ZETA] = zeta
        gain = np.full(5, p.gain)
        return PolicyAction(theta_dot=_toward(theta, target, gain, self.a_max), u=None)


@dataclass(frozen=True)
class EncircleParams(ScheduleParams):
    """The schedule's knobs and more: a cup that waits on the attacker's way in, a ring that may be
    wide, and when to wrap an attacker that holds off (distances [m], speeds [m/s], times [s]).

    The defaults were chosen by ``scripts/tune_encircle.py`` (docs/attackers.md, "A teacher that holds").
    """

    zeta_line: float = 2.44
    zeta_final: float = 0.54
    wrap_far: float = 3.64
    wrap_near: float = 1.05
    lead: float = 0.09
    enclose: float = 1.17
    gain: float = 3.88
    ring_zeta: float = 2.6  # widest spacing of the ring (the schedule's: zeta_line)
    stall_far: float = 4.44  # wrap from this much farther while the attacker does not close in
    stall_speed: float = 0.92  # closing speed toward p_c below which the attacker holds off
    standoff: float = 0.32  # in the line phase, aim p_c this far short of the attacker, toward the disk
    centre: float = 0.46  # 1: aim p_c so that the arc's circle is centred on the attacker (0: on p_c)
    centre_max: float = 5.93  # farthest p_c is aimed short of the attacker to centre the arc on it
    leash: float = 10.4  # never aim p_c farther than this from the protected disk's centre: no chase outward
    beta_open: float = 0.46  # before wrapping, bend the line into this fraction of the closed ring (a cup)


def arc_centre_offset(zeta: Array, beta: Array, n: int, cap: float) -> Array:
    """How far [m] the centre of the arc's circle lies from ``p_c`` (at most ``cap``): ahead along ``phi``
    for ``beta < 0``, the arc bent toward ``phi`` (the sign of ``beta`` is not looked at).

    The slots sit on a circle of radius ``zeta / (2 sin(d / 2))``, ``d = |beta| / (n - 1)`` apart; their
    centroid lies ``zeta sin(n d / 2) / (2 n sin^2(d / 2))`` from its centre: 0 for a closed ring, growing
    without bound as the arc straightens (then ``cap``).
    """
    d = np.maximum(np.abs(beta) / (n - 1), 1e-9)
    out: Array = np.clip(zeta * np.sin(n * d / 2.0) / (2.0 * n * np.sin(d / 2.0) ** 2), 0.0, cap)
    return out


class Encircle(Policy):
    """The schedule's line, wrap and shrink, made to hold also against an attacker that holds off or
    slides around the team (docs/attackers.md, "A teacher that holds"):

    - the arc waits as a cup (``beta_open`` of a closed ring) across the attacker's way in, never farther
      than ``leash`` from the disk, so an attacker pushed away by the team is not chased (herded) outward
      but comes back into the cup;
    - ``p_c`` is aimed short of the attacker so that the arc's circle is centred on it (``centre``), and the
      cup closes into a ring when the attacker is within ``wrap_far`` of ``p_c`` (``stall_far`` farther
      while it does not close in);
    - the closed ring shrinks while it encloses the attacker (``enclose``), down to ``zeta_final``.
    """

    name = "encircle"

    def __init__(self, cfg: Config, params: EncircleParams | None = None) -> None:
        self.cfg = cfg
        self.knobs = params or EncircleParams()
        self.a_max = np.asarray(cfg.rates.a_max)

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        p = self.knobs
        theta = obs.theta
        pa, to_a, dist, bearing, n = _sight(obs, p.lead)
        closing = -np.sum(obs.attacker[:, None, 2:] * to_a, axis=-1) / np.maximum(dist, 1e-9)
        holds_off = np.clip((p.stall_speed - closing) / max(p.stall_speed, 1e-9), 0.0, 1.0)
        far = p.wrap_far + p.stall_far * holds_off
        wrap = np.clip((far - dist) / np.maximum(far - p.wrap_near, 1e-9), 0.0, 1.0)
        beta_ring, zeta = _ring_shape(theta, dist, n, p, p.ring_zeta)
        target = np.empty_like(theta)
        short = p.standoff * (1.0 - wrap)[..., None] * scaled_unit(-pa, 1.0)  # toward the disk at p_p = 0
        offset = p.centre * arc_centre_offset(theta[..., ZETA], theta[..., BETA], n, p.centre_max)
        aim = pa + short - offset[..., None] * scaled_unit(to_a, 1.0)
        reach = np.linalg.norm(aim, axis=-1, keepdims=True)
        target[..., PC] = aim * np.minimum(1.0, p.leash / np.maximum(reach, 1e-9))
        target[..., PHI] = np.where(dist > 0.5, bearing, theta[..., PHI])
        target[..., BETA] = beta_ring * (p.beta_open + (1.0 - p.beta_open) * wrap)
        target[..., ZETA] = zeta
        gain = np.full(5, p.gain)
        return PolicyAction(theta_dot=_toward(theta, target, gain, self.a_max), u=None)
