"""Oracle and invariant tests of F(theta, n), its Jacobian and the beta convention."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formpursuit.world.formation import (
    closed_ring_beta,
    formation,
    own_slot_reference,
    reference_velocity,
    ring_radius,
)


def random_theta(rng: np.random.Generator, size: int) -> np.ndarray:
    return np.stack(
        [
            rng.uniform(-10, 10, size),
            rng.uniform(-10, 10, size),
            rng.uniform(-np.pi, np.pi, size),
            rng.uniform(0.3, 3.0, size),
            rng.uniform(-2 * np.pi, 2 * np.pi, size),
        ],
        axis=-1,
    )


@pytest.mark.parametrize("n", [1, 2, 3, 5, 6, 8, 10])
def test_centroid_is_p_c(n: int) -> None:
    theta = random_theta(np.random.default_rng(n), 200)
    pts = formation(theta, n)
    assert pts.shape == (200, n, 2)
    np.testing.assert_allclose(pts.mean(axis=-2), theta[:, :2], atol=1e-12)


@pytest.mark.parametrize("n", [2, 4, 6, 9])
def test_neighbour_spacing_is_zeta(n: int) -> None:
    theta = random_theta(np.random.default_rng(10 + n), 100)
    gaps = np.linalg.norm(np.diff(formation(theta, n), axis=-2), axis=-1)
    np.testing.assert_allclose(gaps, np.broadcast_to(theta[:, 3:4], gaps.shape), rtol=1e-12)


def test_beta_zero_is_straight_line_across_phi() -> None:
    n, phi = 6, 0.7
    theta = np.array([1.0, -2.0, phi, 1.5, 0.0])
    pts = formation(theta, n)
    d = pts - theta[:2]
    direction = np.array([math.cos(phi), math.sin(phi)])
    np.testing.assert_allclose(d @ direction, 0.0, atol=1e-12)  # every slot on the line through p_c
    across = np.array([-math.sin(phi), math.cos(phi)])
    np.testing.assert_allclose(np.diff(d @ across), 1.5, atol=1e-12)  # slots in order along phi + pi/2
    # Hand-computed: 6 slots spaced 1.5 m, centred: offsets -3.75 .. 3.75.
    np.testing.assert_allclose(d @ across, [-3.75, -2.25, -0.75, 0.75, 2.25, 3.75], atol=1e-12)


def test_negative_beta_wraps_toward_phi() -> None:
    """The chosen sign: beta < 0 brings the arc's ends forward, around a target in direction phi."""
    n, phi = 6, -1.2
    direction = np.array([math.cos(phi), math.sin(phi)])
    for beta, sign in ((-2.0, 1.0), (2.0, -1.0)):
        pts = formation(np.array([0.0, 0.0, phi, 1.0, beta]), n)
        along = pts @ direction
        # ends ahead of (beta < 0) or behind (beta > 0) the middle slots
        assert sign * (along[[0, -1]].mean() - along[[2, 3]].mean()) > 0.5


def test_wrapped_arc_encloses_target_ahead() -> None:
    """A closed ring around p_c holds a target at p_c inside: every slot at the ring radius from it."""
    n = 6
    zeta = 1.0
    theta = np.array([3.0, 4.0, 0.3, zeta, closed_ring_beta(n)])
    pts = formation(theta, n)
    r = np.linalg.norm(pts - theta[:2], axis=-1)
    np.testing.assert_allclose(r, ring_radius(zeta, n), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(pts[0] - pts[-1]), zeta, rtol=1e-12)  # ring closes


@pytest.mark.parametrize("n", [1, 2, 6, 9])
def test_own_slot_reference_is_the_diagonal(n: int) -> None:
    rng = np.random.default_rng(200 + n)
    theta = random_theta(rng, 7 * n).reshape(7, n, 5)
    rate = rng.normal(size=(7, n, 5))
    ref, vel = own_slot_reference(theta, rate)
    idx = np.arange(n)
    np.testing.assert_allclose(ref, formation(theta, n)[:, idx, idx], atol=1e-12)
    np.testing.assert_allclose(vel, reference_velocity(theta, rate, n)[:, idx, idx], atol=1e-12)
