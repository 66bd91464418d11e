"""Characteristic units, dynamically similar worlds, and policies that serve any of them.

Every quantity of a configuration is a length ``L``, a speed ``V``, or a combination of the two (a time
``L / V``, an acceleration ``V^2 / L``, a rate ``V / L``).  Two configurations are *dynamically similar*
when every such quantity, measured in the units of a characteristic length and speed of its own world,
has the same value: then the equations of motion, eq. 1, the formation, the tracking law and negotiation
give the same trajectories after rescaling lengths by ``L`` and times by ``L / V``.

The characteristic units taken from a configuration (:func:`scale_of`):

- length: half the protected disk's radius, ``world.rho_p / 2``.  The disk defines the task (it is what
  the defence protects); in both of the paper's worlds it is twice the capture distance (1 m in simulation,
  0.2 m in the lab), and every other length (``r_com``, the spawn regions) is a fixed multiple of it.  The
  capture distance itself is a similarity number: 1 for points, more where bodies make a capture contact
  plus a margin (docs/bodies.md).
- speed: the defenders' top speed ``defender.v_max = u_max / C_d``.  It is what a lab sets when it chooses
  its robots' limits; the attacker's top speed is then a similarity number (``1.25`` in the paper).
- time ``T = L / V``: the time a defender needs to cover one capture distance (0.5 s in the paper's field,
  2 s in its lab).

A policy is written, tuned or trained in some world, its *native* units;
:class:`formpursuit.policies.scaled.ScaledPolicy` runs it in any similar world.  :func:`similarity_report`
names the numbers in which a configuration differs from the ones a policy was made for.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

from formpursuit.settings.config import Config, from_dict, load_config, scenario_names


@dataclass(frozen=True)
class Scale:
    """A world's characteristic length [m] and speed [m/s]."""

    length: float
    speed: float

    def __post_init__(self) -> None:
        for name in ("length", "speed"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"scale {name} must be a finite number > 0, got {value!r}")

    @property
    def time(self) -> float:
        """``L / V`` [s]."""
        return self.length / self.speed


REFERENCE = Scale(1.0, 2.0)
"""The paper's simulated field (``rho_p / 2 = r_cap = 1 m``, ``v_d_max = 2 m/s``): the native units of the
hand-designed policies, of the expert's tuned weights and of the shipped actor."""


def scale_of(cfg: Config) -> Scale:
    """The characteristic units of a configuration (module doc): ``rho_p / 2``, the defenders' top speed."""
    return Scale(cfg.world.rho_p / 2, cfg.defender.v_max)


DIMENSIONS: dict[str, tuple[int, int]] = {
    "world.dt": (1, -1),
    "world.timeout_s": (1, -1),
    "world.field_x": (1, 0),
    "world.field_y": (1, 0),
    "world.rho_p": (1, 0),
    "world.r_cap": (1, 0),
    "world.r_com": (1, 0),
    "defender.u_max": (-1, 2),
    "defender.drag": (-1, 1),
    "defender.k_p": (-1, 1),
    "defender.spawn_r_min": (1, 0),
    "defender.spawn_r_max": (1, 0),
    "defence.last_line_s": (1, -1),
    "defence.barrier_rate": (-1, 1),
    "defence.sense_range": (1, 0),
    "defence.unicycle_lead": (1, 0),
    "bodies.defender_radius": (1, 0),
    "bodies.attacker_radius": (1, 0),
    "bodies.margin": (1, 0),
    "attacker.u_max": (-1, 2),
    "attacker.drag": (-1, 1),
    "attacker.k_ap": (-1, 2),
    "attacker.k_ad": (0, 2),
    "attacker.r_safe": (1, 0),
    "attacker.r_avo": (1, 0),
    "attacker.spawn_margin": (1, 0),
    "formation.zeta_min": (1, 0),
    "formation.zeta_max": (1, 0),
    "formation.zeta_init": (1, 0),
    "rates.v_c_max": (0, 1),
    "rates.phi_rate_max": (-1, 1),
    "rates.zeta_rate_max": (0, 1),
    "rates.beta_rate_max": (-1, 1),
    "negotiation.c_neg": (-1, 1),
    "expert.step_s": (1, -1),
}
"""Dotted key -> exponents ``(a, b)``: the quantity is measured in units of ``L^a V^b``.  Keys not listed are
dimensionless (angles, counts, PSO settings, cost weights, which act on scale-free terms)."""

INIT_NOISE_DIMENSIONS = ((1, 0), (1, 0), (0, 0), (1, 0), (0, 0))
"""``formation.init_noise`` is the std of ``[p_cx, p_cy, phi, zeta, beta]``."""

WORLD_SECTIONS = ("world", "defender", "bodies", "attacker", "formation", "rates", "negotiation")
"""The sections that describe the world (similarity is judged on them); ``expert`` and ``train`` describe
a policy and its training."""


def _unit(a: int, b: int, length: float, speed: float) -> float:
    return float(length**a * speed**b)


def rescale_values(data: Mapping[str, Any], length: float, speed: float) -> dict[str, Any]:
    """Nested configuration data (all of it, or the few keys of a scenario file) with every dimensional
    value multiplied by its unit's factor (lengths x ``length``, speeds x ``speed``); other values as given.
    Values that are not numbers are left for the configuration's own checks to reject."""
    factors = Scale(length, speed)  # validates the factors
    out: dict[str, Any] = {}
    for section, values in data.items():
        if not isinstance(values, Mapping):
            out[section] = values
            continue
        out[section] = dict(values)
        for name, value in values.items():
            key = f"{section}.{name}"
            if key in DIMENSIONS and _is_number(value):
                out[section][name] = value * _unit(*DIMENSIONS[key], factors.length, factors.speed)
            elif key == "formation.init_noise" and isinstance(value, list | tuple) and \
                    len(value) == len(INIT_NOISE_DIMENSIONS) and all(_is_number(v) for v in value):
                out[section][name] = [v * _unit(a, b, factors.length, factors.speed)
                                      for v, (a, b) in zip(value, INIT_NOISE_DIMENSIONS, strict=True)]
            elif key == "bodies.footprint" and isinstance(value, list | tuple) and all(
                    isinstance(c, list | tuple) and all(_is_number(x) for x in c) for c in value):
                out[section][name] = [[x * factors.length for x in corner] for corner in value]
    return out


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def similar_config(cfg: Config, length: float, speed: float) -> Config:
    """The dynamically similar configuration: lengths x ``length``, speeds x ``speed``, so times x
    ``length / speed``, accelerations x ``speed^2 / length`` (every key of :data:`DIMENSIONS`)."""
    return from_dict(rescale_values(cfg.to_dict(), length, speed))


def units_of_data(data: Mapping[str, Any]) -> Scale | None:
    """The characteristic units of nested configuration data not yet validated (``None`` when its
    ``world.rho_p``, ``defender.u_max`` or ``defender.drag`` is not a positive number)."""
    try:
        rho_p, u_max, drag = data["world"]["rho_p"], data["defender"]["u_max"], data["defender"]["drag"]
        if not all(_is_number(x) for x in (rho_p, u_max, drag)):
            return None
        return Scale(float(rho_p) / 2, float(u_max) / float(drag))
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return None


def scenario_in_units(scenario: Mapping[str, Any], target: Scale | None) -> dict[str, Any]:
    """A scenario file's values, stated in the paper's units (:data:`REFERENCE`), in the units ``target``
    (unchanged when ``target`` is ``None``, an invalid configuration that its checks will reject)."""
    if target is None or target == REFERENCE:
        return {k: dict(v) if isinstance(v, Mapping) else v for k, v in scenario.items()}
    return rescale_values(scenario, target.length / REFERENCE.length, target.speed / REFERENCE.speed)


def in_units(cfg: Config, target: Scale) -> Config:
    """``cfg`` expressed in a world of characteristic units ``target`` (the similar configuration whose
    :func:`scale_of` is ``target``).  Exactly ``cfg`` when its units already are ``target``."""
    own = scale_of(cfg)
    if own == target:
        return cfg
    return similar_config(cfg, target.length / own.length, target.speed / own.speed)


def similarity_groups(cfg: Config) -> dict[str, float]:
    """The dimensionless numbers that describe a configuration's world (:data:`WORLD_SECTIONS`), each
    named ``key/unit`` (``world.dt/T``, ``attacker.u_max/A``): equal numbers mean similar worlds."""
    s = scale_of(cfg)
    data = rescale_values(cfg.to_dict(), 1.0 / s.length, 1.0 / s.speed)  # every value in its units
    unit_names = {(1, 0): "/L", (0, 1): "/V", (1, -1): "/T", (-1, 1): "*T", (-1, 2): "/A", (0, 2): "/V^2"}
    out: dict[str, float] = {}
    for section in WORLD_SECTIONS:
        for name, value in data[section].items():
            key = f"{section}.{name}"
            if key in ("world.rho_p", "world.timeout_s"):
                continue  # the unit itself; the evaluation's bound
            if key == "formation.init_noise":
                for i, (v, dims) in enumerate(zip(value, INIT_NOISE_DIMENSIONS, strict=True)):
                    out[f"{key}[{i}]" + unit_names.get(dims, "")] = float(v)
            elif isinstance(value, bool) or _is_number(value):
                out[key + (unit_names[DIMENSIONS[key]] if key in DIMENSIONS else "")] = float(value)
    return out

Reference = Mapping[str, Sequence[float]]
"""Each similarity number -> the values a policy was made for (several when it was made for a suite)."""


def reference_of(configs: Iterable[Config]) -> dict[str, list[float]]:
    """The :data:`Reference` of a set of configurations (a training run's groups, a suite)."""
    out: dict[str, list[float]] = {}
    for cfg in configs:
        for key, value in similarity_groups(cfg).items():
            seen = out.setdefault(key, [])
            if not any(math.isclose(value, v, rel_tol=1e-9, abs_tol=1e-12) for v in seen):
                seen.append(value)
    return out


def suite_reference() -> dict[str, list[float]]:
    """The worlds of the scenario suite (``config/paper.yaml`` with each ``config/scenarios`` file): where
    the hand-designed policies and the expert's weights were tuned and measured (a fresh copy)."""
    return {k: list(v) for k, v in _suite_reference(tuple(scenario_names())).items()}


@cache
def _suite_reference(names: tuple[str, ...]) -> dict[str, list[float]]:
    return reference_of([load_config(scenario=name) for name in names])


def similarity_report(cfg: Config, reference: Reference, rel_tol: float = 1e-6) -> list[str]:
    """One line for every similarity number of ``cfg`` that matches none of the values in ``reference``
    (``world.dt/T = 0.0333 (made for 0.133)``); empty when ``cfg`` is similar to a world of it."""
    lines = []
    if "world.r_cap/L" not in reference and "world.rho_p/L" in reference:
        # made when the unit of length was r_cap: rho_p / L was rho_p / r_cap, so r_cap / (rho_p / 2) is
        # 2 / that (a reference without it would never compare the capture distance)
        reference = {**reference, "world.r_cap/L": [2.0 / v for v in reference["world.rho_p/L"] if v > 0]}
    for key, value in similarity_groups(cfg).items():
        known = reference.get(key)
        if known is None:
            continue
        if not any(math.isclose(value, v, rel_tol=rel_tol, abs_tol=1e-12) for v in known):
            made = ", ".join(f"{v:.4g}" for v in known)
            lines.append(f"{key} = {value:.4g} (made for {made})")
    return lines


class SimilarityWarning(UserWarning):
    """A policy runs in a world that is not similar to the one it was made for."""


def warn_if_not_similar(what: str, cfg: Config, reference: Reference) -> list[str]:
    """Warn (once per message) when ``cfg`` is not similar to ``reference``; returns the differences."""
    import warnings

    lines = similarity_report(cfg, reference)
    if lines:
        warnings.warn(
            f"{what} runs in a world that is not similar to the one it was made for: " + "; ".join(lines),
            SimilarityWarning,
            stacklevel=3,
        )
    return lines


__all__ = [
    "DIMENSIONS",
    "REFERENCE",
    "Reference",
    "Scale",
    "SimilarityWarning",
    "in_units",
    "reference_of",
    "scale_of",
    "similar_config",
    "similarity_groups",
    "similarity_report",
    "suite_reference",
    "warn_if_not_similar",
]
