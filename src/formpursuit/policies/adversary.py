"""The misbehaving defender of the fault experiments: what a compromised teammate with a valid key
broadcasts (docs/security.md).

It cannot send impossible values (receivers drop them, :mod:`formpursuit.robot.trust`), so it sends the
most harmful possible ones: the formation's centre on the far side of the protected disk from the attacker,
facing away from it, at the widest spacing and no opening.  Used by the batched simulator
(``resilience.rogue``) and by the defender node (parameter ``adversary``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from formpursuit.settings.config import Config
from formpursuit.world.dynamics import Array


def adversarial_estimate(attacker_pos: ArrayLike, cfg: Config) -> Array:
    """``attacker_pos [..., 2]`` -> the lie ``theta [..., 5]``: centre at the attacker's mirror image
    through the protected disk's centre (kept on the field), ``phi`` pointing away from the attacker,
    ``zeta_max``, ``beta = 0``."""
    a = np.asarray(attacker_pos, dtype=np.float64)
    w, f = cfg.world, cfg.formation
    centre = np.clip(-a, [-w.field_x / 2, -w.field_y / 2], [w.field_x / 2, w.field_y / 2])
    phi = np.arctan2(-a[..., 1], -a[..., 0])
    out = np.empty((*a.shape[:-1], 5))
    out[..., :2] = centre
    out[..., 2] = phi
    out[..., 3] = f.zeta_max
    out[..., 4] = 0.0
    return out


__all__ = ["adversarial_estimate"]
