"""Imitation learning (Section III-C): a model network learns the attacker online, an actor imitates PSO.

The loop runs ``train.parallel_episodes`` episodes in one batch with the expert of
:mod:`formpursuit.policies.expert` as the executed policy (the actor in ``train.actor_drives`` slots, below),
its particles seeded by the actor (actor output, previous solution, Gaussians around the actor, uniform) and
its prediction made by the model network being learned.  Every step it stores

- model samples ``(s_a, s_d nearest, s_a next)`` from every active episode (not while the attacker is
  held by a wall, where eq. 1 does not describe its motion);
- actor samples ``(theta_i, s_a, theta_i'*)``, the PSO decision of each defender;

and every ``train.train_every`` steps it trains both networks on mini-batches of ``train.minibatch``, and
adds ``train.augment`` virtual problems (random shape parameters and attacker states solved by PSO).
Finished episodes restart at once, so the batch stays full.  ``out/`` receives ``losses.csv``, ``losses.png``
(as Fig. 4), ``checkpoint.pt`` (resumable), and the exported ``actor.npz`` and ``model.npz``.

Several attackers: ``train.scenarios`` x ``train.team_sizes`` split the batch into groups, each with its
scenario's configuration, its own expert and its own online structured model (the paper's online model
learning, once per attacker), all feeding one actor buffer.  Validation runs the actor on a suite
(``train.validate_scenarios`` with ``train.defenders``, the first of them with ``train.validate_defenders``)
and keeps the actor of the best score (mean or minimum success over chosen parts, ties: mean capture time;
:func:`selection_score`); ``losses.csv`` logs every part and ``snapshots/`` keeps the actor of every
validation.  ``train.actor_drives`` lets the actor drive some episodes while PSO still labels every step
(DAgger-style: the actor also learns the expert's answer in the states its own mistakes lead to);
``train.mirror_augment`` mirrors actor samples about the axes (the problem is symmetric).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from formpursuit.learn import nets
from formpursuit.learn.buffers import ReplayBuffer, actor_buffer, model_buffer
from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.policies.expert import ExpertPolicy
from formpursuit.progress import progress_wanted
from formpursuit.settings.config import Config, from_stored, with_scenario
from formpursuit.settings.units import REFERENCE, reference_of, scale_of
from formpursuit.sim.batched import Outcome, State, episode_rngs, initial_state, run_batch, step
from formpursuit.world.attacker import AttackerParams
from formpursuit.world.control import clip_rates

CSV_FIELDS = (
    "step", "round", "transitions", "episodes", "captures", "breaches", "timeouts",
    "model_loss", "model_loss_std", "fc_loss", "fc_loss_std", "actor_loss", "actor_loss_std",
    "k_ap", "k_ad", "r_safe", "r_avo", "val_success", "val_capture_s", "val_score", "val_score_capture_s",
    "wall_s",
)


@dataclass
class Progress:
    """Counters that a checkpoint restores."""

    step: int = 0
    round: int = 0
    next_episode: list[int] = dataclasses.field(default_factory=list)
    """Next episode id of each training group."""
    episodes: int = 0
    captures: int = 0
    breaches: int = 0
    timeouts: int = 0
    actor_updates: int = 0
    wall_s: float = 0.0
    best_val: tuple[float, float] = (-1.0, 0.0)
    """Best selection score (success, -mean capture time; :func:`selection_score`) so far."""
    best_step: int = 0


def _mean_std(x: torch.Tensor) -> tuple[float, float]:
    x = x.detach()
    return float(x.mean()), float(x.std(unbiased=False)) if x.numel() > 1 else 0.0


TRAIN_STREAM = 0x7261696E
VALIDATION_STREAM = 0x76616C69
"""Mixed into the seed of training episodes, so ``train --seed S`` never meets the episodes that
``evaluate --seed S`` measures on."""


def training_episode_seed(seed: int) -> int:
    """Episode seed of training run ``seed``: a stream disjoint from evaluation's ``episode_rngs(seed)``."""
    return int(np.random.SeedSequence([seed, TRAIN_STREAM]).generate_state(1)[0])


def validation_episode_seed(seed: int) -> int:
    """Episode seed of training run ``seed``'s validation episodes (neither training's nor evaluation's)."""
    return int(np.random.SeedSequence([seed, VALIDATION_STREAM]).generate_state(1)[0])


def group_episode_seed(seed: int, group: int) -> int:
    """Episode seed of training group ``group`` (group 0 is :func:`training_episode_seed`)."""
    if group == 0:
        return training_episode_seed(seed)
    return int(np.random.SeedSequence([seed, TRAIN_STREAM, group]).generate_state(1)[0])


def split_episodes(total: int, groups: int) -> list[int]:
    """``total`` parallel episodes shared out over ``groups`` groups (the first ones get the remainder)."""
    return [total // groups + (g < total % groups) for g in range(groups)]


def actor_lr(cfg: Config, step: int) -> float:
    """The actor's learning rate at execution step ``step``: linear from ``lr_actor`` to
    ``lr_actor * lr_actor_final`` at ``train.steps``, constant afterwards."""
    t = cfg.train
    frac = min(1.0, max(0.0, step / t.steps))
    return t.lr_actor * (1.0 - (1.0 - t.lr_actor_final) * frac)


@dataclass(frozen=True)
class ValidationPart:
    """One scenario and team size the actor is validated on."""

    label: str
    cfg: Config
    n: int


def validation_parts(cfg: Config) -> list[ValidationPart]:
    """Every ``train.validate_scenarios`` with ``train.defenders``, then the first one with each of
    ``train.validate_defenders`` (the run's own configuration when no scenario is listed)."""
    t = cfg.train
    scenarios: list[tuple[str, Config]] = (
        [(name, with_scenario(cfg, name)) for name in t.validate_scenarios] or [("run", cfg)]
    )
    specs = [(c, t.defenders) for _, c in scenarios]
    specs += [(scenarios[0][1], k) for k in t.validate_defenders if k != t.defenders]
    return [ValidationPart(label, c, k) for label, (c, k) in zip(t.validation_labels(), specs, strict=True)]


def part_result(part: ValidationPart, policy: Policy, seed: int, episodes: int, offset: int = 0
                ) -> tuple[float, float]:
    """Success rate and mean capture time [s] (infinite when nothing was captured) of ``policy`` on
    validation episodes ``offset .. offset + episodes - 1`` of ``part`` (validation stream of ``seed``)."""
    res = run_batch(part.cfg, policy, part.n, validation_episode_seed(seed), episodes, offset=offset)
    cap = res.outcome == Outcome.CAPTURE
    mean_t = float(res.end_step[cap].mean() * part.cfg.world.dt) if cap.any() else math.inf
    return float(cap.mean()), mean_t


def aggregate_score(results: list[tuple[float, float]]) -> tuple[float, float]:
    """Mean success rate and mean of the mean capture times [s] over validation parts ``(success, time)``
    (infinite when a part captured nothing)."""
    success = float(np.mean([r[0] for r in results]))
    mean_t = float(np.mean([r[1] for r in results]))
    return success, mean_t


def selection_score(cfg: Config, parts: list[ValidationPart], results: list[tuple[float, float]]
                    ) -> tuple[float, float]:
    """The score that picks ``actor.npz``: ``(success, mean capture time [s])`` over the parts named by
    ``train.validate_select_parts`` (all when empty), success their mean or (``validate_select: min``)
    their minimum, time their mean."""
    t = cfg.train
    chosen = [r for part, r in zip(parts, results, strict=True)
              if not t.validate_select_parts or part.label in t.validate_select_parts]
    success, mean_t = aggregate_score(chosen)
    if t.validate_select == "min":
        success = float(min(r[0] for r in chosen))
    return success, mean_t


def driven_slots(episodes: int, fraction: float) -> np.ndarray:
    """Which of ``episodes`` batch slots the actor drives: ``floor(episodes * fraction)`` of them, spread
    evenly (slot ``i`` when ``floor((i + 1) f) > floor(i f)``).  Applied per training group, so small
    groups round down (4 slots at 0.5: 2; 3 slots at 0.3: none)."""
    i = np.arange(episodes)
    return np.floor((i + 1) * fraction + 1e-9) > np.floor(i * fraction + 1e-9)


class ActorDrivenExpert(Policy):
    """The expert labels every decision; the episodes of ``driven`` (batch slots) execute the actor's own
    rates instead (DAgger-style data: the states the actor leads to, with the expert's answer).
    :attr:`labels` holds the last step's expert rates ``[B, n, 5]`` for all active episodes."""

    name = "expert/actor"

    def __init__(self, expert: ExpertPolicy, actor: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 driven: np.ndarray) -> None:
        self.expert = expert
        self.actor = actor
        self.driven = driven
        self.labels: np.ndarray | None = None

    def reset(self, batch: int, n: int, rng: np.random.Generator) -> None:
        self.expert.reset(batch, n, rng)

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        action = self.expert.act(obs, rng)
        assert action.theta_dot is not None
        self.labels = action.theta_dot
        drive = self.driven[obs.episode]
        if not drive.any():
            return action
        rates = action.theta_dot.copy()
        theta = obs.theta[drive]
        s_a = np.repeat(obs.attacker[drive][:, None, :], theta.shape[1], axis=1)
        rates[drive] = self.actor(theta, s_a)
        return PolicyAction(theta_dot=rates, u=None)


def update_average(avg: torch.nn.Module, live: torch.nn.Module, decay: float) -> None:
    """``avg <- decay * avg + (1 - decay) * live`` for every parameter (buffers are copied)."""
    with torch.no_grad():
        for pa, pl in zip(avg.parameters(), live.parameters(), strict=True):
            pa.mul_(decay).add_(pl, alpha=1.0 - decay)
        for ba, bl in zip(avg.buffers(), live.buffers(), strict=True):
            ba.copy_(bl)


def restart_finished(cfg: Config, state: State, seed: int, first_id: int) -> tuple[State, int]:
    """Replace every finished episode by a fresh one (episode ids ``first_id, first_id + 1, ...``)."""
    done = np.flatnonzero(~state.active)
    if done.size == 0:
        return state, first_id
    fresh = initial_state(cfg, state.n, episode_rngs(seed, done.size, offset=first_id))
    arrays = {}
    for f in ("defender_pos", "defender_vel", "attacker_pos", "attacker_vel", "theta", "outcome", "end_step"):
        a = getattr(state, f).copy()
        a[done] = getattr(fresh, f)
        arrays[f] = a
    arrays["end_step"][done] = 0
    start = np.zeros(state.batch, dtype=np.int64) if state.start_step is None else state.start_step.copy()
    start[done] = state.step  # the restarted episode's timeout counts from now
    return dataclasses.replace(state, start_step=start, **arrays), first_id + done.size


def virtual_problems(cfg: Config, real_theta: np.ndarray, real_sa: np.ndarray, k: int,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Data augmentation: ``k`` virtual shape parameters and attacker states ``([k, 5], [k, 4])``.

    Half perturb real samples (shape estimates around the ones met, attacker states around real ones), half
    are drawn afresh over the field, so the actor also sees states the executed policy never reaches.
    """
    w, f = cfg.world, cfg.formation
    hx, hy = w.field_x / 2, w.field_y / 2
    units = scale_of(cfg)  # the spreads below are in the paper's units: scale-free training
    k_len, k_speed = units.length / REFERENCE.length, units.speed / REFERENCE.speed
    theta = np.empty((k, 5))
    sa = np.empty((k, 4))
    m = k // 2 if len(real_theta) else 0
    if m:
        idx = rng.integers(0, len(real_theta), size=m)
        theta[:m] = real_theta[idx] + rng.normal(size=(m, 5)) * [k_len, k_len, 0.3, 0.2 * k_len, 0.5]
        sa[:m] = real_sa[idx] + rng.normal(size=(m, 4)) * [k_len, k_len, 0.5 * k_speed, 0.5 * k_speed]
    r = k - m
    sa[m:, 0] = rng.uniform(-hx, hx, r)
    sa[m:, 1] = rng.uniform(-hy, hy, r)
    speed = rng.uniform(0, cfg.attacker.v_max, r)
    head = rng.uniform(-np.pi, np.pi, r)
    sa[m:, 2] = speed * np.cos(head)
    sa[m:, 3] = speed * np.sin(head)
    along = rng.uniform(0.0, 1.0, r)  # p_c between the protected disk and the attacker, scattered
    theta[m:, 0:2] = along[:, None] * sa[m:, 0:2] + rng.normal(size=(r, 2)) * (2.0 * k_len)
    theta[m:, 2] = rng.uniform(-np.pi, np.pi, r)
    theta[m:, 3] = rng.uniform(f.zeta_min, f.zeta_max, r)
    theta[m:, 4] = rng.uniform(-f.beta_max, f.beta_max, r)
    theta[:, 2] = np.mod(theta[:, 2] + np.pi, 2 * np.pi) - np.pi
    theta[:, 3] = np.clip(theta[:, 3], f.zeta_min, f.zeta_max)
    theta[:, 4] = np.clip(theta[:, 4], -f.beta_max, f.beta_max)
    sa[:, 2:] *= np.minimum(1.0, cfg.attacker.v_max / np.maximum(np.linalg.norm(sa[:, 2:], axis=-1), 1e-9))[
        :, None
    ]
    return theta, sa


def mirror_samples(theta: np.ndarray, s_a: np.ndarray, theta_dot: np.ndarray, mirror_x: np.ndarray,
                   mirror_y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Actor samples ``theta [B, 5]``, ``s_a [B, 4]``, ``theta_dot [B, 5]`` mirrored about the y axis
    (``x -> -x``) where ``mirror_x [B]`` and about the x axis where ``mirror_y``.

    A mirror maps the arc ``F(theta, n)`` onto the arc with the mirrored centroid and direction (``phi ->
    pi - phi`` for ``x -> -x``, ``-phi`` for ``y -> -y``), the same spacing and opening, the slots in reverse
    order; the cost of the expert (slot sets, bearings, distances, per-axis rate bounds), the attacker
    (eq. 1, protected disk at the origin) and the field are symmetric, so the mirrored rates solve the
    mirrored problem: ``p_c'`` mirrored, ``phi' -> -phi'`` for either mirror, ``zeta'`` and ``beta'`` kept.
    """
    sx = np.where(mirror_x, -1.0, 1.0)
    sy = np.where(mirror_y, -1.0, 1.0)
    th = theta.copy()
    th[:, 0] *= sx
    th[:, 1] *= sy
    phi = np.where(mirror_x, np.pi - th[:, 2], th[:, 2])
    phi = np.where(mirror_y, -phi, phi)
    th[:, 2] = np.mod(phi + np.pi, 2 * np.pi) - np.pi
    sa = s_a * np.stack([sx, sy, sx, sy], axis=-1)
    td = theta_dot * np.stack([sx, sy, sx * sy, np.ones_like(sx), np.ones_like(sx)], axis=-1)
    return th, sa, td


class Group:
    """One training group: a scenario and team size with its own episodes, expert and online model."""

    def __init__(self, cfg: Config, label: str, n: int, episodes: int, episode_seed: int,
                 rng: np.random.Generator, guess_fn: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 drive_fn: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> None:
        t = cfg.train
        self.cfg = cfg
        self.label = label
        self.n = n
        self.episodes = episodes
        self.episode_seed = episode_seed
        self.true_params = AttackerParams.from_config(cfg.attacker)
        init = nets.perturbed_params(self.true_params, t.model_init_error, rng)
        self.model = nets.StructuredModel.from_config(cfg.attacker, cfg.world.dt, init=init)
        self.model_opt = nets.model_optimizer(self.model, lr=t.lr_model)
        self.expert = ExpertPolicy(cfg, model=self.model.to_analytic(), guess_fn=guess_fn)
        self.policy: Policy = self.expert
        """The executed policy: the expert, or (``train.actor_drives``) the expert with some slots driven by
        the actor (``drive_fn``)."""
        if t.actor_drives and drive_fn is not None:
            self.policy = ActorDrivenExpert(self.expert, drive_fn, driven_slots(episodes, t.actor_drives))
        self.model_buf: ReplayBuffer = model_buffer(t.buffer_capacity)
        self.state = initial_state(cfg, n, episode_rngs(episode_seed, episodes))
        self.expert.reset(episodes, n, rng)

    def expert_uses_model(self) -> None:
        """The expert predicts the attacker with the model's current numbers."""
        self.expert.set_model(self.model.to_analytic())

    def state_dict(self) -> dict[str, Any]:
        return {
            "model": self.model.state_dict(),
            "model_opt": self.model_opt.state_dict(),
            "model_buf": self.model_buf.state_dict(),
            "state": {f.name: getattr(self.state, f.name) for f in dataclasses.fields(self.state)},
            "expert_memory": (self.expert.memory, self.expert.valid),
        }

    def load_state_dict(self, blob: dict[str, Any]) -> None:
        self.model.load_state_dict(blob["model"])
        self.model_opt.load_state_dict(blob["model_opt"])
        self.model_buf = ReplayBuffer.from_state_dict(blob["model_buf"])
        self.state = State(**blob["state"])
        self.expert.memory, self.expert.valid = blob["expert_memory"]
        self.expert_uses_model()


class Trainer:
    """The learning loop; :meth:`run` trains until ``train.steps`` and can resume from ``out/``.

    The batch of ``train.parallel_episodes`` is split into groups, one per (``train.scenarios``,
    ``train.team_sizes``) pair; group 0 is the run's reference (its model is ``model.npz``, its numbers are
    logged and compared with a fully connected network).  With both lists empty there is one group, the
    run's configuration with ``train.defenders``.
    """

    def __init__(self, cfg: Config, out: Path, seed: int) -> None:
        torch.set_num_threads(1)  # training is single-process and single-threaded (the other core is free)
        self.cfg = cfg
        self.out = out
        self.seed = seed
        t = cfg.train
        self.n = t.defenders
        torch.manual_seed(seed)
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 77]))
        scen: list[tuple[str, Config]] = [(name, with_scenario(cfg, name)) for name in t.scenarios] or [
            ("run", cfg)
        ]
        sizes = list(t.team_sizes) or [t.defenders]
        combos = [(name, c, k) for name, c in scen for k in sizes]
        counts = split_episodes(t.parallel_episodes, len(combos))
        self.actor = nets.ActorNet.from_config(cfg, seed=seed, input_transform=str(t.actor_input))
        self.groups = [
            Group(c, f"{name}_n{k}", k, m, group_episode_seed(seed, g), self.rng, self._guess, self._drive)
            for g, ((name, c, k), m) in enumerate(zip(combos, counts, strict=True))
        ]
        g0 = self.groups[0]
        self.true_params = g0.true_params
        self.model = g0.model
        self.fc: nets.FCModel | None = None
        self.fc_opt: torch.optim.Optimizer | None = None
        if t.fc_compare:
            self.fc = nets.FCModel.from_config(cfg.attacker, cfg.world.dt, seed=seed, length=cfg.world.r_cap)
            self.fc_opt = nets.model_optimizer(self.fc, lr=t.lr_model)
        self.actor_opt = nets.actor_optimizer(self.actor, lr=t.lr_actor)
        self.actor_avg: nets.ActorNet | None = None
        """The moving average of the actor's weights (``train.actor_ema > 0``)."""
        if t.actor_ema:
            self.actor_avg = nets.ActorNet.from_config(cfg, seed=seed, input_transform=str(t.actor_input))
            self.actor_avg.load_state_dict(self.actor.state_dict())
        self.actor_buf: ReplayBuffer = actor_buffer(t.buffer_capacity)
        self.progress = Progress(next_episode=list(counts))
        self.parts = validation_parts(cfg) if t.validate_every else []
        self.csv_fields = CSV_FIELDS + (
            tuple(f"val_{p.label}_{k}" for p in self.parts for k in ("success", "capture_s"))
            if len(self.parts) > 1 else ()
        )
        self._stop = False

    # ---- pieces of one step -------------------------------------------------------------------------

    @property
    def expert(self) -> ExpertPolicy:
        """Group 0's expert."""
        return self.groups[0].expert

    @property
    def model_buf(self) -> ReplayBuffer:
        """Group 0's model samples."""
        return self.groups[0].model_buf

    @property
    def state(self) -> State:
        """Group 0's episodes."""
        return self.groups[0].state

    def _guess(self, theta: np.ndarray, s_a: np.ndarray) -> np.ndarray:
        return self.actor.act(theta, np.repeat(s_a[:, None, :], theta.shape[1], axis=1))

    def _drive(self, theta: np.ndarray, s_a: np.ndarray) -> np.ndarray:
        """The rates of the actor that is validated and shipped, for the episodes it drives."""
        return self.policy_actor.act(theta, s_a)

    def _collect(self, group: Group, prev: State, new: State, theta_dot: np.ndarray | None,
                 active: np.ndarray, nearest: np.ndarray | None) -> None:
        if active.size == 0 or nearest is None:
            return
        s_a = np.concatenate([prev.attacker_pos[active], prev.attacker_vel[active]], axis=-1)
        s_a_next = np.concatenate([new.attacker_pos[active], new.attacker_vel[active]], axis=-1)
        near = nearest[:, None, None]
        s_d = np.concatenate(
            [np.take_along_axis(prev.defender_pos[active], near, axis=1)[:, 0],
             np.take_along_axis(prev.defender_vel[active], near, axis=1)[:, 0]],
            axis=-1,
        )
        keep = np.ones(active.size, dtype=bool)
        w = group.cfg.world
        if w.walls:  # a wall holds the attacker: eq. 1 does not describe that transition
            lim = np.array([w.field_x / 2, w.field_y / 2]) - 1e-6 * w.r_cap
            keep = np.all(np.abs(s_a_next[:, :2]) < lim, axis=-1)
        if keep.any():
            group.model_buf.add(s_a=s_a[keep], s_d=s_d[keep], s_a_next=s_a_next[keep])
        if theta_dot is not None:
            n = prev.n
            self.actor_buf.add(
                theta=prev.theta[active].reshape(-1, 5),
                s_a=np.repeat(s_a, n, axis=0),
                theta_dot=theta_dot.reshape(-1, 5),
            )

    def _train_round(self) -> dict[str, float]:
        t = self.cfg.train
        row: dict[str, float] = {}
        for gi, group in enumerate(self.groups):
            if len(group.model_buf) < t.minibatch or not t.model_updates:
                continue
            stats, fc_stats = [], []
            for _ in range(t.model_updates):
                b = group.model_buf.sample(t.minibatch, self.rng)
                stats.append(self._model_step(group.model, group.model_opt, b))
                if gi == 0 and self.fc is not None and self.fc_opt is not None:
                    fc_stats.append(self._model_step(self.fc, self.fc_opt, b))
            group.expert_uses_model()
            if gi == 0:
                # the loss of the round's first mini-batch, before that round's updates
                row["model_loss"], row["model_loss_std"] = stats[0]
                if fc_stats:
                    row["fc_loss"], row["fc_loss_std"] = fc_stats[0]
                for k, v in zip(nets.PARAM_NAMES, self.model.phi().detach().tolist(), strict=True):
                    row[k] = v
        if t.augment and len(self.actor_buf):
            # one group's expert (its model, its team size) solves the round's virtual problems, in turn
            group = self.groups[self.progress.round % len(self.groups)]
            data = self.actor_buf.latest(min(len(self.actor_buf), 4096))
            theta, sa = virtual_problems(group.cfg, data["theta"], data["s_a"], t.augment, self.rng)
            guess = self.actor.act(theta, sa)
            best, _ = group.expert.solve(theta, sa, group.n, self.rng, guess=guess)
            self.actor_buf.add(theta=theta, s_a=sa, theta_dot=best[:, 0, :])
        batch = t.actor_minibatch or t.minibatch
        if len(self.actor_buf) >= batch and t.actor_updates:
            lr = actor_lr(self.cfg, self.progress.step)
            for pg in self.actor_opt.param_groups:
                pg["lr"] = lr
            stats = []
            for _ in range(t.actor_updates):
                b = self.actor_buf.sample(batch, self.rng)
                if t.mirror_augment:
                    flip = self.rng.random((2, len(b["theta"]))) < 0.5
                    b["theta"], b["s_a"], b["theta_dot"] = mirror_samples(
                        b["theta"], b["s_a"], b["theta_dot"], flip[0], flip[1])
                stats.append(self._actor_step(b))
                if self.actor_avg is not None:
                    update_average(self.actor_avg, self.actor, t.actor_ema)
            self.progress.actor_updates += t.actor_updates
            row["actor_loss"], row["actor_loss_std"] = stats[0]
        return row

    def _model_step(self, model: nets.AttackerNet, opt: torch.optim.Optimizer,
                    batch: dict[str, np.ndarray]) -> tuple[float, float]:
        per = nets.model_loss(model, batch["s_a"], batch["s_d"], batch["s_a_next"], reduction="none")
        opt.zero_grad(set_to_none=True)
        per.sum().backward()
        opt.step()
        return _mean_std(per)

    def _actor_step(self, batch: dict[str, np.ndarray]) -> tuple[float, float]:
        per = nets.actor_loss(self.actor, batch["theta"], batch["s_a"], batch["theta_dot"], reduction="none")
        self.actor_opt.zero_grad(set_to_none=True)
        per.sum().backward()
        self.actor_opt.step()
        return _mean_std(per)

    @property
    def policy_actor(self) -> nets.ActorNet:
        """The actor that is validated and exported: the moving average if there is one."""
        return self.actor if self.actor_avg is None else self.actor_avg

    # ---- checkpoints --------------------------------------------------------------------------------

    @property
    def checkpoint_path(self) -> Path:
        return self.out / "checkpoint.pt"

    def save_checkpoint(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        blob: dict[str, Any] = {
            "progress": dataclasses.asdict(self.progress),
            "groups": [g.state_dict() for g in self.groups],
            "actor": self.actor.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "actor_avg": None if self.actor_avg is None else self.actor_avg.state_dict(),
            "fc": None if self.fc is None else self.fc.state_dict(),
            "fc_opt": None if self.fc_opt is None else self.fc_opt.state_dict(),
            "actor_buf": self.actor_buf.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "config": self.cfg.to_dict(),
            "seed": self.seed,
        }
        tmp = self.checkpoint_path.with_suffix(".tmp")
        torch.save(blob, tmp)
        tmp.replace(self.checkpoint_path)  # atomic: an interrupted save never corrupts the last one
        self.export()

    def load_checkpoint(self) -> bool:
        if not self.checkpoint_path.is_file():
            return False
        blob = torch.load(self.checkpoint_path, weights_only=False)
        stored = from_stored(blob["config"]).to_dict()  # keys added since then take their defaults
        if (_resumable(stored) != _resumable(self.cfg.to_dict()) or blob["seed"] != self.seed
                or "groups" not in blob):
            raise ValueError(
                f"{self.checkpoint_path}: written with another configuration or seed; "
                "use a new --out folder or the same settings"
            )
        prog = dict(blob["progress"])
        prog["best_val"] = tuple(prog["best_val"])
        self.progress = Progress(**prog)
        for group, gblob in zip(self.groups, blob["groups"], strict=True):
            group.load_state_dict(gblob)
        self.actor.load_state_dict(blob["actor"])
        self.actor_opt.load_state_dict(blob["actor_opt"])
        if self.actor_avg is not None:
            self.actor_avg.load_state_dict(blob["actor_avg"])
        if self.fc is not None and blob["fc"] is not None and self.fc_opt is not None:
            self.fc.load_state_dict(blob["fc"])
            self.fc_opt.load_state_dict(blob["fc_opt"])
        self.actor_buf = ReplayBuffer.from_state_dict(blob["actor_buf"])
        self.rng.bit_generator.state = blob["rng"]
        torch.set_rng_state(blob["torch_rng"])
        return True

    def validate_parts(self) -> list[tuple[float, float]]:
        """Success rate and mean capture time [s] of the current actor on each validation part."""
        from formpursuit.policies.actor import ActorPolicy, NumpyActor

        t = self.cfg.train
        policy = ActorPolicy(NumpyActor(nets.actor_to_dict(self.policy_actor)))
        return [part_result(part, policy, self.seed, t.validate_episodes)
                for part in self.parts or validation_parts(self.cfg)]

    def export(self) -> None:
        """Write the numpy-only artefacts (robots need no torch): ``actor_last.npz`` (latest actor) and
        ``model.npz`` (group 0's model; ``model_<group>.npz`` for the others); ``actor.npz`` is the best
        actor on the validation episodes (the latest without validation); with ``train.actor_ema`` the
        exported actors are the moving average."""
        nets.save_actor(self.policy_actor, self.out / "actor_last.npz", self.actor_units)
        if self.cfg.train.validate_every == 0 or not (self.out / "actor.npz").is_file():
            nets.save_actor(self.policy_actor, self.out / "actor.npz", self.actor_units)
        model_units = nets.units_dict(scale_of(self.cfg))
        nets.save_structured_params(self.model, self.out / "model.npz", model_units)
        for group in self.groups[1:]:
            nets.save_structured_params(group.model, self.out / f"model_{group.label}.npz", model_units)

    @property
    def actor_units(self) -> dict[str, np.ndarray]:
        """The exported actor's world: the run's units and the similarity numbers of its groups."""
        return nets.units_dict(scale_of(self.cfg), reference_of(group.cfg for group in self.groups))

    # ---- the loop -----------------------------------------------------------------------------------

    def _request_stop(self, signum: int, frame: FrameType | None) -> None:
        self._stop = True

    def run(self, progress_bar: bool = True, on_round: Callable[[dict[str, float]], None] | None = None
            ) -> Progress:
        """Train until ``train.steps`` (or Ctrl-C / SIGTERM, after which the state is checkpointed)."""
        t = self.cfg.train
        resumed = self.load_checkpoint()
        self.out.mkdir(parents=True, exist_ok=True)
        csv_path = self.out / "losses.csv"
        if not resumed or not csv_path.is_file():
            with csv_path.open("w", newline="") as fh:
                csv.writer(fh).writerow(self.csv_fields)
        else:
            _truncate_csv(csv_path, self.progress.step)
        old_int = signal.signal(signal.SIGINT, self._request_stop)
        old_term = signal.signal(signal.SIGTERM, self._request_stop)
        bar = tqdm(total=t.steps, initial=self.progress.step, desc="train", unit="step", file=sys.stderr,
                   disable=not progress_wanted(progress_bar))
        start = time.perf_counter() - self.progress.wall_s
        try:
            with csv_path.open("a", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=self.csv_fields)
                while self.progress.step < t.steps and not self._stop:
                    self._one_step(writer, fh, start, on_round)
                    bar.update(1)
                    if self.progress.step % t.checkpoint_every == 0:
                        self.progress.wall_s = time.perf_counter() - start
                        self.save_checkpoint()
        finally:
            bar.close()
            signal.signal(signal.SIGINT, old_int)
            signal.signal(signal.SIGTERM, old_term)
            self.progress.wall_s = time.perf_counter() - start
            self.save_checkpoint()
            self._write_summary()
        return self.progress

    def _step_group(self, gi: int, group: Group) -> None:
        p = self.progress
        prev = group.state
        new, info = step(group.cfg, prev, group.policy, self.rng)
        labels = info.theta_dot_policy
        if isinstance(group.policy, ActorDrivenExpert) and group.policy.labels is not None:
            labels = clip_rates(group.policy.labels, np.asarray(group.cfg.rates.a_max))
        self._collect(group, prev, new, labels, info.active, info.nearest)
        ended = prev.active & ~new.active
        p.episodes += int(ended.sum())
        p.captures += int((ended & (new.outcome == Outcome.CAPTURE)).sum())
        p.breaches += int((ended & (new.outcome == Outcome.BREACH)).sum())
        p.timeouts += int((ended & (new.outcome == Outcome.TIMEOUT)).sum())
        if ended.any():
            group.expert.valid[np.flatnonzero(ended)] = False  # a new episode has no warm start
        group.state, p.next_episode[gi] = restart_finished(group.cfg, new, group.episode_seed,
                                                           p.next_episode[gi])

    def _one_step(self, writer: csv.DictWriter, fh: Any, start: float,
                  on_round: Callable[[dict[str, float]], None] | None) -> None:
        t = self.cfg.train
        p = self.progress
        for gi, group in enumerate(self.groups):
            self._step_group(gi, group)
        p.step += 1
        if p.step % t.train_every == 0:
            row = self._train_round()
            p.round += 1
            if t.validate_every and p.step % t.validate_every == 0:
                parts = self.validate_parts()
                success, mean_t = aggregate_score(parts)
                row["val_success"], row["val_capture_s"] = success, mean_t
                if len(self.parts) > 1:
                    for part, (ps, pt) in zip(self.parts, parts, strict=True):
                        row[f"val_{part.label}_success"], row[f"val_{part.label}_capture_s"] = ps, pt
                sel_success, sel_t = selection_score(self.cfg, self.parts, parts)
                row["val_score"], row["val_score_capture_s"] = sel_success, sel_t
                score = (sel_success, -sel_t)
                snapshots = self.out / "snapshots"
                snapshots.mkdir(parents=True, exist_ok=True)
                nets.save_actor(self.policy_actor, snapshots / f"actor_{p.step:06d}.npz", self.actor_units)
                if score > tuple(p.best_val):
                    p.best_val, p.best_step = score, p.step
                    nets.save_actor(self.policy_actor, self.out / "actor.npz", self.actor_units)
            row.update(step=p.step, round=p.round, transitions=self.model_buf.total_added,
                       episodes=p.episodes, captures=p.captures, breaches=p.breaches, timeouts=p.timeouts,
                       wall_s=round(time.perf_counter() - start, 3))
            writer.writerow({k: row.get(k, "") for k in self.csv_fields})
            fh.flush()
            if on_round is not None:
                on_round(row)

    def _write_summary(self) -> None:
        p = self.progress
        groups = {}
        for group in self.groups:
            phi = dict(zip(nets.PARAM_NAMES, group.model.phi().detach().tolist(), strict=True))
            true = dataclasses.asdict(group.true_params)
            groups[group.label] = {
                "model_params": phi,
                "true_params": true,
                "model_rel_error": {k: abs(phi[k] - true[k]) / abs(true[k]) for k in phi},
            }
        summary = {
            "progress": dataclasses.asdict(p),
            **groups[self.groups[0].label],
            "groups": groups,
            "seed": self.seed,
        }
        (self.out / "summary.json").write_text(json.dumps(summary, indent=2))


@dataclass(frozen=True)
class Candidate:
    """One validation snapshot re-validated by :func:`reselect`."""

    step: int
    train_score: float
    """Its selection score during training (``val_score``)."""
    parts: list[tuple[float, float]]
    """``(success, mean capture time)`` on each scored part."""
    score: tuple[float, float]
    """:func:`selection_score` of ``parts``."""


def run_config(run: Path) -> tuple[Config, int]:
    """The configuration and seed a ``train --out`` folder was trained with (from its checkpoint)."""
    path = run / "checkpoint.pt"
    if not path.is_file():
        raise ValueError(f"{path}: no checkpoint (is {run} a 'formpursuit train --out' folder?)")
    blob = torch.load(path, weights_only=False, map_location="cpu")
    return from_stored(blob["config"]), int(blob["seed"])


def reselect(run: Path, episodes: int, top: int, progress_bar: bool = True) -> list[Candidate]:
    """Re-validate the ``top`` snapshots of a run (by their training-time score; training's own pick is
    always among them) on ``episodes`` fresh validation episodes of each scored part, and copy the best
    (:func:`selection_score`; exact ties: the earliest step, as training keeps) to ``actor.npz``.

    The training-time validation (a few hundred episodes a part, dozens of snapshots) picks its maximum
    partly by chance.  These episodes follow the training-time ones in the validation stream (ids from
    ``train.validate_episodes`` on), so they are new to every snapshot and still disjoint from the
    episodes of ``evaluate``.  Writes ``selection.csv`` and the choice into ``summary.json``; returns the
    candidates, best first.
    """
    from formpursuit.policies.actor import ActorPolicy, NumpyActor

    cfg, seed = run_config(run)
    losses = read_losses(run / "losses.csv")
    rows = np.flatnonzero(np.isfinite(losses["val_score"]))
    if rows.size == 0:
        raise ValueError(f"{run / 'losses.csv'}: no validation scores (trained without validation, or by a "
                         "version that kept no snapshots)")
    summary_path = run / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    train_best = int(summary.get("progress", {}).get("best_step", -1))
    ranked = []
    for i in rows:
        st = int(losses["step"][i])
        if (run / "snapshots" / f"actor_{st:06d}.npz").is_file():
            t_sel = losses["val_score_capture_s"][i]
            ranked.append((float(losses["val_score"][i]), -float(t_sel) if np.isfinite(t_sel) else 0.0, -st))
    if not ranked:
        raise ValueError(f"{run / 'snapshots'}: no validation snapshots")
    ranked.sort(reverse=True)
    chosen = ranked[:top]
    if train_best > 0 and all(-c[2] != train_best for c in chosen):
        chosen += [c for c in ranked if -c[2] == train_best]
    parts = [p for p in validation_parts(cfg)
             if not cfg.train.validate_select_parts or p.label in cfg.train.validate_select_parts]
    offset = cfg.train.validate_episodes
    out: list[Candidate] = []
    bar = tqdm(total=len(chosen) * len(parts), desc="select", unit="part", file=sys.stderr,
               disable=not progress_wanted(progress_bar))
    for train_score, _, neg_step in chosen:
        st = -neg_step
        policy = ActorPolicy(NumpyActor.load(run / "snapshots" / f"actor_{st:06d}.npz"))
        res_parts = []
        for part in parts:
            res_parts.append(part_result(part, policy, seed, episodes, offset))
            bar.update(1)
        out.append(Candidate(st, train_score, res_parts, selection_score(cfg, parts, res_parts)))
    bar.close()
    out.sort(key=lambda c: (-c.score[0], c.score[1], c.step))
    best = out[0]
    (run / "actor.npz").write_bytes((run / "snapshots" / f"actor_{best.step:06d}.npz").read_bytes())
    with (run / "selection.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["step", "train_score", "score", "mean_capture_s", "episodes", "first_episode"]
                   + [f"{p.label}_{k}" for p in parts for k in ("success", "capture_s")])
        for c in out:
            w.writerow([c.step, c.train_score, c.score[0], c.score[1], episodes, offset]
                       + [x for r in c.parts for x in r])
    summary["selection"] = {"step": best.step, "score": list(best.score), "episodes": episodes,
                            "first_episode": offset, "candidates": [c.step for c in out]}
    summary_path.write_text(json.dumps(summary, indent=2))
    return out


def _resumable(cfg: dict[str, Any]) -> dict[str, Any]:
    """The settings a checkpoint must share with a resumed run (the length of training may grow)."""
    train = {k: v for k, v in cfg["train"].items() if k not in ("steps", "checkpoint_every")}
    return {**cfg, "train": train}


def _truncate_csv(path: Path, step: int) -> None:
    """Drop rows logged after the checkpoint we resume from (they will be produced again)."""
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    keep = [rows[0]] + [r for r in rows[1:] if r and int(r[0]) <= step]
    with path.open("w", newline="") as fh:
        csv.writer(fh).writerows(keep)


def read_losses(path: Path) -> dict[str, np.ndarray]:
    """``losses.csv`` as float columns (missing values are NaN), including per-part validation columns."""
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
        names = list(reader.fieldnames or CSV_FIELDS)
    return {
        k: np.array([float(r[k]) if r.get(k) not in (None, "") else math.nan for r in rows])
        for k in dict.fromkeys([*CSV_FIELDS, *names])
    }


def plot_losses(csv_path: Path, png_path: Path) -> Path:
    """Fig. 4: (a) model loss of the structured and fully connected networks, (b) actor loss.

    Solid curves are the mean per-sample loss of each round's mini-batch, bands one standard deviation.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    d = read_losses(csv_path)
    fig = Figure(figsize=(10, 4), layout="constrained")
    FigureCanvasAgg(fig)
    ax_m, ax_a = fig.subplots(1, 2)
    x = d["step"]
    curves = [(ax_m, "model_loss", "structured network (SN)"), (ax_m, "fc_loss", "fully connected (FCN)"),
              (ax_a, "actor_loss", "actor network")]
    for ax, key, label in curves:
        mean, std = d[key], d[f"{key}_std"]
        ok = np.isfinite(mean)
        if not ok.any():
            continue
        ax.plot(x[ok], mean[ok], label=label)
        lo = np.maximum(mean[ok] - std[ok], mean[ok] * 1e-3)  # keep the band on the log axis
        ax.fill_between(x[ok], lo, mean[ok] + std[ok], alpha=0.25)
    ax_m.set(yscale="log", xlabel="execution step", ylabel="per-sample loss  [(m/s^2)^2]",
             title="(a) model network")
    ax_a.set(yscale="log", xlabel="execution step", ylabel="per-sample weighted loss",
             title="(b) actor network")
    ax_a.axhline(0.02, color="grey", ls="--", lw=0.8, label="0.02 (paper)")
    for ax in (ax_m, ax_a):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    png_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png_path, dpi=120)
    return png_path
