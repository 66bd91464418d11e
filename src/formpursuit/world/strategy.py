"""The attacker's strategy as a pluggable part of the world: what it sees, what it keeps, what it returns.

A strategy decides the attacker's planar input ``u_a`` [m/s^2] for a batch of episodes at once, from what a
real intruder could observe (:class:`AttackerView`): its own position and velocity, every defender's
position and velocity, and the time since its episode started.  It never sees the defenders' shape
estimates, their policy or the episode's seed.

Life cycle (the batched simulator, the ROS attacker node and the tests all drive it the same way):

- ``begin(batch, n)``: a batch of ``batch`` episodes with ``n`` defenders is about to run (allocate the
  per-episode memory, arrays with a leading axis of ``batch``);
- ``restart(rows, rngs)``: the episodes in batch rows ``rows`` start (or start again, in the learning loop),
  each with its own random generator (derived from the episode's seed, so a strategy's draws do not depend
  on the batch size or on the number of worker processes); reset their memory here;
- ``act(view)``: the inputs ``[B, 2]`` of the running episodes, whose rows are ``view.episode`` (finished
  episodes leave the view, so ``B`` shrinks).

Physical limits: the attacker is a damped double integrator with ``|u| <= u_max`` (top speed
``v_max = u_max / C``).  A strategy should return inputs within ``u_max``; the simulator and the attacker
node enforce the limit anyway (:func:`enforce_limit`: a longer input is scaled down to ``u_max``), and refuse
a non-finite input with a :class:`StrategyError` naming the strategy.

:class:`Eq1Strategy` is the paper's attacker (eq. 1 against the nearest defender, :mod:`.attacker`), the
default; the suite of harder strategies and the loader of a user's own are in :mod:`formpursuit.attackers`.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from formpursuit.world.attacker import AttackerParams, attacker_input, nearest_defender
from formpursuit.world.dynamics import EPS, Array, saturate, scaled_unit

if TYPE_CHECKING:
    from formpursuit.settings.config import Config
    from formpursuit.world.attacker import AttackerModel


class StrategyError(ValueError):
    """A strategy cannot be found, built or run as asked; the message names it and what is wrong."""


@dataclass(frozen=True)
class AttackerView:
    """What the attacker observes at one step, for ``B`` running episodes and ``n`` defenders (world frame,
    the protected disk's centre at the origin)."""

    position: Array
    """Own position ``[B, 2]`` [m]."""
    velocity: Array
    """Own velocity ``[B, 2]`` [m/s]."""
    defender_pos: Array
    """Every defender's position ``[B, n, 2]`` [m] (``n`` may be 0: no defender in sight)."""
    defender_vel: Array
    """Every defender's velocity ``[B, n, 2]`` [m/s]."""
    time_s: Array
    """Time since each episode started ``[B]`` [s]."""
    episode: np.ndarray
    """Row of each episode in the strategy's memory ``[B]`` (int), as given to ``begin`` / ``restart``."""

    @property
    def batch(self) -> int:
        return int(self.position.shape[0])

    @property
    def n(self) -> int:
        return int(self.defender_pos.shape[1])


LIMIT_TOLERANCE = 1e-9
"""Relative slack of :func:`enforce_limit`: an input longer than ``u_max`` by rounding only (a strategy that
saturated it already) is left as it is, bit for bit."""


def enforce_limit(u: Array, u_max: float) -> Array:
    """The attacker's inputs ``[..., 2]`` within its physical limit: each longer than ``u_max (1 + 1e-9)``
    is scaled down to ``u_max`` (:func:`formpursuit.world.dynamics.saturate`), the others are unchanged."""
    norm = np.linalg.norm(u, axis=-1)
    over = norm > u_max * (1.0 + LIMIT_TOLERANCE)
    if not over.any():
        return u
    out: Array = np.where(over[..., None], saturate(u, u_max), u)
    return out


def checked_input(name: str, u: Any, batch: int, u_max: float) -> Array:
    """A strategy's answer as finite float64 inputs ``[batch, 2]`` within ``u_max``, or a
    :class:`StrategyError` saying what is wrong with it."""
    try:
        arr = np.asarray(u, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise StrategyError(f"attacker strategy {name!r} returned no array of inputs ({exc})") from None
    if arr.shape != (batch, 2):
        raise StrategyError(f"attacker strategy {name!r} returned inputs of shape {arr.shape}, "
                            f"expected ({batch}, 2)")
    if not np.isfinite(arr).all():
        raise StrategyError(f"attacker strategy {name!r} returned a non-finite input")
    return enforce_limit(arr, u_max)


class AttackerStrategy(abc.ABC):
    """Base class of every attacker strategy (module doc for the life cycle).

    A subclass sets :attr:`name`, its parameters with their defaults in :attr:`defaults` (numbers; the
    command line and configuration files give them as ``attacker.params``), implements :meth:`act`, and,
    when it keeps memory, :meth:`begin` (allocate, call ``super().begin``) and :meth:`on_restart`.  It may
    check its parameters in :meth:`check` (raise :class:`StrategyError` or ``ValueError``).

    The world it plays in is read from the configuration once: :attr:`u_max`, :attr:`v_max`,
    :attr:`drag`, :attr:`dt`, :attr:`rho_p`, :attr:`r_cap`, the defenders' top speed :attr:`v_d_max`, and
    the characteristic length :attr:`L` (``rho_p / 2``) and time :attr:`T` (``L / v_d_max``) in which the
    suite's strategies state their parameters, so that they mean the same in every similar world.
    """

    name: ClassVar[str] = "strategy"
    defaults: ClassVar[Mapping[str, float]] = {}
    """Every parameter the strategy takes, with its default."""
    stateless: ClassVar[bool] = False
    """True when :meth:`act` keeps no memory and draws no random numbers (then any instance serves any
    batch, and the simulator may build one per step)."""

    def __init__(self, cfg: Config, **params: Any) -> None:
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            known = ", ".join(sorted(self.defaults)) or "none"
            raise StrategyError(f"attacker strategy {self.name!r}: unknown parameter {unknown[0]!r} "
                                f"(known: {known})")
        values: dict[str, float] = {}
        for key, default in self.defaults.items():
            value = params.get(key, default)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise StrategyError(f"attacker strategy {self.name!r}: parameter {key!r} must be a finite "
                                    f"number, got {value!r}")
            values[key] = float(value)
        self.params: dict[str, float] = values
        a, w = cfg.attacker, cfg.world
        self.cfg = cfg
        self.u_max = a.u_max
        self.drag = a.drag
        self.v_max = a.v_max
        self.dt = w.dt
        self.rho_p = w.rho_p
        self.r_cap = w.r_cap
        self.v_d_max = cfg.defender.v_max
        self.L = w.rho_p / 2  # formpursuit.settings.units.scale_of
        self.T = self.L / cfg.defender.v_max
        self.batch = 0
        self.n = 0
        self.rngs: list[np.random.Generator] = []
        try:
            self.check()
        except StrategyError:
            raise
        except ValueError as exc:
            raise StrategyError(f"attacker strategy {self.name!r}: {exc}") from None

    def check(self) -> None:  # noqa: B027 (optional hook)
        """Refuse impossible parameters (``self.params``) with a ``ValueError`` naming them."""

    def begin(self, batch: int, n: int) -> None:
        """A batch of ``batch`` episodes with ``n`` defenders is about to run: allocate per-episode memory
        (override, calling this first).  Every row starts with generator seed 0 until :meth:`restart`."""
        self.batch, self.n = batch, n
        self.rngs = [np.random.default_rng(0) for _ in range(batch)]

    def restart(self, rows: Sequence[int] | np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """The episodes of batch rows ``rows`` start now, each with its own generator ``rngs[k]``."""
        rows = np.asarray(rows, dtype=np.int64)
        if len(rngs) != rows.size:
            raise ValueError(f"restart: {rows.size} rows but {len(rngs)} generators")
        if rows.size and (rows.min() < 0 or rows.max() >= self.batch):
            raise ValueError(f"restart: rows must lie in [0, {self.batch}) (call begin first)")
        for r, g in zip(rows.tolist(), rngs, strict=True):
            self.rngs[r] = g
        self.on_restart(rows)

    def on_restart(self, rows: np.ndarray) -> None:  # noqa: B027 (optional hook)
        """Reset the memory of batch rows ``rows`` (their generators ``self.rngs[row]`` are fresh)."""

    @abc.abstractmethod
    def act(self, view: AttackerView) -> Array:
        """The input ``[view.batch, 2]`` [m/s^2] of every running episode."""

    def prediction_model(self, dt: float) -> AttackerModel | None:
        """A model of this strategy for the expert's prediction over steps of ``dt`` [s]
        (:class:`formpursuit.world.attacker.AttackerModel`: from the attacker's and the nearest defender's
        state), or ``None`` (the default): the expert keeps its own eq. 1 model."""
        return None

    # -- helpers for subclasses -----------------------------------------------------------------------
    def toward(self, direction: Array, speed: Array | float | None = None) -> Array:
        """The input that drives the attacker along ``direction [..., 2]`` (any length; zero: stop) at
        ``speed`` [m/s] (default: top speed): ``C v*``, whose steady state is the velocity ``v*``."""
        s = np.asarray(self.v_max if speed is None else np.minimum(speed, self.v_max), dtype=np.float64)
        return saturate(scaled_unit(direction, 1.0) * (self.drag * s)[..., None], self.u_max)

    def draw(self, rows: np.ndarray, fn: Any) -> np.ndarray:
        """``fn(generator)`` for each row's own generator, stacked: one draw per episode."""
        return np.array([fn(self.rngs[int(r)]) for r in rows])


def nearest_point(position: Array, defender_pos: Array) -> tuple[Array, Array]:
    """The nearest defender's position ``[B, 2]`` and distance ``[B]``; with no defender (``n = 0``) a point
    infinitely far away (distance ``inf``) so that no term pushes."""
    if defender_pos.shape[-2] == 0:
        far = np.full(position.shape, np.inf)
        return far, np.full(position.shape[:-1], np.inf)
    near, dist = nearest_defender(position, defender_pos)
    return np.take_along_axis(defender_pos, near[:, None, None], axis=1)[:, 0, :], dist


class Eq1Strategy(AttackerStrategy):
    """The paper's attacker (eq. 1, corrected, docs/paper.md #1): the pull toward the protected disk and the
    push away from the nearest defender, saturated at ``u_max``.  Its four numbers are the configuration's
    ``attacker.k_ap``, ``k_ad``, ``r_safe``, ``r_avo`` (they scale with the world); it has no parameters of
    its own and no memory."""

    name = "eq1"
    stateless = True

    def __init__(self, cfg: Config, **params: Any) -> None:
        super().__init__(cfg, **params)
        self.eq1 = AttackerParams.from_config(cfg.attacker)

    def act(self, view: AttackerView) -> Array:
        if view.n == 0:  # nobody to avoid: the pull alone
            return saturate(scaled_unit(-view.position, self.eq1.k_ap), self.u_max)
        near, _ = nearest_defender(view.position, view.defender_pos)
        p_near = np.take_along_axis(view.defender_pos, near[:, None, None], axis=1)[:, 0, :]
        return attacker_input(view.position, p_near, self.eq1, self.u_max)


__all__ = [
    "EPS",
    "LIMIT_TOLERANCE",
    "AttackerStrategy",
    "AttackerView",
    "Eq1Strategy",
    "StrategyError",
    "checked_input",
    "enforce_limit",
    "nearest_point",
]
