"""How close the bodies came over one episode, and how often they touched: the summary's separation figures.

The nodes that judge single episodes (the simulator node from the poses it integrates, the referee of a real
run from motion capture) hand every frame of positions to :class:`SeparationLog` (through
:class:`formpursuit.sim.referee.Referee`), which keeps

- the smallest centre-to-centre distance and the smallest gap (centre distance minus both radii) over every
  pair of robots, and over the defenders alone, with the pair that had it;
- the smallest gap between a body and a wall (when the world has walls);
- the contacts by kind (:data:`CONTACT_KINDS`): defender with defender, any robot with a wall, the attacker
  with a defender other than the capture.  Judged from the positions (``count_from_poses``: a contact
  begins when a gap falls to ``touch_gap`` and ends once it exceeds ``touch_gap + release_gap``, so that the
  noise of motion capture does not count one touch many times), or counted by the caller
  (:meth:`SeparationLog.count`: the simulator counts its contact model's contacts).

Robots are indexed as the episode's: defenders ``0 .. n-1``, then the attacker.  Pure numpy, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["CONTACT_KINDS", "WALLS", "ContactKey", "SeparationLog", "contact_kind", "wall_gaps"]

CONTACT_KINDS = ("defender_defender", "wall", "attacker")
"""What a contact is counted as: two defenders; a robot (either side) and a wall; the attacker and a
defender (other than the capture)."""

WALLS = ("-x", "+x", "-y", "+y")
"""The arena's walls, by the side of the field they bound."""

ContactKey = tuple[int, int | str]
"""A contact: ``(i, j)`` for robots ``i < j``, or ``(i, wall)`` with ``wall`` one of :data:`WALLS`."""


def contact_kind(key: ContactKey, attacker: int) -> str:
    """The kind (:data:`CONTACT_KINDS`) of contact ``key`` when robot ``attacker`` is the attacker."""
    i, other = key
    if isinstance(other, str):
        return "wall"
    return "attacker" if attacker in (i, other) else "defender_defender"


def wall_gaps(xy: ArrayLike, radii: ArrayLike, half_extent: tuple[float, float]) -> np.ndarray:
    """Gap [m] between each body and each wall, ``[m, 4]`` in the order of :data:`WALLS` (negative: the
    body reaches through the wall)."""
    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    hx, hy = half_extent
    out: np.ndarray = np.stack([p[:, 0] + hx, hx - p[:, 0], p[:, 1] + hy, hy - p[:, 1]], axis=-1) - r[:, None]
    return out


class _Smallest:
    """The smallest value seen and who had it."""

    def __init__(self) -> None:
        self.value = math.inf
        self.who: list[str] = []

    def offer(self, value: float, who: list[str]) -> None:
        if value < self.value:
            self.value, self.who = value, who

    def figure(self) -> float | None:
        return None if math.isinf(self.value) else self.value


class SeparationLog:
    """Separations and contacts of one episode (module doc).

    Args:
        names: every robot's name, defenders first, the attacker last.
        radii: every robot's body radius [m] (0: a point).
        half_extent: the walls at ``x = +-hx``, ``y = +-hy`` [m], or ``None`` without walls.
        count_from_poses: judge contacts from the positions (else only :meth:`count` counts them).
        touch_gap: a gap at or below this is a contact [m].
        release_gap: a contact ends once its gap exceeds ``touch_gap`` by this much [m].
    """

    def __init__(self, names: Sequence[str], radii: Sequence[float],
                 half_extent: tuple[float, float] | None = None, *, count_from_poses: bool = True,
                 touch_gap: float = 0.0, release_gap: float = 0.01) -> None:
        if len(names) != len(radii):
            raise ValueError(f"{len(names)} names for {len(radii)} radii")
        if len(names) < 2:
            raise ValueError("an episode has at least one defender and the attacker")
        if not all(math.isfinite(r) and r >= 0 for r in radii):
            raise ValueError(f"radii must be finite and >= 0, got {list(radii)}")
        if release_gap < 0:
            raise ValueError(f"release_gap must be >= 0, got {release_gap}")
        self.names = list(names)
        self.radii = np.asarray(radii, dtype=np.float64)
        self.half_extent = half_extent
        self.attacker = len(names) - 1
        self.count_from_poses = count_from_poses
        self.touch_gap, self.release_gap = float(touch_gap), float(release_gap)
        self.counts = dict.fromkeys(CONTACT_KINDS, 0)
        self.touching: set[ContactKey] = set()
        """Contacts open now (judged from the positions)."""
        self.frames = 0
        self._centre, self._gap = _Smallest(), _Smallest()
        self._def_centre, self._def_gap = _Smallest(), _Smallest()
        self._wall = _Smallest()

    def count(self, kind: str, k: int = 1) -> None:
        """Count ``k`` contacts of ``kind`` (the caller's own judgement, e.g. a contact model's)."""
        if kind not in self.counts:
            raise ValueError(f"unknown contact kind {kind!r} (known: {', '.join(CONTACT_KINDS)})")
        self.counts[kind] += k

    def update(self, xy: ArrayLike, idx: Sequence[int] | None = None,
               exclude: Iterable[ContactKey] = ()) -> list[ContactKey]:
        """One frame: positions ``xy [m, 2]`` of robots ``idx`` (default: every robot, in order).  Returns
        the contacts judged to begin in it (``count_from_poses``); those in ``exclude`` (the capture) are
        open but not counted."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ids = list(range(len(self.names))) if idx is None else [int(k) for k in idx]
        if len(ids) != p.shape[0]:
            raise ValueError(f"{p.shape[0]} positions for {len(ids)} robots")
        self.frames += 1
        r = self.radii[ids]
        gaps: dict[ContactKey, float] = {}
        if len(ids) > 1:
            a, b = np.triu_indices(len(ids), 1)
            centre = np.hypot(*(p[a] - p[b]).T)
            gap = centre - r[a] - r[b]
            k = int(np.argmin(centre))
            self._centre.offer(float(centre[k]), [self.names[ids[a[k]]], self.names[ids[b[k]]]])
            k = int(np.argmin(gap))
            self._gap.offer(float(gap[k]), [self.names[ids[a[k]]], self.names[ids[b[k]]]])
            att = np.array(ids) == self.attacker
            defenders = ~(att[a] | att[b])
            if defenders.any():
                for store, values in ((self._def_centre, centre), (self._def_gap, gap)):
                    masked = np.where(defenders, values, np.inf)
                    k = int(np.argmin(masked))
                    store.offer(float(masked[k]), [self.names[ids[a[k]]], self.names[ids[b[k]]]])
            if self.count_from_poses:
                for ia, ib, g in zip(a, b, gap, strict=True):
                    lo, hi = sorted((ids[ia], ids[ib]))
                    gaps[(lo, hi)] = float(g)
        if self.half_extent is not None:
            wg = wall_gaps(p, r, self.half_extent)
            row, col = np.unravel_index(int(np.argmin(wg)), wg.shape)
            self._wall.offer(float(wg[row, col]), [self.names[ids[int(row)]], WALLS[int(col)]])
            if self.count_from_poses:
                for row_i, robot in enumerate(ids):
                    for w, g in zip(WALLS, wg[row_i], strict=True):
                        gaps[(robot, w)] = float(g)
        if not self.count_from_poses:
            return []
        begun = []
        skip = set(exclude)
        for key, g in gaps.items():
            if key in self.touching:
                if g > self.touch_gap + self.release_gap:
                    self.touching.discard(key)
            elif g <= self.touch_gap:
                self.touching.add(key)
                if key not in skip:
                    begun.append(key)
                    self.counts[contact_kind(key, self.attacker)] += 1
        return begun

    def summary(self) -> dict[str, Any]:
        """The episode's figures for its result file: ``contacts`` (count per kind, and ``from``: ``poses``
        or ``contact model``) and ``separation`` (the smallest ``min_centre_m`` and ``min_gap_m`` over every
        pair of robots and ``defenders_...`` over the defenders, each with its ``..._pair``;
        ``min_wall_gap_m`` with ``min_wall_gap_robot`` ``[robot, wall]``; the ``radii`` used; ``frames``
        judged).  A figure nothing was measured for is ``None``."""
        sep: dict[str, Any] = {
            "min_centre_m": self._centre.figure(), "min_centre_pair": self._centre.who,
            "min_gap_m": self._gap.figure(), "min_gap_pair": self._gap.who,
            "defenders_min_centre_m": self._def_centre.figure(),
            "defenders_min_centre_pair": self._def_centre.who,
            "defenders_min_gap_m": self._def_gap.figure(), "defenders_min_gap_pair": self._def_gap.who,
            "min_wall_gap_m": self._wall.figure(), "min_wall_gap_robot": self._wall.who,
            "radii": {n: float(r) for n, r in zip(self.names, self.radii, strict=True)},
            "frames": self.frames,
        }
        source = "poses" if self.count_from_poses else "contact model"
        contacts: dict[str, Any] = {**self.counts, "from": source}
        return {"contacts": contacts, "separation": sep}
