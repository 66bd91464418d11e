"""Figures of one recorded episode, after Fig. 5 and Fig. 6 of the paper (PNG, Agg backend).

- :func:`trajectories_figure`: the field's boundary, the protected disk, every defender's path and the
  attacker's, start markers, and the capture (or breach) point; robots with bodies (docs/bodies.md) also as
  discs of their real radius at the start (outline) and at the end (filled);
- :func:`shape_figure`: each defender's own estimate of ``[p_cx, p_cy, phi, zeta, beta]`` over time, one
  subplot per parameter and one curve per defender (same colours as the paths).

Each returns its ``matplotlib.figure.Figure`` (what tests inspect); :func:`plot_trajectories`,
:func:`plot_shape_parameters` and :func:`plot_episode` write them as PNGs.  Figures are built with an Agg
canvas, never through pyplot, so nothing here touches a global backend or opens a window.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from formpursuit.settings.config import Config
from formpursuit.sim.batched import Outcome, Trajectories

SHAPE_LABELS = ("$p_{cx}$ [m]", "$p_{cy}$ [m]", r"$\varphi$ [rad]", r"$\zeta$ [m]", r"$\beta$ [rad]")
OUTCOME_NAMES = {
    int(Outcome.TIMEOUT): "timeout",
    int(Outcome.CAPTURE): "capture",
    int(Outcome.BREACH): "breach",
}


def _check_episode(traj: Trajectories, episode: int) -> int:
    batch = traj.outcome.shape[0]
    if not 0 <= episode < batch:
        raise ValueError(f"episode {episode} is out of range: the file holds episodes 0..{batch - 1}")
    return int(traj.end_step[episode])


def _colours(n: int) -> list[tuple[float, float, float, float]]:
    from matplotlib import colormaps

    cmap = colormaps["tab10" if n <= 10 else "viridis"]
    return [cmap(i if n <= 10 else i / max(n - 1, 1)) for i in range(n)]


def episode_title(traj: Trajectories, episode: int) -> str:
    end = int(traj.end_step[episode])
    what = OUTCOME_NAMES.get(int(traj.outcome[episode]), "running")
    return f"episode {episode}: {what} at t = {end * traj.dt:.1f} s"


BODY_GID = "body"
"""The ``gid`` of the discs :func:`trajectories_figure` draws for robots' bodies."""


def body_radii(traj: Trajectories, cfg: Config) -> tuple[float, float]:
    """The defenders' and the attacker's radius [m] to draw: the file's, or the configuration's where the
    file has none (a recording of the nodes, a file from before bodies)."""
    r_d = traj.defender_radius or cfg.bodies.defender_radius
    r_a = traj.attacker_radius or cfg.bodies.attacker_radius
    return float(r_d), float(r_a)


def trajectories_figure(traj: Trajectories, episode: int, cfg: Config) -> Figure:
    """Paths of episode ``episode`` in the world frame (Fig. 5), in one axes: per defender its path, an
    open start marker and a filled end marker; the attacker's path, its start and its end (a capture star
    with the capture circle, a breach cross or a timeout square); the field and the protected disk.  Robots
    with a body (:func:`body_radii` > 0) are also drawn as discs of that radius (``gid`` :data:`BODY_GID`),
    outlined where they start and filled where they end, after everything else."""
    end = _check_episode(traj, episode)
    dp = traj.defender_pos[episode, : end + 1]  # [T, n, 2]
    ap = traj.attacker_pos[episode, : end + 1]  # [T, 2]
    n = dp.shape[1]
    w = cfg.world
    hx, hy = w.field_x / 2, w.field_y / 2
    colours = _colours(n)

    fig = Figure(figsize=(6.4, 8.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.add_patch(
        Rectangle(
            (-hx, -hy),
            2 * hx,
            2 * hy,
            fill=False,
            edgecolor="0.3",
            lw=1.5 if w.walls else 1.0,
            ls="-" if w.walls else "--",
            label="field (walls)" if w.walls else "field",
        )
    )
    ax.add_patch(
        Circle(
            (0.0, 0.0),
            w.rho_p,
            facecolor="tab:green",
            alpha=0.25,
            edgecolor="tab:green",
            label="protected disk",
        )
    )
    for i in range(n):
        ax.plot(dp[:, i, 0], dp[:, i, 1], color=colours[i], lw=1.2, label=f"defender {i + 1}")
        ax.plot(dp[0, i, 0], dp[0, i, 1], "o", color=colours[i], ms=5, mfc="white")
        ax.plot(dp[-1, i, 0], dp[-1, i, 1], "o", color=colours[i], ms=5)
    ax.plot(ap[:, 0], ap[:, 1], color="black", lw=1.6, label="attacker")
    ax.plot(ap[0, 0], ap[0, 1], "^", color="black", ms=8, mfc="white", label="attacker start")
    ax.plot([], [], "o", color="0.4", ms=5, mfc="white", ls="none", label="defender start (end filled)")
    outcome = int(traj.outcome[episode])
    if outcome == Outcome.CAPTURE:
        ax.plot(ap[-1, 0], ap[-1, 1], "*", color="gold", mec="black", ms=15, label="capture point")
        ax.add_patch(Circle((float(ap[-1, 0]), float(ap[-1, 1])), w.r_cap, fill=False, ls=":", color="black"))
    elif outcome == Outcome.BREACH:
        ax.plot(ap[-1, 0], ap[-1, 1], "X", color="tab:red", mec="black", ms=11, label="breach point")
    else:
        ax.plot(ap[-1, 0], ap[-1, 1], "s", color="black", ms=6, label="attacker at timeout")
    _draw_bodies(ax, dp, ap, colours, *body_radii(traj, cfg))
    pts = np.concatenate([dp.reshape(-1, 2), ap, [[-hx, -hy], [hx, hy]]])
    lo, hi = pts.min(axis=0) - 1.0, pts.max(axis=0) + 1.0
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(episode_title(traj, episode))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    return fig


def _draw_bodies(ax: Axes, dp: np.ndarray, ap: np.ndarray, colours: list[tuple[float, float, float, float]],
                 r_d: float, r_a: float) -> None:
    """Each robot's disc at its first and last position (``dp [T, n, 2]``, ``ap [T, 2]``)."""
    sizes = f"{r_d:g} m" if r_d == r_a else f"defenders {r_d:g} m, attacker {r_a:g} m"
    label = f"bodies at start / end ({sizes})"
    discs = [(dp[:, i], r_d, colours[i]) for i in range(dp.shape[1])] if r_d > 0 else []
    if r_a > 0:
        discs.append((ap, r_a, (0.0, 0.0, 0.0, 1.0)))
    for path, radius, colour in discs:
        for k, filled in ((0, False), (-1, True)):
            ax.add_patch(Circle((float(path[k, 0]), float(path[k, 1])), radius, gid=BODY_GID, fill=filled,
                                facecolor=colour, edgecolor=colour, alpha=0.35 if filled else 0.9,
                                lw=0.8, ls="-" if filled else "--", label=label))
            label = "_nolegend_"


def plot_trajectories(traj: Trajectories, episode: int, cfg: Config, path: str | Path) -> Path:
    """Paths of episode ``episode`` (:func:`trajectories_figure`, Fig. 5); writes a PNG to ``path``."""
    out = Path(path)
    trajectories_figure(traj, episode, cfg).savefig(out, dpi=120)
    return out


def display_phi(phi: np.ndarray) -> np.ndarray:
    """``phi [T, n]`` for display: unwrapped along time, every defender on defender 1's branch at the first
    step (the same angle at +pi and -pi would otherwise look like a disagreement of 2 pi)."""
    out = np.unwrap(np.asarray(phi, dtype=np.float64), axis=0)
    shift = np.round((out[0] - out[0, 0]) / (2 * np.pi)) * 2 * np.pi
    return np.asarray(out - shift)


def shape_figure(traj: Trajectories, episode: int) -> Figure:
    """Each defender's shape estimate over time (Fig. 6): 5 stacked subplots, one curve per defender.

    ``phi`` is unwrapped along time and put on defender 1's branch for display (the simulator keeps it in
    ``[-pi, pi)``).
    """
    end = _check_episode(traj, episode)
    theta = np.asarray(traj.theta[episode, : end + 1], dtype=np.float64)  # [T, n, 5]
    t = traj.t[: end + 1]
    n = theta.shape[1]
    theta[..., 2] = display_phi(theta[..., 2])
    colours = _colours(n)
    fig = Figure(figsize=(7.0, 9.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(5, 1, sharex=True)
    for k, ax in enumerate(axes):
        for i in range(n):
            ax.plot(t, theta[:, i, k], color=colours[i], lw=1.0, label=f"defender {i + 1}")
        ax.set_ylabel(SHAPE_LABELS[k])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=7, ncol=min(n, 3), framealpha=0.8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"shape estimates, {episode_title(traj, episode)}")
    return fig


def plot_shape_parameters(traj: Trajectories, episode: int, path: str | Path) -> Path:
    """Each defender's shape estimate over time (:func:`shape_figure`, Fig. 6); writes a PNG to ``path``."""
    out = Path(path)
    shape_figure(traj, episode).savefig(out, dpi=120)
    return out


def plot_episode(
    traj: Trajectories, episode: int, cfg: Config, out_dir: str | Path, prefix: str = ""
) -> list[Path]:
    """Both figures of one episode into ``out_dir`` (created): ``[trajectories PNG, shape PNG]``."""
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"{prefix}episode{episode:04d}"
    return [
        plot_trajectories(traj, episode, cfg, folder / f"{stem}_trajectories.png"),
        plot_shape_parameters(traj, episode, folder / f"{stem}_shape.png"),
    ]


__all__ = [
    "BODY_GID",
    "body_radii",
    "episode_title",
    "plot_episode",
    "plot_shape_parameters",
    "plot_trajectories",
    "shape_figure",
    "trajectories_figure",
]
