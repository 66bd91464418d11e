"""The episode summary's separations and contacts (formpursuit.sim.separation) and their place in the
Referee's result file."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from formpursuit.settings.config import config_dir, load_config
from formpursuit.sim.referee import Announcement, Referee
from formpursuit.sim.separation import SeparationLog, contact_kind, wall_gaps

NAMES = ["d0", "d1", "a"]
R = [0.1, 0.1, 0.1]


def test_the_smallest_separations_and_who_had_them() -> None:
    log = SeparationLog(NAMES, R, (2.0, 2.5))
    log.update([[0.0, 0.0], [0.5, 0.0], [0.0, 1.0]])
    log.update([[0.0, 0.0], [0.3, 0.0], [0.0, 0.25]])  # d1 closer to d0; a closer still
    log.update([[1.0, 0.0], [0.3, 0.0], [1.75, 2.0]])  # everyone apart again; a near the +x wall
    s = log.summary()["separation"]
    assert s["min_centre_m"] == pytest.approx(0.25) and s["min_centre_pair"] == ["d0", "a"]
    assert s["min_gap_m"] == pytest.approx(0.05) and s["min_gap_pair"] == ["d0", "a"]
    assert s["defenders_min_centre_m"] == pytest.approx(0.3)
    assert s["defenders_min_centre_pair"] == ["d0", "d1"]
    assert s["defenders_min_gap_m"] == pytest.approx(0.1)
    assert s["min_wall_gap_m"] == pytest.approx(0.15) and s["min_wall_gap_robot"] == ["a", "+x"]
    assert s["radii"] == {"d0": 0.1, "d1": 0.1, "a": 0.1} and s["frames"] == 3


def test_no_frame_no_figures_and_the_summary_is_json() -> None:
    summary = SeparationLog(NAMES, R).summary()
    assert summary["separation"]["min_gap_m"] is None and summary["separation"]["min_wall_gap_m"] is None
    assert summary["contacts"] == {"defender_defender": 0, "wall": 0, "attacker": 0, "from": "poses"}
    json.dumps(summary, allow_nan=False)


def test_a_touch_seen_through_noisy_poses_counts_once() -> None:
    """Contact begins at touch_gap and ends only release_gap beyond it: poses that jitter by 2 mm around
    contact are one contact, and a real parting and second touch is a second."""
    rng = np.random.default_rng(0)
    log = SeparationLog(NAMES, R, None, touch_gap=0.0, release_gap=0.01)
    begun = []
    for k in range(200):
        apart = 0.2 + (0.05 if 80 <= k < 100 else 0.0) + rng.normal(0.0, 0.002)  # 0.2 m: d0, d1 in contact
        begun += log.update([[0.0, 0.0], [apart, 0.0], [0.0, 3.0]])
    assert begun == [(0, 1), (0, 1)]
    assert log.summary()["contacts"]["defender_defender"] == 2


def test_kinds_and_wall_gaps() -> None:
    assert contact_kind((0, 1), attacker=2) == "defender_defender"
    assert contact_kind((1, 2), attacker=2) == "attacker" and contact_kind((2, "+y"), attacker=2) == "wall"
    gaps = wall_gaps([[1.9, -2.0]], [0.1], (2.0, 2.5))
    np.testing.assert_allclose(gaps, [[3.8, 0.0, 0.4, 4.4]], rtol=0, atol=1e-12)  # rounding of 1 m sums


def test_counted_by_the_caller_when_not_from_poses() -> None:
    log = SeparationLog(NAMES, R, count_from_poses=False)
    assert log.update([[0.0, 0.0], [0.1, 0.0], [0.0, 3.0]]) == []  # overlapping, but not judged here
    log.count("wall", 2)
    assert log.summary()["contacts"] == {"defender_defender": 0, "wall": 2, "attacker": 0,
                                         "from": "contact model"}
    with pytest.raises(ValueError, match="unknown contact kind"):
        log.count("floor")


def test_the_referee_writes_the_figures_and_the_capture_is_no_contact(tmp_path: Path) -> None:
    """A capture at contact (r_cap equal to the two radii) is the capture, not an attacker contact; the
    result file holds the separations judged from the same positions, the fresh defenders only."""
    lab = load_config(config_dir() / "lab.yaml")
    out = tmp_path / "result.json"
    said: list[Announcement] = []
    r_cap = lab.world.r_cap
    log = SeparationLog(NAMES, [0.105, 0.105, r_cap - 0.105], (2.0, 2.5))
    ref = Referee(lab.world, 10.0, NAMES[:2], 0, said.append, lambda _: None, str(out), separation=log)
    ref.start()
    ref.decide([[0.0, 1.0], [0.21, 1.0]], [1.0, -1.5])  # the defenders touch
    ref.decide([[0.0, 1.0]], [1.0, -1.0], ids=[0])  # d1's pose is stale: only d0 judged
    ref.decide([[0.0, 1.0], [1.0, -1.0 + r_cap]], [1.0, -1.0])  # d1 captures at contact
    result = json.loads(out.read_text())
    assert result["state"] == "captured" and result["capturer_id"] == 1
    assert result["contacts"]["defender_defender"] == 1 and result["contacts"]["attacker"] == 0
    sep = result["separation"]
    # 1e-12 m: the centre distances are differences of the given coordinates, exact to rounding
    assert math.isclose(sep["defenders_min_gap_m"], 0.0, abs_tol=1e-12)
    assert math.isclose(sep["defenders_min_centre_m"], 0.21, abs_tol=1e-12)
    assert sep["frames"] == 3 and math.isclose(sep["min_gap_m"], 0.0, abs_tol=1e-12)
