"""The core objects a node's parameters name: the configuration (``config``, ``scenario``) and the shape
policy (``policy``, ``weights``).  The core is imported when they are called, so a node that needs neither
(the safety layer) loads nothing of it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # names for annotations only
    from formpursuit.policies.base import Policy
    from formpursuit.settings.config import Config

__all__ = [
    "build_policy",
    "load_node_config",
]


def load_node_config(path: str, scenario: str) -> Config:
    """The core configuration named by the node parameters ``config`` (file or empty) and ``scenario``."""
    from formpursuit.settings.config import load_config

    return load_config(path or None, scenario=scenario or None)


def build_policy(name: str, cfg: Config, weights: str, warn: Callable[[str], None] | None = None) -> Policy:
    """The shape policy named by the node parameter ``policy``.

    Every name goes through ``formpursuit.policies.registry.make_policy``: ``actor`` and ``expert+actor``
    load the exported actor ``weights`` (an ``.npz``; empty: the one shipped with formpursuit) with numpy
    only, the baselines (``schedule``, ``static_arc``) and ``expert`` need no file.  A direct policy such as
    ``direct`` is refused by the agent's first tick.  ``warn`` hears the policy's start-up warnings (a
    world not similar to the one it was made for) instead of stderr.
    """
    import warnings

    from formpursuit.policies.registry import make_policy

    kwargs = {"weights": weights} if weights and name in ("actor", "expert+actor") else {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        policy = make_policy(name, cfg, **kwargs)
    for w in caught:
        if warn is not None:
            warn(str(w.message))
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    policy.prepare()  # e.g. the expert's compilation, before the first tick rather than in it
    return policy
