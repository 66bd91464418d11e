"""Collecting the data of imitation learning: training groups, their episodes and the samples they yield.

Why this cut: everything here turns simulator steps into buffer rows without touching an optimiser: the
group (a scenario and team size with its episodes, teacher and online model), the restart of finished
episodes, the teacher wrapper that lets the actor drive some slots while the teacher still labels them
(DAgger-style), the samples stored from one step, the virtual problems of data augmentation and the mirror
images of actor samples.  These are the places where the data's correctness is decided (which transitions
are kept, which labels are stored, which symmetry holds), so they can be tested without a training loop,
and the trainer only calls them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from formpursuit.attackers.registry import attacker_rngs, make_strategy
from formpursuit.learn import nets
from formpursuit.learn.buffers import ReplayBuffer, model_buffer
from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.policies.expert import ExpertPolicy
from formpursuit.policies.scaled import ScaledPolicy
from formpursuit.settings.config import Config, ConfigError
from formpursuit.settings.units import REFERENCE, scale_of
from formpursuit.sim.batched import State, episode_rngs, initial_state
from formpursuit.world.attacker import AttackerParams
from formpursuit.world.control import project_theta
from formpursuit.world.dynamics import saturate, wrap_angle
from formpursuit.world.strategy import AttackerStrategy


def split_episodes(total: int, groups: int) -> list[int]:
    """``total`` parallel episodes shared out over ``groups`` groups (the first ones get the remainder)."""
    return [total // groups + (g < total % groups) for g in range(groups)]


def driven_slots(episodes: int, fraction: float) -> np.ndarray:
    """Which of ``episodes`` batch slots the actor drives: ``floor(episodes * fraction)`` of them, spread
    evenly (slot ``i`` when ``floor((i + 1) f) > floor(i f)``).  Applied per training group, so small
    groups round down (4 slots at 0.5: 2; 3 slots at 0.3: none)."""
    i = np.arange(episodes)
    return np.floor((i + 1) * fraction + 1e-9) > np.floor(i * fraction + 1e-9)


class ActorDrivenTeacher(Policy):
    """The teacher (the PSO expert, or any registered shape policy: ``train.teacher``) labels every
    decision; the episodes of ``driven`` (batch slots) execute the actor's own rates instead (DAgger-style
    data: the states the actor leads to, with the teacher's answer).  :attr:`labels` holds the last step's
    teacher rates ``[B, n, 5]`` for all active episodes.

    ``actor(theta [D, n, 5], s_a [D, n, 4])`` gets the whole team of each driven episode (the training
    simulator observes every defender), so an actor that sees the team size takes it from ``theta``."""

    name = "teacher/actor"

    def __init__(self, teacher: Policy, actor: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 driven: np.ndarray) -> None:
        self.teacher = teacher
        self.actor = actor
        self.driven = driven
        self.labels: np.ndarray | None = None

    @property
    def expert(self) -> Policy:
        """The teacher (the name from when only the PSO expert could teach)."""
        return self.teacher

    def reset(self, batch: int, n: int, rng: np.random.Generator) -> None:
        self.teacher.reset(batch, n, rng)

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        action = self.teacher.act(obs, rng)
        if action.theta_dot is None:
            raise ValueError(f"teacher {self.teacher.name!r} returned no shape rates theta_dot")
        self.labels = action.theta_dot
        drive = self.driven[obs.episode]
        if not drive.any():
            return action
        rates = np.array(action.theta_dot, dtype=np.float64, copy=True)
        theta = obs.theta[drive]
        s_a = np.repeat(obs.attacker[drive][:, None, :], theta.shape[1], axis=1)
        rates[drive] = self.actor(theta, s_a)
        return PolicyAction(theta_dot=rates, u=None)


ActorDrivenExpert = ActorDrivenTeacher
"""The former name, from when only the PSO expert could teach."""


def make_teacher(cfg: Config, n: int, episodes: int, rng: np.random.Generator) -> Policy:
    """The registered policy ``cfg.train.teacher`` for a group of ``episodes`` episodes with ``n``
    defenders, checked to be a shape policy: it acts once on a probe batch of fresh episodes (its own
    generators, so the run's streams are untouched) and must return finite shape rates ``theta_dot``;
    a policy of planar inputs (``direct``) or an unknown name is a :class:`ConfigError`."""
    from formpursuit.policies.registry import PolicyError, make_policy

    name = cfg.train.teacher
    try:
        teacher = make_policy(name, cfg)
    except PolicyError as exc:
        raise ConfigError(f"train.teacher: {exc}") from None
    probe = initial_state(cfg, n, episode_rngs(0, 1))
    obs = Observation(
        theta=probe.theta, attacker=np.concatenate([probe.attacker_pos, probe.attacker_vel], axis=-1),
        defender_pos=probe.defender_pos, defender_vel=probe.defender_vel, episode=np.arange(1), step=0,
    )
    probe_rng = np.random.default_rng(0)
    teacher.reset(1, n, probe_rng)
    action = teacher.act(obs, probe_rng)
    if action.theta_dot is None:
        raise ConfigError(f"train.teacher: policy {name!r} returns planar inputs u, not shape rates "
                          "theta_dot; the actor learns shape rates, so its teacher must be a shape policy "
                          "(expert, schedule, static_arc, actor, ...)")
    rates = np.asarray(action.theta_dot)
    if rates.shape != probe.theta.shape or not np.all(np.isfinite(rates)):
        raise ConfigError(f"train.teacher: policy {name!r} returned shape rates of shape {rates.shape} "
                          f"(expected {probe.theta.shape}) or non-finite ones")
    teacher.reset(episodes, n, rng)
    return teacher


def forget_episodes(policy: Policy, episodes: np.ndarray) -> None:
    """Finished episodes ``episodes`` (batch slots) restart: a PSO expert's warm start of those slots (the
    policy itself, wrapped by the actor-driven wrapper or by a change of units) is no longer valid."""
    inner: Any = policy
    while True:
        if isinstance(inner, ActorDrivenTeacher):
            inner = inner.teacher
        elif isinstance(inner, ScaledPolicy):
            inner = inner.inner
        else:
            break
    if isinstance(inner, ExpertPolicy):
        inner.valid[episodes] = False


def restart_finished(cfg: Config, state: State, seed: int, first_id: int,
                     attacker: AttackerStrategy | None = None) -> tuple[State, int]:
    """Replace every finished episode by a fresh one (episode ids ``first_id, first_id + 1, ...``); the
    ``attacker`` strategy's memory of those slots restarts with each new episode's own generator."""
    done = np.flatnonzero(~state.active)
    if done.size == 0:
        return state, first_id
    if attacker is not None:
        attacker.restart(done, attacker_rngs(seed, done.size, offset=first_id))
    fresh = initial_state(cfg, state.n, episode_rngs(seed, done.size, offset=first_id))
    arrays = {}
    for f in ("defender_pos", "defender_vel", "attacker_pos", "attacker_vel", "theta", "outcome", "end_step"):
        a = getattr(state, f).copy()
        a[done] = getattr(fresh, f)
        arrays[f] = a
    arrays["end_step"][done] = 0
    start = np.zeros(state.batch, dtype=np.int64) if state.start_step is None else state.start_step.copy()
    start[done] = state.step  # the restarted episode's timeout counts from now
    return dataclasses.replace(state, start_step=start, **arrays), first_id + done.size


def virtual_problems(cfg: Config, real_theta: np.ndarray, real_sa: np.ndarray, k: int,
                     rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Data augmentation: ``k`` virtual shape parameters and attacker states ``([k, 5], [k, 4])``.

    Half perturb real samples (shape estimates around the ones met, attacker states around real ones), half
    are drawn afresh over the field, so the actor also sees states the executed policy never reaches.
    """
    w, f = cfg.world, cfg.formation
    hx, hy = w.field_x / 2, w.field_y / 2
    units = scale_of(cfg)  # the spreads below are in the paper's units: scale-free training
    k_len, k_speed = units.length / REFERENCE.length, units.speed / REFERENCE.speed
    theta = np.empty((k, 5))
    sa = np.empty((k, 4))
    m = k // 2 if len(real_theta) else 0
    if m:
        idx = rng.integers(0, len(real_theta), size=m)
        theta[:m] = real_theta[idx] + rng.normal(size=(m, 5)) * [k_len, k_len, 0.3, 0.2 * k_len, 0.5]
        sa[:m] = real_sa[idx] + rng.normal(size=(m, 4)) * [k_len, k_len, 0.5 * k_speed, 0.5 * k_speed]
    r = k - m
    sa[m:, 0] = rng.uniform(-hx, hx, r)
    sa[m:, 1] = rng.uniform(-hy, hy, r)
    speed = rng.uniform(0, cfg.attacker.v_max, r)
    head = rng.uniform(-np.pi, np.pi, r)
    sa[m:, 2] = speed * np.cos(head)
    sa[m:, 3] = speed * np.sin(head)
    along = rng.uniform(0.0, 1.0, r)  # p_c between the protected disk and the attacker, scattered
    theta[m:, 0:2] = along[:, None] * sa[m:, 0:2] + rng.normal(size=(r, 2)) * (2.0 * k_len)
    theta[m:, 2] = rng.uniform(-np.pi, np.pi, r)
    theta[m:, 3] = rng.uniform(f.zeta_min, f.zeta_max, r)
    theta[m:, 4] = rng.uniform(-f.beta_max, f.beta_max, r)
    theta = project_theta(theta, f.zeta_min, f.zeta_max, f.beta_max)
    sa[:, 2:] = saturate(sa[:, 2:], cfg.attacker.v_max)  # speeds within the attacker's top speed
    return theta, sa


def mirror_samples(theta: np.ndarray, s_a: np.ndarray, theta_dot: np.ndarray, mirror_x: np.ndarray,
                   mirror_y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Actor samples ``theta [B, 5]``, ``s_a [B, 4]``, ``theta_dot [B, 5]`` mirrored about the y axis
    (``x -> -x``) where ``mirror_x [B]`` and about the x axis where ``mirror_y``.

    A mirror maps the arc ``F(theta, n)`` onto the arc with the mirrored centroid and direction (``phi ->
    pi - phi`` for ``x -> -x``, ``-phi`` for ``y -> -y``), the same spacing and opening, the slots in reverse
    order; the cost of the expert (slot sets, bearings, distances, per-axis rate bounds), the attacker
    (eq. 1, protected disk at the origin) and the field are symmetric, so the mirrored rates solve the
    mirrored problem: ``p_c'`` mirrored, ``phi' -> -phi'`` for either mirror, ``zeta'`` and ``beta'`` kept.
    """
    sx = np.where(mirror_x, -1.0, 1.0)
    sy = np.where(mirror_y, -1.0, 1.0)
    th = theta.copy()
    th[:, 0] *= sx
    th[:, 1] *= sy
    phi = np.where(mirror_x, np.pi - th[:, 2], th[:, 2])
    phi = np.where(mirror_y, -phi, phi)
    th[:, 2] = wrap_angle(phi)
    sa = s_a * np.stack([sx, sy, sx, sy], axis=-1)
    td = theta_dot * np.stack([sx, sy, sx * sy, np.ones_like(sx), np.ones_like(sx)], axis=-1)
    return th, sa, td


class Group:
    """One training group: a scenario and team size with its own episodes, teacher and online model.

    With ``train.teacher: expert`` the teacher is the PSO expert predicting with the group's online model
    (the paper); with another registered policy name that policy teaches (:func:`make_teacher`), there is
    no expert (:attr:`expert` is ``None``), and the online model still learns the attacker from the stream
    (its numbers are exported as before; no policy of the run uses them)."""

    def __init__(self, cfg: Config, label: str, n: int, episodes: int, episode_seed: int,
                 rng: np.random.Generator, guess_fn: Callable[[np.ndarray, np.ndarray], np.ndarray],
                 drive_fn: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> None:
        t = cfg.train
        self.cfg = cfg
        self.label = label
        self.n = n
        self.episodes = episodes
        self.episode_seed = episode_seed
        self.true_params = AttackerParams.from_config(cfg.attacker)
        init = nets.perturbed_params(self.true_params, t.model_init_error, rng)
        self.model = nets.StructuredModel.from_config(cfg.attacker, cfg.world.dt, init=init)
        self.model_opt = nets.model_optimizer(self.model, lr=t.lr_model)
        self.expert: ExpertPolicy | None = None
        """The PSO expert (``train.teacher: expert``), else ``None``."""
        self.teacher: Policy
        """The policy whose rates label every step (and drive the episodes the actor does not)."""
        if t.teacher == "expert":
            self.expert = ExpertPolicy(cfg, model=self.model.to_analytic(), guess_fn=guess_fn)
            self.teacher = self.expert
        else:
            self.teacher = make_teacher(cfg, n, episodes, rng)
        self.policy: Policy = self.teacher
        """The executed policy: the teacher, or (``train.actor_drives``) the teacher with some slots driven
        by the actor (``drive_fn``)."""
        if t.actor_drives and drive_fn is not None:
            self.policy = ActorDrivenTeacher(self.teacher, drive_fn, driven_slots(episodes, t.actor_drives))
        self.model_buf: ReplayBuffer = model_buffer(t.buffer_capacity)
        self.state = initial_state(cfg, n, episode_rngs(episode_seed, episodes))
        if self.expert is not None:
            self.expert.reset(episodes, n, rng)
        self.attacker = make_strategy(cfg)
        """The attacker's strategy (eq. 1 unless the group's configuration names another); a stateful
        one's memory is not in the checkpoint: after a resume it restarts with the running episodes (so
        does the memory of a stateful non-PSO teacher)."""
        self.attacker.begin(episodes, n)
        self.attacker.restart(np.arange(episodes), attacker_rngs(episode_seed, episodes))

    def expert_uses_model(self) -> None:
        """The expert predicts the attacker with the model's current numbers (no expert: nothing)."""
        if self.expert is not None:
            self.expert.set_model(self.model.to_analytic())

    def state_dict(self) -> dict[str, Any]:
        return {
            "model": self.model.state_dict(),
            "model_opt": self.model_opt.state_dict(),
            "model_buf": self.model_buf.state_dict(),
            "state": {f.name: getattr(self.state, f.name) for f in dataclasses.fields(self.state)},
            "expert_memory": None if self.expert is None else (self.expert.memory, self.expert.valid),
        }

    def load_state_dict(self, blob: dict[str, Any]) -> None:
        self.model.load_state_dict(blob["model"])
        self.model_opt.load_state_dict(blob["model_opt"])
        self.model_buf = ReplayBuffer.from_state_dict(blob["model_buf"])
        self.state = State(**blob["state"])
        if self.expert is not None:
            self.expert.memory, self.expert.valid = blob["expert_memory"]
        self.expert_uses_model()


def store_samples(group: Group, actor_buf: ReplayBuffer, prev: State, new: State,
                  theta_dot: np.ndarray | None, active: np.ndarray, nearest: np.ndarray | None) -> None:
    """The samples of one step ``prev -> new`` of ``group``: model samples ``(s_a, s_d nearest, s_a next)``
    of the ``active`` episodes into the group's buffer (not when a wall held the attacker), and the labels
    ``theta_dot [active, n, 5]`` with each defender's ``(theta_i, s_a)`` into ``actor_buf`` (none when
    ``theta_dot`` is None)."""
    if active.size == 0 or nearest is None:
        return
    s_a = np.concatenate([prev.attacker_pos[active], prev.attacker_vel[active]], axis=-1)
    s_a_next = np.concatenate([new.attacker_pos[active], new.attacker_vel[active]], axis=-1)
    near = nearest[:, None, None]
    s_d = np.concatenate(
        [np.take_along_axis(prev.defender_pos[active], near, axis=1)[:, 0],
         np.take_along_axis(prev.defender_vel[active], near, axis=1)[:, 0]],
        axis=-1,
    )
    keep = np.ones(active.size, dtype=bool)
    w = group.cfg.world
    if w.walls:  # a wall holds the attacker: eq. 1 does not describe that transition
        lim = np.array([w.field_x / 2, w.field_y / 2]) - 1e-6 * w.r_cap
        keep = np.all(np.abs(s_a_next[:, :2]) < lim, axis=-1)
    if keep.any():
        group.model_buf.add(s_a=s_a[keep], s_d=s_d[keep], s_a_next=s_a_next[keep])
    if theta_dot is not None:
        n = prev.n
        extra = {"n": np.full(active.size * n, float(n))} if "n" in actor_buf.fields else {}
        actor_buf.add(
            theta=prev.theta[active].reshape(-1, 5),
            s_a=np.repeat(s_a, n, axis=0),
            theta_dot=theta_dot.reshape(-1, 5),
            **extra,
        )
