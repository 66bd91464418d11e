"""Communication graph, shape negotiation (eq. 3) and the formation-tracking law (eq. 2, docs/paper.md #3)."""

from __future__ import annotations

import numpy as np

from formpursuit.world.dynamics import Array, saturate, wrap_angle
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


def theta_difference(theta_j: Array, theta_i: Array) -> Array:
    """``theta_j - theta_i`` with the ``phi`` component wrapped to ``[-pi, pi)``."""
    diff = theta_j - theta_i
    diff[..., PHI] = wrap_angle(diff[..., PHI])
    return diff


def negotiation_term(theta: Array, adj: Array, c_neg: float) -> Array:
    """``c_neg sum_{j in N_i} (theta_j - theta_i)`` of eq. 3: ``theta [..., n, 5]``, ``adj [..., n, n]``."""
    diff = theta_difference(theta[..., None, :, :], theta[..., :, None, :])  # [..., i, j, 5]
    return c_neg * (adj[..., None] * diff).sum(axis=-2)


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


def own_slots(theta: Array, theta_dot: Array) -> tuple[Array, Array]:
    """Each defender's reference from its *own* estimate: ``theta [..., n, 5]`` -> ``(p* [..., n, 2], v*)``.

    Defender ``i`` takes slot ``i`` of ``F(theta_i, n)`` and its velocity ``dF_i/dtheta theta_i'``.
    """
    return own_slot_reference(theta, theta_dot)


def tracking_input(p: Array, p_ref: Array, v_ref: Array, k_p: float, drag: float, u_max: float) -> Array:
    """Consistent form of eq. 2 (docs/paper.md #3): ``u = C_d (k_p (p* - p) + v*)``, saturated at ``u_max``.

    The velocity then relaxes to ``k_p e + v*``; [m/s^2], shapes ``[..., 2]``.
    """
    return saturate(drag * (k_p * (p_ref - p) + v_ref), u_max)


def clip_rates(theta_dot: Array, a_max: Array) -> Array:
    """Bound a policy's shape rates to ``[-a_max, a_max]`` (``a_min = -a_max``, docs/paper.md #5)."""
    return np.clip(theta_dot, -a_max, a_max)
