"""Authenticated messages: HMAC-SHA256 over a canonical byte string, a per-sender counter against
replay, a freshness window against old and future stamps, and the counters of what was dropped and why.

A message kind (``shape``, ``status``, ``estop``, ...) is authenticated as

    mac = HMAC-SHA256(key[sender], "formpursuit/<kind>/v<version>" 0x00 sender 0x00 counter stamp body)

(``counter`` as a little-endian uint64, ``stamp`` as a little-endian float64, ``body`` the kind's canonical
bytes), so a code made for one kind, version or sender never verifies for another.  A :class:`Verifier`
accepts a message only when, in this order: it carries a code; the claimed sender has a key here; the
code verifies; the counter is above the last one seen from that sender; and the stamp lies within
``[now - max_age, now + future_tolerance]`` of the receiver's clock.  A forged message therefore never
moves a counter; a genuine message with a future stamp is refused but its counter is recorded, so the
sender's next messages (higher counters, true stamps) pass: a future stamp cannot silence a sender.

:class:`TrustCounters` is the plain record a node reads for its diagnostics: drops by reason, accepted
messages and the measured clock offset (receiver's clock minus sender's stamp, which includes the
transport's delay) per sender.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import struct
import time
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum

from formpursuit.security.keys import KeyRing, check_name

MAC_BYTES = 32
COUNTER_MAX = 2**53
"""Counters travel as float64 in the array messages: integers are exact up to here."""

DEFAULT_FUTURE_TOLERANCE_S = 0.2
"""How far ahead of the receiver's clock a stamp may be [s] (clocks of one lab, one network)."""


class Drop(StrEnum):
    """Why a receiver dropped a message (the keys of :attr:`TrustCounters.dropped`; decoders' own
    reasons, such as ``length`` or ``non_finite``, are counted under their names too)."""

    UNSIGNED = "unsigned"
    UNKNOWN_KEY = "unknown_key"
    BAD_MAC = "bad_mac"
    REPLAY = "replay"
    FUTURE = "future"
    STALE = "stale"
    OLD_VERSION = "old_version"
    NOT_ALLOWED = "not_allowed"
    OUT_OF_BOUNDS = "out_of_bounds"
    MOCAP_MISMATCH = "mocap_mismatch"
    ERROR = "error"


def canonical(kind: str, version: int, sender: str, counter: int, stamp: float, body: bytes) -> bytes:
    """The bytes the code covers (module doc)."""
    return b"".join([f"formpursuit/{kind}/v{version}".encode(), b"\0", sender.encode(), b"\0",
                     struct.pack("<Qd", counter, stamp), body])


def mac_of(key: bytes, data: bytes) -> bytes:
    return hmac.new(key, data, hashlib.sha256).digest()


class MessageCounter:
    """A sender's counter: strictly increasing, and above any value an earlier run of the same sender
    used (it starts at the wall clock in microseconds and never goes below it), so a restarted robot is
    not taken for a replay.  A wall clock set back by more than the earlier run's messages would be."""

    def __init__(self, clock_us: float | None = None) -> None:
        self._clock = (lambda: time.time() * 1e6) if clock_us is None else (lambda: clock_us)
        self.value = 0

    def next(self) -> int:
        self.value = max(self.value + 1, int(self._clock()))
        if self.value >= COUNTER_MAX:
            raise OverflowError("message counter beyond 2**53")
        return self.value


@dataclass
class Signer:
    """Signs messages of one principal (``name``) with its key."""

    name: str
    key: bytes
    counter: MessageCounter = field(default_factory=MessageCounter)

    def __post_init__(self) -> None:
        check_name(self.name)

    def sign(self, kind: str, version: int, stamp: float, body: bytes) -> tuple[int, bytes]:
        """``(counter, mac)`` of a new message."""
        c = self.counter.next()
        return c, mac_of(self.key, canonical(kind, version, self.name, c, stamp, body))

    @classmethod
    def from_ring(cls, ring: KeyRing, name: str) -> Signer:
        key = ring.get(name)
        if key is None:
            raise ValueError(f"no key for {name!r} to sign with (have: {', '.join(ring) or 'none'})")
        return cls(name, key)


@dataclass
class TrustCounters:
    """What a receiver accepted and dropped (module doc); read it, do not write it outside this module.

    ``dropped``: reason -> count; ``dropped_by_sender``: (sender, reason) -> count (sender ``""`` when the
    message named none that could be read); ``accepted``: sender -> count; ``clock_offset``: sender ->
    the latest receiver-minus-stamp difference [s], ``clock_offset_max``: its largest magnitude seen.
    """

    dropped: Counter[str] = field(default_factory=Counter)
    dropped_by_sender: Counter[tuple[str, str]] = field(default_factory=Counter)
    accepted: Counter[str] = field(default_factory=Counter)
    clock_offset: dict[str, float] = field(default_factory=dict)
    clock_offset_max: dict[str, float] = field(default_factory=dict)

    def drop(self, reason: str, sender: str = "") -> str:
        self.dropped[str(reason)] += 1
        self.dropped_by_sender[(sender, str(reason))] += 1
        return str(reason)

    def accept(self, sender: str) -> None:
        self.accepted[sender] += 1

    def offset(self, sender: str, value: float) -> None:
        if math.isfinite(value):
            self.clock_offset[sender] = value
            if abs(value) > abs(self.clock_offset_max.get(sender, 0.0)):
                self.clock_offset_max[sender] = value

    def snapshot(self) -> dict[str, object]:
        """Plain data (JSON-able) of every counter."""
        return {"dropped": dict(self.dropped), "accepted": dict(self.accepted),
                "dropped_by_sender": {f"{s or '?'}/{r}": n for (s, r), n in self.dropped_by_sender.items()},
                "clock_offset_s": dict(self.clock_offset), "clock_offset_max_s": dict(self.clock_offset_max)}


@dataclass(frozen=True)
class Freshness:
    """The window a stamp must lie in: at most ``max_age`` [s] old, at most ``future_tolerance`` ahead."""

    max_age: float
    future_tolerance: float = DEFAULT_FUTURE_TOLERANCE_S

    def __post_init__(self) -> None:
        for name in ("max_age", "future_tolerance"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")

    def check(self, stamp: float, now: float) -> Drop | None:
        if not math.isfinite(stamp) or stamp - now > self.future_tolerance:
            return Drop.FUTURE
        if now - stamp > self.max_age:
            return Drop.STALE
        return None


class Verifier:
    """Accepts a message only if it verifies for its claimed sender and is fresh (module doc).

    Args:
        ring: the senders' keys; ``None``: no authentication (every message passes the code check and
            the counter check, freshness still applies).
        freshness: the stamp window.
        counters: where drops and offsets are counted (shared by the node's verifiers).
        allowed: the senders this stream takes (``None``: every key of ``ring``).
    """

    def __init__(self, ring: KeyRing | None, freshness: Freshness, counters: TrustCounters | None = None,
                 allowed: frozenset[str] | None = None) -> None:
        self.ring = ring
        self.freshness = freshness
        self.counters = counters if counters is not None else TrustCounters()
        self.allowed = allowed
        self.last_counter: dict[str, int] = {}

    @property
    def required(self) -> bool:
        return self.ring is not None

    def verify(self, kind: str, version: int, sender: str, counter: int, stamp: float, body: bytes,
               mac: bytes, now: float) -> Drop | None:
        """``None`` when the message is accepted (its counter is then recorded), else why it was dropped
        (counted)."""
        c = self.counters
        if self.allowed is not None and sender not in self.allowed:
            return Drop(c.drop(Drop.NOT_ALLOWED, sender))
        if self.ring is not None:
            if not any(mac):
                return Drop(c.drop(Drop.UNSIGNED, sender))
            key = self.ring.get(sender)
            if key is None:
                return Drop(c.drop(Drop.UNKNOWN_KEY, sender))
            if len(mac) != MAC_BYTES or not hmac.compare_digest(
                    mac, mac_of(key, canonical(kind, version, sender, counter, stamp, body))):
                return Drop(c.drop(Drop.BAD_MAC, sender))
        if self.ring is not None:
            if counter <= self.last_counter.get(sender, -1):
                return Drop(c.drop(Drop.REPLAY, sender))
            self.last_counter[sender] = counter  # genuine and new: later ones must be newer still
        c.offset(sender, now - stamp)  # of genuine new messages only (a replay's age is not an offset)
        stale = self.freshness.check(stamp, now)
        if stale is not None:
            return Drop(c.drop(stale, sender))
        c.accept(sender)
        return None


def counters_summary(counters: Mapping[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(counters.items())) or "none"


__all__ = ["COUNTER_MAX", "DEFAULT_FUTURE_TOLERANCE_S", "MAC_BYTES", "Drop", "Freshness", "MessageCounter",
           "Signer", "TrustCounters", "Verifier", "canonical", "counters_summary", "mac_of"]
