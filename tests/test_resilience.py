"""The batched simulator's fault experiments (config section ``resilience``): a misbehaving authenticated
defender, W-MSR trimming, and a defender that dies with the others re-forming with n - 1 slots."""

from __future__ import annotations

import numpy as np
import pytest

from formpursuit.policies.adversary import adversarial_estimate
from formpursuit.policies.registry import make_policy
from formpursuit.robot.trust import PeerBounds
from formpursuit.settings.config import ConfigError, load_config
from formpursuit.sim.batched import Outcome, run_batch

EPISODES = 60


SLOTS_ONLY = ["defence.last_line_s=0"]
"""The fault tests judge eq. 3 and its trimming: the formation alone, without the last line (which covers
for a broken formation: ``test_the_last_line_covers_for_a_lying_teammate``)."""


def _success(overrides: list[str], episodes: int = EPISODES, n: int = 6) -> float:
    cfg = load_config(overrides=[*SLOTS_ONLY, *overrides])
    res = run_batch(cfg, make_policy("schedule", cfg), n, seed=11, episodes=episodes, kernel="numpy")
    return float(np.mean(res.outcome == Outcome.CAPTURE))


def test_the_lie_is_possible_so_bounds_alone_cannot_stop_it() -> None:
    cfg = load_config()
    rng = np.random.default_rng(0)
    bounds = PeerBounds.from_config(cfg)
    for a in rng.uniform(-15, 15, size=(50, 2)):
        assert bounds.check([0.0, 0.0], adversarial_estimate(a, cfg)) is None


def test_one_adversarial_defender_breaks_eq3_and_trimming_restores_capture() -> None:
    honest = _success([])
    broken = _success(["resilience.rogue=2"])
    trimmed = _success(["resilience.rogue=2", "resilience.trim_f=1"])
    print(f"schedule, {EPISODES} episodes: honest {honest:.3f}, one liar {broken:.3f}, "
          f"liar with F=1 {trimmed:.3f}")
    assert broken < 0.5 * honest  # the fault is real
    assert trimmed >= honest - 0.05


def test_the_last_line_covers_for_a_lying_teammate() -> None:
    """With the last line on (the default), plain eq. 3 with a liar still loses episodes, but fewer: the
    defender nearest the attacker's run meets it whatever the formation's shape."""
    cfg = load_config(overrides=["resilience.rogue=2"])
    assert cfg.defence.last_line_s > 0
    res = run_batch(cfg, make_policy("schedule", cfg), 6, seed=11, episodes=EPISODES, kernel="numpy")
    covered = float(np.mean(res.outcome == Outcome.CAPTURE))
    broken = _success(["resilience.rogue=2"])
    print(f"schedule with a liar, {EPISODES} episodes: slots only {broken:.3f}, "
          f"with the last line {covered:.3f}")
    assert covered >= broken + 0.3


def test_trim_f_one_keeps_an_honest_team_capturing() -> None:
    assert _success(["resilience.trim_f=1"]) >= _success([]) - 0.05


def test_an_honest_resilient_run_with_f0_is_the_plain_simulator() -> None:
    """The faulty path with nothing faulty (a dropout after the timeout) gives the plain step's numbers."""
    cfg = load_config(overrides=["world.timeout_s=20"])
    faulty = load_config(overrides=["world.timeout_s=20", "resilience.dropout=1",
                                    "resilience.dropout_time_s=1000"])
    a = run_batch(cfg, make_policy("schedule", cfg), 6, seed=3, episodes=8, kernel="numpy", record=True)
    b = run_batch(faulty, make_policy("schedule", faulty), 6, seed=3, episodes=8, kernel="numpy", record=True)
    assert a.trajectories is not None and b.trajectories is not None
    # exact: both paths make the same numpy calls on the same arrays (W-MSR with f = 0 forms eq. 3's products
    # and sum, the bound clips nothing of an honest team's term), so any CPU gives both the same numbers
    assert np.array_equal(a.outcome, b.outcome) and np.array_equal(a.end_step, b.end_step)
    assert np.array_equal(a.trajectories.defender_pos, b.trajectories.defender_pos)


def test_a_dead_defender_stops_and_the_rest_reform_to_n_minus_1_slots() -> None:
    cfg = load_config(overrides=["resilience.dropout=2", "resilience.dropout_time_s=1.0"])
    res = run_batch(cfg, make_policy("schedule", cfg), 6, seed=5, episodes=20, kernel="numpy", record=True)
    tr = res.trajectories
    assert tr is not None
    k = round(1.0 / cfg.world.dt)
    speed = np.linalg.norm(tr.defender_vel[:, k + 20:, 2], axis=-1)
    assert np.all(speed[res.end_step > k + 20] < 0.1 * cfg.defender.v_max)  # it coasted to rest
    assert np.mean(res.outcome == Outcome.CAPTURE) >= 0.9


@pytest.mark.parametrize("bad", ["resilience.trim_f=-1", "resilience.rogue=-2",
                                 "resilience.dropout_time_s=-1"])
def test_bad_resilience_settings_are_config_errors(bad: str) -> None:
    with pytest.raises(ConfigError):
        load_config(overrides=[bad])


def test_a_rogue_outside_the_team_is_an_error() -> None:
    cfg = load_config(overrides=["resilience.rogue=7"])
    with pytest.raises(ValueError, match="not a defender"):
        run_batch(cfg, make_policy("schedule", cfg), 6, seed=0, episodes=1, kernel="numpy")
