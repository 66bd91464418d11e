"""Validation and selection: the parts the actor is validated on, their scores, and ``select``'s re-run.

Why this cut: choosing which actor ships is a question apart from how it is trained.  The trainer asks for
the scores at chosen steps, and the ``select`` command asks again long after training, from the run folder
alone (its checkpoint's configuration, ``losses.csv`` and the snapshots).  With the parts, the score and the
re-selection in one place, both callers apply the very same rule (mean or minimum success over the chosen
parts, ties broken by the mean capture time) on the validation stream of :mod:`formpursuit.learn.seeds`, and
this module never needs the trainer's state.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from formpursuit.learn.losses import read_losses
from formpursuit.learn.seeds import validation_episode_seed
from formpursuit.policies.base import Policy
from formpursuit.progress import progress_wanted
from formpursuit.settings.config import Config, from_stored, with_scenario
from formpursuit.sim.batched import Outcome, run_batch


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
