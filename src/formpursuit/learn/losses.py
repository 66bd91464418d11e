"""The loss log of a training run: the columns of ``losses.csv``, reading it back, and Fig. 4 drawn from it.

Why this cut: the CSV is the interface between a run and everything that looks at it afterwards (``train``'s
own figure, ``figures --train-dir``, ``select``, the tests), and reading or drawing it needs neither torch nor
a trainer.  The figure stays in ``learn/`` rather than beside the episode figures of
:mod:`formpursuit.evaluation.plots`: ``learn`` and ``evaluation`` share a layer and must not import each
other (``tests/test_layering.py``), and the figure's only input is this file's format.  :func:`losses_figure`
builds the figure (what tests inspect), :func:`plot_losses` writes it as a PNG.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

CSV_FIELDS = (
    "step", "round", "transitions", "episodes", "captures", "breaches", "timeouts",
    "model_loss", "model_loss_std", "fc_loss", "fc_loss_std", "actor_loss", "actor_loss_std",
    "k_ap", "k_ad", "r_safe", "r_avo", "val_success", "val_capture_s", "val_score", "val_score_capture_s",
    "wall_s",
)


def truncate_losses(path: Path, step: int) -> None:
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


def losses_figure(csv_path: Path) -> Figure:
    """Fig. 4 of the run logged in ``csv_path``: (a) model loss of the structured and fully connected
    networks, (b) actor loss.

    Solid curves are the mean per-sample loss of each round's mini-batch, bands one standard deviation;
    a network that logged no loss gets no curve.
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
    return fig


def plot_losses(csv_path: Path, png_path: Path) -> Path:
    """Fig. 4 (:func:`losses_figure`) of ``csv_path`` written to ``png_path`` (its folder created)."""
    fig = losses_figure(csv_path)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png_path, dpi=120)
    return png_path
