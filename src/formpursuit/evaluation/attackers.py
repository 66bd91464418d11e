"""What an attacker scenario allows at all: which episodes are *stoppable*, and whether the attacker breaches
when nobody defends (the sanity row of a strategy).

**Stoppable** (per episode, from its initial state; docs/attackers.md): the attacker's straight run to the
protected disk, at full input from rest along the line to the disk's centre, until it reaches the disk's
edge, can be met by some defender: a defender that also starts from rest and runs straight at full input
comes within ``r_cap`` of a point of the run no later than the attacker reaches that point.  Both sides
move as damped double integrators from rest, so the distance covered after ``t`` seconds is
``x(t) = v_max (t - (1 - e^{-C t}) / C)``; the run is checked at every simulator step until the attacker's
arrival.  An episode that is not stoppable is lost against an attacker that simply runs straight in,
whatever the defence does, so success is read against the stoppable fraction.  It is an optimistic bound for
the defence (a run that bends can be harder to meet) and a fair one for eq. 1-like attackers.

**Free run**: the strategy alone in the field, with no defender (``n = 0`` in its view), from the same
initial positions, until it breaches or the episode times out.  Every strategy that means to breach must
breach here; one that never commits (``orbit``) times out.
"""

from __future__ import annotations

import math

import numpy as np

from formpursuit.attackers.registry import attacker_rngs, make_strategy
from formpursuit.settings.config import Config
from formpursuit.sim.batched import Outcome, State, episode_rngs, initial_state
from formpursuit.world.dynamics import clamp_to_field, integrate
from formpursuit.world.strategy import AttackerStrategy, AttackerView, checked_input


def distance_from_rest(t: np.ndarray, v_max: float, drag: float) -> np.ndarray:
    """Distance [m] covered after ``t`` [s] from rest at full input: ``v_max (t - (1 - e^{-C t}) / C)``."""
    out: np.ndarray = v_max * (t + np.expm1(-drag * t) / drag)
    return out


def stoppable(cfg: Config, state: State) -> np.ndarray:
    """Which episodes of an initial ``state`` are stoppable ``[B]`` (module doc)."""
    a, d, w = cfg.attacker, cfg.defender, cfg.world
    pa = state.attacker_pos
    run = np.maximum(np.linalg.norm(pa, axis=-1) - w.rho_p, 0.0)  # [B] length of the straight run
    # arrival time: x_a(t) = run, found by bisection on the monotone x_a
    lo, hi = np.zeros_like(run), run / a.v_max + 1.0 / a.drag + 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = distance_from_rest(mid, a.v_max, a.drag) < run
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    arrive = hi
    steps = math.ceil(float(arrive.max(initial=0.0)) / w.dt) + 1
    t = np.minimum(np.arange(steps)[None, :] * w.dt, arrive[:, None])  # [B, S], the last sample at arrival
    e = -pa / np.maximum(np.linalg.norm(pa, axis=-1, keepdims=True), 1e-9)
    q = pa[:, None, :] + e[:, None, :] * distance_from_rest(t, a.v_max, a.drag)[..., None]  # [B, S, 2]
    gap = np.linalg.norm(q[:, :, None, :] - state.defender_pos[:, None, :, :], axis=-1) - w.r_cap  # [B,S,n]
    reach = distance_from_rest(t, d.v_max, d.drag)[..., None]
    out: np.ndarray = np.any(gap <= reach, axis=(1, 2))
    return out


def stoppable_episodes(cfg: Config, n: int, seed: int, episodes: int, offset: int = 0) -> np.ndarray:
    """:func:`stoppable` of episodes ``offset .. offset + episodes - 1`` of ``seed`` with ``n`` defenders
    (the initial conditions ``evaluate`` runs them from)."""
    return stoppable(cfg, initial_state(cfg, n, episode_rngs(seed, episodes, offset)))


def free_run(cfg: Config, seed: int, episodes: int, strategy: AttackerStrategy | None = None,
             offset: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The strategy with no defender: ``(outcome, end_step)`` per episode, from the attacker's initial
    positions of ``evaluate`` (``Outcome.BREACH`` or ``Outcome.TIMEOUT``)."""
    w, a = cfg.world, cfg.attacker
    start = initial_state(cfg, 1, episode_rngs(seed, episodes, offset))
    strategy = make_strategy(cfg) if strategy is None else strategy
    strategy.begin(episodes, 0)
    strategy.restart(np.arange(episodes), attacker_rngs(seed, episodes, offset))
    pa, va = start.attacker_pos.copy(), start.attacker_vel.copy()
    outcome = np.full(episodes, int(Outcome.RUNNING), dtype=np.int64)
    end = np.zeros(episodes, dtype=np.int64)
    none = np.zeros((episodes, 0, 2))
    for k in range(w.max_steps):
        act = np.flatnonzero(outcome == Outcome.RUNNING)
        if act.size == 0:
            break
        view = AttackerView(position=pa[act], velocity=va[act], defender_pos=none[act],
                            defender_vel=none[act], time_s=np.full(act.size, k * w.dt), episode=act)
        u = checked_input(strategy.name, strategy.act(view), act.size, a.u_max)
        p, v = integrate(pa[act], va[act], u, a.drag, w.dt)
        if w.walls:
            p, v = clamp_to_field(p, v, w.field_x / 2, w.field_y / 2)
        pa[act], va[act] = p, v
        end[act] = k + 1
        breached = np.linalg.norm(p, axis=-1) <= w.rho_p
        outcome[act[breached]] = Outcome.BREACH
    outcome[outcome == Outcome.RUNNING] = Outcome.TIMEOUT
    return outcome, end


__all__ = ["distance_from_rest", "free_run", "stoppable", "stoppable_episodes"]
