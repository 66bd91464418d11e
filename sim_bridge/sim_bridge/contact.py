"""Contact between simulated bodies: a TurtleBot3 base driven into another body, or a wall, stops against it.

The simulator node integrates every base's commanded motion over one physics step, then hands the poses
before and after to :func:`resolve_contacts` with every robot's body radius (its disc) and the walls:

1. **Motion into a body is removed.**  For two discs ``i``, ``j`` (normal ``n`` from ``j`` to ``i`` at the
   step's start) the step may close their gap along ``n`` by at most the gap it starts with; what the
   commanded motion would close beyond that is taken from the motion of the
   robots moving into each other, in proportion to how fast each moves into the other.  Motion along the
   other body (sliding) and away from it is kept.  As ``|p_i - p_j| >= (p_i - p_j) . n``, a step that keeps
   this never ends overlapping; it is applied only to pairs whose commanded ends would overlap (robots
   passing each other are left alone), and the contact's *depth* is that overlap.  Against a wall the
   centre is held ``radius`` inside it (the motion through the wall is removed, the motion along it kept),
   exactly as the field's clamp does for points.  Both rules are swept in robot order until they hold
   together.
2. **Residual overlap is resolved.**  What remains (bodies that started overlapping, a jam the sweeps did
   not untangle) is pushed apart symmetrically along the line of centres to exact contact, then the walls
   again; the amount is the contact's *overlap*.

A body of radius 0 is a point: two points never meet, and the wall rule is the field's clamp
(``formpursuit.world.dynamics.clamp_position``) bit for bit, so with every radius 0 the simulator's poses
are what they were without this module.  :class:`ContactTracker` turns the contacts of each step into
begin and end events (a contact ends once its gap opens beyond ``release_gap``).  Pure numpy: no ROS, no
clock.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from formpursuit.sim.separation import WALLS, ContactKey, contact_kind, wall_gaps

__all__ = ["WALLS", "Contact", "ContactEvent", "ContactTracker", "resolve_contacts"]

TOL = 1e-12
"""What counts as nothing [m]: a depth or overlap below it is rounding, not a contact."""
SWEEPS = 16
"""Sweeps of the motion rule over every pair and wall per step (two or three suffice outside a jam)."""
RESIDUAL_SWEEPS = 64
"""Sweeps of the symmetric push apart (each at least halves what a wall gives back)."""


@dataclass(frozen=True)
class Contact:
    """One contact of one step: robot ``a`` with robot ``other`` (``a < other``) or with a wall
    (``other`` in :data:`WALLS`); ``depth`` [m] is how far the commanded motion would have gone into it,
    ``overlap`` [m] the overlap pushed apart afterwards (both >= 0)."""

    a: int
    other: int | str
    depth: float = 0.0
    overlap: float = 0.0

    @property
    def key(self) -> ContactKey:
        return (self.a, self.other)


def _as_xy(values: ArrayLike) -> np.ndarray:
    return np.array(values, dtype=np.float64).reshape(-1, 2)


def _unit(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    d = math.hypot(float(v[0]), float(v[1]))
    if d > 0:
        return v / d
    return np.array([1.0, 0.0]) if fallback is None else fallback


@functools.lru_cache(maxsize=16)
def _pairs(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Every pair ``i < j`` of ``m`` robots (cached: a team's size does not change)."""
    a, b = np.triu_indices(m, 1)
    a.flags.writeable = b.flags.writeable = False
    return a, b


def resolve_contacts(before: ArrayLike, after: ArrayLike, radii: ArrayLike,
                     half_extent: tuple[float, float] | None = None) -> tuple[np.ndarray, list[Contact]]:
    """The positions ``[m, 2]`` the bases end a step at when ``after`` is where their commanded motion from
    ``before`` would take them, and the step's contacts (module doc).

    ``radii [m]`` are the bodies' (0: a point); ``half_extent`` the walls at ``x = +-hx``, ``y = +-hy``
    (``None``: no walls).  Deterministic: the same input gives the same output, bit for bit.
    """
    p0, p = _as_xy(before), _as_xy(after)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    if not p0.shape == p.shape or p.shape[0] != r.shape[0]:
        raise ValueError(f"before {p0.shape}, after {p.shape} and radii {r.shape} do not match")
    m = p.shape[0]
    depth: dict[ContactKey, float] = {}
    overlap: dict[ContactKey, float] = {}
    lim = None if half_extent is None else np.array(half_extent, dtype=np.float64) - r[:, None]

    def walls(store: dict[ContactKey, float]) -> bool:
        nonlocal p
        if lim is None:
            return False
        q = np.clip(p, -lim, lim)
        moved = q != p
        if not moved.any():
            return False
        for i, axis in zip(*np.nonzero(moved), strict=True):
            side = WALLS[2 * int(axis) + (1 if p[i, axis] > 0 else 0)]
            key = (int(i), side)
            store[key] = max(store.get(key, 0.0), abs(float(p[i, axis] - q[i, axis])))
        p = q
        return True

    # the pairs that can meet in this step: their gap at the start within the distance they travel
    constraints: list[tuple[int, int, np.ndarray, float]] = []
    if m > 1 and float(r.max(initial=0.0)) > 0:
        a, b = _pairs(m)
        reach = np.hypot(*(p - p0).T)
        gap0 = np.hypot(*(p0[a] - p0[b]).T) - r[a] - r[b]
        near = (r[a] + r[b] > 0) & (gap0 <= reach[a] + reach[b] + TOL)
        for i, j in zip(a[near], b[near], strict=True):
            d0 = p0[i] - p0[j]
            n = _unit(d0, _unit(p[i] - p[j]))
            constraints.append((int(i), int(j), n, min(math.hypot(*d0), float(r[i] + r[j]))))
    for _ in range(SWEEPS):
        changed = False
        for i, j, n, floor in constraints:
            short = floor - math.hypot(*(p[i] - p[j]))
            if short <= TOL:  # they end apart (passing by, or sliding along): nothing to remove
                continue
            excess = floor - float(np.dot(p[i] - p[j], n))  # >= short: the line of centres is the longest
            into_i = max(-float(np.dot(p[i] - p0[i], n)), 0.0)
            into_j = max(float(np.dot(p[j] - p0[j], n)), 0.0)
            total = into_i + into_j
            share = 0.5 if total <= 0 else into_i / total
            p[i] += excess * share * n
            p[j] -= excess * (1.0 - share) * n
            depth[(i, j)] = max(depth.get((i, j), 0.0), short)
            changed = True
        changed = walls(depth) or changed
        if not changed:
            break
    # motion only ever shrinks by the rules above, so a pair not near at the start cannot end overlapping;
    # only a body that started through a wall may be moved further (by the wall)
    through = lim is not None and bool((np.abs(p0) > lim).any())
    if constraints or (through and float(r.max(initial=0.0)) > 0 and m > 1):
        a, b = _pairs(m)
        reach_r = r[a] + r[b]
        for _ in range(RESIDUAL_SWEEPS):
            centre = np.hypot(*(p[a] - p[b]).T)
            over = np.nonzero((reach_r > 0) & (reach_r - centre > TOL))[0]
            if over.size == 0:
                break
            for k in over:
                i, j = int(a[k]), int(b[k])
                gap = float(reach_r[k]) - math.hypot(*(p[i] - p[j]))
                if gap <= TOL:
                    continue
                u = _unit(p[i] - p[j], _unit(p0[i] - p0[j]))
                p[i] += 0.5 * gap * u
                p[j] -= 0.5 * gap * u
                overlap[(i, j)] = max(overlap.get((i, j), 0.0), gap)
            walls(overlap)
    keys = sorted(set(depth) | set(overlap), key=lambda k: (k[0], isinstance(k[1], str), str(k[1])))
    return p, [Contact(k[0], k[1], depth.get(k, 0.0), overlap.get(k, 0.0)) for k in keys]


@dataclass(frozen=True)
class ContactEvent:
    """A contact beginning (``begin``) or ending (``end``) at episode time ``t`` [s]: robots ``a`` and
    ``other`` (a robot index or a wall), its kind (``formpursuit.sim.separation.CONTACT_KINDS``), the gap
    [m] after the step, and the largest ``depth`` and ``overlap`` [m] of its steps so far; ``duration`` [s]
    and ``steps`` from its begin (at the begin: 0 and 1)."""

    event: str
    t: float
    a: int
    other: int | str
    kind: str
    gap: float
    depth: float
    overlap: float
    duration: float
    steps: int


@dataclass
class _Open:
    t_begin: float
    depth: float
    overlap: float
    steps: int


class ContactTracker:
    """Begin and end events from the contacts of each step (module doc).

    Args:
        radii: every robot's body radius [m], defenders first, the attacker last.
        half_extent: the walls (as :func:`resolve_contacts`), or ``None``.
        release_gap: a contact ends once no step touched it and its gap exceeds this [m].
    """

    def __init__(self, radii: Sequence[float], half_extent: tuple[float, float] | None = None,
                 release_gap: float = 0.002) -> None:
        self.radii = np.asarray(radii, dtype=np.float64)
        self.half_extent = half_extent
        self.release_gap = float(release_gap)
        self.attacker = len(self.radii) - 1
        self.open: dict[ContactKey, _Open] = {}

    def _gap(self, key: ContactKey, xy: np.ndarray) -> float:
        i, other = key
        if isinstance(other, str):
            assert self.half_extent is not None
            return float(wall_gaps(xy[i:i + 1], self.radii[i:i + 1], self.half_extent)[0, WALLS.index(other)])
        return math.hypot(*(xy[i] - xy[other])) - float(self.radii[i] + self.radii[other])

    def update(self, t: float, contacts: Sequence[Contact], xy: ArrayLike) -> list[ContactEvent]:
        """The events of the step that ended at episode time ``t`` [s] with ``contacts`` at positions
        ``xy``: the contacts that begin, in the order given, then those that end."""
        p = _as_xy(xy)
        events = []
        now = {c.key: c for c in contacts}
        for key, c in now.items():
            o = self.open.get(key)
            if o is None:
                o = self.open[key] = _Open(t, c.depth, c.overlap, 1)
                events.append(self._event("begin", t, key, o, p))
            else:
                o.depth, o.overlap, o.steps = max(o.depth, c.depth), max(o.overlap, c.overlap), o.steps + 1
        for key in [k for k in self.open if k not in now]:
            if self._gap(key, p) > self.release_gap:
                events.append(self._event("end", t, key, self.open.pop(key), p))
        return events

    def _event(self, what: str, t: float, key: ContactKey, o: _Open, p: np.ndarray) -> ContactEvent:
        return ContactEvent(what, t, key[0], key[1], contact_kind(key, self.attacker), self._gap(key, p),
                            o.depth, o.overlap, t - o.t_begin, o.steps)
