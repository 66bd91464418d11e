"""End to end over ROS 2: 6 defender nodes + attacker node + simulator node capture the attacker.

``formpursuit_nodes.launch.launcher`` starts every process inside one ``unshare -n`` namespace on loopback (or
with the loopback profile alone where namespaces are unavailable); robots are paper-scale unicycles (defenders
2 m/s, 4 rad/s; attacker 2.5 m/s, 6 rad/s) from the seeded initial state of the batched simulator.  The same
seed in the batched simulator (double integrators) captures too; both times are printed for the record.
The defenders run one process per robot (rclpy's C++ events executor, the default, or the Python
single-threaded one) or all in one process (``--single-process``), ticking on their poses (default) or on
their timers alone (``tick_on_pose: false``).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from formpursuit_nodes.launch.processes import run_bounded

pytest.importorskip("rclpy")

from formpursuit.policies.baselines import ShapeSchedule
from formpursuit.settings.config import Config
from formpursuit.sim.batched import Outcome, episode_rngs, initial_state, step

pytestmark = pytest.mark.ros

SEED = 0
N = 6
EPISODE_TIMEOUT_S = 30.0
WALL_BOUND_S = 90.0


def _batched_outcome(cfg: Config) -> tuple[Outcome, float]:
    state = initial_state(cfg, N, episode_rngs(SEED, 1))
    policy, rng = ShapeSchedule(cfg), np.random.default_rng(0)
    while state.active[0]:
        state, _ = step(cfg, state, policy, rng)
    return Outcome(int(state.outcome[0])), float(state.end_step[0]) * cfg.world.dt


TIMER_TICKS = str(Path(__file__).with_name("timer_ticks.yaml"))


@pytest.mark.parametrize("mode", [pytest.param([], marks=pytest.mark.slow),
                                  pytest.param(["--executor", "single"], marks=pytest.mark.slow),
                                  ["--single-process"],
                                  pytest.param(["--params-file", TIMER_TICKS], marks=pytest.mark.slow)],
                         ids=["per-process", "python-executor", "single-process", "timer-ticks"])
def test_six_defenders_capture_over_ros(tmp_path: Path, cfg: Config, mode: list[str]) -> None:
    result_file = tmp_path / "result.json"
    argv = [sys.executable, "-m", "formpursuit_nodes.launch.launcher",
            "--defenders", str(N), "--policy", "schedule",
            "--seed", str(SEED), "--timeout", str(EPISODE_TIMEOUT_S), "--result-file", str(result_file),
            "--grace", "2", *mode]
    env = dict(os.environ)
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
    t0 = time.monotonic()
    run = run_bounded(argv, env=env, timeout_s=WALL_BOUND_S, log=tmp_path / "launch.log")
    wall = time.monotonic() - t0
    text = (tmp_path / "launch.log").read_text()
    assert not run.timed_out and run.returncode == 0, text[-4000:]
    result = json.loads(result_file.read_text())
    assert result["state"] == "captured", result
    assert result["time_s"] <= EPISODE_TIMEOUT_S
    single = "--single-process" in mode
    for name in ["sim", "a", *(["team"] if single else [f"d{i}" for i in range(N)])]:
        assert f"[{name}] " in text, f"no log lines of {name}"
    for i in range(N):  # every defender node logged its stop, hosted alone or with the others
        assert f"[d{i}.defender]: stopping" in text, f"d{i} did not stop cleanly"
    assert text.count("episode running") >= N + 1  # every defender and the simulator saw the start
    assert "formpursuit-launch: captured" in text
    outcome, t_batched = _batched_outcome(cfg)
    assert outcome is Outcome.CAPTURE
    print(f"ROS capture at {result['time_s']:.2f} s by d{result['capturer_id']} ({wall:.1f} s wall); "
          f"batched simulator, same seed: {outcome.name.lower()} at {t_batched:.2f} s")
