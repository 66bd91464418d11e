"""Over ROS 2: the attacker node runs a user's strategy file (examples/zigzag_attacker.py) through the same
interface as the batched simulator, in the launcher's loopback network namespace, to an outcome."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import pytest

from formpursuit_nodes.launch.processes import run_bounded

pytest.importorskip("rclpy")

pytestmark = [pytest.mark.ros, pytest.mark.slow]

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "zigzag_attacker.py"
EPISODE_TIMEOUT_S = 25.0
WALL_BOUND_S = 90.0


def test_attacker_node_runs_a_strategy_from_a_user_file(tmp_path: Path) -> None:
    result_file = tmp_path / "result.json"
    argv = [sys.executable, "-m", "formpursuit_nodes.launch.launcher",
            "--defenders", "6", "--policy", "schedule",
            "--seed", "1", "--timeout", str(EPISODE_TIMEOUT_S), "--result-file", str(result_file),
            "--grace", "2", "--single-process", "--attacker", f"{EXAMPLE}:Zigzag"]
    env = dict(os.environ)
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
    t0 = time.monotonic()
    run = run_bounded(argv, env=env, timeout_s=WALL_BOUND_S, log=tmp_path / "launch.log")
    text = (tmp_path / "launch.log").read_text()
    assert not run.timed_out and run.returncode in (0, 1), text[-4000:]
    result = json.loads(result_file.read_text())
    assert result["state"] in ("captured", "breached"), result  # the attacker moved to an outcome
    assert result["time_s"] < EPISODE_TIMEOUT_S
    # the node built the user's class
    assert "[a.attacker]: attacker a vs 6 defenders, strategy zigzag" in text, text[-4000:]
    assert "[a.attacker]: episode running" in text
    assert "zero command" not in "".join(line for line in text.splitlines() if "strategy" in line
                                         and "[a.attacker]" in line and "WARN" in line)  # it never failed
    assert "[a.attacker]: stopping" in text  # and sent its final zero
    print(f"ROS: {result['state']} at {result['time_s']:.2f} s ({time.monotonic() - t0:.1f} s wall)")
