"""Torch networks of the imitation-learning scheme (Section III-C): model networks and the actor.

This is the only module of the core that needs torch (training needs it; simulation, evaluation and
the robots do not: they use :mod:`formpursuit.policies.actor` and
:class:`formpursuit.world.attacker.AnalyticAttackerModel`).  The attacker's known structure is not
re-written here: the structured model evaluates the world's own eq. 1, saturation and exact step on torch
tensors (:func:`formpursuit.world.attacker.eq1` with :func:`formpursuit.world.dynamics.torch_ops`).

- :class:`StructuredModel` (SN): the attacker's known dynamics around exactly four trainable numbers
  ``phi = [k_ap, k_ad, r_safe, r_avo]`` (docs/paper.md #7).  Parameterised as
  ``[log k_ap, log k_ad, log r_safe, log(r_avo - r_safe)]`` so the physical values stay positive with
  ``r_avo > r_safe``, and so that one Adam step changes each by about ``lr`` *relative* (the four numbers
  differ by an order of magnitude; in log space one learning rate suits them all).
- :class:`FCModel` (FCN): a small fully connected network predicting the state increment, the paper's
  comparison for Fig. 4a.
- :class:`ActorNet`: ``(theta, s_a)`` (9 numbers) -> 18 -> 18 -> ``theta'`` (5), tanh, output
  ``a_max * tanh`` so every output is within the rate bounds (docs/paper.md #8).  It never sees ``n``,
  except with the input transform ``phi_sincos_n`` (the team size as an 11th input).
- Weighted losses ``l^m = sum ds^T W^m ds`` and ``l^pi = sum dtheta'^T W^pi dtheta'`` with diagonal weights,
  Adam/SGD with the paper's learning rates (``alpha_m = 0.01``, ``alpha_pi = 0.001``; docs/paper.md #7).
- Export of the actor to the ``.npz`` format read by :class:`formpursuit.policies.actor.NumpyActor`, and of
the
  structured model's four numbers.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor, nn

from formpursuit.policies.actor import (
    ACTIVATIONS,
    ACTOR_FORMAT,
    ACTOR_FORMAT_VERSION,
    INPUT_TRANSFORMS,
    TEAM_SIZE_TRANSFORMS,
    NumpyActor,
)
from formpursuit.settings.config import AttackerConfig, Config
from formpursuit.settings.units import Scale
from formpursuit.world.attacker import AnalyticAttackerModel, AttackerParams, eq1
from formpursuit.world.dynamics import Array, integrate, step_gains, torch_ops
from formpursuit.world.formation import PHI, THETA_DIM

ALPHA_M = 0.01
"""Learning rate of the model network (docs/paper.md #7: the paper's text swaps the two names)."""
ALPHA_PI = 0.001
"""Learning rate of the actor network."""

STRUCTURED_FORMAT = "formpursuit.structured_model"
STRUCTURED_FORMAT_VERSION = 1
PARAM_NAMES = ("k_ap", "k_ad", "r_safe", "r_avo")

Reduction = Literal["sum", "mean", "none"]
OptimizerKind = Literal["adam", "sgd"]


@contextmanager
def _seeded(seed: int | None) -> Iterator[None]:
    """Run a block under a fixed torch seed without touching the global generator."""
    if seed is None:
        yield
        return
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield


def as_tensor(x: Array | Tensor, dtype: torch.dtype) -> Tensor:
    if isinstance(x, Tensor):
        return x.to(dtype)
    return torch.as_tensor(np.asarray(x), dtype=dtype)


def default_model_weights(drag: float, dt: float) -> NDArray[np.float64]:
    """Diagonal of ``W^m`` that makes position and velocity errors comparable.

    Over one step an input error ``du`` moves the velocity by ``b_v du`` and the position by ``b_p du``
    (``b_v = (1 - e^{-C dt}) / C``, ``b_p = (dt - b_v) / C``, so ``b_p ~ b_v dt / 2``).  Weighting the
    squared errors by ``1 / (2 b^2)`` makes each sample's loss the squared input error ``|du|^2``
    [(m/s^2)^2], with position and velocity contributing equally.  The gains are
    :func:`formpursuit.world.dynamics.step_gains` in their ``expm1`` form.
    """
    g = step_gains(drag, dt, expm1=True)
    b_v, b_p = g.b_v, g.b_p
    return np.array([0.5 / b_p**2, 0.5 / b_p**2, 0.5 / b_v**2, 0.5 / b_v**2])


def default_actor_weights(a_max: Sequence[float]) -> NDArray[np.float64]:
    """Diagonal of ``W^pi``: ``1 / a_max^2``, so each rate component's error is relative to its bound."""
    a = np.asarray(a_max, dtype=np.float64)
    return np.asarray(1.0 / a**2)


def _weights(given: Sequence[float] | None, default: NDArray[np.float64]) -> NDArray[np.float64]:
    w = default if given is None else np.asarray(given, dtype=np.float64)
    if w.shape != default.shape or np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError(f"loss weights must be {default.shape[0]} finite numbers >= 0, got {given}")
    return w


def weighted_sq_error(diff: Tensor, weights: Tensor, reduction: Reduction = "sum") -> Tensor:
    """``sum_k diff_k^T diag(weights) diff_k`` over the batch (the paper's loss) or its mean over samples."""
    per_sample = (diff * diff * weights).sum(dim=-1)
    if reduction == "sum":
        return per_sample.sum()
    if reduction == "mean":
        return per_sample.mean()
    if reduction == "none":
        return per_sample
    raise ValueError(f"unknown reduction {reduction!r} (sum, mean or none)")


# --------------------------------------------------------------------------------------------------------
# Model networks
# --------------------------------------------------------------------------------------------------------


class _AttackerNetBase(nn.Module):
    """Shared interface: ``forward(s_a, s_d) -> s_a_next`` in torch, ``predict`` in numpy.

    ``predict`` makes any subclass an :class:`formpursuit.world.attacker.AttackerModel`, so the expert's
    prediction can use it in place of the analytic model.
    """

    loss_weights: Tensor

    def __init__(self, dtype: torch.dtype) -> None:
        super().__init__()
        self.dtype = dtype

    def predict(self, s_a: Array, s_d: Array) -> Array:
        """Next attacker state ``[..., 4]`` (float64 numpy) from ``s_a [..., 4]`` and ``s_d [..., 4]``."""
        with torch.no_grad():
            out = self(as_tensor(s_a, self.dtype), as_tensor(s_d, self.dtype))
        return np.asarray(out.detach().cpu().numpy(), dtype=np.float64)


class StructuredModel(_AttackerNetBase):
    """Structured network ``m(s_a, s_d | phi) = h_a(s_a, g_a(s_a, s_d | phi))`` with ``phi`` = 4 numbers.

    ``s_a = [p_a, v_a]``, ``s_d`` = nearest defender's state (only its position enters eq. 1).  The
    attacker's dynamics (``u_max``, ``drag`` ``C_a``, step ``dt``) are known and fixed.
    """

    def __init__(
        self,
        init: AttackerParams,
        u_max: float,
        drag: float,
        dt: float,
        loss_weights: Sequence[float] | None = None,
        dtype: torch.dtype = torch.float64,
    ) -> None:
        super().__init__(dtype)
        if not (init.r_avo > init.r_safe > 0):
            raise ValueError(f"need r_avo > r_safe > 0, got {init}")
        self.u_max = float(u_max)
        self.drag = float(drag)
        self.dt = float(dt)
        floor = 1e-6  # k_ap or k_ad = 0 would be log(0)
        raw = [
            math.log(max(init.k_ap, floor)),
            math.log(max(init.k_ad, floor)),
            math.log(init.r_safe),
            math.log(init.r_avo - init.r_safe),
        ]
        self.raw = nn.Parameter(torch.tensor(raw, dtype=dtype))
        w = _weights(loss_weights, default_model_weights(drag, dt))
        self.register_buffer("loss_weights", torch.as_tensor(w, dtype=dtype))

    @classmethod
    def from_config(
        cls,
        cfg: AttackerConfig,
        dt: float,
        init: AttackerParams | None = None,
        loss_weights: Sequence[float] | None = None,
        dtype: torch.dtype = torch.float64,
    ) -> StructuredModel:
        """Known dynamics from ``cfg``; initial guess ``init`` (default: the config's own four numbers)."""
        guess = AttackerParams.from_config(cfg) if init is None else init
        return cls(guess, cfg.u_max, cfg.drag, dt, loss_weights=loss_weights, dtype=dtype)

    def phi(self) -> Tensor:
        """The physical parameters ``[k_ap, k_ad, r_safe, r_avo]`` as a differentiable tensor ``[4]``."""
        e = torch.exp(self.raw)
        return torch.stack([e[0], e[1], e[2], e[2] + e[3]])

    def params(self) -> AttackerParams:
        """The current four numbers as floats."""
        k_ap, k_ad, r_safe, r_avo = (float(x) for x in self.phi().detach().cpu())
        return AttackerParams(k_ap=k_ap, k_ad=k_ad, r_safe=r_safe, r_avo=r_avo)

    def set_params(self, params: AttackerParams) -> None:
        with torch.no_grad():
            self.raw.copy_(StructuredModel(params, self.u_max, self.drag, self.dt, dtype=self.dtype).raw)

    def control(self, s_a: Tensor, s_d: Tensor) -> Tensor:
        """Eq. 1 (corrected, docs/paper.md #1) with the learned numbers: attacker input ``[..., 2]``
        [m/s^2]."""
        k_ap, k_ad, r_safe, r_avo = self.phi().unbind()
        return eq1(s_a[..., :2], s_d[..., :2], k_ap, k_ad, r_safe, r_avo, self.u_max, torch_ops())

    def forward(self, s_a: Tensor, s_d: Tensor) -> Tensor:
        u = self.control(s_a, s_d)
        p, v = integrate(s_a[..., :2], s_a[..., 2:], u, self.drag, self.dt)
        return torch.cat([p, v], dim=-1)

    def to_analytic(self) -> AnalyticAttackerModel:
        """The numpy model with the learned numbers (fast, torch-free; same predictions)."""
        return AnalyticAttackerModel(self.params(), self.u_max, self.drag, self.dt)


class FCModel(_AttackerNetBase):
    """Fully connected comparison network: ``[s_a, s_d]`` (8) -> ``hidden`` (tanh) -> 4 = state increment.

    Inputs are divided by fixed scales (positions by ``pos_scale``, velocities by ``v_max``); the outputs
    are multiplied by the typical one-step increments (``v_max dt`` for position, ``v_max (1 - e^{-C dt})``
    for velocity), so a freshly initialised network predicts increments of the right size.
    """

    def __init__(
        self,
        u_max: float,
        drag: float,
        dt: float,
        hidden: int = 16,
        pos_scale: float = 10.0,
        loss_weights: Sequence[float] | None = None,
        seed: int | None = None,
        dtype: torch.dtype = torch.float64,
    ) -> None:
        super().__init__(dtype)
        v_max = u_max / drag
        with _seeded(seed):
            self.net = nn.Sequential(nn.Linear(8, hidden), nn.Tanh(), nn.Linear(hidden, 4)).to(dtype)
        in_scale = [pos_scale, pos_scale, v_max, v_max] * 2
        dv = v_max * step_gains(drag, dt, expm1=True).one_minus_decay
        out_scale = [v_max * dt, v_max * dt, dv, dv]
        self.register_buffer("in_scale", torch.tensor(in_scale, dtype=dtype))
        self.register_buffer("out_scale", torch.tensor(out_scale, dtype=dtype))
        w = _weights(loss_weights, default_model_weights(drag, dt))
        self.register_buffer("loss_weights", torch.as_tensor(w, dtype=dtype))

    @classmethod
    def from_config(
        cls, cfg: AttackerConfig, dt: float, hidden: int = 16, seed: int | None = None,
        dtype: torch.dtype = torch.float64, length: float = 1.0,
    ) -> FCModel:
        """``length``: the world's characteristic length (``r_cap``); positions are scaled by 10 of it."""
        return cls(cfg.u_max, cfg.drag, dt, hidden=hidden, pos_scale=10.0 * length, seed=seed, dtype=dtype)

    in_scale: Tensor
    out_scale: Tensor

    def forward(self, s_a: Tensor, s_d: Tensor) -> Tensor:
        x = torch.cat([s_a, s_d], dim=-1) / self.in_scale
        return s_a + self.net(x) * self.out_scale


AttackerNet = StructuredModel | FCModel


def model_loss(
    model: AttackerNet,
    s_a: Array | Tensor,
    s_d: Array | Tensor,
    s_a_next: Array | Tensor,
    weights: Array | Tensor | None = None,
    reduction: Reduction = "sum",
) -> Tensor:
    """``l^m = sum ds^T W^m ds``, ``ds = s_a_next - m(s_a, s_d)`` (default: ``model.loss_weights``)."""
    dt_ = model.dtype
    pred = model(as_tensor(s_a, dt_), as_tensor(s_d, dt_))
    w = model.loss_weights if weights is None else as_tensor(weights, dt_)
    return weighted_sq_error(as_tensor(s_a_next, dt_) - pred, w, reduction)


# --------------------------------------------------------------------------------------------------------
# Actor network
# --------------------------------------------------------------------------------------------------------


def default_actor_normalisation(cfg: Config, input_transform: str = "raw") -> tuple[Array, Array]:
    """Fixed ``(offset, scale)`` that map the actor's raw inputs to roughly ``[-1, 1]``.

    Positions by the field's half sizes, ``phi`` by ``pi``, ``zeta`` around the middle of its range, ``beta``
    by ``beta_max / 2``, the attacker's velocity by its top speed; the team size (``phi_sincos_n``) around
    the middle of the run's team sizes (``train.defenders``, ``team_sizes``, ``validate_defenders``) by half
    their range (at least 1).
    """
    hx, hy = cfg.world.field_x / 2, cfg.world.field_y / 2
    f = cfg.formation
    z_mid, z_half = (f.zeta_min + f.zeta_max) / 2, max((f.zeta_max - f.zeta_min) / 2, 1e-3 * cfg.world.r_cap)
    va = cfg.attacker.v_max
    off_theta = [0.0, 0.0, 0.0, z_mid, 0.0]
    sc_theta = [hx, hy, math.pi, z_half, f.beta_max / 2]
    off_n: list[float] = []
    sc_n: list[float] = []
    if input_transform in ("phi_sincos", "phi_sincos_n"):
        off_theta = [0.0, 0.0, 0.0, 0.0, z_mid, 0.0]
        sc_theta = [hx, hy, 1.0, 1.0, z_half, f.beta_max / 2]
        if input_transform == "phi_sincos_n":
            t = cfg.train
            sizes = [t.defenders, *t.team_sizes, *t.validate_defenders]
            off_n = [(min(sizes) + max(sizes)) / 2]
            sc_n = [max((max(sizes) - min(sizes)) / 2, 1.0)]
    elif input_transform != "raw":
        raise ValueError(f"unknown input transform {input_transform!r}")
    offset = np.array([*off_theta, 0.0, 0.0, 0.0, 0.0, *off_n])
    scale = np.array([*sc_theta, hx, hy, va, va, *sc_n])
    return offset, scale


def actor_features_t(theta: Tensor, s_a: Tensor, transform: str, n: Tensor | None = None) -> Tensor:
    """Torch mirror of :func:`formpursuit.policies.actor.actor_features` (``n``: the team size, a tensor
    that broadcasts to the leading shape, for the transforms that see it)."""
    lead = torch.broadcast_shapes(theta.shape[:-1], s_a.shape[:-1])
    theta = theta.expand(*lead, THETA_DIM)
    s_a = s_a.expand(*lead, 4)
    if transform == "raw":
        return torch.cat([theta, s_a], dim=-1)
    if transform in ("phi_sincos", "phi_sincos_n"):
        phi = theta[..., PHI : PHI + 1]
        parts = [theta[..., :PHI], torch.cos(phi), torch.sin(phi), theta[..., PHI + 1 :], s_a]
        if transform == "phi_sincos_n":
            if n is None:
                raise ValueError("this actor's input holds the team size n: pass n (the formation's size)")
            parts.append(n.to(theta.dtype).expand(lead).unsqueeze(-1))
        return torch.cat(parts, dim=-1)
    raise ValueError(f"unknown input transform {transform!r}")


class ActorNet(nn.Module):
    """``pi^net(theta, s_a | psi)``: MLP 9 -> 18 -> 18 -> 5 (docs/paper.md #8); output ``a_max * tanh``
    (``bounded``).

    tanh rather than ReLU: the rate feeds the reference velocity ``dF/dtheta theta'`` of every defender, so
    a smooth policy avoids chattering references; with inputs normalised to about ``[-1, 1]`` a tanh MLP of
    this size trains well, and the same nonlinearity bounds the output.
    """

    in_offset: Tensor
    in_scale: Tensor
    out_scale: Tensor
    loss_weights: Tensor

    def __init__(
        self,
        a_max: Sequence[float],
        hidden: Sequence[int] = (18, 18),
        activation: str = "tanh",
        input_transform: str = "raw",
        in_offset: Sequence[float] | Array | None = None,
        in_scale: Sequence[float] | Array | None = None,
        bounded: bool = True,
        loss_weights: Sequence[float] | None = None,
        seed: int | None = None,
        dtype: torch.dtype = torch.float64,
    ) -> None:
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {activation!r} (known: {', '.join(ACTIVATIONS)})")
        if input_transform not in INPUT_TRANSFORMS:
            raise ValueError(f"unknown input transform {input_transform!r}")
        if len(a_max) != THETA_DIM or min(a_max) <= 0:
            raise ValueError(f"a_max must be 5 positive bounds, got {a_max}")
        self.dtype = dtype
        self.activation = activation
        self.input_transform = input_transform
        self.bounded = bounded
        d_in = INPUT_TRANSFORMS[input_transform]
        dims = [d_in, *hidden, THETA_DIM]
        with _seeded(seed):
            self.layers = nn.ModuleList(nn.Linear(a, b).to(dtype) for a, b in itertools.pairwise(dims))
        off = np.zeros(d_in) if in_offset is None else np.asarray(in_offset, dtype=np.float64)
        sc = np.ones(d_in) if in_scale is None else np.asarray(in_scale, dtype=np.float64)
        if off.shape != (d_in,) or sc.shape != (d_in,) or np.any(sc <= 0):
            raise ValueError(f"in_offset/in_scale must have shape ({d_in},) and the scales must be > 0")
        self.register_buffer("in_offset", torch.as_tensor(off, dtype=dtype))
        self.register_buffer("in_scale", torch.as_tensor(sc, dtype=dtype))
        self.register_buffer("out_scale", torch.as_tensor(np.asarray(a_max, dtype=np.float64), dtype=dtype))
        w = _weights(loss_weights, default_actor_weights(a_max))
        self.register_buffer("loss_weights", torch.as_tensor(w, dtype=dtype))

    @classmethod
    def from_config(
        cls,
        cfg: Config,
        hidden: Sequence[int] = (18, 18),
        activation: str = "tanh",
        input_transform: str = "raw",
        seed: int | None = None,
        dtype: torch.dtype = torch.float64,
    ) -> ActorNet:
        """Bounds ``cfg.rates.a_max`` and the fixed normalisation of :func:`default_actor_normalisation`."""
        off, sc = default_actor_normalisation(cfg, input_transform)
        return cls(
            cfg.rates.a_max, hidden=hidden, activation=activation, input_transform=input_transform,
            in_offset=off, in_scale=sc, seed=seed, dtype=dtype,
        )

    def linears(self) -> list[nn.Linear]:
        """The affine layers, input to output."""
        out = []
        for layer in self.layers:
            assert isinstance(layer, nn.Linear)
            out.append(layer)
        return out

    def set_input_normalisation(self, offset: Array, scale: Array) -> None:
        """Replace the fixed normalisation (e.g. by a data set's mean and std, floored)."""
        off = as_tensor(offset, self.dtype)
        sc = as_tensor(scale, self.dtype)
        if off.shape != self.in_offset.shape or sc.shape != self.in_scale.shape or bool((sc <= 0).any()):
            raise ValueError("offset/scale: wrong shape or non-positive scale")
        self.in_offset.copy_(off)
        self.in_scale.copy_(sc)

    @property
    def uses_team_size(self) -> bool:
        """Whether the network sees the team size (then every call needs ``n``)."""
        return self.input_transform in TEAM_SIZE_TRANSFORMS

    def team_size(self, n: Array | Tensor | float | None) -> Tensor | None:
        """``n`` as a tensor when this actor sees it (checked finite and >= 1), else ``None``."""
        if not self.uses_team_size:
            return None
        if n is None:
            raise ValueError("this actor's input holds the team size n: pass n (the formation's size)")
        t = as_tensor(n, self.dtype) if isinstance(n, Tensor) else torch.as_tensor(
            np.asarray(n, dtype=np.float64), dtype=self.dtype)
        if not bool(torch.isfinite(t).all()) or bool((t < 1).any()):
            raise ValueError(f"team size n must be finite and >= 1, got {n!r}")
        return t

    def forward(self, theta: Tensor, s_a: Tensor, n: Array | Tensor | float | None = None) -> Tensor:
        x = actor_features_t(theta, s_a, self.input_transform, self.team_size(n))
        h = (x - self.in_offset) / self.in_scale
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            h = layer(h)
            if i < last:
                h = torch.tanh(h) if self.activation == "tanh" else torch.relu(h)
        if self.bounded:
            h = torch.tanh(h)
        return h * self.out_scale

    def act(self, theta: Array, s_a: Array, n: Array | float | None = None) -> Array:
        """Numpy in, numpy out (float64), no gradient; ``n`` the team size (needed when
        :attr:`uses_team_size`)."""
        with torch.no_grad():
            out = self(as_tensor(theta, self.dtype), as_tensor(s_a, self.dtype), n)
        return np.asarray(out.cpu().numpy(), dtype=np.float64)


def actor_loss(
    actor: ActorNet,
    theta: Array | Tensor,
    s_a: Array | Tensor,
    theta_dot: Array | Tensor,
    weights: Array | Tensor | None = None,
    reduction: Reduction = "sum",
    n: Array | Tensor | None = None,
) -> Tensor:
    """``l^pi = sum dtheta'^T W^pi dtheta'`` with ``dtheta' = theta'* - pi^net(theta, s_a)`` (``n``: each
    sample's team size, for an actor that sees it)."""
    dt_ = actor.dtype
    pred = actor(as_tensor(theta, dt_), as_tensor(s_a, dt_), n)
    w = actor.loss_weights if weights is None else as_tensor(weights, dt_)
    return weighted_sq_error(as_tensor(theta_dot, dt_) - pred, w, reduction)


# --------------------------------------------------------------------------------------------------------
# Optimisation
# --------------------------------------------------------------------------------------------------------


def make_optimizer(module: nn.Module, lr: float, kind: OptimizerKind = "adam") -> torch.optim.Optimizer:
    """Adam (default) or plain SGD over the module's parameters."""
    if kind == "adam":
        return torch.optim.Adam(module.parameters(), lr=lr)
    if kind == "sgd":
        return torch.optim.SGD(module.parameters(), lr=lr)
    raise ValueError(f"unknown optimiser {kind!r} (adam or sgd)")


def model_optimizer(
    model: AttackerNet, lr: float = ALPHA_M, kind: OptimizerKind = "adam"
) -> torch.optim.Optimizer:
    return make_optimizer(model, lr, kind)


def actor_optimizer(
    actor: ActorNet, lr: float = ALPHA_PI, kind: OptimizerKind = "adam"
) -> torch.optim.Optimizer:
    return make_optimizer(actor, lr, kind)


def _step(loss: Tensor, optimizer: torch.optim.Optimizer) -> float:
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return float(loss.detach())


def model_train_step(
    model: AttackerNet,
    optimizer: torch.optim.Optimizer,
    batch: Mapping[str, Array],
    weights: Array | None = None,
    reduction: Reduction = "sum",
) -> float:
    """One gradient step on a model-buffer mini-batch ``{s_a, s_d, s_a_next}``; returns the loss before it."""
    loss = model_loss(model, batch["s_a"], batch["s_d"], batch["s_a_next"], weights, reduction)
    return _step(loss, optimizer)


def actor_train_step(
    actor: ActorNet,
    optimizer: torch.optim.Optimizer,
    batch: Mapping[str, Array],
    weights: Array | None = None,
    reduction: Reduction = "sum",
) -> float:
    """One gradient step on an actor-buffer mini-batch ``{theta, s_a, theta_dot}`` (and ``n``, each
    sample's team size, for an actor that sees it); returns the prior loss."""
    loss = actor_loss(actor, batch["theta"], batch["s_a"], batch["theta_dot"], weights, reduction,
                      n=batch.get("n"))
    return _step(loss, optimizer)


# --------------------------------------------------------------------------------------------------------
# Export
# --------------------------------------------------------------------------------------------------------


def actor_to_dict(actor: ActorNet) -> dict[str, NDArray[Any]]:
    """The actor as plain numpy arrays in the format of :mod:`formpursuit.policies.actor` (version 1)."""
    out: dict[str, NDArray[Any]] = {
        "format": np.array(ACTOR_FORMAT),
        "version": np.array(ACTOR_FORMAT_VERSION),
        "activation": np.array(actor.activation),
        "input_transform": np.array(actor.input_transform),
        "bounded": np.array(int(actor.bounded)),
        "n_layers": np.array(len(actor.layers)),
        "in_offset": actor.in_offset.detach().cpu().double().numpy().copy(),
        "in_scale": actor.in_scale.detach().cpu().double().numpy().copy(),
        "out_scale": actor.out_scale.detach().cpu().double().numpy().copy(),
    }
    for i, layer in enumerate(actor.linears()):
        out[f"W{i}"] = layer.weight.detach().cpu().double().numpy().T.copy()
        out[f"b{i}"] = layer.bias.detach().cpu().double().numpy().copy()
    return out


def actor_from_dict(params: Mapping[str, Any], dtype: torch.dtype = torch.float64) -> ActorNet:
    """Rebuild a trainable :class:`ActorNet` from an exported dict (resuming or fine-tuning)."""
    ref = NumpyActor(params)  # validates the format
    actor = ActorNet(
        ref.out_scale.tolist(),
        hidden=list(ref.dims[1:-1]),
        activation=ref.activation,
        input_transform=ref.input_transform,
        in_offset=ref.in_offset,
        in_scale=ref.in_scale,
        bounded=ref.bounded,
        dtype=dtype,
    )
    with torch.no_grad():
        for layer, w, b in zip(actor.linears(), ref.weights, ref.biases, strict=True):
            layer.weight.copy_(torch.as_tensor(w.T, dtype=dtype))
            layer.bias.copy_(torch.as_tensor(b, dtype=dtype))
    return actor


def units_dict(scale: Scale, made_for: Mapping[str, Any] | None = None) -> dict[str, NDArray[Any]]:
    """The optional keys that say which world an exported actor or model was made in
    (:mod:`formpursuit.settings.units`): its characteristic units and, for an actor, its similarity
    numbers."""
    out = {"scale_length": np.array(scale.length), "scale_speed": np.array(scale.speed)}
    if made_for is not None:
        out["made_for"] = np.array(json.dumps({k: list(v) for k, v in made_for.items()}))
    return out


def save_actor(actor: ActorNet, path: str | Path, units: Mapping[str, NDArray[Any]] | None = None) -> None:
    """Write the exported actor to ``path`` (``.npz``; a few kB, no pickles), with ``units``
    (:func:`units_dict`) when given."""
    data: dict[str, Any] = {**actor_to_dict(actor), **(units or {})}
    np.savez_compressed(path, **data)


def structured_params_dict(model: StructuredModel) -> dict[str, NDArray[Any]]:
    """The structured model's four physical numbers and its known dynamics, as numpy scalars."""
    p = model.params()
    return {
        "format": np.array(STRUCTURED_FORMAT),
        "version": np.array(STRUCTURED_FORMAT_VERSION),
        "k_ap": np.array(p.k_ap),
        "k_ad": np.array(p.k_ad),
        "r_safe": np.array(p.r_safe),
        "r_avo": np.array(p.r_avo),
        "u_max": np.array(model.u_max),
        "drag": np.array(model.drag),
        "dt": np.array(model.dt),
    }


def save_structured_params(model: StructuredModel, path: str | Path,
                           units: Mapping[str, NDArray[Any]] | None = None) -> None:
    data: dict[str, Any] = {**structured_params_dict(model), **(units or {})}
    np.savez(path, **data)


def structured_from_dict(params: Mapping[str, Any], dtype: torch.dtype = torch.float64) -> StructuredModel:
    if str(np.asarray(params.get("format", ""))) != STRUCTURED_FORMAT:
        raise ValueError("not an exported structured model")
    if int(np.asarray(params["version"])) != STRUCTURED_FORMAT_VERSION:
        raise ValueError(f"unsupported structured-model format version {int(np.asarray(params['version']))}")
    init = AttackerParams(*(float(np.asarray(params[k])) for k in PARAM_NAMES))
    return StructuredModel(
        init,
        float(np.asarray(params["u_max"])),
        float(np.asarray(params["drag"])),
        float(np.asarray(params["dt"])),
        dtype=dtype,
    )


def load_structured_params(path: str | Path) -> StructuredModel:
    with np.load(path, allow_pickle=False) as f:
        return structured_from_dict({k: f[k] for k in f.files})


def perturbed_params(
    params: AttackerParams, rel: float | Sequence[float], rng: np.random.Generator
) -> AttackerParams:
    """Each number scaled by ``1 + U(-rel, rel)`` (a deliberately wrong guess), keeping ``r_avo > r_safe``."""
    rel_a = np.broadcast_to(np.asarray(rel, dtype=np.float64), (4,))
    f = 1.0 + rng.uniform(-rel_a, rel_a)
    k_ap, k_ad, r_safe, r_avo = np.array([params.k_ap, params.k_ad, params.r_safe, params.r_avo]) * f
    return AttackerParams(float(k_ap), float(k_ad), float(r_safe), float(max(r_avo, 1.01 * r_safe)))
