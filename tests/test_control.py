"""Communication graph, negotiation (eq. 3) and the tracking law."""

from __future__ import annotations

import numpy as np

from formpursuit.world.control import (
    comm_graph,
    disagreement,
    negotiation_term,
    own_slots,
    project_theta,
    theta_difference,
    tracking_input,
)
from formpursuit.world.formation import formation


def test_comm_graph_uses_strict_range_and_no_self_loops() -> None:
    p = np.array([[[0.0, 0.0], [3.9, 0.0], [7.8, 0.0], [0.0, 4.0]]])
    adj = comm_graph(p, 4.0)[0]
    expect = np.array(
        [[0, 1, 0, 0], [1, 0, 1, 0], [0, 1, 0, 0], [0, 0, 0, 0]],
        dtype=bool,
    )
    np.testing.assert_array_equal(adj, expect)  # exactly 4.0 m apart: not neighbours (r_ij < r_com)
    assert (adj == adj.T).all()


def test_phi_difference_wraps() -> None:
    a = np.array([0, 0, np.pi - 0.1, 1, 0.0])
    b = np.array([0, 0, -np.pi + 0.1, 1, 0.0])
    np.testing.assert_allclose(theta_difference(b, a)[2], 0.2, atol=1e-12)
    np.testing.assert_allclose(theta_difference(a, b)[2], -0.2, atol=1e-12)


def test_negotiation_never_increases_disagreement_on_fixed_connected_graph() -> None:
    rng = np.random.default_rng(3)
    n, dt, c_neg = 6, 1 / 15, 1.5
    # a path graph (connected, not complete): robots 3 m apart on a line
    p = np.stack([np.arange(n) * 3.0, np.zeros(n)], axis=-1)[None]
    adj = comm_graph(p, 4.0)
    assert adj[0].sum() == 2 * (n - 1)
    for trial in range(20):
        theta = rng.normal(size=(1, n, 5)) * [2, 2, 1.0, 0.5, 1.0]
        # Estimates of phi within an open half-circle (on the circle, consensus is monotone only there),
        # centred on +-pi in odd trials so the wrapped differences are exercised.
        centre = np.pi * (trial % 2)
        theta[..., 2] = np.mod(centre + rng.uniform(-1.5, 1.5, size=(1, n)) + np.pi, 2 * np.pi) - np.pi
        prev = disagreement(theta)
        for _ in range(300):
            theta = project_theta(theta + dt * negotiation_term(theta, adj, c_neg), 0.0, 1e9, 1e9)
            now = disagreement(theta)
            assert np.all(now <= prev + 1e-12)
            prev = now
        assert np.all(prev < 0.05)  # and it converges


def test_disconnected_defender_is_not_influenced() -> None:
    rng = np.random.default_rng(4)
    p = np.array([[[0.0, 0.0], [2.0, 0.0], [50.0, 0.0]]])
    theta = rng.normal(size=(1, 3, 5))
    term = negotiation_term(theta, comm_graph(p, 4.0), 1.5)
    np.testing.assert_array_equal(term[0, 2], 0.0)
    np.testing.assert_allclose(term[0, 0], -term[0, 1])  # symmetric pair


def test_own_slot_uses_own_estimate() -> None:
    theta = np.array([[[0.0, 0.0, 0.0, 1.0, 0.0], [5.0, 5.0, 1.0, 2.0, -1.0], [0, 0, 0, 1.0, 0]]])
    ref, vel = own_slots(theta, np.zeros_like(theta))
    for i in range(3):
        np.testing.assert_allclose(ref[0, i], formation(theta[0, i], 3)[i])
    np.testing.assert_array_equal(vel, 0.0)


def test_tracking_relaxes_velocity_to_reference() -> None:
    """With u = C (k e + v*) unsaturated, the steady velocity is k e + v* (consistent eq. 2)."""
    from formpursuit.world.dynamics import integrate

    p = np.zeros(2)
    v = np.zeros(2)
    ref = np.array([0.1, 0.0])
    vref = np.array([0.0, 0.5])
    u = tracking_input(p, ref, vref, k_p=3.0, drag=7.5, u_max=15.0)
    for _ in range(500):
        _, v = integrate(p, v, u, 7.5, 0.01)
    np.testing.assert_allclose(v, 3.0 * ref + vref, atol=1e-9)
    big = tracking_input(p, np.array([100.0, 0.0]), vref, 3.0, 7.5, 15.0)
    np.testing.assert_allclose(np.linalg.norm(big), 15.0)


def test_reference_velocity_stops_at_a_bound() -> None:
    """At zeta_min a shrinking rate moves nothing, so the slots' reference velocity is zero there."""
    from formpursuit.world.control import advance_estimate

    theta = np.array([[[0.0, 0.0, 0.0, 0.3, 0.0]] * 6])
    rate = np.zeros_like(theta)
    rate[..., 3] = -1.0  # shrink below zeta_min = 0.3
    nxt, applied = advance_estimate(theta, rate, 1 / 15, 0.3, 3.0, 6.3)
    np.testing.assert_allclose(nxt[..., 3], 0.3)
    np.testing.assert_allclose(applied, 0.0, atol=1e-12)
    _, vel = own_slots(nxt, applied)
    np.testing.assert_allclose(vel, 0.0, atol=1e-12)
    # away from bounds the applied rate is the requested one, phi through the wrap
    theta2 = np.array([[[0.0, 0.0, np.pi - 0.01, 1.0, 0.0]]])
    rate2 = np.array([[[0.5, -0.5, 0.6, 0.2, -0.3]]])
    nxt2, applied2 = advance_estimate(theta2, rate2, 0.1, 0.3, 3.0, 6.3)
    assert nxt2[0, 0, 2] < 0  # wrapped past +pi
    np.testing.assert_allclose(applied2, rate2, atol=1e-12)
