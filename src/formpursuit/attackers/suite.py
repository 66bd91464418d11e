"""The suite of harder attackers: each a strategy (:class:`formpursuit.world.strategy.AttackerStrategy`)
that thinks like an intruder facing a slower team, within the same physical limits as eq. 1 (``|u| <=
u_a_max``, so never faster than ``v_a_max``).  docs/attackers.md describes each one.

Parameters are dimensionless, so a strategy means the same in every similar world (docs/scaling.md):
lengths in units of ``L = rho_p / 2``, times in units of ``T = L / v_d_max``, angles in degrees, weights
as plain numbers.  Every strategy works with any number of defenders, none included (then each but
:class:`Orbit` runs for the disk).

Two geometric facts several of them use, both for a straight run at top speed:

- a defender at bearing ``beta`` and distance ``r`` from the attacker can meet a straight run of heading
  ``h`` only if ``|h - beta| <= asin(v_d / v_a) + asin(min(1, r_cap / r))`` (the interception cone of a
  slower pursuer, widened by the capture distance): :func:`cone_half_widths`;
- the run straight at the disk is *open* when no defender can come within ``r_cap`` of any of its points
  before the attacker is there: :func:`run_is_open`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from formpursuit.world.attacker import avoidance_weight
from formpursuit.world.dynamics import EPS, Array, saturate, scaled_unit, wrap_angle
from formpursuit.world.strategy import AttackerStrategy, AttackerView, nearest_point


def _unit(x: Array) -> Array:
    return scaled_unit(x, 1.0)


def _angle(x: Array) -> Array:
    out: Array = np.arctan2(x[..., 1], x[..., 0])
    return out


def _heading(a: Array) -> Array:
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def cone_half_widths(view: AttackerView, speed_ratio: float, r_cap: float) -> tuple[Array, Array]:
    """Bearings ``[B, n]`` from the attacker to each defender and the half-widths ``[B, n]`` of the headings
    each can intercept (module doc)."""
    rel = view.defender_pos - view.position[:, None, :]
    dist = np.linalg.norm(rel, axis=-1)
    half = math.asin(min(1.0, speed_ratio)) + np.arcsin(np.minimum(1.0, r_cap / np.maximum(dist, EPS)))
    return _angle(rel), half


def clearance(headings: Array, bearings: Array, half: Array) -> Array:
    """For headings ``[B, K]``: the angle [rad] by which each clears the nearest interception cone (negative:
    inside one); ``+pi`` where there is no defender."""
    if bearings.shape[-1] == 0:
        return np.full(headings.shape, math.pi)
    off = np.abs(wrap_angle(headings[:, :, None] - bearings[:, None, :])) - half[:, None, :]
    out: Array = off.min(axis=-1)
    return out


def run_is_open(view: AttackerView, v_a: float, v_d: float, r_cap: float, rho_p: float, margin: float = 0.0,
                samples: int = 24) -> np.ndarray:
    """Whether the straight run at top speed from the attacker to the disk's edge is open ``[B]``: no
    defender at top speed comes within ``r_cap + margin`` of a point of the run before the attacker."""
    if view.n == 0:
        return np.ones(view.batch, dtype=bool)
    p = view.position
    dist = np.linalg.norm(p, axis=-1)
    length = np.maximum(dist - rho_p, 0.0)
    s = np.linspace(0.0, 1.0, samples)[None, :] * length[:, None]  # [B, S]
    q = p[:, None, :] + _unit(-p)[:, None, :] * s[..., None]
    gap = np.linalg.norm(q[:, :, None, :] - view.defender_pos[:, None, :, :], axis=-1) - (r_cap + margin)
    reach = v_d * (s / v_a)[..., None]
    out: np.ndarray = ~np.any(gap <= reach, axis=(1, 2))
    return out


class AvoidAll(AttackerStrategy):
    """Eq. 1 with the push of *every* defender summed, not only the nearest one's:
    ``u = k_ap e_disk + weight sum_j k_ad e_j g(r_j)`` with the configuration's eq. 1 numbers, saturated.
    A team side by side pushes as one wall, so the attacker slides along the arc to its end."""

    name = "avoid_all"
    defaults: ClassVar[Mapping[str, float]] = {"weight": 1.0}
    stateless = True

    def check(self) -> None:
        if self.params["weight"] < 0:
            raise ValueError("weight must be >= 0")

    def act(self, view: AttackerView) -> Array:
        a = self.cfg.attacker
        pull = scaled_unit(-view.position, a.k_ap)
        if view.n == 0:
            return saturate(pull, self.u_max)
        away = view.position[:, None, :] - view.defender_pos
        r = np.linalg.norm(away, axis=-1)
        push = scaled_unit(away, a.k_ad, r[..., None]) * avoidance_weight(r, a.r_safe, a.r_avo)[..., None]
        return saturate(pull + self.params["weight"] * push.sum(axis=1), self.u_max)


class WidestGap(AttackerStrategy):
    """Heads, at top speed, for the widest gap of the defence as the attacker sees it: among headings within
    ``max_turn`` degrees of the bearing to the disk, the one that clears the defenders' interception cones
    by the widest angle, less ``straightness`` x its turn away from the disk (rad per rad).  Near the disk
    (``final`` L from its edge) or when the straight run is open it runs straight in."""

    name = "gap"
    defaults: ClassVar[Mapping[str, float]] = {"max_turn": 80.0, "straightness": 0.3, "candidates": 33,
                                               "final": 1.5}
    stateless = True

    def check(self) -> None:
        if not 0 < self.params["max_turn"] <= 180:
            raise ValueError("max_turn must be in (0, 180] degrees")
        if self.params["candidates"] < 1 or self.params["straightness"] < 0 or self.params["final"] < 0:
            raise ValueError("candidates must be >= 1, straightness and final >= 0")

    def heading(self, view: AttackerView) -> Array:
        """The chosen heading [rad] of every episode ``[B]``."""
        b0 = _angle(-view.position)
        if view.n == 0:
            return b0
        k = int(self.params["candidates"])
        turn = math.radians(self.params["max_turn"])
        offsets = np.linspace(-turn, turn, k) if k > 1 else np.zeros(1)
        cand = b0[:, None] + offsets[None, :]
        bearings, half = cone_half_widths(view, self.v_d_max / self.v_max, self.r_cap)
        score = clearance(cand, bearings, half) - self.params["straightness"] * np.abs(offsets)[None, :]
        best = cand[np.arange(view.batch), np.argmax(score, axis=1)]
        near = np.linalg.norm(view.position, axis=-1) - self.rho_p < self.params["final"] * self.L
        straight = near | run_is_open(view, self.v_max, self.v_d_max, self.r_cap, self.rho_p)
        out: Array = np.where(straight, b0, best)
        return out

    def act(self, view: AttackerView) -> Array:
        return self.toward(_heading(self.heading(view)))


def _orbit_direction(view: AttackerView, sign: Array, radius: float, gain: float) -> Array:
    """Tangential direction around the disk (``sign`` +1 counter-clockwise) with a radial correction
    toward the circle of ``radius`` [m] (``gain`` per metre of error)."""
    p = view.position
    r = np.linalg.norm(p, axis=-1)
    out_dir = _unit(p)
    tangent = np.stack([-out_dir[:, 1], out_dir[:, 0]], axis=-1) * sign[:, None]
    return tangent + out_dir * np.clip(gain * (radius - r), -2.0, 2.0)[:, None]


def _flee(view: AttackerView, radius: float) -> Array:
    """A push away from every defender nearer than ``radius`` [m], growing to 2 at contact ``[B, 2]``."""
    if view.n == 0:
        return np.zeros_like(view.position)
    away = view.position[:, None, :] - view.defender_pos
    r = np.linalg.norm(away, axis=-1)
    w = 2.0 * np.clip(1.0 - r / radius, 0.0, 1.0)
    out: Array = (scaled_unit(away, 1.0, r[..., None]) * w[..., None]).sum(axis=1)
    return out


class CircleThenCommit(AttackerStrategy):
    """Circles the disk at ``radius`` L (a random sense per episode), keeping ``flee`` L from the defenders,
    and commits when the straight run to the disk is open (with ``margin`` L to spare) or at the latest
    after a random time between ``commit_min`` and ``commit_max`` T; once committed it plays
    :class:`WidestGap`.  Memory per episode: the sense, the commit time, whether it has committed."""

    name = "circle"
    defaults: ClassVar[Mapping[str, float]] = {"radius": 9.0, "flee": 4.0, "margin": 1.0, "commit_min": 20.0,
                                               "commit_max": 80.0}

    def __init__(self, cfg: Any, **params: Any) -> None:
        super().__init__(cfg, **params)
        self.gap = WidestGap(cfg)
        self.sense = np.zeros(0)
        self.commit_at = np.zeros(0)
        self.committed = np.zeros(0, dtype=bool)

    def check(self) -> None:
        p = self.params
        if p["radius"] <= 0 or p["flee"] < 0 or p["margin"] < 0 or \
                not 0 <= p["commit_min"] <= p["commit_max"]:
            raise ValueError("need radius > 0, flee and margin >= 0, 0 <= commit_min <= commit_max")

    def begin(self, batch: int, n: int) -> None:
        super().begin(batch, n)
        self.sense = np.ones(batch)
        self.commit_at = np.zeros(batch)
        self.committed = np.zeros(batch, dtype=bool)

    def on_restart(self, rows: np.ndarray) -> None:
        p = self.params
        self.sense[rows] = self.draw(rows, lambda g: g.choice([-1.0, 1.0]))
        commit = self.draw(rows, lambda g: g.uniform(p["commit_min"], p["commit_max"]))
        self.commit_at[rows] = commit * self.T
        self.committed[rows] = False

    def act(self, view: AttackerView) -> Array:
        rows = view.episode
        p = self.params
        opening = run_is_open(view, self.v_max, self.v_d_max, self.r_cap, self.rho_p, p["margin"] * self.L)
        self.committed[rows] |= opening | (view.time_s >= self.commit_at[rows])
        go = self.committed[rows]
        circling = _orbit_direction(view, self.sense[rows], p["radius"] * self.L, 1.0 / self.L) + \
            _flee(view, p["flee"] * self.L)
        u = self.toward(circling)
        if go.any():
            u[go] = self.toward(_heading(self.gap.heading(_rows(view, go))))
        return u


def _rows(view: AttackerView, mask: np.ndarray) -> AttackerView:
    """The part of ``view`` where ``mask [B]`` holds."""
    return AttackerView(position=view.position[mask], velocity=view.velocity[mask],
                        defender_pos=view.defender_pos[mask], defender_vel=view.defender_vel[mask],
                        time_s=view.time_s[mask], episode=view.episode[mask])


class Feint(AttackerStrategy):
    """Runs at ``angle`` degrees to one side of the disk (a random side per episode) until it is within a
    random ``switch`` L (``switch_min`` to ``switch_max``) of the disk's centre or a defender is within
    ``spook`` L, then cuts ``cut`` degrees to the other side for ``cut_time`` T, then runs for the widest
    gap (:class:`WidestGap`).  Memory per episode: the side, the switch distance, the phase, the cut's
    start."""

    name = "feint"
    defaults: ClassVar[Mapping[str, float]] = {"angle": 40.0, "switch_min": 6.0, "switch_max": 9.0,
                                               "spook": 5.0, "cut": 35.0, "cut_time": 4.0}

    def __init__(self, cfg: Any, **params: Any) -> None:
        super().__init__(cfg, **params)
        self.gap = WidestGap(cfg)
        self.side = np.zeros(0)
        self.switch = np.zeros(0)
        self.phase = np.zeros(0, dtype=np.int64)
        self.cut_start = np.zeros(0)

    def check(self) -> None:
        p = self.params
        if not 0 <= p["switch_min"] <= p["switch_max"] or p["spook"] < 0 or p["cut_time"] < 0:
            raise ValueError("need 0 <= switch_min <= switch_max, spook and cut_time >= 0")
        if not (0 <= p["angle"] < 90 and 0 <= p["cut"] < 90):
            raise ValueError("angle and cut must be in [0, 90) degrees")

    def begin(self, batch: int, n: int) -> None:
        super().begin(batch, n)
        self.side = np.ones(batch)
        self.switch = np.zeros(batch)
        self.phase = np.zeros(batch, dtype=np.int64)
        self.cut_start = np.zeros(batch)

    def on_restart(self, rows: np.ndarray) -> None:
        p = self.params
        self.side[rows] = self.draw(rows, lambda g: g.choice([-1.0, 1.0]))
        self.switch[rows] = self.draw(rows, lambda g: g.uniform(p["switch_min"], p["switch_max"])) * self.L
        self.phase[rows] = 0
        self.cut_start[rows] = 0.0

    def act(self, view: AttackerView) -> Array:
        rows = view.episode
        p = self.params
        _, near = nearest_point(view.position, view.defender_pos)
        dist = np.linalg.norm(view.position, axis=-1)
        trigger = (self.phase[rows] == 0) & ((dist <= self.switch[rows]) | (near <= p["spook"] * self.L))
        self.phase[rows[trigger]] = 1
        self.cut_start[rows[trigger]] = view.time_s[trigger]
        done_cut = (self.phase[rows] == 1) & (view.time_s - self.cut_start[rows] >= p["cut_time"] * self.T)
        self.phase[rows[done_cut]] = 2
        phase = self.phase[rows]
        b0 = _angle(-view.position)
        side = self.side[rows]
        heading = np.where(phase == 0, b0 + side * math.radians(p["angle"]),
                           b0 - side * math.radians(p["cut"]))
        final = phase == 2
        if final.any():
            heading[final] = self.gap.heading(_rows(view, final))
        return self.toward(_heading(heading))


class PredictiveRun(AttackerStrategy):
    """A small MPC of the attacker's own: for ``candidates`` headings within ``max_turn`` degrees of the
    disk, it predicts ``horizon`` steps of ``step`` T ahead, itself at full input along the heading (its
    exact dynamics) and every defender at constant velocity, and picks the heading of least cost:
    the distance still to go to the disk's edge at the end (0 once inside) plus ``danger`` x the squared
    shortfall below ``safe`` L of the distance to the nearest predicted defender, summed over the steps."""

    name = "mpc"
    defaults: ClassVar[Mapping[str, float]] = {"candidates": 17, "max_turn": 90.0, "horizon": 8, "step": 1.0,
                                               "safe": 3.0, "danger": 4.0}
    stateless = True

    def check(self) -> None:
        p = self.params
        if p["candidates"] < 1 or p["horizon"] < 1 or p["step"] <= 0 or p["safe"] < 0 or p["danger"] < 0:
            raise ValueError("need candidates, horizon >= 1, step > 0, safe and danger >= 0")
        if not 0 <= p["max_turn"] <= 180:
            raise ValueError("max_turn must be in [0, 180] degrees")

    def act(self, view: AttackerView) -> Array:
        p = self.params
        k, steps = int(p["candidates"]), int(p["horizon"])
        turn = math.radians(p["max_turn"])
        b0 = _angle(-view.position)
        cand = b0[:, None] + (np.linspace(-turn, turn, k) if k > 1 else np.zeros(1))[None, :]  # [B, K]
        v_inf = _heading(cand) * self.v_max  # [B, K, 2]
        t = np.arange(1, steps + 1) * p["step"] * self.T  # [H]
        decay = (1.0 - np.exp(-self.drag * t)) / self.drag
        dv = view.velocity[:, None, :] - v_inf
        pa = (view.position[:, None, None, :] + v_inf[:, :, None, :] * t[None, None, :, None]
              + dv[:, :, None, :] * decay[None, None, :, None])  # [B, K, H, 2]
        to_go = np.linalg.norm(pa, axis=-1) - self.rho_p  # [B, K, H]
        inside = np.minimum.accumulate(to_go, axis=-1) <= 0
        # inside the disk within the horizon: the sooner the better (below any distance still to go)
        cost = np.where(inside[..., -1], np.argmax(inside, axis=-1) / steps - 1.0, to_go[..., -1] / self.L)
        if view.n:
            pd = view.defender_pos[:, None, :, :] + view.defender_vel[:, None, :, :] * t[None, :, None, None]
            gap = np.linalg.norm(pa[:, :, :, None, :] - pd[:, None, :, :, :], axis=-1).min(axis=-1)
            short = np.maximum(p["safe"] - gap / self.L, 0.0) * ~inside
            cost = cost + p["danger"] * (short**2).sum(axis=-1)
        best = cand[np.arange(view.batch), np.argmin(cost, axis=1)]
        return self.toward(_heading(best))


class Orbit(AttackerStrategy):
    """Never commits: circles the disk at ``radius`` L (a random sense per episode), fleeing every defender
    within ``flee`` L, and drives straight out whenever it is within ``keep_out`` L of the disk's centre.
    A slower team in an open field cannot force it; a timeout is the honest outcome, a breach the failure."""

    name = "orbit"
    defaults: ClassVar[Mapping[str, float]] = {"radius": 8.0, "flee": 5.0, "keep_out": 5.0}

    def __init__(self, cfg: Any, **params: Any) -> None:
        super().__init__(cfg, **params)
        self.sense = np.zeros(0)

    def check(self) -> None:
        p = self.params
        if p["radius"] <= 0 or p["flee"] < 0 or p["keep_out"] * self.L <= self.rho_p:
            raise ValueError("need radius > 0, flee >= 0 and keep_out beyond the disk's radius")

    def begin(self, batch: int, n: int) -> None:
        super().begin(batch, n)
        self.sense = np.ones(batch)

    def on_restart(self, rows: np.ndarray) -> None:
        self.sense[rows] = self.draw(rows, lambda g: g.choice([-1.0, 1.0]))

    def act(self, view: AttackerView) -> Array:
        p = self.params
        d = _orbit_direction(view, self.sense[view.episode], p["radius"] * self.L, 1.0 / self.L) + \
            _flee(view, p["flee"] * self.L)
        inside = np.linalg.norm(view.position, axis=-1) < p["keep_out"] * self.L
        d = np.where(inside[:, None], _unit(view.position), d)
        return self.toward(d)


class Parked(AttackerStrategy):
    """No input at all: the attacker stays where it stands (brakes under drag if it moves).  Not an
    attack: the target of the shape-manipulation experiment, where the team is steered by the shape
    commander and the attacker robot is parked out of the way."""

    name = "parked"
    stateless = True

    def act(self, view: AttackerView) -> Array:
        return np.zeros_like(view.position)


__all__ = ["AvoidAll", "CircleThenCommit", "Feint", "Orbit", "Parked", "PredictiveRun", "WidestGap",
           "clearance", "cone_half_widths", "run_is_open"]
