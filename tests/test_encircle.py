"""The ``encircle`` policy: the geometry it aims with, what it does against an attacker it must not chase,
its symmetry (the learning loop mirrors its samples), and that it holds where the schedule cannot."""

from __future__ import annotations

import numpy as np
import pytest

from formpursuit.learn.collect import mirror_samples
from formpursuit.policies.base import Observation
from formpursuit.policies.baselines import Encircle, EncircleParams, ShapeSchedule, arc_centre_offset
from formpursuit.policies.registry import make_policy
from formpursuit.settings.config import Config, load_config
from formpursuit.sim.batched import Outcome, run_batch
from formpursuit.world.formation import closed_ring_beta, formation


@pytest.fixture(scope="module")
def cfg() -> Config:
    return load_config(None, scenario="paper")


def _obs(theta: np.ndarray, s_a: np.ndarray) -> Observation:
    b, n = theta.shape[:2]
    return Observation(theta=theta, attacker=s_a, defender_pos=np.zeros((b, n, 2)),
                       defender_vel=np.zeros((b, n, 2)), episode=np.arange(b), step=0)


@pytest.mark.parametrize("n", [3, 4, 6, 10])
def test_the_arc_centre_offset_puts_every_slot_at_one_distance(n: int) -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        zeta = rng.uniform(0.3, 3.0)
        beta = -rng.uniform(0.3, 1.0) * abs(closed_ring_beta(n))
        phi = rng.uniform(-np.pi, np.pi)
        theta = np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), phi, zeta, beta])
        c = float(arc_centre_offset(np.array(zeta), np.array(beta), n, 1e9))
        centre = theta[:2] + c * np.array([np.cos(phi), np.sin(phi)])
        radii = np.linalg.norm(formation(theta, n) - centre, axis=-1)
        assert np.allclose(radii, radii[0], rtol=1e-9), radii
        assert np.isclose(radii[0], zeta / (2 * np.sin(abs(beta) / (n - 1) / 2)))
    assert float(arc_centre_offset(np.array(2.0), np.array(closed_ring_beta(n)), n, 1e9)) == pytest.approx(
        0.0, abs=1e-12)
    assert float(arc_centre_offset(np.array(2.0), np.array(0.0), n, 5.0)) == 5.0  # a line: the cap


def test_an_attacker_far_out_is_not_chased_beyond_the_leash(cfg: Config) -> None:
    p = EncircleParams()
    policy = Encircle(cfg, p)
    heading = np.array([0.6, -0.8])
    s_a = np.concatenate([40.0 * heading, 2.0 * heading])[None]  # 40 m out, moving away
    theta = np.zeros((1, 6, 5))
    theta[..., :2] = p.leash * heading
    theta[..., 2] = np.arctan2(heading[1], heading[0])
    theta[..., 3] = p.zeta_line
    theta[..., 4] = closed_ring_beta(6) * p.beta_open
    rates = policy.act(_obs(theta, s_a), np.random.default_rng(0)).theta_dot
    assert rates is not None
    assert np.allclose(rates[..., :2], 0.0, atol=1e-9)  # p_c holds at the leash
    theta[..., :2] = 0.5 * p.leash * heading  # short of the leash: it moves out toward the attacker
    rates = policy.act(_obs(theta, s_a), np.random.default_rng(0)).theta_dot
    assert rates is not None and np.all(rates[..., :2] @ heading > 0.5)


def test_mirrored_problems_get_mirrored_rates(cfg: Config) -> None:
    """The learning loop's mirror augmentation is sound for this teacher."""
    policy = Encircle(cfg)
    rng = np.random.default_rng(3)
    b, n = 64, 6
    theta = np.concatenate([rng.uniform(-8, 8, (b, n, 2)), rng.uniform(-np.pi, np.pi, (b, n, 1)),
                            rng.uniform(0.3, 3.0, (b, n, 1)), rng.uniform(-5.2, 0.0, (b, n, 1))], axis=-1)
    s_a = np.concatenate([rng.uniform(-14, 14, (b, 2)), rng.uniform(-2.5, 2.5, (b, 2))], axis=-1)
    rates = policy.act(_obs(theta, s_a), rng).theta_dot
    assert rates is not None
    for mx, my in ((True, False), (False, True), (True, True)):
        fx, fy = np.full(b * n, mx), np.full(b * n, my)
        th_m, sa_m, want = mirror_samples(theta.reshape(-1, 5), np.repeat(s_a, n, axis=0),
                                          rates.reshape(-1, 5), fx, fy)
        got = policy.act(_obs(th_m.reshape(b, n, 5), sa_m.reshape(b, n, 4)[:, 0]), rng).theta_dot
        assert got is not None and np.allclose(got.reshape(-1, 5), want, atol=1e-9)


def test_it_captures_the_attacker_the_schedule_only_herds(cfg: Config) -> None:
    """``avoid_all`` is pushed by the whole team: the schedule's line herds it away until the timeout,
    the cup lets it come in and closes around it."""
    c = load_config(None, scenario="avoid_all").replace(**{"world.timeout_s": "60"})
    encircle = run_batch(c, make_policy("encircle", c), 6, seed=11, episodes=24)
    schedule = run_batch(c, ShapeSchedule(c), 6, seed=11, episodes=24)
    assert (encircle.outcome == Outcome.CAPTURE).sum() >= 22
    assert (schedule.outcome == Outcome.CAPTURE).sum() <= 2
    assert (schedule.outcome == Outcome.TIMEOUT).sum() >= 20
