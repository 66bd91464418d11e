"""Stamps and the ``/clock`` stream (``rosgraph_msgs/Clock``): float seconds to and from
``builtin_interfaces/Time``."""

from __future__ import annotations

import math
from typing import Final

from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock

__all__ = [
    "decode_clock",
    "encode_clock",
    "seconds_to_time",
    "time_to_seconds",
]

_NS_PER_S: Final = 1_000_000_000


_INT32_MAX: Final = 2**31 - 1


def time_to_seconds(stamp: Time) -> float:
    """``builtin_interfaces/Time`` -> float seconds [s] (``sec + nanosec * 1e-9``)."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def seconds_to_time(seconds: float) -> Time:
    """Float seconds [s, >= 0] -> ``builtin_interfaces/Time``, rounded to the nearest nanosecond.

    Raises ``ValueError`` for negative, non-finite or out-of-range (beyond int32 seconds) values.
    """
    t = float(seconds)
    if not math.isfinite(t) or t < 0.0:
        raise ValueError(f"stamp must be finite and >= 0 s, got {seconds!r}")
    sec, nanosec = divmod(round(t * _NS_PER_S), _NS_PER_S)
    if sec > _INT32_MAX:
        raise ValueError(f"stamp {seconds!r} s does not fit builtin_interfaces/Time")
    return Time(sec=int(sec), nanosec=int(nanosec))


def encode_clock(seconds: float) -> Clock:
    """Simulation time [s] -> ``rosgraph_msgs/Clock`` for ``/clock``."""
    return Clock(clock=seconds_to_time(seconds))


def decode_clock(msg: Clock) -> float:
    """``rosgraph_msgs/Clock`` -> simulation time [s]."""
    return time_to_seconds(msg.clock)
