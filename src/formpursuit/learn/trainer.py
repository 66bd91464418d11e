"""Imitation learning (Section III-C): a model network learns the attacker online, an actor imitates PSO.

Why this cut: the trainer owns everything that carries state from one step to the next (the networks and
their optimisers, the random streams, the progress counters, the replay buffers), so the loop, the
checkpoint that saves that state, the resume that restores it and the export of the numpy artefacts live
together: a new piece of state is added in one file, next to the code that must save and restore it.  The
seeds (:mod:`~formpursuit.learn.seeds`), the collection of samples (:mod:`~formpursuit.learn.collect`), the
validation and selection (:mod:`~formpursuit.learn.validate`) and the loss log
(:mod:`~formpursuit.learn.losses`) are called from here and know nothing of it.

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
:func:`~formpursuit.learn.validate.selection_score`); ``losses.csv`` logs every part and ``snapshots/`` keeps
the actor of every validation.  ``train.actor_drives`` lets the actor drive some episodes while PSO still
labels every step (DAgger-style: the actor also learns the expert's answer in the states its own mistakes
lead to); ``train.mirror_augment`` mirrors actor samples about the axes (the problem is symmetric).

Other teachers: ``train.teacher`` names any registered shape policy (``schedule``, ...) in place of the PSO
expert.  That policy then drives each group's episodes (but the actor's ``actor_drives`` slots) and its
rates ``theta_dot`` label every step; a policy of planar inputs (``direct``) is refused at start.  Without
the expert there is nobody to solve virtual problems, so ``train.augment`` must be 0 (the configuration
says so), and ``mirror_augment`` assumes the teacher is mirror-symmetric as the expert and ``schedule`` are.
The online model keeps learning the attacker from the stream (``model.npz`` as before), though no policy of
the run predicts with it.  ``train.actor_input: phi_sincos_n`` lets the actor see the team size: the actor
buffer then stores each sample's ``n``.
"""

from __future__ import annotations

import csv
import dataclasses
import json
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
from formpursuit.learn.buffers import ReplayBuffer, actor_buffer
from formpursuit.learn.collect import (
    ActorDrivenTeacher,
    Group,
    forget_episodes,
    mirror_samples,
    restart_finished,
    split_episodes,
    store_samples,
    virtual_problems,
)
from formpursuit.learn.losses import CSV_FIELDS, truncate_losses
from formpursuit.learn.seeds import group_episode_seed
from formpursuit.learn.validate import aggregate_score, part_result, selection_score, validation_parts
from formpursuit.policies.expert import ExpertPolicy
from formpursuit.progress import progress_wanted
from formpursuit.settings.config import Config, from_stored, with_scenario
from formpursuit.settings.units import reference_of, scale_of
from formpursuit.sim.batched import Outcome, State, step
from formpursuit.world.control import clip_rates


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
    """Best selection score (success, -mean capture time;
    :func:`~formpursuit.learn.validate.selection_score`) so far."""
    best_step: int = 0


def _mean_std(x: torch.Tensor) -> tuple[float, float]:
    x = x.detach()
    return float(x.mean()), float(x.std(unbiased=False)) if x.numel() > 1 else 0.0


def actor_lr(cfg: Config, step: int) -> float:
    """The actor's learning rate at execution step ``step``: linear from ``lr_actor`` to
    ``lr_actor * lr_actor_final`` at ``train.steps``, constant afterwards."""
    t = cfg.train
    frac = min(1.0, max(0.0, step / t.steps))
    return t.lr_actor * (1.0 - (1.0 - t.lr_actor_final) * frac)


def update_average(avg: torch.nn.Module, live: torch.nn.Module, decay: float) -> None:
    """``avg <- decay * avg + (1 - decay) * live`` for every parameter (buffers are copied)."""
    with torch.no_grad():
        for pa, pl in zip(avg.parameters(), live.parameters(), strict=True):
            pa.mul_(decay).add_(pl, alpha=1.0 - decay)
        for ba, bl in zip(avg.buffers(), live.buffers(), strict=True):
            ba.copy_(bl)


def _resumable(cfg: dict[str, Any]) -> dict[str, Any]:
    """The settings a checkpoint must share with a resumed run (the length of training may grow)."""
    train = {k: v for k, v in cfg["train"].items() if k not in ("steps", "checkpoint_every")}
    return {**cfg, "train": train}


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
        self.actor = nets.ActorNet.from_config(cfg, hidden=t.actor_hidden, seed=seed,
                                                 input_transform=str(t.actor_input))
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
            self.actor_avg = nets.ActorNet.from_config(cfg, hidden=t.actor_hidden, seed=seed,
                                                 input_transform=str(t.actor_input))
            self.actor_avg.load_state_dict(self.actor.state_dict())
        self.actor_buf: ReplayBuffer = actor_buffer(t.buffer_capacity, team_size=self.actor.uses_team_size)
        self.progress = Progress(next_episode=list(counts))
        self.parts = validation_parts(cfg) if t.validate_every else []
        self.csv_fields = CSV_FIELDS + (
            tuple(f"val_{p.label}_{k}" for p in self.parts for k in ("success", "capture_s"))
            if len(self.parts) > 1 else ()
        )
        self._stop = False

    # ---- pieces of one step -------------------------------------------------------------------------

    @property
    def expert(self) -> ExpertPolicy | None:
        """Group 0's expert (``None`` when another policy teaches: ``train.teacher``)."""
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
        """The actor's seed for the expert's particles; ``theta [B, n, 5]`` holds the whole team."""
        return self.actor.act(theta, np.repeat(s_a[:, None, :], theta.shape[1], axis=1), theta.shape[1])

    def _drive(self, theta: np.ndarray, s_a: np.ndarray) -> np.ndarray:
        """The rates of the actor that is validated and shipped, for the episodes it drives
        (``theta [D, n, 5]`` holds the whole team)."""
        return self.policy_actor.act(theta, s_a, theta.shape[1])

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
            # (the configuration allows augment only with the PSO expert as the teacher)
            group = self.groups[self.progress.round % len(self.groups)]
            assert group.expert is not None
            data = self.actor_buf.latest(min(len(self.actor_buf), 4096))
            theta, sa = virtual_problems(group.cfg, data["theta"], data["s_a"], t.augment, self.rng)
            guess = self.actor.act(theta, sa, group.n)
            best, _ = group.expert.solve(theta, sa, group.n, self.rng, guess=guess)
            extra = {"n": np.full(len(theta), float(group.n))} if "n" in self.actor_buf.fields else {}
            self.actor_buf.add(theta=theta, s_a=sa, theta_dot=best[:, 0, :], **extra)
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
        per = nets.actor_loss(self.actor, batch["theta"], batch["s_a"], batch["theta_dot"], reduction="none",
                              n=batch.get("n"))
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
            truncate_losses(csv_path, self.progress.step)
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
        new, info = step(group.cfg, prev, group.policy, self.rng, attacker=group.attacker)
        labels = info.theta_dot_policy
        if isinstance(group.policy, ActorDrivenTeacher) and group.policy.labels is not None:
            labels = clip_rates(group.policy.labels, np.asarray(group.cfg.rates.a_max))
        store_samples(group, self.actor_buf, prev, new, labels, info.active, info.nearest)
        ended = prev.active & ~new.active
        p.episodes += int(ended.sum())
        p.captures += int((ended & (new.outcome == Outcome.CAPTURE)).sum())
        p.breaches += int((ended & (new.outcome == Outcome.BREACH)).sum())
        p.timeouts += int((ended & (new.outcome == Outcome.TIMEOUT)).sum())
        if ended.any():
            forget_episodes(group.teacher, np.flatnonzero(ended))  # a new episode has no warm start
        group.state, p.next_episode[gi] = restart_finished(group.cfg, new, group.episode_seed,
                                                           p.next_episode[gi], attacker=group.attacker)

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
