"""A policy made in one world run in a dynamically similar one (``docs/scaling.md``).

:class:`ScaledPolicy` presents a run's observation to its inner policy in that policy's native units
(positions and ``p_c``, ``zeta`` x ``L_native / L``, velocities x ``V_native / V``) and brings its rates back
(``p_c'``, ``zeta'`` x ``V / V_native``; ``phi'``, ``beta'`` x ``T_native / T``; planar inputs
x ``A / A_native``).  The factors are exactly 1 in the native world, where the policy runs unwrapped.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.settings.config import Config
from formpursuit.settings.units import Scale, in_units, scale_of
from formpursuit.world.dynamics import Array
from formpursuit.world.formation import BETA, PHI, ZETA


@dataclass(frozen=True)
class Conversion:
    """From a run's world to a policy's native world: lengths x ``k_len``, speeds x ``k_speed``."""

    k_len: float
    k_speed: float

    @classmethod
    def between(cls, run: Scale, native: Scale) -> Conversion:
        return cls(native.length / run.length, native.speed / run.speed)

    @property
    def identity(self) -> bool:
        return self.k_len == 1.0 and self.k_speed == 1.0

    @property
    def k_time(self) -> float:
        return self.k_len / self.k_speed

    def theta(self, theta: Array) -> Array:
        """Shape parameters ``[..., 5]`` into native units (``p_c``, ``zeta`` are lengths)."""
        out = np.array(theta, dtype=np.float64, copy=True)
        out[..., :2] *= self.k_len
        out[..., ZETA] *= self.k_len
        return out

    def state(self, s: Array) -> Array:
        """``[p, v]`` ``[..., 4]`` into native units."""
        out = np.array(s, dtype=np.float64, copy=True)
        out[..., :2] *= self.k_len
        out[..., 2:] *= self.k_speed
        return out

    def rates_back(self, theta_dot: Array) -> Array:
        """Native shape rates ``[..., 5]`` into the run's units."""
        out = np.array(theta_dot, dtype=np.float64, copy=True)
        out[..., :2] /= self.k_speed
        out[..., ZETA] /= self.k_speed
        out[..., PHI] *= self.k_time
        out[..., BETA] *= self.k_time
        return out

    def accel_back(self, u: Array) -> Array:
        """Native planar inputs [m/s^2] into the run's units (x ``k_len / k_speed^2``)."""
        return np.asarray(u, dtype=np.float64) * (self.k_len / (self.k_speed * self.k_speed))


class ScaledPolicy(Policy):
    """A policy made in another (similar) world, run in this one (module doc)."""

    def __init__(self, inner: Policy, conversion: Conversion) -> None:
        self.inner = inner
        self.conversion = conversion
        self.name = inner.name
        self.keeps_slots = inner.keeps_slots

    def reset(self, batch: int, n: int, rng: np.random.Generator) -> None:
        self.inner.reset(batch, n, rng)

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        c = self.conversion
        native = Observation(
            theta=c.theta(obs.theta),
            attacker=c.state(obs.attacker),
            defender_pos=np.asarray(obs.defender_pos, dtype=np.float64) * c.k_len,
            defender_vel=np.asarray(obs.defender_vel, dtype=np.float64) * c.k_speed,
            episode=obs.episode,
            step=obs.step,
            n_team=obs.n_team,
        )
        action = self.inner.act(native, rng)
        return PolicyAction(
            theta_dot=None if action.theta_dot is None else c.rates_back(action.theta_dot),
            u=None if action.u is None else c.accel_back(action.u),
        )

    def __getattr__(self, name: str) -> Any:  # the inner policy's statistics (e.g. the expert's last cost)
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)


def run_in_native_units(make: Any, cfg: Config, native: Scale) -> Policy:
    """``make(cfg_native)`` built in its native world and wrapped to serve ``cfg`` (unwrapped when the
    units agree)."""
    conversion = Conversion.between(scale_of(cfg), native)
    inner: Policy = make(in_units(cfg, native))
    if conversion.identity:
        return inner
    return ScaledPolicy(inner, conversion)



__all__ = ["Conversion", "ScaledPolicy", "run_in_native_units"]
