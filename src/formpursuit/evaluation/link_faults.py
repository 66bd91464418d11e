"""Network faults for the fault-injection relay (``formpursuit_nodes.station.relay_node``): the machine's
kernel has no netem, so a relay node between the real topics and the team's inputs applies them per
message.

One :class:`LinkFaults` per stream (topic) decides, for each message, at which times it is delivered:
never (lost), once, or twice (duplicated).  Loss is independent (``burst = 1``) or bursty: a
Gilbert-Elliott chain whose bad state loses every message and whose good state loses none, with the
stationary loss rate ``loss`` and mean burst length ``burst`` messages.  Each delivery is delayed by
``delay`` plus a uniform jitter in ``[-jitter, jitter]`` (never below zero), so messages closer than the
jitter swap places; ``reorder`` holds a message back by a further ``reorder_hold`` seconds with that
probability, so it arrives after its successors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FaultSpec:
    loss: float = 0.0
    burst: float = 1.0
    delay: float = 0.0
    jitter: float = 0.0
    reorder: float = 0.0
    reorder_hold: float = 0.05
    duplicate: float = 0.0

    def __post_init__(self) -> None:
        for name in ("loss", "reorder", "duplicate"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"{name} must lie in [0, 1], got {v!r}")
        if self.loss >= 1.0 and self.burst > 1:
            raise ValueError("bursty loss needs loss < 1")
        if not (math.isfinite(self.burst) and self.burst >= 1.0):
            raise ValueError(f"burst must be >= 1 message, got {self.burst!r}")
        for name in ("delay", "jitter", "reorder_hold"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")

    @classmethod
    def parse(cls, text: str) -> FaultSpec:
        """``"loss=0.2,burst=5,delay=0.1,jitter=0.03"`` -> a spec (empty text: no fault)."""
        kw: dict[str, float] = {}
        for part in (p.strip() for p in text.split(",") if p.strip()):
            key, sep, value = part.partition("=")
            if not sep or key.strip() not in cls.__dataclass_fields__:
                raise ValueError(f"fault {part!r}: expected key=value with key in "
                                 f"{', '.join(cls.__dataclass_fields__)}")
            kw[key.strip()] = float(value)
        return cls(**kw)


class LinkFaults:
    """The faults of one stream (module doc), drawn from ``rng``."""

    def __init__(self, spec: FaultSpec, rng: np.random.Generator) -> None:
        self.spec, self.rng = spec, rng
        # Gilbert-Elliott: P(bad -> good) = 1 / burst; P(good -> bad) keeps the stationary bad share = loss
        self.p_recover = 1.0 / spec.burst
        self.p_fail = (spec.loss * self.p_recover / (1.0 - spec.loss)) if spec.loss < 1.0 else 1.0
        self.bad = bool(rng.uniform() < spec.loss)
        self.sent = self.lost = self.duplicated = 0

    def deliveries(self, t: float) -> list[float]:
        """When a message offered at ``t`` [s] is delivered (empty: lost)."""
        s, rng = self.spec, self.rng
        self.sent += 1
        if s.burst <= 1.0:
            lost = bool(rng.uniform() < s.loss)
        else:
            u = rng.uniform()
            self.bad = bool(u >= self.p_recover) if self.bad else bool(u < self.p_fail)
            lost = self.bad
        if lost:
            self.lost += 1
            return []
        copies = 2 if rng.uniform() < s.duplicate else 1
        self.duplicated += copies - 1
        out = []
        for _ in range(copies):
            d = s.delay + (rng.uniform(-s.jitter, s.jitter) if s.jitter > 0 else 0.0)
            if rng.uniform() < s.reorder:
                d += s.reorder_hold
            out.append(t + max(0.0, d))
        return out


__all__ = ["FaultSpec", "LinkFaults"]
