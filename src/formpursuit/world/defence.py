"""The defender step: from what each defender knows to the command it sends, written once.

Every place a defender acts runs this: the batched simulator (:mod:`formpursuit.sim.batched`, numpy and
compiled), its fault experiments, and the robot's :class:`formpursuit.robot.agent.DefenderAgent` (one
defender among the neighbours it hears).  A step, for each row (defender) of a :class:`Situation`:

    1. the policy's shape rate, bounded to ``a_max``                                (docs/paper.md #5)
    2. + the negotiation term over the defenders it hears (eq. 3; W-MSR-trimmed with ``trim_f``, and
       bounded, as a robot bounds it, with ``bound_negotiation``)                   (docs/paper.md #4)
    3. its estimate advanced and kept admissible -> its slot of ``F(theta_i, n)`` and the slot's velocity
    4. the defence's rules (the ``defence`` section of the configuration): the last line
       (:mod:`formpursuit.world.intercept`) may replace the slot by a point of the attacker's run
    5. the tracking law (eq. 2, docs/paper.md #3): the planar input ``u`` of a double integrator, the
       velocity ``v_des`` it relaxes to, and ``v_cmd``, that velocity bounded: what a velocity-controlled
       base (a TurtleBot3's unicycle, :mod:`formpursuit.world.unicycle`) is handed
    6. the collision filter (:mod:`formpursuit.world.bodies`), where robots have bodies: ``u`` changed as
       little as possible so that no two defenders and no defender and wall meet (the simulator's
       defenders; a robot filters in its safety layer, on its unicycle command, instead)

It is a pure function of arrays (no clock, no I/O, batched over any leading axes), so the simulator, a
test and a robot give it the same numbers and get the same commands.  The policy is called before it (a
policy keeps state of its own); the physics after it.

Two forms of the same step: :func:`defend` (numpy arrays: the reference, and what runs without numba) and
:func:`defend_scalar` (one episode in plain loops over the scalar forms beside each reference: what
:mod:`formpursuit.sim.kernel` compiles with numba).  They run the same stages in the same order;
``tests/test_defence.py`` holds them together, bit for bit where only IEEE basic operations are involved.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from formpursuit.settings.config import Config
from formpursuit.world.bodies import BarrierRules, barrier_rules, filter_row_scalar, filter_team
from formpursuit.world.compiled import scalar
from formpursuit.world.control import (
    NEGOTIATION_BOUND_FACTOR,
    advance_estimate,
    advance_scalar,
    bound_rate,
    clip_rates,
    comm_graph,
    negotiation_scalar,
    negotiation_term,
    resilient_negotiation_term,
    tracking_input,
    tracking_scalar,
    tracking_velocity,
)
from formpursuit.world.dynamics import Array, saturate
from formpursuit.world.formation import THETA_DIM, own_slot_reference, own_slot_scalar
from formpursuit.world.intercept import apply_last_line, last_line, last_line_scalar

V_DES_FACTOR = 5.0
"""The velocity a defender commands (``v_cmd``) is bounded by this many times the defenders' top speed
(the base then clips it to its own limit)."""


@dataclass(frozen=True, eq=False)
class DefenceRules:
    """The numbers of the defender step: one build per run (the simulator) or per robot (its node).

    ``keeps_slots`` (a policy that places every defender itself) switches the last line off; ``trim_f``
    (W-MSR's ``F``) and ``bound_negotiation`` (at :data:`NEGOTIATION_BOUND_FACTOR` ``a_max``) are what a
    robot does against a misbehaving neighbour, and what the fault experiments model.
    """

    a_max: Array  # [5]
    r_com: float
    c_neg: float
    zeta_min: float
    zeta_max: float
    beta_max: float
    k_p: float
    drag: float
    u_max: float
    v_max: float
    last_line_s: float
    rho_p: float
    r_cap: float
    v_attacker: float
    trim_f: int = 0
    negotiation_bound: Array | None = None  # [5]
    bodies: BarrierRules | None = None
    """The collision filter of stage 6 (``None``: none)."""

    @classmethod
    def of(cls, cfg: Config, *, keeps_slots: bool = False, trim_f: int = 0,
           bound_negotiation: bool = False, bodies: bool = True) -> DefenceRules:
        """The rules of ``cfg``; ``bodies=False`` leaves the collision filter out (a robot, whose safety
        layer filters its unicycle command)."""
        if trim_f < 0:
            raise ValueError(f"trim_f must be >= 0, got {trim_f}")
        w, d, f = cfg.world, cfg.defender, cfg.formation
        a_max = np.asarray(cfg.rates.a_max, dtype=np.float64)
        return cls(
            a_max=a_max, r_com=w.r_com, c_neg=cfg.negotiation.c_neg, zeta_min=f.zeta_min, zeta_max=f.zeta_max,
            beta_max=f.beta_max, k_p=d.k_p, drag=d.drag, u_max=d.u_max, v_max=d.v_max,
            last_line_s=0.0 if keeps_slots else cfg.defence.last_line_s, rho_p=w.rho_p, r_cap=w.r_cap,
            v_attacker=cfg.attacker.v_max, trim_f=int(trim_f),
            negotiation_bound=NEGOTIATION_BOUND_FACTOR * a_max if bound_negotiation else None,
            bodies=barrier_rules(cfg, "defender") if bodies else None,
        )

    def packed(self) -> Array:
        """The numbers :func:`defend_scalar` reads (the ``R_*`` indices); only the plain rules (no trimming,
        no bound: the fault experiments run on the numpy form)."""
        if self.trim_f or self.negotiation_bound is not None:
            raise ValueError("the scalar step has no trimming or negotiation bound: use defend()")
        out = np.empty(RULES_SIZE)
        out[R_A_MAX:R_A_MAX + THETA_DIM] = self.a_max
        for index, name in enumerate(_PACKED, start=R_R_COM):
            out[index] = getattr(self, name)
        out[R_BODIES:] = pack_barrier(self.bodies)
        return out


_PACKED = ("r_com", "c_neg", "zeta_min", "zeta_max", "beta_max", "k_p", "drag", "u_max", "last_line_s",
           "rho_p", "r_cap", "v_attacker", "v_max")
(R_A_MAX, R_R_COM, R_C_NEG, R_ZETA_MIN, R_ZETA_MAX, R_BETA_MAX, R_K_P, R_DRAG, R_U_MAX, R_LAST_LINE_S,
 R_RHO_P, R_R_CAP, R_V_ATTACKER, R_V_MAX) = (0, *range(THETA_DIM, THETA_DIM + len(_PACKED)))
R_BODIES = THETA_DIM + len(_PACKED)
BARRIER_SIZE = 8
RULES_SIZE = R_BODIES + BARRIER_SIZE
"""Layout of :meth:`DefenceRules.packed`: ``a_max`` at ``R_A_MAX .. R_A_MAX + 4``, then one number at each
``R_*`` index (the field of the same name), then the filter at ``R_BODIES`` (:func:`pack_barrier`)."""


def pack_barrier(rules: BarrierRules | None) -> Array:
    """A filter's numbers for a compiled kernel: ``[on, gain, sense_range, pair_distance, wall_gap,
    half_x, half_y, drag_gap]`` (all zero: no filter)."""
    out = np.zeros(BARRIER_SIZE)
    if rules is not None:
        out[0] = 1.0
        out[1:] = (rules.gain, rules.sense_range, rules.pair_distance, rules.wall_gap, rules.half_x,
                   rules.half_y, rules.drag_gap)
    return out


@dataclass(frozen=True)
class Situation:
    """What each defender knows at a step: rows ``[..., n]`` of defenders.

    A robot passes itself as row 0 and the neighbours it hears as the other rows (their ``rates`` are not
    used for row 0, pass zeros); the simulator passes the whole team.
    """

    theta: Array
    """``[..., n, 5]`` each defender's own estimate before the step (what it broadcasts)."""
    rates: Array
    """``[..., n, 5]`` (or broadcastable) the policy's shape rates, not yet bounded."""
    pos: Array
    """``[..., n, 2]`` positions before the step [m]."""
    attacker: Array
    """``[..., 2]`` the attacker's position [m]."""
    hears: np.ndarray | None = None
    """``[..., n, n]`` bool, row ``i`` hears ``j`` (eq. 3's graph, and whom the last line ranks against);
    ``None``: the communication graph of ``pos`` (neighbours strictly within ``r_com``)."""
    slots: np.ndarray | None = None
    """``[n]`` int: the slot each row takes (``None``: its row index)."""
    team: int | None = None
    """Slots of the formation ``F(theta, team)`` (``None``: ``n``)."""
    may_leave: np.ndarray | None = None
    """``[..., n]`` bool: rows allowed to take the last line (``None``: all)."""
    held: np.ndarray | None = None
    """``[..., n]`` bool: rows whose estimate stays as given (no rate, no negotiation: a defender that
    broadcasts a fixed estimate and drives to its still slot of it, the fault experiments' liar)."""
    vel: Array | None = None
    """``[..., n, 2]`` velocities [m/s] (the collision filter's barrier; ``None``: at rest)."""


class Commands(NamedTuple):
    """What the step computed for every row (world frame)."""

    policy_rate: Array
    """``[..., n, 5]`` the policy's rate, bounded to ``a_max`` (what the learning loop records)."""
    theta: Array
    """``[..., n, 5]`` the new estimates (advanced and projected)."""
    theta_dot: Array
    """``[..., n, 5]`` the rate used: bounded policy rate plus negotiation."""
    applied: Array
    """``[..., n, 5]`` what the estimate really moved by, per second (zero along a bound that stopped it)."""
    p_ref: Array
    """``[..., n, 2]`` each row's reference [m]: its slot, or its point of the last line."""
    v_ref: Array
    """``[..., n, 2]`` the reference's velocity [m/s] (0 on the last line)."""
    last_line: np.ndarray
    """``[..., n]`` bool: the rows that left their slot for the last line."""
    u: Array
    """``[..., n, 2]`` planar input (eq. 2, saturated at ``u_max``) [m/s^2]."""
    v_des: Array
    """``[..., n, 2]`` the velocity the tracking law relaxes to, ``k_p (p* - p) + v*`` [m/s]."""
    v_cmd: Array
    """``[..., n, 2]`` ``v_des`` bounded to :data:`V_DES_FACTOR` times the top speed, NaN as 0 [m/s]."""
    filtered: np.ndarray
    """``[..., n]`` bool: the rows whose ``u`` the collision filter changed."""


def defend(s: Situation, rules: DefenceRules, dt: float) -> Commands:
    """One defender step of length ``dt`` [s] for every row of ``s`` (module doc)."""
    r = rules
    rates = clip_rates(np.asarray(s.rates, dtype=np.float64), r.a_max)
    hears = comm_graph(s.pos, r.r_com) if s.hears is None else s.hears
    neg = (negotiation_term(s.theta, hears, r.c_neg) if r.trim_f == 0
           else resilient_negotiation_term(s.theta, hears, r.c_neg, r.trim_f))
    if r.negotiation_bound is not None:
        neg = bound_rate(neg, r.negotiation_bound)
    theta_dot = rates + neg
    theta_next, applied = advance_estimate(s.theta, theta_dot, dt, r.zeta_min, r.zeta_max, r.beta_max)
    if s.held is not None:
        theta_next = np.where(s.held[..., None], s.theta, theta_next)
        applied = np.where(s.held[..., None], 0.0, applied)
    if s.slots is not None:
        slots, team = np.asarray(s.slots), s.theta.shape[-2] if s.team is None else s.team
        if slots.shape != (s.theta.shape[-2],) or slots.min() < 0 or slots.max() >= team:
            raise ValueError(f"slots must give each of the {s.theta.shape[-2]} rows a slot in 0..{team - 1}, "
                             f"got {slots.tolist()}")
    p_ref, v_ref = own_slot_reference(theta_next, applied, s.slots, s.team)
    on = np.zeros(p_ref.shape[:-1], dtype=bool)
    if r.last_line_s > 0:
        on, aim = last_line(s.pos, s.attacker, hears, r.last_line_s, r.rho_p, r.r_cap, r.v_attacker, r.v_max,
                            p_ref)
        if s.may_leave is not None:
            on &= s.may_leave
        p_ref, v_ref = apply_last_line(p_ref, v_ref, on, aim)
    u = tracking_input(s.pos, p_ref, v_ref, r.k_p, r.drag, r.u_max)
    v_des = tracking_velocity(s.pos, p_ref, v_ref, r.k_p)
    v_cmd = saturate(np.nan_to_num(v_des, nan=0.0), V_DES_FACTOR * r.v_max)
    if r.bodies is not None:
        vel = np.zeros_like(s.pos) if s.vel is None else s.vel
        u, filtered = filter_team(s.pos, vel, u, r.u_max, r.bodies)
    else:
        filtered = np.zeros(u.shape[:-1], dtype=bool)
    return Commands(rates, theta_next, theta_dot, applied, p_ref, v_ref, on, u, v_des, v_cmd, filtered)


def defend_one(s: Situation, rules: DefenceRules, dt: float) -> Commands:
    """:func:`defend` of an unbatched situation (rows ``[n, ...]``, no leading axes), for row 0 only: a
    robot, itself among the neighbours it hears.  Every field loses its row axis (``theta [5]``, ``u [2]``,
    ``last_line`` a bool)."""
    out = defend(s, rules, dt)
    return Commands(*(np.asarray(field)[0].copy() for field in out))


def star(heard: int) -> np.ndarray:
    """The graph of a robot (row 0) and the ``heard`` neighbours it kept (rows ``1 .. heard``, already
    those within ``r_com``, the rule of :func:`formpursuit.world.control.comm_graph`): row 0 hears each of
    them; they hear nobody (their rows are not used)."""
    adj = np.zeros((heard + 1, heard + 1), dtype=bool)
    adj[0, 1:] = True
    return adj


# ---------------------------------------------------------------------------------------------------------
# The scalar form, for the compiled kernel: one episode, the plain rules (no faults)
# ---------------------------------------------------------------------------------------------------------


WORK_COLS = 16
"""Columns of :func:`defend_scalar`'s ``work [n, WORK_COLS]``: eq. 3's scratch [5], the applied rate [5],
the slot's x, y, vx, vy, the last line's point x, y."""


@scalar
def defend_scalar(theta: Array, rates: Array, pos: Array, vel: Array, ax: float, ay: float, dt: float,
                  rules: Array, coeff_c: Array, coeff_m: Array, fractions: Array, theta_out: Array,
                  u_out: Array, on_out: np.ndarray, work: Array, scratch: Array, fs: Array,
                  fon: np.ndarray) -> None:
    """:func:`defend` of one episode with the plain rules (:meth:`DefenceRules.packed`): ``theta, rates
    [n, 5]``, ``pos, vel [n, 2]``, the attacker at ``(ax, ay)``; writes the new estimates ``theta_out [n,
    5]``, the inputs ``u_out [n, 2]`` and who took the last line ``on_out [n]``.  ``fs [n + 3, 6]``, ``fon
    [n + 3]``: the collision filter's scratch.  ``coeff_c, coeff_m``: the
    formation's coefficients for ``n`` (``formation._coefficients``); ``fractions``: the last line's
    sample instants as fractions of the run (:data:`formpursuit.world.intercept.FRACTIONS`); ``work [n,
    WORK_COLS]`` and ``scratch [5 * n + 5]``: space the caller allocates once."""
    n = theta.shape[0]
    r_com, c_neg = rules[R_R_COM], rules[R_C_NEG]
    zeta_min, zeta_max, beta_max = rules[R_ZETA_MIN], rules[R_ZETA_MAX], rules[R_BETA_MAX]
    k_p, drag, u_max = rules[R_K_P], rules[R_DRAG], rules[R_U_MAX]
    horizon, rho_p, r_cap = rules[R_LAST_LINE_S], rules[R_RHO_P], rules[R_R_CAP]
    v_attacker, v_max = rules[R_V_ATTACKER], rules[R_V_MAX]
    td = scratch[0:5]
    for i in range(n):
        for q in range(5):  # 1. the policy's rate, bounded (np.clip's order: the lower bound, then the upper)
            a = rules[R_A_MAX + q]
            td[q] = min(max(rates[i, q], -a), a)
        negotiation_scalar(theta, pos, i, r_com, c_neg, td, work[i, 0:5])  # 2. eq. 3
        advance_scalar(theta[i], td, dt, zeta_min, zeta_max, beta_max, theta_out[i], work[i, 5:10])  # 3.
        rx, ry, vx, vy = own_slot_scalar(theta_out[i], work[i, 5:10], i, coeff_c, coeff_m)
        work[i, 10], work[i, 11], work[i, 12], work[i, 13] = rx, ry, vx, vy
    for i in range(n):
        on_out[i] = False
    if horizon > 0:  # 4. the defence's rules
        last_line_scalar(pos, ax, ay, work[:, 10:12], r_com, horizon, rho_p, r_cap, v_attacker, v_max,
                         fractions, on_out, work[:, 14:16], scratch[5:])
    for i in range(n):  # 5. the tracking law
        if on_out[i]:
            rx, ry, vx, vy = work[i, 14], work[i, 15], 0.0, 0.0
        else:
            rx, ry, vx, vy = work[i, 10], work[i, 11], work[i, 12], work[i, 13]
        u_out[i, 0], u_out[i, 1] = tracking_scalar(pos[i, 0], pos[i, 1], rx, ry, vx, vy, k_p, drag, u_max)
    if rules[R_BODIES] != 0.0:  # 6. the collision filter, from everyone's input before it
        barrier = rules[R_BODIES:R_BODIES + BARRIER_SIZE]
        for i in range(n):
            filter_row_scalar(i, pos, vel, u_out, u_max, barrier, fs, fon)


__all__ = [
    "BARRIER_SIZE",
    "RULES_SIZE",
    "R_BODIES",
    "R_DRAG",
    "V_DES_FACTOR",
    "WORK_COLS",
    "Commands",
    "DefenceRules",
    "Situation",
    "defend",
    "defend_one",
    "defend_scalar",
    "pack_barrier",
    "star",
]
