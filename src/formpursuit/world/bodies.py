"""The collision filter: each body's command changed as little as possible so that bodies never meet.

Every robot is a disc (the configuration's ``bodies`` section, docs/bodies.md).  The filter sits between a
command and the base, on every robot of its own (it is *distributed*: a robot needs only the positions and
velocities of the bodies within its sensing range, and the arena's walls).  It is a barrier certificate:
for each other body and each wall a gap ``h`` must stay ``>= 0``, and among the commands that keep it so
the filter takes the one nearest the requested command (a quadratic programme in two unknowns).

**The simulator's bodies** are damped double integrators (``p' = v``, ``v' = u - C v``), so a gap's
second derivative holds the input: the barrier is of second order.  With rates ``alpha_1, alpha_2`` the
condition ``h'' + (alpha_1 + alpha_2) h' + alpha_1 alpha_2 h >= 0`` keeps ``h >= 0`` from any start at
rest.  Choosing ``alpha_1 + alpha_2 = C`` (``alpha_1 = gamma``, ``defence.barrier_rate``, and ``alpha_2 = C -
gamma``) cancels the drag's term, and the condition is linear in the inputs with no velocity term of
either sign:

    pair, h = |d|^2 - D^2, d = p_i - p_j:   2 d.(u_i - u_j) >= -2 |v_i - v_j|^2 - k h
    wall, h = g (distance to the wall less R + margin), inward normal n:   n.u >= -k g

with ``k = gamma (C - gamma)``.  So while every gap is open the input 0 meets every condition: the
programme always has a solution, and the nearest one is no larger than the requested input (a projection
onto a convex set that holds 0), within the input bound.  Two defenders each take half of their pair's
condition, so neither needs the other's command; the simulated attacker takes the whole of its pairs with
the defenders (it knows their filtered inputs), at contact distance, as the capture (contact plus a margin)
comes first.  The guarantee is the continuous-time one; the simulator holds ``u`` over a step, and the
margin covers that (the tests measure it).

**A unicycle robot** (the lab's, in its safety layer) takes velocity commands: the point ``lead`` ahead of
its axle moves as a single integrator in the planar velocity ``R(yaw) (v, lead omega)``, so there the
first-order condition ``2 d.x >= -gamma h`` (shared) and ``n.x >= -gamma g`` filter that velocity
(:func:`unicycle_filter`), with each body's filtered point within ``lead`` of its centre.

**The solver.**  A programme in two unknowns has its solution at the requested command, at its
projection onto one condition's line, or where two lines meet (KKT with at most two active conditions in
the plane).  :func:`project` enumerates them all, keeps the feasible ones and returns the nearest: an
exact closed form, no iteration.  When none is feasible (bodies already overlapping, with conditions that
conflict) it returns 0: the robot stops.  :func:`project` (numpy, batched) and :func:`project_scalar` (one
body, loops; what the compiled kernel runs) enumerate the same candidates in the same order with the same
arithmetic.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from formpursuit.world.compiled import scalar
from formpursuit.world.dynamics import EPS, Array

if TYPE_CHECKING:
    from formpursuit.settings.config import Config

FEASIBLE_TOL = 1e-12
"""A constraint ``a.x >= b`` (``a`` a unit vector, so in m/s) counts as met above ``b - FEASIBLE_TOL``: far
below every speed of the problem, above the rounding of the meeting point of two lines."""

PARALLEL_TOL = 1e-12
"""Two constraint lines whose unit normals have a cross product below this meet nowhere (parallel)."""


def project(x0: Array, a: Array, b: Array, on: np.ndarray) -> tuple[Array, np.ndarray]:
    """The nearest ``x`` to ``x0`` with ``a_k . x >= b_k`` for every ``k`` where ``on`` (module doc).

    ``x0 [..., 2]``, ``a [..., m, 2]``, ``b [..., m]``, ``on [..., m]`` bool.  Returns ``(x [..., 2],
    feasible [...])``; where no ``x`` meets every constraint, ``x = 0`` and ``feasible`` is False.

    Only the rows whose ``x0`` breaks a constraint are enumerated (elsewhere ``x0``, candidate 0, is the
    answer): the same numbers as enumerating every row, at the cost of the few that need it.
    """
    x0 = np.asarray(x0, dtype=np.float64)
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    lead = x0.shape[:-1]
    m = a.shape[-2]
    a, b, on = (np.broadcast_to(a, (*lead, m, 2)), np.broadcast_to(b, (*lead, m)),
                np.broadcast_to(on, (*lead, m)))
    if m == 0:  # nothing to meet
        return x0.copy(), np.ones(lead, dtype=bool)
    flat_x0 = x0.reshape(-1, 2)
    flat_a, flat_b, flat_on = a.reshape(-1, m, 2), b.reshape(-1, m), on.reshape(-1, m)
    norm = np.sqrt(flat_a[..., 0] * flat_a[..., 0] + flat_a[..., 1] * flat_a[..., 1])
    use = flat_on & (norm > EPS)
    safe = np.where(use, norm, 1.0)
    slack0 = ((flat_a[..., 0] / safe) * flat_x0[:, 0:1] + (flat_a[..., 1] / safe) * flat_x0[:, 1:2]
              - flat_b / safe)
    # a condition that is on but not finite (a body of unknown place) leaves no safe command
    bad = np.any(flat_on & ~(np.isfinite(flat_a).all(axis=-1) & np.isfinite(flat_b)), axis=-1)
    bad |= ~np.isfinite(flat_x0).all(axis=-1)
    broken = np.flatnonzero(np.any(use & (slack0 < -FEASIBLE_TOL), axis=-1) & ~bad)
    x = flat_x0.copy()
    feasible = np.ones(flat_x0.shape[0], dtype=bool)
    if broken.size:
        x[broken], feasible[broken] = _project_all(flat_x0[broken], flat_a[broken], flat_b[broken],
                                                   flat_on[broken])
    x[bad], feasible[bad] = 0.0, False
    return x.reshape(x0.shape), feasible.reshape(lead)


def _project_all(x0: Array, a: Array, b: Array, on: np.ndarray) -> tuple[Array, np.ndarray]:
    """:func:`project` by enumerating every row's candidates."""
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
    """The numbers of one role's filter in the batched simulator (built once per run)."""

    gain: float
    """``alpha_1 alpha_2 = gamma (C - gamma)`` [1/s^2] (module doc)."""
    sense_range: float
    """Bodies and walls within this [m] enter the filter."""
    pair_distance: float
    """Centre distance [m] kept from each other body (radii, and for teammates the margin)."""
    wall_gap: float
    """Distance [m] kept between a centre and a wall (radius and margin); <= 0: no walls."""
    half_x: float
    half_y: float
    drag_gap: float = 0.0
    """The other bodies' drag less this one's [1/s] (the attacker's against the defenders: the term
    ``2 (C_d - C_a) d.v_d`` its rates do not cancel; 0 between teammates)."""


def barrier_rules(cfg: Config, role: str) -> BarrierRules | None:
    """The filter of ``role`` (``defender`` or ``attacker``) in the batched simulator, or ``None`` where
    there is none (no bodies, or ``defence.filter`` off; for the attacker also ``defence.attacker_filter``
    ``off``).  Distances (docs/bodies.md): a defender keeps ``2 R_d + margin`` from each teammate, the
    attacker (with ``attacker_filter: bodies``) ``R_a + R_d`` (contact) from each defender, and every body
    ``R + margin`` from the walls."""
    b, w, fd = cfg.bodies, cfg.world, cfg.defence
    if not (b.any and fd.filter) or (role == "attacker" and fd.attacker_filter == "off"):
        return None
    if role == "defender":
        pair, gap, drag = 2 * b.defender_radius + b.margin, b.defender_radius + b.margin, cfg.defender.drag
    elif role == "attacker":
        pair = b.attacker_radius + b.defender_radius if fd.attacker_filter == "bodies" else 0.0
        gap, drag = b.attacker_radius + b.margin, cfg.attacker.drag
    else:
        raise ValueError(f"role must be 'defender' or 'attacker', got {role!r}")
    gamma = fd.barrier_rate
    drag_gap = cfg.defender.drag - drag
    return BarrierRules(gamma * (drag - gamma), fd.sense_range, pair, gap if w.walls else 0.0, w.field_x / 2,
                        w.field_y / 2, drag_gap)


def _pair_terms(p_i: Array, p_j: Array, v_i: Array, v_j: Array,
                rules: BarrierRules) -> tuple[Array, Array, Array, Array]:
    """Of each pair (broadcast ``p_i - p_j``): ``d``, ``|d|^2``, the gap ``h = |d|^2 - D^2`` and
    ``|v_i - v_j|^2``."""
    d = p_i - p_j
    dist2 = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]
    dv = v_i - v_j
    rel2 = dv[..., 0] * dv[..., 0] + dv[..., 1] * dv[..., 1]
    return d, dist2, dist2 - rules.pair_distance * rules.pair_distance, rel2


def pair_constraints(pos: Array, vel: Array, rules: BarrierRules,
                     share: float = 0.5) -> tuple[Array, Array, np.ndarray]:
    """The pairwise conditions on the inputs of every row of a team (``pos, vel [..., n, 2]``): returns
    ``a [..., n, n, 2]``, ``b [..., n, n]``, ``on [..., n, n]`` (row ``i``, other ``j``), each row taking
    ``share`` of ``2 d.(u_i - u_j) >= -2 |v_i - v_j|^2 - k h``.

    A pair is on when the centres are within ``sense_range`` (strictly)."""
    d, dist2, h, rel2 = _pair_terms(pos[..., :, None, :], pos[..., None, :, :], vel[..., :, None, :],
                                    vel[..., None, :, :], rules)
    n = pos.shape[-2]
    on = (dist2 < rules.sense_range * rules.sense_range) & ~np.eye(n, dtype=bool)
    return 2.0 * d, -share * (2.0 * rel2 + rules.gain * h), on


def wall_constraints(pos: Array, rules: BarrierRules) -> tuple[Array, Array, np.ndarray]:
    """The four walls' conditions on the input of every body at ``pos [..., 2]`` (``n.u >= -k g``, ``g``
    the distance to the wall less ``wall_gap``, ``k`` the rules' ``gain``): ``a [..., 4, 2]``, ``b [...,
    4]``, ``on [..., 4]``: on for the walls within ``sense_range`` (all off when ``wall_gap <= 0``: a field
    without walls)."""
    lo_x, hi_x = -rules.half_x + rules.wall_gap, rules.half_x - rules.wall_gap
    lo_y, hi_y = -rules.half_y + rules.wall_gap, rules.half_y - rules.wall_gap
    g = np.stack([pos[..., 0] - lo_x, hi_x - pos[..., 0], pos[..., 1] - lo_y, hi_y - pos[..., 1]], axis=-1)
    a = np.broadcast_to(np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]), (*g.shape, 2))
    on = (g < rules.sense_range) & (rules.wall_gap > 0)  # walls within range, as bodies
    return a, -rules.gain * g, on


def filter_team(pos: Array, vel: Array, u: Array, u_max: float,
                rules: BarrierRules) -> tuple[Array, np.ndarray]:
    """Every defender's input ``u [..., n, 2]`` through the filter (``pos, vel [..., n, 2]``): each row's
    own programme over the others within range and the walls.  Returns ``(u, changed [..., n])``."""
    a_p, b_p, on_p = pair_constraints(pos, vel, rules)
    a_w, b_w, on_w = wall_constraints(pos, rules)
    return _filtered(u, u_max, np.concatenate([a_p, a_w], axis=-2), np.concatenate([b_p, b_w], axis=-1),
                     np.concatenate([on_p, on_w], axis=-1))


def _filtered(u: Array, u_max: float, a: Array, b: Array, on: np.ndarray) -> tuple[Array, np.ndarray]:
    """``u`` where it meets the conditions, else the nearest input that does (0 where none does), bounded
    to ``u_max``; and where it changed."""
    x, _ = project(u, a, b, on)
    kept = (x[..., 0] == u[..., 0]) & (x[..., 1] == u[..., 1])  # candidate 0: the command itself
    norm = np.sqrt(x[..., 0] * x[..., 0] + x[..., 1] * x[..., 1])
    scale = np.minimum(u_max / np.maximum(norm, EPS), 1.0)
    u_safe = np.where(kept[..., None], u, x * scale[..., None])
    return u_safe, ~kept


def filter_attacker(pos: Array, vel: Array, u: Array, u_max: float, defender_pos: Array,
                    defender_vel: Array, defender_u: Array, rules: BarrierRules) -> tuple[Array, np.ndarray]:
    """The attacker's input ``u [..., 2]`` through its filter (``pos, vel [..., 2]``): it takes the whole
    of each pair's condition against the defenders (``defender_pos, defender_vel [..., n, 2]``, and
    ``defender_u`` their filtered inputs of this step), and the walls.  Returns ``(u, changed [...])``."""
    d, dist2, h, rel2 = _pair_terms(pos[..., None, :], defender_pos, vel[..., None, :], defender_vel, rules)
    on_p = (dist2 < rules.sense_range * rules.sense_range) & (rules.pair_distance > 0)
    a_p = 2.0 * d
    pushed = a_p[..., 0] * defender_u[..., 0] + a_p[..., 1] * defender_u[..., 1]
    # the defenders' own drag differs from the attacker's, whose rates cancel only its own
    dragged = rules.drag_gap * (a_p[..., 0] * defender_vel[..., 0] + a_p[..., 1] * defender_vel[..., 1])
    b_p = -(2.0 * rel2 + rules.gain * h) + pushed - dragged
    a_w, b_w, on_w = wall_constraints(pos, rules)
    return _filtered(u, u_max, np.concatenate([a_p, a_w], axis=-2), np.concatenate([b_p, b_w], axis=-1),
                     np.concatenate([on_p, on_w], axis=-1))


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
    ``share``: 0.5 between robots that all filter, 1 against bodies that do not) within the base's limits
    (four more conditions on the same velocity), then turned back into ``(v, omega)``.  Returns ``(v,
    omega, changed)``; ``(0, 0, True)`` when no command is safe."""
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
    a_w, b_w, on_w = wall_constraints(np.array([lx, ly]), walls)  # a single integrator: n.x >= -gamma g
    # the base's limits, |v| <= v_max and |omega| <= omega_max, are four more lines in the lead point's
    # velocity (they hold 0, so the programme keeps its answer; scaling afterwards would kill the forward
    # speed whenever the filter asked for a turn, as omega = lateral / lead is large)
    fwd, side = np.array([c, s]), np.array([-s, c])
    a_l = np.stack([-fwd, fwd, -side, side])
    b_l = -np.array([v_max, v_max, rules.lead * omega_max, rules.lead * omega_max])
    a = np.concatenate([a_p, a_w, a_l], axis=0)
    b = np.concatenate([b_p, b_w, b_l], axis=0)
    on = np.concatenate([on_p, on_w, np.ones(4, dtype=bool)], axis=0)
    out, feasible = project(xv, a, b, on)
    if feasible and out[0] == xv[0] and out[1] == xv[1]:
        return v, omega, False
    if not feasible:
        return 0.0, 0.0, True
    v_new = c * out[0] + s * out[1]
    omega_new = (-s * out[0] + c * out[1]) / rules.lead
    # within the limits but for the rounding of the projection
    return (float(min(v_max, max(-v_max, v_new))), float(min(omega_max, max(-omega_max, omega_new))), True)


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
    if not (math.isfinite(x0x) and math.isfinite(x0y)):
        return 0.0, 0.0, False
    for k in range(m):
        if on[k] and not (math.isfinite(a[k, 0]) and math.isfinite(a[k, 1]) and math.isfinite(b[k])):
            return 0.0, 0.0, False  # a condition of unknown place: no safe command (as the array form)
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
def _filtered_scalar(ux: float, uy: float, u_max: float, fs: Array, fon: np.ndarray,
                     m: int) -> tuple[float, float, bool]:
    """:func:`_filtered` of one body whose ``m`` conditions are in ``fs[:m, 0:3]`` (``a``, ``b``)."""
    x, y, _ = project_scalar(ux, uy, fs[:, 0:2], fs[:, 2], fon, m, fs[:, 3:5], fs[:, 5])
    if x == ux and y == uy:
        return ux, uy, False
    norm = math.sqrt(x * x + y * y)
    scale = min(u_max / max(norm, EPS), 1.0)
    return x * scale, y * scale, True


@scalar
def _walls_scalar(px: float, py: float, barrier: Array, fs: Array, fon: np.ndarray, m: int) -> int:
    """Append the conditions of the walls within range of the body at ``(px, py)`` at row ``m`` of ``fs``;
    the new count."""
    gain, sense, wall, hx, hy = barrier[1], barrier[2], barrier[4], barrier[5], barrier[6]
    if not wall > 0:
        return m
    lo_x, hi_x, lo_y, hi_y = -hx + wall, hx - wall, -hy + wall, hy - wall
    gaps = (px - lo_x, hi_x - px, py - lo_y, hi_y - py)
    for w in range(4):
        if not gaps[w] < sense:
            continue
        fs[m, 0] = 1.0 if w == 0 else (-1.0 if w == 1 else 0.0)
        fs[m, 1] = 1.0 if w == 2 else (-1.0 if w == 3 else 0.0)
        fs[m, 2] = -gain * gaps[w]
        fon[m] = True
        m += 1
    return m


@scalar
def filter_row_scalar(i: int, pos: Array, vel: Array, u: Array, u_max: float, barrier: Array,
                      fs: Array, fon: np.ndarray) -> bool:
    """:func:`filter_team` of row ``i`` of one episode (``pos, vel, u [n, 2]``; ``barrier``: the packed
    filter of :func:`formpursuit.world.defence.pack_barrier`); rewrites ``u[i]``, returns whether it
    changed.  ``fs [n + 3, 6]``, ``fon [n + 3]``: scratch."""
    n = pos.shape[0]
    gain, sense, pair = barrier[1], barrier[2], barrier[3]
    m = 0
    for j in range(n):
        if j == i:
            continue
        dx, dy = pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1]
        dist2 = dx * dx + dy * dy
        if not dist2 < sense * sense:
            continue
        h = dist2 - pair * pair
        wx, wy = vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1]
        rel2 = wx * wx + wy * wy
        fs[m, 0], fs[m, 1], fs[m, 2] = 2.0 * dx, 2.0 * dy, -0.5 * (2.0 * rel2 + gain * h)
        fon[m] = True
        m += 1
    m = _walls_scalar(pos[i, 0], pos[i, 1], barrier, fs, fon, m)
    ux, uy, changed = _filtered_scalar(u[i, 0], u[i, 1], u_max, fs, fon, m)
    u[i, 0], u[i, 1] = ux, uy
    return changed


@scalar
def filter_attacker_scalar(ax: float, ay: float, avx: float, avy: float, ux: float, uy: float,
                           u_max: float, dpos: Array, dvel: Array, du: Array, barrier: Array,
                           fs: Array, fon: np.ndarray) -> tuple[float, float]:
    """:func:`filter_attacker` of one episode: the attacker at ``(ax, ay)`` moving at ``(avx, avy)`` with
    input ``(ux, uy)``; the defenders' ``dpos, dvel`` and filtered inputs ``du [n, 2]``.  Returns the
    filtered input.  ``fs [n + 4, 6]``, ``fon [n + 4]``: scratch."""
    n = dpos.shape[0]
    gain, sense, pair, drag_gap = barrier[1], barrier[2], barrier[3], barrier[7]
    m = 0
    for j in range(n):
        dx, dy = ax - dpos[j, 0], ay - dpos[j, 1]
        dist2 = dx * dx + dy * dy
        if not (dist2 < sense * sense and pair > 0):
            continue
        h = dist2 - pair * pair
        wx, wy = avx - dvel[j, 0], avy - dvel[j, 1]
        rel2 = wx * wx + wy * wy
        a0, a1 = 2.0 * dx, 2.0 * dy
        fs[m, 0], fs[m, 1] = a0, a1
        dragged = drag_gap * (a0 * dvel[j, 0] + a1 * dvel[j, 1])
        fs[m, 2] = -(2.0 * rel2 + gain * h) + (a0 * du[j, 0] + a1 * du[j, 1]) - dragged
        fon[m] = True
        m += 1
    m = _walls_scalar(ax, ay, barrier, fs, fon, m)
    out_x, out_y, _ = _filtered_scalar(ux, uy, u_max, fs, fon, m)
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
    "lead_point",
    "pair_constraints",
    "project",
    "project_scalar",
    "unicycle_filter",
    "wall_constraints",
]
