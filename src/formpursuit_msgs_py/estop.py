"""The emergency-stop stream (``std_msgs/String`` carrying JSON, ``/estop`` and ``/<robot>/estop``):
unsigned (schema version 1) or signed with a team key (version 2).

``EstopAction`` is the core's (``formpursuit.episode``), as the episode's words are.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

from std_msgs.msg import String

from formpursuit.episode import EstopAction
from formpursuit.security.auth import Drop, Signer, Verifier
from formpursuit_msgs_py.decoding import DecodeError, DecodeReason, _as_int, _stamp
from formpursuit_msgs_py.json_payloads import _reject_constant, _signature

__all__ = [
    "ESTOP_SCHEMA",
    "ESTOP_SIGNED_SCHEMA",
    "EstopAction",
    "EstopCommand",
    "decode_estop",
    "encode_estop",
    "verify_estop",
]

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
