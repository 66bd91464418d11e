"""The simulator node's contact model (sim_bridge.contact): bases driven into bodies or walls stop against
them, may slide along and back away, and points are left exactly as they were."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formpursuit.world.dynamics import clamp_position
from sim_bridge.contact import Contact, ContactTracker, resolve_contacts

BURGER = 0.105
R2 = [BURGER, BURGER]
OVERLAP_TOL = 1e-9
"""No pose may show bodies overlapping by more than this [m]: rounding of sums of ~1 m coordinates is
~1e-16 m per operation, so 1e-9 m leaves room for thousands of steps while catching any real overlap."""


def distance(p: np.ndarray, i: int = 0, j: int = 1) -> float:
    return math.hypot(*(p[i] - p[j]))


def test_two_bodies_driven_into_each_other_stop_in_contact_and_never_overlap() -> None:
    p = np.array([[0.0, 0.1], [0.5, 0.1]])
    step = np.array([[0.003, 0.0], [-0.003, 0.0]])  # 0.18 m/s each at 60 Hz, head on
    touched = 0
    for _ in range(300):
        p, contacts = resolve_contacts(p, p + step, R2)
        assert distance(p) >= 2 * BURGER - OVERLAP_TOL
        touched += bool(contacts)
    assert touched == 300 - 48  # a gap of 0.29 m closes in 48 steps; then they push for the rest
    np.testing.assert_allclose(p, [[0.25 - BURGER, 0.1], [0.25 + BURGER, 0.1]], rtol=0, atol=OVERLAP_TOL)


def test_bodies_driven_into_each_other_off_centre_slide_round_each_other() -> None:
    p = np.array([[0.0, 0.0], [0.5, 0.05]])
    step = np.array([[0.003, 0.0], [-0.003, 0.0]])
    for _ in range(300):
        p, _ = resolve_contacts(p, p + step, R2)
        assert distance(p) >= 2 * BURGER - OVERLAP_TOL
    assert p[0, 0] > p[1, 0]  # past each other, as frictionless discs go


def test_a_base_stops_against_a_standing_body_without_pushing_it() -> None:
    p = np.array([[0.0, 0.0], [0.4, 0.0]])
    for _ in range(200):
        p, contacts = resolve_contacts(p, p + np.array([[0.004, 0.0], [0.0, 0.0]]), R2)
    np.testing.assert_array_equal(p[1], [0.4, 0.0])  # exactly where it stood
    assert math.isclose(p[0, 0], 0.4 - 2 * BURGER, abs_tol=OVERLAP_TOL) and p[0, 1] == 0.0
    assert contacts == [Contact(0, 1, depth=pytest.approx(0.004), overlap=0.0)]


def test_a_base_in_contact_may_slide_along_and_back_away() -> None:
    p = np.array([[0.0, 0.0], [2 * BURGER, 0.0]])
    q, contacts = resolve_contacts(p, p + np.array([[0.003, 0.003], [0.0, 0.0]]), R2)  # diagonally into it
    assert q[0, 0] == pytest.approx(0.0, abs=1e-15) and q[0, 1] == 0.003  # the push removed, the slide kept
    assert distance(q) >= 2 * BURGER and len(contacts) == 1
    q, contacts = resolve_contacts(p, p + np.array([[0.0, 0.003], [0.0, 0.0]]), R2)  # along it
    np.testing.assert_array_equal(q, p + np.array([[0.0, 0.003], [0.0, 0.0]]))
    assert contacts == []
    q, contacts = resolve_contacts(p, p + np.array([[-0.003, 0.001], [0.002, 0.0]]), R2)  # apart
    np.testing.assert_array_equal(q, p + np.array([[-0.003, 0.001], [0.002, 0.0]]))
    assert contacts == []


def test_bodies_passing_each_other_are_left_alone() -> None:
    p = np.array([[0.0, 0.0], [0.05, 2 * BURGER + 0.001]])  # 1 mm apart, moving past each other
    after = p + np.array([[0.004, 0.0], [-0.004, 0.0]])
    q, contacts = resolve_contacts(p, after, R2)
    np.testing.assert_array_equal(q, after)
    assert contacts == []


def test_a_wall_stops_the_body_at_its_radius_and_lets_it_slide() -> None:
    walls = (2.0, 2.5)
    p = np.array([[1.88, 0.0]])
    for _ in range(20):
        p, contacts = resolve_contacts(p, p + np.array([[0.003, 0.002]]), [BURGER], walls)
    assert p[0, 0] == 2.0 - BURGER and p[0, 1] == pytest.approx(0.04)  # along the wall, as commanded
    assert contacts == [Contact(0, "+x", depth=pytest.approx(0.003), overlap=0.0)]
    p, contacts = resolve_contacts([[-1.9, -2.4]], [[-1.95, -2.45]], [BURGER], walls)  # into a corner
    np.testing.assert_allclose(p, [[-2.0 + BURGER, -2.5 + BURGER]], rtol=0, atol=0)
    assert [c.other for c in contacts] == ["-x", "-y"]


def test_points_are_the_field_clamp_bit_for_bit() -> None:
    """With every radius 0 the model is what the simulator did before bodies: nothing without walls, the
    field's clamp with them, for any motion (points crossing, sitting on one another, leaving the field)."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        before = rng.uniform(-2.2, 2.2, size=(7, 2))
        after = before + rng.normal(0.0, 0.5, size=(7, 2))
        after[3] = after[2]  # two points at one place
        q, contacts = resolve_contacts(before, after, np.zeros(7))
        assert q.tobytes() == after.tobytes() and contacts == []
        q, contacts = resolve_contacts(before, after, np.zeros(7), (2.0, 2.5))
        assert q.tobytes() == clamp_position(after, 2.0, 2.5).tobytes()
        assert all(isinstance(c.other, str) for c in contacts)  # points touch walls, never each other


def test_overlapping_bodies_are_pushed_apart_symmetrically_to_contact() -> None:
    p = np.array([[0.0, 0.0], [0.1, 0.0]])  # 0.11 m inside each other (spawned so)
    q, contacts = resolve_contacts(p, p, R2)
    np.testing.assert_allclose(q, [[-0.055, 0.0], [0.155, 0.0]], rtol=0, atol=1e-15)
    assert contacts == [Contact(0, 1, depth=0.0, overlap=pytest.approx(0.11))]


def test_a_body_that_starts_through_a_wall_is_put_inside_and_pushes_its_neighbour_off() -> None:
    p = np.array([[1.95, 0.0], [1.7, 0.0]])  # 0.055 m through the +x wall; 4 cm from its neighbour
    q, contacts = resolve_contacts(p, p, R2, (2.0, 2.5))
    assert q[0, 0] == 2.0 - BURGER  # against the wall
    assert q[1, 0] == pytest.approx(2.0 - 3 * BURGER, abs=1e-9)  # pushed off to contact (halving sweeps)
    assert {c.other for c in contacts} == {"+x", 1}


def test_a_crowd_in_a_box_never_overlaps_and_stays_inside() -> None:
    """Seven Burgers driven at random (often into each other and the walls) in a small box: after every
    step no two overlap and none reaches through a wall; the same input gives the same output."""
    rng = np.random.default_rng(2)
    walls = (0.6, 0.6)
    r = np.full(7, BURGER)
    p = np.array([[-0.4, -0.4], [0.0, -0.4], [0.4, -0.4], [-0.2, 0.0], [0.2, 0.0], [-0.3, 0.4], [0.3, 0.4]])
    heading = rng.uniform(-np.pi, np.pi, 7)
    a, b = np.triu_indices(7, 1)
    for _ in range(600):
        heading += rng.normal(0.0, 0.3, 7)
        after = p + 0.0035 * np.stack([np.cos(heading), np.sin(heading)], -1)
        q, contacts = resolve_contacts(p, after, r, walls)
        q2, contacts2 = resolve_contacts(p, after, r, walls)
        assert q.tobytes() == q2.tobytes() and contacts == contacts2
        assert np.hypot(*(q[a] - q[b]).T).min() >= 2 * BURGER - OVERLAP_TOL
        assert np.abs(q).max() <= 0.6 - BURGER + 1e-15
        p = q


def test_the_tracker_reports_a_contact_once_from_its_begin_to_its_end() -> None:
    tracker = ContactTracker([*R2, BURGER], None, release_gap=0.002)  # d0, d1, attacker
    p = np.array([[0.0, 0.0], [0.3, 0.0], [0.0, 3.0]])
    events = []
    for k in range(120):
        dx = 0.003 if k < 60 else -0.003  # d0 drives into d1 for a second, then backs off
        after = p + np.array([[dx, 0.0], [0.0, 0.0], [0.0, 0.0]])
        p, contacts = resolve_contacts(p, after, tracker.radii)
        events += tracker.update(k / 60, contacts, p)
    assert [(e.event, e.a, e.other, e.kind) for e in events] == [("begin", 0, 1, "defender_defender"),
                                                                 ("end", 0, 1, "defender_defender")]
    begin, end = events
    assert begin.steps == 1 and begin.duration == 0.0 and math.isclose(begin.gap, 0.0, abs_tol=OVERLAP_TOL)
    # the 0.09 m gap closes at step 30, the backing off begins at step 60 and opens 3 mm at once
    assert begin.t == 30 / 60 and end.t == 1.0 and end.steps == 30
    assert end.gap == pytest.approx(0.003) and end.depth == pytest.approx(0.003)
