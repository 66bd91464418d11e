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


class SpawnError(ValueError):
    """A team that cannot be placed: the message names the configuration keys to change."""


class SpawnClearances(NamedTuple):
    """The distances [m] a spawn keeps between bodies (:func:`spawn_clearances`); all 0 for points."""

    defender_defender: float
    """``D_dd``: between two defenders' centres."""
    defender_attacker: float
    """``D_da``: between the attacker's centre and every defender's (never below ``world.r_cap``)."""
    wall_defender: float
    """From a defender's centre to every wall (0 without ``world.walls``)."""
    wall_attacker: float
    """From the attacker's centre to every wall (0 without ``world.walls``)."""

    @property
    def any(self) -> bool:
        return any(c > 0 for c in self)


def spawn_clearances(cfg: Config) -> SpawnClearances:
    """How far apart :func:`spawn` places bodies, as ``(D_dd, D_da, wall_gap_d, wall_gap_a)`` [m]: the
    distances the collision filter keeps (:mod:`formpursuit.world.bodies`), so every episode starts inside
    its safe set:

    - ``D_dd = 2 R_d + margin`` between two defenders;
    - ``D_da = max(R_d + R_a + margin, r_cap)`` between a defender and the attacker (so no episode starts
      captured);
    - ``R + margin`` of each role from every wall, where ``world.walls``.

    Points (``not cfg.bodies.any``) keep no clearance: the paper's spawns, unchanged.
    """
    if not cfg.bodies.any:
        return SpawnClearances(0.0, 0.0, 0.0, 0.0)
    b = cfg.bodies
    d_dd = 2 * b.defender_radius + b.margin
    d_da = max(b.defender_radius + b.attacker_radius + b.margin, cfg.world.r_cap)
    walls = cfg.world.walls
    gap_d = b.defender_radius + b.margin if walls else 0.0
    gap_a = b.attacker_radius + b.margin if walls else 0.0
    return SpawnClearances(d_dd, d_da, gap_d, gap_a)


SPAWN_CANDIDATES = 64
"""Candidates drawn at once when a spawned body must be redrawn."""
SPAWN_ROUNDS = 8
"""Rounds of :data:`SPAWN_CANDIDATES` for one body before its team is drawn again."""
SPAWN_RESTARTS = 16
"""Teams drawn again in one episode before :func:`spawn` gives up (a clear :class:`SpawnError`)."""


def spawn(cfg: Config, n: int, rngs: list[np.random.Generator]) -> Spawn:
    """Random initial conditions as in Section IV: defenders near the protected disk, attacker near the edge.

    Defenders are uniform in the annulus ``[spawn_r_min, spawn_r_max]``; the attacker is uniform in the band
    of width ``spawn_margin`` inside the field's edge; all start at rest.  Formation slots are assigned once,
    by order along the initial line across the bearing to the attacker, so paths do not cross.  Every
    defender's estimate is the common guess (centroid, bearing to the attacker, ``zeta_init``, ``beta = 0``)
    plus its own noise of std ``formation.init_noise``.

    With bodies, nothing spawns inside anything (:func:`spawn_clearances`): after an episode's usual draws,
    an attacker too near a wall is drawn again from its band, and then each defender in turn that is too
    near a wall, the attacker or a defender before it is drawn again from the annulus (the same
    distributions, restricted to where a body fits).  Points draw exactly the paper's spawns.  A team that
    cannot be placed raises :class:`SpawnError` (a ``ValueError``) naming the keys to change.
    """
    if n < 1:
        raise ValueError(f"need at least one defender, got n={n}")
    w, d, f = cfg.world, cfg.defender, cfg.formation
    hx, hy, m = w.field_x / 2, w.field_y / 2, cfg.attacker.spawn_margin
    clear = spawn_clearances(cfg)
    if clear.any:
        _check_room(cfg, n, clear)
    B = len(rngs)
    dp = np.zeros((B, n, 2))
    ap = np.zeros((B, 2))
    theta = np.zeros((B, n, 5))
    band_area_x = (2 * hx) * m  # two horizontal strips (top, bottom)
    band_area_y = (2 * hy - 2 * m) * m  # two vertical strips without the corners
    p_x = band_area_x / (band_area_x + band_area_y)
    for b, rng in enumerate(rngs):
        pos = _annulus(rng, d.spawn_r_min, d.spawn_r_max, n)
        a = _band(rng, hx, hy, m, p_x)
        noise = rng.normal(size=(n, 5))
        if clear.any:  # redraws come after the usual draws: a spawn that fits stays as it was
            a = _attacker_clear_of_walls(rng, a, hx, hy, m, p_x, clear)
            pos = _defenders_clear(rng, pos, a, hx, hy, clear, cfg)
        centroid = pos.mean(axis=0)
        phi0 = math.atan2(a[1] - centroid[1], a[0] - centroid[0])
        across = np.array([-math.sin(phi0), math.cos(phi0)])  # direction of the line (phi + pi/2)
        pos = pos[np.argsort(pos @ across)]
        guess = np.array([centroid[0], centroid[1], phi0, f.zeta_init, 0.0])
        theta[b] = guess + noise * np.asarray(f.init_noise)
        dp[b] = pos
        ap[b] = a
    return Spawn(dp, ap, project_theta(theta, f.zeta_min, f.zeta_max, f.beta_max))


def _annulus(rng: np.random.Generator, r_min: float, r_max: float, k: int) -> Array:
    """``k`` points uniform in the annulus ``[r_min, r_max]`` around the origin, ``[k, 2]``."""
    r = np.sqrt(rng.uniform(r_min**2, r_max**2, size=k))
    ang = rng.uniform(-np.pi, np.pi, size=k)
    return np.stack([r * np.cos(ang), r * np.sin(ang)], axis=-1)


def _band(rng: np.random.Generator, hx: float, hy: float, m: float, p_x: float) -> Array:
    """One point uniform in the band of width ``m`` inside the field's edge (``p_x``: the horizontal strips'
    share of its area)."""
    if rng.uniform() < p_x:
        return np.array([rng.uniform(-hx, hx), rng.choice([-1.0, 1.0]) * rng.uniform(hy - m, hy)])
    return np.array([rng.choice([-1.0, 1.0]) * rng.uniform(hx - m, hx), rng.uniform(-hy + m, hy - m)])


def _room_error(cfg: Config, n: int, clear: SpawnClearances) -> SpawnError:
    d = cfg.defender
    walls = (f"; with world.walls each stays {clear.wall_defender:.3g} m inside world.field_x / field_y"
             if cfg.world.walls else "")
    return SpawnError(
        f"cannot spawn {n} defenders at least {clear.defender_defender:.3g} m apart (2 bodies.defender_radius"
        f" + bodies.margin) and {clear.defender_attacker:.3g} m from the "
        f"attacker in the annulus defender.spawn_r_min..spawn_r_max = [{d.spawn_r_min:g}, {d.spawn_r_max:g}]"
        f" m{walls}: widen the annulus (defender.spawn_r_min / defender.spawn_r_max), or use fewer or "
        "smaller defenders (bodies.defender_radius, bodies.margin)")


def _check_room(cfg: Config, n: int, clear: SpawnClearances) -> None:
    """Refuse at once what cannot fit: an attacker's band narrower than its wall gap, or ``n`` discs of
    diameter ``D_dd`` (each centre in the annulus) whose area exceeds the annulus grown by ``D_dd / 2``."""
    m = cfg.attacker.spawn_margin
    if clear.wall_attacker >= m:
        raise SpawnError(
            f"cannot spawn the attacker: its band attacker.spawn_margin = {m:g} m is not wider than its gap "
            f"to the walls, {clear.wall_attacker:.3g} m (bodies.attacker_radius + bodies.margin): widen "
            "attacker.spawn_margin or shrink the attacker's body")
    d, half = cfg.defender, clear.defender_defender / 2
    grown = (d.spawn_r_max + half) ** 2 - max(d.spawn_r_min - half, 0.0) ** 2
    if n * half**2 > grown:
        raise _room_error(cfg, n, clear)


def _inside(p: Array, hx: float, hy: float, gap: float) -> np.ndarray:
    """Whether points ``[..., 2]`` lie at least ``gap`` inside every wall."""
    return np.asarray((np.abs(p[..., 0]) <= hx - gap) & (np.abs(p[..., 1]) <= hy - gap))


def _bands(rng: np.random.Generator, hx: float, hy: float, m: float, p_x: float, k: int) -> Array:
    """``k`` points of :func:`_band`'s distribution at once, ``[k, 2]`` (for redraws)."""
    u = rng.uniform(size=(4, k))
    sign = np.where(u[1] < 0.5, -1.0, 1.0)
    along_x = -hx + 2 * hx * u[2]  # a horizontal strip: x anywhere, y in the strip
    across_y = sign * (hy - m + m * u[3])
    across_x = sign * (hx - m + m * u[3])  # a vertical strip without the corners
    along_y = -hy + m + (2 * hy - 2 * m) * u[2]
    horizontal = u[0] < p_x
    x = np.where(horizontal, along_x, across_x)
    return np.stack([x, np.where(horizontal, across_y, along_y)], axis=-1)


def _attacker_clear_of_walls(rng: np.random.Generator, a: Array, hx: float, hy: float, m: float, p_x: float,
                             clear: SpawnClearances) -> Array:
    """``a``, or where it is too near a wall a redraw from the band where its body fits."""
    gap = clear.wall_attacker
    if gap <= 0 or (abs(a[0]) <= hx - gap and abs(a[1]) <= hy - gap):
        return a
    for _ in range(SPAWN_ROUNDS * SPAWN_RESTARTS):  # the fitting part of the band is > 0 (_check_room)
        cand = _bands(rng, hx, hy, m, p_x, SPAWN_CANDIDATES)
        ok = np.flatnonzero(_inside(cand, hx, hy, gap))
        if ok.size:
            return np.asarray(cand[ok[0]])
    raise SpawnError(f"cannot spawn the attacker {gap:.3g} m inside the walls within its band "
                     f"attacker.spawn_margin = {m:g} m: widen attacker.spawn_margin")


def _defenders_clear(rng: np.random.Generator, pos: Array, a: Array, hx: float, hy: float,
                     clear: SpawnClearances, cfg: Config) -> Array:
    """``pos`` with each defender that does not fit (a wall, the attacker, a defender before it) drawn again
    from the annulus; the whole team again if one cannot be placed."""
    d = cfg.defender
    n = pos.shape[0]
    d_dd2, d_da2, gap = clear.defender_defender**2, clear.defender_attacker**2, clear.wall_defender

    def alone(p: Array) -> np.ndarray:  # p [k, 2]: clear of the attacker and the walls
        ok = np.sum((p - a) ** 2, axis=-1) >= d_da2
        return np.asarray(ok & _inside(p, hx, hy, gap)) if gap > 0 else np.asarray(ok)

    for _ in range(SPAWN_RESTARTS):
        out = pos.copy()
        diff = out[:, None, :] - out[None, :, :]
        sq = np.sum(diff * diff, axis=-1)  # [n, n] squared distances, kept up to date below
        ok_alone = alone(out)
        close = np.tril(sq < d_dd2, k=-1)  # [i, j]: i too near an earlier j
        if ok_alone.all() and not close.any():
            return out
        for i in range(n):
            if ok_alone[i] and not close[i, :i].any():
                continue
            for _ in range(SPAWN_ROUNDS):
                cand = _annulus(rng, d.spawn_r_min, d.spawn_r_max, SPAWN_CANDIDATES)
                fits = alone(cand)
                if i:
                    gaps = cand[:, None, :] - out[None, :i, :]
                    fits &= (np.sum(gaps * gaps, axis=-1) >= d_dd2).all(axis=-1)
                ok = np.flatnonzero(fits)
                if ok.size:
                    out[i] = cand[ok[0]]
                    row = out - out[i]
                    close[i + 1 :, i] = np.sum(row * row, axis=-1)[i + 1 :] < d_dd2
                    break
            else:
                break
        else:
            return out
        pos = _annulus(rng, d.spawn_r_min, d.spawn_r_max, n)
    raise _room_error(cfg, n, clear)


__all__ = ["Spawn", "SpawnClearances", "SpawnError", "episode_rngs", "spawn", "spawn_clearances"]
