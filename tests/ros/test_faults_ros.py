"""Short ROS runs of the fault experiments (docs/security.md; the figures over 20 seeds come from
``bench/ros_faults.py``): an authenticated teammate that lies, an outsider that spoofs and replays, a
robot killed mid-episode.  Each is one seeded episode through ``formpursuit-launch`` in its own loopback
network namespace; the team must capture, every surviving node must end with its exit report, and the
drops must show the fault was really there."""

from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

import pytest

from formpursuit_nodes.launch.processes import run_bounded

pytestmark = [pytest.mark.ros, pytest.mark.slow]
N, SEED, TIMEOUT_S = 6, 3, 40.0


def _launch(tmp_path: Path, *extra: str) -> tuple[dict, str, dict[str, dict]]:
    pytest.importorskip("rclpy")
    result_file = tmp_path / "result.json"
    argv = [sys.executable, "-m", "formpursuit_nodes.launch.launcher",
            "--defenders", str(N), "--seed", str(SEED),
            "--timeout", str(TIMEOUT_S), "--result-file", str(result_file), "--grace", "2", *extra]
    env = dict(os.environ)
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
    run = run_bounded(argv, env=env, timeout_s=TIMEOUT_S + 150, log=tmp_path / "launch.log")
    text = (tmp_path / "launch.log").read_text()
    assert not run.timed_out and result_file.is_file(), text[-4000:]
    reports = {m.group(1): json.loads(m.group(2))
               for m in re.finditer(r"\[(d\d+)\] .*: trust (\{.*\}) tick_errors 0 ", text)}
    return json.loads(result_file.read_text()), text, reports


def test_a_lying_teammate_with_a_valid_key_is_trimmed(tmp_path: Path) -> None:
    result, text, reports = _launch(tmp_path, "--auth", "--rogue-defender", "2", "--trim-f", "1")
    assert result["state"] == "captured" and result["capturer_id"] != 2, result
    # every node ran to its end without a tick error
    assert set(reports) == {f"d{i}" for i in range(N)}, text[-3000:]
    assert all(r["accepted"].get("d2", 0) > 10 for k, r in reports.items() if k != "d2")  # it was heard


def test_an_outsider_spoofing_and_replaying_is_ignored(tmp_path: Path) -> None:
    result, text, reports = _launch(tmp_path, "--auth", "--rogue", "spoof,replay,status:2")
    assert result["state"] == "captured", result
    assert set(reports) == {f"d{i}" for i in range(N)}, text[-3000:]
    drops = {k: sum(r["dropped"].get(k, 0) for r in reports.values())
             for k in ("bad_mac", "unsigned", "old_version", "replay")}
    assert all(v > 10 for v in drops.values()), drops


def test_a_killed_robot_leaves_and_the_rest_reform(tmp_path: Path) -> None:
    result, text, reports = _launch(tmp_path, "--auth", "--kill", "d2@0.5")
    assert "killed d2" in text
    assert result["state"] == "captured" and result["capturer_id"] != 2, result
    assert set(reports) == {f"d{i}" for i in range(N) if i != 2}, text[-3000:]
    reformed = set(re.findall(rf"\[(d\d+)\] .*team re-formed: members \[0, 1, 3, 4, 5\], n = {N - 1}", text))
    assert reformed == {"d0", "d1", "d3", "d4", "d5"}, reformed
