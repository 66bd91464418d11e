"""Names of attacker strategies, and the loader of a user's own: ``make_strategy(cfg)``.

``cfg.attacker.strategy`` is one of:

- a registered name (:func:`strategy_names`: ``eq1``, the paper's, and the suite of :mod:`.suite`);
- ``package.module:Class``: a class importable from the Python path;
- ``path/to/file.py:Class``: a class defined in a Python file of the user's (relative paths from the current
  directory), loaded without installing anything.

The class must subclass :class:`formpursuit.world.strategy.AttackerStrategy`; it is built as
``Class(cfg, **cfg.attacker.params)``.  Only this text travels to worker processes (the configuration is
what they receive), so every process builds the same strategy, and each episode's generator comes from its
seed (:func:`attacker_rngs`), never from a live object.  Every failure is a :class:`StrategyError` that says
what is wrong: an unknown name, a file that does not exist or does not import, a missing class, a class that
is not a strategy, a bad parameter.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from formpursuit.settings.config import Config
from formpursuit.world.strategy import AttackerStrategy, StrategyError

ATTACKER_STREAM = 0x61747461
"""Mixed into each episode's seed for its attacker's generator: disjoint from the initial conditions'."""


@dataclass(frozen=True)
class StrategySpec:
    """One registered strategy: its name, one line saying what it does, and where its class lives."""

    name: str
    description: str
    target: str
    """``module:Class`` (imported when first built)."""


_SUITE = "formpursuit.attackers.suite"

_REGISTRY: dict[str, StrategySpec] = {
    s.name: s
    for s in (
        StrategySpec("eq1", "the paper's eq. 1: pull to the disk, push from the nearest defender",
                     "formpursuit.world.strategy:Eq1Strategy"),
        StrategySpec("avoid_all", "eq. 1's pull with a push from every defender, not only the nearest",
                     f"{_SUITE}:AvoidAll"),
        StrategySpec("gap", "heads for the widest angular gap of the defence toward the disk",
                     f"{_SUITE}:WidestGap"),
        StrategySpec("circle", "circles at a distance, commits when a straight run is open or late",
                     f"{_SUITE}:CircleThenCommit"),
        StrategySpec("feint", "runs at one side of the disk, then cuts to the other",
                     f"{_SUITE}:Feint"),
        StrategySpec("mpc", "picks its heading by predicting the defenders at constant velocity",
                     f"{_SUITE}:PredictiveRun"),
        StrategySpec("orbit", "never commits: circles the disk at a distance, fleeing any defender",
                     f"{_SUITE}:Orbit"),
        StrategySpec("parked", "no attack: stands still (the shape-manipulation experiment's target)",
                     f"{_SUITE}:Parked"),
    )
}


def strategy_names() -> list[str]:
    """The registered names, in registration order."""
    return list(_REGISTRY)


def strategy_specs() -> list[StrategySpec]:
    return list(_REGISTRY.values())


_FILE_MODULES: dict[Path, ModuleType] = {}


def _module_from_file(path_text: str) -> ModuleType:
    path = Path(path_text).expanduser()
    if not path.is_file():
        raise StrategyError(f"attacker strategy file {path_text!r} does not exist")
    path = path.resolve()
    cached = _FILE_MODULES.get(path)
    if cached is not None:
        return cached
    mod_name = f"formpursuit_user_strategy_{hashlib.sha1(str(path).encode()).hexdigest()[:12]}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise StrategyError(f"attacker strategy file {path_text!r} is not a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module  # dataclasses and pickling look classes up here
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # any error of the user's file, reported on one line
        del sys.modules[mod_name]
        raise StrategyError(f"attacker strategy file {path_text!r} failed to import "
                            f"({type(exc).__name__}: {exc})") from None
    _FILE_MODULES[path] = module
    return module


def _module(name: str) -> ModuleType:
    try:
        return importlib.import_module(name)
    except Exception as exc:  # ImportError, or any error while the module runs
        raise StrategyError(f"attacker strategy module {name!r} cannot be imported "
                            f"({type(exc).__name__}: {exc})") from None


def strategy_class(spec: str) -> type[AttackerStrategy]:
    """The class a strategy text names (module doc), checked to be an :class:`AttackerStrategy`."""
    text = spec.strip()
    entry = _REGISTRY.get(text)
    target = entry.target if entry is not None else text
    if ":" not in target:
        raise StrategyError(f"unknown attacker strategy {spec!r} (registered: {', '.join(_REGISTRY)}; "
                            "or module:Class, or path/to/file.py:Class)")
    where, _, cls_name = target.rpartition(":")
    if not where or not cls_name:
        raise StrategyError(f"attacker strategy {spec!r}: expected module:Class or file.py:Class")
    module = _module_from_file(where) if where.endswith(".py") else _module(where)
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise StrategyError(f"attacker strategy {spec!r}: {where} defines no {cls_name!r}")
    if not (isinstance(cls, type) and issubclass(cls, AttackerStrategy)):
        raise StrategyError(f"attacker strategy {spec!r}: {cls_name} is not an attacker strategy (subclass "
                            "formpursuit.world.strategy.AttackerStrategy)")
    return cls


def make_strategy(cfg: Config, spec: str | None = None, params: dict[str, Any] | None = None
                  ) -> AttackerStrategy:
    """The strategy ``cfg.attacker.strategy`` (or ``spec``) with ``cfg.attacker.params`` (or ``params``),
    built for the world of ``cfg``."""
    text = cfg.attacker.strategy if spec is None else spec
    kwargs = dict(cfg.attacker.params if params is None else params)
    cls = strategy_class(text)
    try:
        return cls(cfg, **kwargs)
    except StrategyError:
        raise
    except (TypeError, ValueError) as exc:
        raise StrategyError(f"attacker strategy {text!r} cannot be built with parameters {kwargs}: "
                            f"{exc}") from None


def attacker_rngs(seed: int, episodes: int, offset: int = 0) -> list[np.random.Generator]:
    """The attacker's own generator for episodes ``offset .. offset + episodes - 1`` of ``seed``: a stream
    of each episode's seed, disjoint from its initial conditions (``sim.batched.episode_rngs``), the same in
    any batch split and in any worker process."""
    return [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(offset + k, ATTACKER_STREAM)))
            for k in range(episodes)]


__all__ = [
    "ATTACKER_STREAM",
    "StrategyError",
    "StrategySpec",
    "attacker_rngs",
    "make_strategy",
    "strategy_class",
    "strategy_names",
    "strategy_specs",
]
