"""The shape-estimate stream (``std_msgs/Float64MultiArray``, ``/<robot>/shape_estimate``): each defender's
broadcast of its own estimate ``theta_i`` and position, layout version 1 or signed version 2."""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable, Collection, Iterable
from dataclasses import dataclass
from enum import IntEnum
from typing import Final

import numpy as np
import numpy.typing as npt
from std_msgs.msg import Float64MultiArray

from formpursuit.security.auth import MAC_BYTES, Drop, Signer, Verifier
from formpursuit_msgs_py.clock import _INT32_MAX
from formpursuit_msgs_py.decoding import (
    DecodeError,
    DecodeReason,
    FloatArray,
    LoggerLike,
    SafeDecoder,
    _as_finite_vector,
    _as_int,
    _check_layout,
    _layout,
    _message_vector,
    _stamp,
)

__all__ = [
    "MAX_SENDER_ID",
    "SHAPE_KIND",
    "SHAPE_LAYOUT_LABEL",
    "SHAPE_LAYOUT_VERSION",
    "SHAPE_MESSAGE_LENGTH",
    "SHAPE_V2_LABEL",
    "SHAPE_V2_LENGTH",
    "SHAPE_V2_VERSION",
    "ShapeEstimate",
    "ShapeEstimateFilter",
    "ShapeIndex",
    "SignedShape",
    "decode_shape_any",
    "decode_shape_estimate",
    "encode_shape_estimate",
    "encode_shape_estimate_v2",
]

MAX_SENDER_ID: Final = _INT32_MAX
"""Largest sender id the shape-estimate layout accepts (ids are non-negative integers stored as float64)."""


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
