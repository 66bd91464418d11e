"""The attacker strategy (eq. 1, corrected) against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formpursuit.world.attacker import AnalyticAttackerModel, AttackerParams, attacker_input, avoidance_weight
from formpursuit.world.dynamics import integrate

P = AttackerParams(k_ap=17.5, k_ad=8.0, r_safe=1.0, r_avo=10.0)


def test_weight_hand_values() -> None:
    # g(5) = (1 + cos(4 pi / 9)) / 4
    expect = (1 + math.cos(4 * math.pi / 9)) / 4
    np.testing.assert_allclose(avoidance_weight(np.array(5.0), 1.0, 10.0), expect)
    # cos(pi) = -1, so g(r_avo) = 0: to rounding, as numpy's cos (SVML on AVX-512 CPUs) need not round cos(pi)
    # to -1 exactly; a few ulp (~1e-16) over x = 9 m is ~1e-17
    assert avoidance_weight(np.array(10.0), 1.0, 10.0) == pytest.approx(0.0, abs=1e-15)
    assert avoidance_weight(np.array(12.0), 1.0, 10.0) == 0.0
    g = avoidance_weight(np.linspace(1.01, 9.99, 500), 1.0, 10.0)
    assert np.all(np.diff(g) < 0)  # monotonically decreasing on (r1, r2]


def test_weight_finite_inside_safe_distance() -> None:
    g = avoidance_weight(np.array([-1.0, 0.0, 0.5, 1.0]), 1.0, 10.0)
    assert np.all(np.isfinite(g)) and np.all(g > 0)


def test_unthreatened_attacker_heads_for_protected_area() -> None:
    u = attacker_input(np.array([10.0, 0.0]), np.array([100.0, 100.0]), P, 17.5)
    np.testing.assert_allclose(u, [-17.5, 0.0])  # toward p_p at the origin (docs/paper.md #1 sign fix)


def test_avoidance_pushes_away_from_nearest_defender() -> None:
    # defender 5 m straight ahead of the attacker (between it and the origin)
    u = attacker_input(np.array([10.0, 0.0]), np.array([5.0, 0.0]), P, 17.5)
    push = 8.0 * (1 + math.cos(4 * math.pi / 9)) / 4
    np.testing.assert_allclose(u, [-17.5 + push, 0.0])


def test_input_saturated_and_finite_at_degenerate_points() -> None:
    pa = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 0.0]])
    pd = np.array([[1.0, 0.0], [3.0, 0.0], [3.2, 0.0]])
    u = attacker_input(pa, pd, P, 17.5)
    assert np.all(np.isfinite(u))
    assert np.all(np.linalg.norm(u, axis=-1) <= 17.5 + 1e-9)


def test_analytic_model_is_one_exact_step() -> None:
    m = AnalyticAttackerModel(P, u_max=17.5, drag=7.0, dt=1 / 15)
    s_a = np.array([8.0, 3.0, -1.0, 0.5])
    s_d = np.array([5.0, 2.0, 0.0, 0.0])
    u = attacker_input(s_a[:2], s_d[:2], P, 17.5)
    p, v = integrate(s_a[:2], s_a[2:], u, 7.0, 1 / 15)
    np.testing.assert_allclose(m.predict(s_a, s_d), np.concatenate([p, v]))
