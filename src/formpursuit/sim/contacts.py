"""Who touched whom: contacts between the robots' bodies, from each step's positions.

docs/bodies.md ("Metrics") says what is reported.

A :class:`ContactTally` keeps, per episode, the running minimum of the centre-to-centre separation between
defenders and flags for the contacts seen so far.  The batched simulator feeds it every step's positions of
the active episodes (``run_batch(..., contacts=True)``, which ``evaluate`` uses); :func:`audit_trajectories`
feeds it a recorded file, step by step up to each episode's end.

Contacts (strict inequalities, so points, radius 0, never touch):

- defender contact: two defenders' centres closer than ``2 R_d``;
- wall contact (only with ``world.walls``): a centre closer to a wall than its own radius;
- attacker contact: the attacker's centre closer than ``R_a + R_d`` to a defender's at a step that is not
  the capture (before it, or in an episode that never ends in one); the capture itself is no contact;
- spawn contact: any of these at the episode's first step (an overlapping spawn).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from formpursuit.episode import Outcome
from formpursuit.settings.config import Config


def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    i, j = np.triu_indices(n, k=1)
    return i, j


@dataclass
class ContactTally:
    """Per-episode contact metrics of ``B`` episodes (module doc); every array is ``[B]``."""

    defender_radius: float
    attacker_radius: float
    half_field: tuple[float, float] | None
    """The walls' half sizes ``(field_x / 2, field_y / 2)`` [m]; ``None``: no walls (no wall contacts)."""
    min_separation: np.ndarray
    """Smallest centre-to-centre distance between two defenders over the episode [m] (inf: fewer than 2)."""
    defender_contact: np.ndarray
    wall_contact: np.ndarray
    attacker_contact: np.ndarray
    spawn_contact: np.ndarray
    first_contact_step: np.ndarray
    """The episode's first step with a contact of any kind (int; -1: none)."""

    @classmethod
    def empty(cls, episodes: int, defender_radius: float = 0.0, attacker_radius: float = 0.0,
              half_field: tuple[float, float] | None = None) -> ContactTally:
        return cls(
            defender_radius=float(defender_radius),
            attacker_radius=float(attacker_radius),
            half_field=half_field,
            min_separation=np.full(episodes, np.inf),
            defender_contact=np.zeros(episodes, dtype=bool),
            wall_contact=np.zeros(episodes, dtype=bool),
            attacker_contact=np.zeros(episodes, dtype=bool),
            spawn_contact=np.zeros(episodes, dtype=bool),
            first_contact_step=np.full(episodes, -1, dtype=np.int64),
        )

    @classmethod
    def of(cls, cfg: Config, episodes: int) -> ContactTally:
        """An empty tally with ``cfg``'s bodies and walls."""
        w = cfg.world
        return cls.empty(episodes, cfg.bodies.defender_radius, cfg.bodies.attacker_radius,
                         (w.field_x / 2, w.field_y / 2) if w.walls else None)

    @property
    def episodes(self) -> int:
        return int(self.min_separation.shape[0])

    @property
    def walls(self) -> bool:
        return self.half_field is not None

    @property
    def min_gap(self) -> np.ndarray:
        """Per episode: :attr:`min_separation` minus the two defenders' radii [m] (negative: overlap)."""
        return np.asarray(self.min_separation - 2 * self.defender_radius)

    @property
    def any_contact(self) -> np.ndarray:
        return np.asarray(self.defender_contact | self.wall_contact | self.attacker_contact)

    def observe(self, episodes: ArrayLike, defender_pos: ArrayLike, attacker_pos: ArrayLike,
                outcome: ArrayLike, step: ArrayLike) -> None:
        """Take one step's positions of the episodes ``episodes [k]`` (distinct indices):
        ``defender_pos [k, n, 2]``, ``attacker_pos [k, 2]``, their outcome at this step ``[k]`` (a capture
        step is no attacker contact) and the episode step ``step`` (int or ``[k]``; 0 is the spawn)."""
        idx = np.asarray(episodes, dtype=np.int64)
        if idx.size == 0:
            return
        dp = np.asarray(defender_pos, dtype=np.float64)
        ap = np.asarray(attacker_pos, dtype=np.float64)
        steps = np.broadcast_to(np.asarray(step, dtype=np.int64), idx.shape)
        n = dp.shape[1]
        touch = np.zeros(idx.size, dtype=bool)
        if n > 1:
            i, j = _pairs(n)
            diff = dp[:, i] - dp[:, j]
            sep = np.sqrt(np.einsum("kpc,kpc->kp", diff, diff).min(axis=1))
            self.min_separation[idx] = np.minimum(self.min_separation[idx], sep)
            touch = sep < 2 * self.defender_radius
            self.defender_contact[idx] |= touch
        to_attacker = ap[:, None, :] - dp
        near = np.sqrt(np.einsum("knc,knc->kn", to_attacker, to_attacker).min(axis=1))
        hit = (near < self.attacker_radius + self.defender_radius) & (np.asarray(outcome) != Outcome.CAPTURE)
        self.attacker_contact[idx] |= hit
        touch = touch | hit
        if self.half_field is not None:
            half = np.asarray(self.half_field)
            wall_d = (half - np.abs(dp) < self.defender_radius).any(axis=(1, 2))
            wall_a = (half - np.abs(ap) < self.attacker_radius).any(axis=1)
            self.wall_contact[idx] |= wall_d | wall_a
            touch = touch | wall_d | wall_a
        self.spawn_contact[idx] |= touch & (steps == 0)
        first = touch & (self.first_contact_step[idx] < 0)
        self.first_contact_step[idx[first]] = steps[first]

    def summary(self, dt: float) -> dict[str, Any]:
        """The aggregate and per-episode metrics as JSON values (``None`` where there is no number)."""
        def finite(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        first = [None if s < 0 else float(s * dt) for s in self.first_contact_step]
        seen = self.min_separation[np.isfinite(self.min_separation)]
        return {
            "defender_radius": self.defender_radius,
            "attacker_radius": self.attacker_radius,
            "walls": self.walls,
            "min_separation_m": finite(seen.min()) if seen.size else None,
            "min_gap_m": finite(seen.min() - 2 * self.defender_radius) if seen.size else None,
            "defender_contact_episodes": int(self.defender_contact.sum()),
            "wall_contact_episodes": int(self.wall_contact.sum()) if self.walls else None,
            "attacker_contact_episodes": int(self.attacker_contact.sum()),
            "spawn_contact_episodes": int(self.spawn_contact.sum()),
            "contact_episodes": int(self.any_contact.sum()),
            "per_episode": {
                "min_separation_m": [finite(x) for x in self.min_separation],
                "min_gap_m": [finite(x) for x in self.min_gap],
                "defender_contact": self.defender_contact.tolist(),
                "wall_contact": self.wall_contact.tolist() if self.walls else None,
                "attacker_contact": self.attacker_contact.tolist(),
                "spawn_contact": self.spawn_contact.tolist(),
                "first_contact_s": first,
            },
        }


def concat_tallies(parts: list[ContactTally]) -> ContactTally:
    """Join tallies of consecutive chunks of one evaluation (same bodies and walls) along the episodes."""
    if not parts:
        raise ValueError("no contact tallies to join")
    head = parts[0]

    def joined(attr: str) -> np.ndarray:
        return np.concatenate([getattr(p, attr) for p in parts])

    return ContactTally(
        defender_radius=head.defender_radius,
        attacker_radius=head.attacker_radius,
        half_field=head.half_field,
        min_separation=joined("min_separation"),
        defender_contact=joined("defender_contact"),
        wall_contact=joined("wall_contact"),
        attacker_contact=joined("attacker_contact"),
        spawn_contact=joined("spawn_contact"),
        first_contact_step=joined("first_contact_step"),
    )


def audit_positions(defender_pos: ArrayLike, attacker_pos: ArrayLike, outcome: ArrayLike, end_step: ArrayLike,
                    tally: ContactTally) -> ContactTally:
    """Feed ``tally`` a recording: ``defender_pos [B, T, n, 2]``, ``attacker_pos [B, T, 2]``, each episode's
    ``outcome`` and ``end_step`` ``[B]``; episode ``b`` is read at steps ``0 .. end_step[b]`` (a recording
    repeats a finished episode's last frame), its outcome ``RUNNING`` before its end step."""
    dp, ap = np.asarray(defender_pos), np.asarray(attacker_pos)
    out, end = np.asarray(outcome, dtype=np.int64), np.asarray(end_step, dtype=np.int64)
    steps = min(int(end.max(initial=-1)) + 1, dp.shape[1])
    for t in range(steps):
        idx = np.flatnonzero(end >= t)
        now = np.where(end[idx] == t, out[idx], int(Outcome.RUNNING))
        tally.observe(idx, dp[idx, t], ap[idx, t], now, t)
    return tally


__all__ = ["ContactTally", "audit_positions", "concat_tallies"]
