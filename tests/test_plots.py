"""Figures of a recorded episode and of a training run's losses: what each figure draws (axes, labels, the
plotted data against the recorded arrays, one curve per defender, markers, legend entries), for a capture,
a breach and a timeout, and that the PNGs written by the API and the CLI are renderings of those figures."""

from __future__ import annotations

import csv
import io
import struct
from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from formpursuit.cli import main
from formpursuit.evaluation.evaluate import evaluate
from formpursuit.evaluation.plots import (
    SHAPE_LABELS,
    display_phi,
    episode_title,
    plot_episode,
    plot_shape_parameters,
    plot_trajectories,
    shape_figure,
    trajectories_figure,
)
from formpursuit.learn.losses import CSV_FIELDS, losses_figure, plot_losses
from formpursuit.settings.config import Config
from formpursuit.sim.batched import Outcome, Trajectories

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
DPI = 120
"""The resolution every figure is written at."""

OUTCOME_MARKER = {  # the attacker's last point: marker and legend label per outcome
    int(Outcome.CAPTURE): ("*", "capture point"),
    int(Outcome.BREACH): ("X", "breach point"),
    int(Outcome.TIMEOUT): ("s", "attacker at timeout"),
}


def _png_size(path: Path) -> tuple[int, int]:
    """Width and height [px] of a PNG, from its header."""
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return int(width), int(height)


def _rendered(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def _legend_texts(ax: Axes) -> list[str]:
    legend = ax.get_legend()
    assert legend is not None
    return [t.get_text() for t in legend.get_texts()]


def check_trajectories_figure(fig: Figure, traj: Trajectories, episode: int, cfg: Config) -> None:
    """Everything :func:`trajectories_figure` promises, against the recorded arrays."""
    end = int(traj.end_step[episode])
    dp = traj.defender_pos[episode, : end + 1]
    ap = traj.attacker_pos[episode, : end + 1]
    n = dp.shape[1]
    outcome = int(traj.outcome[episode])
    w = cfg.world
    [ax] = fig.axes
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert ax.get_title() == episode_title(traj, episode)
    assert ax.get_aspect() == 1.0
    lines = ax.lines
    assert len(lines) == 3 * n + 4  # per defender path, start, end; attacker path and start; legend key; end
    colours = set()
    for i in range(n):
        path, start, last = lines[3 * i : 3 * i + 3]
        assert path.get_label() == f"defender {i + 1}" and path.get_marker() == "None"
        np.testing.assert_array_equal(path.get_xydata(), dp[:, i])
        np.testing.assert_array_equal(start.get_xydata(), dp[:1, i])
        np.testing.assert_array_equal(last.get_xydata(), dp[-1:, i])
        assert start.get_marker() == last.get_marker() == "o"
        assert start.get_markerfacecolor() == "white" and last.get_markerfacecolor() != "white"
        assert start.get_color() == last.get_color() == path.get_color()
        colours.add(path.get_color())
    assert len(colours) == n  # one colour per defender
    attacker, a_start, key, a_end = lines[3 * n :]
    assert attacker.get_label() == "attacker" and attacker.get_color() == "black"
    np.testing.assert_array_equal(attacker.get_xydata(), ap)
    assert a_start.get_marker() == "^"
    np.testing.assert_array_equal(a_start.get_xydata(), ap[:1])
    assert np.asarray(key.get_xydata()).size == 0  # the legend's key for the defenders' markers draws nothing
    marker, label = OUTCOME_MARKER[outcome]
    assert a_end.get_marker() == marker and a_end.get_label() == label
    np.testing.assert_array_equal(a_end.get_xydata(), ap[-1:])
    # the field, the protected disk and (for a capture) the capture circle around the attacker's last point
    rects = [p for p in ax.patches if isinstance(p, Rectangle)]
    circles = [p for p in ax.patches if isinstance(p, Circle)]
    [field] = rects
    assert field.get_xy() == (-w.field_x / 2, -w.field_y / 2)
    assert (field.get_width(), field.get_height()) == (w.field_x, w.field_y)
    assert field.get_linestyle() == ("-" if w.walls else "--")
    assert circles[0].center == (0.0, 0.0) and circles[0].radius == w.rho_p
    if outcome == Outcome.CAPTURE:
        assert len(circles) == 2 and circles[1].radius == w.r_cap
        np.testing.assert_array_equal(circles[1].center, ap[-1])
    else:
        assert len(circles) == 1
    # everything drawn is in view, the field included
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    pts = np.concatenate([dp.reshape(-1, 2), ap])
    assert x0 < min(pts[:, 0].min(), -w.field_x / 2) and x1 > max(pts[:, 0].max(), w.field_x / 2)
    assert y0 < min(pts[:, 1].min(), -w.field_y / 2) and y1 > max(pts[:, 1].max(), w.field_y / 2)
    assert _legend_texts(ax) == [
        "field (walls)" if w.walls else "field",
        "protected disk",
        *(f"defender {i + 1}" for i in range(n)),
        "attacker",
        "attacker start",
        "defender start (end filled)",
        label,
    ]


def check_shape_figure(fig: Figure, traj: Trajectories, episode: int) -> None:
    """Everything :func:`shape_figure` promises: 5 stacked axes, one curve per defender and parameter."""
    end = int(traj.end_step[episode])
    theta = np.asarray(traj.theta[episode, : end + 1], dtype=np.float64)
    n = theta.shape[1]
    axes = fig.axes
    assert len(axes) == 5
    assert [ax.get_ylabel() for ax in axes] == list(SHAPE_LABELS)
    assert [ax.get_xlabel() for ax in axes] == ["", "", "", "", "t [s]"]
    assert fig.get_suptitle() == f"shape estimates, {episode_title(traj, episode)}"
    shown = theta.copy()
    shown[..., 2] = display_phi(theta[..., 2])
    for k, ax in enumerate(axes):
        assert len(ax.lines) == n
        for i, line in enumerate(ax.lines):
            assert line.get_label() == f"defender {i + 1}"
            np.testing.assert_array_equal(line.get_xdata(), traj.t[: end + 1])
            np.testing.assert_array_equal(line.get_ydata(), shown[:, i, k])
        assert [line.get_color() for line in ax.lines] == [line.get_color() for line in axes[0].lines]
        assert (ax.get_legend() is not None) == (k == 0)  # one legend, on the top axes
    assert _legend_texts(axes[0]) == [f"defender {i + 1}" for i in range(n)]
    # every parameter is drawn over the episode's whole time span
    assert axes[-1].get_xlim()[0] <= traj.t[0] and axes[-1].get_xlim()[1] >= traj.t[end]


@pytest.fixture(scope="module")
def recorded(cfg: Config) -> tuple[Config, Trajectories]:
    """Direct-pursuit episodes (mostly breaches), 12 s timeout."""
    short = cfg.replace(**{"world.timeout_s": "12"})
    res = evaluate(short, "direct", 6, 6, seed=0, record=True, progress=False)
    assert res.trajectories is not None
    return short, res.trajectories


def test_each_outcome_is_drawn(recorded: tuple[Config, Trajectories], tmp_path: Path) -> None:
    cfg, traj = recorded
    drawn = set()
    for k in range(traj.outcome.shape[0]):
        check_trajectories_figure(trajectories_figure(traj, k, cfg), traj, k, cfg)
        check_shape_figure(shape_figure(traj, k), traj, k)
        drawn.add(int(traj.outcome[k]))
    assert Outcome.BREACH in drawn  # the direct baseline lets the attacker through
    parked = evaluate(cfg.replace(**{"world.timeout_s": "2"}), "static_arc", 6, 1, seed=0, record=True,
                      progress=False)  # fmt: skip
    assert parked.trajectories is not None and parked.outcome[0] == Outcome.TIMEOUT
    check_trajectories_figure(trajectories_figure(parked.trajectories, 0, cfg), parked.trajectories, 0, cfg)
    # the file is a rendering of that figure, at the promised size
    out = plot_trajectories(parked.trajectories, 0, cfg, tmp_path / "timeout.png")
    assert out.read_bytes() == _rendered(trajectories_figure(parked.trajectories, 0, cfg))
    assert _png_size(out) == (int(6.4 * DPI), int(8.0 * DPI))


def test_capture_episode_figures(cfg: Config, tmp_path: Path) -> None:
    short = cfg.replace(**{"world.timeout_s": "10", "world.walls": "true"})
    res = evaluate(short, "schedule", 5, 1, seed=2, record=True, progress=False)
    traj = res.trajectories
    assert traj is not None
    assert res.outcome[0] == Outcome.CAPTURE
    assert episode_title(traj, 0) == f"episode 0: capture at t = {traj.end_step[0] * traj.dt:.1f} s"
    check_trajectories_figure(trajectories_figure(traj, 0, short), traj, 0, short)
    check_shape_figure(shape_figure(traj, 0), traj, 0)
    paths = plot_episode(traj, 0, short, tmp_path / "figs", prefix="schedule_")
    assert [p.name for p in paths] == [
        "schedule_episode0000_trajectories.png",
        "schedule_episode0000_shape.png",
    ]
    assert paths[0].read_bytes() == _rendered(trajectories_figure(traj, 0, short))
    assert paths[1].read_bytes() == _rendered(shape_figure(traj, 0))
    assert _png_size(paths[1]) == (int(7.0 * DPI), int(9.0 * DPI))


def test_out_of_range_episode_is_refused(recorded: tuple[Config, Trajectories], tmp_path: Path) -> None:
    cfg, traj = recorded
    with pytest.raises(ValueError, match="out of range"):
        plot_shape_parameters(traj, 99, tmp_path / "x.png")
    with pytest.raises(ValueError, match="out of range"):
        trajectories_figure(traj, -1, cfg)
    assert not (tmp_path / "x.png").exists()


def test_plot_command_writes_both_pngs(
    recorded: tuple[Config, Trajectories], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg, traj = recorded
    npz = tmp_path / "traj.npz"
    traj.save(str(npz))
    status = main(["plot", "--trajectories", str(npz), "--episode", "2", "--out", str(tmp_path / "out"),
                   "--set", "world.timeout_s=12"])  # fmt: skip
    out, err = capsys.readouterr()
    assert status == 0, err
    written = [Path(line.removeprefix("wrote ")) for line in out.splitlines() if line.startswith("wrote ")]
    assert [p.name for p in written] == ["episode0002_trajectories.png", "episode0002_shape.png"]
    # the command draws the recorded episode: its PNGs are renderings of the figures checked above
    saved = Trajectories.load(str(npz))
    assert written[0].read_bytes() == _rendered(trajectories_figure(saved, 2, cfg))
    assert written[1].read_bytes() == _rendered(shape_figure(saved, 2))
    status = main(["plot", "--trajectories", str(npz), "--episode", "6", "--out", str(tmp_path)])
    assert status == 2 and "--episode 6" in capsys.readouterr().err


def test_display_phi_puts_the_team_on_one_branch() -> None:
    t = np.linspace(0.0, 1.0, 11)[:, None]
    phi = np.concatenate([np.pi - 0.01 + 0.02 * t, -np.pi + 0.01 + 0.0 * t], axis=1)  # both near pi
    phi = (phi + np.pi) % (2 * np.pi) - np.pi  # as the simulator stores it: in [-pi, pi)
    shown = display_phi(phi)
    assert np.abs(shown[:, 0] - shown[:, 1]).max() < 0.05  # not 2 pi apart
    assert np.all(np.diff(shown[:, 0]) > 0)  # the first defender's phi rises smoothly through pi


def _write_losses(path: Path, rows: list[dict[str, float]]) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: row.get(k, "") for k in CSV_FIELDS})


def test_loss_figure_draws_the_logged_rounds(tmp_path: Path) -> None:
    """Fig. 4 from a hand-written ``losses.csv``: the curves are the logged means on the rounds that logged
    them, the bands mean +- std (kept above 1e-3 of the mean on the log axis), no curve for a missing net."""
    rng = np.random.default_rng(4)
    steps = np.arange(10, 110, 10)
    model = rng.uniform(0.01, 1.0, steps.size)
    model_std = model * rng.uniform(0.1, 2.0, steps.size)  # some bands reach below zero: clamped
    actor = rng.uniform(0.01, 0.5, steps.size)
    actor_std = actor * rng.uniform(0.1, 0.5, steps.size)
    logged = np.ones(steps.size, dtype=bool)
    logged[[0, 1]] = False  # no actor loss before its buffer filled
    rows = []
    for j, st in enumerate(steps):
        row = {"step": st, "model_loss": model[j], "model_loss_std": model_std[j]}
        if logged[j]:
            row.update(actor_loss=actor[j], actor_loss_std=actor_std[j])
        rows.append(row)
    csv_path = tmp_path / "losses.csv"
    _write_losses(csv_path, rows)
    fig = losses_figure(csv_path)
    ax_m, ax_a = fig.axes
    assert ax_m.get_title() == "(a) model network" and ax_a.get_title() == "(b) actor network"
    assert ax_m.get_xlabel() == ax_a.get_xlabel() == "execution step"
    assert ax_m.get_ylabel() == "per-sample loss  [(m/s^2)^2]"
    assert ax_a.get_ylabel() == "per-sample weighted loss"
    assert ax_m.get_yscale() == ax_a.get_yscale() == "log"
    # (a): the structured network only (this run logged no fully connected loss)
    [sn] = ax_m.lines
    assert sn.get_label() == "structured network (SN)"
    np.testing.assert_array_equal(sn.get_xdata(), steps)
    np.testing.assert_array_equal(sn.get_ydata(), model)
    [band] = ax_m.collections
    lo = np.maximum(model - model_std, model * 1e-3)
    verts = band.get_paths()[0].vertices
    for x, low, high in zip(steps, lo, model + model_std, strict=True):
        ys = verts[np.isclose(verts[:, 0], x), 1]
        assert ys.min() == pytest.approx(low) and ys.max() == pytest.approx(high)
    assert _legend_texts(ax_m) == ["structured network (SN)"]
    # (b): the actor on the rounds that logged it, and the paper's 0.02 line
    actor_line, paper = ax_a.lines
    np.testing.assert_array_equal(actor_line.get_xdata(), steps[logged])
    np.testing.assert_array_equal(actor_line.get_ydata(), actor[logged])
    np.testing.assert_array_equal(paper.get_ydata(), [0.02, 0.02])
    assert len(ax_a.collections) == 1
    assert _legend_texts(ax_a) == ["actor network", "0.02 (paper)"]
    png = plot_losses(csv_path, tmp_path / "deep" / "losses.png")
    assert png.read_bytes() == _rendered(losses_figure(csv_path))
    assert _png_size(png) == (10 * DPI, 4 * DPI)
