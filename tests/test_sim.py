"""Batched simulator: initial conditions, invariants, determinism and end-to-end outcomes."""

from __future__ import annotations

import numpy as np
import pytest

from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.policies.baselines import DirectPursuit, ShapeSchedule, StaticArc
from formpursuit.settings.config import Config
from formpursuit.sim.batched import Outcome, episode_rngs, initial_state, judge, run_batch, step


def test_initial_conditions_in_spawn_regions(cfg: Config) -> None:
    s = initial_state(cfg, 6, episode_rngs(0, 300))
    r = np.linalg.norm(s.defender_pos, axis=-1)
    assert r.min() >= cfg.defender.spawn_r_min - 1e-9 and r.max() <= cfg.defender.spawn_r_max + 1e-9
    a = np.abs(s.attacker_pos)
    hx, hy, m = cfg.world.field_x / 2, cfg.world.field_y / 2, cfg.attacker.spawn_margin
    assert np.all(a[:, 0] <= hx) and np.all(a[:, 1] <= hy)
    assert np.all((a[:, 0] >= hx - m) | (a[:, 1] >= hy - m))  # in the band along the edge
    assert np.all(s.outcome == Outcome.RUNNING)
    assert np.all(s.defender_vel == 0) and np.all(s.attacker_vel == 0)


def test_initial_conditions_do_not_depend_on_batch_split(cfg: Config) -> None:
    whole = initial_state(cfg, 6, episode_rngs(7, 10))
    tail = initial_state(cfg, 6, episode_rngs(7, 4, offset=6))
    np.testing.assert_array_equal(whole.attacker_pos[6:], tail.attacker_pos)
    np.testing.assert_array_equal(whole.theta[6:], tail.theta)


def test_slots_follow_spatial_order(cfg: Config) -> None:
    """Slots are assigned once by order along the initial line, so slot i starts nearest its reference."""
    s = initial_state(cfg.replace(**{"formation.init_noise": "[0, 0, 0, 0, 0]"}), 6, episode_rngs(3, 50))
    phi = s.theta[:, 0, 2]
    across = np.stack([-np.sin(phi), np.cos(phi)], axis=-1)
    proj = np.einsum("bnd,bd->bn", s.defender_pos, across)
    assert np.all(np.diff(proj, axis=-1) >= 0)


class Frozen(Policy):
    """Zero shape rate: the team holds its (negotiated) formation."""

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        return PolicyAction(theta_dot=np.zeros_like(obs.theta), u=None)


def test_speeds_bounded_and_finished_episodes_frozen(cfg: Config) -> None:
    c = cfg.replace(**{"world.timeout_s": "6"})
    state = initial_state(c, 6, episode_rngs(0, 64))
    rng = np.random.default_rng(0)
    pol = DirectPursuit(c)
    for _ in range(c.world.max_steps):
        prev = state
        state, _ = step(c, state, pol, rng)
        assert np.linalg.norm(state.defender_vel, axis=-1).max() <= c.defender.v_max + 1e-9
        assert np.linalg.norm(state.attacker_vel, axis=-1).max() <= c.attacker.v_max + 1e-9
        done = prev.outcome != Outcome.RUNNING
        np.testing.assert_array_equal(state.attacker_pos[done], prev.attacker_pos[done])
        np.testing.assert_array_equal(state.end_step[done], prev.end_step[done])
    assert not state.active.any()
    assert set(np.unique(state.outcome)) <= {0, 1, 2}


def test_outcomes_match_geometry(cfg: Config) -> None:
    c = cfg.replace(**{"world.timeout_s": "30"})
    res = run_batch(c, ShapeSchedule(c), 6, seed=11, episodes=24, record=True)
    tr = res.trajectories
    assert tr is not None
    for b in range(24):
        k = int(res.end_step[b])
        d = np.linalg.norm(tr.defender_pos[b, k] - tr.attacker_pos[b, k], axis=-1).min()
        ra = np.linalg.norm(tr.attacker_pos[b, k])
        if res.outcome[b] == Outcome.CAPTURE:
            assert d <= c.world.r_cap + 1e-5 and ra > c.world.rho_p - 1e-5
        elif res.outcome[b] == Outcome.BREACH:
            assert ra <= c.world.rho_p + 1e-5
        else:
            assert k == c.world.max_steps
        if k > 0:  # nothing ended earlier
            dd = np.linalg.norm(tr.defender_pos[b, :k] - tr.attacker_pos[b, :k, None], axis=-1).min(axis=-1)
            assert np.all((dd > c.world.r_cap) | (np.linalg.norm(tr.attacker_pos[b, :k], axis=-1) <= 2.0))


def test_same_seed_same_result(cfg: Config) -> None:
    c = cfg.replace(**{"world.timeout_s": "20"})
    a = run_batch(c, ShapeSchedule(c), 6, seed=5, episodes=16)
    b = run_batch(c, ShapeSchedule(c), 6, seed=5, episodes=16)
    np.testing.assert_array_equal(a.outcome, b.outcome)
    np.testing.assert_array_equal(a.end_step, b.end_step)
    d = run_batch(c, ShapeSchedule(c), 6, seed=6, episodes=16)
    assert not np.array_equal(a.end_step, d.end_step)


def test_negotiation_reaches_consensus_while_holding(cfg: Config) -> None:
    """With a zero policy the estimates of a connected team converge (eq. 3 alone)."""
    c = cfg.replace(**{"world.timeout_s": "8", "attacker.k_ap": "0", "attacker.k_ad": "0"})
    res = run_batch(c, Frozen(), 6, seed=2, episodes=8, record=True)
    tr = res.trajectories
    assert tr is not None
    th = tr.theta[:, -1].astype(np.float64)
    spread = th.max(axis=1) - th.min(axis=1)
    assert np.all(spread[:, [0, 1, 3, 4]] < 0.05)


def test_walls_keep_everyone_in_the_field(cfg: Config) -> None:
    c = cfg.replace(**{"world.walls": "true", "world.timeout_s": "15", "attacker.k_ap": "5"})
    res = run_batch(c, DirectPursuit(c), 6, seed=1, episodes=16, record=True)
    tr = res.trajectories
    assert tr is not None
    assert np.abs(tr.attacker_pos[..., 0]).max() <= 10.0 + 1e-5
    assert np.abs(tr.attacker_pos[..., 1]).max() <= 15.0 + 1e-5
    assert np.abs(tr.defender_pos[..., 0]).max() <= 10.0 + 1e-5


@pytest.mark.parametrize("policy_cls", [ShapeSchedule])
def test_schedule_captures_in_seeded_scenarios(cfg: Config, policy_cls: type) -> None:
    c = cfg.replace(**{"world.timeout_s": "40"})
    res = run_batch(c, policy_cls(c), 6, seed=0, episodes=32)
    assert (res.outcome == Outcome.CAPTURE).mean() >= 0.75


def test_static_arc_blocks_without_capturing(cfg: Config) -> None:
    """The static guard keeps the attacker out in the paper scenario but rarely catches it."""
    c = cfg.replace(**{"world.timeout_s": "20"})
    res = run_batch(c, StaticArc(c), 6, seed=0, episodes=32)
    assert (res.outcome == Outcome.BREACH).mean() <= 0.1


def test_judge_capture_breach_and_running(cfg: Config) -> None:
    w = cfg.world  # r_cap 1 m, rho_p 2 m
    d = np.array([[5.0, 0.0], [0.0, 6.0]])
    assert judge(d, [5.0, 0.99], w) == Outcome.CAPTURE
    assert judge(d, [5.0, 1.01], w) == Outcome.RUNNING
    assert judge(d, [0.0, 1.99], w) == Outcome.BREACH
    # breach beats a capture at the same instant
    assert judge(np.array([[0.0, 1.5]]), [0.0, 1.9], w) == Outcome.BREACH
    # batched: [B, n, 2] and [B, 2] -> [B]
    out = judge(np.stack([d, d]), np.array([[5.0, 0.5], [9.0, 9.0]]), w)
    assert out.tolist() == [Outcome.CAPTURE, Outcome.RUNNING] and out.dtype == np.int64
