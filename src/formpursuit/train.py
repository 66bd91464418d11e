"""Imitation learning (Section III-C): a model network learns the attacker online, an actor imitates PSO.

The loop runs ``train.parallel_episodes`` episodes in one batch with the expert of :mod:`formpursuit.expert`
as the executed policy, its particles seeded by the actor (actor output, previous solution, Gaussians around
the actor, uniform) and its prediction made by the model network being learned.  Every step it stores

- model samples ``(s_a, s_d nearest, s_a next)`` from every active episode (not while the attacker is
  held by a wall, where eq. 1 does not describe its motion);
- actor samples ``(theta_i, s_a, theta_i'*)``, the PSO decision of each defender;

and every ``train.train_every`` steps it trains both networks on mini-batches of ``train.minibatch``, and
adds ``train.augment`` virtual problems (random shape parameters and attacker states solved by PSO).
Finished episodes restart at once, so the batch stays full.  ``out/`` receives ``losses.csv``, ``losses.png``
(as Fig. 4), ``checkpoint.pt`` (resumable), and the exported ``actor.npz`` and ``model.npz``.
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

from formpursuit import nets
from formpursuit.attacker import AttackerParams
from formpursuit.buffers import ReplayBuffer, actor_buffer, model_buffer
from formpursuit.config import Config
from formpursuit.expert import ExpertPolicy
from formpursuit.progress import progress_wanted
from formpursuit.sim import Outcome, State, episode_rngs, initial_state, run_batch, step

CSV_FIELDS = (
    "step", "round", "transitions", "episodes", "captures", "breaches", "timeouts",
    "model_loss", "model_loss_std", "fc_loss", "fc_loss_std", "actor_loss", "actor_loss_std",
    "k_ap", "k_ad", "r_safe", "r_avo", "val_success", "val_capture_s", "wall_s",
)


@dataclass
class Progress:
    """Counters that a checkpoint restores."""

    step: int = 0
    round: int = 0
    next_episode: int = 0
    episodes: int = 0
    captures: int = 0
    breaches: int = 0
    timeouts: int = 0
    actor_updates: int = 0
    wall_s: float = 0.0
    best_val: tuple[float, float] = (-1.0, 0.0)
    """Best (success rate, -mean capture time) of the actor on the validation episodes so far."""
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
    theta = np.empty((k, 5))
    sa = np.empty((k, 4))
    m = k // 2 if len(real_theta) else 0
    if m:
        idx = rng.integers(0, len(real_theta), size=m)
        theta[:m] = real_theta[idx] + rng.normal(size=(m, 5)) * [1.0, 1.0, 0.3, 0.2, 0.5]
        sa[:m] = real_sa[idx] + rng.normal(size=(m, 4)) * [1.0, 1.0, 0.5, 0.5]
    r = k - m
    sa[m:, 0] = rng.uniform(-hx, hx, r)
    sa[m:, 1] = rng.uniform(-hy, hy, r)
    speed = rng.uniform(0, cfg.attacker.v_max, r)
    head = rng.uniform(-np.pi, np.pi, r)
    sa[m:, 2] = speed * np.cos(head)
    sa[m:, 3] = speed * np.sin(head)
    along = rng.uniform(0.0, 1.0, r)  # p_c between the protected disk and the attacker, scattered
    theta[m:, 0:2] = along[:, None] * sa[m:, 0:2] + rng.normal(size=(r, 2)) * 2.0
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


class Trainer:
    """The learning loop; :meth:`run` trains until ``train.steps`` and can resume from ``out/``."""

    def __init__(self, cfg: Config, out: Path, seed: int) -> None:
        self.cfg = cfg
        self.out = out
        self.seed = seed
        t = cfg.train
        self.n = t.defenders
        self.true_params = AttackerParams.from_config(cfg.attacker)
        self.episode_seed = training_episode_seed(seed)
        torch.manual_seed(seed)
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 77]))
        init = nets.perturbed_params(self.true_params, t.model_init_error, self.rng)
        self.model = nets.StructuredModel.from_config(cfg.attacker, cfg.world.dt, init=init)
        self.model_opt = nets.model_optimizer(self.model, lr=t.lr_model)
        self.fc: nets.FCModel | None = None
        self.fc_opt: torch.optim.Optimizer | None = None
        if t.fc_compare:
            self.fc = nets.FCModel.from_config(cfg.attacker, cfg.world.dt, seed=seed)
            self.fc_opt = nets.model_optimizer(self.fc, lr=t.lr_model)
        self.actor = nets.ActorNet.from_config(cfg, seed=seed, input_transform=str(t.actor_input))
        self.actor_opt = nets.actor_optimizer(self.actor, lr=t.lr_actor)
        self.expert = ExpertPolicy(cfg, model=self.model.to_analytic(), guess_fn=self._guess)
        self.model_buf: ReplayBuffer = model_buffer(t.buffer_capacity)
        self.actor_buf: ReplayBuffer = actor_buffer(t.buffer_capacity)
        self.progress = Progress(next_episode=t.parallel_episodes)
        self.state = initial_state(cfg, self.n, episode_rngs(self.episode_seed, t.parallel_episodes))
        self.expert.reset(t.parallel_episodes, self.n, self.rng)
        self._stop = False

    # ---- pieces of one step -------------------------------------------------------------------------

    def _expert_uses_model(self) -> None:
        """The expert predicts the attacker with the model's current numbers."""
        self.expert.set_model(self.model.to_analytic())

    def _guess(self, theta: np.ndarray, s_a: np.ndarray) -> np.ndarray:
        return self.actor.act(theta, np.repeat(s_a[:, None, :], theta.shape[1], axis=1))

    def _collect(self, prev: State, new: State, theta_dot: np.ndarray | None, active: np.ndarray,
                 nearest: np.ndarray | None) -> None:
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
        w = self.cfg.world
        if w.walls:  # a wall holds the attacker: eq. 1 does not describe that transition
            lim = np.array([w.field_x / 2, w.field_y / 2]) - 1e-6
            keep = np.all(np.abs(s_a_next[:, :2]) < lim, axis=-1)
        if keep.any():
            self.model_buf.add(s_a=s_a[keep], s_d=s_d[keep], s_a_next=s_a_next[keep])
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
        if len(self.model_buf) >= t.minibatch and t.model_updates:
            stats, fc_stats = [], []
            for _ in range(t.model_updates):
                b = self.model_buf.sample(t.minibatch, self.rng)
                stats.append(self._model_step(self.model, self.model_opt, b))
                if self.fc is not None and self.fc_opt is not None:
                    fc_stats.append(self._model_step(self.fc, self.fc_opt, b))
            # the loss of the round's first mini-batch, before that round's updates
            row["model_loss"], row["model_loss_std"] = stats[0]
            if fc_stats:
                row["fc_loss"], row["fc_loss_std"] = fc_stats[0]
            self._expert_uses_model()
            for k, v in zip(nets.PARAM_NAMES, self.model.phi().detach().tolist(), strict=True):
                row[k] = v
        if t.augment and len(self.actor_buf):
            data = self.actor_buf.latest(min(len(self.actor_buf), 4096))
            theta, sa = virtual_problems(self.cfg, data["theta"], data["s_a"], t.augment, self.rng)
            guess = self.actor.act(theta, sa)
            best, _ = self.expert.solve(theta, sa, self.n, self.rng, guess=guess)
            self.actor_buf.add(theta=theta, s_a=sa, theta_dot=best[:, 0, :])
        if len(self.actor_buf) >= t.minibatch and t.actor_updates:
            stats = []
            for _ in range(t.actor_updates):
                b = self.actor_buf.sample(t.minibatch, self.rng)
                stats.append(self._actor_step(b))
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

    # ---- checkpoints --------------------------------------------------------------------------------

    @property
    def checkpoint_path(self) -> Path:
        return self.out / "checkpoint.pt"

    def save_checkpoint(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        blob: dict[str, Any] = {
            "progress": dataclasses.asdict(self.progress),
            "model": self.model.state_dict(),
            "model_opt": self.model_opt.state_dict(),
            "actor": self.actor.state_dict(),
            "actor_opt": self.actor_opt.state_dict(),
            "fc": None if self.fc is None else self.fc.state_dict(),
            "fc_opt": None if self.fc_opt is None else self.fc_opt.state_dict(),
            "model_buf": self.model_buf.state_dict(),
            "actor_buf": self.actor_buf.state_dict(),
            "state": {f.name: getattr(self.state, f.name) for f in dataclasses.fields(self.state)},
            "expert_memory": (self.expert.memory, self.expert.valid),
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
        if _resumable(blob["config"]) != _resumable(self.cfg.to_dict()) or blob["seed"] != self.seed:
            raise ValueError(
                f"{self.checkpoint_path}: written with another configuration or seed; "
                "use a new --out folder or the same settings"
            )
        prog = dict(blob["progress"])
        prog["best_val"] = tuple(prog["best_val"])
        self.progress = Progress(**prog)
        self.model.load_state_dict(blob["model"])
        self.model_opt.load_state_dict(blob["model_opt"])
        self.actor.load_state_dict(blob["actor"])
        self.actor_opt.load_state_dict(blob["actor_opt"])
        if self.fc is not None and blob["fc"] is not None and self.fc_opt is not None:
            self.fc.load_state_dict(blob["fc"])
            self.fc_opt.load_state_dict(blob["fc_opt"])
        self.model_buf = ReplayBuffer.from_state_dict(blob["model_buf"])
        self.actor_buf = ReplayBuffer.from_state_dict(blob["actor_buf"])
        self.state = State(**blob["state"])
        self.expert.memory, self.expert.valid = blob["expert_memory"]
        self._expert_uses_model()
        self.rng.bit_generator.state = blob["rng"]
        torch.set_rng_state(blob["torch_rng"])
        return True

    def validate(self) -> tuple[float, float]:
        """Success rate and mean capture time [s] of the current actor on the validation episodes."""
        from formpursuit.actor_numpy import ActorPolicy, NumpyActor

        t = self.cfg.train
        policy = ActorPolicy(NumpyActor(nets.actor_to_dict(self.actor)))
        res = run_batch(self.cfg, policy, self.n, validation_episode_seed(self.seed), t.validate_episodes)
        cap = res.outcome == Outcome.CAPTURE
        mean_t = float(res.end_step[cap].mean() * self.cfg.world.dt) if cap.any() else math.inf
        return float(cap.mean()), mean_t

    def export(self) -> None:
        """Write the numpy-only artefacts (robots need no torch): ``actor_last.npz`` (latest actor) and
        ``model.npz``; ``actor.npz`` is the best actor on the validation episodes (the latest without
        validation)."""
        nets.save_actor(self.actor, self.out / "actor_last.npz")
        if self.cfg.train.validate_every == 0 or not (self.out / "actor.npz").is_file():
            nets.save_actor(self.actor, self.out / "actor.npz")
        nets.save_structured_params(self.model, self.out / "model.npz")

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
                csv.writer(fh).writerow(CSV_FIELDS)
        else:
            _truncate_csv(csv_path, self.progress.step)
        old_int = signal.signal(signal.SIGINT, self._request_stop)
        old_term = signal.signal(signal.SIGTERM, self._request_stop)
        bar = tqdm(total=t.steps, initial=self.progress.step, desc="train", unit="step", file=sys.stderr,
                   disable=not progress_wanted(progress_bar))
        start = time.perf_counter() - self.progress.wall_s
        try:
            with csv_path.open("a", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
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

    def _one_step(self, writer: csv.DictWriter, fh: Any, start: float,
                  on_round: Callable[[dict[str, float]], None] | None) -> None:
        t = self.cfg.train
        prev = self.state
        new, info = step(self.cfg, prev, self.expert, self.rng)
        self._collect(prev, new, info.theta_dot_policy, info.active, info.nearest)
        ended = prev.active & ~new.active
        p = self.progress
        p.episodes += int(ended.sum())
        p.captures += int((ended & (new.outcome == Outcome.CAPTURE)).sum())
        p.breaches += int((ended & (new.outcome == Outcome.BREACH)).sum())
        p.timeouts += int((ended & (new.outcome == Outcome.TIMEOUT)).sum())
        if ended.any():
            self.expert.valid[np.flatnonzero(ended)] = False  # a new episode has no warm start
        self.state, p.next_episode = restart_finished(self.cfg, new, self.episode_seed, p.next_episode)
        p.step += 1
        if p.step % t.train_every == 0:
            row = self._train_round()
            p.round += 1
            if t.validate_every and p.step % t.validate_every == 0:
                success, mean_t = self.validate()
                row["val_success"], row["val_capture_s"] = success, mean_t
                score = (success, -mean_t)
                if score > tuple(p.best_val):
                    p.best_val, p.best_step = score, p.step
                    self.out.mkdir(parents=True, exist_ok=True)
                    nets.save_actor(self.actor, self.out / "actor.npz")
            row.update(step=p.step, round=p.round, transitions=self.model_buf.total_added,
                       episodes=p.episodes, captures=p.captures, breaches=p.breaches, timeouts=p.timeouts,
                       wall_s=round(time.perf_counter() - start, 3))
            writer.writerow({k: row.get(k, "") for k in CSV_FIELDS})
            fh.flush()
            if on_round is not None:
                on_round(row)

    def _write_summary(self) -> None:
        p = self.progress
        phi = dict(zip(nets.PARAM_NAMES, self.model.phi().detach().tolist(), strict=True))
        true = dataclasses.asdict(self.true_params)
        summary = {
            "progress": dataclasses.asdict(p),
            "model_params": phi,
            "true_params": true,
            "model_rel_error": {k: abs(phi[k] - true[k]) / abs(true[k]) for k in phi},
            "seed": self.seed,
        }
        (self.out / "summary.json").write_text(json.dumps(summary, indent=2))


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
    """``losses.csv`` as float columns (missing values are NaN)."""
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {
        k: np.array([float(r[k]) if r.get(k) not in (None, "") else math.nan for r in rows])
        for k in CSV_FIELDS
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
