"""The episode status stream (``std_msgs/String`` carrying JSON, ``/formpursuit/episode_status``): what the
simulator or the referee announces, schema version 1 or signed version 2.

``EpisodeState`` is the core's (``formpursuit.episode``): the episode's words are the wire's.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

from std_msgs.msg import String

from formpursuit.episode import EpisodeState
from formpursuit.security.auth import MAC_BYTES, Drop, Signer, Verifier
from formpursuit_msgs_py.decoding import DecodeError, DecodeReason, _as_int, _stamp
from formpursuit_msgs_py.json_payloads import _reject_constant, _signature, _status_body

__all__ = [
    "STATUS_KIND",
    "STATUS_SCHEMA",
    "STATUS_SCHEMA_V2",
    "EpisodeState",
    "EpisodeStatus",
    "SignedStatus",
    "decode_status",
    "decode_status_any",
    "encode_status",
    "encode_status_v2",
]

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


STATUS_KIND: Final = "status"


STATUS_SCHEMA_V2: Final = "formpursuit_status_v2"


_STATUS_V2_KEYS: Final = _STATUS_KEYS | {"sender", "counter", "mac"}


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
