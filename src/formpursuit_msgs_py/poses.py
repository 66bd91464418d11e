"""The mocap pose stream (``geometry_msgs/PoseStamped``, ``/vrpn_mocap/<robot>/pose``): planar poses."""

from __future__ import annotations

import math
from typing import NamedTuple

from geometry_msgs.msg import PoseStamped

from formpursuit_msgs_py.clock import seconds_to_time, time_to_seconds
from formpursuit_msgs_py.decoding import DecodeError, DecodeReason, _finite_scalar

__all__ = [
    "PlanarPose",
    "decode_pose",
    "encode_pose",
    "quaternion_from_yaw",
    "yaw_from_quaternion",
]

class PlanarPose(NamedTuple):
    """A planar pose decoded from a mocap ``PoseStamped``: ``stamp`` [s], ``x, y`` [m; world frame],
    ``yaw`` [rad, in (-pi, pi]; rotation about the world z axis, 0 along +x, counter-clockwise positive]."""

    stamp: float
    x: float
    y: float
    yaw: float


def quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of a rotation by ``yaw`` [rad] about the z axis."""
    half = 0.5 * _finite_scalar(yaw, "yaw")
    return 0.0, 0.0, math.sin(half), math.cos(half)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Heading [rad, in (-pi, pi]] of the quaternion ``(x, y, z, w)``: the z-axis angle of a z-y-x Euler
    decomposition. The quaternion need not be normalised (the scale cancels)."""
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def encode_pose(
    stamp: float, x: float, y: float, yaw: float, *, frame_id: str = "world", z: float = 0.0
) -> PoseStamped:
    """Planar pose -> ``geometry_msgs/PoseStamped`` as a mocap driver publishes it.

    Args:
        stamp: time of the measurement [s; ROS clock].
        x, y, z: position [m; in ``frame_id``].
        yaw: heading [rad; rotation about z].
        frame_id: the world (mocap) frame; vrpn_mocap's default is ``"world"``.

    Raises ``ValueError`` for non-finite values.
    """
    msg = PoseStamped()
    msg.header.stamp = seconds_to_time(stamp)
    msg.header.frame_id = frame_id
    msg.pose.position.x = _finite_scalar(x, "x")
    msg.pose.position.y = _finite_scalar(y, "y")
    msg.pose.position.z = _finite_scalar(z, "z")
    qx, qy, qz, qw = quaternion_from_yaw(yaw)
    msg.pose.orientation.x = qx
    msg.pose.orientation.y = qy
    msg.pose.orientation.z = qz
    msg.pose.orientation.w = qw
    return msg


def decode_pose(msg: PoseStamped, *, expected_frame_id: str | None = None) -> PlanarPose:
    """``geometry_msgs/PoseStamped`` -> ``PlanarPose`` (height and tilt are dropped).

    Args:
        msg: the received pose.
        expected_frame_id: if given, the frame the pose must be expressed in.

    Raises ``DecodeError`` with reason ``FRAME`` (wrong ``frame_id``), ``NON_FINITE`` (NaN or inf in position
    or orientation) or ``QUATERNION`` (orientation of (near) zero norm).
    """
    if expected_frame_id is not None and msg.header.frame_id != expected_frame_id:
        raise DecodeError(
            DecodeReason.FRAME, f"expected frame {expected_frame_id!r}, got {msg.header.frame_id!r}"
        )
    p, q = msg.pose.position, msg.pose.orientation
    values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in values):
        raise DecodeError(DecodeReason.NON_FINITE, f"non-finite pose {values}")
    if q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w < 1e-12:
        raise DecodeError(DecodeReason.QUATERNION, "orientation quaternion has zero norm")
    return PlanarPose(
        stamp=time_to_seconds(msg.header.stamp),
        x=float(p.x),
        y=float(p.y),
        yaw=yaw_from_quaternion(q.x, q.y, q.z, q.w),
    )
