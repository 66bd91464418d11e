"""Communication graph, shape negotiation (eq. 3), the projection of theta and the tracking law (eq. 2).

References: :func:`comm_graph` (who is a neighbour), :func:`negotiation_term` (eq. 3, docs/paper.md #4),
:func:`project_theta` and :func:`advance_estimate` (the admissible set of theta), :func:`tracking_input`
(eq. 2 in its consistent form, docs/paper.md #3).  One defender's uses (a robot knows only its neighbours'
broadcasts) call these: :func:`negotiation_for`, :func:`neighbours_of`.  :class:`OpenLoopEstimates` is the
fast form of repeated :func:`advance_estimate` without negotiation, for the expert's rollout
(:func:`open_loop_scalar` its scalar form, for the expert's compiled cost).
``tests/test_equations.py`` holds every path to the reference.
"""

from __future__ import annotations

import math

import numpy as np

from formpursuit.world.compiled import scalar
from formpursuit.world.dynamics import Array, saturate, saturate_scalar, wrap_angle, wrap_scalar
from formpursuit.world.formation import BETA, PHI, ZETA, own_slot_reference

ANGLE_MASK = np.array([False, False, True, False, False])
"""Components of theta whose differences wrap: only ``phi`` (``beta`` is an opening, not periodic)."""


def comm_graph(p: Array, r_com: float) -> Array:
    """Adjacency ``[..., n, n]`` (bool): defenders ``i != j`` closer than ``r_com`` [m] are neighbours."""
    d = np.linalg.norm(p[..., :, None, :] - p[..., None, :, :], axis=-1)
    adj = d < r_com
    n = p.shape[-2]
    adj &= ~np.eye(n, dtype=bool)
    return adj


def neighbours_of(own_pos: Array, others: Array, r_com: float) -> np.ndarray:
    """Which of ``others [m, 2]`` are neighbours of a defender at ``own_pos [2]`` (bool ``[m]``): row 0 of
    :func:`comm_graph` over the defender and the others."""
    pts = np.concatenate([np.asarray(own_pos, dtype=np.float64)[None], others.reshape(-1, 2)])
    return np.asarray(comm_graph(pts, r_com)[0, 1:])


def theta_difference(theta_j: Array, theta_i: Array) -> Array:
    """``theta_j - theta_i`` with the ``phi`` component wrapped to ``[-pi, pi)``."""
    diff = theta_j - theta_i
    diff[..., PHI] = wrap_angle(diff[..., PHI])
    return diff


def negotiation_term(theta: Array, adj: Array, c_neg: float) -> Array:
    """``c_neg sum_{j in N_i} (theta_j - theta_i)`` of eq. 3: ``theta [..., n, 5]``, ``adj [..., n, n]``."""
    diff = theta_difference(theta[..., None, :, :], theta[..., :, None, :])  # [..., i, j, 5]
    return c_neg * (adj[..., None] * diff).sum(axis=-2)


def negotiation_for(theta_i: Array, theta_neighbours: Array, c_neg: float) -> Array:
    """Eq. 3 for one defender: ``c_neg sum_j (theta_j - theta_i)`` over the given neighbours ``[m, 5]``
    (``m`` may be 0) -> ``[5]``.

    Row 0 of :func:`negotiation_term` over the star graph of the defender and its neighbours, so the sum is
    the one the batched simulator forms (non-neighbours there contribute exact zeros).
    """
    nb = np.asarray(theta_neighbours, dtype=np.float64).reshape(-1, theta_i.shape[-1])
    team = np.concatenate([theta_i[None], nb])
    star = np.zeros((team.shape[0], team.shape[0]), dtype=bool)
    star[0, 1:] = True
    return np.asarray(negotiation_term(team, star, c_neg)[0])


def trimmed_mask(theta: Array, adj: Array, f: int) -> Array:
    """W-MSR's choice (resilient consensus): which neighbour values each defender keeps, per component.

    ``theta [..., n, 5]``, ``adj [..., n, n]`` -> bool ``[..., n, n, 5]``: ``adj`` with, for every defender
    ``i`` and component, the ``f`` neighbours of largest difference ``theta_j - theta_i > 0`` dropped (all
    of them when fewer than ``f`` are above) and likewise the ``f`` most negative ones.  Values equal to
    the own one are always kept.  Ties go to the lower index.  ``f = 0`` keeps exactly ``adj``.
    """
    if f < 0:
        raise ValueError(f"f must be >= 0, got {f}")
    mask = np.asarray(adj, dtype=bool)[..., None]
    keep: np.ndarray = np.broadcast_to(mask, (*adj.shape, theta.shape[-1])).copy()
    if f == 0:
        return keep
    diff = theta_difference(theta[..., None, :, :], theta[..., :, None, :])  # [..., i, j, 5]
    for sign in (1.0, -1.0):
        side = keep & (sign * diff > 0)
        score = np.where(side, sign * diff, -np.inf)
        order = np.argsort(-score, axis=-2, kind="stable")  # largest first along j
        rank = np.argsort(order, axis=-2, kind="stable")
        keep &= ~(side & (rank < f))
    return keep


def resilient_negotiation_term(theta: Array, adj: Array, c_neg: float, f: int) -> Array:
    """Eq. 3 with W-MSR trimming: ``c_neg sum_j (theta_j - theta_i)`` over the values :func:`trimmed_mask`
    keeps.  Up to ``f`` misbehaving neighbours cannot pull a component beyond the range of the honest
    ones (with at least ``2 f + 1`` neighbours).  ``f = 0`` is :func:`negotiation_term`, bit for bit (the
    same products and the same sum, with the mask in place of ``adj``)."""
    diff = theta_difference(theta[..., None, :, :], theta[..., :, None, :])  # [..., i, j, 5]
    return c_neg * (trimmed_mask(theta, adj, f) * diff).sum(axis=-2)


def resilient_negotiation_for(theta_i: Array, theta_neighbours: Array, c_neg: float, f: int) -> Array:
    """:func:`resilient_negotiation_term` for one defender and its neighbours ``[m, 5]`` (row 0 of the
    star graph, as :func:`negotiation_for`)."""
    nb = np.asarray(theta_neighbours, dtype=np.float64).reshape(-1, theta_i.shape[-1])
    team = np.concatenate([theta_i[None], nb])
    star = np.zeros((team.shape[0], team.shape[0]), dtype=bool)
    star[0, 1:] = True
    return np.asarray(resilient_negotiation_term(team, star, c_neg, f)[0])


NEGOTIATION_BOUND_FACTOR = 10.0
"""A robot bounds its negotiation term by this many times the policy's rate bound ``a_max`` (per
component): far above what honest estimates produce (they start within ``init_noise`` of each other), so
it changes nothing for an honest team, and it keeps what any neighbour can do to the estimate bounded."""


def bound_rate(rate: Array, bound: Array) -> Array:
    """Clip a rate to ``[-bound, bound]`` per component, NaN to 0 (a term that reaches the estimate is
    finite whatever came in)."""
    return np.clip(np.nan_to_num(rate, nan=0.0, posinf=np.inf, neginf=-np.inf), -bound, bound)


def disagreement(theta: Array) -> Array:
    """Largest pairwise disagreement of the estimates, per component: ``[..., n, 5]`` -> ``[..., 5]``.

    ``phi`` uses wrapped differences.  This is the quantity negotiation on a fixed connected graph never
    increases (for ``c_neg dt deg_max <= 1`` the update is a convex combination).
    """
    diff = theta_difference(theta[..., None, :, :], theta[..., :, None, :])
    return np.abs(diff).max(axis=(-3, -2))


def project_theta(theta: Array, zeta_min: float, zeta_max: float, beta_max: float) -> Array:
    """Keep estimates in the admissible set: ``phi`` wrapped, ``zeta`` and ``|beta|`` bounded."""
    out = theta.copy()
    out[..., PHI] = wrap_angle(out[..., PHI])
    out[..., ZETA] = np.clip(out[..., ZETA], zeta_min, zeta_max)
    out[..., BETA] = np.clip(out[..., BETA], -beta_max, beta_max)
    return out


def advance_estimate(
    theta: Array, theta_dot: Array, dt: float, zeta_min: float, zeta_max: float, beta_max: float
) -> tuple[Array, Array]:
    """One step of ``theta_i' = rate`` kept in the admissible set: returns ``(theta_next, applied_rate)``.

    ``applied_rate`` is what the estimate really moved by (zero along a bound that stopped it, ``phi``
    through the wrap), so the reference velocity ``dF/dtheta theta'`` never runs ahead of the reference.
    """
    theta_next = project_theta(theta + theta_dot * dt, zeta_min, zeta_max, beta_max)
    return theta_next, theta_difference(theta_next, theta) / dt


class OpenLoopEstimates:
    """The estimates ``theta_0 .. theta_N`` under ``N`` rates with no negotiation: the expert's rollout.

    The same numbers as ``N`` calls of :func:`advance_estimate` (``zeta`` and ``beta`` kept in their bounds
    after every step), except that ``phi`` is left unwrapped (every use of it is periodic or wrapped).  Fast
    form: one cumulative sum, and the step-by-step projection only when some ``zeta`` or ``beta`` leaves
    its bounds (one check instead of a loop).
    """

    def __init__(self, dt: float, zeta_min: float, zeta_max: float, beta_max: float) -> None:
        self.dt = dt
        self.lo = np.array([zeta_min, -beta_max])
        self.hi = np.array([zeta_max, beta_max])
        self.mid = (self.lo + self.hi) / 2
        self.half = (self.hi - self.lo) / 2

    def constants(self) -> Array:
        """``[dt, zeta_min, -beta_max, zeta_max, beta_max, mid, half]`` (9 numbers): what
        :func:`open_loop_scalar` takes."""
        return np.concatenate([[self.dt], self.lo, self.hi, self.mid, self.half])

    def __call__(self, theta0: Array, rates: Array) -> Array:
        """``theta0 [..., 5]``, ``rates [..., N, 5]`` -> ``[..., N + 1, 5]``."""
        steps = rates.shape[-2]
        th = np.empty((*rates.shape[:-2], steps + 1, 5))
        th[..., 0, :] = theta0
        np.cumsum(rates * self.dt, axis=-2, out=th[..., 1:, :])
        th[..., 1:, :] += theta0[..., None, :]
        if (np.abs(th[..., ZETA:] - self.mid) > self.half).any():
            z = np.asarray(theta0[..., ZETA:])
            for m in range(steps):
                z = np.minimum(np.maximum(z + rates[..., m, ZETA:] * self.dt, self.lo), self.hi)
                th[..., m + 1, ZETA:] = z
        return th


def own_slots(theta: Array, theta_dot: Array) -> tuple[Array, Array]:
    """Each defender's reference from its *own* estimate: ``theta [..., n, 5]`` -> ``(p* [..., n, 2], v*)``.

    Defender ``i`` takes slot ``i`` of ``F(theta_i, n)`` and its velocity ``dF_i/dtheta theta_i'``.
    """
    return own_slot_reference(theta, theta_dot)


def tracking_velocity(p: Array, p_ref: Array, v_ref: Array, k_p: float) -> Array:
    """The velocity eq. 2 relaxes to, ``k_p (p* - p) + v*`` [m/s]: what a velocity-controlled base follows."""
    out: Array = k_p * (p_ref - p) + v_ref
    return out


def tracking_input(p: Array, p_ref: Array, v_ref: Array, k_p: float, drag: float, u_max: float) -> Array:
    """Consistent form of eq. 2 (docs/paper.md #3): ``u = C_d (k_p (p* - p) + v*)``, saturated at ``u_max``.

    The velocity then relaxes to ``k_p e + v*`` (:func:`tracking_velocity`); [m/s^2], shapes ``[..., 2]``.
    """
    return saturate(drag * tracking_velocity(p, p_ref, v_ref, k_p), u_max)


def clip_rates(theta_dot: Array, a_max: Array) -> Array:
    """Bound a policy's shape rates to ``[-a_max, a_max]`` (``a_min = -a_max``, docs/paper.md #5)."""
    return np.clip(theta_dot, -a_max, a_max)


# ---------------------------------------------------------------------------------------------------------
# Scalar forms for the simulator's compiled kernel (formpursuit.world.compiled), one defender at a time,
# in the order of operations of the references above, so that both give the same numbers
# ---------------------------------------------------------------------------------------------------------


@scalar
def negotiation_scalar(theta: Array, p: Array, i: int, r_com: float, c_neg: float, out: Array,
                       total: Array) -> None:
    """Add defender ``i``'s eq. 3 term to ``out [5]``: :func:`negotiation_term` row ``i`` over the
    neighbours :func:`comm_graph` gives (``theta [n, 5]``, ``p [n, 2]`` of one episode).  ``total [5]`` is
    scratch space; each component sums over the neighbours in index order, as the reference does."""
    n = theta.shape[0]
    for q in range(5):
        total[q] = 0.0
    for j in range(n):
        if j == i:
            continue
        dx = p[i, 0] - p[j, 0]
        dy = p[i, 1] - p[j, 1]
        if math.sqrt(dx * dx + dy * dy) < r_com:
            for q in range(5):
                d = theta[j, q] - theta[i, q]
                total[q] += wrap_scalar(d) if q == PHI else d
    for q in range(5):
        out[q] += c_neg * total[q]


@scalar
def advance_scalar(theta: Array, rate: Array, dt: float, zeta_min: float, zeta_max: float, beta_max: float,
                   theta_next: Array, applied: Array) -> None:
    """:func:`advance_estimate` of one estimate ``[5]``, written into ``theta_next`` and ``applied``."""
    for q in range(5):
        theta_next[q] = theta[q] + rate[q] * dt
    theta_next[PHI] = wrap_scalar(theta_next[PHI])
    theta_next[ZETA] = min(max(theta_next[ZETA], zeta_min), zeta_max)
    theta_next[BETA] = min(max(theta_next[BETA], -beta_max), beta_max)
    for q in range(5):
        d = theta_next[q] - theta[q]
        applied[q] = (wrap_scalar(d) if q == PHI else d) / dt


@scalar
def tracking_scalar(px: float, py: float, rx: float, ry: float, vx: float, vy: float, k_p: float,
                    drag: float, u_max: float) -> tuple[float, float]:
    """:func:`tracking_input` of one defender."""
    return saturate_scalar(drag * (k_p * (rx - px) + vx), drag * (k_p * (ry - py) + vy), u_max)


@scalar
def open_loop_scalar(theta0: Array, controls: Array, hold: Array, est: Array, th: Array) -> None:
    """:class:`OpenLoopEstimates` of one rollout, into ``th [N + 1, 5]``: the rate of step ``m`` is
    ``controls[5 hold[m] : 5 hold[m] + 5]`` (the expert's held controls), ``est`` is
    :meth:`OpenLoopEstimates.constants`.  The same sums in the same order; the step-by-step projection runs
    when this rollout's ``zeta`` or ``beta`` leaves its bounds (the array form checks its whole batch, so
    where another rollout of the batch leaves them the two differ by rounding)."""
    dt, lo_z, lo_b, hi_z, hi_b = est[0], est[1], est[2], est[3], est[4]
    mid_z, mid_b, half_z, half_b = est[5], est[6], est[7], est[8]
    steps = hold.shape[0]
    out = abs(theta0[ZETA] - mid_z) > half_z or abs(theta0[BETA] - mid_b) > half_b
    for q in range(5):
        th[0, q] = theta0[q]
        acc = 0.0
        for m in range(steps):
            acc += controls[5 * hold[m] + q] * dt
            th[m + 1, q] = acc + theta0[q]
    for m in range(steps):
        out = out or abs(th[m + 1, ZETA] - mid_z) > half_z or abs(th[m + 1, BETA] - mid_b) > half_b
    if out:
        z = theta0[ZETA]
        b = theta0[BETA]
        for m in range(steps):
            k = 5 * hold[m]
            z = min(max(z + controls[k + ZETA] * dt, lo_z), hi_z)
            b = min(max(b + controls[k + BETA] * dt, lo_b), hi_b)
            th[m + 1, ZETA] = z
            th[m + 1, BETA] = b
