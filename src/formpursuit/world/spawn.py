"""Where an episode starts: the seeded initial conditions of Section IV, a fact of the world.

The batched simulator (:func:`formpursuit.sim.batched.initial_state`), the launcher and the simulator node
(which place the robots of one episode) all draw from here, so episode ``k`` of seed ``s`` starts alike
everywhere.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from formpursuit.settings.config import Config
from formpursuit.world.control import project_theta
from formpursuit.world.dynamics import Array


class Spawn(NamedTuple):
    """Start of ``B`` episodes of ``n`` defenders (all at rest)."""

    defender_pos: Array  # [B, n, 2] m, in slot order
    attacker_pos: Array  # [B, 2] m
    theta: Array  # [B, n, 5] each defender's first estimate


def episode_rngs(seed: int, episodes: int, offset: int = 0) -> list[np.random.Generator]:
    """One independent generator per episode; episode ``k`` gets the same draws in any batch split."""
    seqs = np.random.SeedSequence(seed).spawn(offset + episodes)[offset:]
    return [np.random.default_rng(s) for s in seqs]


def spawn(cfg: Config, n: int, rngs: list[np.random.Generator]) -> Spawn:
    """Random initial conditions as in Section IV: defenders near the protected disk, attacker near the edge.

    Defenders are uniform in the annulus ``[spawn_r_min, spawn_r_max]``; the attacker is uniform in the band
    of width ``spawn_margin`` inside the field's edge; all start at rest.  Formation slots are assigned once,
    by order along the initial line across the bearing to the attacker, so paths do not cross.  Every
    defender's estimate is the common guess (centroid, bearing to the attacker, ``zeta_init``, ``beta = 0``)
    plus its own noise of std ``formation.init_noise``.
    """
    if n < 1:
        raise ValueError(f"need at least one defender, got n={n}")
    w, d, f = cfg.world, cfg.defender, cfg.formation
    hx, hy, m = w.field_x / 2, w.field_y / 2, cfg.attacker.spawn_margin
    B = len(rngs)
    dp = np.zeros((B, n, 2))
    ap = np.zeros((B, 2))
    theta = np.zeros((B, n, 5))
    band_area_x = (2 * hx) * m  # two horizontal strips (top, bottom)
    band_area_y = (2 * hy - 2 * m) * m  # two vertical strips without the corners
    for b, rng in enumerate(rngs):
        r = np.sqrt(rng.uniform(d.spawn_r_min**2, d.spawn_r_max**2, size=n))
        ang = rng.uniform(-np.pi, np.pi, size=n)
        pos = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=-1)
        if rng.uniform() < band_area_x / (band_area_x + band_area_y):
            a = np.array([rng.uniform(-hx, hx), rng.choice([-1.0, 1.0]) * rng.uniform(hy - m, hy)])
        else:
            a = np.array([rng.choice([-1.0, 1.0]) * rng.uniform(hx - m, hx), rng.uniform(-hy + m, hy - m)])
        centroid = pos.mean(axis=0)
        phi0 = math.atan2(a[1] - centroid[1], a[0] - centroid[0])
        across = np.array([-math.sin(phi0), math.cos(phi0)])  # direction of the line (phi + pi/2)
        pos = pos[np.argsort(pos @ across)]
        guess = np.array([centroid[0], centroid[1], phi0, f.zeta_init, 0.0])
        theta[b] = guess + rng.normal(size=(n, 5)) * np.asarray(f.init_noise)
        dp[b] = pos
        ap[b] = a
    return Spawn(dp, ap, project_theta(theta, f.zeta_min, f.zeta_max, f.beta_max))


__all__ = ["Spawn", "episode_rngs", "spawn"]
