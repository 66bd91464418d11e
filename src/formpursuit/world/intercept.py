"""The last line: one defender leaves its slot to meet an attacker that is about to reach the disk.

The formation decides where the team waits and how it closes; it cannot make a robot on the far side of
the ring arrive in time when the attacker is already close (the ``close`` spawn, docs/attackers.md).  The
last line is a rule every defender applies for itself, beside the tracking law (docs/paper.md #13, and
docs/architecture.md where it describes one defender's tick):

1. **Threat.**  The attacker's straight run from where it is to the disk's centre, at its top speed
   ``v_a``, reaches the disk's edge after ``t_b = max(|p_a| - rho_p, 0) / v_a``.  Only when
   ``t_b <= horizon`` (``defence.last_line_s``; 0 switches the rule off) and the run is *open* does
   anyone act.  The run is covered, for a defender, when a neighbour it hears is already within ``r_cap``
   of one of its points ``q_k`` (below), or when it is itself and so is its own slot: the formation then
   stands across the run (a cup's bottom, a closing ring) and nobody leaves it.  (A defender that stands
   on the run only because it took the last line does not count as covering it for itself, or it would
   go back to its slot and leave the run open again.)
2. **Who.**  Along that run, at :data:`SAMPLES` instants ``t_k`` from now to ``t_b``, defender ``i`` is in
   time for the point ``q_k`` when ``|q_k - p_i| - r_cap <= v_d t_k``.  Its score is the first such
   ``t_k`` (the earliest point it can hold), or, when it is in time for none, a large constant plus its
   smallest lateness ``min_k (|q_k - p_i| - r_cap - v_d t_k)``.  A defender takes the last line when no
   neighbour it hears (within ``r_com``, the communication graph of eq. 3) ranks before it: by score,
   then by its lead at its point, then by position (``x``, then ``y``), so that every robot ranks alike
   without knowing ids (two defenders at the same point both go).  It needs nothing beyond what a robot
   has: its pose, its estimate, the attacker's state, its neighbours' positions.  Two defenders out of
   each other's range may both go.
3. **Where.**  Its reference becomes that point ``q_k`` (the point of least lateness when none is in
   time), still: ``p_i* = q_k``, ``v_i* = 0``; the tracking law then drives it there at full speed.  Its
   estimate ``theta_i`` goes on as before, so it rejoins its slot once the threat is over.

The straight run is the threat, whatever the attacker's strategy: any attacker must end at the disk, and
near the disk there is little room left to bend.  Positions are those before the step, as for eq. 3.
"""

from __future__ import annotations

import math

import numpy as np

from formpursuit.world.compiled import scalar
from formpursuit.world.dynamics import Array

SAMPLES = 32
"""Instants at which the run is checked, from now to the attacker's arrival at the disk's edge."""

LATE = 1e6
"""Score offset [s] of a defender that is in time for no point of the run (it ranks after every one that
is)."""

FRACTIONS = np.linspace(0.0, 1.0, SAMPLES)
"""The :data:`SAMPLES` instants as fractions of the run's duration ``t_b`` (``t_k = t_b FRACTIONS[k]``)."""


def time_to_disk(ap: Array, rho_p: float, v_attacker: float) -> Array:
    """``t_b [...]`` [s]: when the attacker's straight run from ``ap [..., 2]`` at top speed reaches the
    disk's edge (0 inside it); the last line acts only while ``t_b <= defence.last_line_s``."""
    out: Array = np.maximum(np.linalg.norm(ap, axis=-1) - rho_p, 0.0) / v_attacker
    return out


def last_line(
    dp: Array,
    ap: Array,
    adj: np.ndarray,
    horizon_s: float,
    rho_p: float,
    r_cap: float,
    v_attacker: float,
    v_defender: float,
    slots: Array | None = None,
) -> tuple[np.ndarray, Array]:
    """Which defenders take the last line and the points they hold (module doc).

    Args:
        dp: defender positions ``[..., n, 2]`` [m].
        ap: attacker positions ``[..., 2]`` [m] (the disk's centre is the origin).
        adj: who hears whom ``[..., n, n]`` (bool, ``comm_graph``); the diagonal is ignored.
        horizon_s: ``defence.last_line_s`` [s]; ``<= 0``: nobody, ever.
        rho_p, r_cap: the disk's radius and the capture distance [m].
        v_attacker, v_defender: top speeds [m/s].
        slots: each defender's own slot reference of the step ``[..., n, 2]`` [m] (``None``: its position
            stands for it).

    Returns:
        ``(on [..., n] bool, aim [..., n, 2])``: ``aim`` is each defender's point (also where ``on`` is
        false, for inspection); the caller replaces the slot reference of the ``on`` ones by it.
    """
    dp = np.asarray(dp, dtype=np.float64)
    ap = np.broadcast_to(np.asarray(ap, dtype=np.float64), (*dp.shape[:-2], 2))
    n = dp.shape[-2]
    r = np.linalg.norm(ap, axis=-1)  # [...]
    t_b = time_to_disk(ap, rho_p, v_attacker)
    threat = (t_b <= horizon_s) if horizon_s > 0 else np.zeros(r.shape, dtype=bool)
    e = -ap / np.maximum(r, 1e-12)[..., None]  # toward the centre
    t = t_b[..., None] * FRACTIONS  # [..., K]
    q = ap[..., None, :] + e[..., None, :] * (v_attacker * t)[..., None]  # [..., K, 2]
    gap = np.linalg.norm(q[..., None, :, :] - dp[..., :, None, :], axis=-1) - r_cap  # [..., n, K]
    late = gap - v_defender * t[..., None, :]
    in_time = late <= 0.0
    any_in_time = in_time.any(axis=-1)  # [..., n]
    first = np.argmax(in_time, axis=-1)
    best_late = np.argmin(late, axis=-1)
    k = np.where(any_in_time, first, best_late)  # [..., n]
    t_k = np.take_along_axis(np.broadcast_to(t[..., None, :], late.shape), k[..., None], axis=-1)[..., 0]
    score = np.where(any_in_time, t_k, LATE + np.min(late, axis=-1))  # [..., n]
    aim = np.take_along_axis(q, np.broadcast_to(k[..., None], (*k.shape, 2)), axis=-2)  # [..., n, 2]
    margin = np.take_along_axis(late, k[..., None], axis=-1)[..., 0]  # lateness at the point (<= 0: early)
    heard = np.asarray(adj, dtype=bool) & ~np.eye(n, dtype=bool)
    covers = np.min(gap, axis=-1) <= 0.0  # [..., n]: within r_cap of the run now
    own = covers if slots is None else covers & _within_cap(q, np.asarray(slots, dtype=np.float64), r_cap)
    covered = own | np.any(heard & covers[..., None, :], axis=-1)  # [..., n]
    on = threat[..., None] & ~covered & ~np.any(heard & _ranks_before(score, margin, dp), axis=-1)
    return on, aim


def _within_cap(q: Array, pts: Array, r_cap: float) -> np.ndarray:
    """``[..., n]``: which of ``pts [..., n, 2]`` lie within ``r_cap`` of one of the run's points
    ``q [..., K, 2]``."""
    gap: np.ndarray = np.min(np.linalg.norm(q[..., None, :, :] - pts[..., :, None, :], axis=-1), axis=-1)
    return gap - r_cap <= 0.0


def _ranks_before(score: Array, margin: Array, dp: Array) -> np.ndarray:
    """``[..., i, j]``: defender ``j`` ranks before ``i`` (lower score; then the larger lead at its point;
    then the smaller ``x``, then the smaller ``y``: an order every robot forms alike without ids)."""
    keys = (score, margin, dp[..., 0], dp[..., 1])
    before = np.zeros((*score.shape, score.shape[-1]), dtype=bool)
    equal = np.ones_like(before)
    for key in keys:
        kj, ki = key[..., None, :], key[..., :, None]
        before |= equal & (kj < ki)
        equal &= kj == ki
    return before


def apply_last_line(p_ref: Array, v_ref: Array, on: np.ndarray, aim: Array) -> tuple[Array, Array]:
    """The references with the last line's defenders at their points, still: ``[..., n, 2]`` each."""
    if not np.any(on):
        return p_ref, v_ref
    mask = on[..., None]
    return np.where(mask, aim, p_ref), np.where(mask, 0.0, v_ref)


@scalar
def last_line_scalar(pos: Array, ax: float, ay: float, slots: Array, r_com: float, horizon_s: float,
                     rho_p: float, r_cap: float, v_attacker: float, v_defender: float, fractions: Array,
                     on: np.ndarray, aim: Array, scratch: Array) -> None:
    """:func:`last_line` of one episode, its graph the communication graph of ``pos [n, 2]`` (neighbours
    strictly within ``r_com``): writes ``on [n]`` and ``aim [n, 2]``.  ``slots [n, 2]``: each defender's
    slot reference of the step; ``fractions``: :data:`FRACTIONS`; ``scratch [4 n]``.  The reference's
    operations in its order (its ``linalg.norm`` of a 2-vector is ``sqrt(x*x + y*y)``); its ``argmax`` and
    ``argmin`` take the first index, as the strict comparisons here do."""
    n = pos.shape[0]
    score, margin, covers, own = scratch[0:n], scratch[n:2 * n], scratch[2 * n:3 * n], scratch[3 * n:4 * n]
    r = math.sqrt(ax * ax + ay * ay)
    t_b = max(r - rho_p, 0.0) / v_attacker
    if not (horizon_s > 0 and t_b <= horizon_s):
        for i in range(n):
            on[i] = False
        return
    rr = max(r, 1e-12)
    ex, ey = -ax / rr, -ay / rr
    samples = fractions.shape[0]
    for i in range(n):
        first = -1
        best = 0
        best_late = math.inf
        min_gap = math.inf
        min_slot = math.inf
        for k in range(samples):
            t = t_b * fractions[k]
            qx = ax + ex * (v_attacker * t)
            qy = ay + ey * (v_attacker * t)
            dx, dy = qx - pos[i, 0], qy - pos[i, 1]
            gap = math.sqrt(dx * dx + dy * dy) - r_cap
            late = gap - v_defender * t
            if first < 0 and late <= 0.0:
                first = k
            if late < best_late:
                best_late, best = late, k
            min_gap = min(min_gap, gap)
            sx, sy = qx - slots[i, 0], qy - slots[i, 1]
            min_slot = min(min_slot, math.sqrt(sx * sx + sy * sy))
        k = first if first >= 0 else best
        t = t_b * fractions[k]
        qx = ax + ex * (v_attacker * t)
        qy = ay + ey * (v_attacker * t)
        dx, dy = qx - pos[i, 0], qy - pos[i, 1]
        margin[i] = (math.sqrt(dx * dx + dy * dy) - r_cap) - v_defender * t
        score[i] = t if first >= 0 else LATE + best_late
        aim[i, 0], aim[i, 1] = qx, qy
        covers[i] = 1.0 if min_gap <= 0.0 else 0.0
        own[i] = 1.0 if (min_gap <= 0.0 and min_slot - r_cap <= 0.0) else 0.0
    for i in range(n):
        covered = own[i] != 0.0
        beaten = False
        for j in range(n):
            if j == i:
                continue
            dx, dy = pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1]
            if not math.sqrt(dx * dx + dy * dy) < r_com:
                continue
            covered = covered or covers[j] != 0.0
            # j ranks before i: lower score, then the larger lead, then the smaller x, then the smaller y
            if score[j] != score[i]:
                beaten = beaten or score[j] < score[i]
            elif margin[j] != margin[i]:
                beaten = beaten or margin[j] < margin[i]
            elif pos[j, 0] != pos[i, 0]:
                beaten = beaten or pos[j, 0] < pos[i, 0]
            else:
                beaten = beaten or pos[j, 1] < pos[i, 1]
        on[i] = not covered and not beaten


__all__ = ["FRACTIONS", "LATE", "SAMPLES", "apply_last_line", "last_line", "last_line_scalar", "time_to_disk"]
