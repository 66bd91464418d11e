"""The episode bookkeeping shared by the simulator node and the referee node (no ROS traffic here)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from formpursuit.settings.config import Config
from formpursuit_msgs_py import EpisodeState, EpisodeStatus
from formpursuit_nodes.referee import Referee

pytestmark = pytest.mark.ros


def _referee(cfg: Config, tmp_path: Path, timeout_s: float = 10.0) -> tuple[Referee, list[EpisodeStatus]]:
    sent: list[EpisodeStatus] = []
    ref = Referee(cfg.world, timeout_s, ["d0", "d1", "d2"], episode=4, publish=sent.append,
                  stamp=lambda: 12.5, log=lambda _: None, result_file=str(tmp_path / "result.json"),
                  result_extra=lambda: {"seed": 7})
    return ref, sent


def test_capture_names_the_judged_defender_and_writes_the_result(cfg: Config, tmp_path: Path) -> None:
    ref, sent = _referee(cfg, tmp_path)
    ref.decide([[0.0, 9.0]], [0.0, 9.5])  # before the start nothing is judged
    assert ref.state is None and not sent
    ref.start()
    assert sent[-1].state is EpisodeState.RUNNING and sent[-1].stamp == 12.5
    ref.t_episode = 3.0
    ref.decide([[5.0, 5.0], [9.0, 0.0]], [5.5, 5.0], ids=[2, 0])  # only d2 and d0 fresh; d2 within r_cap
    assert ref.state is EpisodeState.CAPTURED and ref.capturer == 2
    assert sent[-1].capturer_id == 2 and sent[-1].episode == 4 and "d2 within 0.500 m" in sent[-1].detail
    result = json.loads((tmp_path / "result.json").read_text())
    assert result == {**result, "state": "captured", "time_s": 3.0, "capturer_id": 2, "seed": 7,
                      "team_size": 3, "min_distance": 0.5}
    n_sent = len(sent)
    ref.decide([[0.0, 9.0]], [0.0, 0.0])  # finished: later positions change nothing
    ref.abort("stopped by SIGINT")
    assert ref.state is EpisodeState.CAPTURED and len(sent) == n_sent
    assert ref.done(0.0) and not ref.done(60.0)


def test_breach_beats_capture_and_time_runs_out(cfg: Config, tmp_path: Path) -> None:
    ref, sent = _referee(cfg, tmp_path)
    ref.start()
    ref.decide([[0.0, 1.5], [5.0, 5.0], [6.0, 6.0]], [0.0, 1.0])  # within rho_p and within r_cap of d0
    assert ref.state is EpisodeState.BREACHED and sent[-1].capturer_id is None
    ref2, _ = _referee(cfg, tmp_path, timeout_s=10.0)
    ref2.start()
    ref2.t_episode = 9.9
    ref2.decide([[9.0, 9.0], [5.0, 5.0], [6.0, 6.0]], [-9.0, 9.0])
    assert ref2.running
    ref2.t_episode = 10.0
    ref2.check_timeout()
    assert ref2.state is EpisodeState.TIMEOUT
    with pytest.raises(ValueError, match="2 positions for 1 defender ids"):
        ref3, _ = _referee(cfg, tmp_path)
        ref3.start()
        ref3.decide([[0.0, 9.0], [1.0, 9.0]], [5.0, 5.0], ids=[0])


def test_abort_before_or_during_the_episode(cfg: Config, tmp_path: Path) -> None:
    ref, sent = _referee(cfg, tmp_path)
    ref.abort("stopped by SIGTERM")
    assert ref.state is EpisodeState.ABORTED and sent[-1].detail == "stopped by SIGTERM"
    assert json.loads((tmp_path / "result.json").read_text())["state"] == "aborted"
