"""Draw a recorded ROS run like the batched simulator's episodes (``formpursuit.evaluation.plots``).

    formpursuit-plot-run run.mcap --out plots/

Builds a one-episode ``formpursuit.sim.batched.Trajectories`` from the recording: time runs from the episode's
start (the first ``running`` status, else the first pose) to its end (the first finished status, else the
last pose) on a grid of ``--dt`` s; positions are interpolated from the mocap poses (receive times),
velocities are their finite differences, each defender's ``theta`` is its latest shape estimate (held), and
the outcome is the final status.  Writes ``<stem>_episode0000_trajectories.png`` and ``..._shape.png``.
The configuration (field, protected disk) comes from ``--config``/``--scenario`` or the recording's run
metadata.  Needs no ROS daemon, only the message classes to decode.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from formpursuit.settings.config import load_config
from formpursuit.sim.batched import Outcome, Trajectories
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


def plot_run(path: str | Path, out_dir: str | Path, config: str | None = None, scenario: str | None = None,
             dt: float = 1.0 / 15.0) -> list[Path]:
    """Both figures of a recording into ``out_dir``; returns the PNG paths."""
    from formpursuit.evaluation.plots import plot_episode

    info = read_run_info(path)
    cfg = load_config(config or info.get("config") or None, scenario=scenario or info.get("scenario") or None)
    traj = trajectories_from_recording(path, dt)
    return plot_episode(traj, 0, cfg, out_dir, prefix=f"{Path(path).stem}_")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="formpursuit-plot-run", description=__doc__.split("\n\n")[0])
    ap.add_argument("recording", type=Path, help="MCAP file written by formpursuit-launch --record")
    ap.add_argument("--out", type=Path, required=True, help="output folder (created)")
    ap.add_argument("--config", default=None, help="formpursuit YAML (default: the recording's)")
    ap.add_argument("--scenario", default=None, help="scenario name (default: the recording's)")
    ap.add_argument("--dt", type=float, default=1.0 / 15.0, help="time step of the resampled episode [s]")
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    for out in plot_run(args.recording, args.out, args.config, args.scenario, args.dt):
        print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
