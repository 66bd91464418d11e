"""formpursuit-plot-run with bodies: robots drawn as discs of their radius, and the episode summary's
separation figures computed from a recorded run's trajectories (a made-up one here: no ROS process)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from matplotlib.patches import Circle

from formpursuit.evaluation.plots import trajectories_figure
from formpursuit.settings.config import config_dir, load_config
from formpursuit.sim.batched import Outcome, Trajectories
from formpursuit_nodes.station.plot_run import draw_bodies, run_radii, separation_summary, summary_lines

pytestmark = pytest.mark.ros


def made_up_run() -> Trajectories:
    """Two defenders closing on each other until they touch (0.21 m) and an attacker at the +y wall."""
    steps = 11
    gap = np.linspace(0.6, 0.21, steps)
    dpos = np.stack([np.stack([-gap / 2, np.zeros(steps)], -1), np.stack([gap / 2, np.zeros(steps)], -1)], 1)
    apos = np.tile([0.5, 2.5 - 0.105 - 0.01], (steps, 1))
    return Trajectories(dt=0.1, t=np.arange(steps) * 0.1, defender_pos=dpos[None],
                        defender_vel=0 * dpos[None], attacker_pos=apos[None], attacker_vel=0 * apos[None],
                        theta=np.zeros((1, steps, 2, 5)), outcome=np.array([int(Outcome.TIMEOUT)]),
                        end_step=np.array([steps - 1]))


def test_the_run_s_radii_come_from_its_metadata_else_the_configuration() -> None:
    lab = load_config(config_dir() / "lab.yaml")
    names = ["d0", "d1", "a"]
    assert run_radii(names, {}, lab) == [0.105, 0.105, 0.105]
    assert run_radii(names, {"radii": {"d0": 0.12, "a": 0.0}}, lab) == [0.12, 0.105, 0.0]
    assert run_radii(names, {}, load_config()) == [0.0, 0.0, 0.0]


def test_the_summary_of_a_recorded_run_and_its_words() -> None:
    lab = load_config(config_dir() / "lab.yaml")
    traj = made_up_run()
    names, radii = ["d0", "d1", "a"], [0.105, 0.105, 0.105]
    judged = separation_summary(traj, names, radii, lab, begins=None)  # no contact stream: from the poses
    assert judged["contacts"] == {"defender_defender": 1, "wall": 0, "attacker": 0, "from": "poses"}
    sep = judged["separation"]
    assert sep["defenders_min_centre_m"] == pytest.approx(0.21, abs=1e-12)  # linspace's rounding
    assert sep["min_wall_gap_m"] == pytest.approx(0.01, abs=1e-12)
    assert sep["min_wall_gap_robot"] == ["a", "+y"]
    reported = separation_summary(traj, names, radii, lab, begins=["defender_defender", "wall", "wall"])
    assert reported["contacts"] == {"defender_defender": 1, "wall": 2, "attacker": 0,
                                    "from": "contact model"}
    words = summary_lines(reported)
    assert words[0] == "contacts (contact model): defender-defender 1, wall 2, attacker (not the capture) 0"
    assert "(d0 - d1)" in words[1] and "smallest wall gap 0.0100 m (a at +y)" in words[-1]


def test_bodies_are_drawn_as_discs_of_their_radius_at_the_start_and_the_end() -> None:
    lab = load_config(config_dir() / "lab.yaml")
    traj = made_up_run()
    fig = trajectories_figure(traj, 0, lab)
    ax = fig.axes[0]
    before = len(ax.patches)
    draw_bodies(ax, traj, [0.105, 0.12, 0.0])  # the attacker a point: not drawn
    discs = [p for p in ax.patches[before:] if isinstance(p, Circle)]
    assert sorted(round(p.get_radius(), 6) for p in discs) == [0.105, 0.105, 0.12, 0.12]
    assert {tuple(np.round(p.center, 6)) for p in discs} == {(-0.3, 0.0), (-0.105, 0.0), (0.3, 0.0),
                                                            (0.105, 0.0)}
