"""Draw a recorded ROS run like the batched simulator's episodes (``formpursuit.evaluation.plots``).

    formpursuit-plot-run run.mcap --out plots/

Builds a one-episode ``formpursuit.sim.batched.Trajectories`` from the recording: time runs from the episode's
start (the first ``running`` status, else the first pose) to its end (the first finished status, else the
last pose) on a grid of ``--dt`` s; positions are interpolated from the mocap poses (receive times),
velocities are their finite differences, each defender's ``theta`` is its latest shape estimate (held), and
the outcome is the final status.  Writes ``<stem>_episode0000_trajectories.png`` and ``..._shape.png``.
The configuration (field, protected disk, bodies) comes from ``--config``/``--scenario`` or the recording's
run metadata.  Needs no ROS daemon, only the message classes to decode.

Robots with bodies are drawn as discs of their radius (the run metadata's ``radii``, else the
configuration's ``bodies``) where they start (outlined) and end (filled), and the run's separation
figures are printed as the episode summary holds them (``formpursuit.sim.separation``): the smallest
centre distance and gap over every pair and over the defenders, the smallest wall gap, from the recorded
poses on the resampled grid; the contacts counted from the simulator's contact reports
(``/formpursuit/contacts``) when the recording holds them, else judged from the poses.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from formpursuit.settings.config import Config, load_config
from formpursuit.sim.batched import Outcome, Trajectories
from formpursuit.sim.separation import SeparationLog
from formpursuit_nodes.station.recording import iter_recording, read_run_info

_OUTCOMES = {"captured": Outcome.CAPTURE, "breached": Outcome.BREACH, "timeout": Outcome.TIMEOUT}


def trajectories_from_recording(path: str | Path, dt: float = 1.0 / 15.0, robot_prefix: str | None = None,
                                attacker: str | None = None) -> Trajectories:
    """A one-episode ``Trajectories`` (batch 1) from a recording; see the module doc."""
    from formpursuit_msgs_py.poses import decode_pose
    from formpursuit_msgs_py.shapes import decode_shape_any
    from formpursuit_msgs_py.status import decode_status

    info = read_run_info(path)
    prefix = robot_prefix if robot_prefix is not None else str(info.get("robot_prefix", "d"))
    att_name = attacker if attacker is not None else str(info.get("attacker_robot", "a"))
    poses: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
    shapes: dict[int, list[tuple[float, np.ndarray]]] = defaultdict(list)
    t_start = t_end = None
    final_state = "running"
    for m in iter_recording(path):
        t = m.log_time_ns * 1e-9
        if m.kind == "pose":
            p = decode_pose(m.decode())
            poses[m.robot].append((t, p.x, p.y))
        elif m.kind == "shape":
            est = decode_shape_any(m.decode()).estimate
            shapes[est.sender_id].append((t, np.asarray(est.theta)))
        elif m.kind == "status":
            status = decode_status(m.decode())
            if status.state.value == "running" and t_start is None:
                t_start = t
            if status.finished and t_end is None:
                t_end, final_state = t, status.state.value
    pattern = re.compile(re.escape(prefix) + r"(\d+)")
    ids = sorted(int(mt.group(1)) for r in poses if (mt := pattern.fullmatch(r)))
    if not ids or att_name not in poses:
        raise ValueError(f"{path}: no poses of defenders {prefix}<i> and attacker {att_name}")
    if ids != list(range(len(ids))):
        raise ValueError(f"{path}: defender ids {ids} are not 0..n-1")
    all_t = [s[0] for r in poses.values() for s in r]
    t0 = t_start if t_start is not None else min(all_t)
    t1 = t_end if t_end is not None else max(all_t)
    steps = max(int(np.floor((t1 - t0) / dt)), 1)
    grid = t0 + dt * np.arange(steps + 1)

    def track(robot: str) -> np.ndarray:
        arr = np.array(poses[robot], dtype=np.float64)
        return np.stack([np.interp(grid, arr[:, 0], arr[:, 1]), np.interp(grid, arr[:, 0], arr[:, 2])], -1)

    n = len(ids)
    dpos = np.stack([track(f"{prefix}{i}") for i in ids], axis=1)  # [T, n, 2]
    apos = track(att_name)  # [T, 2]
    theta = np.zeros((steps + 1, n, 5))
    for i in ids:
        samples = shapes.get(i, [])
        if not samples:
            theta[:, i] = np.nan
            continue
        times = np.array([s[0] for s in samples])
        values = np.stack([s[1] for s in samples])
        idx = np.clip(np.searchsorted(times, grid, side="right") - 1, 0, len(samples) - 1)
        theta[:, i] = values[idx]
    outcome = _OUTCOMES.get(final_state, Outcome.RUNNING)
    return Trajectories(
        dt=dt,
        t=np.asarray(grid - t0, dtype=np.float64),
        defender_pos=dpos[None],
        defender_vel=np.gradient(dpos, dt, axis=0)[None],
        attacker_pos=apos[None],
        attacker_vel=np.gradient(apos, dt, axis=0)[None],
        theta=theta[None],
        outcome=np.array([int(outcome)]),
        end_step=np.array([steps]),
    )


def robot_names(traj: Trajectories, info: dict[str, object]) -> list[str]:
    """The recorded run's robots in the episode's order: defenders ``<prefix>0 ..``, then the attacker."""
    prefix, att = str(info.get("robot_prefix", "d")), str(info.get("attacker_robot", "a"))
    return [f"{prefix}{i}" for i in range(traj.defender_pos.shape[2])] + [att]


def run_radii(names: list[str], info: dict[str, object], cfg: Config) -> list[float]:
    """Every robot's body radius [m]: the run metadata's ``radii`` (the launcher's, roster included), else
    the configuration's for its role."""
    given = info.get("radii")
    radii = given if isinstance(given, dict) else {}
    default = [cfg.bodies.defender_radius] * (len(names) - 1) + [cfg.bodies.attacker_radius]
    return [float(radii.get(name, r)) for name, r in zip(names, default, strict=True)]


def contact_begins(path: str | Path) -> list[str] | None:
    """The kind of every contact the simulator reported beginning in the recording (``None``: the
    recording holds no contact stream, e.g. a real run's)."""
    from formpursuit_msgs_py.contacts import decode_contact

    kinds: list[str] | None = None
    for m in iter_recording(path):
        if m.kind == "contacts":
            report = decode_contact(m.decode())
            kinds = [*(kinds or []), *([report.kind] if report.event == "begin" else [])]
    return kinds


def separation_summary(traj: Trajectories, names: list[str], radii: list[float], cfg: Config,
                       begins: list[str] | None) -> dict[str, object]:
    """The episode summary's ``contacts`` and ``separation`` (module doc) of a recorded run."""
    w = cfg.world
    log = SeparationLog(names, radii, (w.field_x / 2, w.field_y / 2) if w.walls else None,
                        count_from_poses=begins is None)
    for kind in begins or []:
        log.count(kind)
    end = int(traj.end_step[0])
    for k in range(end + 1):
        log.update(np.concatenate([traj.defender_pos[0, k], traj.attacker_pos[0, k][None]]))
    return log.summary()


def summary_lines(summary: dict[str, object]) -> list[str]:
    """The separation figures in words."""
    c, s = summary["contacts"], summary["separation"]
    assert isinstance(c, dict) and isinstance(s, dict)

    def mm(value: object) -> str:
        return "-" if value is None else f"{float(value):.4f} m"  # type: ignore[arg-type]

    def pair(key: str) -> str:
        return " - ".join(s[key]) if s[key] else ""

    lines = [f"contacts ({c['from']}): defender-defender {c['defender_defender']}, wall {c['wall']}, "
             f"attacker (not the capture) {c['attacker']}",
             f"smallest centre distance {mm(s['min_centre_m'])} ({pair('min_centre_pair')}), "
             f"gap {mm(s['min_gap_m'])} ({pair('min_gap_pair')})",
             f"defenders: smallest centre distance {mm(s['defenders_min_centre_m'])} "
             f"({pair('defenders_min_centre_pair')}), gap {mm(s['defenders_min_gap_m'])} "
             f"({pair('defenders_min_gap_pair')})"]
    if s["min_wall_gap_m"] is not None:
        lines.append(f"smallest wall gap {mm(s['min_wall_gap_m'])} ({' at '.join(s['min_wall_gap_robot'])})")
    return lines


def draw_bodies(ax: Any, traj: Trajectories, radii: list[float]) -> None:
    """Every robot with a body as a disc of its radius: outlined where it starts, filled where it ends."""
    from matplotlib import colormaps
    from matplotlib.patches import Circle

    end = int(traj.end_step[0])
    n = traj.defender_pos.shape[2]
    cmap = colormaps["tab10" if n <= 10 else "viridis"]  # the colours of the paths
    for k, r in enumerate(radii):
        if r <= 0:
            continue
        track = traj.attacker_pos[0] if k == n else traj.defender_pos[0, :, k]
        colour = "black" if k == n else cmap(k if n <= 10 else k / max(n - 1, 1))
        ax.add_patch(Circle(tuple(track[0]), r, fill=False, ls="--", lw=0.8, color=colour))
        ax.add_patch(Circle(tuple(track[end]), r, color=colour, alpha=0.35, lw=0))


def plot_run(path: str | Path, out_dir: str | Path, config: str | None = None, scenario: str | None = None,
             dt: float = 1.0 / 15.0, summary: dict[str, object] | None = None) -> list[Path]:
    """Both figures of a recording into ``out_dir``; returns the PNG paths.  ``summary``, when given, is
    filled with the run's separation figures (:func:`separation_summary`)."""
    from formpursuit.evaluation.plots import plot_shape_parameters, trajectories_figure

    info = read_run_info(path)
    cfg = load_config(config or info.get("config") or None, scenario=scenario or info.get("scenario") or None)
    traj = trajectories_from_recording(path, dt)
    names = robot_names(traj, info)
    radii = run_radii(names, info, cfg)
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"{Path(path).stem}_episode0000"
    fig = trajectories_figure(traj, 0, cfg)
    draw_bodies(fig.axes[0], traj, radii)
    fig.savefig(folder / f"{stem}_trajectories.png", dpi=120)
    out = [folder / f"{stem}_trajectories.png",
           plot_shape_parameters(traj, 0, folder / f"{stem}_shape.png")]
    if summary is not None:
        summary.update(separation_summary(traj, names, radii, cfg, contact_begins(path)))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="formpursuit-plot-run", description=__doc__.split("\n\n")[0])
    ap.add_argument("recording", type=Path, help="MCAP file written by formpursuit-launch --record")
    ap.add_argument("--out", type=Path, required=True, help="output folder (created)")
    ap.add_argument("--config", default=None, help="formpursuit YAML (default: the recording's)")
    ap.add_argument("--scenario", default=None, help="scenario name (default: the recording's)")
    ap.add_argument("--dt", type=float, default=1.0 / 15.0, help="time step of the resampled episode [s]")
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    summary: dict[str, object] = {}
    for out in plot_run(args.recording, args.out, args.config, args.scenario, args.dt, summary=summary):
        print(out)
    for line in summary_lines(summary):
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
