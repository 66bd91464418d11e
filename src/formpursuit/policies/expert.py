"""The expert policy: MPC rolling optimisation (eq. 4) solved by particle swarm optimisation, batched.

Each defender ``i`` of each active episode solves its own problem from its own estimate ``theta_i`` and the
attacker state ``s_a``, predicting the whole team at ``F(theta_i, n)`` (:mod:`formpursuit.policies.cost`).  A
particle is an action sequence of ``N_c x 5`` rates (``N_c = expert.n_c``), expanded to ``N_p`` steps by
holding the last one (docs/paper.md #5), inside ``[a_min, a_max] = [-a_max, a_max]`` (``cfg.rates.a_max``).
The PSO of the paper (Section III-C) runs over every ``[episode, defender, particle]`` at once:

    v <- w v + c1 r1 (gbest - x) + c2 r2 (pbest - x),   x <- clip(x + v, a_min, a_max)

with ``r1, r2`` uniform in ``[0, 1]`` per particle and dimension; one evaluation of the initial particles,
then ``expert.iterations`` updates, each followed by an evaluation.  The first rate of the global best is
the decision ``theta_i'``.  Particles are seeded as in Section III-D (:func:`init_particles`): the actor's
guess, the previous solution shifted by one step, Gaussians around the guess, the rest uniform.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.policies.cost import Rollout
from formpursuit.settings.config import Config
from formpursuit.world import compiled
from formpursuit.world.attacker import AttackerModel
from formpursuit.world.dynamics import Array

CHUNK_ROLLOUTS = 1024
"""Rollouts per cost evaluation when a large batch is split (measured: ~6 us per rollout at 300-1000 of
them, ~9 us at 30000, where the temporaries no longer fit the cache)."""

GuessFn = Callable[..., Array]
"""An actor used for seeding: ``guess_fn(theta [B, n, 5], s_a [B, 4]) -> theta' [B, n, 5]``, or
``guess_fn(theta, s_a, team_size)`` when the expert is made with ``guess_takes_n`` (an actor that sees the
team size: a robot node's ``theta`` holds only its own estimate, so the size is not ``theta``'s)."""


class Rule(enum.IntEnum):
    """Which initialisation rule produced a particle (:func:`init_particles`)."""

    ACTOR = 0
    PREVIOUS = 1
    GAUSSIAN = 2
    UNIFORM = 3


def init_rules(particles: int, actor: bool, previous: bool) -> np.ndarray:
    """The rule of each of ``particles`` particles (``[P]`` int, :class:`Rule`), Section III-D.

    With an actor guess: particle 0 the guess, particle 1 the previous solution (uniform when there is
    none), the next ``P // 2 - 1`` Gaussian around the guess, the rest uniform.  Without: particle 0 the
    previous solution if there is one, the rest uniform.
    """
    rules = np.full(particles, Rule.UNIFORM, dtype=np.int64)
    if actor:
        rules[0] = Rule.ACTOR
        if particles > 1 and previous:
            rules[1] = Rule.PREVIOUS
        rules[2 : max(2, particles // 2 + 1)] = Rule.GAUSSIAN
    elif previous:
        rules[0] = Rule.PREVIOUS
    return rules


def init_particles(
    rng: np.random.Generator,
    lo: Array,
    hi: Array,
    particles: int,
    actor_guess: Array | None = None,
    previous: Array | None = None,
    sigma_frac: float = 0.2,
    batch_shape: tuple[int, ...] = (),
    previous_mask: np.ndarray | None = None,
) -> tuple[Array, np.ndarray]:
    """Initial particles ``[..., P, D]`` and the rule of each particle ``[P]`` (:func:`init_rules`).

    ``lo, hi [D]`` are the bounds; ``actor_guess`` and ``previous`` are ``[..., D]`` (either fixes the batch
    shape; otherwise ``batch_shape``).  Gaussian particles have std ``sigma_frac * (hi - lo) / 2`` (that is
    ``sigma_frac * a_max`` for symmetric bounds) around the guess and are clipped to the bounds.
    ``previous_mask [...]`` (bool) marks the batch elements that have a previous solution; where it is
    false the previous-solution particle is drawn uniformly instead.
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    if actor_guess is not None:
        batch_shape = np.shape(actor_guess)[:-1]
    elif previous is not None:
        batch_shape = np.shape(previous)[:-1]
    rules = init_rules(particles, actor_guess is not None, previous is not None)
    x = rng.uniform(lo, hi, size=(*batch_shape, particles, lo.size))
    if actor_guess is not None:
        guess = np.clip(np.asarray(actor_guess, dtype=np.float64), lo, hi)
        x[..., 0, :] = guess
        gauss = np.flatnonzero(rules == Rule.GAUSSIAN)
        if gauss.size:
            sigma = sigma_frac * (hi - lo) / 2
            noise = rng.normal(size=(*batch_shape, gauss.size, lo.size)) * sigma
            x[..., gauss, :] = np.clip(guess[..., None, :] + noise, lo, hi)
    if previous is not None:
        k = int(np.flatnonzero(rules == Rule.PREVIOUS)[0]) if (rules == Rule.PREVIOUS).any() else -1
        if k >= 0:
            prev = np.clip(np.asarray(previous, dtype=np.float64), lo, hi)
            if previous_mask is None:
                x[..., k, :] = prev
            else:
                mask = np.asarray(previous_mask, dtype=bool)[..., None]
                x[..., k, :] = np.where(mask, prev, x[..., k, :])
    return x, rules


class PsoResult(NamedTuple):
    x: Array
    """Global best ``[..., D]``."""
    cost: Array
    """Its cost ``[...]``."""
    history: Array
    """Global-best cost after the initial evaluation and after every iteration ``[iterations + 1, ...]``."""


def pso_minimize(
    cost_fn: Callable[[Array], Array],
    lo: Array,
    hi: Array,
    rng: np.random.Generator,
    *,
    x0: Array | None = None,
    particles: int = 5,
    batch_shape: tuple[int, ...] = (),
    iterations: int = 5,
    c1: float = 0.1,
    c2: float = 0.1,
    inertia: float = 0.7,
    init_velocity_frac: float = 0.25,
) -> PsoResult:
    """Minimise ``cost_fn(x [..., P, D]) -> [..., P]`` over the box ``[lo, hi]`` (``[D]``) by PSO.

    Independent swarms for every batch element.  ``x0 [..., P, D]`` are the initial particles (else uniform,
    ``particles`` of them per element of ``batch_shape``); initial velocities are uniform in
    ``+-init_velocity_frac * (hi - lo)``.  ``c1`` weighs the pull to the global best, ``c2`` to the
    particle's own best (the paper's naming).
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    if x0 is None:
        x = rng.uniform(lo, hi, size=(*batch_shape, particles, lo.size))
    else:
        x = np.minimum(np.maximum(np.asarray(x0, dtype=np.float64), lo), hi)
    vspan = init_velocity_frac * (hi - lo)
    v = rng.uniform(-vspan, vspan, size=x.shape)
    *batch, n_part, dim = x.shape
    base = np.arange(0, x.size // dim, n_part)  # flat index of each swarm's first particle

    def best(pbest: Array, pcost: Array) -> tuple[Array, Array]:
        """Global best ``[..., 1, D]`` and its cost ``[...]`` (flat gathers: cheaper than take_along_axis)."""
        k = pcost.reshape(-1, n_part).argmin(axis=-1) + base
        return pbest.reshape(-1, dim)[k].reshape(*batch, 1, dim), pcost.reshape(-1)[k].reshape(batch)

    pbest, pcost = x, cost_fn(x)
    gbest, gcost = best(pbest, pcost)
    history = [gcost]
    for _ in range(iterations):
        r = rng.random((2, *x.shape))
        v = inertia * v + (c1 * r[0]) * (gbest - x) + (c2 * r[1]) * (pbest - x)
        x = np.minimum(np.maximum(x + v, lo), hi)
        f = cost_fn(x)
        better = f < pcost
        pbest = np.where(better[..., None], x, pbest)
        pcost = np.where(better, f, pcost)
        gbest, gcost = best(pbest, pcost)
        history.append(gcost)
    return PsoResult(gbest[..., 0, :], gcost, np.stack(history))


def shift_solution(previous: Array) -> Array:
    """Warm start: drop the first rate of ``[..., N_c, 5]`` sequences and hold the last one.

    One prediction step is dropped at every decision, also where the step spans several decision periods
    (``expert.step_s``): measured on ``config/lab.yaml`` (200 episodes, seed 0), dropping one step captures
    0.965, keeping the previous solution as it was 0.890.
    """
    return np.concatenate([previous[..., 1:, :], previous[..., -1:, :]], axis=-2)


class ExpertPolicy(Policy):
    """PSO-MPC expert (module doc).  ``model`` predicts the attacker (default: the analytic eq. 1 of
    ``cfg``); ``guess_fn`` is an optional actor whose output seeds the particles ("expert+actor").

    ``kernel`` (:data:`formpursuit.world.compiled.KERNELS`) computes the rollout costs: ``numpy`` (the
    reference), ``compiled`` (one compiled loop, :mod:`formpursuit.policies.cost_kernel`; needs numba) or
    ``auto`` (compiled where numba is installed).  The compiled loop serves an eq. 1 model
    (:class:`~formpursuit.world.attacker.AnalyticAttackerModel`, the default and the learned structured
    model); any other model is predicted through numpy.  The two agree to rounding, not bit for bit, so a
    near-tie between particles may resolve the other way; the random stream is the same.
    """

    name = "expert"

    def __init__(
        self, cfg: Config, model: AttackerModel | None = None, guess_fn: GuessFn | None = None,
        kernel: str = "auto", guess_takes_n: bool = False,
    ) -> None:
        self.cfg = cfg
        self.model = model
        self._given_model = model is not None
        self.guess_fn = guess_fn
        self.guess_takes_n = guess_takes_n
        self.kernel = compiled.resolve(kernel, "formpursuit.policies.cost_kernel")
        """The resolved kernel, ``numpy`` or ``compiled`` (:meth:`rollout` tells which a team's uses)."""
        e = cfg.expert
        self.n_c = e.n_c
        a_max = np.asarray(cfg.rates.a_max, dtype=np.float64)
        self.hi = np.tile(a_max, e.n_c)
        self.lo = -self.hi
        self._rollouts: dict[int, Rollout] = {}
        self.chunk = max(1, CHUNK_ROLLOUTS // e.particles)
        """Decisions solved together: numpy is fastest at about a thousand rollouts per call."""
        self.memory = np.zeros((0, 0, e.n_c, 5))
        """Last solution per (episode, defender) ``[batch, n, N_c, 5]``."""
        self.valid = np.zeros(0, dtype=bool)
        """Whether an episode has a previous solution ``[batch]``."""
        self.last_cost: Array | None = None
        """Best cost of every decision of the last :meth:`act` ``[B, n]``."""

    def set_model(self, model: AttackerModel | None) -> None:
        """Predict the attacker with ``model`` from now on (``None``: the analytic model of ``cfg``).

        An :class:`~formpursuit.world.attacker.AnalyticAttackerModel` (e.g. a learned structured model's
        numbers) keeps the fast inlined prediction; any other model goes through its ``predict``.
        """
        self.model = model
        self._rollouts.clear()

    def offer_attacker_model(self, model: AttackerModel) -> None:
        """Predict with the attacker strategy's own model when none was given at construction (the plain
        ``expert``); ``expert+actor`` keeps its learned model."""
        if not self._given_model:
            self.set_model(model)

    def prepare(self) -> None:
        """Compile the cost kernel now (numba compiles on a first call, 1-3 s) by solving one small
        problem; nothing for the numpy kernel."""
        if self.kernel == "compiled":
            theta = np.array([0.0, 0.0, 0.0, self.cfg.formation.zeta_init, 0.0])
            s_a = np.array([5.0, 0.0, 0.0, 0.0])
            self.solve(theta, s_a, 2, np.random.default_rng(0))

    def rollout(self, n: int) -> Rollout:
        """The (cached) rollout for a team of ``n``."""
        r = self._rollouts.get(n)
        if r is None:
            r = self._rollouts[n] = Rollout(self.cfg, n, self.model, self.kernel)
        return r

    def reset(self, batch: int, n: int, rng: np.random.Generator) -> None:
        self.memory = np.zeros((batch, n, self.n_c, 5))
        self.valid = np.zeros(batch, dtype=bool)

    def solve(
        self,
        theta: Array,
        s_a: Array,
        n: int,
        rng: np.random.Generator,
        guess: Array | None = None,
        previous: Array | None = None,
        previous_mask: np.ndarray | None = None,
    ) -> tuple[Array, Array]:
        """Solve a batch of problems: ``theta [..., 5]``, ``s_a [..., 4]`` (same batch shape).

        ``guess [..., 5]`` is an actor's rate (held over the ``N_c`` steps to seed the particles),
        ``previous [..., N_c, 5]`` a warm start (used as given: shift it first, see :func:`shift_solution`),
        ``previous_mask [...]`` which elements have one.  Returns ``(best [..., N_c, 5], cost [...])``.
        """
        e = self.cfg.expert
        theta = np.asarray(theta, dtype=np.float64)
        batch = theta.shape[:-1]
        count = int(np.prod(batch))
        dim = self.hi.size
        flat_theta = theta.reshape(count, 5)
        flat_sa = np.asarray(s_a, dtype=np.float64).reshape(count, 4)
        flat_guess = None if guess is None else np.asarray(guess, dtype=np.float64).reshape(count, 5)
        flat_prev = None if previous is None else np.asarray(previous, dtype=np.float64).reshape(count, dim)
        flat_mask = None if previous_mask is None else np.asarray(previous_mask, dtype=bool).reshape(count)
        best = np.empty((count, dim))
        cost = np.empty(count)
        step = self.chunk
        for a in range(0, count, step):
            sl = slice(a, min(a + step, count))
            best[sl], cost[sl] = self._solve_flat(
                flat_theta[sl],
                flat_sa[sl],
                n,
                rng,
                None if flat_guess is None else flat_guess[sl],
                None if flat_prev is None else flat_prev[sl],
                None if flat_mask is None else flat_mask[sl],
            )
        return best.reshape(*batch, e.n_c, 5), cost.reshape(batch)

    def _solve_flat(
        self,
        theta: Array,
        s_a: Array,
        n: int,
        rng: np.random.Generator,
        guess: Array | None,
        previous: Array | None,
        previous_mask: np.ndarray | None,
    ) -> tuple[Array, Array]:
        """PSO for ``[C]`` problems: ``theta [C, 5]``, ``s_a [C, 4]``, ``previous [C, N_c * 5]``."""
        e = self.cfg.expert
        ro = self.rollout(n)
        x0, _ = init_particles(
            rng,
            self.lo,
            self.hi,
            e.particles,
            actor_guess=None if guess is None else np.tile(guess, e.n_c),
            previous=previous,
            sigma_frac=e.init_sigma_frac,
            batch_shape=theta.shape[:-1],
            previous_mask=previous_mask,
        )
        if ro.kernel == "compiled":
            first = ro.start_compiled(theta, s_a)  # the attacker's first step is the same for every particle

            def cost(x: Array) -> Array:
                return ro.cost_compiled(theta, first, x)

        else:
            th0 = theta[..., None, :]  # broadcast over particles
            sa0 = s_a[..., None, :]
            start = ro.start(th0, sa0)
            shape = (*theta.shape[:-1], e.particles, e.n_c, 5)

            def cost(x: Array) -> Array:
                return ro.cost(th0, sa0, ro.expand(x.reshape(shape)), start)

        res = pso_minimize(
            cost,
            self.lo,
            self.hi,
            rng,
            x0=x0,
            iterations=e.iterations,
            c1=e.c1,
            c2=e.c2,
            inertia=e.inertia,
            init_velocity_frac=e.init_velocity_frac,
        )
        return res.x, res.cost

    def _ensure_memory(self, episodes: np.ndarray, deciders: int) -> None:
        """Size the warm-start memory for these episode ids and deciders (kept when only growing)."""
        need = int(episodes.max(initial=-1)) + 1
        if self.memory.shape[1] != deciders:  # e.g. a robot node: reset(1, n) but one decider
            self.memory = np.zeros((max(need, self.memory.shape[0]), deciders, self.n_c, 5))
            self.valid = np.zeros(self.memory.shape[0], dtype=bool)
        elif need > self.memory.shape[0]:
            grow = need - self.memory.shape[0]
            self.memory = np.concatenate([self.memory, np.zeros((grow, deciders, self.n_c, 5))])
            self.valid = np.concatenate([self.valid, np.zeros(grow, dtype=bool)])

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        """One PSO per active episode and decider, from its own ``theta_i``; the team is ``F(theta_i, n)``
        with ``n = obs.team_size`` (a robot node may pass only its own estimate, ``[B, 1, 5]``)."""
        B, deciders = obs.theta.shape[:2]
        n = obs.team_size
        ep = np.asarray(obs.episode, dtype=np.int64)
        self._ensure_memory(ep, deciders)
        s_a = np.broadcast_to(obs.attacker[:, None, :], (B, deciders, 4))
        guess = (None if self.guess_fn is None
                 else self.guess_fn(obs.theta, obs.attacker, n) if self.guess_takes_n
                 else self.guess_fn(obs.theta, obs.attacker))
        previous = shift_solution(self.memory[ep])
        mask = np.broadcast_to(self.valid[ep][:, None], (B, deciders))
        best, best_cost = self.solve(
            obs.theta, s_a, n, rng, guess=guess, previous=previous, previous_mask=mask
        )
        self.memory[ep] = best
        self.valid[ep] = True
        self.last_cost = best_cost
        return PolicyAction(theta_dot=best[..., 0, :], u=None)
