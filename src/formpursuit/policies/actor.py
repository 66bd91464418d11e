"""Torch-free inference of the learned actor network, and the ``actor`` policy built on it.

Robots and the evaluation run without torch: the training code (``formpursuit.learn.nets``) exports the actor
to a small ``.npz`` file of numpy arrays, and :class:`NumpyActor` evaluates it.  The file format (version 1):

==================  =========================================================================
``format``          the string ``"formpursuit.actor"``
``version``         format version, 1
``activation``      hidden activation, ``"tanh"`` or ``"relu"``
``input_transform`` ``"raw"``: input ``x = [theta (5), s_a (4)]`` (the paper's 9 numbers);
                    ``"phi_sincos"``: ``phi`` replaced by ``cos phi, sin phi`` (10 numbers);
                    ``"phi_sincos_n"``: ``phi_sincos`` and then the team size ``n`` (11 numbers)
``in_offset``       ``[d_in]``: the network sees ``(x - in_offset) / in_scale``
``in_scale``        ``[d_in]``
``n_layers``        number of affine layers ``L``
``W{i}``, ``b{i}``  layer ``i``: ``[d_i, d_{i+1}]`` and ``[d_{i+1}]``, ``h_{i+1} = h_i @ W{i} + b{i}``
``bounded``         1: output ``out_scale * tanh(h_L)`` (within ``+-out_scale``); 0: ``out_scale * h_L``
``out_scale``       ``[5]``: usually the rate bounds ``a_max`` [m/s, m/s, rad/s, m/s, rad/s]
``scale_length``    optional: the characteristic length [m] of the world the actor was trained in
``scale_speed``     optional: its characteristic speed [m/s] (:mod:`formpursuit.settings.units`); without
                    both, the paper's field (1 m, 2 m/s)
``made_for``        optional: JSON of the similarity numbers of its training worlds
                    (:func:`formpursuit.settings.units.reference_of`); without it, the scenario suite
==================  =========================================================================

The network works in the units of its training world; :mod:`formpursuit.settings.units` serves it to any
similar world (``make_policy("actor", cfg)`` does this).

With ``raw`` and ``phi_sincos`` the actor never sees the number of defenders ``n``: each defender applies
it to its own ``theta_i``.  With ``phi_sincos_n`` it also sees ``n``, the size of the formation
``F(theta, n)`` its owner flies in (``Observation.team_size``: in a robot node the live team size), so one
network can act differently for 4 and for 10 defenders.  The new transform kept the format's version 1: the
file format is unchanged, and a reader that does not know a transform refuses the file by its name.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.settings.units import REFERENCE, Scale
from formpursuit.world.dynamics import Array
from formpursuit.world.formation import PHI, THETA_DIM

ACTOR_FORMAT = "formpursuit.actor"
ACTOR_FORMAT_VERSION = 1
ACTIVATIONS = ("tanh", "relu")
INPUT_TRANSFORMS = {"raw": THETA_DIM + 4, "phi_sincos": THETA_DIM + 5, "phi_sincos_n": THETA_DIM + 6}
"""Input transform name -> number of network inputs."""
TEAM_SIZE_TRANSFORMS = frozenset({"phi_sincos_n"})
"""The input transforms whose last input is the team size ``n``."""
STATE_DIM = 4


def team_size_input(n: Any, lead: tuple[int, ...]) -> Array:
    """The team size as a network input ``[*lead, 1]``: ``n`` a number or an array that broadcasts to the
    leading shape ``lead`` (one team size per sample); every value finite and >= 1."""
    if n is None:
        raise ValueError("this actor's input holds the team size n: pass n (the formation's size)")
    arr = np.asarray(n, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr < 1):
        raise ValueError(f"team size n must be finite and >= 1, got {n!r}")
    try:
        out = np.broadcast_to(arr, lead)
    except ValueError:
        raise ValueError(f"team size n of shape {arr.shape} does not broadcast to {lead}") from None
    return out[..., None]


def actor_features(theta: Array, s_a: Array, transform: str = "raw", n: Any = None) -> Array:
    """The network input before normalisation: ``theta [..., 5]``, ``s_a [..., 4]`` -> ``[..., d_in]``.

    Leading shapes broadcast against each other (``theta [B, n, 5]`` with ``s_a [B, 1, 4]``).  ``n``, the
    team size, is needed by the transforms of :data:`TEAM_SIZE_TRANSFORMS` (a number, or an array that
    broadcasts to the leading shape) and ignored by the others.
    """
    theta = np.asarray(theta, dtype=np.float64)
    s_a = np.asarray(s_a, dtype=np.float64)
    if theta.shape[-1] != THETA_DIM or s_a.shape[-1] != STATE_DIM:
        raise ValueError(f"expected theta [..., 5] and s_a [..., 4], got {theta.shape} and {s_a.shape}")
    lead = np.broadcast_shapes(theta.shape[:-1], s_a.shape[:-1])
    theta = np.broadcast_to(theta, (*lead, THETA_DIM))
    s_a = np.broadcast_to(s_a, (*lead, STATE_DIM))
    if transform == "raw":
        return np.concatenate([theta, s_a], axis=-1)
    if transform in ("phi_sincos", "phi_sincos_n"):
        phi = theta[..., PHI : PHI + 1]
        parts = [theta[..., :PHI], np.cos(phi), np.sin(phi), theta[..., PHI + 1 :], s_a]
        if transform == "phi_sincos_n":
            parts.append(team_size_input(n, lead))
        return np.concatenate(parts, axis=-1)
    raise ValueError(f"unknown input transform {transform!r} (known: {', '.join(INPUT_TRANSFORMS)})")


def _scalar(params: Mapping[str, Any], key: str) -> float:
    """A finite positive number stored as a 0-d array (the units of an exported file)."""
    value = np.asarray(params[key])
    if value.ndim != 0 or not np.issubdtype(value.dtype, np.number) or not np.isfinite(value) or value <= 0:
        raise ValueError(f"{key} must be one finite number > 0, got {value!r}")
    return float(value)


def _similarity_table(raw: Any) -> dict[str, list[float]]:
    """``made_for``: a non-empty JSON table of similarity number -> finite values."""
    try:
        made = json.loads(str(np.asarray(raw)))
        table = {str(k): [float(x) for x in v] for k, v in made.items()}
    except (ValueError, TypeError, AttributeError) as exc:
        raise ValueError(f"made_for is not a JSON table of similarity numbers ({exc})") from None
    if not table or any(not values or not all(np.isfinite(values)) for values in table.values()):
        raise ValueError("made_for must name at least one similarity number, each with finite values")
    return table


def _activation(name: str, x: NDArray[np.float64]) -> NDArray[np.float64]:
    if name == "tanh":
        return np.tanh(x)
    if name == "relu":
        return np.maximum(x, 0.0)
    raise ValueError(f"unknown activation {name!r} (known: {', '.join(ACTIVATIONS)})")


class NumpyActor:
    """The exported actor ``theta' = pi(theta, s_a)``, evaluated in float64 numpy, batched over any shape."""

    def __init__(self, params: Mapping[str, Any]) -> None:
        fmt = str(np.asarray(params.get("format", "")))
        if fmt != ACTOR_FORMAT:
            raise ValueError(f"not an exported actor (format {fmt!r}, expected {ACTOR_FORMAT!r})")
        version = int(np.asarray(params["version"]))
        if version != ACTOR_FORMAT_VERSION:
            raise ValueError(f"unsupported actor format version {version} (reads {ACTOR_FORMAT_VERSION})")
        self.activation = str(np.asarray(params["activation"]))
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {self.activation!r}")
        self.input_transform = str(np.asarray(params["input_transform"]))
        if self.input_transform not in INPUT_TRANSFORMS:
            raise ValueError(f"unknown input transform {self.input_transform!r} "
                             f"(known: {', '.join(INPUT_TRANSFORMS)})")
        self.bounded = bool(int(np.asarray(params["bounded"])))
        n_layers = int(np.asarray(params["n_layers"]))
        self.weights = [np.asarray(params[f"W{i}"], dtype=np.float64) for i in range(n_layers)]
        self.biases = [np.asarray(params[f"b{i}"], dtype=np.float64) for i in range(n_layers)]
        self.in_offset = np.asarray(params["in_offset"], dtype=np.float64)
        self.in_scale = np.asarray(params["in_scale"], dtype=np.float64)
        self.out_scale = np.asarray(params["out_scale"], dtype=np.float64)
        d_in = INPUT_TRANSFORMS[self.input_transform]
        dims = [d_in]
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if w.ndim != 2 or w.shape[0] != dims[-1] or b.shape != (w.shape[1],):
                raise ValueError(f"layer {i}: weight {w.shape} / bias {b.shape} mismatch width {dims[-1]}")
            dims.append(w.shape[1])
        if dims[-1] != THETA_DIM:
            raise ValueError(f"the last layer has {dims[-1]} outputs, expected {THETA_DIM}")
        if self.in_offset.shape != (d_in,) or self.in_scale.shape != (d_in,):
            raise ValueError(f"in_offset/in_scale must have shape ({d_in},)")
        if np.any(self.in_scale <= 0) or self.out_scale.shape != (THETA_DIM,):
            raise ValueError("in_scale must be positive and out_scale must have shape (5,)")
        self.dims = tuple(dims)
        if ("scale_length" in params) != ("scale_speed" in params):
            raise ValueError("scale_length and scale_speed go together")
        if "scale_length" in params:
            self.scale = Scale(_scalar(params, "scale_length"), _scalar(params, "scale_speed"))
        else:
            self.scale = REFERENCE
        """The characteristic units of the world the actor was trained in."""
        self.made_for: dict[str, list[float]] | None = None
        """The similarity numbers of its training worlds (``None``: unknown, take the scenario suite)."""
        if "made_for" in params:
            self.made_for = _similarity_table(params["made_for"])

    @classmethod
    def load(cls, path: str | Path) -> NumpyActor:
        """Read an exported actor ``.npz`` (no pickles)."""
        with np.load(path, allow_pickle=False) as f:
            return cls({k: f[k] for k in f.files})

    @property
    def uses_team_size(self) -> bool:
        """Whether the network sees the team size (then every call needs ``n``)."""
        return self.input_transform in TEAM_SIZE_TRANSFORMS

    def __call__(self, theta: Array, s_a: Array, n: Any = None) -> Array:
        """Shape rates ``theta' [..., 5]`` for ``theta [..., 5]`` and ``s_a [..., 4]`` (shapes broadcast);
        ``n``: the team size, needed when :attr:`uses_team_size` (ignored otherwise)."""
        x = actor_features(theta, s_a, self.input_transform, n)
        h = (x - self.in_offset) / self.in_scale
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ w + b
            if i < last:
                h = _activation(self.activation, h)
        if self.bounded:
            h = np.tanh(h)
        return np.asarray(self.out_scale * h)


class ActorPolicy(Policy):
    """The learned actor as a shape policy: defender ``i`` gets ``pi(theta_i, s_a)``, or
    ``pi(theta_i, s_a, n)`` with ``n = Observation.team_size`` for an actor that sees the team size.

    In the actor's own units (:attr:`NumpyActor.scale`); ``make_policy("actor", cfg)`` wraps it for the
    units of ``cfg``.
    """

    name = "actor"

    def __init__(self, actor: NumpyActor) -> None:
        self.actor = actor

    @classmethod
    def from_file(cls, path: str | Path) -> ActorPolicy:
        return cls(NumpyActor.load(path))

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        theta_dot = self.actor(obs.theta, obs.attacker[:, None, :], obs.team_size)  # [B, n, 5]
        return PolicyAction(theta_dot=theta_dot, u=None)
