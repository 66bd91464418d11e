"""The collision filter (formpursuit.world.bodies): its closed-form solver against a QP solver, its scalar
form against its array form, and its promise: bodies driven at each other or at a wall stop apart."""

from __future__ import annotations

import numpy as np
import pytest

from formpursuit.settings.config import config_dir, load_config
from formpursuit.world import compiled
from formpursuit.world.bodies import (
    BarrierRules,
    barrier_rules,
    filter_attacker,
    filter_attacker_scalar,
    filter_row_scalar,
    filter_team,
    project,
    project_scalar,
)
from formpursuit.world.defence import pack_barrier
from formpursuit.world.dynamics import integrate

LAB = config_dir() / "lab.yaml"
HELD_STEP_TOL = 1e-6
"""[m] The barrier holds in continuous time; the simulator holds each input over a step of 1/15 s, which
lets a gap that the barrier brings to zero undershoot it by a few nanometres in the lab (the margin, 2 cm,
is what covers it on the contact)."""


def random_programmes(rng: np.random.Generator, count: int, m: int) -> tuple[np.ndarray, ...]:
    """Random programmes of ``m`` constraints: the unconstrained point, normals and offsets (0 always
    feasible when ``b <= 0``: most are, some are pushed to ``b > 0`` like an overlapping pair)."""
    x0 = rng.normal(size=(count, 2))
    a = rng.normal(size=(count, m, 2))
    b = rng.normal(size=(count, m)) - 0.5
    on = rng.uniform(size=(count, m)) < 0.8
    return x0, a, b, on


def test_the_attacker_filter_settings() -> None:
    assert barrier_rules(load_config(LAB, overrides=["defence.attacker_filter=off"]), "attacker") is None
    assert barrier_rules(load_config(), "attacker") is None  # the paper's points: nothing to filter
    with pytest.raises(ValueError, match="attacker_filter"):
        load_config(LAB, overrides=["defence.attacker_filter=sometimes"])


def test_the_closed_form_is_the_qp_solvers_answer() -> None:
    quadprog = pytest.importorskip("quadprog")  # the oracle: the dev extra installs it
    rng = np.random.default_rng(1)
    x0, a, b, on = random_programmes(rng, 3000, 6)
    x, feasible = project(x0, a, b, on)
    solved = 0
    for k in range(len(x0)):
        rows = np.flatnonzero(on[k])
        try:  # min 1/2 |x|^2 - x0.x  s.t.  a x >= b  (quadprog's form: C^T x >= b)
            ref = quadprog.solve_qp(np.eye(2), x0[k], a[k, rows].T.copy(), b[k, rows].copy(), 0)[0]
        except ValueError:  # quadprog: constraints are inconsistent
            assert not feasible[k], k
            assert np.all(x[k] == 0.0)  # no solution: stop
            continue
        solved += 1
        assert feasible[k], k
        # 1e-9: quadprog's dual active-set arithmetic on numbers of order 1
        np.testing.assert_allclose(x[k], ref, rtol=0, atol=1e-9, err_msg=str(k))
    assert 2000 < solved < 3000  # both kinds of programme were drawn


def test_the_command_itself_is_kept_when_it_is_safe() -> None:
    x0 = np.array([[0.3, -0.2]])
    a = np.array([[[1.0, 0.0], [0.0, 1.0]]])
    b = np.array([[-1.0, -1.0]])
    x, feasible = project(x0, a, b, np.ones((1, 2), dtype=bool))
    assert feasible[0] and np.all(x == x0)  # exact: candidate 0 is the command itself


def test_parallel_and_degenerate_constraints() -> None:
    # two parallel walls leaving a strip, a zero normal (off), and a duplicated line
    x0 = np.array([[2.0, 5.0]])
    a = np.array([[[-1.0, 0.0], [1.0, 0.0], [0.0, 0.0], [-1.0, 0.0]]])
    b = np.array([[-1.0, -1.0, 3.0, -1.0]])
    x, feasible = project(x0, a, b, np.ones((1, 4), dtype=bool))
    assert feasible[0]
    np.testing.assert_allclose(x[0], [1.0, 5.0], rtol=0, atol=1e-15)  # 1e-15: one division by a unit norm


def test_the_scalar_solver_is_the_array_solver() -> None:
    rng = np.random.default_rng(2)
    x0, a, b, on = random_programmes(rng, 2000, 5)
    a[::7, 1] = a[::7, 0] * 3.0  # parallel lines
    x, feasible = project(x0, a, b, on)
    fn = compiled.python_form(project_scalar)
    an, bn = np.empty((5, 2)), np.empty(5)
    for k in range(len(x0)):
        got = fn(x0[k, 0], x0[k, 1], a[k], b[k], on[k], 5, an, bn)
        # exact: the same candidates in the same order, the same IEEE operations
        assert (got[0], got[1], got[2]) == (x[k, 0], x[k, 1], bool(feasible[k])), k


def lab_situations(rng: np.random.Generator, count: int, n: int) -> tuple[np.ndarray, ...]:
    """Crowded lab teams near a wall, moving, with inputs at the speed limit."""
    cfg = load_config(LAB)
    pos = rng.uniform([-2.0, -2.5], [-1.0, -1.5], size=(count, n, 2))
    vel = rng.normal(scale=0.05, size=(count, n, 2))
    u = rng.normal(size=(count, n, 2))
    u *= cfg.defender.u_max / np.linalg.norm(u, axis=-1, keepdims=True)
    return pos, vel, u


def test_the_scalar_filter_is_the_array_filter() -> None:
    cfg = load_config(LAB)
    rules = barrier_rules(cfg, "defender")
    assert rules is not None and rules.wall_gap > 0
    packed = pack_barrier(rules)
    pos, vel, u = lab_situations(np.random.default_rng(3), 300, 5)
    ref, changed = filter_team(pos, vel, u, cfg.defender.u_max, rules)
    assert 0 < changed.sum() < changed.size  # it acted, and not everywhere
    fn = compiled.python_form(filter_row_scalar)
    fs, fon = np.empty((9, 6)), np.zeros(9, dtype=bool)
    for k in range(len(pos)):
        got = u[k].copy()
        for i in range(5):
            assert fn(i, pos[k], vel[k], got, cfg.defender.u_max, packed, fs, fon) == changed[k, i]
        np.testing.assert_array_equal(got, ref[k])  # exact: the same arithmetic in the same order


@pytest.mark.parametrize("avoids", ["walls", "bodies"])
def test_the_scalar_attacker_filter_is_the_array_filter(avoids: str) -> None:
    cfg = load_config(LAB, overrides=[f"defence.attacker_filter={avoids}"])
    rules = barrier_rules(cfg, "attacker")
    assert rules is not None and (rules.pair_distance > 0) == (avoids == "bodies")
    packed = pack_barrier(rules)
    rng = np.random.default_rng(4)
    dpos, dvel, du = lab_situations(rng, 300, 4)
    ap = dpos[:, 0] + rng.normal(scale=0.3, size=(300, 2))
    av = rng.normal(scale=0.08, size=(300, 2))
    ua = rng.normal(size=(300, 2))
    ref, changed = filter_attacker(ap, av, ua, cfg.attacker.u_max, dpos, dvel, du, rules)
    assert 0 < changed.sum() < changed.size
    fn = compiled.python_form(filter_attacker_scalar)
    fs, fon = np.empty((8, 6)), np.zeros(8, dtype=bool)
    for k in range(300):
        got = fn(ap[k, 0], ap[k, 1], av[k, 0], av[k, 1], ua[k, 0], ua[k, 1], cfg.attacker.u_max, dpos[k],
                 dvel[k], du[k], packed, fs, fon)
        assert got == (ref[k, 0], ref[k, 1]), k  # exact


def test_the_filter_keeps_every_condition_it_states() -> None:
    """After the filter, each robot's own half of each pair's condition and each wall's condition hold,
    wherever its gaps are open (then input 0 meets every condition; from an overlap the filter does its
    best within the input bound)."""
    cfg = load_config(LAB)
    rules = barrier_rules(cfg, "defender")
    assert rules is not None
    pos, vel, u = lab_situations(np.random.default_rng(5), 500, 6)
    out, _ = filter_team(pos, vel, u, cfg.defender.u_max, rules)
    d = pos[:, :, None] - pos[:, None]
    dist2 = np.sum(d * d, axis=-1)
    h = dist2 - rules.pair_distance**2
    dv = vel[:, :, None] - vel[:, None]
    lhs = 2 * np.einsum("bijk,bik->bij", d, out)
    near = (dist2 < rules.sense_range**2) & ~np.eye(6, dtype=bool)
    gaps = np.stack([pos[..., 0] + rules.half_x, rules.half_x - pos[..., 0], pos[..., 1] + rules.half_y,
                     rules.half_y - pos[..., 1]], axis=-1) - rules.wall_gap
    open_ = np.all((h >= 0) | ~near, axis=-1) & np.all(gaps >= 0, axis=-1)  # [500, 6]
    assert 100 < open_.sum() < open_.size
    # 1e-12 x |a|: the solver's feasibility tolerance on a unit normal, times the normal's length
    rhs = -0.5 * (2 * np.sum(dv * dv, axis=-1) + rules.gain * h) - 1e-12 * np.sqrt(4 * dist2)
    assert np.all((lhs >= rhs) | ~near | ~open_[:, :, None])
    inward = np.stack([out[..., 0], -out[..., 0], out[..., 1], -out[..., 1]], axis=-1)
    near_wall = gaps < rules.sense_range
    assert np.all((inward >= -rules.gain * gaps - 1e-12) | ~near_wall | ~open_[..., None])
    assert np.any(~np.all(out == u, axis=-1) & open_)  # and it did change open rows' commands
    assert np.linalg.norm(out, axis=-1).max() <= cfg.defender.u_max * (1 + 1e-12)  # within the bound


def drive(cfg_rules: BarrierRules, pos: np.ndarray, target: np.ndarray, steps: int, drag: float, u_max: float,
          dt: float) -> np.ndarray:
    """Bodies at ``pos [n, 2]`` each driven at full input toward its ``target``, through the filter, with the
    simulator's exact dynamics; returns the positions of every step ``[steps + 1, n, 2]``."""
    vel = np.zeros_like(pos)
    out = [pos]
    for _ in range(steps):
        to = target - pos
        u = u_max * to / np.maximum(np.linalg.norm(to, axis=-1, keepdims=True), 1e-9)
        u, _ = filter_team(pos, vel, u, u_max, cfg_rules)
        pos, vel = integrate(pos, vel, u, drag, dt)
        out.append(pos)
    return np.array(out)


def test_two_defenders_driven_head_on_stop_apart() -> None:
    cfg = load_config(LAB)
    rules = barrier_rules(cfg, "defender")
    assert rules is not None
    b, d = cfg.bodies, cfg.defender
    pos = np.array([[-0.6, 0.0], [0.6, 0.0]])
    path = drive(rules, pos, pos[::-1].copy(), 600, d.drag, d.u_max, cfg.world.dt)  # 40 s
    gap = np.linalg.norm(path[:, 0] - path[:, 1], axis=-1)
    # never closer than contact plus the margin, but for what holding the input over a step costs the
    # continuous-time barrier (1e-6 m: measured ~2e-9 m here)
    assert gap.min() >= 2 * b.defender_radius + b.margin - HELD_STEP_TOL
    assert gap[-1] < 0.6  # they did come close: the filter stopped them, not a timid command
    assert np.linalg.norm(path[-1] - path[-2], axis=-1).max() < 1e-4  # and they stand (< 1.5 mm/s)


def test_a_crowd_driven_through_one_point_and_into_a_wall_never_touches() -> None:
    cfg = load_config(LAB)
    rules = barrier_rules(cfg, "defender")
    assert rules is not None
    b, d = cfg.bodies, cfg.defender
    angles = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    pos = np.stack([np.cos(angles), np.sin(angles)], axis=-1) * 0.8 + [0.0, -1.2]
    target = np.tile([[0.0, -3.0]], (6, 1))  # beyond the wall at y = -2.5
    path = drive(rules, pos, target, 900, d.drag, d.u_max, cfg.world.dt)
    sep = np.linalg.norm(path[:, :, None] - path[:, None], axis=-1) + np.eye(6) * 1e9
    assert sep.min() >= 2 * b.defender_radius + b.margin - HELD_STEP_TOL
    wall = cfg.world.field_y / 2 - np.abs(path[..., 1])
    assert wall.min() >= b.defender_radius + b.margin - HELD_STEP_TOL
    assert wall[-1].min() < 0.3  # the first of them did reach the wall


def test_a_condition_of_unknown_place_leaves_no_safe_command_in_both_forms() -> None:
    x0 = np.array([[0.3, 0.0], [0.3, 0.0], [np.nan, 0.0]])
    a = np.array([[[1.0, 0.0], [-1.0, 0.0]], [[np.nan, 0.0], [-1.0, 0.0]], [[1.0, 0.0], [-1.0, 0.0]]])
    b = np.array([[np.nan, -1.0], [0.0, -1.0], [0.0, -1.0]])
    on = np.ones((3, 2), dtype=bool)
    x, feasible = project(x0, a, b, on)
    assert not feasible.any() and np.all(x == 0.0)  # exact: the stop
    fn = compiled.python_form(project_scalar)
    for k in range(3):
        got = fn(x0[k, 0], x0[k, 1], a[k], b[k], on[k], 2, np.empty((2, 2)), np.empty(2))
        assert got == (0.0, 0.0, False), k
    x, feasible = project(np.array([0.3, 0.1]), np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=bool))
    assert feasible and np.all(x == [0.3, 0.1])  # nothing to meet


def test_an_attacker_that_dodges_keeps_off_a_defender_it_chases() -> None:
    """The attacker's filter takes the whole of each pair's condition, with the defenders' own drag: one
    chasing a defender that flees never touches it (the term of the drags' difference matters here)."""
    cfg = load_config(LAB, overrides=["defence.attacker_filter=bodies", "world.walls=false"])
    rules = barrier_rules(cfg, "attacker")
    assert rules is not None and rules.drag_gap == cfg.defender.drag - cfg.attacker.drag != 0.0
    d, a, dt = cfg.defender, cfg.attacker, cfg.world.dt
    ap, av = np.array([0.0, 0.0]), np.zeros(2)
    dp, dv = np.array([[0.4, 0.0]]), np.zeros((1, 2))
    gaps = []
    for k in range(600):  # 40 s
        ud = np.array([[d.u_max * (1.0 if (k // 45) % 2 == 0 else -0.3), 0.0]])  # flees, then turns back
        ua = a.u_max * (dp[0] - ap) / np.linalg.norm(dp[0] - ap)  # straight at it
        ua, _ = filter_attacker(ap, av, ua, a.u_max, dp, dv, ud, rules)
        ap, av = integrate(ap, av, ua, a.drag, dt)
        dp, dv = integrate(dp, dv, ud, d.drag, dt)
        gaps.append(float(np.linalg.norm(dp[0] - ap)) - rules.pair_distance)
    # within a millimetre of contact, never more (measured: 0.16 mm, what holding the input over a step
    # costs when the defender reverses at full input; without the drags' term: 1.1 cm into it); the
    # capture, at contact plus 0.04 m, comes long before
    assert min(gaps) >= -1e-3
    assert min(gaps) < 0.05  # it did close in


def test_a_sensing_range_too_short_to_brake_in_is_refused() -> None:
    with pytest.raises(ValueError, match=r"sense_range: 0\.3 m is too short for two defenders"):
        load_config(LAB, overrides=["defence.sense_range=0.3"])
    load_config(LAB, overrides=["defence.sense_range=0.6"])  # 1 x (0.36 - 0.053) >= 2 x 0.6 x 0.2
