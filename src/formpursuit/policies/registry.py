"""Registry of the policies a user can name on the command line: ``make_policy("schedule", cfg)``.

Every entry is a :class:`PolicySpec`: a name, a one-line description, a factory ``(cfg, **kw) -> Policy``
and an availability check.  Factories import their module only when called, so a policy whose module is
missing or broken (the PSO expert's module failing to import, no trained actor file) does not stop
the others from working, and ``import formpursuit.policies.registry`` stays cheap.

``actor`` and ``expert+actor`` use the trained policy shipped in ``formpursuit/shipped/`` (or a file given
as ``weights=``); they are unavailable, with a clear error, where no trained actor exists.  To add a policy,
give its entry in ``_builtin_specs`` below a lazy factory (and a ``check`` if it needs an optional module
or a trained file).  :func:`register_policy` also works at run time, but only in the calling process: the
worker processes of ``evaluate(..., workers=2)`` are spawned fresh and see only the entries that exist
at import time, so a policy meant for the command line belongs in ``_builtin_specs``.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from formpursuit.policies.base import Policy
from formpursuit.settings.config import Config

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
    """Builds the policy; ``None`` marks an entry without an implementation (no built-in entry is one), which
    is listed but never built: :meth:`unavailable_reason` gives ``planned_note``."""
    check: Callable[..., str | None] | None = None
    """Returns why the policy cannot be built here (``None``: it can).  Called lazily, with the factory's
    keyword arguments when there are some (a ``weights=`` file makes the shipped one unnecessary)."""
    planned_note: str = "not implemented yet"
    takes_kernel: bool = False
    """Whether the factory takes ``kernel=`` (:data:`formpursuit.world.compiled.KERNELS`): a policy with
    a compiled form of its own computation (the expert's cost) follows the run's ``--kernel``."""

    def unavailable_reason(self, **kw: Any) -> str | None:
        if self.factory is None:
            return self.planned_note
        if self.check is not None:
            return self.check(**kw)
        return None


def _module_check(module: str, attr: str) -> Callable[[], str | None]:
    """A check that ``module`` imports and defines ``attr`` (the import is cached by Python)."""

    def check(**_: Any) -> str | None:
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


def _hand_designed(cls_name: str, cfg: Config, kw: dict[str, Any], warn: bool = True) -> Policy:
    """A baseline of :mod:`formpursuit.policies.baselines`, whose constants are stated in the paper's units
    (:data:`formpursuit.settings.units.REFERENCE`), served to the units of ``cfg``."""
    from formpursuit.policies import baselines
    from formpursuit.policies.scaled import run_in_native_units
    from formpursuit.settings.units import REFERENCE, suite_reference, warn_if_not_similar

    cls = getattr(baselines, cls_name)
    if warn:
        warn_if_not_similar(f"policy {cls.name!r}", cfg, suite_reference())
    return run_in_native_units(lambda native: cls(native, **kw), cfg, REFERENCE)


def _direct(cfg: Config, **kw: Any) -> Policy:
    return _hand_designed("DirectPursuit", cfg, kw, warn=False)  # no constants of its own


def _static_arc(cfg: Config, **kw: Any) -> Policy:
    return _hand_designed("StaticArc", cfg, kw)


def _schedule(cfg: Config, **kw: Any) -> Policy:
    return _hand_designed("ShapeSchedule", cfg, kw)


def _encircle(cfg: Config, **kw: Any) -> Policy:
    return _hand_designed("Encircle", cfg, kw)


def _expert_cv(cfg: Config, **kw: Any) -> Policy:
    from formpursuit.world.attacker import ConstantVelocityModel

    kw.setdefault("model", ConstantVelocityModel(cfg.expert.prediction_step(cfg.world.dt)))
    policy = _expert(cfg, **kw)
    policy.name = "expert_cv"
    return policy


def _expert(cfg: Config, **kw: Any) -> Policy:
    from formpursuit.settings.units import suite_reference, warn_if_not_similar

    module = importlib.import_module("formpursuit.policies.expert")  # lazy: the expert is optional and heavy
    warn_if_not_similar("policy 'expert'", cfg, suite_reference())
    policy: Policy = module.ExpertPolicy(cfg, **kw)  # scale-free by construction (formpursuit.policies.cost)
    return policy


SHIPPED_DIR = Path(__file__).resolve().parents[1] / "shipped"
"""The trained policy committed with the package: ``actor.npz`` (numpy actor), ``model.npz`` (the
structured model's 4 numbers).  ``formpursuit train --out DIR`` writes the same two files."""


def shipped_actor_path() -> Path:
    return SHIPPED_DIR / "actor.npz"


def shipped_model_path() -> Path:
    return SHIPPED_DIR / "model.npz"


def _shipped_check(weights: str | None = None, **_: Any) -> str | None:
    if weights is not None:
        return None if Path(weights).is_file() else f"no actor file {weights}"
    if not shipped_actor_path().is_file():
        return f"no trained actor at {shipped_actor_path().name} (run 'formpursuit train')"
    return None


def _load_actor(weights: str | None) -> Any:
    from formpursuit.policies.actor import NumpyActor

    path = weights or shipped_actor_path()
    try:
        return NumpyActor.load(path)
    except (ValueError, KeyError, OSError, TypeError) as exc:  # not an exported actor
        raise PolicyError(f"cannot load actor {path}: {exc}") from None


def _actor_reference(actor: Any) -> Any:
    from formpursuit.settings.units import suite_reference

    return actor.made_for if actor.made_for is not None else suite_reference()


def _actor(cfg: Config, weights: str | None = None, **kw: Any) -> Policy:
    from formpursuit.policies.actor import ActorPolicy
    from formpursuit.policies.scaled import run_in_native_units
    from formpursuit.settings.units import warn_if_not_similar

    actor = _load_actor(weights)
    warn_if_not_similar("the actor", cfg, _actor_reference(actor))
    return run_in_native_units(lambda _native: ActorPolicy(actor), cfg, actor.scale)


def learned_attacker_model(cfg: Config, path: str | Path | None = None) -> Any:
    """A learned structured model's 4 numbers, brought from the units of the world it learned in to those
    of ``cfg``, around the attacker's known dynamics of ``cfg`` (numpy, no torch).  The numbers do not
    depend on the step the model learned with: the expert predicts over its own step."""
    from formpursuit.settings.units import REFERENCE, Scale, rescale_values, scale_of
    from formpursuit.world.attacker import AnalyticAttackerModel, AttackerParams

    path = path or shipped_model_path()
    with np.load(path, allow_pickle=False) as f:
        data = {k: f[k] for k in f.files}
    if str(data.get("format", "")) != "formpursuit.structured_model":
        raise PolicyError(f"{path}: not an exported structured model")
    try:
        learned = (Scale(float(data["scale_length"]), float(data["scale_speed"]))
                   if "scale_length" in data else REFERENCE)
        phi = {k: float(data[k]) for k in ("k_ap", "k_ad", "r_safe", "r_avo")}
    except (KeyError, ValueError, TypeError) as exc:
        raise PolicyError(f"{path}: not an exported structured model ({exc})") from None
    if not (all(math.isfinite(v) for v in phi.values()) and phi["k_ap"] >= 0 and phi["k_ad"] >= 0
            and phi["r_avo"] > phi["r_safe"] > 0):
        raise PolicyError(f"{path}: the model's numbers are not an attacker's (need finite k_ap, k_ad >= 0 "
                          f"and r_avo > r_safe > 0): {phi}")
    run = scale_of(cfg)  # the four numbers are the attacker keys of the same names: their units are known
    factors = (run.length / learned.length, run.speed / learned.speed)
    phi = rescale_values({"attacker": phi}, *factors)["attacker"]
    step = cfg.expert.prediction_step(cfg.world.dt)
    return AnalyticAttackerModel(AttackerParams(**phi), cfg.attacker.u_max, cfg.attacker.drag, step)


def _expert_actor(cfg: Config, weights: str | None = None, model: str | None = None, **kw: Any) -> Policy:
    from formpursuit.policies.scaled import Conversion
    from formpursuit.settings.units import scale_of, warn_if_not_similar

    actor = _load_actor(weights)
    module = importlib.import_module("formpursuit.policies.expert")
    warn_if_not_similar("the actor", cfg, _actor_reference(actor))
    units = Conversion.between(scale_of(cfg), actor.scale)

    def guess(theta: Any, s_a: Any, n: int) -> Any:  # n: the team size (an actor may see it)
        if units.identity:
            return actor(theta, s_a[:, None, :], n)
        return units.rates_back(actor(units.theta(theta), units.state(s_a)[:, None, :], n))

    model_path = Path(model) if model else Path(weights).with_name("model.npz") if weights else None
    model_path = model_path or shipped_model_path()
    if not model_path.is_file():
        raise PolicyError(f"expert+actor predicts with the learned model: no {model_path}")
    attacker = learned_attacker_model(cfg, model_path)
    policy: Policy = module.ExpertPolicy(cfg, model=attacker, guess_fn=guess, guess_takes_n=True, **kw)
    policy.name = "expert+actor"
    return policy


def _builtin_specs() -> list[PolicySpec]:
    return [
        PolicySpec("direct", "every defender drives straight at the attacker (no formation)", _direct),
        PolicySpec("static_arc", "an arc parked at the protected disk, facing the attacker", _static_arc),
        PolicySpec("schedule", "hand-designed shape schedule: line, wrap into a ring, shrink", _schedule),
        PolicySpec("encircle", "the schedule, also wrapping an attacker that holds off", _encircle),
        PolicySpec(
            "expert",
            "PSO-MPC expert over the shape rates (Sec. III-B)",
            _expert,
            check=_module_check("formpursuit.policies.expert", "ExpertPolicy"),
            takes_kernel=True,
        ),
        PolicySpec(
            "expert_cv",
            "the PSO expert predicting the attacker at constant velocity (no model of its strategy)",
            _expert_cv,
            check=_module_check("formpursuit.policies.expert", "ExpertPolicy"),
        ),
        PolicySpec(
            "actor",
            "learned actor network pi(theta_i, s_a) (Sec. III-C), numpy inference of the shipped weights",
            _actor,
            check=_shipped_check,
        ),
        PolicySpec(
            "expert+actor",
            "PSO expert seeded by the learned actor, predicting with the learned model (Sec. III-C)",
            _expert_actor,
            check=_shipped_check,
            takes_kernel=True,
        ),
    ]


_REGISTRY: dict[str, PolicySpec] = {spec.name: spec for spec in _builtin_specs()}

BEST_ORDER: tuple[str, ...] = ("actor", "encircle", "schedule", "expert+actor", "expert", "static_arc",
                               "direct")
"""Preference of :func:`best_policy`, which returns the first name here that is available on this machine
(the baselines always are).  The order follows the measured figures of docs/results.md (entries
``results`` and ``harder_attackers``, 6 defenders, 1000 episodes, seed 0): the shipped actor and
``encircle`` capture every ``paper`` episode sooner than the PSO expert and hold against the harder
attackers where the ``schedule`` does not, and the actor is the policy the robots run.  Re-rank when
those figures say otherwise."""


def register_policy(spec: PolicySpec, replace: bool = False) -> None:
    """Add a policy to the registry; ``replace=True`` swaps an entry of the same name (a built-in one too)."""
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


def make_policy(name: str, cfg: Config, *, kernel: str | None = None, **kw: Any) -> Policy:
    """Build the policy registered as ``name`` for configuration ``cfg``; ``kw`` goes to its constructor.

    ``kernel`` (a run's kernel name) goes to a policy that takes one (:attr:`PolicySpec.takes_kernel`)
    and is ignored by the others.  Raises :class:`PolicyError` naming the available policies if ``name`` is
    unknown or unavailable.
    """
    spec = _REGISTRY.get(name)
    if spec is None:
        raise PolicyError(f"unknown policy {name!r} (available: {_listing()})")
    reason = spec.unavailable_reason(**kw)
    if reason is not None or spec.factory is None:
        raise PolicyError(f"policy {name!r} is unavailable: {reason} (available: {_listing()})")
    if kernel is not None and spec.takes_kernel:
        kw = {**kw, "kernel": kernel}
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
