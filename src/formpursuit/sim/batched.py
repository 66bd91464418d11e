"""Batched simulator of the pursuit problem: ``[B, n, ...]`` episodes stepped together.

One step (``dt``): the policy gives each defender's shape rate; the defender step
(:func:`formpursuit.world.defence.defend`, the same function a robot runs) adds negotiation (eq. 3) over
the current communication graph, integrates each defender's *own* ``theta_i`` and tracks slot ``i`` of
``F(theta_i, n)``, unless it takes the last line (:mod:`formpursuit.world.intercept`,
``defence.last_line_s``); the attacker plays its strategy (:mod:`formpursuit.world.strategy`,
``cfg.attacker.strategy``: eq. 1 against the nearest defender by default), computed with numpy before the
defenders' part of the step so that any strategy runs with either kernel; both sides integrate exactly;
then capture (``r_cap``), breach (``rho_p``) and timeout are decided.  A breach in the same step as a
capture counts as a breach (the conservative reading).  Finished episodes are frozen and leave the
active batch, so long episodes do not pay for short ones.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from formpursuit.attackers.registry import attacker_rngs, make_strategy
from formpursuit.episode import Outcome
from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.settings.config import Config, WorldConfig
from formpursuit.sim.contacts import ContactTally
from formpursuit.world import compiled
from formpursuit.world.attacker import AttackerParams, nearest_defender
from formpursuit.world.bodies import barrier_rules, filter_attacker, filter_team
from formpursuit.world.compiled import scalar
from formpursuit.world.control import clip_rates, comm_graph
from formpursuit.world.defence import DefenceRules, Situation, defend, pack_barrier
from formpursuit.world.dynamics import Array, clamp_to_field, integrate, saturate, step_gains, wrap_angle
from formpursuit.world.formation import _coefficients
from formpursuit.world.intercept import FRACTIONS
from formpursuit.world.spawn import episode_rngs, spawn
from formpursuit.world.strategy import (
    AttackerStrategy,
    AttackerView,
    Eq1Strategy,
    StrategyError,
    checked_input,
)


@dataclass(frozen=True)
class State:
    """Full-batch state at one step (``B`` episodes, ``n`` defenders)."""

    defender_pos: Array  # [B, n, 2] m
    defender_vel: Array  # [B, n, 2] m/s
    attacker_pos: Array  # [B, 2] m
    attacker_vel: Array  # [B, 2] m/s
    theta: Array  # [B, n, 5] each defender's own estimate
    outcome: np.ndarray  # [B] int, Outcome
    end_step: np.ndarray  # [B] int, step at which the episode ended (or the last step so far)
    step: int = 0
    start_step: np.ndarray | None = None
    """[B] int, batch step at which each episode started (``None``: all at 0).  The learning loop restarts
    finished episodes in a running batch; their timeout counts from their own start."""

    @property
    def batch(self) -> int:
        return int(self.attacker_pos.shape[0])

    @property
    def n(self) -> int:
        return int(self.defender_pos.shape[1])

    @property
    def active(self) -> np.ndarray:
        return np.asarray(self.outcome == Outcome.RUNNING)

    def advanced_copy(self, step: int) -> State:
        """A copy of every array, at batch step ``step``: what a step writes its active episodes into."""
        return State(
            defender_pos=self.defender_pos.copy(),
            defender_vel=self.defender_vel.copy(),
            attacker_pos=self.attacker_pos.copy(),
            attacker_vel=self.attacker_vel.copy(),
            theta=self.theta.copy(),
            outcome=self.outcome.copy(),
            end_step=self.end_step.copy(),
            step=step,
            start_step=self.start_step,
        )


def initial_state(cfg: Config, n: int, rngs: list[np.random.Generator]) -> State:
    """The batch's first state: :func:`formpursuit.world.spawn.spawn` of the episodes' generators (one per
    episode, :func:`episode_rngs`), everyone at rest."""
    start = spawn(cfg, n, rngs)
    B = len(rngs)
    return State(
        defender_pos=start.defender_pos,
        defender_vel=np.zeros((B, n, 2)),
        attacker_pos=start.attacker_pos,
        attacker_vel=np.zeros((B, 2)),
        theta=start.theta,
        outcome=np.full(B, Outcome.RUNNING, dtype=np.int64),
        end_step=np.zeros(B, dtype=np.int64),
    )


def judge(defender_pos: ArrayLike, attacker_pos: ArrayLike, world: WorldConfig) -> Array:
    """The outcome the positions decide: ``CAPTURE`` (a defender within ``r_cap``), ``BREACH`` (the
    attacker within ``rho_p`` of the origin; it beats a capture at the same instant) or ``RUNNING``.

    ``defender_pos [..., n, 2]``, ``attacker_pos [..., 2]`` -> int64 ``[...]``.  Timeouts are the caller's
    (its clock).  The batched simulator, the simulator node and the referee node all judge with this.
    """
    dp = np.asarray(defender_pos, dtype=np.float64)
    ap = np.asarray(attacker_pos, dtype=np.float64)
    captured = np.linalg.norm(dp - ap[..., None, :], axis=-1).min(axis=-1) <= world.r_cap
    breached = np.linalg.norm(ap, axis=-1) <= world.rho_p
    out = np.where(breached, Outcome.BREACH, np.where(captured, Outcome.CAPTURE, Outcome.RUNNING))
    return out.astype(np.int64)


_BREACH, _CAPTURE, _TIMEOUT, _RUNNING = (int(o) for o in (Outcome.BREACH, Outcome.CAPTURE, Outcome.TIMEOUT,
                                                           Outcome.RUNNING))


@scalar
def judge_scalar(nearest: float, ax: float, ay: float, r_cap: float, rho_p: float, timed_out: bool) -> int:
    """:func:`judge` of one episode (for the compiled kernel) from the distance of its nearest defender and
    the attacker's position, then the episode's own timeout, as :func:`step` applies it."""
    if math.sqrt(ax * ax + ay * ay) <= rho_p:
        return _BREACH
    if nearest <= r_cap:
        return _CAPTURE
    return _TIMEOUT if timed_out else _RUNNING


@dataclass
class StepInfo:
    """What one step computed, for recording and for the learning loop."""

    theta_dot_policy: Array | None = None  # [Ba, n, 5]
    attacker_input: Array | None = None  # [Ba, 2]
    nearest: np.ndarray | None = None  # [Ba] nearest defender index before the step
    last_line: np.ndarray | None = None  # [Ba, n] bool: who left its slot for the last line (shape policies)
    active: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def step(
    cfg: Config,
    state: State,
    policy: Policy,
    rng: np.random.Generator,
    attacker_params: AttackerParams | None = None,
    kernel: str = "auto",
    attacker: AttackerStrategy | None = None,
) -> tuple[State, StepInfo]:
    """Advance every active episode by one ``dt``; finished episodes stay frozen.

    ``kernel`` (:data:`KERNELS`): ``"numpy"`` (array operations, the reference), ``"compiled"`` (the same
    step as one compiled loop, :mod:`formpursuit.sim.kernel`; needs numba) or ``"auto"``.

    ``attacker``: the attacker's strategy, begun for this batch (:func:`run_batch` does that; its rows are
    the batch's episodes).  Without it, ``cfg.attacker.strategy`` is built for this step, which only a
    stateless strategy allows (eq. 1 with ``attacker_params`` instead of the configuration's numbers when
    those are given).
    """
    return _step(cfg, state, policy, rng, attacker_params, resolve_kernel(kernel), attacker)


def _step(
    cfg: Config,
    state: State,
    policy: Policy,
    rng: np.random.Generator,
    attacker_params: AttackerParams | None,
    kernel: str,
    attacker: AttackerStrategy | None = None,
) -> tuple[State, StepInfo]:
    """:func:`step` with a resolved ``kernel`` (``numpy`` or ``compiled``): a run resolves it once."""
    w, dc = cfg.world, cfg.defender
    if attacker is None:
        attacker = _stateless_strategy(cfg, attacker_params)
    act_idx = np.flatnonzero(state.active)
    info = StepInfo(active=act_idx)
    if act_idx.size == 0:
        return replace(state, step=state.step + 1), info
    dp = state.defender_pos[act_idx]
    dv = state.defender_vel[act_idx]
    ap = state.attacker_pos[act_idx]
    av = state.attacker_vel[act_idx]
    theta = state.theta[act_idx]
    obs = Observation(
        theta=theta,
        attacker=np.concatenate([ap, av], axis=-1),
        defender_pos=dp,
        defender_vel=dv,
        episode=act_idx,
        step=state.step,
    )
    action = policy.act(obs, rng)
    ua = _attacker_input(cfg, state, act_idx, ap, av, dp, dv, attacker, info)
    faults = cfg.resilience
    if faults.active and action.u is None:  # the fault experiments run on the numpy path only
        return _step_faulty(cfg, state, act_idx, obs, action, ua, info, policy.keeps_slots)
    if kernel == "compiled" and action.u is None:
        return _step_compiled(cfg, state, act_idx, action, ua, info, policy.keeps_slots)
    if action.u is not None:  # a policy that gives inputs itself: only the collision filter of the step
        u = saturate(action.u, dc.u_max)
        bodies = _rules(cfg, policy.keeps_slots).bodies
        if bodies is not None:
            u, _ = filter_team(dp, dv, u, dc.u_max, bodies)
        theta_next = theta
    else:
        assert action.theta_dot is not None, "a policy must return theta_dot or u"
        cmd = defend(Situation(theta, action.theta_dot, dp, ap, vel=dv), _rules(cfg, policy.keeps_slots),
                     w.dt)
        info.theta_dot_policy, info.last_line = cmd.policy_rate, cmd.last_line
        u, theta_next = cmd.u, cmd.theta
    return _finish_step(cfg, state, act_idx, dp, dv, u, ap, av, ua, theta_next), info


_RULES: dict[tuple[int, bool, bool], tuple[Config, DefenceRules]] = {}


def _rules(cfg: Config, keeps_slots: bool, faults: bool = False) -> DefenceRules:
    """The defender step's rules for ``cfg`` (cached by the configuration's identity): the plain ones, or
    with ``faults`` those of ``cfg.resilience``'s defence (W-MSR's ``trim_f``, the bounded term)."""
    key = (id(cfg), keeps_slots, faults)
    hit = _RULES.get(key)
    if hit is not None and hit[0] is cfg:
        return hit[1]
    trim_f = cfg.resilience.trim_f if faults else 0
    rules = DefenceRules.of(cfg, keeps_slots=keeps_slots, trim_f=trim_f, bound_negotiation=faults)
    if len(_RULES) > 64:  # many configurations in one process (a parameter sweep)
        _RULES.clear()
    _RULES[key] = (cfg, rules)
    return rules


def _step_faulty(cfg: Config, state: State, act_idx: np.ndarray, obs: Observation, action: PolicyAction,
                 ua: Array, info: StepInfo, keeps_slots: bool = False) -> tuple[State, StepInfo]:
    """:func:`step` with ``cfg.resilience``'s faults and defence (docs/security.md), after the policy
    and the attacker's input ``ua`` (its strategy sees every defender, the rogue and the dead one too).

    - ``rogue``: that defender's broadcast (what its neighbours' eq. 3 sees) is
      :func:`formpursuit.policies.adversary.adversarial_estimate`, and it drives to its slot of the lie;
    - ``dropout`` from ``dropout_time_s``: that defender stops (no input, it coasts to rest under drag)
      and falls silent (no neighbour hears it); with ``reform`` the others take ``n - 1`` slots after
      ``membership_timeout_s``, each the rank of its id among the alive ids;
    - eq. 3 is W-MSR-trimmed with ``trim_f`` (:func:`formpursuit.world.control.resilient_negotiation_term`)
      and bounded as a robot bounds it (``world.control.NEGOTIATION_BOUND_FACTOR``);
    - neither the rogue nor the dead defender can capture (the team's success is the honest robots').
    """
    from formpursuit.policies.adversary import adversarial_estimate

    w, res = cfg.world, cfg.resilience
    n = state.n
    for name in ("rogue", "dropout"):
        if getattr(res, name) >= n:
            raise ValueError(f"resilience.{name} = {getattr(res, name)} is not a defender of a team of {n}")
    dp, dv, theta = obs.defender_pos, obs.defender_vel, obs.theta.copy()
    ap, av = obs.attacker[:, :2], obs.attacker[:, 2:]
    t = state.step * w.dt
    dead = res.dropout >= 0 and t >= res.dropout_time_s
    assert action.theta_dot is not None
    rates = action.theta_dot
    hears = comm_graph(dp, w.r_com)
    if dead:  # nobody hears the dead one, and it hears nobody
        hears[..., res.dropout, :] = False
        hears[..., :, res.dropout] = False
    may_leave = np.ones(theta.shape[:-1], dtype=bool)
    held = np.zeros(theta.shape[:-1], dtype=bool)
    if res.rogue >= 0:  # it broadcasts the lie and drives to its still slot of it; it never leaves it
        theta[:, res.rogue] = adversarial_estimate(ap, cfg)
        held[:, res.rogue] = True
        may_leave[:, res.rogue] = False
    slots, team = None, None
    if dead and res.reform and n > 1 and t >= res.dropout_time_s + res.membership_timeout_s:
        alive = [i for i in range(n) if i != res.dropout]
        slots, team = np.zeros(n, dtype=np.int64), n - 1
        slots[alive] = np.arange(n - 1)  # each the rank of its id among the alive ids
    cmd = defend(Situation(theta, rates, dp, ap, hears=hears, slots=slots, team=team, may_leave=may_leave,
                           held=held, vel=dv), _rules(cfg, keeps_slots, faults=True), w.dt)
    info.theta_dot_policy, info.last_line = cmd.policy_rate, cmd.last_line
    u = cmd.u
    if dead:
        u[:, res.dropout] = 0.0
    unable = [i for i in (res.rogue, res.dropout if dead else -1) if i >= 0]  # they cannot capture
    return _finish_step(cfg, state, act_idx, dp, dv, u, ap, av, ua, cmd.theta, unable), info


def _finish_step(cfg: Config, state: State, act_idx: np.ndarray, dp: Array, dv: Array, u: Array, ap: Array,
                 av: Array, ua: Array, theta_next: Array, unable: Sequence[int] = ()) -> State:
    """The numpy step's end, after the inputs: integrate both sides, clamp to the walls, judge (the
    defenders in ``unable`` cannot capture), and write the active episodes into the next state."""
    w, dc, ac = cfg.world, cfg.defender, cfg.attacker
    attacker_bodies = barrier_rules(cfg, "attacker")  # a few numbers of cfg: no cache needed
    if attacker_bodies is not None:  # the attacker's own filter, knowing the defenders' filtered inputs
        ua, _ = filter_attacker(ap, av, ua, ac.u_max, dp, dv, u, attacker_bodies)
    dp, dv = integrate(dp, dv, u, dc.drag, w.dt)
    ap, av = integrate(ap, av, ua, ac.drag, w.dt)
    if w.walls:
        dp, dv = clamp_to_field(dp, dv, w.field_x / 2, w.field_y / 2)
        ap, av = clamp_to_field(ap, av, w.field_x / 2, w.field_y / 2)
    k = state.step + 1
    started = 0 if state.start_step is None else state.start_step[act_idx]
    judged = dp
    if unable:
        judged = dp.copy()
        judged[:, list(unable)] = np.inf
    outcome_a = judge(judged, ap, w)
    timed_out = (k - started) >= w.max_steps
    outcome_a[(outcome_a == Outcome.RUNNING) & timed_out] = Outcome.TIMEOUT
    new = state.advanced_copy(k)
    new.defender_pos[act_idx] = dp
    new.defender_vel[act_idx] = dv
    new.attacker_pos[act_idx] = ap
    new.attacker_vel[act_idx] = av
    new.theta[act_idx] = theta_next
    new.outcome[act_idx] = outcome_a
    new.end_step[act_idx] = k
    return new


KERNELS = compiled.KERNELS
"""How :func:`step` computes: numpy array operations, one compiled loop (:mod:`formpursuit.sim.kernel`,
needs numba), or ``auto``: compiled where numba is installed.  They give the same numbers."""


def resolve_kernel(kernel: str) -> str:
    """``numpy`` or ``compiled`` for a kernel name; a clear error for an unknown one, or for ``compiled``
    without numba.  The first use of ``compiled`` in a process compiles the scalar forms."""
    return compiled.resolve(kernel, "formpursuit.sim.kernel")


def _stateless_strategy(cfg: Config, attacker_params: AttackerParams | None) -> AttackerStrategy:
    """The strategy of one :func:`step` called without one: the configured strategy if it keeps no memory."""
    strategy = make_strategy(cfg)
    if not strategy.stateless:
        raise StrategyError(f"attacker strategy {cfg.attacker.strategy!r} keeps per-episode memory: pass it "
                            "to step(attacker=...) after its begin() and restart() (run_batch does)")
    if attacker_params is not None:
        if not isinstance(strategy, Eq1Strategy):
            raise StrategyError(f"attacker_params are eq. 1's numbers; the configured strategy is "
                                f"{cfg.attacker.strategy!r}")
        strategy.eq1 = attacker_params
    return strategy


def _attacker_input(cfg: Config, state: State, act_idx: np.ndarray, ap: Array, av: Array, dp: Array,
                    dv: Array, attacker: AttackerStrategy, info: StepInfo) -> Array:
    """The strategy's input for the active episodes, before the step, within the attacker's limit; recorded
    in ``info`` with the nearest defender (the learning loop's model samples)."""
    started = 0 if state.start_step is None else state.start_step[act_idx]
    view = AttackerView(position=ap, velocity=av, defender_pos=dp, defender_vel=dv,
                        time_s=(state.step - np.asarray(started)) * cfg.world.dt + np.zeros(act_idx.size),
                        episode=act_idx)
    ua = checked_input(attacker.name, attacker.act(view), act_idx.size, cfg.attacker.u_max)
    info.nearest, _ = nearest_defender(ap, dp)
    info.attacker_input = ua
    return ua


class _LoopConstants(NamedTuple):
    """The compiled loop's arguments that stay the same for every step of a run (one configuration, team
    size and policy kind): built once, not at every step."""

    world: np.ndarray  # [8]; entry 7 (the step) is set per step on a copy
    rules: np.ndarray  # DefenceRules.packed()
    gains: np.ndarray
    attacker_limits: np.ndarray  # [1 + BARRIER_SIZE]: the attacker's u_max and packed filter
    coeff_c: np.ndarray
    coeff_m: np.ndarray


_LOOP_CONSTANTS: dict[tuple[int, int, bool], tuple[Config, _LoopConstants]] = {}


def _loop_constants(cfg: Config, n: int, keeps_slots: bool) -> _LoopConstants:
    """:class:`_LoopConstants` of ``cfg``, ``n`` and the policy's ``keeps_slots`` (cached by the
    configuration's identity)."""
    hit = _LOOP_CONSTANTS.get((id(cfg), n, keeps_slots))
    if hit is not None and hit[0] is cfg:
        return hit[1]
    w, dc, ac = cfg.world, cfg.defender, cfg.attacker
    c, m = _coefficients(n) if n > 1 else (np.zeros(0), np.zeros((1, 0)))
    gd, ga = step_gains(dc.drag, w.dt), step_gains(ac.drag, w.dt)
    consts = _LoopConstants(
        world=np.array([w.dt, float(w.walls), w.field_x / 2, w.field_y / 2, w.r_cap, w.rho_p,
                        float(w.max_steps), 0.0]),
        rules=_rules(cfg, keeps_slots).packed(),
        gains=np.array([gd.decay, gd.b_v, ga.decay, ga.b_v]),
        attacker_limits=np.concatenate([[ac.u_max], pack_barrier(barrier_rules(cfg, "attacker"))]),
        coeff_c=np.ascontiguousarray(c),
        coeff_m=np.ascontiguousarray(m),
    )
    if len(_LOOP_CONSTANTS) > 64:  # many configurations in one process (a parameter sweep)
        _LOOP_CONSTANTS.clear()
    _LOOP_CONSTANTS[(id(cfg), n, keeps_slots)] = (cfg, consts)
    return consts


def _step_compiled(
    cfg: Config, state: State, act_idx: np.ndarray, action: PolicyAction, ua: Array, info: StepInfo,
    keeps_slots: bool = False,
) -> tuple[State, StepInfo]:
    """:func:`step` after the policy and the attacker's input ``ua``, with the defender step, the physics
    and the outcome in one compiled loop (:mod:`formpursuit.sim.kernel`; ``tests/test_kernels.py`` checks
    it against the numpy path)."""
    from formpursuit.sim import kernel as loop

    assert action.theta_dot is not None
    info.theta_dot_policy = clip_rates(action.theta_dot, np.asarray(cfg.rates.a_max))
    # the loop indexes [episode, defender, component]: give it the full shape a numpy step broadcasts to
    rates = np.broadcast_to(action.theta_dot, (act_idx.size, state.n, 5))
    k = state.step + 1
    consts = _loop_constants(cfg, state.n, keeps_slots)
    world = consts.world.copy()
    world[7] = float(k)
    started = np.zeros(state.batch, dtype=np.int64) if state.start_step is None else state.start_step
    new = state.advanced_copy(k)
    info.last_line = np.zeros((act_idx.size, state.n), dtype=np.bool_)
    loop.advance(
        act_idx.astype(np.int64), state.theta, np.ascontiguousarray(rates, dtype=np.float64),
        state.defender_pos, state.defender_vel, state.attacker_pos, state.attacker_vel,
        np.ascontiguousarray(ua, dtype=np.float64), world, consts.rules, consts.gains, cfg.attacker.drag,
        consts.attacker_limits, consts.coeff_c, consts.coeff_m, FRACTIONS,
        np.asarray(started, dtype=np.int64), new.theta,
        new.defender_pos, new.defender_vel, new.attacker_pos, new.attacker_vel, new.outcome, new.end_step,
        info.last_line,
    )
    return new, info


@dataclass
class Trajectories:
    """Recorded episodes; the arrays of ``--trajectories FILE.npz`` (docs/usage.md gives the format)."""

    dt: float
    t: Array  # [T]
    defender_pos: Array  # [B, T, n, 2]
    defender_vel: Array  # [B, T, n, 2]
    attacker_pos: Array  # [B, T, 2]
    attacker_vel: Array  # [B, T, 2]
    theta: Array  # [B, T, n, 5]
    outcome: np.ndarray  # [B]
    end_step: np.ndarray  # [B]
    config_json: str = ""
    """The configuration the episodes ran with (``Config.to_dict`` as JSON; empty: not recorded), so that a
    file is plotted with its own field, disk and radii (key ``config`` in the file)."""
    defender_radius: float = 0.0
    """The defenders' bodies [m] (``bodies.defender_radius``; 0: points, and what a file from before bodies
    loads with), so that an audit of the file knows them."""
    attacker_radius: float = 0.0
    """The attacker's body [m] (``bodies.attacker_radius``)."""
    margin: float = 0.0
    """The clearance kept beyond contact [m] (``bodies.margin``)."""

    BODY_KEYS = ("defender_radius", "attacker_radius", "margin")

    def save(self, path: str) -> None:
        arrays = {k: v for k, v in self.__dict__.items() if k != "config_json"}
        if self.config_json:
            arrays["config"] = np.array(self.config_json)
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path: str) -> Trajectories:
        with np.load(path, allow_pickle=False) as data:
            kw = {k: data[k] for k in data.files}
        kw["dt"] = float(kw["dt"])
        for key in cls.BODY_KEYS:  # absent from a file written before bodies: the default, points
            if key in kw:
                kw[key] = float(kw[key])
        config = kw.pop("config", None)
        return cls(**kw, config_json=str(config) if config is not None else "")

    def config(self) -> Config | None:
        """The recorded configuration, if the file has one."""
        if not self.config_json:
            return None
        from formpursuit.settings.config import from_stored

        return from_stored(json.loads(self.config_json))


@dataclass
class BatchResult:
    outcome: np.ndarray  # [B]
    end_step: np.ndarray  # [B]
    trajectories: Trajectories | None = None
    contacts: ContactTally | None = None
    """Per-episode contacts and separations (:mod:`formpursuit.sim.contacts`), when asked for."""


def run_batch(
    cfg: Config,
    policy: Policy,
    n: int,
    seed: int,
    episodes: int,
    offset: int = 0,
    record: bool = False,
    on_step: Callable[[State, State, StepInfo], None] | None = None,
    on_done: Callable[[int], None] | None = None,
    kernel: str = "auto",
    attacker: AttackerStrategy | None = None,
    contacts: bool = False,
) -> BatchResult:
    """Run ``episodes`` episodes (ids ``offset..offset+episodes-1`` of ``seed``) to their end.

    ``kernel`` is :func:`step`'s (:data:`KERNELS`).  ``attacker``: the strategy (default: built from
    ``cfg.attacker``); it is begun for this batch and each episode restarted with its own generator
    (:func:`formpursuit.attackers.registry.attacker_rngs`).  A strategy that offers a model for prediction
    (``prediction_model``) is offered to the policy (``Policy.offer_attacker_model``).

    ``on_step(prev, new, info)`` sees every step (the learning loop uses it); ``on_done(k)`` is told how
    many episodes finished in a step (the progress bar uses it).  ``contacts``: tally every step's
    separations and contacts of the active episodes (:class:`formpursuit.sim.contacts.ContactTally`, in
    ``BatchResult.contacts``).
    """
    kernel = resolve_kernel(kernel)
    state = initial_state(cfg, n, episode_rngs(seed, episodes, offset))
    rng = np.random.default_rng(np.random.SeedSequence([seed, offset, 1]))
    policy.reset(episodes, n, rng)
    attacker = make_strategy(cfg) if attacker is None else attacker
    attacker.begin(episodes, n)
    attacker.restart(np.arange(episodes), attacker_rngs(seed, episodes, offset))
    model = attacker.prediction_model(cfg.expert.prediction_step(cfg.world.dt))
    if model is not None:
        policy.offer_attacker_model(model)
    frames: list[tuple[Array, ...]] = []

    def snap(s: State) -> None:
        frames.append(
            tuple(
                a.astype(np.float32)
                for a in (s.defender_pos, s.defender_vel, s.attacker_pos, s.attacker_vel, s.theta)
            )
        )

    tally = ContactTally.of(cfg, episodes) if contacts else None
    if tally is not None:
        tally.observe(np.arange(episodes), state.defender_pos, state.attacker_pos, state.outcome, 0)
    if record:
        snap(state)
    while state.active.any():
        prev = state
        state, info = _step(cfg, state, policy, rng, None, kernel, attacker)
        if tally is not None:
            act = info.active  # the episodes this step moved, at their new positions and outcome
            tally.observe(act, state.defender_pos[act], state.attacker_pos[act], state.outcome[act],
                          state.step)
        if record:
            snap(state)
        if on_step is not None:
            on_step(prev, state, info)
        if on_done is not None:
            finished = int((prev.active & ~state.active).sum())
            if finished:
                on_done(finished)
    traj = None
    if record:
        T = int(state.end_step.max()) + 1
        stacked = [np.stack([fr[i] for fr in frames[:T]], axis=1) for i in range(5)]
        traj = Trajectories(
            dt=cfg.world.dt,
            t=np.arange(T, dtype=np.float64) * cfg.world.dt,
            defender_pos=stacked[0],
            defender_vel=stacked[1],
            attacker_pos=stacked[2],
            attacker_vel=stacked[3],
            theta=stacked[4],
            outcome=state.outcome.copy(),
            end_step=state.end_step.copy(),
            defender_radius=cfg.bodies.defender_radius,
            attacker_radius=cfg.bodies.attacker_radius,
            margin=cfg.bodies.margin,
        )
    return BatchResult(outcome=state.outcome.copy(), end_step=state.end_step.copy(), trajectories=traj,
                       contacts=tally)


__all__ = [
    "BatchResult",
    "Outcome",
    "State",
    "StepInfo",
    "Trajectories",
    "episode_rngs",
    "initial_state",
    "run_batch",
    "step",
    "wrap_angle",
]
