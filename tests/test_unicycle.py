"""Unicycle conversion (desired planar velocity -> (v, omega)) and the exact arc integration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formpursuit.world.unicycle import (
    HeadingController,
    Pose2D,
    UnicycleLimits,
    clamp_command,
    integrate_pose,
)

LIMITS = UnicycleLimits(v_max=2.0, omega_max=3.0)


@pytest.mark.parametrize("speed", [0.5, 2.0, 5.0])
def test_zero_heading_error_goes_straight(speed: float) -> None:
    ctl = HeadingController(LIMITS, k_w=4.0)
    yaw = 0.8
    v, omega = ctl.command([speed * math.cos(yaw), speed * math.sin(yaw)], yaw)
    assert v == pytest.approx(min(speed, LIMITS.v_max))
    assert omega == pytest.approx(0.0, abs=1e-12)


def test_large_error_turns_in_place() -> None:
    ctl = HeadingController(LIMITS, k_w=4.0)
    v, omega = ctl.command([0.0, 1.0], -math.pi / 2 + 0.1)  # target almost straight behind, to the left
    assert v == 0.0
    assert abs(omega) == pytest.approx(LIMITS.omega_max)
    v, omega = ctl.command([-1.0, 0.0], 0.0)  # exactly behind: turn in place at full rate
    assert v == 0.0 and abs(omega) == LIMITS.omega_max


def test_turn_direction_follows_error_sign() -> None:
    ctl = HeadingController(LIMITS, k_w=2.0)
    _, left = ctl.command([1.0, 0.2], 0.0)
    _, right = ctl.command([1.0, -0.2], 0.0)
    assert left > 0 > right
    assert left == pytest.approx(2.0 * math.atan2(0.2, 1.0))


def test_limits_respected_over_random_inputs() -> None:
    rng = np.random.default_rng(0)
    for reverse in (False, True):
        ctl = HeadingController(LIMITS, k_w=10.0, allow_reverse=reverse)
        for _ in range(500):
            v, omega = ctl.command(rng.normal(size=2) * 5, float(rng.uniform(-4, 4)))
            assert abs(v) <= LIMITS.v_max + 1e-12 and abs(omega) <= LIMITS.omega_max + 1e-12
            if not reverse:
                assert v >= 0


def test_reverse_backs_up_toward_target_behind() -> None:
    ctl = HeadingController(LIMITS, allow_reverse=True)
    v, omega = ctl.command([-1.0, 0.0], 0.0)
    assert v == pytest.approx(-1.0) and omega == pytest.approx(0.0, abs=1e-12)


def test_deadband_stops() -> None:
    assert HeadingController(LIMITS, v_deadband=0.01).command([0.001, -0.005], 1.0) == (0.0, 0.0)


def test_invalid_parameters_rejected() -> None:
    with pytest.raises(ValueError):
        HeadingController(UnicycleLimits(0.0, 1.0))
    with pytest.raises(ValueError):
        HeadingController(LIMITS, k_w=-1.0)
    with pytest.raises(ValueError):
        HeadingController(LIMITS).command([math.nan, 0.0], 0.0)


def test_clamp_command() -> None:
    assert clamp_command(5.0, -9.0, LIMITS) == (2.0, -3.0)
    assert clamp_command(-0.5, 1.0, LIMITS) == (-0.5, 1.0)


def _euler(pose: Pose2D, v: float, omega: float, dt: float, sub: int) -> Pose2D:
    x, y, yaw = pose
    h = dt / sub
    for _ in range(sub):
        x += v * math.cos(yaw) * h
        y += v * math.sin(yaw) * h
        yaw += omega * h
    return Pose2D(x, y, yaw)


@pytest.mark.parametrize(("v", "omega"), [(1.0, 0.0), (1.5, 2.0), (-0.7, -3.0), (0.0, 1.0), (0.3, 1e-12)])
def test_arc_integration_matches_fine_euler(v: float, omega: float) -> None:
    start = Pose2D(0.4, -1.2, 2.9)
    dt = 0.5
    exact = integrate_pose(start, v, omega, dt)
    fine = _euler(start, v, omega, dt, 200_000)
    assert exact.x == pytest.approx(fine.x, abs=1e-5)
    assert exact.y == pytest.approx(fine.y, abs=1e-5)
    assert math.cos(exact.yaw - fine.yaw) == pytest.approx(1.0, abs=1e-10)
    assert -math.pi <= exact.yaw < math.pi


def test_full_circle_returns_to_start() -> None:
    start = Pose2D(1.0, 2.0, 0.3)
    end = integrate_pose(start, 1.0, 2.0, math.pi)  # one full turn
    assert end.x == pytest.approx(start.x, abs=1e-12) and end.y == pytest.approx(start.y, abs=1e-12)


def test_steps_compose() -> None:
    start = Pose2D(0.0, 0.0, 0.0)
    one = integrate_pose(start, 1.2, 0.9, 0.4)
    two = integrate_pose(integrate_pose(start, 1.2, 0.9, 0.25), 1.2, 0.9, 0.15)
    np.testing.assert_allclose(one, two, atol=1e-12)
