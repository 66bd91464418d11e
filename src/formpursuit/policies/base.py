"""The policy interface shared by the expert, the learned actor and the baselines.

A *shape* policy returns each defender's shape-parameter rate ``pi(theta_i, s_a)`` (the simulator then adds
negotiation, integrates ``theta_i`` and tracks the formation).  A *direct* policy returns planar inputs and
bypasses the formation (direct pursuit).  Both see a batch of active episodes; ``episode`` names them so a
stateful policy (the PSO warm start) can keep per-episode memory while finished episodes drop out.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from formpursuit.world.dynamics import Array


@dataclass(frozen=True)
class Observation:
    """What the defenders know at one step, for ``B`` active episodes and ``n`` defenders."""

    theta: Array
    """Each defender's own shape estimate ``[B, n, 5]`` = [p_cx, p_cy, phi, zeta, beta]."""
    attacker: Array
    """Attacker state ``s_a = [p, v]`` ``[B, 4]`` [m, m/s; world frame]."""
    defender_pos: Array
    """Defender positions ``[B, n, 2]`` [m]."""
    defender_vel: Array
    """Defender velocities ``[B, n, 2]`` [m/s]."""
    episode: np.ndarray
    """Index of each active episode in the full batch ``[B]`` (int)."""
    step: int
    """Step counter of the batch (time = step * dt)."""
    n_team: int | None = None
    """Team size when ``theta`` holds only some deciders (a robot node passes its own estimate,
    ``[B, 1, 5]``); ``None`` means every defender of the team is in ``theta``."""

    @property
    def team_size(self) -> int:
        """The number of defenders in the formation ``F(theta, n)``."""
        return int(self.theta.shape[1]) if self.n_team is None else self.n_team


class PolicyAction(NamedTuple):
    theta_dot: Array | None
    """Shape rates ``[B, n, 5]`` (shape policies)."""
    u: Array | None
    """Planar inputs ``[B, n, 2]`` [m/s^2] (direct policies)."""


class Policy(abc.ABC):
    """Base class of every policy; subclasses implement :meth:`act`."""

    name: str = "policy"
    keeps_slots: bool = False
    """True for a policy whose formation is the whole point (a commanded shape): no defender of it takes
    the last line (:mod:`formpursuit.world.intercept`), whatever ``defence.last_line_s`` says."""

    def reset(self, batch: int, n: int, rng: np.random.Generator) -> None:  # noqa: B027 (optional hook)
        """Start a batch of ``batch`` episodes with ``n`` defenders (clears per-episode memory)."""

    def offer_attacker_model(self, model: Any) -> None:  # noqa: B027 (optional hook)
        """The attacker's strategy offers a model of itself for prediction
        (:class:`formpursuit.world.attacker.AttackerModel`); a policy that predicts the attacker may use it
        instead of its own model, the others ignore it."""

    def prepare(self) -> None:  # noqa: B027 (optional hook)
        """Do the start-up work now rather than in the first :meth:`act` (a robot node calls it before its
        first tick; the expert compiles its cost kernel here)."""

    @abc.abstractmethod
    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        """The action for every active episode and defender."""
