"""The collision filter in the real safety nodes over ROS 2 (``formpursuit_nodes.robot.safety_node``).

``bodyguard_peers.py scenario`` runs, in one loopback network namespace, the safety node of each robot with
the lab's parameters as the launcher gives them, and stands in for motion capture and the bases (it
integrates the ``cmd_vel`` the safety nodes send into poses and publishes them on the mocap topics) and
for the robots' own nodes (team commands).  The checks are on the poses the stand-in integrated, so they
hold whatever the load: how fast a machine runs changes when things happen, not where the robots are.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")

from formpursuit.settings.config import config_dir, load_config
from formpursuit_nodes.launch.processes import ProcessSpec, loopback_env, run_isolated_group

pytestmark = pytest.mark.ros

PEERS = Path(__file__).with_name("bodyguard_peers.py")
LAB = load_config(config_dir() / "lab.yaml")
R, MARGIN, LEAD = LAB.bodies.defender_radius, LAB.bodies.margin, LAB.defence.unicycle_lead


def _scenario(tmp_path: Path, setup: str, seconds: float) -> dict[str, Any]:
    out = tmp_path / "scenario.json"
    spec = ProcessSpec("scenario", [sys.executable, str(PEERS), "scenario", "--setup", setup,
                                    "--seconds", str(seconds), "--out", str(out)],
                       wait=True, stdout=str(tmp_path / "scenario.log"),
                       stderr=str(tmp_path / "scenario.err"))
    res = run_isolated_group([spec], timeout_s=seconds + 60, grace_s=3.0,
                             env=loopback_env(log_dir=tmp_path / "ros_log"), work_dir=tmp_path)
    log = (tmp_path / "scenario.log").read_text() + (tmp_path / "scenario.err").read_text()
    assert not res.group.timed_out and out.is_file(), log[-4000:]
    data = json.loads(out.read_text())
    data["log"] = log
    assert data["ready"], log[-4000:]
    return data


def _track(data: dict[str, Any], robot: str) -> np.ndarray:
    """``[t, x, y]`` of ``robot``'s poses as the stand-in published them."""
    return np.array([[p[0], p[2], p[3]] for p in data["poses"] if p[1] == robot])


def _gap(data: dict[str, Any], a: str, b: str) -> np.ndarray:
    """Centre distance of ``a`` and ``b`` at every published pose (they are published together)."""
    pa, pb = _track(data, a), _track(data, b)
    return np.hypot(pa[:, 1] - pb[:, 1], pa[:, 2] - pb[:, 2])


def test_two_robots_driven_straight_at_each_other_stop_apart(tmp_path: Path) -> None:
    data = _scenario(tmp_path, "head_on", seconds=8.0)
    gap = _gap(data, "d0", "d1")
    v_max = LAB.defender.v_max
    # commanded at full speed for 8 s each, unguarded they would have met after (0.8 - 2 R) / 0.2 s = 3 s
    assert 2 * v_max * 8.0 > gap[0] - 2 * R
    assert gap.min() >= 2 * R + MARGIN, (gap.min(), data["log"][-3000:])  # never closer than the margin
    # and they did drive: facing each other they stop with their lead points at the filter's distance,
    # their centres 2 R + margin + 4 lead apart (0.43 m), approached exponentially (0.03 m: the part of
    # the gap 8 s at the barrier rate leaves, with the delays of poses and commands)
    assert gap[-1] < 2 * R + MARGIN + 4 * LEAD + 0.03, gap[-1]
    cmds = [c for c in data["commands"] if c[0] >= data["t_ready"]]
    for robot in ("d0", "d1"):
        mine = [c for c in cmds if c[1] == robot]
        assert any(0.0 < c[2] < v_max - 1e-9 for c in mine), robot  # the filter slowed the command
        assert max(c[2] for c in mine[-5:]) < 0.25 * v_max, mine[-5:]  # and held it to a crawl at the end
        # the base heard its safety node between team commands: the held command was guarded again as the
        # poses changed (the timer), not only when a team command came
        assert len(mine) >= 2 * data["team_sent"][robot], (len(mine), data["team_sent"][robot])
    assert "collision filter" in data["log"] and "filtered" in data["log"]
    print(f"head on: from {gap[0]:.3f} m to {gap[-1]:.3f} m apart, closest {gap.min():.3f} m "
          f"(2 R + margin {2 * R + MARGIN:.3f} m)")


def test_a_capturer_still_reaches_the_attacker(tmp_path: Path) -> None:
    data = _scenario(tmp_path, "capture", seconds=25.0)
    reach = _gap(data, "d0", "a")
    assert data["captured_at"] is not None, data["log"][-3000:]
    assert reach.min() < LAB.world.r_cap, reach.min()  # the capture, at contact plus a margin
    # past its teammate beside the path without touching it (the filter keeps the margin: it acted)
    assert _gap(data, "d0", "d1").min() >= 2 * R + MARGIN
    assert "[d0.safety]: collision filter: command changed" in data["log"], data["log"][-3000:]
    for robot in ("d1", "a"):  # the others stood still (no team command: their safety nodes said zero)
        track = _track(data, robot)
        assert np.abs(track[:, 1:] - track[0, 1:]).max() == 0.0, robot
    print(f"capture: {reach.min():.3f} m (r_cap {LAB.world.r_cap} m) after "
          f"{data['captured_at'] - data['t_ready']:.1f} s; closest to the teammate "
          f"{_gap(data, 'd0', 'd1').min():.3f} m")
