"""What a defender believes of its teammates' broadcasts, and of its own inputs, before the tick uses them.

Authentication (:mod:`formpursuit.security.auth`) says *who* sent a message; this module says whether
its content is physically possible, so that a compromised or buggy teammate with a valid key is still
bounded (docs/security.md):

- :class:`PeerBounds`: a broadcast estimate is kept only if its centre lies within the field plus a
  margin, ``phi`` within ``[-pi, pi]``, ``zeta`` in ``[zeta_min, zeta_max]``, ``|beta| <= beta_max`` (a
  sender projects its estimate, so an honest one always is), its position within the field plus the
  margin and, when the receiver sees the sender's own mocap pose, within ``mocap_tolerance`` of it;
- :class:`NeighbourTable`: the newest accepted estimate per sender (a future stamp never got this far:
  the verifier refuses it, so it cannot hide the sender's later messages) and which ones are recent;
- :func:`stamp_is_plausible`: the same future-stamp rule for poses, before a velocity estimate sees them.

Whatever passes, the tick bounds the negotiation term and the velocity it commands
(:class:`formpursuit.robot.agent.DefenderAgent`) and the negotiation trims the ``F`` most extreme
neighbour values per component (W-MSR, :func:`formpursuit.world.control.resilient_negotiation_for`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from formpursuit.security.auth import Drop
from formpursuit.settings.config import Config
from formpursuit.world.dynamics import Array
from formpursuit.world.formation import BETA, PHI, ZETA

_EPS = 1e-9


@dataclass(frozen=True)
class PeerBounds:
    """Physical bounds on a teammate's broadcast (module doc); lengths in metres."""

    half_x: float
    half_y: float
    margin: float
    zeta_min: float
    zeta_max: float
    beta_max: float
    mocap_tolerance: float
    speed: float
    """Top speed of a defender [m/s]: a broadcast and a mocap pose ``dt`` apart may differ by ``speed dt``
    more."""

    @classmethod
    def from_config(cls, cfg: Config, margin: float | None = None, mocap_tolerance: float = 0.5,
                    speed: float | None = None) -> PeerBounds:
        """Bounds of ``cfg``'s field; ``margin`` defaults to a quarter of the field's smaller side, ``speed``
        to the defenders' top speed."""
        w, f = cfg.world, cfg.formation
        m = 0.25 * min(w.field_x, w.field_y) if margin is None else margin
        v = cfg.defender.v_max if speed is None else speed
        return cls(w.field_x / 2, w.field_y / 2, m, f.zeta_min, f.zeta_max, f.beta_max, mocap_tolerance, v)

    def check(self, position: ArrayLike, theta: ArrayLike, mocap: ArrayLike | None = None,
              mocap_dt: float = 0.0) -> Drop | None:
        """``None`` if the broadcast is possible, else :attr:`Drop.OUT_OF_BOUNDS` or
        :attr:`Drop.MOCAP_MISMATCH` (``mocap``: the sender's position seen by motion capture ``mocap_dt``
        [s] away from the broadcast's stamp)."""
        p = np.asarray(position, dtype=np.float64).reshape(-1)
        th = np.asarray(theta, dtype=np.float64).reshape(-1)
        if p.shape != (2,) or th.shape != (5,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(th))):
            return Drop.OUT_OF_BOUNDS
        if not (self._inside(p) and self._inside(th[:2])):
            return Drop.OUT_OF_BOUNDS
        if abs(th[PHI]) > math.pi + _EPS:
            return Drop.OUT_OF_BOUNDS
        zeta_ok = self.zeta_min - _EPS <= th[ZETA] <= self.zeta_max + _EPS
        if not zeta_ok or abs(th[BETA]) > self.beta_max + _EPS:
            return Drop.OUT_OF_BOUNDS
        if mocap is not None:
            seen = np.asarray(mocap, dtype=np.float64).reshape(2)
            allowed = self.mocap_tolerance + self.speed * abs(float(mocap_dt))
            if not float(np.hypot(*(p - seen))) <= allowed:
                return Drop.MOCAP_MISMATCH
        return None

    def _inside(self, xy: Array) -> bool:
        return bool(abs(xy[0]) <= self.half_x + self.margin and abs(xy[1]) <= self.half_y + self.margin)


@dataclass(frozen=True)
class Broadcast:
    """One accepted teammate broadcast."""

    sender: int
    stamp: float
    position: Array
    theta: Array


class NeighbourTable:
    """The newest accepted broadcast per sender (by its stamp)."""

    def __init__(self) -> None:
        self.latest: dict[int, Broadcast] = {}

    def offer(self, sender: int, stamp: float, position: ArrayLike, theta: ArrayLike) -> bool:
        """Keep the broadcast if it is newer than the sender's last one; returns whether it was kept."""
        old = self.latest.get(sender)
        if old is not None and stamp < old.stamp:
            return False
        self.latest[sender] = Broadcast(sender, float(stamp), np.array(position, dtype=np.float64),
                                        np.array(theta, dtype=np.float64))
        return True

    def recent(self, now: float, timeout: float) -> list[Broadcast]:
        """The broadcasts at most ``timeout`` [s] old at ``now`` (and none from the future), by sender."""
        return [b for _, b in sorted(self.latest.items()) if abs(now - b.stamp) <= timeout]

    def alive(self, now: float, timeout: float) -> list[int]:
        return [b.sender for b in self.recent(now, timeout)]


def stamp_is_plausible(stamp: float, now: float, future_tolerance: float) -> bool:
    """A stamp the receiver can use: finite and at most ``future_tolerance`` [s] ahead of ``now``."""
    return math.isfinite(stamp) and stamp - now <= future_tolerance


def mocap_positions(poses: Mapping[int, tuple[float, float, float]], now: float, max_age: float,
                    future_tolerance: float) -> dict[int, Array]:
    """Teammates' mocap positions ``{id: [x, y]}`` from ``{id: (stamp, x, y)}`` that are recent at ``now``."""
    out = {}
    for k, (stamp, x, y) in poses.items():
        if now - stamp <= max_age and stamp_is_plausible(stamp, now, future_tolerance):
            out[k] = np.array([x, y])
    return out


__all__ = ["Broadcast", "NeighbourTable", "PeerBounds", "mocap_positions", "stamp_is_plausible"]
