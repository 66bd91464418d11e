"""Codecs between plain numpy/python values and the standard ROS 2 messages of the wire contract.

Nodes never read or fill message fields themselves: they call ``encode_*`` before publishing and
``decode_*`` (or a ``SafeDecoder`` such as ``ShapeEstimateFilter``) in subscription callbacks. Encoders raise
``ValueError`` on bad input (a bug in the caller: never publish NaN to a motor); decoders raise
``DecodeError`` on bad input (a bad message on the wire), and the ``SafeDecoder`` classes turn that into a
throttled warning and ``None``.

Units: metres, radians, seconds. Frames: poses and shape parameters in the world (mocap) frame; velocity
commands in the robot's body frame (``x`` forward, ``z`` up). Stamps are float seconds of the ROS clock that
the node follows (simulation time when ``use_sim_time`` is true).

No algorithm lives here (no velocity estimation, no clamping to robot limits, no filtering of neighbours).
"""

from __future__ import annotations

import json
import math
import operator
import struct
import time
from collections import Counter
from collections.abc import Callable, Collection, Iterable, Mapping
from dataclasses import dataclass
from enum import IntEnum, StrEnum
from typing import Any, Final, Generic, Literal, NamedTuple, Protocol, SupportsIndex, TypeVar, overload

import numpy as np
import numpy.typing as npt
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout, String

from formpursuit.episode import EpisodeState, EstopAction  # the episode's words are the wire's
from formpursuit.security.auth import MAC_BYTES, Drop, Signer, TrustCounters, Verifier

__all__ = [
    "ESTOP_SCHEMA",
    "ESTOP_SIGNED_SCHEMA",
    "MAX_SENDER_ID",
    "SHAPE_LAYOUT_LABEL",
    "SHAPE_LAYOUT_VERSION",
    "SHAPE_MESSAGE_LENGTH",
    "SHAPE_RATE_LAYOUT_LABEL",
    "SHAPE_RATE_MESSAGE_LENGTH",
    "SHAPE_V2_LABEL",
    "SHAPE_V2_LENGTH",
    "SHAPE_V2_VERSION",
    "STATUS_SCHEMA",
    "STATUS_SCHEMA_V2",
    "DecodeError",
    "DecodeReason",
    "EpisodeState",
    "EpisodeStatus",
    "EstopAction",
    "EstopCommand",
    "LoggerLike",
    "PlanarPose",
    "SafeDecoder",
    "ShapeEstimate",
    "ShapeEstimateFilter",
    "ShapeIndex",
    "SignedShape",
    "SignedStatus",
    "ThrottledWarner",
    "UnicycleCommand",
    "command_stamp",
    "decode_clock",
    "decode_command",
    "decode_estop",
    "decode_pose",
    "decode_shape_any",
    "decode_shape_estimate",
    "decode_shape_rates",
    "decode_status",
    "decode_status_any",
    "encode_clock",
    "encode_command",
    "encode_estop",
    "encode_pose",
    "encode_shape_estimate",
    "encode_shape_estimate_v2",
    "encode_shape_rates",
    "encode_status",
    "encode_status_v2",
    "quaternion_from_yaw",
    "seconds_to_time",
    "sign_json_payload",
    "time_to_seconds",
    "verify_estop",
    "verify_json_payload",
    "yaw_from_quaternion",
]

FloatArray = npt.NDArray[np.float64]

_NS_PER_S: Final = 1_000_000_000
_INT32_MAX: Final = 2**31 - 1

MAX_SENDER_ID: Final = _INT32_MAX
"""Largest sender id the shape-estimate layout accepts (ids are non-negative integers stored as float64)."""


# ----------------------------------------------------------------------------------------------------
# Errors
# ----------------------------------------------------------------------------------------------------
class DecodeReason(StrEnum):
    """Why a decoder rejected a message (also the key under which warnings are throttled)."""

    LENGTH = "length"
    VERSION = "version"
    LAYOUT = "layout"
    NON_FINITE = "non_finite"
    SENDER_NOT_INTEGER = "sender_not_integer"
    SENDER_UNKNOWN = "sender_unknown"
    STAMP = "stamp"
    FRAME = "frame"
    QUATERNION = "quaternion"
    JSON = "json"
    SCHEMA = "schema"
    COUNTER = "counter"
    MAC_FORMAT = "mac_format"


class DecodeError(ValueError):
    """A message on the wire violates the contract; ``reason`` says how, ``detail`` is a short explanation."""

    def __init__(self, reason: DecodeReason, detail: str) -> None:
        super().__init__(f"{reason.value}: {detail}")
        self.reason: DecodeReason = reason
        self.detail: str = detail


# ----------------------------------------------------------------------------------------------------
# Stamps
# ----------------------------------------------------------------------------------------------------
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


# ----------------------------------------------------------------------------------------------------
# Helpers shared by the array codecs
# ----------------------------------------------------------------------------------------------------
def _as_finite_vector(value: npt.ArrayLike, size: int, name: str) -> FloatArray:
    arr = np.array(value, dtype=np.float64)  # a copy: callers may keep mutating their own array
    if arr.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _finite_scalar(value: float, name: str) -> float:
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def _stamp(value: float) -> float:
    """A message's stamp [s]: finite and >= 0, else ``ValueError``."""
    stamp = _finite_scalar(value, "stamp")
    if stamp < 0.0:
        raise ValueError(f"stamp must be >= 0 s, got {stamp}")
    return stamp


def _as_int(value: object, name: str) -> int:
    """``value`` as a Python int (ints and numpy integers; not bools, not floats), else ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, SupportsIndex):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return operator.index(value)


def _layout(label: str, size: int) -> MultiArrayLayout:
    return MultiArrayLayout(dim=[MultiArrayDimension(label=label, size=size, stride=size)], data_offset=0)


def _check_layout(msg: Float64MultiArray, label: str, size: int) -> None:
    """Accept an empty layout (a hand-published message) or exactly the documented one-dimension layout."""
    layout = msg.layout
    if layout.data_offset != 0:
        raise DecodeError(DecodeReason.LAYOUT, f"data_offset must be 0, got {layout.data_offset}")
    if len(layout.dim) == 0:
        return
    if len(layout.dim) != 1:
        raise DecodeError(DecodeReason.LAYOUT, f"expected 1 layout dimension, got {len(layout.dim)}")
    dim = layout.dim[0]
    if dim.label != label or dim.size != size:
        raise DecodeError(
            DecodeReason.LAYOUT,
            f"expected layout {label!r} of size {size}, got {dim.label!r} of size {dim.size}",
        )


def _message_vector(msg: Float64MultiArray, size: int) -> FloatArray:
    data = np.array(msg.data, dtype=np.float64)
    if data.shape != (size,):
        raise DecodeError(DecodeReason.LENGTH, f"expected {size} numbers, got {data.size}")
    return data


# ----------------------------------------------------------------------------------------------------
# Shape estimate (std_msgs/Float64MultiArray), layout version 1
# ----------------------------------------------------------------------------------------------------
SHAPE_LAYOUT_VERSION: Final = 1
"""Value of ``data[0]``; bump it (and the label) whenever the layout below changes."""

SHAPE_LAYOUT_LABEL: Final = "formpursuit_shape_v1"
"""``layout.dim[0].label`` of a shape-estimate message."""

SHAPE_MESSAGE_LENGTH: Final = 10
"""Number of float64 values in a shape-estimate message."""


class ShapeIndex(IntEnum):
    """Index of each value in a shape-estimate message (layout version 1).

    ``[layout_version, sender_id, stamp, pos_x, pos_y, p_cx, p_cy, phi, zeta, beta]``:
    ``stamp`` [s] is the sender's clock when it computed ``theta``; ``pos`` [m; world frame] is the sender's
    own position, so receivers can keep only senders within ``r_com``; ``theta = [p_c (m), phi (rad),
    zeta (m), beta (rad)]`` is the sender's shape estimate ``theta_i`` (centre, direction, spacing, opening
    angle).
    """

    VERSION = 0
    SENDER_ID = 1
    STAMP = 2
    POS_X = 3
    POS_Y = 4
    P_CX = 5
    P_CY = 6
    PHI = 7
    ZETA = 8
    BETA = 9


@dataclass(frozen=True, eq=False)
class ShapeEstimate:
    """One defender's broadcast shape estimate.

    Attributes:
        sender_id: the sender's defender id (non-negative integer).
        stamp: time at which the sender computed ``theta`` [s; ROS clock].
        position: the sender's position ``[x, y]`` [m; world frame], shape ``(2,)``, read-only.
        theta: the sender's shape estimate ``[p_cx, p_cy, phi, zeta, beta]`` [m, m, rad, m, rad], shape
            ``(5,)``, read-only.
    """

    sender_id: int
    stamp: float
    position: FloatArray
    theta: FloatArray

    def __post_init__(self) -> None:
        sender_id = _as_int(self.sender_id, "sender_id")
        if not 0 <= sender_id <= MAX_SENDER_ID:
            raise ValueError(f"sender_id must lie in [0, {MAX_SENDER_ID}], got {sender_id}")
        stamp = _stamp(self.stamp)
        object.__setattr__(self, "sender_id", sender_id)
        object.__setattr__(self, "stamp", stamp)
        object.__setattr__(self, "position", _as_finite_vector(self.position, 2, "position"))
        object.__setattr__(self, "theta", _as_finite_vector(self.theta, 5, "theta"))


def encode_shape_estimate(
    sender_id: int, stamp: float, position: npt.ArrayLike, theta: npt.ArrayLike
) -> Float64MultiArray:
    """Pack a shape estimate into ``std_msgs/Float64MultiArray`` (layout ``formpursuit_shape_v1``).

    Args:
        sender_id: the publishing defender's id (non-negative integer).
        stamp: time of the estimate [s; ROS clock].
        position: the sender's position ``(2,)`` [m; world frame].
        theta: the sender's shape estimate ``(5,)`` ``[p_cx, p_cy, phi, zeta, beta]`` [m, m, rad, m, rad].

    Raises ``ValueError`` for wrong shapes, non-finite values, or an invalid id.
    """
    est = ShapeEstimate(sender_id=sender_id, stamp=stamp, position=position, theta=theta)  # type: ignore[arg-type]
    values = np.empty(SHAPE_MESSAGE_LENGTH, dtype=np.float64)
    values[ShapeIndex.VERSION] = SHAPE_LAYOUT_VERSION
    values[ShapeIndex.SENDER_ID] = est.sender_id
    values[ShapeIndex.STAMP] = est.stamp
    values[ShapeIndex.POS_X : ShapeIndex.POS_Y + 1] = est.position
    values[ShapeIndex.P_CX : ShapeIndex.BETA + 1] = est.theta
    return Float64MultiArray(layout=_layout(SHAPE_LAYOUT_LABEL, SHAPE_MESSAGE_LENGTH), data=values.tolist())


def decode_shape_estimate(msg: Float64MultiArray, known_ids: Collection[int] | None = None) -> ShapeEstimate:
    """Unpack and validate a shape-estimate message.

    Args:
        msg: the received message.
        known_ids: the defender ids this receiver expects; ``None`` accepts any valid id.

    Raises ``DecodeError`` with reason ``LENGTH`` (not 10 values), ``VERSION`` (``data[0]`` is not 1),
    ``LAYOUT`` (a layout other than ``formpursuit_shape_v1``), ``NON_FINITE`` (NaN or inf anywhere),
    ``SENDER_NOT_INTEGER`` (id not an integer in ``[0, MAX_SENDER_ID]``), ``SENDER_UNKNOWN`` (id not in
    ``known_ids``) or ``STAMP`` (negative stamp).
    """
    data = _message_vector(msg, SHAPE_MESSAGE_LENGTH)
    version = data[ShapeIndex.VERSION]
    if version != SHAPE_LAYOUT_VERSION:
        raise DecodeError(
            DecodeReason.VERSION, f"expected layout version {SHAPE_LAYOUT_VERSION}, got {version}"
        )
    _check_layout(msg, SHAPE_LAYOUT_LABEL, SHAPE_MESSAGE_LENGTH)
    if not np.all(np.isfinite(data)):
        bad = [ShapeIndex(int(i)).name.lower() for i in np.flatnonzero(~np.isfinite(data))]
        raise DecodeError(DecodeReason.NON_FINITE, f"non-finite value in {', '.join(bad)}")
    raw_id = float(data[ShapeIndex.SENDER_ID])
    if not raw_id.is_integer() or not 0 <= raw_id <= MAX_SENDER_ID:
        raise DecodeError(DecodeReason.SENDER_NOT_INTEGER, f"sender id {raw_id!r} is not an integer >= 0")
    sender_id = int(raw_id)
    if known_ids is not None and sender_id not in known_ids:
        raise DecodeError(DecodeReason.SENDER_UNKNOWN, f"sender id {sender_id} is not a known defender")
    stamp = float(data[ShapeIndex.STAMP])
    if stamp < 0.0:
        raise DecodeError(DecodeReason.STAMP, f"stamp must be >= 0 s, got {stamp}")
    return ShapeEstimate(
        sender_id=sender_id,
        stamp=stamp,
        position=data[ShapeIndex.POS_X : ShapeIndex.POS_Y + 1],
        theta=data[ShapeIndex.P_CX : ShapeIndex.BETA + 1],
    )


# ----------------------------------------------------------------------------------------------------
# Shape-rate command (std_msgs/Float64MultiArray)
# ----------------------------------------------------------------------------------------------------
SHAPE_RATE_LAYOUT_LABEL: Final = "formpursuit_shape_rate_v1"
"""``layout.dim[0].label`` of a shape-rate command."""

SHAPE_RATE_MESSAGE_LENGTH: Final = 5
"""Number of float64 values in a shape-rate command."""


def encode_shape_rates(rates: npt.ArrayLike) -> Float64MultiArray:
    """Shape-rate command ``theta_dot`` ``(5,)`` ``[p_cx', p_cy', phi', zeta', beta']``
    [m/s, m/s, rad/s, m/s, rad/s] -> ``std_msgs/Float64MultiArray`` (layout ``formpursuit_shape_rate_v1``).

    Raises ``ValueError`` for a wrong shape or non-finite values.
    """
    values = _as_finite_vector(rates, SHAPE_RATE_MESSAGE_LENGTH, "rates")
    return Float64MultiArray(
        layout=_layout(SHAPE_RATE_LAYOUT_LABEL, SHAPE_RATE_MESSAGE_LENGTH), data=values.tolist()
    )


def decode_shape_rates(msg: Float64MultiArray) -> FloatArray:
    """Shape-rate command -> read-only ``(5,)`` array [m/s, m/s, rad/s, m/s, rad/s].

    Raises ``DecodeError`` (``LENGTH``, ``LAYOUT`` or ``NON_FINITE``). An empty layout is accepted.
    """
    data = _message_vector(msg, SHAPE_RATE_MESSAGE_LENGTH)
    _check_layout(msg, SHAPE_RATE_LAYOUT_LABEL, SHAPE_RATE_MESSAGE_LENGTH)
    if not np.all(np.isfinite(data)):
        raise DecodeError(DecodeReason.NON_FINITE, f"non-finite shape rate in {data.tolist()}")
    data.setflags(write=False)
    return data


# ----------------------------------------------------------------------------------------------------
# Pose (geometry_msgs/PoseStamped)
# ----------------------------------------------------------------------------------------------------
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


# ----------------------------------------------------------------------------------------------------
# Unicycle command (geometry_msgs/TwistStamped or Twist)
# ----------------------------------------------------------------------------------------------------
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


# ----------------------------------------------------------------------------------------------------
# Episode status (std_msgs/String carrying JSON)
# ----------------------------------------------------------------------------------------------------
STATUS_SCHEMA: Final = "formpursuit_status_v1"
"""Value of the ``schema`` key of a status message; bump it whenever the keys below change."""

_STATUS_KEYS: Final = frozenset({"schema", "state", "stamp", "episode", "capturer_id", "detail"})


@dataclass(frozen=True)
class EpisodeStatus:
    """Episode status as published on the status topic.

    Attributes:
        state: running or the outcome.
        stamp: time at which the state was reached [s; ROS clock].
        episode: episode counter of the publisher (>= 0).
        capturer_id: the capturing defender's id when ``state`` is ``CAPTURED``, else ``None``.
        detail: free text for humans (may be empty).
    """

    state: EpisodeState
    stamp: float
    episode: int = 0
    capturer_id: int | None = None
    detail: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "state", EpisodeState(self.state))
        stamp = _stamp(self.stamp)
        object.__setattr__(self, "stamp", stamp)
        if _as_int(self.episode, "episode") < 0:
            raise ValueError(f"episode must be >= 0, got {self.episode!r}")
        if self.capturer_id is not None and _as_int(self.capturer_id, "capturer_id") < 0:
            raise ValueError(f"capturer_id must be None or >= 0, got {self.capturer_id!r}")
        if not isinstance(self.detail, str):
            raise ValueError("detail must be a string")

    @property
    def finished(self) -> bool:
        """True once the episode has an outcome (any state but ``RUNNING``)."""
        return self.state is not EpisodeState.RUNNING


def encode_status(status: EpisodeStatus) -> String:
    """``EpisodeStatus`` -> ``std_msgs/String`` holding one JSON object with sorted keys ``capturer_id``,
    ``detail``, ``episode``, ``schema`` (``formpursuit_status_v1``), ``stamp`` [s] and ``state``."""
    payload = {
        "schema": STATUS_SCHEMA,
        "state": status.state.value,
        "stamp": status.stamp,
        "episode": status.episode,
        "capturer_id": status.capturer_id,
        "detail": status.detail,
    }
    return String(data=json.dumps(payload, sort_keys=True, allow_nan=False))


def _reject_constant(token: str) -> Any:
    raise ValueError(f"non-finite number {token}")


def decode_status(msg: String) -> EpisodeStatus:
    """``std_msgs/String`` -> ``EpisodeStatus``.

    Raises ``DecodeError`` with reason ``JSON`` (not a JSON object, or NaN/inf in it) or ``SCHEMA`` (wrong
    ``schema``, missing or unknown keys, wrong value types, unknown state).
    """
    try:
        payload = json.loads(msg.data, parse_constant=_reject_constant)
    except ValueError as exc:
        raise DecodeError(DecodeReason.JSON, f"invalid status JSON: {exc}") from exc
    if not isinstance(payload, Mapping):
        raise DecodeError(DecodeReason.JSON, "status JSON is not an object")
    if payload.get("schema") != STATUS_SCHEMA:
        raise DecodeError(
            DecodeReason.SCHEMA, f"expected schema {STATUS_SCHEMA!r}, got {payload.get('schema')!r}"
        )
    if set(payload) != _STATUS_KEYS:
        missing, unknown = sorted(_STATUS_KEYS - set(payload)), sorted(set(payload) - _STATUS_KEYS)
        raise DecodeError(DecodeReason.SCHEMA, f"missing keys {missing}, unknown keys {unknown}")
    stamp = payload["stamp"]
    if isinstance(stamp, bool) or not isinstance(stamp, int | float):
        raise DecodeError(DecodeReason.SCHEMA, f"stamp must be a number, got {stamp!r}")
    for key in ("episode", "capturer_id"):
        value = payload[key]
        if key == "capturer_id" and value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int):
            raise DecodeError(DecodeReason.SCHEMA, f"{key} must be an integer, got {value!r}")
    if not isinstance(payload["state"], str) or not isinstance(payload["detail"], str):
        raise DecodeError(DecodeReason.SCHEMA, "state and detail must be strings")
    try:
        return EpisodeStatus(
            state=EpisodeState(payload["state"]),
            stamp=float(stamp),
            episode=payload["episode"],
            capturer_id=payload["capturer_id"],
            detail=payload["detail"],
        )
    except ValueError as exc:
        raise DecodeError(DecodeReason.SCHEMA, str(exc)) from exc


# ----------------------------------------------------------------------------------------------------
# Emergency stop (std_msgs/String carrying JSON)
# ----------------------------------------------------------------------------------------------------
ESTOP_SCHEMA: Final = "formpursuit_estop_v1"
ESTOP_SIGNED_SCHEMA: Final = "formpursuit_estop_v2"
"""Version 1's keys plus ``principal``, ``counter`` and ``mac`` (hex): an e-stop signed with a team key."""
"""Value of the ``schema`` key of an e-stop message; bump it whenever the keys below change (an
authentication field, for one, makes ``formpursuit_estop_v2``)."""

_ESTOP_KEYS: Final = frozenset({"schema", "action", "robot", "stamp", "sender", "seq"})
_ESTOP_SIGNED_KEYS: Final = _ESTOP_KEYS | {"principal", "counter", "mac"}


@dataclass(frozen=True)
class EstopCommand:
    """An emergency-stop message, on the team-wide topic (``robot`` empty) or a robot's own.

    Attributes:
        action: ``stop`` (latch a stop) or ``release`` (clear this topic's stop).
        robot: the robot addressed (its own topic) or ``""`` (every robot: the team-wide topic).
        stamp: when it was sent [s; the sender's wall clock, for logs: the receiver does not judge it].
        sender: who sent it, for humans (``formpursuit-estop@host``, say).
        seq: the sender's counter (>= 0), for logs.
    """

    action: EstopAction
    robot: str = ""
    stamp: float = 0.0
    sender: str = ""
    seq: int = 0
    principal: str = ""
    """Signed messages (schema v2): the key's name (``""``: unsigned, schema v1)."""
    counter: int = 0
    """Signed messages: the principal's message counter (only increases)."""
    mac: bytes = b""
    """Signed messages: the code (:func:`verify_estop`)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "action", EstopAction(self.action))
        stamp = _stamp(self.stamp)
        object.__setattr__(self, "stamp", stamp)
        if _as_int(self.seq, "seq") < 0:
            raise ValueError(f"seq must be >= 0, got {self.seq!r}")
        if not isinstance(self.robot, str) or not isinstance(self.sender, str):
            raise ValueError("robot and sender must be strings")


def _signature(who: object, counter: object, mac_hex: object, who_key: str) -> tuple[str, int, bytes]:
    """A signed JSON message's ``(principal, counter, mac)``, checked (``DecodeError``: ``SCHEMA`` for a
    principal or mac that is not a string, ``COUNTER``, ``MAC_FORMAT`` for a mac that is not hex)."""
    if not isinstance(who, str) or not isinstance(mac_hex, str):
        raise DecodeError(DecodeReason.SCHEMA, f"{who_key} and mac must be strings")
    if isinstance(counter, bool) or not isinstance(counter, int) or not 0 <= counter < 2**64:
        raise DecodeError(DecodeReason.COUNTER, f"counter {counter!r} is not an integer in [0, 2**64)")
    try:
        return who, counter, bytes.fromhex(mac_hex)
    except ValueError:
        raise DecodeError(DecodeReason.MAC_FORMAT, "mac is not hex") from None


def _estop_body(cmd: EstopCommand) -> bytes:
    """The bytes an e-stop's code covers (with the kind, version, principal, counter and stamp)."""
    fields = {"action": cmd.action.value, "robot": cmd.robot, "stamp": cmd.stamp, "sender": cmd.sender,
              "seq": cmd.seq}
    return json.dumps(fields, sort_keys=True, allow_nan=False).encode()


def encode_estop(cmd: EstopCommand, signer: Signer | None = None) -> String:
    """``EstopCommand`` -> ``std_msgs/String`` holding one JSON object with sorted keys ``action``
    (``stop`` | ``release``), ``robot``, ``schema`` (``formpursuit_estop_v1``), ``sender``, ``seq`` and
    ``stamp`` [s]; with ``signer``, schema ``formpursuit_estop_v2`` adds ``principal`` (the key's name),
    ``counter`` and ``mac`` (hex of the code, :func:`verify_estop`)."""
    payload: dict[str, Any] = {"schema": ESTOP_SCHEMA, "action": cmd.action.value, "robot": cmd.robot,
                               "stamp": cmd.stamp, "sender": cmd.sender, "seq": cmd.seq}
    if signer is not None:
        counter, mac = signer.sign("estop", 2, cmd.stamp, _estop_body(cmd))
        payload.update(schema=ESTOP_SIGNED_SCHEMA, principal=signer.name, counter=counter, mac=mac.hex())
    return String(data=json.dumps(payload, sort_keys=True, allow_nan=False))


def verify_estop(cmd: EstopCommand, verifier: Verifier, now: float) -> Drop | None:
    """``None`` when ``cmd`` carries a valid code of an allowed principal and is fresh (stamp within the
    verifier's window of ``now``, the sender's wall clock against the receiver's), else why not (an unsigned
    message: ``unsigned``)."""
    return verifier.verify("estop", 2, cmd.principal, cmd.counter, cmd.stamp, _estop_body(cmd), cmd.mac, now)


def decode_estop(msg: String) -> EstopCommand:
    """``std_msgs/String`` -> ``EstopCommand``.

    Raises ``DecodeError`` with reason ``JSON`` (not a JSON object, NaN/inf in it) or ``SCHEMA`` (wrong
    ``schema``, missing or unknown keys, wrong types, unknown action).  A safety node treats any rejected
    message on an e-stop topic as a stop (``formpursuit_nodes.robot.safety_node``).
    """
    try:
        payload = json.loads(msg.data, parse_constant=_reject_constant)
    except ValueError as exc:
        raise DecodeError(DecodeReason.JSON, f"invalid e-stop JSON: {exc}") from exc
    if not isinstance(payload, Mapping):
        raise DecodeError(DecodeReason.JSON, "e-stop JSON is not an object")
    schema = payload.get("schema")
    if schema not in (ESTOP_SCHEMA, ESTOP_SIGNED_SCHEMA):
        raise DecodeError(DecodeReason.SCHEMA,
                          f"expected schema {ESTOP_SCHEMA!r} or {ESTOP_SIGNED_SCHEMA!r}, got {schema!r}")
    keys = _ESTOP_KEYS if schema == ESTOP_SCHEMA else _ESTOP_SIGNED_KEYS
    if set(payload) != keys:
        missing, unknown = sorted(keys - set(payload)), sorted(set(payload) - keys)
        raise DecodeError(DecodeReason.SCHEMA, f"missing keys {missing}, unknown keys {unknown}")
    signature: dict[str, Any] = {}
    if schema == ESTOP_SIGNED_SCHEMA:
        principal, counter, mac = _signature(payload["principal"], payload["counter"], payload["mac"],
                                             "principal")
        signature = {"principal": principal, "counter": counter, "mac": mac}
    stamp, seq = payload["stamp"], payload["seq"]
    if isinstance(stamp, bool) or not isinstance(stamp, int | float):
        raise DecodeError(DecodeReason.SCHEMA, f"stamp must be a number, got {stamp!r}")
    if isinstance(seq, bool) or not isinstance(seq, int):
        raise DecodeError(DecodeReason.SCHEMA, f"seq must be an integer, got {seq!r}")
    if not all(isinstance(payload[k], str) for k in ("action", "robot", "sender")):
        raise DecodeError(DecodeReason.SCHEMA, "action, robot and sender must be strings")
    try:
        return EstopCommand(action=EstopAction(payload["action"]), robot=payload["robot"], stamp=float(stamp),
                            sender=payload["sender"], seq=seq, **signature)
    except ValueError as exc:
        raise DecodeError(DecodeReason.SCHEMA, str(exc)) from exc


# ----------------------------------------------------------------------------------------------------
# Never-crash decoding for subscription callbacks
# ----------------------------------------------------------------------------------------------------
class LoggerLike(Protocol):
    """Anything with a ``warning(message)`` method: an rclpy node logger, a ``logging.Logger``, a fake."""

    def warning(self, message: str, /) -> object: ...


class ThrottledWarner:
    """Emit a warning at most once per ``period_s`` for each key; count what was suppressed in between.

    Args:
        logger: where warnings go (``logger.warning(text)``).
        period_s: minimum time between two warnings with the same key [s of ``clock``].
        clock: monotonic time source [s]; inject a fake one in tests. Wall (steady) time by default, so that
            throttling also works while simulated time is paused.
    """

    def __init__(
        self, logger: LoggerLike, period_s: float = 5.0, clock: Callable[[], float] = time.monotonic
    ) -> None:
        if not (math.isfinite(period_s) and period_s >= 0.0):
            raise ValueError(f"period_s must be finite and >= 0, got {period_s!r}")
        self._logger = logger
        self._period_s = float(period_s)
        self._clock = clock
        self._last_emitted: dict[str, float] = {}
        self._suppressed: Counter[str] = Counter()

    def warn(self, key: str, message: str) -> bool:
        """Warn with ``message`` unless ``key`` was warned about less than ``period_s`` ago.

        Returns True if the warning was emitted. An emitted warning mentions how many were suppressed.
        """
        now = self._clock()
        last = self._last_emitted.get(key)
        if last is not None and now - last < self._period_s:
            self._suppressed[key] += 1
            return False
        suppressed = self._suppressed.pop(key, 0)
        if suppressed and last is not None:
            message = f"{message} ({suppressed} more like this in the last {now - last:.1f} s)"
        self._last_emitted[key] = now
        self._logger.warning(message)
        return True


MsgT = TypeVar("MsgT")
ValueT = TypeVar("ValueT")


class SafeDecoder(Generic[MsgT, ValueT]):
    """Wrap a decoder for use in a subscription callback: ``DecodeError`` becomes ``None`` plus a warning
    throttled per ``DecodeReason`` (at most once per ``throttle_period_s``), so a bad message never crashes a
    node. Other exceptions are bugs and propagate.

    Args:
        decode: the decoder, e.g. ``decode_pose``.
        logger: where warnings go.
        what: name of the stream in warnings, e.g. the topic.
        throttle_period_s: minimum time between warnings with the same reason [s of ``clock``].
        clock: monotonic time source [s] (inject a fake one in tests).
    """

    def __init__(
        self,
        decode: Callable[[MsgT], ValueT],
        logger: LoggerLike,
        *,
        what: str = "message",
        throttle_period_s: float = 5.0,
        clock: Callable[[], float] = time.monotonic,
        counters: TrustCounters | None = None,
    ) -> None:
        self._decode = decode
        self._what = what
        self._warner = ThrottledWarner(logger, throttle_period_s, clock)
        self.counters = counters
        """Where rejections are counted too (``formpursuit.security.auth.TrustCounters``), if given."""
        self.accepted: int = 0
        """Number of messages decoded successfully."""
        self.rejected: Counter[DecodeReason] = Counter()
        """Number of rejected messages per reason."""

    def __call__(self, msg: MsgT) -> ValueT | None:
        """Decode ``msg``; on ``DecodeError`` warn (throttled) and return ``None``."""
        try:
            value = self._decode(msg)
        except DecodeError as exc:
            self.rejected[exc.reason] += 1
            if self.counters is not None:
                self.counters.drop(exc.reason.value)
            self._warner.warn(exc.reason.value, f"dropped {self._what}: {exc}")
            return None
        self.accepted += 1
        return value


class ShapeEstimateFilter(SafeDecoder[Float64MultiArray, ShapeEstimate]):
    """``SafeDecoder`` for shape estimates (layout version 1 or 2, the code unchecked) that only accepts
    senders in ``known_ids`` (``None``: any id)."""

    def __init__(
        self,
        logger: LoggerLike,
        known_ids: Iterable[int] | None = None,
        *,
        what: str = "shape estimate",
        throttle_period_s: float = 5.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.known_ids: frozenset[int] | None = None if known_ids is None else frozenset(known_ids)
        """The accepted sender ids (``None``: any valid id)."""
        super().__init__(
            self._decode_known, logger, what=what, throttle_period_s=throttle_period_s, clock=clock
        )

    def _decode_known(self, msg: Float64MultiArray) -> ShapeEstimate:
        # either layout (a display such as the live view reads what the team says; it checks no code)
        return decode_shape_any(msg, self.known_ids).estimate


# ----------------------------------------------------------------------------------------------------
# Authenticated team messages: shape estimate layout version 2, status schema version 2
# ----------------------------------------------------------------------------------------------------
SHAPE_V2_VERSION: Final = 2
SHAPE_V2_LABEL: Final = "formpursuit_shape_v2"
SHAPE_V2_LENGTH: Final = 19
"""``[2, sender_id, stamp, counter, x, y, p_cx, p_cy, phi, zeta, beta, mac_0 .. mac_7]``: version 1's values
plus the sender's message counter and its HMAC-SHA256 code as eight 32-bit words (all zero: unsigned)."""

_MAC_WORDS: Final = MAC_BYTES // 4
_V2_COUNTER: Final = 3
_V2_PAYLOAD: Final = slice(4, 11)
_V2_MAC: Final = slice(11, 19)
SHAPE_KIND: Final = "shape"
STATUS_KIND: Final = "status"
STATUS_SCHEMA_V2: Final = "formpursuit_status_v2"
_STATUS_V2_KEYS: Final = _STATUS_KEYS | {"sender", "counter", "mac"}


@dataclass(frozen=True, eq=False)
class SignedShape:
    """A decoded shape estimate of either layout: ``version`` 1 (no counter, no code) or 2."""

    estimate: ShapeEstimate
    version: int
    counter: int = 0
    mac: bytes = b""

    def verify(self, verifier: Verifier, sender_name: str, now: float) -> Drop | None:
        """:meth:`Verifier.verify` for this estimate under the principal ``sender_name``; a version-1
        estimate is dropped as ``old_version`` when the verifier requires codes (counted)."""
        if self.version != SHAPE_V2_VERSION:
            if verifier.required:
                return Drop(verifier.counters.drop(Drop.OLD_VERSION, sender_name))
            return verifier.verify(SHAPE_KIND, 1, sender_name, 0, self.estimate.stamp, b"", b"", now)
        return verifier.verify(SHAPE_KIND, SHAPE_V2_VERSION, sender_name, self.counter, self.estimate.stamp,
                               _shape_body(self.estimate), self.mac, now)


def _shape_body(est: ShapeEstimate) -> bytes:
    return struct.pack("<q7d", est.sender_id, *est.position.tolist(), *est.theta.tolist())


def encode_shape_estimate_v2(sender_id: int, stamp: float, position: npt.ArrayLike, theta: npt.ArrayLike,
                             signer: Signer | None = None) -> Float64MultiArray:
    """A shape estimate in layout version 2, signed by ``signer`` (``None``: unsigned, counter 0).
    Raises ``ValueError`` as :func:`encode_shape_estimate` does."""
    est = ShapeEstimate(sender_id=sender_id, stamp=stamp, position=position, theta=theta)  # type: ignore[arg-type]
    counter, mac = (0, bytes(MAC_BYTES)) if signer is None else signer.sign(
        SHAPE_KIND, SHAPE_V2_VERSION, est.stamp, _shape_body(est))
    words = struct.unpack(f">{_MAC_WORDS}I", mac)
    values = [float(SHAPE_V2_VERSION), float(est.sender_id), est.stamp, float(counter),
              *est.position.tolist(), *est.theta.tolist(), *(float(w) for w in words)]
    return Float64MultiArray(layout=_layout(SHAPE_V2_LABEL, SHAPE_V2_LENGTH), data=values)


def _integer_in(value: float, hi: float) -> bool:
    return math.isfinite(value) and value.is_integer() and 0 <= value < hi


def decode_shape_any(msg: Float64MultiArray, known_ids: Collection[int] | None = None) -> SignedShape:
    """A shape estimate of layout version 1 (:func:`decode_shape_estimate`) or 2.

    Version 2 raises ``DecodeError`` as version 1 does, and ``COUNTER`` (not an integer in ``[0, 2**53)``)
    or ``MAC_FORMAT`` (a code word that is not a 32-bit unsigned integer).  Never raises anything else
    for any message (wrong types inside ``data`` included).
    """
    try:
        data = np.array(msg.data, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise DecodeError(DecodeReason.LENGTH, f"data is not an array of numbers: {exc}") from None
    if data.size != SHAPE_V2_LENGTH or data[0] != SHAPE_V2_VERSION:
        return SignedShape(decode_shape_estimate(msg, known_ids), version=SHAPE_LAYOUT_VERSION)
    _check_layout(msg, SHAPE_V2_LABEL, SHAPE_V2_LENGTH)
    if not np.all(np.isfinite(data)):
        raise DecodeError(DecodeReason.NON_FINITE, "non-finite value in a version-2 shape estimate")
    raw_id = float(data[1])
    if not _integer_in(raw_id, MAX_SENDER_ID + 1):
        raise DecodeError(DecodeReason.SENDER_NOT_INTEGER, f"sender id {raw_id!r} is not an integer >= 0")
    sender_id = int(raw_id)
    if known_ids is not None and sender_id not in known_ids:
        raise DecodeError(DecodeReason.SENDER_UNKNOWN, f"sender id {sender_id} is not a known defender")
    stamp = float(data[2])
    if stamp < 0.0:
        raise DecodeError(DecodeReason.STAMP, f"stamp must be >= 0 s, got {stamp}")
    counter = float(data[_V2_COUNTER])
    if not _integer_in(counter, 2.0**53):
        raise DecodeError(DecodeReason.COUNTER, f"counter {counter!r} is not an integer in [0, 2**53)")
    words = data[_V2_MAC]
    if not all(_integer_in(float(w), 2.0**32) for w in words):
        raise DecodeError(DecodeReason.MAC_FORMAT, "code words must be integers in [0, 2**32)")
    payload = data[_V2_PAYLOAD]
    est = ShapeEstimate(sender_id=sender_id, stamp=stamp, position=payload[:2], theta=payload[2:])
    mac = struct.pack(f">{_MAC_WORDS}I", *(int(w) for w in words))
    return SignedShape(est, SHAPE_V2_VERSION, int(counter), mac)


@dataclass(frozen=True)
class SignedStatus:
    """A decoded status of schema version 1 (``sender`` empty, no code) or 2."""

    status: EpisodeStatus
    version: int
    sender: str = ""
    counter: int = 0
    mac: bytes = b""
    body: bytes = b""

    def verify(self, verifier: Verifier, now: float) -> Drop | None:
        """:meth:`Verifier.verify` of this status; version 1 is ``old_version`` when codes are required."""
        if self.version != 2:
            if verifier.required:
                return Drop(verifier.counters.drop(Drop.OLD_VERSION, self.sender))
            return None  # no authentication asked for: a status needs no freshness either (it is latched)
        return verifier.verify(STATUS_KIND, 2, self.sender, self.counter, self.status.stamp, self.body,
                               self.mac, now)


def _status_body(payload: Mapping[str, Any]) -> bytes:
    unsigned = {k: v for k, v in payload.items() if k != "mac"}
    return json.dumps(unsigned, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def sign_json_payload(kind: str, payload: dict[str, Any], sender: str, stamp: float,
                      signer: Signer | None) -> dict[str, Any]:
    """The hook for any JSON message of the team (the episode status here; an e-stop command next): adds
    ``sender``, ``counter`` and ``mac`` (hex of the code over the canonical JSON of every other key; empty
    when ``signer`` is ``None``) to a copy of ``payload``.  Check it with :func:`verify_json_payload`."""
    if signer is not None and signer.name != sender:
        raise ValueError(f"signer {signer.name!r} cannot sign for {sender!r}")
    out = {**payload, "sender": sender, "counter": 0}
    mac = b""
    if signer is not None:
        from formpursuit.security.auth import canonical, mac_of

        out["counter"] = signer.counter.next()
        mac = mac_of(signer.key, canonical(kind, 2, sender, out["counter"], stamp, _status_body(out)))
    out["mac"] = mac.hex()
    return out


def verify_json_payload(kind: str, payload: Mapping[str, Any], stamp: float, verifier: Verifier,
                        now: float) -> Drop | None:
    """:meth:`Verifier.verify` of a payload made by :func:`sign_json_payload` (``DecodeError`` when its
    ``sender``, ``counter`` or ``mac`` are malformed)."""
    sender, counter, mac = _signature(payload.get("sender"), payload.get("counter"), payload.get("mac"),
                                      "sender")
    try:
        body = _status_body(payload)
    except ValueError as exc:
        raise DecodeError(DecodeReason.SCHEMA, str(exc)) from None
    return verifier.verify(kind, 2, sender, counter, stamp, body, mac, now)


def encode_status_v2(status: EpisodeStatus, sender: str, signer: Signer | None = None) -> String:
    """``EpisodeStatus`` -> schema ``formpursuit_status_v2``: version 1's keys plus ``sender`` (the
    publishing principal, e.g. ``sim``), ``counter`` and ``mac`` (hex; empty: unsigned)."""
    if signer is not None and signer.name != sender:
        raise ValueError(f"signer {signer.name!r} cannot sign for {sender!r}")
    payload: dict[str, Any] = {
        "schema": STATUS_SCHEMA_V2, "state": status.state.value, "stamp": status.stamp,
        "episode": status.episode, "capturer_id": status.capturer_id, "detail": status.detail,
        "sender": sender, "counter": 0,
    }
    mac = b""
    if signer is not None:
        payload["counter"] = signer.counter.next()
        from formpursuit.security.auth import canonical, mac_of

        mac = mac_of(signer.key, canonical(STATUS_KIND, 2, sender, payload["counter"], status.stamp,
                                           _status_body(payload)))
    payload["mac"] = mac.hex()
    return String(data=json.dumps(payload, sort_keys=True, allow_nan=False))


def decode_status_any(msg: String) -> SignedStatus:
    """A status of schema version 1 (:func:`decode_status`) or 2; ``DecodeError`` for anything else."""
    text = msg.data
    if not isinstance(text, str):
        raise DecodeError(DecodeReason.JSON, "status data is not a string")
    try:
        payload = json.loads(text, parse_constant=_reject_constant)
    except (ValueError, RecursionError) as exc:
        raise DecodeError(DecodeReason.JSON, f"invalid status JSON: {exc}") from None
    if not isinstance(payload, dict) or payload.get("schema") != STATUS_SCHEMA_V2:
        return SignedStatus(decode_status(msg), version=1)
    if set(payload) != _STATUS_V2_KEYS:
        raise DecodeError(DecodeReason.SCHEMA, "a version-2 status has the wrong keys")
    sender, counter, mac = _signature(payload["sender"], payload["counter"], payload["mac"], "sender")
    if len(mac) not in (0, MAC_BYTES):
        raise DecodeError(DecodeReason.MAC_FORMAT, f"mac must be {MAC_BYTES} bytes or empty")
    v1 = {k: payload[k] for k in _STATUS_KEYS} | {"schema": STATUS_SCHEMA}
    status = decode_status(String(data=json.dumps(v1)))
    try:
        body = _status_body(payload)
    except ValueError as exc:  # an integer too large for canonical JSON, say
        raise DecodeError(DecodeReason.SCHEMA, str(exc)) from None
    return SignedStatus(status, 2, sender, counter, mac, body)
