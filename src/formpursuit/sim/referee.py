"""The bookkeeping of one episode outside the batched simulator: start, judge, end, result file.

Two programs decide single episodes from positions that arrive one frame at a time: the simulator node
(from the poses it integrates) and the referee node of a real run (from motion capture).  Both hand the
positions to :class:`Referee`, which judges them with the batched simulator's rule
(:func:`formpursuit.sim.batched.judge`: capture within ``r_cap``, breach within ``rho_p``, a breach beats
a capture) plus a timeout on the episode clock the caller advances (``t_episode``), reports every change of
state through a callback as an :class:`Announcement`, and writes the outcome as JSON; given a
:class:`formpursuit.sim.separation.SeparationLog`, the outcome also holds how close the bodies came and how
often they touched (its ``contacts`` and ``separation``), from the same positions.

Nothing here talks to ROS: the nodes turn an announcement into a status message (``EpisodeState`` is the
episode's vocabulary, ``formpursuit.episode``, which the wire contract uses as it is).  The only clock read
here is the one that measures how long ago the episode ended (``done``), injected for tests.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from formpursuit.episode import EpisodeState
from formpursuit.settings.config import WorldConfig
from formpursuit.sim.batched import Outcome, judge
from formpursuit.sim.separation import SeparationLog
from formpursuit.world.attacker import nearest_defender

__all__ = ["Announcement", "EpisodeState", "Referee"]


@dataclass(frozen=True)
class Announcement:
    """A change of the episode's state, as :class:`Referee` reports it.

    ``capturer_id`` is the capturing defender's id when ``state`` is ``CAPTURED``, else ``None``;
    ``detail`` is free text for humans.
    """

    state: EpisodeState
    episode: int
    capturer_id: int | None
    detail: str


class Referee:
    """Decides one episode from positions and announces it.

    Args:
        world: ``r_cap`` and ``rho_p``.
        timeout_s: episode length [s of ``t_episode``].
        defender_names: one name per defender id (for messages; their number is the team size).
        episode: episode number reported in announcements and the result.
        announce: called with every :class:`Announcement` (start, end).
        log: reports a change in words.
        result_file: where the JSON outcome goes (written atomically; empty: nowhere).
        result_extra: fields added to the JSON outcome.
        clock: monotonic time [s] for :meth:`done` (``time.monotonic`` by default).
        separation: fed every judged frame (defenders, then the attacker); its summary goes into the
            JSON outcome.  The capture's own contact is not counted as one.
    """

    def __init__(self, world: WorldConfig, timeout_s: float, defender_names: Sequence[str], episode: int,
                 announce: Callable[[Announcement], None], log: Callable[[str], None], result_file: str = "",
                 result_extra: Callable[[], dict[str, Any]] | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 separation: SeparationLog | None = None) -> None:
        self.world = world
        self.timeout_s = timeout_s
        self.names = list(defender_names)
        self.episode = episode
        self._announce_to, self._log, self._clock = announce, log, clock
        self.result_file = result_file
        self._extra = result_extra or dict
        self.state: EpisodeState | None = None  # None: waiting for the start
        self.t_episode = 0.0
        self.t_end: float | None = None  # clock time of the end
        self.capturer: int | None = None
        self.min_dist = math.inf
        self.separation = separation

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
        nearest, dist = nearest_defender(ap, dp)
        k = int(nearest)
        self.min_dist = min(self.min_dist, float(dist))
        outcome = judge(dp, ap, self.world)
        if self.separation is not None:
            att = len(self.names)
            capture = [(ids[k], att)] if outcome == Outcome.CAPTURE else []
            self.separation.update(np.concatenate([dp, ap[None]]), [*ids, att], exclude=capture)
        if outcome == Outcome.BREACH:
            self.end(EpisodeState.BREACHED, "the attacker entered the protected disk")
        elif outcome == Outcome.CAPTURE:
            self.capturer = ids[k]
            self.end(EpisodeState.CAPTURED, f"{self.names[ids[k]]} within {float(dist):.3f} m")
        else:
            self.check_timeout()

    def check_timeout(self) -> None:
        """End the episode if its time is up (also when no positions can be judged)."""
        if self.running and self.t_episode >= self.timeout_s:
            self.end(EpisodeState.TIMEOUT, f"no capture within {self.timeout_s:g} s")

    def end(self, state: EpisodeState | str, detail: str) -> None:
        """End the episode in ``state`` (an :class:`EpisodeState` or its value)."""
        self.state = EpisodeState(state)
        self.t_end = self._clock()
        self._announce(detail)
        self._log(f"episode {self.state.value} at t = {self.t_episode:.2f} s: {detail}")
        if self.result_file:
            result = {"state": self.state.value, "time_s": self.t_episode, "capturer_id": self.capturer,
                      "detail": detail, "episode": self.episode, "team_size": len(self.names),
                      "min_distance": self.min_dist,
                      **(self.separation.summary() if self.separation is not None else {}), **self._extra()}
            tmp = Path(self.result_file + ".tmp")
            tmp.write_text(json.dumps(result))
            tmp.replace(self.result_file)

    def abort(self, reason: str) -> None:
        """Stopped before the episode ended: it is aborted (announcement and result file say so)."""
        if not self.finished:
            self.end(EpisodeState.ABORTED, reason)

    def done(self, linger_s: float) -> bool:
        """Ended at least ``linger_s`` ago."""
        return self.t_end is not None and self._clock() - self.t_end >= linger_s

    def _announce(self, detail: str) -> None:
        assert self.state is not None
        capturer = self.capturer if self.state is EpisodeState.CAPTURED else None
        self._announce_to(Announcement(self.state, self.episode, capturer, detail))
