"""The PSO core, the particle initialisation of the paper, and the PSO-MPC expert policy."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from formpursuit.policies.base import Observation
from formpursuit.policies.cost import rollout_cost
from formpursuit.policies.expert import (
    ExpertPolicy,
    Rule,
    init_particles,
    init_rules,
    pso_minimize,
    shift_solution,
)
from formpursuit.settings.config import Config, load_config
from formpursuit.sim.batched import Outcome, episode_rngs, initial_state, run_batch
from formpursuit.world.attacker import AnalyticAttackerModel


@pytest.fixture(scope="module")
def cfg() -> Config:
    return load_config()


def observation(cfg: Config, n: int, batch: int, seed: int = 0) -> Observation:
    s = initial_state(cfg, n, episode_rngs(seed, batch))
    return Observation(
        theta=s.theta,
        attacker=np.concatenate([s.attacker_pos, s.attacker_vel], axis=-1),
        defender_pos=s.defender_pos,
        defender_vel=s.defender_vel,
        episode=np.arange(batch),
        step=0,
    )


# ------------------------------------------------------------------------------------------------ PSO core


def quadratic(target: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    def f(x: np.ndarray) -> np.ndarray:
        return ((x - target[..., None, :]) ** 2).sum(axis=-1)

    return f


def test_pso_finds_a_quadratic_minimum() -> None:
    rng = np.random.default_rng(0)
    lo, hi = -np.ones(4) * 2, np.ones(4) * 2
    target = np.array([[0.5, -1.0, 1.5, 0.0], [-1.9, 1.9, 0.1, -0.3], [0.0, 0.0, 0.0, 0.0]])
    res = pso_minimize(
        quadratic(target),
        lo,
        hi,
        rng,
        particles=20,
        batch_shape=(3,),
        iterations=150,
        c1=1.5,
        c2=1.5,
        inertia=0.6,
    )
    np.testing.assert_allclose(res.x, target, atol=1e-3)
    assert res.x.shape == (3, 4) and res.cost.shape == (3,)
    assert np.all(np.diff(res.history, axis=0) <= 0)  # the global best never gets worse
    assert res.history.shape == (151, 3)


def test_pso_paper_settings_improve_on_the_initial_best() -> None:
    rng = np.random.default_rng(1)
    lo, hi = -np.ones(10), np.ones(10)
    target = rng.uniform(-0.5, 0.5, (200, 10))
    res = pso_minimize(quadratic(target), lo, hi, rng, particles=5, batch_shape=(200,), iterations=5)
    assert np.all(res.history[-1] <= res.history[0])
    assert res.history[-1].mean() < res.history[0].mean()


def test_pso_respects_bounds() -> None:
    rng = np.random.default_rng(2)
    lo, hi = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.5, 3.0])
    seen: list[np.ndarray] = []
    target = np.array([5.0, -5.0, 2.5])  # outside the box in the first two coordinates

    def f(x: np.ndarray) -> np.ndarray:
        seen.append(x.copy())
        return ((x - target) ** 2).sum(axis=-1)

    x0 = rng.uniform(-10, 10, (8, 10, 3))  # even initial particles outside the box are clipped
    res = pso_minimize(
        f, lo, hi, rng, x0=x0, iterations=60, c1=1.5, c2=1.5, inertia=0.7, init_velocity_frac=1.0
    )
    xs = np.stack(seen)
    assert np.all(xs >= lo) and np.all(xs <= hi)
    np.testing.assert_allclose(res.x, np.tile([1.0, 0.0, 2.5], (8, 1)), atol=1e-3)


def test_pso_is_deterministic_under_a_seed() -> None:
    lo, hi = -np.ones(5), np.ones(5)
    target = np.full((4, 5), 0.3)
    runs = [
        pso_minimize(quadratic(target), lo, hi, np.random.default_rng(s), particles=5, batch_shape=(4,))
        for s in (7, 7, 8)
    ]
    np.testing.assert_array_equal(runs[0].x, runs[1].x)
    np.testing.assert_array_equal(runs[0].cost, runs[1].cost)
    assert not np.array_equal(runs[0].x, runs[2].x)


# ------------------------------------------------------------------------------------------------ init


def test_init_rules_follow_the_paper() -> None:
    A, P, G, U = Rule.ACTOR, Rule.PREVIOUS, Rule.GAUSSIAN, Rule.UNIFORM
    assert init_rules(5, True, True).tolist() == [A, P, G, U, U]  # P/2 - 1 = 1 Gaussian
    assert init_rules(10, True, True).tolist() == [A, P, G, G, G, G, U, U, U, U]
    assert init_rules(5, True, False).tolist() == [A, U, G, U, U]
    assert init_rules(5, False, True).tolist() == [P, U, U, U, U]
    assert init_rules(5, False, False).tolist() == [U] * 5
    assert init_rules(1, True, True).tolist() == [A]
    assert init_rules(2, True, True).tolist() == [A, P]


def test_init_particles_produce_the_promised_mix() -> None:
    rng = np.random.default_rng(3)
    a_max = np.array([1.6, 1.6, 1.5, 1.0, 2.0, 1.6, 1.6, 1.5, 1.0, 2.0])
    lo, hi = -a_max, a_max
    B, P = 4000, 10
    guess = np.tile(a_max * 0.1, (B, 1))
    previous = np.tile(-a_max * 0.3, (B, 1))
    x, rules = init_particles(rng, lo, hi, P, actor_guess=guess, previous=previous, sigma_frac=0.2)
    assert x.shape == (B, P, 10)
    np.testing.assert_array_equal(x[:, 0], guess)
    np.testing.assert_array_equal(x[:, 1], previous)
    gauss = x[:, rules == Rule.GAUSSIAN]  # [B, 4, 10]
    assert gauss.shape[1] == P // 2 - 1
    np.testing.assert_allclose(gauss.mean(axis=(0, 1)), guess[0], atol=0.02 * a_max.max())
    np.testing.assert_allclose(gauss.std(axis=(0, 1)), 0.2 * a_max, rtol=0.05)
    uni = x[:, rules == Rule.UNIFORM]
    np.testing.assert_allclose(uni.mean(axis=(0, 1)), 0.0, atol=0.03 * a_max.max())
    np.testing.assert_allclose(uni.std(axis=(0, 1)), 2 * a_max / np.sqrt(12), rtol=0.05)
    assert np.all(x >= lo) and np.all(x <= hi)


def test_init_particles_without_guess_and_with_a_mask() -> None:
    rng = np.random.default_rng(4)
    lo, hi = -np.ones(3), np.ones(3)
    previous = np.array([[0.5, 0.5, 0.5], [2.0, -2.0, 0.0]])  # the second is clipped to the box
    x, rules = init_particles(rng, lo, hi, 5, previous=previous)
    assert rules.tolist() == [Rule.PREVIOUS] + [Rule.UNIFORM] * 4
    np.testing.assert_array_equal(x[:, 0], [[0.5, 0.5, 0.5], [1.0, -1.0, 0.0]])
    x, _ = init_particles(rng, lo, hi, 5, previous=previous, previous_mask=np.array([True, False]))
    np.testing.assert_array_equal(x[0, 0], [0.5, 0.5, 0.5])
    assert not np.allclose(x[1, 0], [1.0, -1.0, 0.0])  # drawn uniformly instead
    x, rules = init_particles(rng, lo, hi, 6, batch_shape=(2, 3))
    assert x.shape == (2, 3, 6, 3) and np.all(rules == Rule.UNIFORM)


def test_shift_solution() -> None:
    prev = np.arange(3 * 2 * 5, dtype=float).reshape(3, 2, 5)
    shifted = shift_solution(prev)
    np.testing.assert_array_equal(shifted[:, 0], prev[:, 1])
    np.testing.assert_array_equal(shifted[:, 1], prev[:, 1])


# ------------------------------------------------------------------------------------------------ policy


def test_expert_returns_bounded_finite_rates(cfg: Config) -> None:
    n, B = 6, 7
    pol = ExpertPolicy(cfg)
    rng = np.random.default_rng(5)
    pol.reset(B, n, rng)
    act = pol.act(observation(cfg, n, B), rng)
    assert act.u is None and act.theta_dot is not None
    assert act.theta_dot.shape == (B, n, 5)
    assert np.all(np.isfinite(act.theta_dot))
    assert np.all(np.abs(act.theta_dot) <= np.asarray(cfg.rates.a_max) + 1e-12)
    assert pol.last_cost is not None and pol.last_cost.shape == (B, n)
    assert pol.valid.all() and pol.memory.shape == (B, n, cfg.expert.n_c, 5)


def test_expert_solution_is_the_best_particle(cfg: Config) -> None:
    pol = ExpertPolicy(cfg)
    obs = observation(cfg, 6, 3)
    s_a = np.broadcast_to(obs.attacker[:, None], (3, 6, 4))
    best, cost = pol.solve(obs.theta, s_a, 6, np.random.default_rng(6))
    assert best.shape == (3, 6, cfg.expert.n_c, 5) and cost.shape == (3, 6)
    expanded = best[..., np.minimum(np.arange(cfg.expert.n_p), cfg.expert.n_c - 1), :]
    np.testing.assert_allclose(rollout_cost(obs.theta, s_a, expanded, 6, None, cfg), cost, rtol=1e-12)
    # More search never does worse on average than the paper's 5 x 5.
    big = ExpertPolicy(cfg.replace(**{"expert.particles": "40", "expert.iterations": "20"}))
    _, cost_big = big.solve(obs.theta, s_a, 6, np.random.default_rng(6))
    assert cost_big.mean() < cost.mean()


def test_expert_warm_start_uses_the_shifted_previous_solution(cfg: Config) -> None:
    """With one particle and no iterations the decision is exactly the seed particle."""
    c = cfg.replace(**{"expert.particles": "1", "expert.iterations": "0"})
    n, B = 4, 3
    pol = ExpertPolicy(c)
    rng = np.random.default_rng(7)
    pol.reset(B, n, rng)
    obs = observation(c, n, B)
    first = pol.act(obs, rng).theta_dot
    assert first is not None
    sol = pol.memory.copy()
    second = pol.act(obs, rng).theta_dot
    np.testing.assert_array_equal(second, sol[:, :, 1])  # the second control step of the previous solution
    # Episode 1 finished: the batch holds episodes 0 and 2; each keeps its own memory.
    sub = Observation(
        theta=obs.theta[[0, 2]],
        attacker=obs.attacker[[0, 2]],
        defender_pos=obs.defender_pos[[0, 2]],
        defender_vel=obs.defender_vel[[0, 2]],
        episode=np.array([0, 2]),
        step=2,
    )
    held = pol.memory.copy()
    third = pol.act(sub, rng).theta_dot
    np.testing.assert_array_equal(third, held[[0, 2], :, 1])
    pol.reset(B, n, rng)
    assert not pol.valid.any()


def test_expert_seeds_from_the_actor_guess(cfg: Config) -> None:
    c = cfg.replace(**{"expert.particles": "1", "expert.iterations": "0"})
    a_max = np.asarray(c.rates.a_max)

    def actor(theta: np.ndarray, s_a: np.ndarray) -> np.ndarray:
        assert theta.shape[-1] == 5 and s_a.shape[-1] == 4
        out = np.zeros(theta.shape)
        out[..., 0] = 0.5
        out[..., 4] = 10.0  # beyond the bound: clipped
        return out

    pol = ExpertPolicy(c, guess_fn=actor)
    rng = np.random.default_rng(8)
    pol.reset(2, 6, rng)
    rates = pol.act(observation(c, 6, 2), rng).theta_dot
    expected = np.zeros(5)
    expected[0], expected[4] = 0.5, a_max[4]
    np.testing.assert_array_equal(rates, np.broadcast_to(expected, (2, 6, 5)))


def test_expert_with_a_pluggable_model_decides_the_same(cfg: Config) -> None:
    class Wrapped:
        def __init__(self, inner: AnalyticAttackerModel) -> None:
            self.inner = inner

        def predict(self, s_a: np.ndarray, s_d: np.ndarray) -> np.ndarray:
            return self.inner.predict(s_a, s_d)

    obs = observation(cfg, 6, 4)
    analytic = ExpertPolicy(cfg)
    generic = ExpertPolicy(cfg, model=Wrapped(AnalyticAttackerModel.from_config(cfg.attacker, cfg.world.dt)))
    for p in (analytic, generic):
        p.reset(4, 6, np.random.default_rng(0))
    a = analytic.act(obs, np.random.default_rng(9)).theta_dot
    b = generic.act(obs, np.random.default_rng(9)).theta_dot
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test_expert_decides_for_one_robot_of_a_team(cfg: Config) -> None:
    """A robot node passes only its own estimate (``n_team``): the team is still ``F(theta_i, n)``."""
    from formpursuit.robot.agent import DefenderAgent

    n = 6
    obs = observation(cfg, n, 1)
    pol = ExpertPolicy(cfg)
    agent = DefenderAgent(cfg, n, 2, pol, obs.theta[0, 2])
    rng = np.random.default_rng(10)
    agent.reset(rng)
    for _ in range(3):
        rate = agent.policy_rate(obs.defender_pos[0, 2], obs.defender_vel[0, 2], obs.attacker[0], rng)
        assert rate.shape == (5,) and np.all(np.isfinite(rate))
        assert np.all(np.abs(rate) <= np.asarray(cfg.rates.a_max))
    assert set(pol._rollouts) == {n} and pol.memory.shape[:2] == (1, 1) and pol.valid.all()


def test_expert_set_model_changes_the_prediction(cfg: Config) -> None:
    from formpursuit.world.attacker import AttackerParams

    obs = observation(cfg, 6, 3)
    s_a = np.broadcast_to(obs.attacker[:, None], (3, 6, 4))
    pol = ExpertPolicy(cfg)
    _, before = pol.solve(obs.theta, s_a, 6, np.random.default_rng(2))
    still = AnalyticAttackerModel(
        AttackerParams(0.0, 0.0, 1.0, 10.0), cfg.attacker.u_max, cfg.attacker.drag, cfg.world.dt
    )
    pol.set_model(still)  # an attacker that only drifts: other predictions, other costs
    _, after = pol.solve(obs.theta, s_a, 6, np.random.default_rng(2))
    assert pol.rollout(6).model is still
    assert not np.allclose(before, after)
    pol.set_model(None)
    _, again = pol.solve(obs.theta, s_a, 6, np.random.default_rng(2))
    np.testing.assert_allclose(again, before)


def test_expert_solve_in_chunks_equals_one_go(cfg: Config) -> None:
    obs = observation(cfg, 6, 5)
    s_a = np.broadcast_to(obs.attacker[:, None], (5, 6, 4))
    one = ExpertPolicy(cfg)
    small = ExpertPolicy(cfg)
    small.chunk = 7  # 30 decisions in 5 chunks: different random draws, same problem
    best1, cost1 = one.solve(obs.theta, s_a, 6, np.random.default_rng(1))
    best2, cost2 = small.solve(obs.theta, s_a, 6, np.random.default_rng(1))
    assert best1.shape == best2.shape and np.all(np.isfinite(cost2))
    np.testing.assert_allclose(cost1.mean(), cost2.mean(), rtol=0.2)


# ------------------------------------------------------------------------------------------------ end to end


@pytest.mark.parametrize(
    ("scenario", "min_capture", "max_mean_s"),
    [
        # Measured (seed 3, 12 episodes, timeout 40 s, the tuned weights of config/paper.yaml):
        # paper 11/12 captured, mean 9.4 s; arena 11/12, mean 8.5 s.  Margins: two episodes, ~50% time.
        ("paper", 0.75, 14.0),
        ("arena", 0.75, 14.0),
    ],
)
def test_expert_captures_end_to_end(scenario: str, min_capture: float, max_mean_s: float) -> None:
    cfg = load_config(scenario=scenario).replace(**{"world.timeout_s": "40"})
    res = run_batch(cfg, ExpertPolicy(cfg), n=6, seed=3, episodes=12)
    captured = res.outcome == Outcome.CAPTURE
    assert captured.mean() >= min_capture
    assert (res.end_step[captured] * cfg.world.dt).mean() <= max_mean_s
    assert np.all(res.outcome != Outcome.RUNNING)
