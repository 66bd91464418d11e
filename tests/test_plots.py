"""Figures of a recorded episode: non-empty PNGs for a capture, a breach and a timeout, via API and CLI."""

from __future__ import annotations

from pathlib import Path

import pytest

from formpursuit.cli import main
from formpursuit.evaluation.evaluate import evaluate
from formpursuit.evaluation.plots import episode_title, plot_episode, plot_shape_parameters, plot_trajectories
from formpursuit.settings.config import Config
from formpursuit.sim.batched import Outcome, Trajectories

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _is_png(path: Path) -> bool:
    return path.stat().st_size > 5000 and path.read_bytes()[:8] == PNG_MAGIC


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
        out = plot_trajectories(traj, k, cfg, tmp_path / f"ep{k}.png")
        assert _is_png(out)
        drawn.add(int(traj.outcome[k]))
    assert Outcome.BREACH in drawn  # the direct baseline lets the attacker through
    parked = evaluate(cfg.replace(**{"world.timeout_s": "2"}), "static_arc", 6, 1, seed=0, record=True,
                      progress=False)  # fmt: skip
    assert parked.trajectories is not None and parked.outcome[0] == Outcome.TIMEOUT
    assert _is_png(plot_trajectories(parked.trajectories, 0, cfg, tmp_path / "timeout.png"))


def test_capture_episode_figures(cfg: Config, tmp_path: Path) -> None:
    short = cfg.replace(**{"world.timeout_s": "10", "world.walls": "true"})
    res = evaluate(short, "schedule", 5, 1, seed=2, record=True, progress=False)
    assert res.trajectories is not None
    assert res.outcome[0] == Outcome.CAPTURE
    paths = plot_episode(res.trajectories, 0, short, tmp_path / "figs", prefix="schedule_")
    assert [p.name for p in paths] == [
        "schedule_episode0000_trajectories.png",
        "schedule_episode0000_shape.png",
    ]
    assert all(_is_png(p) for p in paths)
    assert episode_title(res.trajectories, 0).startswith("episode 0: capture at t = ")


def test_out_of_range_episode_is_refused(recorded: tuple[Config, Trajectories], tmp_path: Path) -> None:
    _, traj = recorded
    with pytest.raises(ValueError, match="out of range"):
        plot_shape_parameters(traj, 99, tmp_path / "x.png")


def test_plot_command_writes_both_pngs(
    recorded: tuple[Config, Trajectories], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, traj = recorded
    npz = tmp_path / "traj.npz"
    traj.save(str(npz))
    status = main(["plot", "--trajectories", str(npz), "--episode", "2", "--out", str(tmp_path / "out"),
                   "--set", "world.timeout_s=12"])  # fmt: skip
    out, err = capsys.readouterr()
    assert status == 0, err
    written = [Path(line.removeprefix("wrote ")) for line in out.splitlines() if line.startswith("wrote ")]
    assert [p.name for p in written] == ["episode0002_trajectories.png", "episode0002_shape.png"]
    assert all(_is_png(p) for p in written)
    status = main(["plot", "--trajectories", str(npz), "--episode", "6", "--out", str(tmp_path)])
    assert status == 2 and "--episode 6" in capsys.readouterr().err


def test_display_phi_puts_the_team_on_one_branch() -> None:
    import numpy as np

    from formpursuit.evaluation.plots import display_phi

    t = np.linspace(0.0, 1.0, 11)[:, None]
    phi = np.concatenate([np.pi - 0.01 + 0.02 * t, -np.pi + 0.01 + 0.0 * t], axis=1)  # both near pi
    phi = (phi + np.pi) % (2 * np.pi) - np.pi  # as the simulator stores it: in [-pi, pi)
    shown = display_phi(phi)
    assert np.abs(shown[:, 0] - shown[:, 1]).max() < 0.05  # not 2 pi apart
    assert np.all(np.diff(shown[:, 0]) > 0)  # the first defender's phi rises smoothly through pi
