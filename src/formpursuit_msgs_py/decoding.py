"""What the codec of every stream shares: decode errors, value checks, array layouts, never-crash decoding.

Nodes never read or fill message fields themselves: they call a stream module's ``encode_*`` before
publishing and its ``decode_*`` (or a ``SafeDecoder`` such as ``shapes.ShapeEstimateFilter``) in
subscription callbacks.  Encoders raise ``ValueError`` on bad input (a bug in the caller: never publish NaN
to a motor); decoders raise ``DecodeError`` on bad input (a bad message on the wire), and ``SafeDecoder``
turns that into a throttled warning and ``None``.

Units: metres, radians, seconds. Frames: poses and shape parameters in the world (mocap) frame; velocity
commands in the robot's body frame (``x`` forward, ``z`` up). Stamps are float seconds of the ROS clock that
the node follows (simulation time when ``use_sim_time`` is true).

No algorithm lives here (no velocity estimation, no clamping to robot limits, no filtering of neighbours).
The names with a leading underscore are for the stream modules of this package only.
"""

from __future__ import annotations

import math
import operator
import time
from collections import Counter
from collections.abc import Callable
from enum import StrEnum
from typing import TYPE_CHECKING, Generic, Protocol, SupportsIndex, TypeVar

import numpy as np
import numpy.typing as npt
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

if TYPE_CHECKING:  # an annotation only: decoding a pose or a command loads nothing of the signatures
    from formpursuit.security.auth import TrustCounters

__all__ = [
    "DecodeError",
    "DecodeReason",
    "FloatArray",
    "LoggerLike",
    "SafeDecoder",
    "ThrottledWarner",
]

FloatArray = npt.NDArray[np.float64]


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
