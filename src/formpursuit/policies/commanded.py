"""The shape policy of a team steered from outside: every defender's action is the latest rate command.

The paper's shape-manipulation experiment (Sec. V) has a central node send one shape-rate command
``theta_dot = [p_cx', p_cy', phi', zeta', beta']`` to the whole team; each defender uses it as its policy
output and still negotiates with its neighbours, clips and integrates as for any other shape policy (that
part is the agent's, ``formpursuit.robot.agent``).  What this policy adds is the command's life: the rate
it returns is the last one received, or zero once that one is older than ``timeout_s`` (a commander that
went silent must not leave the formation drifting).  Its team keeps its slots: no defender takes the last
line (``Policy.keeps_slots``).

Times are seconds on whatever clock the caller uses (a robot node: its ROS clock); nothing here reads a
clock itself, so the rule is the same in a test, a simulation and on a robot.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from formpursuit.policies.base import Observation, Policy, PolicyAction

__all__ = ["CommandedRatePolicy"]


class CommandedRatePolicy(Policy):
    """Shape policy whose action is the latest external rate command, the same for every defender.

    ``receive(t, rates)`` stores a command heard at ``t``; ``refresh(now)`` sets :attr:`rate` to it while
    it is at most ``timeout_s`` old and to zero otherwise (also before any command); :meth:`act` returns
    :attr:`rate` for every defender of the batch.  Setting :attr:`rate` directly is allowed too.
    """

    name = "commander"
    keeps_slots = True  # the shape-manipulation experiment shows the commanded shape, not an interception

    def __init__(self, timeout_s: float = math.inf) -> None:
        if not timeout_s > 0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
        self.timeout_s = float(timeout_s)
        self.rate = np.zeros(5)
        self._last: tuple[float, np.ndarray] | None = None  # (receive time [s], rates (5,))

    def receive(self, t: float, rates: ArrayLike) -> None:
        """A command ``rates`` ``(5,)`` heard at time ``t`` [s] (it replaces any earlier one)."""
        arr = np.array(rates, dtype=np.float64).reshape(5)
        self._last = (float(t), arr)

    def refresh(self, now: float) -> np.ndarray:
        """Set and return :attr:`rate` for time ``now`` [s]: the last command if fresh, else zero."""
        last = self._last
        fresh = last is not None and now - last[0] <= self.timeout_s
        self.rate = last[1] if fresh and last is not None else np.zeros(5)
        return self.rate

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        b, n = obs.theta.shape[:2]
        return PolicyAction(theta_dot=np.broadcast_to(self.rate, (b, n, 5)).copy(), u=None)
