"""Exact integration of the damped double integrator, saturation and walls."""

from __future__ import annotations

import numpy as np
import pytest

from formpursuit.world.dynamics import clamp_to_field, integrate, saturate, wrap_angle


def test_exact_step_matches_closed_form() -> None:
    rng = np.random.default_rng(0)
    p0, v0, u = rng.normal(size=(3, 50, 2))
    c, dt = 7.5, 0.3
    p1, v1 = integrate(p0, v0, u, c, dt)
    t = dt
    v_expect = u / c + (v0 - u / c) * np.exp(-c * t)
    p_expect = p0 + u / c * t + (v0 - u / c) * (1 - np.exp(-c * t)) / c
    np.testing.assert_allclose(v1, v_expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(p1, p_expect, rtol=1e-12, atol=1e-12)


def test_exact_step_matches_fine_euler() -> None:
    """Many tiny explicit steps converge to the one exact step."""
    p0, v0, u = np.array([1.0, -2.0]), np.array([0.5, 1.5]), np.array([3.0, -4.0])
    c, dt = 7.0, 1 / 15
    p, v = p0.copy(), v0.copy()
    k = 20000
    h = dt / k
    for _ in range(k):
        p, v = p + h * v, v + h * (u - c * v)
    p1, v1 = integrate(p0, v0, u, c, dt)
    np.testing.assert_allclose(p1, p, atol=1e-6)
    np.testing.assert_allclose(v1, v, atol=1e-5)


def test_steps_compose() -> None:
    """Two half steps with the same input equal one full step (exactness, no sub-step error)."""
    p0, v0, u = np.array([0.0, 0.0]), np.array([2.0, 0.0]), np.array([0.0, 15.0])
    pa, va = integrate(*integrate(p0, v0, u, 7.5, 0.05), u, 7.5, 0.05)
    pb, vb = integrate(p0, v0, u, 7.5, 0.1)
    np.testing.assert_allclose(pa, pb, atol=1e-13)
    np.testing.assert_allclose(va, vb, atol=1e-13)


@pytest.mark.parametrize(("u_max", "drag"), [(15.0, 7.5), (17.5, 7.0)])
def test_speed_never_exceeds_u_max_over_c(u_max: float, drag: float) -> None:
    rng = np.random.default_rng(1)
    p = np.zeros((200, 2))
    v = np.zeros((200, 2))
    for _ in range(300):
        u = saturate(rng.normal(scale=40.0, size=(200, 2)), u_max)
        p, v = integrate(p, v, u, drag, 1 / 15)
        assert np.linalg.norm(v, axis=-1).max() <= u_max / drag + 1e-12


def test_saturate_scales_only_long_vectors() -> None:
    u = np.array([[3.0, 4.0], [30.0, 40.0], [0.0, 0.0]])
    out = saturate(u, 10.0)
    np.testing.assert_allclose(out, [[3.0, 4.0], [6.0, 8.0], [0.0, 0.0]])


def test_walls_clamp_and_stop_outward_motion() -> None:
    p = np.array([[11.0, 0.0], [0.0, -16.0], [1.0, 1.0]])
    v = np.array([[1.0, 1.0], [1.0, -2.0], [1.0, 1.0]])
    p2, v2 = clamp_to_field(p, v, 10.0, 15.0)
    np.testing.assert_allclose(p2, [[10.0, 0.0], [0.0, -15.0], [1.0, 1.0]])
    np.testing.assert_allclose(v2, [[0.0, 1.0], [1.0, 0.0], [1.0, 1.0]])


def test_wrap_angle_range() -> None:
    a = np.linspace(-20, 20, 1001)
    w = wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
