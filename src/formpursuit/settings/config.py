"""Typed, validated configuration (Table I of the paper plus the values it leaves open).

YAML is parsed into frozen dataclasses at the edge.  An unknown key, a wrong type or an impossible value
raises :class:`ConfigError` naming the dotted key (``attacker.u_max``), so a typo never silently falls back
to a default.  Layers apply in order: base file (``config/paper.yaml``), scenario file, ``--set`` overrides.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from enum import Enum, StrEnum
from pathlib import Path
from typing import Any, TypeVar, get_type_hints

import yaml


class ConfigError(ValueError):
    """A configuration file or override is invalid; the message names the offending key."""


class ActorInput(StrEnum):
    """How the actor network sees ``(theta, s_a)``."""

    RAW = "raw"
    PHI_SINCOS = "phi_sincos"
    PHI_SINCOS_N = "phi_sincos_n"


class AttackerFilter(StrEnum):
    """What the simulated attacker's own collision filter keeps it from (docs/bodies.md)."""

    OFF = "off"
    WALLS = "walls"
    BODIES = "bodies"


class CaptureModel(StrEnum):
    """How the expert's capture-angle term models one defender's interception cone (docs/paper.md #6)."""

    SPEED_RATIO = "speed_ratio"
    CAPTURE_DISK = "capture_disk"


@dataclass(frozen=True)
class WorldConfig:
    dt: float
    """Simulation and decision step [s]."""
    timeout_s: float
    """Episode length after which the attacker counts as not captured [s]."""
    field_x: float
    """Field width along x [m]; the protected disk sits at its centre."""
    field_y: float
    """Field height along y [m]."""
    walls: bool
    """If true, neither side can leave the field (the ``arena`` scenario)."""
    rho_p: float
    """Protected-disk radius [m]."""
    r_cap: float
    """Capture distance [m]."""
    r_com: float
    """Communication range [m]: defenders closer than this are neighbours."""

    def validate(self) -> None:
        _positive("world", self, ("dt", "timeout_s", "field_x", "field_y", "rho_p", "r_cap", "r_com"))
        if self.dt > 1.0:
            raise ConfigError(f"world.dt: {self.dt} s is not a control step (must be <= 1 s)")
        if 2 * self.rho_p >= min(self.field_x, self.field_y):
            raise ConfigError("world.rho_p: the protected disk does not fit in the field")

    @property
    def max_steps(self) -> int:
        return math.ceil(self.timeout_s / self.dt - 1e-9)


@dataclass(frozen=True)
class DefenderConfig:
    u_max: float
    """Input bound [m/s^2]."""
    drag: float
    """Drag coefficient C_d [1/s]."""
    k_p: float
    """Position gain of the tracking law [1/s]."""
    spawn_r_min: float
    """Inner radius of the spawn annulus around p_p [m]."""
    spawn_r_max: float
    """Outer radius of the spawn annulus around p_p [m]."""

    @property
    def v_max(self) -> float:
        """Top speed u_max / C_d [m/s]."""
        return self.u_max / self.drag

    def validate(self) -> None:
        _positive("defender", self, ("u_max", "drag", "k_p", "spawn_r_min", "spawn_r_max"))
        if self.spawn_r_min > self.spawn_r_max:
            raise ConfigError("defender.spawn_r_min: must not exceed defender.spawn_r_max")


MAX_BODY_RADIUS_FIELDS = 0.1
"""A body radius above this fraction of the field's smaller side is refused as absurd."""


@dataclass(frozen=True)
class BodiesConfig:
    """The robots' bodies (docs/bodies.md): discs of these radii.  Zero radii are the paper's points."""

    defender_radius: float
    """Radius of a defender's body [m] (0: a point)."""
    attacker_radius: float
    """Radius of the attacker's body [m] (0: a point)."""
    margin: float
    """Clearance [m] kept beyond contact: between spawned bodies, and by the collision filter."""
    footprint: tuple[tuple[float, float], ...] = ()
    """A defender's footprint polygon in its own frame (x forward) [m], where one is known: reported and
    drawn; the filter and the contact checks use the disc of ``defender_radius``, which must contain it."""

    @property
    def any(self) -> bool:
        """Whether any robot has a body (radius > 0)."""
        return self.defender_radius > 0 or self.attacker_radius > 0

    def validate(self) -> None:
        _non_negative("bodies", self, ("defender_radius", "attacker_radius", "margin"))
        for i, corner in enumerate(self.footprint):
            if not all(math.isfinite(c) for c in corner):
                raise ConfigError(f"bodies.footprint[{i}]: must be finite, got {list(corner)}")
            if math.hypot(*corner) > self.defender_radius + 1e-9:
                raise ConfigError(f"bodies.footprint[{i}]: {list(corner)} lies outside the disc of "
                                  f"bodies.defender_radius = {self.defender_radius} m")
        if self.footprint and len(self.footprint) < 3:
            raise ConfigError("bodies.footprint: a polygon needs at least 3 corners (or none)")


@dataclass(frozen=True)
class DefenceConfig:
    """The defence's own rules on top of the paper's formation (:mod:`formpursuit.world.defence`, the one
    defender step that applies them in the simulator and on every robot)."""

    last_line_s: float
    """Horizon of the last line [s] (:mod:`formpursuit.world.intercept`): once the attacker's straight run
    would reach the disk within it, one defender leaves its slot to meet the run; 0 switches it off (the
    paper's defence, slots only)."""

    filter: bool
    """The collision filter (:mod:`formpursuit.world.bodies`): each body's command is changed as little as
    possible so that no two bodies and no body and wall meet.  It acts only where there are bodies."""
    barrier_rate: float
    """The filter's barrier rate ``gamma`` [1/s]: how fast a gap may close, relative to its size (below the
    drag of every body)."""
    sense_range: float
    """Bodies within this range [m] of a robot (centre to centre) enter its filter."""
    attacker_filter: AttackerFilter
    """What the simulated attacker's own filter keeps it from: ``walls`` (it stays inside the arena; a
    defender it cannot touch anyway, as a capture, at contact plus a margin, comes first), ``bodies``
    (also every defender's body, at contact: an attacker that dodges, a different game) or ``off``."""
    unicycle_lead: float
    """How far ahead of its axle a unicycle robot is filtered [m] (the point that moves as its planar
    velocity; the robot's safety layer)."""

    def validate(self) -> None:
        _non_negative("defence", self, ("last_line_s",))
        _positive("defence", self, ("barrier_rate", "sense_range", "unicycle_lead"))


@dataclass(frozen=True)
class AttackerConfig:
    u_max: float
    """Input bound [m/s^2]."""
    drag: float
    """Drag coefficient C_a [1/s]."""
    k_ap: float
    """Pull toward the protected area [m/s^2] (eq. 1)."""
    k_ad: float
    """Avoidance gain (eq. 1)."""
    r_safe: float
    """Safe distance r_ad^safe [m]."""
    r_avo: float
    """Distance at which avoidance starts, r_ad^avo [m]."""
    spawn_margin: float
    """Width of the spawn band inside the field's edge [m]."""
    strategy: str = "eq1"
    """The attacker's strategy (docs/attackers.md): a registered name (``eq1``, the paper's, by default), a
    ``module:Class`` or a ``path/to/file.py:Class`` of the user's.  Resolved and checked by
    :func:`formpursuit.attackers.registry.make_strategy`."""
    params: dict[str, Any] = dataclasses.field(default_factory=dict, hash=False)
    """The strategy's own parameters (names and meanings: its documentation).  A layer that sets
    ``strategy`` without ``params`` starts from none; ``--set attacker.params.NAME=VALUE`` adds one."""

    @property
    def v_max(self) -> float:
        """Top speed u_max / C_a [m/s]."""
        return self.u_max / self.drag

    def validate(self) -> None:
        _positive("attacker", self, ("u_max", "drag", "r_safe", "r_avo", "spawn_margin"))
        _non_negative("attacker", self, ("k_ap", "k_ad"))
        if self.r_avo <= self.r_safe:
            raise ConfigError("attacker.r_avo: must exceed attacker.r_safe")
        if not self.strategy.strip():
            raise ConfigError("attacker.strategy: must name a strategy (eq1 is the paper's)")


@dataclass(frozen=True)
class FormationConfig:
    zeta_min: float
    """Smallest spacing of neighbouring slots [m]."""
    zeta_max: float
    """Largest spacing [m]."""
    beta_max: float
    """Bound on |beta| [rad]."""
    zeta_init: float
    """Initial spacing estimate [m]."""
    init_noise: tuple[float, float, float, float, float]
    """Std of each defender's initial estimate of [p_cx, p_cy, phi, zeta, beta]."""

    def validate(self) -> None:
        _positive("formation", self, ("zeta_min", "zeta_max", "beta_max", "zeta_init"))
        if self.zeta_min > self.zeta_max:
            raise ConfigError("formation.zeta_min: must not exceed formation.zeta_max")
        if not self.zeta_min <= self.zeta_init <= self.zeta_max:
            raise ConfigError("formation.zeta_init: must lie in [zeta_min, zeta_max]")
        if any(s < 0 or not math.isfinite(s) for s in self.init_noise):
            raise ConfigError("formation.init_noise: every std must be finite and >= 0")


@dataclass(frozen=True)
class RatesConfig:
    v_c_max: float
    """Per-axis bound on p_c' [m/s]."""
    phi_rate_max: float
    """Bound on |phi'| [rad/s]."""
    zeta_rate_max: float
    """Bound on |zeta'| [m/s]."""
    beta_rate_max: float
    """Bound on |beta'| [rad/s]."""

    def validate(self) -> None:
        _positive("rates", self, ("v_c_max", "phi_rate_max", "zeta_rate_max", "beta_rate_max"))

    @property
    def a_max(self) -> tuple[float, float, float, float, float]:
        """Upper bound of one shape-rate action [p_cx', p_cy', phi', zeta', beta']."""
        return (self.v_c_max, self.v_c_max, self.phi_rate_max, self.zeta_rate_max, self.beta_rate_max)


@dataclass(frozen=True)
class NegotiationConfig:
    c_neg: float
    """Consensus gain of eq. 3 [1/s]."""

    def validate(self) -> None:
        _non_negative("negotiation", self, ("c_neg",))


@dataclass(frozen=True)
class ExpertConfig:
    n_p: int
    """Prediction steps N_p."""
    n_c: int
    """Control steps N_c (the last rate is held afterwards)."""
    particles: int
    iterations: int
    c1: float
    c2: float
    inertia: float
    init_velocity_frac: float
    init_sigma_frac: float
    capture_model: CaptureModel
    k_cap: float
    k_pro: float
    k_dis: float
    k_ali: float
    k_ene: float
    step_s: float
    """Length of one prediction step [s]; 0: the decision period ``world.dt`` (the paper).  A world whose
    control runs faster, in its own time unit, than the one the expert was tuned in keeps the tuned
    horizon with this (see ``config/lab.yaml``)."""

    def prediction_step(self, dt: float) -> float:
        """The prediction step [s] for decision period ``dt``."""
        return self.step_s if self.step_s > 0 else dt

    def validate(self) -> None:
        for key in ("n_p", "n_c", "particles"):
            if getattr(self, key) < 1:
                raise ConfigError(f"expert.{key}: must be >= 1")
        if self.iterations < 0:
            raise ConfigError("expert.iterations: must be >= 0")
        if self.n_c > self.n_p:
            raise ConfigError("expert.n_c: must not exceed expert.n_p")
        _non_negative(
            "expert",
            self,
            ("c1", "c2", "inertia", "init_velocity_frac", "init_sigma_frac", "k_cap", "k_pro", "k_dis",
             "k_ali", "k_ene", "step_s"),
        )


@dataclass(frozen=True)
class ResilienceConfig:
    """Faults and their defence in the batched simulator (docs/security.md); the defaults are an honest
    team of the paper."""

    trim_f: int
    """W-MSR ``F`` of eq. 3: per component the ``F`` largest and ``F`` smallest neighbour values are left
    out (0: eq. 3)."""
    rogue: int
    """Index of a defender that broadcasts adversarial estimates and drives by them (-1: none)."""
    dropout: int
    """Index of a defender that dies (stops, falls silent) at ``dropout_time_s`` (-1: none)."""
    dropout_time_s: float
    """When it dies [s]."""
    reform: bool
    """Whether the others re-form with ``n - 1`` slots once it was silent for ``membership_timeout_s``."""
    membership_timeout_s: float
    """Silence after which a defender leaves the team [s]."""

    @property
    def active(self) -> bool:
        return self.trim_f > 0 or self.rogue >= 0 or self.dropout >= 0

    def validate(self) -> None:
        if self.trim_f < 0:
            raise ConfigError("resilience.trim_f: must be >= 0")
        if self.rogue < -1 or self.dropout < -1:
            raise ConfigError("resilience.rogue/dropout: a defender index or -1")
        if self.rogue >= 0 and self.rogue == self.dropout:
            raise ConfigError("resilience.rogue: the rogue and the dropout must be different defenders")
        if not (math.isfinite(self.dropout_time_s) and self.dropout_time_s >= 0):
            raise ConfigError("resilience.dropout_time_s: must be finite and >= 0")
        if not (math.isfinite(self.membership_timeout_s) and self.membership_timeout_s >= 0):
            raise ConfigError("resilience.membership_timeout_s: must be finite and >= 0")


@dataclass(frozen=True)
class TrainConfig:
    defenders: int
    """Team size during training."""
    parallel_episodes: int
    """Episodes stepped together; a finished one restarts at once."""
    steps: int
    """Execution steps of the whole batch."""
    train_every: int
    """Execution steps between training rounds."""
    minibatch: int
    """Mini-batch of the model network (and of the actor unless ``actor_minibatch`` is set)."""
    actor_minibatch: int
    """Mini-batch of the actor (0: ``minibatch``)."""
    model_updates: int
    """Gradient steps of the model network per round."""
    actor_updates: int
    """Gradient steps of the actor per round."""
    lr_model: float
    lr_actor: float
    model_init_error: float
    """Relative error of the model's initial 4 numbers (uniform in +-this)."""
    buffer_capacity: int
    augment: int
    """Virtual (theta, s_a) problems solved by PSO per round."""
    checkpoint_every: int
    fc_compare: bool
    """Also train a fully connected model on the same data, for the Fig. 4a comparison."""
    actor_input: ActorInput
    """The actor's input: the paper's raw 9 numbers, phi as (cos, sin) (10 numbers, no jump at +-pi), or
    that plus the team size ``n`` (``phi_sincos_n``, 11 numbers)."""
    actor_hidden: tuple[int, ...]
    """Widths of the actor's hidden layers (the paper: two of 18)."""
    teacher: str
    """The policy the actor imitates: ``expert`` (the PSO expert predicting with the online model, the
    paper) or any registered policy name that returns shape rates (``schedule``...), which then drives the
    training episodes and labels every step."""
    validate_every: int
    """Execution steps between validations of the actor (0: none); ``actor.npz`` keeps the best one."""
    validate_episodes: int
    """Episodes of each validation part (their own seed stream, disjoint from training's and evaluation's)."""
    validate_scenarios: tuple[str, ...]
    """Scenarios the actor is validated on, each with ``defenders`` (empty: the run's configuration)."""
    validate_defenders: tuple[int, ...]
    """Further team sizes validated on the first validation scenario; the score is the mean over parts."""
    scenarios: tuple[str, ...]
    """Attackers trained against: the batch is split into one group per (scenario, team size), each with
    its own expert and online model, all feeding one actor (empty: the run's configuration)."""
    team_sizes: tuple[int, ...]
    """Team sizes of the training groups (empty: ``defenders``)."""
    actor_ema: float
    """Decay per actor update of an exponential moving average of the actor's weights; when > 0 the average
    is what is validated and exported (0: the latest weights)."""
    lr_actor_final: float
    """The actor's learning rate decays linearly to ``lr_actor * lr_actor_final`` at ``steps``
    (1: constant)."""
    actor_drives: float
    """Fraction of each group's episode slots driven by the actor's own rates (PSO still labels every
    step, DAgger-style), so the actor meets the states it leads to; 0: the expert drives (the paper)."""
    mirror_augment: bool
    """Each actor mini-batch sample is mirrored about the x axis, the y axis, both or neither (at random):
    the expert's problem is symmetric under each mirror (:func:`formpursuit.learn.collect.mirror_samples`)."""
    validate_select: str
    """How the validation parts make the score that picks ``actor.npz``: ``mean`` or ``min`` success."""
    validate_select_parts: tuple[str, ...]
    """Labels (``<scenario>_n<size>``) of the parts in that score (empty: every part)."""

    def validation_labels(self) -> list[str]:
        """Labels of the validation parts, in order: every ``validate_scenarios`` with ``defenders``, then
        the first one with each of ``validate_defenders`` (``run`` when no scenario is listed)."""
        names = list(self.validate_scenarios) or ["run"]
        labels = [f"{name}_n{self.defenders}" for name in names]
        return labels + [f"{names[0]}_n{k}" for k in self.validate_defenders if k != self.defenders]

    def validate(self) -> None:
        for key in ("defenders", "parallel_episodes", "steps", "train_every", "minibatch", "buffer_capacity",
                    "checkpoint_every"):
            if getattr(self, key) < 1:
                raise ConfigError(f"train.{key}: must be >= 1")
        for key in ("model_updates", "actor_updates", "augment", "validate_every", "actor_minibatch"):
            if getattr(self, key) < 0:
                raise ConfigError(f"train.{key}: must be >= 0")
        _positive("train", self, ("lr_model", "lr_actor"))
        if self.validate_every and self.validate_episodes < 1:
            raise ConfigError("train.validate_episodes: must be >= 1 when train.validate_every > 0")
        if not 0 <= self.model_init_error < 1:
            raise ConfigError("train.model_init_error: must be in [0, 1)")
        if not (math.isfinite(self.actor_ema) and 0 <= self.actor_ema < 1):
            raise ConfigError("train.actor_ema: must be in [0, 1)")
        if not (math.isfinite(self.lr_actor_final) and 0 < self.lr_actor_final <= 1):
            raise ConfigError("train.lr_actor_final: must be in (0, 1]")
        if not (math.isfinite(self.actor_drives) and 0 <= self.actor_drives <= 1):
            raise ConfigError("train.actor_drives: must be in [0, 1]")
        if not self.teacher:
            raise ConfigError("train.teacher: must name a policy ('expert' or a registered policy)")
        if self.teacher != "expert" and self.augment:
            raise ConfigError(
                f"train.augment: {self.augment} virtual problems need the PSO expert to solve them; with "
                f"train.teacher {self.teacher!r} set train.augment=0 (the teacher labels the states its "
                "episodes and the actor's reach, not virtual ones)"
            )
        if self.validate_select not in ("mean", "min"):
            raise ConfigError(f"train.validate_select: {self.validate_select!r} is neither 'mean' nor 'min'")
        labels = self.validation_labels()
        for label in self.validate_select_parts:
            if label not in labels:
                raise ConfigError(f"train.validate_select_parts: no validation part {label!r} "
                                  f"(parts: {', '.join(labels)})")
        known = scenario_names()
        for key in ("scenarios", "validate_scenarios"):
            names = getattr(self, key)
            for name in names:
                if name not in known:
                    raise ConfigError(f"train.{key}: unknown scenario {name!r} (known: {', '.join(known)})")
            if len(set(names)) != len(names):
                raise ConfigError(f"train.{key}: a scenario is listed twice")
        if not self.actor_hidden or any(k < 1 for k in self.actor_hidden):
            raise ConfigError("train.actor_hidden: give at least one hidden layer, each of width >= 1")
        for key in ("team_sizes", "validate_defenders"):
            sizes = getattr(self, key)
            if any(k < 1 for k in sizes):
                raise ConfigError(f"train.{key}: every team size must be >= 1")
            if len(set(sizes)) != len(sizes):
                raise ConfigError(f"train.{key}: a team size is listed twice")
        groups = max(1, len(self.scenarios)) * max(1, len(self.team_sizes))
        if self.parallel_episodes < groups:
            raise ConfigError(f"train.parallel_episodes: {self.parallel_episodes} cannot fill {groups} "
                              "training groups (train.scenarios x train.team_sizes)")


@dataclass(frozen=True)
class Config:
    world: WorldConfig
    defender: DefenderConfig
    defence: DefenceConfig
    bodies: BodiesConfig
    attacker: AttackerConfig
    formation: FormationConfig
    rates: RatesConfig
    negotiation: NegotiationConfig
    expert: ExpertConfig
    train: TrainConfig
    resilience: ResilienceConfig

    def validate(self) -> None:
        for f in fields(self):
            getattr(self, f.name).validate()
        if self.defender.u_max >= self.attacker.u_max:
            raise ConfigError(
                f"defender.u_max: {self.defender.u_max} must be below attacker.u_max = {self.attacker.u_max} "
                "(the paper assumes u_d_max < u_a_max)"
            )
        if self.defender.v_max >= self.attacker.v_max:
            raise ConfigError(
                f"defender.drag: defender top speed {self.defender.v_max:.3g} m/s must be below the "
                f"attacker's {self.attacker.v_max:.3g} m/s (the paper assumes C_d > C_a)"
            )
        self._validate_bodies()
        half = min(self.world.field_x, self.world.field_y) / 2
        if self.defender.spawn_r_max >= half:
            raise ConfigError("defender.spawn_r_max: the spawn annulus does not fit in the field")
        if self.attacker.spawn_margin >= half - self.world.rho_p:
            raise ConfigError("attacker.spawn_margin: the spawn band reaches the protected disk")

    @property
    def max_body_radius(self) -> float:
        """The largest body radius [m] this world takes (:data:`MAX_BODY_RADIUS_FIELDS` of the field's
        smaller side); more is absurd."""
        return MAX_BODY_RADIUS_FIELDS * min(self.world.field_x, self.world.field_y)

    def _validate_bodies(self) -> None:
        b, w = self.bodies, self.world
        for role in ("defender", "attacker"):
            radius = getattr(b, f"{role}_radius")
            if radius > self.max_body_radius:
                raise ConfigError(f"bodies.{role}_radius: {radius} m is absurd for a {w.field_x} m x "
                                  f"{w.field_y} m field (at most {MAX_BODY_RADIUS_FIELDS:g} x its smaller "
                                  "side)")
        contact = b.defender_radius + b.attacker_radius
        if w.r_cap < contact:
            raise ConfigError(f"world.r_cap: {w.r_cap} m is less than the two bodies' radii "
                              f"({contact:.6g} m): a capture would be a collision (a capture is contact "
                              "plus a margin, docs/bodies.md)")
        slowest = min(self.defender.drag, self.attacker.drag)
        if b.any and self.defence.filter and self.defence.barrier_rate >= slowest:
            raise ConfigError(f"defence.barrier_rate: {self.defence.barrier_rate} 1/s must be below the drag "
                              f"of every body ({slowest:g} 1/s): the filter's two rates add up to the drag "
                              "(docs/bodies.md)")
        if b.any and self.defence.filter:
            self._validate_sensing()
        if w.walls and b.attacker_radius + b.margin >= self.attacker.spawn_margin:
            raise ConfigError("attacker.spawn_margin: the attacker's body (bodies.attacker_radius + "
                              "bodies.margin) does not fit in its spawn band inside the walls")

    def _validate_sensing(self) -> None:
        """The filter's barrier holds only for bodies that enter its range where it can still act: a pair
        closing at full speed at the edge of ``sense_range`` S must start inside the safe set,
        ``gamma (S^2 - D^2) >= 2 S (v_i + v_j)``, and a wall ``gamma S >= v_max`` (docs/bodies.md)."""
        b, fd = self.bodies, self.defence
        gamma, sense = fd.barrier_rate, fd.sense_range
        v_d, v_a = self.defender.v_max, self.attacker.v_max
        pairs = [("two defenders", 2 * b.defender_radius + b.margin, 2 * v_d)]
        if fd.attacker_filter == AttackerFilter.BODIES:
            pairs.append(("the attacker and a defender", b.attacker_radius + b.defender_radius, v_a + v_d))
        for what, dist, closing in pairs:
            if gamma * (sense * sense - dist * dist) < 2 * sense * closing:
                raise ConfigError(f"defence.sense_range: {sense:g} m is too short for {what} (kept "
                                  f"{dist:.3g} m apart, closing at up to {closing:.3g} m/s) to brake in time "
                                  f"at defence.barrier_rate {gamma:g} 1/s: need barrier_rate (S^2 - D^2) >= "
                                  "2 S (v_i + v_j) (docs/bodies.md)")
        if self.world.walls and gamma * sense < max(v_d, v_a):
            raise ConfigError(f"defence.sense_range: {sense:g} m is too short to brake for a wall at "
                              f"defence.barrier_rate {gamma:g} 1/s (need barrier_rate x sense_range >= the "
                              "top speed)")

    def robot_settings_problems(self, rate_hz: float, v_max: float) -> list[str]:
        """Where a defender robot's own settings disagree with this configuration (empty: none).

        The robot ticks at ``rate_hz`` and integrates its estimate over ``1 / rate_hz``, which must be the
        decision period ``world.dt`` the policies and the batched simulator use; it clamps its speed at
        ``v_max``, which must be the team's top speed ``defender.v_max`` (the formation is planned at that
        speed: a slower robot falls behind its slot, a faster one drives beyond what the team assumes).
        """
        problems = []
        if not math.isclose(rate_hz * self.world.dt, 1.0, rel_tol=1e-6):
            problems.append(f"tick rate {rate_hz:g} Hz but world.dt = {self.world.dt:.6g} s "
                            f"({1.0 / self.world.dt:.6g} Hz)")
        if not math.isclose(v_max, self.defender.v_max, rel_tol=1e-6):
            problems.append(f"speed limit {v_max:g} m/s but the team's top speed defender.v_max = "
                            f"{self.defender.v_max:.6g} m/s (defender.u_max / defender.drag)")
        return problems

    def to_dict(self) -> dict[str, Any]:
        """The fully resolved configuration as plain YAML/JSON data."""
        return _to_plain(dataclasses.asdict(self))

    def replace(self, **overrides: str) -> Config:
        """A copy with dotted-key overrides applied (``replace(**{"attacker.k_ap": "8"})``)."""
        data = self.to_dict()
        apply_overrides(data, [f"{k}={v}" for k, v in overrides.items()])
        return from_dict(data)


def _to_plain(value: Any) -> Any:
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, dict):
        return {k: _to_plain(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [_to_plain(v) for v in value]
    return value


def _positive(section: str, obj: object, keys: Iterable[str]) -> None:
    for key in keys:
        value = getattr(obj, key)
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{section}.{key}: must be a finite number > 0, got {value!r}")


def _non_negative(section: str, obj: object, keys: Iterable[str]) -> None:
    for key in keys:
        value = getattr(obj, key)
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"{section}.{key}: must be a finite number >= 0, got {value!r}")


T = TypeVar("T")


def _coerce(key: str, hint: Any, value: Any) -> Any:
    """Check ``value`` against a field's type hint; ints are accepted where floats are expected."""
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: expected true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key}: expected an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{key}: expected a number, got {value!r}")
        return float(value)
    if isinstance(hint, type) and issubclass(hint, Enum):
        if isinstance(value, bool):  # YAML reads a bare off / on as false / true
            value = {False: "off", True: "on"}[value]
        try:
            return hint(value)
        except ValueError:
            choices = ", ".join(str(m.value) for m in hint)
            raise ConfigError(f"{key}: expected one of {choices}, got {value!r}") from None
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key}: expected a string, got {value!r}")
        return value
    origin = getattr(hint, "__origin__", None)
    if origin is dict:
        return _coerce_params(key, value)
    if origin is tuple and len(hint.__args__) == 2 and hint.__args__[1] is Ellipsis:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{key}: expected a list, got {value!r}")
        return tuple(_coerce(f"{key}[{i}]", hint.__args__[0], v) for i, v in enumerate(value))
    if origin is tuple:
        args = hint.__args__
        if not isinstance(value, list | tuple) or len(value) != len(args):
            raise ConfigError(f"{key}: expected a list of {len(args)} numbers, got {value!r}")
        return tuple(_coerce(f"{key}[{i}]", a, v) for i, (a, v) in enumerate(zip(args, value, strict=True)))
    raise TypeError(f"unsupported config type {hint!r} for {key}")  # a bug in this module, not user input


def _coerce_params(key: str, value: Any) -> dict[str, Any]:
    """An open mapping of named parameters (``attacker.params``): string names, each a number, a boolean, a
    string or a list of numbers (what a YAML file or ``--set`` can state plainly)."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{key}: expected a mapping of parameter names to values, got {value!r}")
    out: dict[str, Any] = {}
    for name, v in value.items():
        if not isinstance(name, str) or not name.isidentifier():
            raise ConfigError(f"{key}: parameter name {name!r} is not an identifier")
        scalar = isinstance(v, bool | int | float | str)
        numbers = isinstance(v, list | tuple) and all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in v)
        if not (scalar or numbers):
            raise ConfigError(f"{key}.{name}: expected a number, a boolean, a string or a list of numbers, "
                              f"got {v!r}")
        if isinstance(v, float) and not math.isfinite(v):
            raise ConfigError(f"{key}.{name}: must be finite, got {v!r}")
        out[name] = list(v) if isinstance(v, list | tuple) else v
    return out


OPEN_MAPPINGS = ("attacker.params",)
"""Keys whose value is a mapping of names the base file cannot list (a strategy's own parameters): a layer
replaces the whole mapping, ``--set key.NAME=VALUE`` adds or changes one name."""


def _build(cls: type[T], data: Any, prefix: str) -> T:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{prefix}: expected a mapping, got {type(data).__name__}")
    hints = get_type_hints(cls)
    names = [f.name for f in fields(cls)]  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"{prefix}.{unknown[0]}: unknown key (known: {', '.join(names)})")
    missing = [n for n in names if n not in data]
    if missing:
        raise ConfigError(f"{prefix}.{missing[0]}: missing")
    kwargs = {}
    for name in names:
        key = f"{prefix}.{name}" if prefix else name
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            kwargs[name] = _build(hint, data[name], key)  # type: ignore[arg-type]
        else:
            kwargs[name] = _coerce(key, hint, data[name])
    return cls(**kwargs)


def from_dict(data: Mapping[str, Any]) -> Config:
    """Build and validate a :class:`Config` from nested plain data."""
    hints = get_type_hints(Config)
    names = [f.name for f in fields(Config)]
    if not isinstance(data, Mapping):
        raise ConfigError("configuration: expected a mapping at the top level")
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown section (known: {', '.join(names)})")
    missing = [n for n in names if n not in data]
    if missing:
        raise ConfigError(f"{missing[0]}: missing section")
    cfg = Config(**{n: _build(hints[n], data[n], n) for n in names})
    cfg.validate()
    return cfg


MOVED_KEYS = {"defender.last_line_s": "defence.last_line_s"}
"""Keys an earlier version had elsewhere: a file or ``--set`` that names the old key is told the new one
(stored configurations, read by :func:`from_stored`, are moved for it)."""


def _merge(base: dict[str, Any], override: Mapping[str, Any], where: str, prefix: str = "") -> None:
    """Deep-merge ``override`` into ``base``; keys absent from ``base`` are errors (no silent typos)."""
    if prefix == "attacker" and "strategy" in override and "params" not in override and "params" in base:
        base["params"] = {}  # a strategy's parameters belong to the layer that names it
    for key, value in override.items():
        dotted = f"{prefix}.{key}" if prefix else str(key)
        if key not in base:
            moved = f" (it moved to {MOVED_KEYS[dotted]})" if dotted in MOVED_KEYS else ""
            raise ConfigError(f"{dotted}: unknown key in {where}{moved}")
        if dotted in OPEN_MAPPINGS:
            if value is not None and not isinstance(value, Mapping):
                raise ConfigError(f"{dotted}: expected a mapping in {where}")
            base[key] = dict(value or {})
        elif isinstance(base[key], dict):
            if not isinstance(value, Mapping):
                raise ConfigError(f"{dotted}: expected a mapping in {where}")
            _merge(base[key], value, where, dotted)
        else:
            base[key] = value


def apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> None:
    """Apply ``section.key=value`` strings (values parsed as YAML scalars) to nested data in place."""
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected section.key=value")
        dotted, raw = item.split("=", 1)
        parts = dotted.strip().split(".")
        if len(parts) < 2 or not all(parts):
            raise ConfigError(f"--set {item!r}: expected section.key=value")
        try:
            value = yaml.safe_load(raw) if raw.strip() else raw
        except yaml.YAMLError as exc:
            raise ConfigError(f"{dotted}: cannot parse value {raw!r}: {exc}") from None
        node: Any = data
        for i, part in enumerate(parts[:-1]):
            if not isinstance(node, dict) or part not in node:
                raise ConfigError(f"{'.'.join(parts[: i + 1])}: unknown key in --set")
            node = node[part]
        open_mapping = ".".join(parts[:-1]) in OPEN_MAPPINGS
        if not isinstance(node, dict) or (parts[-1] not in node and not open_mapping):
            moved = f" (it moved to {MOVED_KEYS[dotted]})" if dotted in MOVED_KEYS else ""
            raise ConfigError(f"{dotted}: unknown key in --set{moved}")
        if dotted == "attacker.strategy" and isinstance(node.get("params"), dict):
            node["params"] = {}  # the parameters of the strategy it replaces do not carry over
        node[parts[-1]] = value


INSTALLED_CONFIG = Path("share") / "formpursuit_bringup" / "config"
"""Where a ROS 2 installation keeps ``config/``, under each prefix of ``AMENT_PREFIX_PATH`` (the
``formpursuit_bringup`` package of ``ros2_ws`` installs it there)."""


def _is_config_dir(path: Path) -> bool:
    return (path / "paper.yaml").is_file() and (path / "scenarios").is_dir()


def installed_config_dir(prefixes: Iterable[str | Path] | None = None) -> Path | None:
    """``config/`` as a ROS 2 installation holds it: the first ``<prefix>/share/formpursuit_bringup/config``
    with ``paper.yaml`` and ``scenarios/`` among ``prefixes`` (default: ``AMENT_PREFIX_PATH``); ``None`` if
    no prefix has one."""
    if prefixes is None:
        prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for prefix in prefixes:
        path = Path(prefix) / INSTALLED_CONFIG
        if _is_config_dir(path):
            return path
    return None


def config_dir() -> Path:
    """The folder holding ``paper.yaml``, ``scenarios/`` and the node parameter files: the environment's
    ``FORMPURSUIT_CONFIG_DIR`` if set, else the source tree's ``config/`` (a checkout or an editable
    install), else the one a ROS 2 installation holds (:func:`installed_config_dir`).  Without any, the
    source tree's path (reading it then fails with the path named)."""
    env = os.environ.get("FORMPURSUIT_CONFIG_DIR")
    if env:
        return Path(env)
    source = Path(__file__).resolve().parents[3] / "config"
    if _is_config_dir(source):
        return source
    return installed_config_dir() or source


def scenario_names() -> list[str]:
    return sorted(p.stem for p in (config_dir() / "scenarios").glob("*.yaml"))


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return data


def scenario_path(scenario: str) -> Path:
    """The file of scenario ``scenario`` (``config/scenarios/<name>.yaml``); unknown names are errors."""
    path = config_dir() / "scenarios" / f"{scenario}.yaml"
    if not path.is_file():
        raise ConfigError(f"scenario {scenario!r}: unknown (known: {', '.join(scenario_names())})")
    return path


def with_scenario(cfg: Config, scenario: str) -> Config:
    """``cfg`` with the scenario file ``scenario`` merged over it (the training and validation groups).

    Scenario files state their values in the paper's units; they are brought to the units of ``cfg``
    (:mod:`formpursuit.settings.units`) before the merge, so ``evasive`` means the same attacker at lab scale
    as in the paper's field.  Every key the scenario sets replaces the value of ``cfg``.
    """
    from formpursuit.settings.units import scale_of, scenario_in_units

    data = cfg.to_dict()
    changes = scenario_in_units(_read_yaml(scenario_path(scenario)), scale_of(cfg))
    _merge(data, changes, f"scenario {scenario}")
    return from_dict(data)


def from_stored(data: Mapping[str, Any]) -> Config:
    """A configuration stored by an earlier version (a checkpoint, a trajectory file): merged over the base
    file, so keys added since then take their defaults (the defaults keep the old behaviour)."""
    base = _read_yaml(config_dir() / "paper.yaml")
    # stored before bodies existed: points (the base file's bodies), and the base file's filter settings
    stored: Any = data
    if isinstance(data, Mapping) and "defence" not in data and isinstance(data.get("defender"), Mapping):
        # the last line was a defender key before the defence section; absent, the file was stored before
        # the last line existed: slots only
        defender = dict(data["defender"])
        base["defence"]["last_line_s"] = defender.pop("last_line_s", 0.0)
        stored = {**data, "defender": defender}
    _merge(base, stored, "the stored configuration")
    return from_dict(base)


def load_config(
    path: str | Path | None = None,
    scenario: str | None = "paper",
    overrides: Iterable[str] = (),
    strategy: str | None = None,
) -> Config:
    """Load ``config/paper.yaml``, then the scenario, then the file ``path``, then ``--set`` overrides.

    ``strategy`` (the command line's ``--attacker``) names the attacker's strategy after the file and
    before the overrides, with no parameters but those the overrides give (``attacker.params.NAME=V``).

    ``path`` may be a complete configuration or a partial one: it is merged over the scenario, so a lab
    profile keeps only the keys it changes.  The scenario's values are stated in the paper's units and are
    brought to the units of the run (base, file and overrides; :mod:`formpursuit.settings.units`) first.
    """
    from formpursuit.settings.units import scenario_in_units, units_of_data

    overrides = list(overrides)
    base = _read_yaml(config_dir() / "paper.yaml")
    profile = _read_yaml(Path(path)) if path is not None else None
    if scenario is not None:
        scenario_data = _read_yaml(scenario_path(scenario))
        # the scenario's values are in the paper's units: bring them to the run's (base, file, --set)
        probe = copy.deepcopy(base)
        if profile is not None:
            _merge(probe, profile, str(path))
        apply_overrides(probe, overrides)
        _merge(base, scenario_in_units(scenario_data, units_of_data(probe)), f"scenario {scenario}")
    if profile is not None:
        _merge(base, profile, str(path))
    if strategy is not None:
        _merge(base, {"attacker": {"strategy": strategy}}, "--attacker")
    apply_overrides(base, overrides)
    return from_dict(base)
