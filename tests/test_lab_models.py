"""TurtleBot3 base and motion-capture models (formpursuit.world.lab_models): deterministic, seeded, no ROS."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formpursuit.world.lab_models import (
    BURGER,
    VRPN_UPDATE_FREQ,
    WAFFLE,
    WHEEL_LIMIT_STEPS,
    WHEEL_STEPS_PER_MPS,
    MocapModel,
    Segment,
    TurtleBot3Base,
    drive,
    driver_steps,
    firmware_limits,
)
from formpursuit.world.unicycle import Pose2D

F32_EPS = 1e-7  # single-precision values of the firmware (0.09f = 0.0899999961...)


def plain(**kw: object) -> TurtleBot3Base:
    """A base with the driver's quantisation and a clamp, but no wheel units or firmware tick."""
    params: dict[str, object] = {"v_max": 0.22, "omega_max": 2.84}
    params.update(kw)
    return TurtleBot3Base(**params)  # type: ignore[arg-type]


def run(base: TurtleBot3Base, t0: float, t1: float, h: float = 1 / 60) -> list[Segment]:
    """Advance ``base`` from ``t0`` to ``t1`` in steps of ``h`` (the last one shorter)."""
    out: list[Segment] = []
    k = 0
    while True:
        t = t0 + k * h
        if t >= t1 - 1e-12:
            return out
        out += base.advance(t, min(h, t1 - t))
        k += 1


# -- driver quantisation ------------------------------------------------------------------------------

def test_driver_truncates_the_double_product_toward_zero() -> None:
    assert 1.0 / 0.01 == 100.0  # the base's scale for a 0.01 step is exactly the driver's literal 100
    assert driver_steps(0.0999) == 9
    assert driver_steps(-0.0999) == -9
    assert driver_steps(1.19) == 119  # 1.19 * 100 == 119.0 exactly
    assert driver_steps(0.1) == 10 and driver_steps(2.4) == 240
    # the driver casts the float product, so a value just below a step loses the whole step:
    assert 0.29 * 100 == 28.999999999999996
    assert driver_steps(0.29) == 28 and driver_steps(-0.29) == -28
    assert driver_steps(0.57) == 56
    assert driver_steps(0.009) == 0 and driver_steps(-0.009) == 0
    for bad in (math.nan, math.inf, -math.inf, 3e7, -3e7):  # C++ leaves these casts undefined
        assert driver_steps(bad) is None


def test_quantize_gives_the_firmware_goal() -> None:
    base = plain()
    v, w = base.quantize(0.0999, 1.19)  # type: ignore[misc]
    assert abs(v - 0.09) < F32_EPS and abs(w - 1.19) < F32_EPS
    assert w == float(np.float32(119) * np.float32(0.01))  # the firmware's (float)(119 * 0.01f)
    v, w = base.quantize(-0.0999, -0.0999)  # type: ignore[misc]
    assert abs(v + 0.09) < F32_EPS and abs(w + 0.09) < F32_EPS
    v, w = base.quantize(0.129, 0.29)  # type: ignore[misc]
    assert abs(v - 0.12) < F32_EPS and abs(w - 0.28) < F32_EPS  # 0.29 rad/s arrives as 0.28
    assert base.quantize(0.0, 0.0) == (0.0, 0.0)
    coarse = plain(resolution_v=0.05, resolution_omega=None)
    v, w = coarse.quantize(0.149, 0.1234)  # type: ignore[misc]
    assert abs(v - 0.1) < F32_EPS and w == 0.1234


def test_limits_clamp_after_truncation() -> None:
    base = plain()
    v, w = base.quantize(0.5, 9.0)  # type: ignore[misc]
    assert v == float(np.float32(0.22)) and w == float(np.float32(2.84))
    v, w = base.quantize(-0.5, -9.0)  # type: ignore[misc]
    assert v == -float(np.float32(0.22)) and w == -float(np.float32(2.84))
    v, _ = base.quantize(0.2299, 0.0)  # type: ignore[misc]  # truncated to 0.22, at the limit
    assert abs(v - 0.22) < F32_EPS


def test_firmware_limits_of_the_presets() -> None:
    v, w = firmware_limits(BURGER)
    assert abs(v - 0.033 * 2 * math.pi * 61 / 60) < 1e-7 and abs(v - 0.2108009) < 1e-6
    assert abs(w - v / 0.080) < 1e-6 and abs(w - 2.635011) < 1e-5
    v, w = firmware_limits(WAFFLE)
    assert abs(v - 0.2660929) < 1e-6 and abs(w - 1.8543059) < 1e-6
    burger, waffle = TurtleBot3Base.burger(), TurtleBot3Base.waffle_pi()
    assert (burger.v_max, burger.omega_max) == firmware_limits(BURGER)
    assert (waffle.v_max, waffle.omega_max) == firmware_limits(WAFFLE)
    assert burger.wheel_separation == 0.160 and waffle.wheel_separation == 0.287
    assert burger.cmd_timeout is None and burger.control_period == 0.02
    assert burger.quantize(0.22, 2.84) == (burger.v_max, burger.omega_max)  # the teleop limits are clamped


def test_wheels_turn_at_integer_dynamixel_speeds() -> None:
    burger = TurtleBot3Base.burger()
    v, w = burger.command_velocity(0.0999, 0.0)  # type: ignore[misc]
    assert v == pytest.approx(113 / WHEEL_STEPS_PER_MPS, abs=1e-12) and w == 0.0  # 0.09f * 1263.63 = 113.7
    v, w = burger.command_velocity(0.0, 1.19)  # type: ignore[misc]
    assert v == 0.0 and w == pytest.approx(2 * 120 / WHEEL_STEPS_PER_MPS / 0.160, abs=1e-12)
    # the lab attacker's corner command needs 0.342 m/s on the outer wheel: the firmware clamps the wheel
    v, w = burger.command_velocity(0.15, 2.4)  # type: ignore[misc]
    right, left = v + w * 0.080, v - w * 0.080
    assert right == pytest.approx(WHEEL_LIMIT_STEPS / WHEEL_STEPS_PER_MPS, abs=1e-12)
    assert left == pytest.approx(int(np.float32(0.15 - 2.4 * 0.080) * np.float32(WHEEL_STEPS_PER_MPS))
                                 / WHEEL_STEPS_PER_MPS, abs=1e-6)
    assert v < 0.15 and w < 2.4
    v, w = burger.command_velocity(0.1, 1.2)  # a defender's corner command fits (0.196 m/s outer wheel)
    assert v == pytest.approx(0.1, abs=1e-3) and w == pytest.approx(1.2, abs=1e-2)


# -- timing: latency, firmware tick, no timeout -------------------------------------------------------

def test_latency_delays_the_command() -> None:
    base = plain(latency=0.1)
    base.receive(0.0, 0.0999, 0.0)
    assert base.advance(0.0, 0.05) == [Segment(0.05, 0.0, 0.0)]
    segs = base.advance(0.05, 0.1)
    assert [s.dt for s in segs] == pytest.approx([0.05, 0.05])
    assert segs[0].v == 0.0 and abs(segs[1].v - 0.09) < F32_EPS
    pose = drive(Pose2D(0.0, 0.0, 0.0), segs)
    assert pose.x == pytest.approx(0.05 * segs[1].v, abs=1e-15) and pose.y == 0.0


def test_commands_take_effect_at_the_firmware_tick() -> None:
    base = TurtleBot3Base.burger()
    base.receive(0.005, 0.1, 0.0)
    segs = base.advance(0.0, 0.05)
    assert [s.dt for s in segs] == pytest.approx([0.02, 0.03])
    assert segs[0].v == 0.0 and segs[1].v == pytest.approx(0.1, abs=1e-3)
    late = TurtleBot3Base.burger(latency=0.015, control_phase=0.004)
    late.receive(0.0, 0.1, 0.0)  # due at 0.015, first tick at 0.024
    assert [s.dt for s in late.advance(0.0, 0.05)] == pytest.approx([0.024, 0.026])


def test_no_timeout_the_base_keeps_its_last_command() -> None:
    base = TurtleBot3Base.burger()
    base.receive(0.0, 0.0999, 0.0)
    expected = base.command_velocity(0.0999, 0.0)
    segs = run(base, 0.0, 10.0)
    assert base.velocity == expected and base.target == expected
    assert sum(s.dt for s in segs) == pytest.approx(10.0)
    pose = drive(Pose2D(0.0, 0.0, 0.0), segs)
    assert pose.x == pytest.approx(10.0 * expected[0], rel=1e-9)
    assert base.advance(10.0, 1 / 60)[0].v == expected[0]


def test_a_timeout_is_a_parameter() -> None:
    base = plain(cmd_timeout=0.5)
    base.receive(0.0, 0.1, 0.0)
    pose = drive(Pose2D(0.0, 0.0, 0.0), run(base, 0.0, 2.0))
    assert base.velocity == (0.0, 0.0)
    assert pose.x == pytest.approx(0.5 * base.quantize(0.1, 0.0)[0], rel=1e-9)  # type: ignore[index]
    base.receive(2.0, 0.1, 0.0)  # a new command restarts the base
    run(base, 2.0, 2.2)
    assert base.velocity[0] > 0


# -- acceleration ---------------------------------------------------------------------------------------

def test_per_axis_ramps() -> None:
    base = plain(accel_v=0.5, accel_omega=2.0, resolution_v=None, resolution_omega=None)
    base.receive(0.0, 0.2, 1.0)
    base.advance(0.0, 0.2)
    assert base.velocity == pytest.approx((0.1, 0.4))
    segs = base.advance(0.2, 0.8)
    assert base.velocity == (0.2, 1.0)
    assert sum(s.dt for s in segs) == pytest.approx(0.8)
    # the segments' means integrate the ramp exactly: distance 0.16 m over the first second, turn 0.75 rad
    straight = plain(accel_v=0.5, resolution_v=None)
    straight.receive(0.0, 0.2, 0.0)
    pose = drive(Pose2D(0.0, 0.0, 0.0), run(straight, 0.0, 1.0))
    assert pose.x == pytest.approx(0.5 * 0.4 * 0.2 + 0.2 * 0.6, rel=1e-12)
    spin = plain(accel_omega=2.0, resolution_omega=None)
    spin.receive(0.0, 0.0, 1.0)
    pose = drive(Pose2D(0.0, 0.0, 0.0), run(spin, 0.0, 1.0))
    assert pose.yaw == pytest.approx(0.5 * 0.5 * 1.0 + 0.5 * 1.0, rel=1e-12)
    straight.receive(1.0, 0.0, 0.0)  # braking ramps down too
    straight.advance(1.0, 0.2)
    assert straight.velocity[0] == pytest.approx(0.1)


def test_default_is_a_velocity_step() -> None:
    base = TurtleBot3Base.burger()
    base.receive(0.0, 0.1, 0.5)
    segs = base.advance(0.0, 1 / 60)
    assert len(segs) == 1 and base.velocity == base.command_velocity(0.1, 0.5)


# -- bad input -------------------------------------------------------------------------------------------

def test_non_finite_commands_never_reach_the_base() -> None:
    base = plain()
    assert base.receive(0.0, 0.1, 0.2)
    base.advance(0.0, 0.1)
    good = base.velocity
    for t, v, w in ((0.1, math.nan, 0.0), (0.2, 0.0, math.inf), (0.3, -math.inf, math.nan), (0.4, 1e9, 0.0)):
        assert not base.receive(t, v, w)
    base.advance(0.1, 0.5)
    assert base.velocity == good and all(math.isfinite(c) for c in base.velocity)
    assert (base.accepted, base.rejected) == (1, 4)


@pytest.mark.parametrize("kw", [{"v_max": -0.1}, {"omega_max": 0.0}, {"v_max": math.nan},
                                {"resolution_v": 0.0}, {"resolution_omega": -0.01}, {"accel_v": 0.0},
                                {"accel_omega": -1.0}, {"latency": -0.01}, {"latency": math.inf},
                                {"cmd_timeout": 0.0}, {"control_period": -0.02}, {"wheel_separation": 0.0},
                                {"wheel_limit_steps": 0}, {"control_phase": math.nan}])
def test_bad_parameters_are_refused(kw: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        plain(**kw)


def test_bad_times_are_refused() -> None:
    base = plain()
    base.receive(1.0, 0.1, 0.0)
    with pytest.raises(ValueError, match="before"):
        base.receive(0.5, 0.1, 0.0)
    with pytest.raises(ValueError, match="finite"):
        base.receive(math.nan, 0.1, 0.0)
    base.advance(0.0, 1.0)
    with pytest.raises(ValueError, match="before"):
        base.advance(0.5, 0.1)
    with pytest.raises(ValueError, match="h >= 0"):
        base.advance(1.0, -0.1)
    assert base.advance(1.0, 0.0) == []


# -- motion capture ------------------------------------------------------------------------------------

def test_publication_rate() -> None:
    mocap = MocapModel(rng=np.random.default_rng(0))
    assert mocap.rate == VRPN_UPDATE_FREQ == 100.0
    times = mocap.publication_times(10.0)
    assert len(times) == 1000 and times[0] == 0.0 and times[-1] == pytest.approx(9.99)
    np.testing.assert_allclose(np.diff(times), 0.01, atol=1e-12)
    assert len(MocapModel(rng=np.random.default_rng(0), rate=30.0).publication_times(1.0, t0=5.0)) == 30
    assert len(mocap.publication_times(0.015)) == 2 and len(mocap.publication_times(0.0)) == 0


def test_noise_statistics() -> None:
    mocap = MocapModel(rng=np.random.default_rng(1), pos_std=0.002, yaw_std=0.005)
    truth = [Pose2D(1.0, -2.0, 0.3), Pose2D(0.0, 0.0, math.pi - 1e-4)]
    frames = [mocap.observe(truth, float(t)) for t in mocap.publication_times(100.0)]
    assert mocap.published == 2 * 10_000 and mocap.dropped == 0
    first = np.array([[q.x, q.y, q.yaw] for q, _ in frames])  # type: ignore[union-attr]
    err = first - np.array(truth[0])
    np.testing.assert_allclose(err.std(axis=0), [0.002, 0.002, 0.005], rtol=0.03)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * np.array([0.002, 0.002, 0.005]) / math.sqrt(len(err)))
    yaws = np.array([q.yaw for _, q in frames])  # type: ignore[union-attr]
    assert np.all(yaws >= -math.pi) and np.all(yaws < math.pi) and np.any(yaws < 0)  # wrapped near pi


def test_independent_dropout_fraction() -> None:
    mocap = MocapModel(rng=np.random.default_rng(2), drop_prob=0.05)
    truth = [Pose2D(0.0, 0.0, 0.0)] * 3
    lost = np.array([[q is None for q in mocap.observe(truth, float(t))]
                     for t in mocap.publication_times(200.0)])
    assert lost.mean() == pytest.approx(0.05, abs=0.004)
    assert mocap.dropped == lost.sum() and mocap.published == lost.size - lost.sum()
    kept = [q for q in mocap.observe(truth, 200.0) if q is not None]
    assert all(q == truth[0] for q in kept)  # no noise asked for: the true pose, untouched


def test_burst_dropouts() -> None:
    mocap = MocapModel(rng=np.random.default_rng(3), drop_prob=0.05, burst_mean=4.0)
    lost = np.array([mocap.observe([Pose2D(0.0, 0.0, 0.0)], float(t))[0] is None
                     for t in mocap.publication_times(1000.0)])
    assert lost.mean() == pytest.approx(0.05, abs=0.01)
    edges = np.flatnonzero(np.diff(np.r_[0, lost.astype(int), 0]))
    runs = edges[1::2] - edges[::2]
    assert runs.mean() == pytest.approx(4.0, rel=0.15)
    with pytest.raises(ValueError, match="burst"):
        MocapModel(rng=np.random.default_rng(0), drop_prob=0.8, burst_mean=2.0)


def test_seeded_and_reproducible() -> None:
    def frames(seed: int) -> list[list[Pose2D | None]]:
        m = MocapModel(rng=np.random.default_rng(seed), pos_std=0.01, yaw_std=0.01, drop_prob=0.2,
                       burst_mean=2.0)
        return [m.observe([Pose2D(0.0, 1.0, 2.0), Pose2D(3.0, 4.0, -1.0)], float(t))
                for t in m.publication_times(1.0)]

    assert frames(7) == frames(7) and frames(7) != frames(8)


def test_same_draws_as_the_former_simulator_noise() -> None:
    """With x, y noise and independent drops the model draws exactly what sim_node drew before it."""
    truth = [Pose2D(0.5, 0.25, 1.0), Pose2D(-1.0, 2.0, -0.5), Pose2D(0.0, 0.0, 3.0)]
    rng = np.random.default_rng(11)
    former: list[list[tuple[float, float, float] | None]] = []
    for _ in range(50):
        frame: list[tuple[float, float, float] | None] = []
        for q in truth:
            if rng.uniform() < 0.1:
                frame.append(None)
                continue
            frame.append((q.x + rng.normal() * 0.003, q.y + rng.normal() * 0.003, q.yaw))
        former.append(frame)
    mocap = MocapModel(rng=np.random.default_rng(11), pos_std=0.003, drop_prob=0.1)
    now = [[None if q is None else tuple(q) for q in mocap.observe(truth, k / 30)] for k in range(50)]
    assert now == former


def test_mocap_refuses_bad_input() -> None:
    rng = np.random.default_rng(0)
    for kw in ({"rate": 0.0}, {"pos_std": -1.0}, {"yaw_std": math.nan}, {"drop_prob": 1.0},
               {"drop_prob": -0.1}, {"burst_mean": 0.5, "drop_prob": 0.1}):
        with pytest.raises(ValueError):
            MocapModel(rng=rng, **kw)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        MocapModel(rng=np.random.RandomState(0))  # type: ignore[arg-type]
    mocap = MocapModel(rng=rng)
    mocap.observe([Pose2D(0.0, 0.0, 0.0)], 1.0)
    with pytest.raises(ValueError, match="before"):
        mocap.observe([Pose2D(0.0, 0.0, 0.0)], 0.5)
    with pytest.raises(ValueError, match="robots"):
        mocap.observe([Pose2D(0.0, 0.0, 0.0)] * 2, 2.0)
    with pytest.raises(ValueError, match="non-finite"):
        mocap.observe([Pose2D(math.nan, 0.0, 0.0)], 3.0)
