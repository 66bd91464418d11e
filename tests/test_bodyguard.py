"""The robot's collision filter (formpursuit.robot.bodyguard) on unicycles: robots driven at each other
stop apart, a capturer still reaches the attacker, and a robot that cannot place itself stops."""

from __future__ import annotations

import math

import numpy as np
import pytest

from formpursuit.robot.bodyguard import BodyGuard, HeldCommand, parse_avoid
from formpursuit.settings.config import config_dir, load_config
from formpursuit.world.bodies import UnicycleBarrier
from formpursuit.world.unicycle import PAPER_LAB_DEFENDER, HeadingController, Pose2D, integrate_pose

LAB = load_config(config_dir() / "lab.yaml")
R, MARGIN = LAB.bodies.defender_radius, LAB.bodies.margin
DT = LAB.world.dt


def rules(walls: bool = True) -> UnicycleBarrier:
    d = LAB.defence
    hx, hy = (LAB.world.field_x / 2, LAB.world.field_y / 2) if walls else (0.0, 0.0)
    return UnicycleBarrier(d.barrier_rate, d.unicycle_lead, R, MARGIN, d.sense_range, hx, hy)


def run(poses: list[Pose2D], targets: np.ndarray, avoid: list[dict[str, float]], steps: int,
        guarded: bool = True) -> np.ndarray:
    """Robots at ``poses`` steered by the heading controller toward ``targets [n, 2]`` at 15 Hz, each
    command through its own guard fed everyone's pose (as motion capture does); returns ``[steps + 1, n,
    3]``."""
    ctl = HeadingController(PAPER_LAB_DEFENDER)
    guards = [BodyGuard(rules(), PAPER_LAB_DEFENDER, a) for a in avoid]
    out = [np.array(poses)]
    for k in range(steps):
        now = k * DT
        new = []
        for i, (pose, guard) in enumerate(zip(poses, guards, strict=True)):
            guard.own_pose(now, *pose)
            for j, other in enumerate(poses):
                guard.other_pose(f"d{j}", *other)
            to = targets[i] - np.array(pose[:2])
            v, omega = ctl.command(0.1 * to / max(float(np.linalg.norm(to)), 1e-9), pose.yaw)
            if guarded:
                g = guard.apply(now, v, omega)
                v, omega = g.v, g.omega
            new.append(integrate_pose(pose, v, omega, DT))
        poses = new
        out.append(np.array(poses))
    return np.array(out)


def test_two_robots_driven_straight_at_each_other_get_round_without_touching() -> None:
    poses = [Pose2D(-0.8, 0.0, 0.0), Pose2D(0.8, 0.02, math.pi)]
    targets = np.array([[0.8, 0.0], [-0.8, 0.0]])
    avoid = [{"d1": R}, {"d0": R}]
    path = run(poses, targets, avoid, 450)  # 30 s
    gap = np.linalg.norm(path[:, 0, :2] - path[:, 1, :2], axis=-1)
    assert gap.min() >= 2 * R + MARGIN  # never closer than contact plus the margin
    # and neither was left standing: each got round the other to the far side (within 5 cm)
    assert np.all(np.linalg.norm(path[-1, :, :2] - targets, axis=-1) < 0.05), path[-1]
    free = run(poses, targets, avoid, 450, guarded=False)
    assert np.linalg.norm(free[:, 0, :2] - free[:, 1, :2], axis=-1).min() < 2 * R  # unguarded: a crash


def test_a_head_on_pair_that_cannot_pass_stops_apart() -> None:
    """Exactly head on, neither side is nearer a way round: the pair stops, apart."""
    poses = [Pose2D(-0.8, 0.0, 0.0), Pose2D(0.8, 0.0, math.pi)]
    targets = np.array([[0.8, 0.0], [-0.8, 0.0]])
    path = run(poses, targets, [{"d1": R}, {"d0": R}], 450)
    gap = np.linalg.norm(path[:, 0, :2] - path[:, 1, :2], axis=-1)
    assert gap.min() >= 2 * R + MARGIN
    # facing each other their lead points (each ``lead`` ahead) end at the filter's distance
    # 2 R + margin + 2 lead, so their centres 2 lead further apart (+0.02 m: 30 s of the barrier's
    # exponential approach)
    lead = LAB.defence.unicycle_lead
    assert gap[-1] < 2 * R + MARGIN + 4 * lead + 0.02


def test_a_robot_driven_at_the_wall_stops_inside() -> None:
    path = run([Pose2D(1.0, 0.0, 0.0)], np.array([[5.0, 0.0]]), [{}], 450)
    assert LAB.world.field_x / 2 - path[:, 0, 0].max() >= R + MARGIN
    assert path[-1, 0, 0] > 1.5  # it drove most of the way


def test_a_capturer_still_reaches_the_attacker() -> None:
    """A defender's guard does not list the attacker (the capture is contact plus a margin): it drives
    onto the attacker while keeping clear of its teammate beside the path."""
    attacker = np.array([0.9, 0.0])
    poses = [Pose2D(-0.6, 0.0, 0.0), Pose2D(0.0, 0.36, 0.0)]  # the teammate stands beside the path
    targets = np.array([attacker, [0.0, 0.36]])
    path = run(poses, targets, [{"d1": R}, {"d0": R}], 300)
    reach = np.linalg.norm(path[:, 0, :2] - attacker, axis=-1)
    assert reach.min() < LAB.world.r_cap  # captured
    assert np.linalg.norm(path[:, 0, :2] - path[:, 1, :2], axis=-1).min() >= 2 * R + MARGIN


def test_without_its_own_pose_the_robot_stops() -> None:
    guard = BodyGuard(rules(), PAPER_LAB_DEFENDER, {"d1": R})
    assert guard.apply(0.0, 0.1, 0.0).why == "no_pose"
    guard.own_pose(0.0, 0.0, 0.0, 0.0)
    assert guard.apply(0.1, 0.1, 0.0).why == "unseen_body"  # d1 could stand anywhere until it is seen
    guard.other_pose("d1", 1.5, 1.5, 0.0)
    assert not guard.apply(0.2, 0.1, 0.0).changed  # nothing near: the command as it came
    out = guard.apply(0.2 + guard.pose_timeout + 0.01, 0.1, 0.0)
    assert (out.v, out.omega, out.why) == (0.0, 0.0, "no_pose")
    guard.own_pose(1.0, math.nan, 0.0, 0.0)  # a non-finite pose does not refresh it
    assert guard.apply(1.0, 0.1, 0.0).why == "no_pose"


def test_bad_guard_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="lead"):
        BodyGuard(rules()._replace(lead=0.0), PAPER_LAB_DEFENDER, {})
    with pytest.raises(ValueError, match="radius of d1"):
        BodyGuard(rules(), PAPER_LAB_DEFENDER, {"d1": -0.1})


def test_the_bodies_to_avoid_are_parsed_and_malformed_lists_refused() -> None:
    assert parse_avoid("") == {}
    assert parse_avoid(" d1:0.105, d2:0.2 ,") == {"d1": 0.105, "d2": 0.2}
    for bad, what in (("d1", "name:radius"), ("d1:x", "name:radius"), ("d1:-0.1", "name:radius"),
                      ("d1:nan", "name:radius"), ("d-1:0.1", "name:radius"), ("d1:0.1,d1:0.2", "twice")):
        with pytest.raises(ValueError, match=what):
            parse_avoid(bad)
    with pytest.raises(ValueError, match="cannot avoid itself"):
        parse_avoid("d0:0.1,d1:0.1", own="d0")


def test_a_guard_against_bodies_that_do_not_filter_takes_the_whole_allowance() -> None:
    """Two robots that both filter each take half of a pair's allowed closing rate; the attacker's guard
    takes all of it (its defenders do not avoid it): head on, the filtered closing speed doubles."""
    outs = []
    for share in (0.5, 1.0):
        guard = BodyGuard(rules(walls=False), PAPER_LAB_DEFENDER, {"d1": R}, share=share)
        guard.own_pose(0.0, 0.0, 0.0, 0.0)
        guard.other_pose("d1", 0.4, 0.0, math.pi)
        outs.append(guard.apply(0.0, 0.1, 0.0))
    assert outs[0].why == outs[1].why == "filtered"
    # head on the condition is linear in v: exactly twice, up to rounding (1e-12 m/s)
    assert 0.0 < outs[0].v < outs[1].v < 0.1 and abs(outs[1].v - 2 * outs[0].v) < 1e-12
    with pytest.raises(ValueError, match="share"):
        BodyGuard(rules(), PAPER_LAB_DEFENDER, {}, share=0.0)


def test_the_held_command_is_guarded_again_when_a_neighbour_comes_closer() -> None:
    guard = BodyGuard(rules(walls=False), PAPER_LAB_DEFENDER, {"d1": R})
    held = HeldCommand(guard)
    assert held.recheck(0.0) is None  # nothing held
    guard.own_pose(0.0, 0.0, 0.0, 0.0)
    guard.other_pose("d1", 3.0, 0.0, math.pi)  # beyond the sense range
    first = held.command(0.0, 0.1, 0.0)
    assert not first.changed and (first.v, first.omega) == (0.1, 0.0)
    assert held.recheck(0.05) is None  # nothing changed: the base keeps what it has
    guard.other_pose("d1", 0.5, 0.0, math.pi)  # the neighbour came closer, no new command came
    again = held.recheck(0.1)
    assert again is not None and again.why == "filtered" and 0.0 <= again.v < 0.1
    assert held.recheck(0.1) is None  # the same poses: said once
    guard.other_pose("d1", 3.0, 0.0, math.pi)  # it left: the command runs as asked again
    back = held.recheck(0.15)
    assert back is not None and (back.v, back.omega, back.why) == (0.1, 0.0, "")
    stale = held.recheck(0.15 + guard.pose_timeout + 0.01)  # the own pose went stale: zero
    assert stale is not None and (stale.v, stale.omega, stale.why) == (0.0, 0.0, "no_pose")
    assert held.recheck(0.2 + guard.pose_timeout) is None  # zero once; the base holds it


def test_a_zero_from_the_gate_stays_zero_and_ends_the_hold() -> None:
    guard = BodyGuard(rules(walls=False), PAPER_LAB_DEFENDER, {"d1": R})
    held = HeldCommand(guard)
    guard.own_pose(0.0, 0.0, 0.0, 0.0)
    held.command(0.0, 0.1, 0.0)
    zero = held.command(0.1, 0.0, 0.0)  # e-stop, timeout, shutdown
    assert (zero.v, zero.omega, zero.changed) == (0.0, 0.0, False)
    guard.other_pose("d1", 0.5, 0.0, math.pi)
    assert held.recheck(0.2) is None  # nothing is re-sent until the gate forwards a command again
    held.command(0.3, 0.1, 0.0)
    held.clear()
    assert held.recheck(0.4) is None
