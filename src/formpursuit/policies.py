"""Registry of the policies a user can name on the command line: ``make_policy("schedule", cfg)``.

Every entry is a :class:`PolicySpec`: a name, a one-line description, a factory ``(cfg, **kw) -> Policy``
and an availability check.  Factories import their module only when called, so a policy whose module is
missing or broken (the PSO expert while it is being written, the actor without torch) does not stop the
others from working, and ``import formpursuit.policies`` stays cheap.

Extension points: ``actor`` and ``expert+actor`` are reserved as *planned* entries (``factory=None``):
naming them gives a clear "not implemented yet" error listing the names that work today.  To add a policy,
give its entry in ``_builtin_specs`` below a lazy factory (and a ``check`` if it needs an optional module
or a trained file).  :func:`register_policy` also works at run time, but only in the calling process: the
worker processes of ``evaluate(..., workers=2)`` are spawned fresh and see only the entries that exist
at import time, so a policy meant for the command line belongs in ``_builtin_specs``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from formpursuit.config import Config
from formpursuit.policy import Policy

PolicyFactory = Callable[..., Policy]
"""``factory(cfg, **kw) -> Policy``."""


class PolicyError(ValueError):
    """A policy name is unknown or the policy cannot be built here; the message lists what is available."""


@dataclass(frozen=True)
class PolicySpec:
    """One named policy of the registry."""

    name: str
    description: str
    factory: PolicyFactory | None
    """Builds the policy; ``None`` marks a planned policy that no module provides yet."""
    check: Callable[[], str | None] | None = None
    """Returns why the policy cannot be built here (``None``: it can).  Called lazily."""
    planned_note: str = "not implemented yet"

    def unavailable_reason(self) -> str | None:
        if self.factory is None:
            return self.planned_note
        if self.check is not None:
            return self.check()
        return None


def _module_check(module: str, attr: str) -> Callable[[], str | None]:
    """A check that ``module`` imports and defines ``attr`` (the import is cached by Python)."""

    def check() -> str | None:
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            return f"{module} cannot be imported ({exc})"
        except Exception as exc:  # a module being written may fail in any way at import time
            return f"{module} failed to import ({type(exc).__name__}: {exc})"
        if not hasattr(mod, attr):
            return f"{module} has no {attr}"
        return None

    return check


def _direct(cfg: Config, **kw: Any) -> Policy:
    from formpursuit.baselines import DirectPursuit

    return DirectPursuit(cfg, **kw)


def _static_arc(cfg: Config, **kw: Any) -> Policy:
    from formpursuit.baselines import StaticArc

    return StaticArc(cfg, **kw)


def _schedule(cfg: Config, **kw: Any) -> Policy:
    from formpursuit.baselines import ShapeSchedule

    return ShapeSchedule(cfg, **kw)


def _expert(cfg: Config, **kw: Any) -> Policy:
    module = importlib.import_module("formpursuit.expert")  # lazy: the expert is optional and heavy
    policy: Policy = module.ExpertPolicy(cfg, **kw)
    return policy


def _builtin_specs() -> list[PolicySpec]:
    return [
        PolicySpec("direct", "every defender drives straight at the attacker (no formation)", _direct),
        PolicySpec("static_arc", "an arc parked at the protected disk, facing the attacker", _static_arc),
        PolicySpec("schedule", "hand-designed shape schedule: line, wrap into a ring, shrink", _schedule),
        PolicySpec(
            "expert",
            "PSO-MPC expert over the shape rates (Sec. III-B)",
            _expert,
            check=_module_check("formpursuit.expert", "ExpertPolicy"),
        ),
        # Extension points: a later issue replaces these entries through register_policy(..., replace=True).
        PolicySpec(
            "actor",
            "learned actor network pi(theta_i, s_a) (Sec. III-C)",
            None,
            planned_note="not implemented yet (the learned actor is added by a later issue)",
        ),
        PolicySpec(
            "expert+actor",
            "PSO expert seeded by the learned actor (Sec. III-C)",
            None,
            planned_note="not implemented yet (the actor-seeded expert is added by a later issue)",
        ),
    ]


_REGISTRY: dict[str, PolicySpec] = {spec.name: spec for spec in _builtin_specs()}

BEST_ORDER: tuple[str, ...] = ("expert+actor", "actor", "schedule", "expert", "static_arc", "direct")
"""Preference of :func:`best_policy`, best first.  The paper's learned actor (0.993 success) beats its PSO
expert (0.401); the hand-tuned schedule is ranked above the expert because it is both stronger in the
feasibility study of NOTES and two orders of magnitude cheaper.  Re-rank when measurements say otherwise."""


def register_policy(spec: PolicySpec, replace: bool = False) -> None:
    """Add a policy to the registry (``replace=True`` to fill a planned entry such as ``actor``)."""
    if spec.name in _REGISTRY and not replace:
        raise ValueError(f"policy {spec.name!r} is already registered")
    _REGISTRY[spec.name] = spec


def policy_specs() -> list[PolicySpec]:
    """Every registered entry, available or not, in registration order."""
    return list(_REGISTRY.values())


def available_policies() -> list[str]:
    """Names that :func:`make_policy` can build on this machine, in registration order."""
    return [spec.name for spec in _REGISTRY.values() if spec.unavailable_reason() is None]


def best_policy() -> str:
    """The first available name of :data:`BEST_ORDER`."""
    avail = set(available_policies())
    for name in BEST_ORDER:
        if name in avail:
            return name
    raise PolicyError("no policy is available")  # the baselines always are; a broken install


def _listing() -> str:
    return ", ".join(available_policies()) or "none"


def make_policy(name: str, cfg: Config, **kw: Any) -> Policy:
    """Build the policy registered as ``name`` for configuration ``cfg``; ``kw`` goes to its constructor.

    Raises :class:`PolicyError` naming the available policies if ``name`` is unknown or unavailable.
    """
    spec = _REGISTRY.get(name)
    if spec is None:
        raise PolicyError(f"unknown policy {name!r} (available: {_listing()})")
    reason = spec.unavailable_reason()
    if reason is not None or spec.factory is None:
        raise PolicyError(f"policy {name!r} is unavailable: {reason} (available: {_listing()})")
    return spec.factory(cfg, **kw)


__all__ = [
    "BEST_ORDER",
    "PolicyError",
    "PolicyFactory",
    "PolicySpec",
    "available_policies",
    "best_policy",
    "make_policy",
    "policy_specs",
    "register_policy",
]
