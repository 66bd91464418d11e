"""The health reports and the team's readiness (formpursuit.monitor.health) and the live view's geometry
(formpursuit.monitor.view), on hand-made arrivals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formpursuit.monitor.health import (
    HealthReport,
    HealthThresholds,
    Level,
    RobotHealthMonitor,
    TeamHealth,
    base_report,
)
from formpursuit.monitor.view import arc_of, arc_points, circle_points
from formpursuit.world.formation import closed_ring_beta, formation, ring_radius

TH = HealthThresholds(stale_timeout=0.5, neighbour_timeout=0.5, pose_rate_hz=30.0, tick_rate_hz=15.0,
                      clock_offset_warn=0.05, window_s=2.0)


def _defender(t_start: float = 0.0) -> RobotHealthMonitor:
    return RobotHealthMonitor("d0", "defender", TH, neighbours=["d1", "d2"], others=["a"], t_start=t_start)


def _feed(mon: RobotHealthMonitor, t0: float, t1: float, *, pose_hz: float = 30.0, tick_hz: float = 15.0,
          offset: float = 0.003, nb_offset: float = 0.004,
          neighbours: tuple[str, ...] = ("d1", "d2")) -> None:
    """Poses at ``pose_hz`` (received ``offset`` after their stamp), ticks, neighbours' estimates at 15 Hz."""
    for k in range(round((t1 - t0) * pose_hz)):
        t = t0 + (k + 1) / pose_hz
        mon.own_pose(t - offset, t)
        mon.other_pose("a", t - offset, t)
    for k in range(round((t1 - t0) * tick_hz)):
        t = t0 + (k + 1) / tick_hz
        mon.tick(t)
        for nb in neighbours:
            mon.neighbour(nb, t - nb_offset, t)


def test_a_healthy_defender_reports_ok_with_its_figures() -> None:
    mon = _defender()
    _feed(mon, 0.0, 3.0)
    r = mon.report(3.0)
    assert r.level is Level.OK and r.message == "OK"
    assert r.hardware_id == "d0" and r.name == "formpursuit/d0/defender"
    assert r.value("role") == "defender"
    assert float(r.value("pose_age_s") or "nan") == pytest.approx(0.003, abs=1e-9)
    assert float(r.value("pose_rate_hz") or "nan") == pytest.approx(30.0, abs=0.51)
    assert float(r.value("tick_rate_hz") or "nan") == pytest.approx(15.0, abs=0.51)
    assert float(r.value("pose_clock_offset_s") or "nan") == pytest.approx(0.003, abs=1e-4)
    assert r.names("neighbours_heard") == ["d1", "d2"] and r.names("neighbours_expected") == ["d1", "d2"]
    assert float(r.value("neighbour.d2.clock_offset_s") or "nan") == pytest.approx(0.004, abs=1e-4)
    assert r.names("others_fresh") == ["a"]


def test_rates_are_taken_over_the_time_since_start_until_the_window_is_full() -> None:
    mon = _defender(t_start=10.0)
    _feed(mon, 10.0, 11.0)  # one second of a 2 s window
    r = mon.report(11.0)
    assert float(r.value("tick_rate_hz") or "nan") == pytest.approx(15.0, abs=0.51)
    assert r.level is Level.OK, r.message


def test_no_pose_and_a_stale_pose_are_errors_that_say_so() -> None:
    mon = _defender()
    r = mon.report(1.0)
    assert r.level is Level.ERROR and "no pose of d0 yet" in r.message
    assert r.value("pose_age_s") == ""
    _feed(mon, 0.0, 2.0)
    r = mon.report(2.8)  # 0.8 s since the last pose
    assert r.level is Level.ERROR and "pose of d0 stale (0.80 s old)" in r.message, r.message


def test_a_pose_stamped_in_the_future_is_a_clock_error() -> None:
    mon = _defender()
    _feed(mon, 0.0, 2.0, offset=-1.0)  # mocap clock 1 s ahead of ours
    r = mon.report(2.0)
    assert r.level is Level.ERROR and "in the future: the clocks disagree" in r.message, r.message
    assert float(r.value("pose_clock_offset_s") or "nan") == pytest.approx(-1.0, abs=1e-4)


def test_clock_offsets_beyond_the_threshold_warn_and_name_the_clock() -> None:
    mon = _defender()
    _feed(mon, 0.0, 3.0, offset=0.12, nb_offset=-0.08)
    r = mon.report(3.0)
    assert r.level is Level.WARN
    assert "mocap clock offset +0.120 s" in r.message
    assert "clock offset to d1 -0.080 s" in r.message and "clock offset to d2 -0.080 s" in r.message


def test_a_missing_neighbour_warns_and_is_not_listed_as_heard() -> None:
    mon = _defender()
    _feed(mon, 0.0, 3.0, neighbours=("d1",))
    r = mon.report(3.0)
    assert r.level is Level.WARN and "not hearing d2" in r.message
    assert r.names("neighbours_heard") == ["d1"]
    assert r.value("neighbour.d2.age_s") == ""


def test_low_rates_warn() -> None:
    mon = _defender()
    _feed(mon, 0.0, 3.0, pose_hz=10.0, tick_hz=5.0)
    r = mon.report(3.0)
    assert r.level is Level.WARN
    assert "pose rate 10.0 Hz (expected 30)" in r.message and "tick rate 5.0 Hz (expected 15)" in r.message


def test_rejections_warn_once_per_new_drop_and_are_counted_in_total() -> None:
    mon = _defender()
    _feed(mon, 0.0, 3.0)
    r1 = mon.report(3.0, {"shape_estimate.version": 3, "pose.frame": 0})
    assert r1.level is Level.WARN and "dropped 3 shape_estimate.version" in r1.message
    assert r1.value("rejected.shape_estimate.version") == "3" and r1.value("rejected.pose.frame") is None
    _feed(mon, 3.0, 4.0)
    r2 = mon.report(4.0, {"shape_estimate.version": 3})  # nothing new
    assert r2.level is Level.OK and r2.value("rejected.shape_estimate.version") == "3"
    _feed(mon, 4.0, 5.0)
    r3 = mon.report(5.0, {"shape_estimate.version": 5, "shape_estimate.non_finite": 1})
    assert "dropped 1 shape_estimate.non_finite, 2 shape_estimate.version" in r3.message


def test_battery_levels() -> None:
    mon = _defender()
    _feed(mon, 0.0, 3.0)
    mon.battery_state(0.55, 11.9, 3.0)
    r = mon.report(3.0)
    assert r.level is Level.OK and r.value("battery_percent") == "55"
    assert r.value("battery_voltage_v") == "11.90"
    mon.battery_state(0.15, 11.1, 3.0)
    assert mon.report(3.0).level is Level.WARN and "battery 15%" in mon.report(3.0).message
    mon.battery_state(0.05, 10.5, 3.0)
    r = mon.report(3.0)
    assert r.level is Level.ERROR and "battery 5%" in r.message
    mon.battery_state(float("nan"), 12.0, 3.0)  # no percentage: only the voltage
    r = mon.report(3.0)
    assert r.value("battery_percent") is None and r.value("battery_voltage_v") == "12.00"
    assert r.level is Level.OK
    _feed(mon, 3.0, 9.0)
    r = mon.report(9.0)  # 6 s without battery_state
    assert r.level is Level.WARN and "battery_state silent for 6.0 s" in r.message


def test_the_attacker_warns_without_a_fresh_defender() -> None:
    mon = RobotHealthMonitor("a", "attacker", TH, others=["d0", "d1", "d2"], t_start=0.0)
    for k in range(60):
        t = (k + 1) / 30
        mon.own_pose(t, t)
    for k in range(30):
        mon.tick((k + 1) / 15)
    r = mon.report(2.0)
    assert r.level is Level.WARN and "no fresh pose of any defender" in r.message
    assert r.value("neighbours_heard") is None  # the attacker has no team-mates
    mon.other_pose("d1", 1.9, 1.95)
    assert mon.report(2.0).names("others_fresh") == ["d1"]


def test_thresholds_are_checked() -> None:
    with pytest.raises(ValueError, match="stale_timeout"):
        HealthThresholds(stale_timeout=0.0)
    with pytest.raises(ValueError, match="battery"):
        HealthThresholds(battery_warn=0.1, battery_error=0.2)
    with pytest.raises(ValueError, match="rate_fraction"):
        HealthThresholds(rate_fraction=1.5)


def _report(robot: str, level: Level, heard: str | None, message: str = "x",
            role: str = "defender") -> HealthReport:
    values = [("role", role), ("robot", robot)]
    if heard is not None:
        values.append(("neighbours_heard", heard))
    return HealthReport(f"formpursuit/{robot}/{role}", robot, level, message, tuple(values))


def test_team_health_names_every_problem_and_clears_when_all_are_healthy() -> None:
    team = TeamHealth(["d0", "d1", "d2"], ["a"], max_report_age=3.0)
    assert team.problems(0.0) == ["d0: no health report yet", "d1: no health report yet",
                                  "d2: no health report yet", "a: no health report yet"]
    team.receive(_report("d0", Level.OK, "d1,d2"), 1.0)
    team.receive(_report("d1", Level.WARN, "d0", "not hearing d2"), 1.0)
    team.receive(_report("d2", Level.OK, "d0,d1"), 1.0)
    team.receive(_report("a", Level.ERROR, None, "no pose of a yet", role="attacker"), 1.0)
    team.receive(_report("d0", Level.OK, None, role="base"), 1.0)  # the simulator's, not the robot's own
    assert team.problems(1.5) == ["a: no pose of a yet", "d2: not heard by d1"]
    assert team.warnings(1.5) == ["d1: not hearing d2"]
    team.receive(_report("d1", Level.OK, "d0,d2"), 2.0)
    team.receive(_report("a", Level.OK, None, role="attacker"), 2.0)
    assert team.problems(2.5) == []
    assert team.problems(4.5) == ["d0: last health report 3.5 s ago", "d2: last health report 3.5 s ago"]


def test_team_health_ignores_robots_outside_the_team() -> None:
    team = TeamHealth(["d0"], [])
    team.receive(_report("d7", Level.ERROR, ""), 0.0)
    team.receive(_report("d0", Level.OK, ""), 0.0)
    assert team.problems(0.1) == []


def test_base_report() -> None:
    assert base_report("d0", None, 0, 0, running=False, keeps_driving=True).level is Level.OK
    r = base_report("d0", 0.8, 10, 0, running=True, keeps_driving=True)
    assert r.level is Level.WARN
    assert r.message == "no cmd_vel for 0.80 s; the base keeps driving its last command"
    r = base_report("d0", 0.1, 10, 2, running=True, keeps_driving=False)
    assert r.message == "2 commands beyond the commanded limits" and r.value("role") == "base"


# -- the live view's geometry ---------------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 3, 6, 8])
@pytest.mark.parametrize("theta", [[1.0, 2.0, 0.3, 0.5, -1.0], [0.0, 0.0, -1.0, 0.7, 2.5],
                                   [-3.0, 4.0, 2.0, 0.4, -4.0]])
def test_every_slot_lies_on_the_arc_from_the_first_slot_to_the_last(n: int, theta: list[float]) -> None:
    arc = arc_of(theta, n)
    slots = formation(np.asarray(theta), n)
    np.testing.assert_allclose(arc.slots, slots, atol=0)
    assert arc.centre is not None
    np.testing.assert_allclose(np.hypot(*(slots - arc.centre).T), arc.radius, rtol=1e-12)
    assert arc.span == theta[4]
    pts = arc_points(arc, samples=8 * (n - 1) + 1)  # slot k sits at sample 8 k
    np.testing.assert_allclose(pts[:: 8], slots, atol=1e-12)


@pytest.mark.parametrize("n", [3, 6, 10])
def test_a_closed_ring_has_the_ring_radius_around_its_centroid(n: int) -> None:
    theta = [1.5, -2.0, 0.7, 0.4, closed_ring_beta(n)]
    arc = arc_of(theta, n)
    assert arc.radius == pytest.approx(ring_radius(0.4, n), rel=1e-12)
    assert arc.centre is not None
    np.testing.assert_allclose(arc.centre, [1.5, -2.0], atol=1e-12)  # a regular ring's centre is its centroid
    assert abs(arc.span) == pytest.approx(2 * math.pi * (n - 1) / n)


def test_a_straight_arc_and_a_single_robot() -> None:
    arc = arc_of([0.0, 0.0, 0.0, 1.0, 0.0], 3)  # across phi = 0: along y
    assert arc.straight and math.isinf(arc.radius)
    pts = arc_points(arc, 5)
    np.testing.assert_allclose(pts[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(pts[[0, -1], 1], [-1.0, 1.0], atol=1e-12)
    one = arc_of([2.0, 3.0, 0.0, 1.0, -1.0], 1)
    assert one.straight and one.slots.tolist() == [[2.0, 3.0]]


def test_circle_points_and_bad_input() -> None:
    pts = circle_points([1.0, -1.0], 0.5, samples=12)
    assert pts.shape == (13, 2)
    np.testing.assert_allclose(np.hypot(pts[:, 0] - 1.0, pts[:, 1] + 1.0), 0.5)
    np.testing.assert_allclose(pts[0], pts[-1])
    with pytest.raises(ValueError, match="finite"):
        arc_of([0.0, 0.0, float("nan"), 1.0, -1.0], 3)
    with pytest.raises(ValueError, match="n must"):
        arc_of([0.0, 0.0, 0.0, 1.0, -1.0], 0)
