"""The commander's shape policy (``formpursuit.policies.commanded``): the latest command while fresh, zero
otherwise, the same for every defender of every episode of a batch."""

from __future__ import annotations

import numpy as np
import pytest

from formpursuit.policies.base import Observation
from formpursuit.policies.commanded import CommandedRatePolicy


def _obs(b: int, n: int) -> Observation:
    return Observation(theta=np.zeros((b, n, 5)), attacker=np.zeros((b, 4)), defender_pos=np.zeros((b, n, 2)),
                       defender_vel=np.zeros((b, n, 2)), episode=np.arange(b), step=0)


def _theta_dot(policy: CommandedRatePolicy, b: int, n: int) -> np.ndarray:
    action = policy.act(_obs(b, n), np.random.default_rng(0))
    assert action.u is None and action.theta_dot is not None
    return action.theta_dot


def test_fresh_command_is_every_defenders_action_and_a_stale_one_is_zero() -> None:
    policy = CommandedRatePolicy(timeout_s=1.0)
    assert np.array_equal(policy.refresh(0.0), np.zeros(5))  # nothing heard yet
    rates = [0.1, -0.2, 0.3, 0.05, -0.4]
    policy.receive(10.0, rates)
    assert np.array_equal(policy.refresh(10.0), rates)
    assert np.array_equal(policy.refresh(11.0), rates)  # exactly timeout_s old: still fresh
    theta_dot = _theta_dot(policy, 3, 4)
    assert theta_dot.shape == (3, 4, 5) and np.array_equal(theta_dot, np.broadcast_to(rates, (3, 4, 5)))
    theta_dot[0, 0, 0] = 99.0  # the action is a copy: writing to it changes no later action
    assert _theta_dot(policy, 1, 1)[0, 0, 0] == 0.1
    assert np.array_equal(policy.refresh(11.0 + 1e-9), np.zeros(5))
    assert np.array_equal(_theta_dot(policy, 2, 2), np.zeros((2, 2, 5)))


def test_a_newer_command_replaces_the_old_one_and_rate_can_be_set() -> None:
    policy = CommandedRatePolicy()  # no timeout: a command holds until the next one
    policy.receive(0.0, np.ones(5))
    policy.receive(1.0, 2 * np.ones(5))
    assert np.array_equal(policy.refresh(1e6), 2 * np.ones(5))
    policy.rate = np.full(5, 3.0)
    assert np.array_equal(_theta_dot(policy, 1, 2), np.full((1, 2, 5), 3.0))
    with pytest.raises(ValueError):
        CommandedRatePolicy(timeout_s=0.0)
    with pytest.raises(ValueError):
        policy.receive(2.0, [1.0, 2.0])  # not five rates
