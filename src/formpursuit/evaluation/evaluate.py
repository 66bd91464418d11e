"""Monte-Carlo evaluation of a named policy: success rate with its Wilson interval, capture times, failures.

``evaluate(cfg, "schedule", n=6, episodes=1000, seed=0)`` runs :func:`formpursuit.sim.batched.run_batch` in
chunks of ``batch_size`` episodes.  Chunk ``j`` runs the episode ids ``offset .. offset + k - 1`` of the
seed, so every episode's initial conditions are the same under any chunking (and any number of worker
processes).  A deterministic policy therefore gives the same outcome per episode whatever the chunking;
a stochastic one (the PSO expert) draws from one generator per chunk, so its per-episode outcomes depend
on ``batch_size`` (not on ``workers``), while the statistics agree within their intervals.

Definitions (reported with every result, since the paper leaves the timeout open):

- success = capture (some defender within ``r_cap`` of the attacker) before a breach and before
  ``world.timeout_s``; a breach in the same step as a capture counts as a breach (``sim.batched.judge``);
- capture time = ``end_step * dt`` [s] of a successful episode; the mean and the median are over the
  successful episodes only (``None`` if there are none);
- 95% interval of the success rate: Wilson score interval;
- contacts (docs/bodies.md, "Metrics"; :mod:`formpursuit.sim.contacts`): per episode the smallest
  centre-to-centre separation between two defenders and the gap (separation minus both radii), and whether a
  defender touched a defender, a wall (with ``world.walls``) or the attacker before the capture; counted
  from every step's positions, with or without recorded trajectories;
- stoppable = the fraction of episodes whose initial state lets some defender meet the attacker's straight
  run to the disk (:mod:`formpursuit.evaluation.attackers`, docs/attackers.md); ``success / stoppable`` reads
  the success rate against what is possible.
"""

from __future__ import annotations

import math
import multiprocessing
import queue as queue_mod
import time
import warnings
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

import numpy as np

from formpursuit import __version__
from formpursuit.attackers.registry import make_strategy
from formpursuit.evaluation.attackers import stoppable_episodes
from formpursuit.evaluation.memory import keep_freed_memory
from formpursuit.policies.registry import make_policy
from formpursuit.progress import ProgressCallback, episode_bar
from formpursuit.settings.config import Config
from formpursuit.settings.units import SimilarityWarning
from formpursuit.sim.batched import BatchResult, Outcome, Trajectories, resolve_kernel, run_batch
from formpursuit.sim.contacts import ContactTally, concat_tallies
from formpursuit.world.spawn import episode_rngs, spawn

Z95 = 1.959963984540054
"""Two-sided 95% standard-normal quantile."""

DEFAULT_BATCH_SIZE = 500
"""Episodes per ``run_batch`` call when none is given: past ~100 episodes the per-step numpy overhead is
amortised (bench/bench_sim.py), and two chunks of 1000 episodes keep both cores of a 2-core machine busy."""


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval ``(lo, hi)`` of a binomial proportion ``successes / trials``.

    ``centre = (p + z^2/(2N)) / (1 + z^2/N)``, ``half = z sqrt(p(1-p)/N + z^2/(4N^2)) / (1 + z^2/N)``;
    unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or N successes.
    """
    if trials < 1:
        raise ValueError(f"need at least one trial, got {trials}")
    if not 0 <= successes <= trials:
        raise ValueError(f"successes must lie in [0, {trials}], got {successes}")
    p = successes / trials
    z2 = z * z
    denom = 1.0 + z2 / trials
    centre = (p + z2 / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == trials else min(1.0, centre + half)
    return lo, hi


@dataclass
class EvalResult:
    """Outcomes of ``episodes`` episodes of one policy, and the statistics the paper reports."""

    policy: str
    defenders: int
    episodes: int
    seed: int
    scenario: str | None
    config: Config
    outcome: np.ndarray
    """Per episode ``[episodes]`` (int): 0 timeout, 1 capture, 2 breach (``sim.batched.Outcome``)."""
    end_step: np.ndarray
    """Per episode ``[episodes]`` (int): the step at which it ended."""
    batch_size: int
    workers: int
    wall_time_s: float
    trajectories: Trajectories | None = None
    kernel: str = "numpy"
    """The kernel that ran (``numpy`` or ``compiled``): the simulator's (both give the same numbers) and the
    expert's cost (to rounding; an expert with a non-eq. 1 attacker model always runs numpy)."""
    stoppable: np.ndarray | None = None
    """Per episode ``[episodes]`` (bool): whether its initial state is stoppable (module doc)."""
    contacts: ContactTally | None = None
    """Per episode: separations and contacts (module doc); ``None``: not tallied (a free-run row)."""

    @property
    def attacker(self) -> str:
        """The attacker's strategy (``attacker.strategy``)."""
        return self.config.attacker.strategy

    @property
    def stoppable_rate(self) -> float | None:
        return None if self.stoppable is None else float(np.mean(self.stoppable))

    @property
    def success_per_stoppable(self) -> float | None:
        """The success rate over the stoppable fraction (``None`` when there is none)."""
        rate = self.stoppable_rate
        return None if not rate else self.success_rate / rate

    @property
    def stoppable_captured(self) -> float | None:
        """The fraction of the stoppable episodes that ended in a capture."""
        if self.stoppable is None or not self.stoppable.any():
            return None
        return float(np.mean(self.outcome[self.stoppable] == Outcome.CAPTURE))

    @property
    def dt(self) -> float:
        return self.config.world.dt

    @property
    def min_separation_m(self) -> float | None:
        """The smallest centre-to-centre distance between two defenders in any episode [m]."""
        if self.contacts is None or not np.isfinite(self.contacts.min_separation).any():
            return None
        return float(np.min(self.contacts.min_separation))

    @property
    def min_gap_m(self) -> float | None:
        """:attr:`min_separation_m` minus two defender radii [m] (negative: bodies overlapped)."""
        sep = self.min_separation_m
        return None if sep is None or self.contacts is None else sep - 2 * self.contacts.defender_radius

    def contact_counts(self) -> tuple[int, int | None, int] | None:
        """Episodes with a defender, a wall (``None`` without walls) and an attacker contact."""
        c = self.contacts
        if c is None:
            return None
        return (int(c.defender_contact.sum()), int(c.wall_contact.sum()) if c.walls else None,
                int(c.attacker_contact.sum()))

    @property
    def timeout_s(self) -> float:
        return self.config.world.timeout_s

    @property
    def successes(self) -> int:
        return int(np.count_nonzero(self.outcome == Outcome.CAPTURE))

    @property
    def breaches(self) -> int:
        return int(np.count_nonzero(self.outcome == Outcome.BREACH))

    @property
    def timeouts(self) -> int:
        return int(np.count_nonzero(self.outcome == Outcome.TIMEOUT))

    @property
    def success_rate(self) -> float:
        return self.successes / self.episodes

    @property
    def success_ci95(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.episodes)

    @property
    def breach_rate(self) -> float:
        return self.breaches / self.episodes

    @property
    def timeout_rate(self) -> float:
        return self.timeouts / self.episodes

    @property
    def capture_times_s(self) -> np.ndarray:
        """Capture time ``end_step * dt`` [s] of each successful episode."""
        return self.end_step[self.outcome == Outcome.CAPTURE] * self.dt

    @property
    def mean_capture_time_s(self) -> float | None:
        times = self.capture_times_s
        return float(times.mean()) if times.size else None

    @property
    def median_capture_time_s(self) -> float | None:
        times = self.capture_times_s
        return float(np.median(times)) if times.size else None

    def to_json(self) -> dict[str, Any]:
        """A JSON-serialisable summary, with the fully resolved configuration under ``config``."""
        lo, hi = self.success_ci95
        return {
            "policy": self.policy,
            "defenders": self.defenders,
            "scenario": self.scenario,
            "seed": self.seed,
            "episodes": self.episodes,
            "success_rate": self.success_rate,
            "success_ci95": [lo, hi],
            "mean_capture_time_s": self.mean_capture_time_s,
            "median_capture_time_s": self.median_capture_time_s,
            "breach_rate": self.breach_rate,
            "timeout_rate": self.timeout_rate,
            "successes": self.successes,
            "breaches": self.breaches,
            "timeouts": self.timeouts,
            "attacker": self.attacker,
            "stoppable_rate": self.stoppable_rate,
            "success_per_stoppable": self.success_per_stoppable,
            "stoppable_captured": self.stoppable_captured,
            "timeout_s": self.timeout_s,
            "dt": self.dt,
            "batch_size": self.batch_size,
            "workers": self.workers,
            "kernel": self.kernel,
            "contacts": None if self.contacts is None else self.contacts.summary(self.dt),
            "wall_time_s": self.wall_time_s,
            "formpursuit_version": __version__,
            "config": self.config.to_dict(),
        }

    def summary_lines(self) -> list[str]:
        """The human-readable report of the ``evaluate`` command."""
        lo, hi = self.success_ci95
        mean, median = self.mean_capture_time_s, self.median_capture_time_s
        times = "n/a (no capture)" if mean is None else f"{mean:.2f} s (median {median:.2f} s)"
        head = (
            f"policy {self.policy}, {self.defenders} defenders, scenario {self.scenario or 'custom'}, "
            f"attacker {self.attacker}, {self.episodes} episodes, seed {self.seed}"
        )
        stop = self.stoppable_rate
        ratio = self.success_per_stoppable
        stop_line = "stoppable: n/a" if stop is None else (
            f"stoppable episodes: {stop:.3f} (success / stoppable "
            f"{'n/a' if ratio is None else f'{ratio:.3f}'}; docs/attackers.md)")
        return [
            head,
            f"timeout: {self.timeout_s:g} s (world.timeout_s; the paper gives none), dt {self.dt:.4g} s",
            f"success rate: {self.success_rate:.3f}  95% Wilson CI [{lo:.3f}, {hi:.3f}]  "
            f"({self.successes}/{self.episodes})",
            f"mean capture time of successful episodes: {times}",
            f"breach rate: {self.breach_rate:.3f} ({self.breaches}/{self.episodes})",
            f"timeout rate: {self.timeout_rate:.3f} ({self.timeouts}/{self.episodes})",
            stop_line,
            *self._contact_lines(),
            f"wall time: {self.wall_time_s:.1f} s",
        ]

    def _contact_lines(self) -> list[str]:
        c, counts = self.contacts, self.contact_counts()
        if c is None or counts is None:
            return []
        sep, gap = self.min_separation_m, self.min_gap_m
        bodies = (f"defender radius {c.defender_radius:g} m, attacker radius {c.attacker_radius:g} m"
                  if c.defender_radius or c.attacker_radius else "points")
        sep_text = "n/a (one defender)" if sep is None or gap is None else f"{sep:.3f} m (gap {gap:.3f} m)"
        dd, wall, att = counts
        walls = "n/a (no walls)" if wall is None else f"{wall}/{self.episodes}"
        return [
            f"min defender separation: {sep_text}; {bodies} (docs/bodies.md)",
            f"episodes with a contact: defender-defender {dd}/{self.episodes}, wall {walls}, "
            f"attacker before capture {att}/{self.episodes}",
        ]


def chunk_bounds(episodes: int, batch_size: int) -> list[tuple[int, int]]:
    """``(offset, count)`` of consecutive chunks of at most ``batch_size`` episodes covering all of them."""
    return [(lo, min(batch_size, episodes - lo)) for lo in range(0, episodes, batch_size)]


def concat_trajectories(parts: list[Trajectories]) -> Trajectories:
    """Join chunks along the episode axis, padding shorter chunks along time with each episode's last
    (frozen) frame, so ``[B, T, ...]`` arrays share ``T = max`` over the chunks."""
    if not parts:
        raise ValueError("no trajectories to join")
    if len(parts) == 1:
        return parts[0]
    steps = max(p.t.shape[0] for p in parts)

    def padded(a: np.ndarray) -> np.ndarray:
        missing = steps - a.shape[1]
        if missing == 0:
            return a
        return np.concatenate([a, np.repeat(a[:, -1:], missing, axis=1)], axis=1)

    def joined(attr: str) -> np.ndarray:
        return np.concatenate([padded(getattr(p, attr)) for p in parts], axis=0)

    dt = parts[0].dt
    return Trajectories(
        dt=dt,
        t=np.arange(steps, dtype=np.float64) * dt,
        defender_pos=joined("defender_pos"),
        defender_vel=joined("defender_vel"),
        attacker_pos=joined("attacker_pos"),
        attacker_vel=joined("attacker_vel"),
        theta=joined("theta"),
        outcome=np.concatenate([p.outcome for p in parts]),
        end_step=np.concatenate([p.end_step for p in parts]),
        config_json=parts[0].config_json,
        defender_radius=parts[0].defender_radius,
        attacker_radius=parts[0].attacker_radius,
        margin=parts[0].margin,
    )


@dataclass(frozen=True)
class _Chunk:
    cfg: Config
    policy: str
    policy_kwargs: dict[str, Any]
    n: int
    seed: int
    offset: int
    count: int
    record: bool
    kernel: str = "numpy"


def _run_chunk(job: _Chunk, on_done: ProgressCallback | None) -> BatchResult:
    # A fresh policy per chunk: chunks are independent, so the result does not depend on which process
    # (or in what order) runs them.
    with warnings.catch_warnings():  # evaluate() warned once, when it checked the policy
        warnings.simplefilter("ignore", SimilarityWarning)
        policy = make_policy(job.policy, job.cfg, kernel=job.kernel, **job.policy_kwargs)
    return run_batch(
        job.cfg, policy, job.n, job.seed, job.count, offset=job.offset, record=job.record, on_done=on_done,
        kernel=job.kernel, contacts=True,
    )


_WORKER_QUEUE: Any = None


def _init_worker(q: Any) -> None:
    global _WORKER_QUEUE
    _WORKER_QUEUE = q
    keep_freed_memory()


def _worker_run(job: _Chunk) -> BatchResult:
    q = _WORKER_QUEUE
    return _run_chunk(job, q.put if q is not None else None)


def _run_parallel(jobs: list[_Chunk], workers: int, on_done: ProgressCallback | None) -> list[BatchResult]:
    ctx = multiprocessing.get_context("spawn")  # no fork of a process that may hold threads (tqdm, BLAS)
    q = ctx.Queue() if on_done is not None else None

    def drain() -> None:
        if q is None or on_done is None:
            return
        while True:
            try:
                on_done(q.get_nowait())
            except queue_mod.Empty:
                return

    with ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=(q,)
    ) as pool:
        futures = [pool.submit(_worker_run, job) for job in jobs]
        pending = set(futures)
        while pending:
            _, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            drain()
        results = [f.result() for f in futures]
    drain()
    return results


def evaluate(
    cfg: Config,
    policy_name: str,
    n: int,
    episodes: int,
    seed: int,
    batch_size: int | None = None,
    record: bool = False,
    progress: bool | ProgressCallback = True,
    *,
    scenario: str | None = None,
    workers: int = 1,
    policy_kwargs: dict[str, Any] | None = None,
    kernel: str = "auto",
) -> EvalResult:
    """Run ``episodes`` episodes of policy ``policy_name`` with ``n`` defenders and summarise them.

    ``batch_size`` episodes run together (default :data:`DEFAULT_BATCH_SIZE`); ``workers > 1`` runs the
    chunks in that many processes (same results).  ``record`` keeps every episode's trajectories.
    ``progress``: ``True`` shows a bar of finished episodes on stderr when it is a terminal; a callable
    is told instead how many more episodes finished (one bar shared by several evaluations).
    ``scenario`` only labels the result; ``cfg`` is the resolved configuration.  ``kernel`` is the
    simulator's and the expert's (:data:`formpursuit.sim.batched.KERNELS`; ``auto`` takes the compiled one
    where numba is installed; the simulator's numbers are the same, the expert's costs agree to rounding).
    """
    for label, value in (("n", n), ("episodes", episodes), ("workers", workers)):
        if value < 1:
            raise ValueError(f"{label} must be >= 1, got {value}")
    size = DEFAULT_BATCH_SIZE if batch_size is None else batch_size
    if size < 1:
        raise ValueError(f"batch_size must be >= 1, got {size}")
    size = min(size, episodes)
    kwargs = dict(policy_kwargs or {})
    kernel = resolve_kernel(kernel)
    make_policy(policy_name, cfg, kernel=kernel, **kwargs)  # fail fast on a bad name or arguments
    make_strategy(cfg)  # and on an attacker strategy that cannot be built
    spawn(cfg, n, episode_rngs(seed, 1))  # and on a team that cannot be placed (world.spawn.SpawnError)
    keep_freed_memory()
    jobs = [
        _Chunk(cfg, policy_name, kwargs, n, seed, off, cnt, record, kernel)
        for off, cnt in chunk_bounds(episodes, size)
    ]
    workers = min(workers, len(jobs))

    bar = None
    if callable(progress):
        on_done: ProgressCallback | None = progress
    else:
        bar = episode_bar(episodes, f"{policy_name} n={n}", progress)
        on_done = bar.update if not bar.disable else None
    counted = 0

    def counting(k: int) -> None:
        nonlocal counted
        counted += k
        if on_done is not None:
            on_done(k)

    start = time.perf_counter()
    try:
        if workers == 1:
            results = [_run_chunk(job, counting) for job in jobs]
        else:
            results = _run_parallel(jobs, workers, counting)
        if counted < episodes:  # progress messages still in flight when the workers finished
            counting(episodes - counted)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start

    traj = None
    if record:
        traj = concat_trajectories([r.trajectories for r in results if r.trajectories is not None])
    return EvalResult(
        policy=policy_name,
        defenders=n,
        episodes=episodes,
        seed=seed,
        scenario=scenario,
        config=cfg,
        outcome=np.concatenate([r.outcome for r in results]),
        end_step=np.concatenate([r.end_step for r in results]),
        batch_size=size,
        workers=workers,
        wall_time_s=wall,
        trajectories=traj,
        kernel=kernel,
        stoppable=np.concatenate([stoppable_episodes(cfg, n, seed, cnt, off)
                                  for off, cnt in chunk_bounds(episodes, size)]),
        contacts=concat_tallies([r.contacts for r in results if r.contacts is not None]),
    )


__all__ = [
    "DEFAULT_BATCH_SIZE",
    "Z95",
    "EvalResult",
    "chunk_bounds",
    "concat_trajectories",
    "evaluate",
    "wilson_interval",
]
