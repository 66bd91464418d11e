"""The contact stream (``std_msgs/String`` carrying JSON, ``/formpursuit/contacts``): what the simulator node
reports when a body is stopped against another body or a wall (``sim_bridge.contact``).

One message per event, ``begin`` (the first step in which the commanded motion would have taken the body
into the other, or an overlap was pushed apart) and ``end`` (the gap opened again).  Keys (schema
``formpursuit_contact_v1``):

| key | meaning |
| --- | --- |
| ``event`` | ``begin`` or ``end`` |
| ``stamp`` | time of the step [s; the simulator's stamps: simulation time with ``/clock``] |
| ``t_episode`` | episode time of the step [s] |
| ``robot`` | the robot |
| ``other`` | the other robot's name, or empty for a wall |
| ``wall`` | the wall (``-x``, ``+x``, ``-y``, ``+y``), or empty for a robot |
| ``kind`` | ``defender_defender``, ``wall`` or ``attacker`` (the summary's counts) |
| ``gap_m`` | gap between the bodies (or body and wall) after the step [m] |
| ``depth_m`` | the largest overlap the commanded motion would have made, over its steps so far [m] |
| ``overlap_m`` | the largest overlap pushed apart, over its steps so far [m] |
| ``duration_s``, ``steps`` | time and physics steps from its begin (at the begin: 0 and 1) |
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

from std_msgs.msg import String

from formpursuit.sim.separation import CONTACT_KINDS as KINDS
from formpursuit.sim.separation import WALLS
from formpursuit_msgs_py.decoding import DecodeError, DecodeReason
from formpursuit_msgs_py.json_payloads import _reject_constant

__all__ = [
    "CONTACT_SCHEMA",
    "ContactReport",
    "decode_contact",
    "encode_contact",
]

CONTACT_SCHEMA: Final = "formpursuit_contact_v1"
"""Value of the ``schema`` key; bump it whenever the keys change."""

EVENTS: Final = ("begin", "end")
_TEXT: Final = ("event", "robot", "other", "wall", "kind")
_NUMBERS: Final = ("stamp", "t_episode", "gap_m", "depth_m", "overlap_m", "duration_s")
_KEYS: Final = frozenset({"schema", *_TEXT, *_NUMBERS, "steps"})


@dataclass(frozen=True)
class ContactReport:
    """One contact event (module doc); exactly one of ``other`` and ``wall`` is set."""

    event: str
    stamp: float
    t_episode: float
    robot: str
    other: str
    wall: str
    kind: str
    gap_m: float
    depth_m: float
    overlap_m: float
    duration_s: float
    steps: int

    def __post_init__(self) -> None:
        if self.event not in EVENTS:
            raise ValueError(f"event must be one of {EVENTS}, got {self.event!r}")
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if not self.robot or bool(self.other) == bool(self.wall):
            raise ValueError("a contact has a robot and either another robot or a wall")
        if self.wall and (self.wall not in WALLS or self.kind != "wall"):
            raise ValueError(f"wall must be one of {WALLS} with kind 'wall', got {self.wall!r}, "
                             f"{self.kind!r}")
        for key in _NUMBERS:
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"{key} must be a finite number, got {value!r}")
        if min(self.depth_m, self.overlap_m, self.duration_s, self.stamp) < 0:
            raise ValueError("stamp, depth_m, overlap_m and duration_s must be >= 0")
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {self.steps!r}")

    @property
    def touching(self) -> str:
        """What the robot touched: the other robot's name or ``wall <side>``."""
        return self.other or f"wall {self.wall}"


def encode_contact(report: ContactReport) -> String:
    """``ContactReport`` -> ``std_msgs/String`` holding one JSON object with sorted keys (module doc)."""
    payload = {"schema": CONTACT_SCHEMA, **{k: getattr(report, k) for k in (*_TEXT, *_NUMBERS, "steps")}}
    return String(data=json.dumps(payload, sort_keys=True, allow_nan=False))


def decode_contact(msg: String) -> ContactReport:
    """``std_msgs/String`` -> ``ContactReport``; ``DecodeError`` with reason ``JSON`` (not a JSON object,
    NaN or infinity in it) or ``SCHEMA`` (wrong schema, keys or values)."""
    try:
        payload = json.loads(msg.data, parse_constant=_reject_constant)
    except (ValueError, RecursionError) as exc:
        raise DecodeError(DecodeReason.JSON, f"invalid contact JSON: {exc}") from None
    if not isinstance(payload, Mapping):
        raise DecodeError(DecodeReason.JSON, "contact JSON is not an object")
    if payload.get("schema") != CONTACT_SCHEMA:
        raise DecodeError(DecodeReason.SCHEMA,
                          f"expected schema {CONTACT_SCHEMA!r}, got {payload.get('schema')!r}")
    if set(payload) != _KEYS:
        missing, unknown = sorted(_KEYS - set(payload)), sorted(set(payload) - _KEYS)
        raise DecodeError(DecodeReason.SCHEMA, f"missing keys {missing}, unknown keys {unknown}")
    if not all(isinstance(payload[k], str) for k in _TEXT):
        raise DecodeError(DecodeReason.SCHEMA, f"{', '.join(_TEXT)} must be strings")
    try:
        return ContactReport(**{k: payload[k] for k in _KEYS if k != "schema"})
    except ValueError as exc:
        raise DecodeError(DecodeReason.SCHEMA, str(exc)) from None
