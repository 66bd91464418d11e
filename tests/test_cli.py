"""The ``formpursuit`` command: evaluate's outputs, one-line errors with exit status 2, table, demo."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from formpursuit.cli import main
from formpursuit.evaluation.plots import shape_figure, trajectories_figure
from formpursuit.settings.config import load_config
from formpursuit.sim.batched import Trajectories

FAST = ["--set", "world.timeout_s=6", "--no-progress"]


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_evaluate_prints_the_metrics_and_writes_json_and_trajectories(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    js, npz = tmp_path / "eval.json", tmp_path / "traj.npz"
    status, out, err = run(
        capsys, "evaluate", "--policy", "schedule", "--defenders", "5", "--episodes", "7", "--seed", "3",
        "--batch-size", "3", "--json", str(js), "--trajectories", str(npz), *FAST,
    )  # fmt: skip
    assert status == 0, err
    assert "success rate" in out and "95% Wilson CI [" in out
    assert "mean capture time of successful episodes" in out
    assert "breach rate" in out and "timeout rate" in out and "timeout: 6 s" in out

    data = json.loads(js.read_text())
    promised = ("episodes", "success_rate", "success_ci95", "mean_capture_time_s", "breach_rate",
                "timeout_rate", "policy", "defenders", "seed", "scenario", "timeout_s", "config")  # fmt: skip
    for key in promised:
        assert key in data, key
    assert (data["episodes"], data["policy"], data["defenders"], data["seed"]) == (7, "schedule", 5, 3)
    assert data["scenario"] == "paper" and data["timeout_s"] == 6.0
    assert data["config"]["world"]["timeout_s"] == 6.0 and len(data["success_ci95"]) == 2
    assert f"{data['success_rate']:.3f}" in out

    with np.load(npz) as f:
        arrays = {k: f[k] for k in f.files}
    steps = arrays["t"].shape[0]
    assert arrays["dt"].shape == () and float(arrays["dt"]) == pytest.approx(1 / 15)
    assert arrays["t"].dtype == np.float64 and arrays["t"][1] == pytest.approx(1 / 15)
    expected = {
        "defender_pos": (7, steps, 5, 2), "defender_vel": (7, steps, 5, 2), "attacker_pos": (7, steps, 2),
        "attacker_vel": (7, steps, 2), "theta": (7, steps, 5, 5), "outcome": (7,), "end_step": (7,),
    }  # fmt: skip
    for key, shape in expected.items():
        assert arrays[key].shape == shape, key
    for key in ("defender_pos", "defender_vel", "attacker_pos", "attacker_vel", "theta"):
        assert arrays[key].dtype.kind == "f", key
    assert arrays["outcome"].dtype.kind == "i" and arrays["end_step"].dtype.kind == "i"
    assert set(arrays["outcome"].tolist()) <= {0, 1, 2}
    assert steps == arrays["end_step"].max() + 1
    assert arrays["outcome"].tolist().count(1) == round(data["success_rate"] * 7)
    traj = Trajectories.load(str(npz))  # the core's loader reads the file back
    assert traj.defender_pos.shape == (7, steps, 5, 2)


@pytest.mark.parametrize(
    ("argv", "key"),
    [
        (["--set", "attacker.r_safe=-1"], "attacker.r_safe"),
        (["--set", "attacker.no_such_key=1"], "attacker.no_such_key"),
        (["--set", "world.timeout_s=abc"], "world.timeout_s"),
        (["--set", "world.walls=3"], "world.walls"),
        (["--set", "defender.u_max=20"], "defender.u_max"),
        (["--set", "nonsense"], "nonsense"),
        (["--scenario", "no_such_scenario"], "no_such_scenario"),
    ],
)
def test_bad_configuration_is_one_line_with_status_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], key: str
) -> None:
    status, out, err = run(capsys, "evaluate", "--policy", "direct", "--episodes", "2", *FAST, *argv)
    assert status == 2
    assert key in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and out == ""


def test_bad_config_file_names_the_key(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad = tmp_path / "lab.yaml"
    bad.write_text("defender:\n  u_mx: 3.0\n")
    status, _, err = run(capsys, "table", "--config", str(bad), "--episodes", "2", *FAST)
    assert status == 2 and "defender.u_mx" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["evaluate", "--policy", "no_such_policy"], "available: direct"),
        (["evaluate", "--policy", "direct", "--episodes", "0"], "--episodes"),
        (["evaluate", "--policy", "direct", "--defenders", "two"], "--defenders"),
        (["evaluate", "--episodes", "2"], "--policy"),
        (["evaluate", "--policy", "direct", "--json", "/no/such/folder/x.json"], "--json"),
        (["table", "--policies", "direct,actor", "--weights", "/no/such/actor.npz"], "actor"),
        (["evaluate", "--policy", "actor", "--weights", "/no/such/actor.npz"], "no actor file"),
        (["plot", "--trajectories", "/no/such/file.npz"], "no such file"),
        (["frobnicate"], "frobnicate"),
    ],
)
def test_bad_arguments_are_one_line_with_status_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    status, _, err = run(capsys, *argv, "--set", "world.timeout_s=6")
    assert status == 2
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_table_prints_a_markdown_row_per_policy_and_scenario(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    md = tmp_path / "table.md"
    status, out, err = run(
        capsys, "table", "--policies", "direct,schedule", "--scenarios", "paper,arena", "--episodes", "4",
        "--seed", "1", "--defenders", "4", "--out", str(md), *FAST,
    )  # fmt: skip
    assert status == 0, err
    lines = [ln for ln in out.splitlines() if ln.startswith("|")]
    assert lines[0].startswith("| policy | scenario | success | 95% CI")
    assert set(lines[1].replace("|", "").split()) <= {"---", "---:", ":---:"}
    rows = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:]]
    assert [(r[0], r[1]) for r in rows] == [
        ("direct", "paper"), ("direct", "arena"), ("schedule", "paper"), ("schedule", "arena"),
    ]  # fmt: skip
    for r in rows:
        assert 0.0 <= float(r[2]) <= 1.0
        lo, hi = (float(x) for x in r[3].strip("[]").split(","))
        assert lo <= float(r[2]) <= hi
        assert r[4] == "n/a" or float(r[4]) > 0
    assert "4 defenders, 4 episodes per row, seed 1, timeout 6 s" in out
    assert md.read_text().strip() in out


def test_demo_writes_a_table_and_figures(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    status, out, err = run(
        capsys, "demo", "--episodes", "4", "--scenarios", "paper", "--policy", "schedule",
        "--out", str(tmp_path), "--workers", "1", *FAST,
    )  # fmt: skip
    assert status == 0, err
    assert "| schedule | paper |" in out and "| direct | paper |" in out
    written = ("results.md", "results.json", "demo_trajectories.npz",
               "schedule_episode0000_trajectories.png", "schedule_episode0000_shape.png")  # fmt: skip
    for name in written:
        assert (tmp_path / name).stat().st_size > 0, name
        assert f"wrote {tmp_path / name}" in out
    # the figures draw the recorded demo episode: the PNGs are renderings of the figures of that record
    traj = Trajectories.load(str(tmp_path / "demo_trajectories.npz"))
    stored = traj.config()
    assert stored is not None
    assert (tmp_path / written[3]).read_bytes() == _png(trajectories_figure(traj, 0, stored))
    assert (tmp_path / written[4]).read_bytes() == _png(shape_figure(traj, 0))


def _png(fig: Figure) -> bytes:
    """The bytes the commands write for a figure (they save at 120 dpi)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    return buf.getvalue()


def test_python_dash_m_runs_the_same_command() -> None:
    """``python -m formpursuit`` in a real process: output, and a one-line error without traceback."""
    ok = subprocess.run(
        [sys.executable, "-m", "formpursuit", "evaluate", "--policy", "direct", "--episodes", "2", *FAST],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert ok.returncode == 0, ok.stderr
    assert "success rate" in ok.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "formpursuit", "evaluate", "--policy", "direct",
         "--set", "attacker.r_safe=-1"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert bad.returncode == 2 and "attacker.r_safe" in bad.stderr and "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def test_help_exits_zero(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = run(capsys, "evaluate", "--help")
    assert status == 0 and "--trajectories" in out


def test_trajectories_carry_their_config_and_plot_uses_it(capsys: pytest.CaptureFixture[str],
                                                           tmp_path: Path) -> None:
    npz = tmp_path / "arena.npz"
    status, _, err = run(capsys, "evaluate", "--policy", "direct", "--episodes", "2", "--seed", "1",
                         "--scenario", "arena", "--trajectories", str(npz), "--set", "world.r_cap=0.75",
                         *FAST)
    assert status == 0, err
    traj = Trajectories.load(str(npz))
    stored = traj.config()
    assert stored is not None and stored.world.walls and stored.world.r_cap == 0.75
    status, out, err = run(capsys, "plot", "--trajectories", str(npz), "--episode", "1",
                           "--out", str(tmp_path))
    assert status == 0, err
    assert "using the configuration stored in" in out
    png = (tmp_path / "episode0001_trajectories.png").read_bytes()
    assert png == _png(trajectories_figure(traj, 1, stored))  # drawn with the stored configuration
    assert png != _png(trajectories_figure(traj, 1, load_config()))  # not the default one (no walls)
    status, out, err = run(capsys, "plot", "--trajectories", str(npz), "--out", str(tmp_path),
                           "--set", "world.rho_p=3.0")
    assert status == 0 and "not the one stored" in out, err


def test_table_warns_when_overrides_make_scenarios_identical(capsys: pytest.CaptureFixture[str],
                                                             tmp_path: Path) -> None:
    same = tmp_path / "same.yaml"  # sets every key in which the scenarios paper and evasive differ
    same.write_text("attacker:\n  k_ap: 17.5\n")
    status, _, err = run(capsys, "table", "--policies", "direct", "--scenarios", "paper,evasive",
                         "--episodes", "2", "--config", str(same), *FAST)
    assert status == 0 and "scenarios paper and evasive give the same configuration" in err, err
    status, _, err = run(capsys, "table", "--policies", "direct", "--scenarios", "paper,evasive",
                         "--episodes", "2", *FAST)
    assert status == 0 and "same configuration" not in err
