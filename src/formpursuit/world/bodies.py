"""The collision filter: each body's command changed as little as possible so that bodies never meet.

Every robot is a disc (the configuration's ``bodies`` section, docs/bodies.md).  The filter sits between a
command and the base, on every robot of its own (it is *distributed*: a robot needs only the positions of
the bodies within its sensing range and the arena's walls).  It is a barrier certificate: for each other
body ``j`` and each wall it keeps a gap ``h >= 0`` and lets it close at most at the rate ``gamma h``, and
among the commands that do so it takes the one nearest the requested command (a quadratic programme).

**The point that is filtered.**  A defender of the batched simulator is a damped double integrator
(``p' = v``, ``v' = u - C v``); its input ``u`` sets the velocity ``x = u / C`` it relaxes to.  Its
*stopping point* ``q = p + v / C`` (where it would come to rest with ``u = 0``) moves exactly as a single
integrator in that velocity, over a whole step and not just to first order::

    q(t + dt) = q(t) + dt * x          (docs/bodies.md derives it from the exact step of dynamics.py)

So the filter keeps stopping points apart, with the distance ``R_i + R_j + margin + lag_i + lag_j``, where
``lag = v_max / C`` bounds how far a body is from its stopping point.  A robot of the lab (a unicycle) is
filtered at the point ``lead`` ahead of its axle, which moves as a single integrator in the planar
velocity its ``(v, omega)`` gives it (:func:`unicycle_filter`), with ``lag = lead``.

**The barrier, exactly in discrete time.**  For two points, ``h = |d|^2 - D^2`` with ``d = q_i - q_j``.
Since ``|d + e|^2 >= |d|^2 + 2 d.e`` for every step ``e``, the linear condition
``2 d.(x_i - x_j) >= -gamma h`` gives ``h(t + dt) >= (1 - gamma dt) h(t)``: the gap never closes below
zero while ``gamma dt <= 1``.  Each of the two robots takes half (``2 d.x_i >= -gamma h / 2``), so neither
needs the other's command; a body that does not move (a stopped robot) only makes the pair safer.  A wall
at distance ``g`` from its gap line gives ``x . n >= -gamma g`` (exact: the gap is linear).  While every
gap is open, the command 0 satisfies every condition, so the programme always has a solution, and the
nearest one is no faster than the command asked for (a projection onto a convex set containing 0).

**The solver.**  The programme has two unknowns, so its solution is one of: the command itself, its
projection onto one constraint's line, or the meeting point of two lines (KKT with at most two active
constraints in the plane).  :func:`project` enumerates them all, keeps the feasible ones and returns the
nearest: an exact closed form, no iteration.  When no candidate is feasible (bodies already overlap and
their conditions conflict), it returns 0: the robot stops.

:func:`project` (numpy, batched) and :func:`project_scalar` (one body, loops; what the compiled kernel
runs) enumerate the same candidates in the same order with the same arithmetic.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from formpursuit.settings.config import Config
from formpursuit.world.compiled import scalar
from formpursuit.world.dynamics import EPS, Array

FEASIBLE_TOL = 1e-12
"""A constraint ``a.x >= b`` (``a`` a unit vector, so in m/s) counts as met above ``b - FEASIBLE_TOL``: far
below every speed of the problem, above the rounding of the meeting point of two lines."""

PARALLEL_TOL = 1e-12
"""Two constraint lines whose unit normals have a cross product below this meet nowhere (parallel)."""


def project(x0: Array, a: Array, b: Array, on: np.ndarray) -> tuple[Array, np.ndarray]:
    """The nearest ``x`` to ``x0`` with ``a_k . x >= b_k`` for every ``k`` where ``on`` (module doc).

    ``x0 [..., 2]``, ``a [..., m, 2]``, ``b [..., m]``, ``on [..., m]`` bool.  Returns ``(x [..., 2],
    feasible [...])``; where no ``x`` meets every constraint, ``x = 0`` and ``feasible`` is False.
    """
    x0 = np.asarray(x0, dtype=np.float64)
    norm = np.sqrt(a[..., 0] * a[..., 0] + a[..., 1] * a[..., 1])
    on = on & (norm > EPS)
    safe = np.where(on, norm, 1.0)
    an = np.where(on[..., None], a / safe[..., None], 0.0)  # [..., m, 2] unit normals (0 where off)
    bn = np.where(on, b / safe, -np.inf)  # [..., m]
    m = an.shape[-2]
    ax, ay = an[..., 0], an[..., 1]
    x0x, x0y = x0[..., 0:1], x0[..., 1:2]
    # one line each: the projection of x0 onto the line of a violated constraint (x0 where met or off)
    gap = np.where(on, bn - (ax * x0x + ay * x0y), 0.0)
    push = np.maximum(gap, 0.0)
    cx = [x0x, x0x + push * ax]
    cy = [x0y, x0y + push * ay]
    valid = [np.ones((*x0.shape[:-1], 1), dtype=bool), on]
    if m > 1:  # two lines each: where they meet
        k, l_ = np.triu_indices(m, 1)
        akx, aky, alx, aly = ax[..., k], ay[..., k], ax[..., l_], ay[..., l_]
        bk, bl = np.where(on, bn, 0.0)[..., k], np.where(on, bn, 0.0)[..., l_]
        det = akx * aly - aky * alx
        both = on[..., k] & on[..., l_] & (np.abs(det) > PARALLEL_TOL)
        sdet = np.where(both, det, 1.0)
        cx.append((bk * aly - bl * aky) / sdet)
        cy.append((akx * bl - alx * bk) / sdet)
        valid.append(both)
    candx, candy = np.concatenate(cx, axis=-1), np.concatenate(cy, axis=-1)  # [..., c]
    ok = np.concatenate(valid, axis=-1)
    slack = (an[..., None, :, 0] * candx[..., :, None] + an[..., None, :, 1] * candy[..., :, None]
             - bn[..., None, :])  # [..., c, m]
    ok &= np.all(slack >= -FEASIBLE_TOL, axis=-1)
    dx, dy = candx - x0x, candy - x0y
    cost = np.where(ok, dx * dx + dy * dy, np.inf)
    best = np.argmin(cost, axis=-1)[..., None]
    feasible = np.take_along_axis(ok, best, axis=-1)[..., 0]
    x = np.stack([np.take_along_axis(candx, best, axis=-1)[..., 0],
                  np.take_along_axis(candy, best, axis=-1)[..., 0]], axis=-1)
    return np.where(feasible[..., None], x, 0.0), feasible


class BarrierRules(NamedTuple):
    """The numbers of one role's filter (built once per run or per robot)."""

    gamma: float
    """Barrier rate [1/s]."""
    sense_range: float
    """Bodies whose centres are within this [m] enter the filter."""
    pair_distance: float
    """Distance [m] kept between two filtered points of this role (radii, margin, both lags)."""
    wall_gap: float
    """Distance [m] kept between a filtered point and a wall (radius, margin, lag); <= 0: no walls."""
    half_x: float
    half_y: float


def lag(v_max: float, drag: float) -> float:
    """How far a body moving at most at ``v_max`` is from its stopping point, ``v_max / C`` [m]."""
    return v_max / drag


def barrier_rules(cfg: Config, role: str) -> BarrierRules | None:
    """The filter of ``role`` (``defender`` or ``attacker``) in the batched simulator, or ``None`` where
    there is none (no bodies, or ``defence.filter`` off; for the attacker also ``defence.attacker_filter``
    off).  Distances (docs/bodies.md): defenders keep stopping points ``2 R_d + margin + 2 lag_d`` apart,
    the attacker keeps its stopping point ``R_a + R_d`` (contact) from each defender's, and every body keeps
    ``R + margin + lag`` from the walls."""
    b, w, fd = cfg.bodies, cfg.world, cfg.defence
    if not (b.any and fd.filter) or (role == "attacker" and not fd.attacker_filter):
        return None
    lag_d = lag(cfg.defender.v_max, cfg.defender.drag)
    if role == "defender":
        pair, gap = 2 * b.defender_radius + b.margin + 2 * lag_d, b.defender_radius + b.margin + lag_d
    elif role == "attacker":
        pair = b.attacker_radius + b.defender_radius
        gap = b.attacker_radius + b.margin + lag(cfg.attacker.v_max, cfg.attacker.drag)
    else:
        raise ValueError(f"role must be 'defender' or 'attacker', got {role!r}")
    return BarrierRules(fd.barrier_rate, fd.sense_range, pair, gap if w.walls else 0.0, w.field_x / 2,
                        w.field_y / 2)


def pair_constraints(q: Array, pos: Array, rules: BarrierRules, share: float = 0.5,
                     present: np.ndarray | None = None) -> tuple[Array, Array, np.ndarray]:
    """The pairwise conditions of every row of a team: ``q, pos [..., n, 2]`` the filtered points and the
    centres; returns ``a [..., n, n, 2]``, ``b [..., n, n]``, ``on [..., n, n]`` (row ``i``, other ``j``).

    A pair is on when the centres are within ``sense_range`` (strictly) and both bodies are ``present``."""
    d = q[..., :, None, :] - q[..., None, :, :]
    h = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] - rules.pair_distance * rules.pair_distance
    c = pos[..., :, None, :] - pos[..., None, :, :]
    near = c[..., 0] * c[..., 0] + c[..., 1] * c[..., 1] < rules.sense_range * rules.sense_range
    n = q.shape[-2]
    on = near & ~np.eye(n, dtype=bool)
    if present is not None:
        on &= present[..., :, None] & present[..., None, :]
    return 2.0 * d, -rules.gamma * share * h, on


def wall_constraints(q: Array, rules: BarrierRules) -> tuple[Array, Array, np.ndarray]:
    """The four walls' conditions of every point ``q [..., 2]``: ``a [..., 4, 2]``, ``b [..., 4]``,
    ``on [..., 4]``: on for the walls whose gap is within ``sense_range`` (all off when ``wall_gap <= 0``:
    a field without walls)."""
    lo_x, hi_x = -rules.half_x + rules.wall_gap, rules.half_x - rules.wall_gap
    lo_y, hi_y = -rules.half_y + rules.wall_gap, rules.half_y - rules.wall_gap
    g = np.stack([q[..., 0] - lo_x, hi_x - q[..., 0], q[..., 1] - lo_y, hi_y - q[..., 1]], axis=-1)
    a = np.broadcast_to(np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]), (*g.shape, 2))
    on = (g < rules.sense_range) & (rules.wall_gap > 0)  # walls within range, as bodies
    return a, -rules.gamma * g, on


def filter_team(pos: Array, vel: Array, u: Array, drag: float, u_max: float, rules: BarrierRules,
                present: np.ndarray | None = None) -> tuple[Array, np.ndarray]:
    """Every defender's input ``u [..., n, 2]`` through the filter (``pos, vel [..., n, 2]``): each row's
    own programme over the others within range and the walls.  Returns ``(u, changed [..., n])``.

    ``present [..., n]`` (``None``: all): the bodies that exist (a row that is not present is neither
    filtered against nor changed)."""
    q = pos + vel / drag
    a_p, b_p, on_p = pair_constraints(q, pos, rules, present=present)
    a_w, b_w, on_w = wall_constraints(q, rules)
    a = np.concatenate([a_p, a_w], axis=-2)
    b = np.concatenate([b_p, b_w], axis=-1)
    on = np.concatenate([on_p, on_w], axis=-1)
    return _filtered(u, drag, u_max, a, b, on, present)


def _filtered(u: Array, drag: float, u_max: float, a: Array, b: Array, on: np.ndarray,
              present: np.ndarray | None) -> tuple[Array, np.ndarray]:
    """``u`` where its velocity ``u / C`` meets the conditions, else ``C`` times the nearest one that does
    (0 where none does), bounded to ``u_max``; and where it changed."""
    x0 = u / drag
    x, _ = project(x0, a, b, on)
    kept = (x[..., 0] == x0[..., 0]) & (x[..., 1] == x0[..., 1])  # candidate 0: the command itself
    if present is not None:
        kept |= ~present
    speed = np.sqrt(x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1]) * drag
    scale = np.minimum(u_max / np.maximum(speed, EPS), 1.0)
    u_safe = np.where(kept[..., None], u, drag * x * scale[..., None])
    return u_safe, ~kept


def filter_attacker(pos: Array, vel: Array, u: Array, drag: float, u_max: float, defender_q: Array,
                    defender_x: Array, defender_pos: Array, rules: BarrierRules) -> tuple[Array, np.ndarray]:
    """The attacker's input ``u [..., 2]`` through its filter (``pos, vel [..., 2]``): it takes the whole
    of each pair's condition against the defenders (``defender_q [..., n, 2]`` their stopping points,
    ``defender_x`` the velocities their filtered inputs give those points this step, ``defender_pos`` their
    centres, for the range), and the walls.  Returns ``(u, changed [...])``."""
    q = pos + vel / drag
    d = q[..., None, :] - defender_q
    h = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] - rules.pair_distance * rules.pair_distance
    c = pos[..., None, :] - defender_pos
    on_p = c[..., 0] * c[..., 0] + c[..., 1] * c[..., 1] < rules.sense_range * rules.sense_range
    a_p = 2.0 * d
    b_p = -rules.gamma * h + (a_p[..., 0] * defender_x[..., 0] + a_p[..., 1] * defender_x[..., 1])
    a_w, b_w, on_w = wall_constraints(q, rules)
    return _filtered(u, drag, u_max, np.concatenate([a_p, a_w], axis=-2), np.concatenate([b_p, b_w], axis=-1),
                     np.concatenate([on_p, on_w], axis=-1), None)


class UnicycleBarrier(NamedTuple):
    """One unicycle robot's filter (its safety layer): filtered at the point ``lead`` ahead of its axle."""

    gamma: float
    """Barrier rate [1/s]."""
    lead: float
    """Distance [m] of the filtered point ahead of the axle (> 0)."""
    radius: float
    """The robot's own body [m]."""
    margin: float
    """Clearance kept beyond contact [m]."""
    sense_range: float
    """Bodies whose centres are within this [m] enter the filter."""
    half_x: float
    """Half the arena's width [m] (walls at ``+-half_x``); 0: no walls."""
    half_y: float

    def pair_distance(self, other_radius: float) -> float:
        """Distance [m] kept between this robot's filtered point and another's (each within ``lead``)."""
        return self.radius + other_radius + self.margin + 2 * self.lead

    @property
    def wall_gap(self) -> float:
        return self.radius + self.margin + self.lead if self.half_x > 0 else 0.0


def lead_point(x: float, y: float, yaw: float, lead: float) -> tuple[float, float]:
    """The point ``lead`` ahead of the axle of a robot at ``(x, y)`` heading ``yaw``."""
    return x + lead * math.cos(yaw), y + lead * math.sin(yaw)


def unicycle_filter(pose: tuple[float, float, float], v: float, omega: float, others: Array,
                    other_radii: Array, rules: UnicycleBarrier, v_max: float, omega_max: float,
                    share: float = 0.5) -> tuple[float, float, bool]:
    """A unicycle command ``(v, omega)`` through the filter: the robot at ``pose = (x, y, yaw)``, the other
    bodies' poses ``others [m, 3]`` and radii ``other_radii [m]``.  The point ``lead`` ahead of the axle
    moves at ``R(yaw) (v, lead omega)``; that velocity is filtered (each pair's condition shared by
    ``share``: 0.5 between robots that all filter, 1 against bodies that do not), then turned back into
    ``(v, omega)`` and scaled down, both together, into the limits (which keeps every condition while the
    gaps are open).  Returns ``(v, omega, changed)``; ``(0, 0, True)`` when no command is safe."""
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = lead_point(x, y, yaw, rules.lead)
    xv = np.array([c * v - s * rules.lead * omega, s * v + c * rules.lead * omega])
    others = np.asarray(others, dtype=np.float64).reshape(-1, 3)
    radii = np.asarray(other_radii, dtype=np.float64).reshape(-1)
    if radii.shape[0] != others.shape[0]:
        raise ValueError(f"{others.shape[0]} poses but {radii.shape[0]} radii")
    ox = others[:, 0] + rules.lead * np.cos(others[:, 2])
    oy = others[:, 1] + rules.lead * np.sin(others[:, 2])
    dx, dy = lx - ox, ly - oy
    dist = np.array([rules.pair_distance(float(r)) for r in radii])
    h = dx * dx + dy * dy - dist * dist
    cx, cy = x - others[:, 0], y - others[:, 1]
    on_p = cx * cx + cy * cy < rules.sense_range * rules.sense_range
    a_p = np.stack([2.0 * dx, 2.0 * dy], axis=-1)
    b_p = -rules.gamma * share * h
    walls = BarrierRules(rules.gamma, rules.sense_range, 0.0, rules.wall_gap, rules.half_x, rules.half_y)
    a_w, b_w, on_w = wall_constraints(np.array([lx, ly]), walls)
    a = np.concatenate([a_p, a_w], axis=0)
    b = np.concatenate([b_p, b_w], axis=0)
    on = np.concatenate([on_p, on_w], axis=0)
    out, feasible = project(xv, a, b, on)
    if feasible and out[0] == xv[0] and out[1] == xv[1]:
        return v, omega, False
    if not feasible:
        return 0.0, 0.0, True
    v_new = c * out[0] + s * out[1]
    omega_new = (-s * out[0] + c * out[1]) / rules.lead
    scale = 1.0
    if abs(v_new) > v_max:
        scale = min(scale, v_max / abs(v_new))
    if abs(omega_new) > omega_max:
        scale = min(scale, omega_max / abs(omega_new))
    return float(v_new * scale), float(omega_new * scale), True


# ---------------------------------------------------------------------------------------------------------
# Scalar form, for the compiled kernel
# ---------------------------------------------------------------------------------------------------------


@scalar
def _meets_all(cx: float, cy: float, an: Array, bn: Array, m: int) -> bool:
    """Whether ``(cx, cy)`` meets the first ``m`` normalised conditions (:func:`project`'s test)."""
    for j in range(m):
        if an[j, 0] * cx + an[j, 1] * cy - bn[j] < -FEASIBLE_TOL:
            return False
    return True


@scalar
def project_scalar(x0x: float, x0y: float, a: Array, b: Array, on: np.ndarray, m: int,
                   an: Array, bn: Array) -> tuple[float, float, bool]:
    """:func:`project` of one body: constraints ``a [M, 2]``, ``b [M]``, ``on [M]``, of which the first
    ``m`` are used; ``an [M, 2]``, ``bn [M]``: scratch.  Returns ``(x, y, feasible)``.

    The same candidates in the same order as the array form, so the same answer; it stops at once when
    the command itself is safe (cost 0, which no later candidate can beat: the array form's argmin takes
    the first of equal costs)."""
    for k in range(m):
        nk = math.sqrt(a[k, 0] * a[k, 0] + a[k, 1] * a[k, 1])
        if on[k] and nk > EPS:
            an[k, 0], an[k, 1], bn[k] = a[k, 0] / nk, a[k, 1] / nk, b[k] / nk
        else:
            an[k, 0], an[k, 1], bn[k] = 0.0, 0.0, -math.inf
    if _meets_all(x0x, x0y, an, bn, m):
        return x0x, x0y, True
    best, bx, by, found = math.inf, 0.0, 0.0, False
    for k in range(m):  # one line each
        if bn[k] == -math.inf:
            continue
        push = max(bn[k] - (an[k, 0] * x0x + an[k, 1] * x0y), 0.0)
        cx, cy = x0x + push * an[k, 0], x0y + push * an[k, 1]
        dx, dy = cx - x0x, cy - x0y
        cost = dx * dx + dy * dy
        if cost < best and _meets_all(cx, cy, an, bn, m):
            best, bx, by, found = cost, cx, cy, True
    for k in range(m):  # two lines each, in np.triu_indices(m, 1)'s order
        if bn[k] == -math.inf:
            continue
        for ll in range(k + 1, m):
            if bn[ll] == -math.inf:
                continue
            det = an[k, 0] * an[ll, 1] - an[k, 1] * an[ll, 0]
            if not abs(det) > PARALLEL_TOL:
                continue
            cx = (bn[k] * an[ll, 1] - bn[ll] * an[k, 1]) / det
            cy = (an[k, 0] * bn[ll] - an[ll, 0] * bn[k]) / det
            dx, dy = cx - x0x, cy - x0y
            cost = dx * dx + dy * dy
            if cost < best and _meets_all(cx, cy, an, bn, m):
                best, bx, by, found = cost, cx, cy, True
    if not found:
        return 0.0, 0.0, False
    return bx, by, True


@scalar
def _filtered_scalar(ux: float, uy: float, drag: float, u_max: float, fs: Array, fon: np.ndarray,
                     m: int) -> tuple[float, float, bool]:
    """:func:`_filtered` of one body whose ``m`` conditions are in ``fs[:m, 0:3]`` (``a``, ``b``)."""
    x0x, x0y = ux / drag, uy / drag
    x, y, _ = project_scalar(x0x, x0y, fs[:, 0:2], fs[:, 2], fon, m, fs[:, 3:5], fs[:, 5])
    if x == x0x and y == x0y:
        return ux, uy, False
    speed = math.sqrt(x * x + y * y) * drag
    scale = min(u_max / max(speed, EPS), 1.0)
    return drag * x * scale, drag * y * scale, True


@scalar
def _walls_scalar(qx: float, qy: float, barrier: Array, fs: Array, fon: np.ndarray, m: int) -> int:
    """Append the four walls' conditions of the point ``(qx, qy)`` at row ``m`` of ``fs``; the new count."""
    gamma, wall, hx, hy = barrier[1], barrier[4], barrier[5], barrier[6]
    if not wall > 0:
        return m
    lo_x, hi_x, lo_y, hi_y = -hx + wall, hx - wall, -hy + wall, hy - wall
    gaps = (qx - lo_x, hi_x - qx, qy - lo_y, hi_y - qy)
    sense = barrier[2]
    for w in range(4):
        if not gaps[w] < sense:
            continue
        fs[m, 0] = 1.0 if w == 0 else (-1.0 if w == 1 else 0.0)
        fs[m, 1] = 1.0 if w == 2 else (-1.0 if w == 3 else 0.0)
        fs[m, 2] = -gamma * gaps[w]
        fon[m] = True
        m += 1
    return m


@scalar
def filter_row_scalar(i: int, pos: Array, vel: Array, u: Array, drag: float, u_max: float, barrier: Array,
                      fs: Array, fon: np.ndarray) -> bool:
    """:func:`filter_team` of row ``i`` of one episode (``pos, vel, u [n, 2]``; ``barrier``: the packed
    filter of :func:`formpursuit.world.defence.pack_barrier`); rewrites ``u[i]``, returns whether it
    changed.  ``fs [n + 3, 6]``, ``fon [n + 3]``: scratch."""
    n = pos.shape[0]
    gamma, sense, pair = barrier[1], barrier[2], barrier[3]
    qix, qiy = pos[i, 0] + vel[i, 0] / drag, pos[i, 1] + vel[i, 1] / drag
    m = 0
    for j in range(n):
        if j == i:
            continue
        cx, cy = pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1]
        if not cx * cx + cy * cy < sense * sense:
            continue
        dx, dy = qix - (pos[j, 0] + vel[j, 0] / drag), qiy - (pos[j, 1] + vel[j, 1] / drag)
        h = dx * dx + dy * dy - pair * pair
        fs[m, 0], fs[m, 1], fs[m, 2] = 2.0 * dx, 2.0 * dy, -gamma * 0.5 * h
        fon[m] = True
        m += 1
    m = _walls_scalar(qix, qiy, barrier, fs, fon, m)
    ux, uy, changed = _filtered_scalar(u[i, 0], u[i, 1], drag, u_max, fs, fon, m)
    u[i, 0], u[i, 1] = ux, uy
    return changed


@scalar
def filter_attacker_scalar(ax: float, ay: float, avx: float, avy: float, ux: float, uy: float, drag: float,
                           u_max: float, dpos: Array, dvel: Array, du: Array, d_drag: float, barrier: Array,
                           fs: Array, fon: np.ndarray) -> tuple[float, float]:
    """:func:`filter_attacker` of one episode: the attacker at ``(ax, ay)`` moving at ``(avx, avy)`` with
    input ``(ux, uy)``; the defenders' ``dpos, dvel`` and filtered inputs ``du [n, 2]``.  Returns the
    filtered input.  ``fs [n + 4, 6]``, ``fon [n + 4]``: scratch."""
    n = dpos.shape[0]
    gamma, sense, pair = barrier[1], barrier[2], barrier[3]
    qx, qy = ax + avx / drag, ay + avy / drag
    m = 0
    for j in range(n):
        cx, cy = ax - dpos[j, 0], ay - dpos[j, 1]
        if not cx * cx + cy * cy < sense * sense:
            continue
        dx, dy = qx - (dpos[j, 0] + dvel[j, 0] / d_drag), qy - (dpos[j, 1] + dvel[j, 1] / d_drag)
        h = dx * dx + dy * dy - pair * pair
        a0, a1 = 2.0 * dx, 2.0 * dy
        fs[m, 0], fs[m, 1] = a0, a1
        fs[m, 2] = -gamma * h + (a0 * (du[j, 0] / d_drag) + a1 * (du[j, 1] / d_drag))
        fon[m] = True
        m += 1
    m = _walls_scalar(qx, qy, barrier, fs, fon, m)
    out_x, out_y, _ = _filtered_scalar(ux, uy, drag, u_max, fs, fon, m)
    return out_x, out_y


__all__ = [
    "FEASIBLE_TOL",
    "BarrierRules",
    "UnicycleBarrier",
    "barrier_rules",
    "filter_attacker",
    "filter_attacker_scalar",
    "filter_row_scalar",
    "filter_team",
    "lag",
    "lead_point",
    "pair_constraints",
    "project",
    "project_scalar",
    "unicycle_filter",
    "wall_constraints",
]
