"""Health reports (``formpursuit.monitor.health.HealthReport``) to ``diagnostic_msgs/DiagnosticArray`` and
back.

One ``DiagnosticStatus`` per report: ``level`` the report's level (the same numbers), ``name``
(``formpursuit/<robot>/<role>``), ``message`` (why), ``hardware_id`` the robot's name and ``values`` its
key/value pairs (``formpursuit.monitor.health.KEYS``).  Decoding returns the reports and rejects a status
whose level is not one of the four.
"""

from __future__ import annotations

from collections.abc import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from formpursuit.monitor.health import HealthReport, Level
from formpursuit_msgs_py.clock import seconds_to_time
from formpursuit_msgs_py.decoding import DecodeError, DecodeReason

__all__ = ["decode_health", "encode_health"]


def encode_health(stamp: float, reports: Sequence[HealthReport], frame_id: str = "") -> DiagnosticArray:
    """``reports`` stamped ``stamp`` [s] as one ``DiagnosticArray``."""
    msg = DiagnosticArray()
    msg.header.stamp = seconds_to_time(stamp)
    msg.header.frame_id = frame_id
    for r in reports:
        status = DiagnosticStatus()
        status.level = bytes([int(r.level)])
        status.name = r.name
        status.message = r.message
        status.hardware_id = r.hardware_id
        status.values = [KeyValue(key=k, value=v) for k, v in r.values]
        msg.status.append(status)
    return msg


def _level(raw: object) -> Level:
    value = raw[0] if isinstance(raw, bytes | bytearray) and len(raw) == 1 else raw
    try:
        return Level(int(value))  # type: ignore[call-overload]
    except (TypeError, ValueError):
        raise DecodeError(DecodeReason.SCHEMA, f"diagnostic level {raw!r} is not 0..3") from None


def decode_health(msg: DiagnosticArray) -> list[HealthReport]:
    """Every status of ``msg`` as a ``HealthReport``; ``DecodeError`` (``SCHEMA``) for a bad level."""
    return [HealthReport(str(s.name), str(s.hardware_id), _level(s.level), str(s.message),
                         tuple((str(kv.key), str(kv.value)) for kv in s.values)) for s in msg.status]
