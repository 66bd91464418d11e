"""The velocity command stream (``cmd_vel``: ``geometry_msgs/TwistStamped`` or ``Twist``): unicycle
commands ``(v, omega)`` in the robot's body frame."""

from __future__ import annotations

import math
from typing import Literal, NamedTuple, overload

from geometry_msgs.msg import Twist, TwistStamped

from formpursuit_msgs_py.clock import seconds_to_time, time_to_seconds
from formpursuit_msgs_py.decoding import DecodeError, DecodeReason, _finite_scalar

__all__ = [
    "UnicycleCommand",
    "command_stamp",
    "decode_command",
    "encode_command",
]

class UnicycleCommand(NamedTuple):
    """A unicycle command: forward speed ``v`` [m/s; body x] and turn rate ``omega`` [rad/s; about body z]."""

    v: float
    omega: float


@overload
def encode_command(
    v: float, omega: float, *, stamped: Literal[True] = ..., stamp: float = ..., frame_id: str = ...
) -> TwistStamped: ...


@overload
def encode_command(
    v: float, omega: float, *, stamped: Literal[False], stamp: float = ..., frame_id: str = ...
) -> Twist: ...


@overload
def encode_command(
    v: float, omega: float, *, stamped: bool, stamp: float = ..., frame_id: str = ...
) -> TwistStamped | Twist: ...


def encode_command(
    v: float, omega: float, *, stamped: bool = True, stamp: float = 0.0, frame_id: str = ""
) -> TwistStamped | Twist:
    """Unicycle command -> ``TwistStamped`` (``stamped=True``, TurtleBot3 on Jazzy) or ``Twist``.

    Only ``linear.x = v`` [m/s] and ``angular.z = omega`` [rad/s] are set. ``stamp`` [s] and ``frame_id``
    (the body frame, empty by default) fill the header of a ``TwistStamped`` and are ignored for ``Twist``.
    The caller clamps to the robot's limits; this only refuses non-finite values (``ValueError``).
    """
    twist = Twist()
    twist.linear.x = _finite_scalar(v, "v")
    twist.angular.z = _finite_scalar(omega, "omega")
    if not stamped:
        return twist
    msg = TwistStamped()
    msg.header.stamp = seconds_to_time(stamp)
    msg.header.frame_id = frame_id
    msg.twist = twist
    return msg


def decode_command(msg: TwistStamped | Twist) -> UnicycleCommand:
    """``TwistStamped`` or ``Twist`` -> ``UnicycleCommand(v, omega)``; the other components are ignored.

    Raises ``DecodeError`` (``NON_FINITE``) if ``linear.x`` or ``angular.z`` is NaN or inf.
    """
    twist = msg.twist if isinstance(msg, TwistStamped) else msg
    v, omega = float(twist.linear.x), float(twist.angular.z)
    if not (math.isfinite(v) and math.isfinite(omega)):
        raise DecodeError(DecodeReason.NON_FINITE, f"non-finite command v={v}, omega={omega}")
    return UnicycleCommand(v=v, omega=omega)


def command_stamp(msg: TwistStamped | Twist) -> float | None:
    """Header stamp [s] of a ``TwistStamped``; ``None`` for a ``Twist``, which carries no time."""
    return time_to_seconds(msg.header.stamp) if isinstance(msg, TwistStamped) else None
