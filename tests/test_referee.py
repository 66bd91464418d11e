"""The episode bookkeeping of the simulator node and the referee node (``formpursuit.sim.referee``), without
ROS: announcements, the capturer among the judged defenders, breach before capture, timeout, abort, linger."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from formpursuit.settings.config import Config
from formpursuit.sim.referee import Announcement, EpisodeState, Referee


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def _referee(cfg: Config, tmp_path: Path, timeout_s: float = 10.0,
             clock: FakeClock | None = None) -> tuple[Referee, list[Announcement], list[str]]:
    sent: list[Announcement] = []
    said: list[str] = []
    ref = Referee(cfg.world, timeout_s, ["d0", "d1", "d2"], episode=4, announce=sent.append, log=said.append,
                  result_file=str(tmp_path / "result.json"), result_extra=lambda: {"seed": 7},
                  clock=clock or FakeClock())
    return ref, sent, said


def test_capture_names_the_judged_defender_and_writes_the_result(cfg: Config, tmp_path: Path) -> None:
    assert cfg.world.r_cap >= 0.5  # the positions below put d2 0.5 m from the attacker
    ref, sent, said = _referee(cfg, tmp_path)
    ref.decide([[0.0, 9.0]], [0.0, 9.5])  # before the start nothing is judged
    assert ref.state is None and not sent
    ref.start()
    assert sent == [Announcement(EpisodeState.RUNNING, 4, None, "started")] and said == ["episode running"]
    ref.t_episode = 3.0
    ref.decide([[5.0, 5.0], [9.0, 0.0]], [5.5, 5.0], ids=[2, 0])  # only d2 and d0 fresh; d2 within r_cap
    assert ref.state is EpisodeState.CAPTURED and ref.capturer == 2
    assert sent[-1] == Announcement(EpisodeState.CAPTURED, 4, 2, "d2 within 0.500 m")
    assert said[-1] == "episode captured at t = 3.00 s: d2 within 0.500 m"
    result = json.loads((tmp_path / "result.json").read_text())
    assert result == {"state": "captured", "time_s": 3.0, "capturer_id": 2, "detail": "d2 within 0.500 m",
                      "episode": 4, "team_size": 3, "min_distance": 0.5, "seed": 7}
    n_sent = len(sent)
    ref.decide([[0.0, 9.0]], [0.0, 0.0])  # finished: later positions change nothing
    ref.abort("stopped by SIGINT")
    assert ref.state is EpisodeState.CAPTURED and len(sent) == n_sent


def test_breach_beats_capture_and_time_runs_out(cfg: Config, tmp_path: Path) -> None:
    assert cfg.world.rho_p > 1.0
    ref, sent, _ = _referee(cfg, tmp_path)
    ref.start()
    ref.decide([[0.0, 1.5], [5.0, 5.0], [6.0, 6.0]], [0.0, 1.0])  # within rho_p and within r_cap of d0
    assert ref.state is EpisodeState.BREACHED and sent[-1].capturer_id is None
    ref2, sent2, _ = _referee(cfg, tmp_path, timeout_s=10.0)
    ref2.start()
    ref2.t_episode = 9.9
    ref2.decide([[9.0, 9.0], [5.0, 5.0], [6.0, 6.0]], [-9.0, 9.0])
    assert ref2.running and len(sent2) == 1
    ref2.t_episode = 10.0
    ref2.check_timeout()
    assert ref2.state is EpisodeState.TIMEOUT and sent2[-1].detail == "no capture within 10 s"
    ref3, _, _ = _referee(cfg, tmp_path)
    ref3.start()
    with pytest.raises(ValueError, match="2 positions for 1 defender ids"):
        ref3.decide([[0.0, 9.0], [1.0, 9.0]], [5.0, 5.0], ids=[0])


def test_abort_before_the_episode_and_the_linger_after_its_end(cfg: Config, tmp_path: Path) -> None:
    clock = FakeClock()
    ref, sent, _ = _referee(cfg, tmp_path, clock=clock)
    assert not ref.done(0.0)  # not ended yet
    ref.abort("stopped by SIGTERM")
    assert ref.state is EpisodeState.ABORTED and ref.finished and not ref.running
    assert sent[-1] == Announcement(EpisodeState.ABORTED, 4, None, "stopped by SIGTERM")
    assert json.loads((tmp_path / "result.json").read_text())["state"] == "aborted"
    assert ref.done(0.0) and not ref.done(1.0)
    clock.t += 1.0
    assert ref.done(1.0) and not ref.done(1.5)


def test_a_state_given_by_its_value_is_the_same_state(cfg: Config, tmp_path: Path) -> None:
    """Nodes may end an episode with the wire contract's state (a ``str`` enum of the same values)."""
    ref, sent, _ = _referee(cfg, tmp_path)
    ref.end("aborted", "robots never came up")  # type: ignore[arg-type]
    assert ref.state is EpisodeState.ABORTED and sent[-1].state is EpisodeState.ABORTED
    with pytest.raises(ValueError):
        ref.end("paused", "no such state")  # type: ignore[arg-type]
