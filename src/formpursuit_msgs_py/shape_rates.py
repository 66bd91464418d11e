"""The shape-rate command stream (``std_msgs/Float64MultiArray``): the shape commander's
``theta_dot`` to the whole team."""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt
from std_msgs.msg import Float64MultiArray

from formpursuit_msgs_py.decoding import (
    DecodeError,
    DecodeReason,
    FloatArray,
    _as_finite_vector,
    _check_layout,
    _layout,
    _message_vector,
)

__all__ = [
    "SHAPE_RATE_LAYOUT_LABEL",
    "SHAPE_RATE_MESSAGE_LENGTH",
    "decode_shape_rates",
    "encode_shape_rates",
]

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
