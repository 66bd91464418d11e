"""Shape commander over ROS: the team's shape estimates follow the broadcast rate commands.

``formpursuit-launch --commander SCRIPT --record FILE`` runs the simulator, a still attacker, 3 defenders
with ``policy: commander`` and the commander; the recording then shows the commands and every defender's
broadcast estimate.  Each tick integrates a defender's estimate over ``1 / rate_hz`` and broadcasts it once,
and negotiation sums to zero over the team (up to the delay of the neighbours' broadcasts), so over the
scaling segment the team's mean ``zeta`` grows by ``rate / rate_hz`` per tick the defenders ran in it, and
the mean ``phi`` likewise in the rotation one; the first 2 s at zero rate let the estimates converge
first.  The segments come in the script's order; counting ticks instead of seconds keeps the check true on
a machine too loaded to tick at 15 Hz (the segments' wall-clock lengths are printed, and measured by
``bench/bench_ros.py --suites commander``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

from formpursuit_nodes.launch.processes import run_bounded

pytest.importorskip("rclpy")
pytest.importorskip("mcap")

from formpursuit_nodes.kit.params import params_from_files
from formpursuit_nodes.robot.defender_node import PARAMS as DEFENDER_PARAMS
from formpursuit_nodes.station.commander_node import load_script

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
N = 3
ZETA_RATE, ZETA_S = 0.25, 3.0
PHI_RATE, PHI_S = 0.4, 2.0
SCRIPT = f"""
segments:
  - {{name: hold, duration: 2.0, rates: [0, 0, 0, 0, 0]}}
  - {{name: grow, duration: {ZETA_S}, rates: [0, 0, 0, {ZETA_RATE}, 0]}}
  - {{name: rotate, duration: {PHI_S}, rates: [0, 0, {PHI_RATE}, 0, 0]}}
  - {{name: hold, duration: 1.0, rates: [0, 0, 0, 0, 0]}}
"""


def test_script_parsing_and_limits(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(SCRIPT)
    script = load_script(path, a_max=[1.6, 1.6, 1.5, 1.0, 2.0])
    assert script.duration == pytest.approx(2 + ZETA_S + PHI_S + 1)
    assert script.at(0.5)[1].name == "hold" and script.at(2.5)[1].rates[3] == ZETA_RATE  # type: ignore[union-attr]
    assert script.at(100.0) == (4, None)
    with pytest.raises(ValueError, match="exceed a_max"):
        load_script(path, a_max=[1.0, 1.0, 0.1, 1.0, 1.0])
    load_script(REPO / "config" / "shape_manipulation.yaml", a_max=[0.08, 0.08, 0.375, 0.05, 0.5])


def _ticks_between(samples: dict[int, list[tuple[float, np.ndarray]]], t0: float, t1: float) -> float:
    """Mean over defenders of the number of estimates each broadcast in ``(t0, t1]`` (one per tick)."""
    return float(np.mean([sum(t0 < t <= t1 for t, _ in series) for series in samples.values()]))


def _team_mean(samples: dict[int, list[tuple[float, np.ndarray]]], t: float) -> np.ndarray:
    """Mean over defenders of each one's latest estimate at time ``t`` (phi unwrapped per defender)."""
    rows = []
    for series in samples.values():
        times = np.array([s[0] for s in series])
        k = int(np.searchsorted(times, t, side="right")) - 1
        rows.append(series[max(k, 0)][1])
    return np.mean(rows, axis=0)


@pytest.mark.slow
def test_team_shape_follows_commanded_rates(tmp_path: Path) -> None:
    from formpursuit_msgs_py.shape_rates import decode_shape_rates
    from formpursuit_msgs_py.shapes import decode_shape_any
    from formpursuit_nodes.station.recording import iter_recording

    script = tmp_path / "script.yaml"
    script.write_text(SCRIPT)
    rec = tmp_path / "run.mcap"
    argv = [sys.executable, "-m", "formpursuit_nodes.launch.launcher", "--defenders", str(N), "--seed", "0",
            "--commander", str(script), "--attacker", "parked",
            "--timeout", "10", "--record", str(rec), "--grace", "2"]
    env = dict(os.environ)
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
    run = run_bounded(argv, env=env, timeout_s=70, log=tmp_path / "launch.log")
    text = (tmp_path / "launch.log").read_text()
    assert not run.timed_out, text[-3000:]
    assert "formpursuit-launch: timeout" in text, text[-3000:]  # nobody moved the still attacker
    assert "policy commander" in text and "[cmdr]" in text
    commands: list[tuple[float, np.ndarray]] = []
    shapes: dict[int, list[tuple[float, np.ndarray]]] = {}
    for m in iter_recording(rec):
        if m.topic == "/formpursuit/shape_rate_cmd":
            commands.append((m.log_time_ns * 1e-9, np.asarray(decode_shape_rates(m.decode()))))
        elif m.kind == "shape":
            e = decode_shape_any(m.decode()).estimate
            shapes.setdefault(e.sender_id, []).append((m.log_time_ns * 1e-9, np.array(e.theta)))
    assert sorted(shapes) == list(range(N)) and commands
    for series in shapes.values():  # unwrap phi along each defender's own series
        phis = np.unwrap([s[1][2] for s in series])
        for k, (_, th) in enumerate(series):
            th[2] = phis[k]

    def first(after: float, pred: object) -> float:
        for t, r in commands:
            if t > after and pred(r):  # type: ignore[operator]
                return t
        raise AssertionError(f"no such command after {after}")

    # the script's segments, in its order: hold, grow (zeta only), rotate (phi only), zero
    grow_t = first(-np.inf, lambda r: r[3] != 0)
    assert all(not np.any(r) for t, r in commands if t < grow_t)
    rot_t = first(grow_t, lambda r: r[2] != 0)
    end_t = first(rot_t, lambda r: not np.any(r))
    assert all(np.array_equal(r, [0, 0, 0, ZETA_RATE, 0]) for t, r in commands if grow_t <= t < rot_t)
    assert all(np.array_equal(r, [0, 0, PHI_RATE, 0, 0]) for t, r in commands if rot_t <= t < end_t)
    assert all(not np.any(r) for t, r in commands if t >= end_t)
    dt = 1.0 / float(params_from_files([REPO / "config" / "ros_defender.yaml"], "/d0/defender").get(
        "rate_hz", next(spec.default for spec in DEFENDER_PARAMS if spec.name == "rate_hz")))
    ticks_grow, ticks_rot = _ticks_between(shapes, grow_t, rot_t), _ticks_between(shapes, rot_t, end_t)
    assert ticks_grow > 5 and ticks_rot > 5, (ticks_grow, ticks_rot)
    d_grow = _team_mean(shapes, rot_t) - _team_mean(shapes, grow_t)
    d_rot = _team_mean(shapes, end_t) - _team_mean(shapes, rot_t)
    assert d_grow[3] == pytest.approx(ZETA_RATE * dt * ticks_grow, rel=0.2), (d_grow, ticks_grow)
    assert d_rot[2] == pytest.approx(PHI_RATE * dt * ticks_rot, rel=0.2), (d_rot, ticks_rot)
    assert abs(d_grow[2]) < 0.1 and abs(d_rot[3]) < 0.1  # the other parameter held still
    before = _team_mean(shapes, grow_t - 0.2) - _team_mean(shapes, grow_t - 1.0)
    # Zero rate: only negotiation moves the estimates. Synchronous negotiation keeps the team mean exactly;
    # these nodes negotiate asynchronously on neighbours' last broadcasts (up to one 67 ms tick old), so the
    # mean drifts a little while the estimates converge (measured 0.064 rad in 0.8 s in one run). Bounded
    # like the held parameters above.
    assert np.all(np.abs(before[2:4]) < 0.1), before
    print(f"grow segment {rot_t - grow_t:.2f} s of {ZETA_S:g} (wall, as recorded), {ticks_grow:.1f} ticks: "
          f"commanded zeta +{ZETA_RATE * dt * ticks_grow:.3f} m, team mean +{d_grow[3]:.3f} m; "
          f"rotate segment {end_t - rot_t:.2f} s of {PHI_S:g}, {ticks_rot:.1f} ticks: commanded phi "
          f"+{PHI_RATE * dt * ticks_rot:.3f} rad, team mean +{d_rot[2]:.3f} rad")
