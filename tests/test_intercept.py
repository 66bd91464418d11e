"""The last line (``formpursuit.world.intercept``): who leaves its slot, for which point, and what it buys."""

from __future__ import annotations

import numpy as np
import pytest

from formpursuit.policies.commanded import CommandedRatePolicy
from formpursuit.policies.registry import make_policy
from formpursuit.robot.agent import DefenderAgent
from formpursuit.settings.config import Config, ConfigError, from_stored, load_config
from formpursuit.settings.units import scale_of, similarity_groups
from formpursuit.sim.batched import Outcome, run_batch
from formpursuit.world.control import comm_graph
from formpursuit.world.intercept import SAMPLES, last_line


def _line(cfg: Config, dp: list[list[float]], ap: list[float], adj: np.ndarray | None = None,
          horizon: float | None = None,
          slots: list[list[float]] | None = None) -> tuple[np.ndarray, np.ndarray]:
    w, d = cfg.world, cfg.defender
    p = np.array(dp, dtype=np.float64)
    heard = comm_graph(p, w.r_com) if adj is None else adj
    own = None if slots is None else np.array(slots)
    horizon = cfg.defence.last_line_s if horizon is None else horizon
    return last_line(p, np.array(ap, dtype=np.float64), heard, horizon,
                     w.rho_p, w.r_cap, cfg.attacker.v_max, d.v_max, own)


def test_a_defender_beside_the_run_holds_its_first_point_in_time(cfg: Config) -> None:
    """Attacker at (5, 0): its run ``q(t) = (5 - 2.5 t, 0)`` reaches the disk (2 m) after 1.2 s.  A defender
    at (3, 1.5) is in time once ``sqrt((2 - 2.5 t)^2 + 1.5^2) - 1 <= 2 t``: false at t = 0.387 (0.047 m
    late), true at 0.426, so it holds sample ``k = 11`` of 32 (``t = 1.2 * 11 / 31``)."""
    assert cfg.defence.last_line_s == 2.0 and SAMPLES == 32
    on, aim = _line(cfg, [[3.0, 1.5]], [5.0, 0.0])
    t = 1.2 * 11 / 31
    assert on.tolist() == [True]
    np.testing.assert_allclose(aim[0], [5.0 - 2.5 * t, 0.0], atol=1e-12)


def test_nobody_moves_while_the_run_is_longer_than_the_horizon(cfg: Config) -> None:
    team = [[3.0, 1.5], [0.0, 2.5]]  # 3.2 m apart: they hear each other
    on, _ = _line(cfg, team, [7.1, 0.0])  # (7.1 - 2) / 2.5 = 2.04 s > 2 s
    assert not on.any()
    on, _ = _line(cfg, team, [6.9, 0.0])  # 1.96 s
    assert on.tolist() == [True, False]
    assert _line(cfg, team, [3.5, -1.0])[0].any()  # 0.22 s from the disk, the run open: someone goes
    on, _ = _line(cfg, team, [3.5, -1.0], horizon=0.0)  # unless the rule is off
    assert not on.any()


def test_nobody_leaves_a_formation_that_already_stands_across_the_run(cfg: Config) -> None:
    ap = [6.0, 0.0]
    on, _ = _line(cfg, [[4.0, 0.8], [2.5, 3.0]], ap)  # the first is 0.8 m from the run: within r_cap
    assert on.tolist() == [False, False]
    deaf = np.zeros((2, 2), dtype=bool)
    on, _ = _line(cfg, [[4.0, 0.8], [2.5, 3.0]], ap, adj=deaf)  # the second cannot know it is covered
    assert on.tolist() == [False, True]


def test_a_robot_on_the_run_by_its_own_slot_stays_and_one_there_by_the_last_line_holds(cfg: Config) -> None:
    ap = [6.0, 0.0]
    on, _ = _line(cfg, [[4.0, 0.8]], ap, slots=[[4.0, 0.6]])  # its slot is across the run too
    assert on.tolist() == [False]
    on, aim = _line(cfg, [[4.0, 0.8]], ap, slots=[[1.0, 5.0]])  # it got there by the last line
    assert on.tolist() == [True] and abs(aim[0, 1]) < 1e-12  # it holds a point of the run


def test_of_neighbours_only_the_best_goes_and_out_of_range_both_go(cfg: Config) -> None:
    ap = [6.0, 0.0]
    near, far = [3.5, 1.3], [2.0, -2.2]  # 3.8 m apart: neighbours (r_com = 4 m); both off the run
    on, _ = _line(cfg, [far, near], ap)
    assert on.tolist() == [False, True]
    deaf = np.zeros((2, 2), dtype=bool)  # the same robots, out of each other's hearing
    on, _ = _line(cfg, [far, near], ap, adj=deaf)
    assert on.tolist() == [True, True]


def test_a_defender_in_time_for_no_point_aims_at_its_least_late_one(cfg: Config) -> None:
    ap = np.array([4.0, 0.0])  # 0.8 s from the disk
    behind = [9.0, 6.0]  # far behind the attacker: late for every point
    on, aim = _line(cfg, [behind], ap.tolist())
    assert on.tolist() == [True]  # alone, it still goes
    t = np.linspace(0.0, 1.0, SAMPLES) * 0.8
    q = ap[None] + np.array([-1.0, 0.0])[None] * (2.5 * t)[:, None]
    late = np.linalg.norm(q - behind, axis=-1) - 1.0 - 2.0 * t
    assert late.min() > 0
    np.testing.assert_allclose(aim[0], q[np.argmin(late)], atol=1e-12)
    on, _ = _line(cfg, [behind, [2.5, 2.5]], ap.tolist(), adj=np.ones((2, 2), dtype=bool))
    assert on.tolist() == [False, True]  # a neighbour in time ranks first


def test_the_choice_does_not_depend_on_the_robots_order(cfg: Config) -> None:
    """Robots rank each other without ids: permuting the team permutes the answer, ties included."""
    rng = np.random.default_rng(3)
    ties = 0
    for _ in range(50):
        n = int(rng.integers(2, 9))
        dp = rng.uniform(-6, 6, (n, 2))
        dp[1] = [dp[0, 0], -dp[0, 1]]  # a mirror pair about the run (the x axis): equal scores and leads
        if n > 3:
            dp[3] = dp[2]  # and two robots at one point: both go, or neither
        ap = np.array([rng.uniform(2.5, 6.5), 0.0])
        on, aim = _line(cfg, dp.tolist(), ap.tolist())
        perm = rng.permutation(n)
        on_p, aim_p = _line(cfg, dp[perm].tolist(), ap.tolist())
        assert on_p.tolist() == on[perm].tolist()
        np.testing.assert_array_equal(aim_p, aim[perm])  # exact: points of the run (from ap alone), by index
        ties += int(on[0] or on[1])
    assert ties >= 5  # the mirror pairs did decide some episodes


def test_a_commanded_team_keeps_its_slots(cfg: Config) -> None:
    """The shape-manipulation experiment shows the commanded shape: its robots never leave their slots."""
    s_a = [3.0, 0.0, -2.0, 0.0]  # 0.4 s from the disk
    plain = DefenderAgent(cfg, 1, 0, make_policy("schedule", cfg), [0.0, 0.0, 0.0, 1.5, 0.0])
    steered = DefenderAgent(cfg, 1, 0, CommandedRatePolicy(), [0.0, 0.0, 0.0, 1.5, 0.0])
    rng = np.random.default_rng(0)
    assert plain.tick([0.0, 3.0], [0.0, 0.0], s_a, [], cfg.world.dt, rng).last_line
    res = steered.tick([0.0, 3.0], [0.0, 0.0], s_a, [], cfg.world.dt, rng)
    assert not res.last_line


@pytest.mark.slow
def test_the_last_line_saves_the_close_spawn_and_costs_the_paper_nothing() -> None:
    """End to end in the batched simulator (seeded): the ``close`` spawn, where the team starts on the wrong
    side, loses fewer episodes with the last line; the paper's scenario loses none either way."""
    rates = {}
    for scenario in ("close", "paper"):
        for horizon in ("0", "2"):
            cfg = load_config(scenario=scenario, overrides=[f"defence.last_line_s={horizon}"])
            res = run_batch(cfg, make_policy("actor", cfg), 6, seed=5, episodes=300)
            rates[scenario, horizon] = float(np.mean(res.outcome == Outcome.CAPTURE))
    print(rates)
    assert rates["close", "2"] >= rates["close", "0"] + 0.04
    assert rates["paper", "2"] >= rates["paper", "0"] >= 0.99


def test_the_horizon_is_checked_and_old_records_keep_slots_only() -> None:
    with pytest.raises(ConfigError, match=r"defence\.last_line_s"):
        load_config(overrides=["defence.last_line_s=-1"])
    with pytest.raises(ConfigError, match=r"defender\.last_line_s: unknown key in --set \(it moved to "
                                          r"defence\.last_line_s\)"):
        load_config(overrides=["defender.last_line_s=1"])
    old = load_config().to_dict()
    del old["defence"]  # a checkpoint or trajectory file written before the last line
    assert from_stored(old).defence.last_line_s == 0.0
    old["defender"]["last_line_s"] = 1.5  # one written while the last line was a defender key
    assert from_stored(old).defence.last_line_s == 1.5


def test_the_lab_profiles_hold_the_same_horizon_in_their_own_time_unit() -> None:
    """Every profile's horizon is 4 of its time units ``r_cap / v_d``; it is a rule of the defence, not
    part of the world, so similarity ignores it (a run with it off is still the world a policy knows)."""
    for path in (None, "config/lab.yaml", "config/lab_burger.yaml"):
        cfg = load_config(path)
        assert cfg.defence.last_line_s / scale_of(cfg).time == pytest.approx(4.0)
    assert not any(key.startswith("defence.last_line_s") for key in similarity_groups(load_config()))
