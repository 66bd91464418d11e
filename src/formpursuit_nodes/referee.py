"""The bookkeeping of one episode on the robots' side: start, judge, end, status, result file.

The simulator node judges the poses it integrates; the referee node (``referee_node``) judges the poses
motion capture publishes for real robots.  Both hand the positions to :class:`Referee`, which decides with
``formpursuit.sim.batched.judge`` (the batched simulator's rule: capture within ``r_cap``, breach within
``rho_p``, a breach beats a capture) plus a timeout on the episode clock, publishes every change of state
through the callback it was given and writes the outcome as JSON.  No rclpy here: the nodes pass plain
callables.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from formpursuit.settings.config import WorldConfig
from formpursuit.sim.batched import Outcome, judge
from formpursuit_msgs_py import EpisodeState, EpisodeStatus


class Referee:
    """Decides one episode from positions and announces it.

    ``publish(status)`` sends an :class:`EpisodeStatus`; ``stamp()`` is the stamp of a status [s];
    ``log(text)`` reports a change; ``result_extra()`` adds fields to the JSON result (written atomically
    to ``result_file`` when it is not empty).
    """

    def __init__(self, world: WorldConfig, timeout_s: float, defender_names: Sequence[str], episode: int,
                 publish: Callable[[EpisodeStatus], None], stamp: Callable[[], float],
                 log: Callable[[str], None], result_file: str = "",
                 result_extra: Callable[[], dict[str, Any]] | None = None) -> None:
        self.world = world
        self.timeout_s = timeout_s
        self.names = list(defender_names)
        self.episode = episode
        self._publish, self._stamp, self._log = publish, stamp, log
        self.result_file = result_file
        self._extra = result_extra or dict
        self.state: EpisodeState | None = None  # None: waiting for the start
        self.t_episode = 0.0
        self.t_end: float | None = None  # monotonic time of the end
        self.capturer: int | None = None
        self.min_dist = math.inf

    @property
    def running(self) -> bool:
        return self.state is EpisodeState.RUNNING

    @property
    def finished(self) -> bool:
        return self.state is not None and self.state is not EpisodeState.RUNNING

    def start(self) -> None:
        self.state = EpisodeState.RUNNING
        self.t_episode = 0.0
        self._announce("started")
        self._log("episode running")

    def decide(self, defender_pos: ArrayLike, attacker_pos: ArrayLike,
               ids: Sequence[int] | None = None) -> None:
        """Judge the positions at the current episode time (advance ``t_episode`` first).

        ``ids``: the defenders whose positions are given (default: all, in order), so that a referee
        judging only the fresh poses still names the right capturer."""
        if not self.running:
            return
        dp = np.asarray(defender_pos, dtype=np.float64).reshape(-1, 2)
        ap = np.asarray(attacker_pos, dtype=np.float64).reshape(2)
        ids = list(range(len(self.names))) if ids is None else list(ids)
        if len(ids) != dp.shape[0]:
            raise ValueError(f"{dp.shape[0]} positions for {len(ids)} defender ids")
        d = np.hypot(dp[:, 0] - ap[0], dp[:, 1] - ap[1])
        k = int(np.argmin(d))
        self.min_dist = min(self.min_dist, float(d[k]))
        outcome = judge(dp, ap, self.world)
        if outcome == Outcome.BREACH:
            self.end(EpisodeState.BREACHED, "the attacker entered the protected disk")
        elif outcome == Outcome.CAPTURE:
            self.capturer = ids[k]
            self.end(EpisodeState.CAPTURED, f"{self.names[ids[k]]} within {d[k]:.3f} m")
        else:
            self.check_timeout()

    def check_timeout(self) -> None:
        """End the episode if its time is up (also when no positions can be judged)."""
        if self.running and self.t_episode >= self.timeout_s:
            self.end(EpisodeState.TIMEOUT, f"no capture within {self.timeout_s:g} s")

    def end(self, state: EpisodeState, detail: str) -> None:
        self.state = state
        self.t_end = time.monotonic()
        self._announce(detail)
        self._log(f"episode {state.value} at t = {self.t_episode:.2f} s: {detail}")
        if self.result_file:
            result = {"state": state.value, "time_s": self.t_episode, "capturer_id": self.capturer,
                      "detail": detail, "episode": self.episode, "team_size": len(self.names),
                      "min_distance": self.min_dist, **self._extra()}
            tmp = Path(self.result_file + ".tmp")
            tmp.write_text(json.dumps(result))
            tmp.replace(self.result_file)

    def abort(self, reason: str) -> None:
        """Stopped before the episode ended: it is aborted (status and result file say so)."""
        if not self.finished:
            self.end(EpisodeState.ABORTED, reason)

    def done(self, linger_s: float) -> bool:
        """Ended at least ``linger_s`` ago."""
        return self.t_end is not None and time.monotonic() - self.t_end >= linger_s

    def _announce(self, detail: str) -> None:
        assert self.state is not None
        capturer = self.capturer if self.state is EpisodeState.CAPTURED else None
        self._publish(EpisodeStatus(self.state, self._stamp(), self.episode, capturer, detail))
