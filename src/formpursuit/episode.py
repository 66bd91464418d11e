"""The episode's vocabulary: how a simulated episode ends, the states a referee announces, what an
emergency stop asks.

These are the words the wire carries (``formpursuit_msgs_py``: the episode status, the e-stop) and that the
simulator, the referee and the safety gate decide. They live below all of them and import nothing but
``enum``, so that decoding a message loads no simulator, policy or network (``tests/ros/test_import_cost.py``
holds what it loads).
"""

from __future__ import annotations

from enum import IntEnum, StrEnum

__all__ = ["EpisodeState", "EstopAction", "Outcome"]


class Outcome(IntEnum):
    """How an episode of the batched simulator ended (``RUNNING`` while it has not)."""

    TIMEOUT = 0
    CAPTURE = 1
    """A defender came within ``r_cap`` of the attacker."""
    BREACH = 2
    """The attacker entered the protected disk."""
    RUNNING = -1


class EpisodeState(StrEnum):
    """State of an episode as a referee announces it: running, or one of its outcomes."""

    RUNNING = "running"
    CAPTURED = "captured"
    """A defender came within ``r_cap`` of the attacker."""
    BREACHED = "breached"
    """The attacker entered the protected disk."""
    TIMEOUT = "timeout"
    ABORTED = "aborted"
    """Stopped from outside (operator, shutdown, failure of a node)."""


class EstopAction(StrEnum):
    """What an emergency-stop message asks (the wire's values, ``formpursuit_msgs_py.estop.encode_estop``)."""

    STOP = "stop"
    RELEASE = "release"
