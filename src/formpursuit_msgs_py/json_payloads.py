"""What the JSON streams (episode status, e-stop; ``std_msgs/String``) share: strict parsing (no NaN or
infinity), the checked signature fields, and the signing hook for any JSON message of the team."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

from formpursuit.security.auth import Drop, Signer, Verifier
from formpursuit_msgs_py.decoding import DecodeError, DecodeReason

__all__ = [
    "sign_json_payload",
    "verify_json_payload",
]

def _reject_constant(token: str) -> Any:
    raise ValueError(f"non-finite number {token}")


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
