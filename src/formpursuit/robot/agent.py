"""One defender's algorithm, one robot at a time: what a robot node runs at every 15 Hz tick.

The batched simulator (:mod:`formpursuit.sim.batched`) steps every defender of ``B`` episodes at once; a
robot only knows its own pose, the attacker's state and the shape estimates its neighbours broadcast.  A
:class:`DefenderAgent` holds one defender's estimate ``theta_i`` and, at each tick, hands what it knows to
the defender step both run, :func:`formpursuit.world.defence.defend` (docs/architecture.md, "One
defender's tick"): itself as row 0, the neighbours it hears within ``r_com`` as the other rows.

    policy rate (clipped to a_max) + negotiation over the neighbours within r_com (eq. 3)
    -> integrate and project theta_i -> own slot reference p_i* = F_i(theta_i, n), v_i*
       (or, when it takes the last line, its point of the attacker's run, still: world.intercept)
    -> planar input u_i = C_d (k_p (p_i* - p_i) + v_i*) (eq. 2, docs/paper.md #3), saturated

and also returns the velocity the tracking law relaxes to, ``k_p (p_i* - p_i) + v_i*``, which a
velocity-controlled (unicycle) base follows instead of the input.  With the same neighbour sets (the
communication graph of the positions before the step) ``n`` agents reproduce ``batched.step`` exactly.

Also here, because nodes must not hold algorithms: :class:`VelocityEstimator` (velocity from successive
mocap poses), :class:`TickScheduler` (when a tick runs: on the pose that makes it due) and
:func:`initial_guess` (a robot's first shape estimate when none is given).
No ROS import: nodes convert messages to these arrays and back.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from formpursuit.policies.base import Observation, Policy
from formpursuit.settings.config import Config
from formpursuit.world.control import (
    NEGOTIATION_BOUND_FACTOR,
    clip_rates,
    neighbours_of,
    project_theta,
)
from formpursuit.world.defence import V_DES_FACTOR, DefenceRules, Situation, defend_one, star
from formpursuit.world.dynamics import Array
from formpursuit.world.formation import THETA_DIM, own_slot_reference

Neighbour = tuple[ArrayLike, ArrayLike]
"""A neighbour's ``(position [2] m, theta [5])`` as received from its broadcast."""


def _vector(value: ArrayLike, size: int, name: str) -> Array:
    arr = np.array(value, dtype=np.float64)
    if arr.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def neighbours_within(own_pos: Array, neighbours: Sequence[Neighbour], r_com: float) -> list[int]:
    """Indices of the neighbours whose position lies strictly within ``r_com`` [m] of ``own_pos``
    (``control.neighbours_of``: the rule of the communication graph)."""
    if not neighbours:
        return []
    others = np.array([np.asarray(pos, dtype=np.float64) for pos, _ in neighbours]).reshape(-1, 2)
    return [int(k) for k in np.flatnonzero(neighbours_of(own_pos, others, r_com))]


def slot_reference(theta_i: Array, theta_dot_i: Array, n: int, slot: int) -> tuple[Array, Array]:
    """Slot ``slot`` of ``F(theta_i, n)`` and its velocity ``dF_slot/dtheta theta_i'`` [m, m/s]: the
    numbers the batched simulator computes for defender ``slot`` (``formation.own_slot_reference``)."""
    ref, vel = own_slot_reference(np.asarray(theta_i)[None], np.asarray(theta_dot_i)[None],
                                  np.array([slot]), n)
    return ref[0], vel[0]


def initial_guess(own_pos: ArrayLike, attacker_pos: ArrayLike, cfg: Config) -> Array:
    """A lone robot's first estimate: centred on itself, facing the attacker, ``zeta_init``, ``beta = 0``.

    The batched simulator starts from the team's centroid instead (``batched.initial_state``); a launcher that
    knows every start position passes that estimate to each robot.
    """
    p = _vector(own_pos, 2, "own_pos")
    a = _vector(attacker_pos, 2, "attacker_pos")
    phi = math.atan2(a[1] - p[1], a[0] - p[0])
    guess = np.array([p[0], p[1], phi, cfg.formation.zeta_init, 0.0])
    f = cfg.formation
    return project_theta(guess, f.zeta_min, f.zeta_max, f.beta_max)


class TickResult(NamedTuple):
    """What one defender computed in one tick (world frame)."""

    theta: Array
    """The new own estimate ``theta_i`` ``[5]`` (after integration and projection)."""
    theta_dot: Array
    """The rate used ``[5]``: clipped policy rate plus negotiation."""
    p_ref: Array
    """Own slot reference ``p_i*`` ``[2]`` [m]."""
    v_ref: Array
    """Velocity of the reference ``v_i*`` ``[2]`` [m/s]."""
    u: Array
    """Planar input ``[2]`` [m/s^2] (eq. 2, saturated at ``u_max``)."""
    v_des: Array
    """Velocity the tracking law relaxes to, ``k_p (p_i* - p_i) + v_i*`` ``[2]`` [m/s] (not saturated)."""
    v_cmd: Array
    """``v_des`` bounded to :data:`V_DES_FACTOR` times the defenders' top speed (NaN as 0): what a robot
    hands its heading controller."""
    last_line: bool = False
    """Whether the defender left its slot for the last line (``p_ref`` is then its point, ``v_ref`` 0)."""


class DefenderAgent:
    """Defender ``slot`` of a team of ``n``: its shape estimate and one tick of the algorithm.

    Args:
        cfg: the configuration (rates, negotiation gain, formation bounds, tracking gains, ``dt``).
        n: team size (the formation ``F(theta, n)`` has ``n`` slots).
        slot: this defender's slot index in ``0..n-1``.
        policy: a shape policy (``theta_dot`` actions); called with this defender's estimate only.
        theta0: the initial estimate ``[p_cx, p_cy, phi, zeta, beta]``; projected into the admissible set.
        trim_f: W-MSR's ``F``: per component, the ``F`` largest and ``F`` smallest neighbour values
            (relative to the own one) are left out of eq. 3 (0: eq. 3 as the batched simulator sums it).
        bound_negotiation: bound the negotiation term to ``NEGOTIATION_BOUND_FACTOR`` times ``a_max`` per
            component, as a robot node does (false: eq. 3 unbounded, as the plain batched simulator).

    Whatever the inputs, the velocity a robot commands, ``TickResult.v_cmd``, is finite and bounded
    (:data:`V_DES_FACTOR`).
    """

    def __init__(self, cfg: Config, n: int, slot: int, policy: Policy, theta0: ArrayLike,
                 trim_f: int = 0, bound_negotiation: bool = False) -> None:
        if n < 1 or not 0 <= slot < n:
            raise ValueError(f"slot {slot} is not in a team of {n}")
        self.cfg = cfg
        self.n = n
        self.slot = slot
        self.policy = policy
        f = cfg.formation
        self.theta: Array = project_theta(_vector(theta0, THETA_DIM, "theta0"), f.zeta_min, f.zeta_max,
                                          f.beta_max)
        self.step = 0
        """Number of ticks done (the policy's ``Observation.step``)."""
        self._a_max = np.asarray(cfg.rates.a_max)
        # the robot's collision filter is its safety layer's, last, on the unicycle command from the mocap
        # poses of its neighbours (formpursuit.robot.safety): not here, from what its neighbours say
        self.rules = DefenceRules.of(cfg, keeps_slots=policy.keeps_slots, trim_f=trim_f,
                                     bound_negotiation=bound_negotiation, bodies=False)
        self.trim_f = self.rules.trim_f
        self.negotiation_bound = self.rules.negotiation_bound
        self.v_des_max = V_DES_FACTOR * cfg.defender.v_max

    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode: the policy's per-episode memory is cleared and the step counter restarts."""
        self.policy.reset(1, self.n, rng)
        self.step = 0

    def policy_rate(self, own_pos: Array, own_vel: Array, attacker_state: Array,
                    rng: np.random.Generator) -> Array:
        """The policy's shape rate for this defender, clipped to ``[-a_max, a_max]`` ``[5]``."""
        obs = Observation(
            theta=self.theta[None, None, :],
            attacker=attacker_state[None, :],
            defender_pos=own_pos[None, None, :],
            defender_vel=own_vel[None, None, :],
            episode=np.array([0]),
            step=self.step,
            n_team=self.n,
        )
        action = self.policy.act(obs, rng)
        if action.theta_dot is None:
            raise ValueError(f"policy {self.policy.name!r} is not a shape policy (it returns no theta_dot)")
        return np.asarray(clip_rates(np.asarray(action.theta_dot)[0, 0], self._a_max))

    def tick(
        self,
        own_pos: ArrayLike,
        own_vel: ArrayLike,
        attacker_state: ArrayLike,
        neighbours: Sequence[Neighbour],
        dt: float,
        rng: np.random.Generator,
    ) -> TickResult:
        """One decision step of length ``dt`` [s].

        Args:
            own_pos, own_vel: this defender's position [m] and velocity [m/s] ``[2]``.
            attacker_state: ``s_a = [p, v]`` ``[4]`` [m, m/s].
            neighbours: the latest ``(position, theta)`` of other defenders; only those strictly within
                ``r_com`` of ``own_pos`` take part in the negotiation (the caller may pass all).
            dt: step length [s].
            rng: random generator handed to the policy.
        """
        p = _vector(own_pos, 2, "own_pos")
        v = _vector(own_vel, 2, "own_vel")
        s_a = _vector(attacker_state, 4, "attacker_state")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0, got {dt!r}")
        rates = self.policy_rate(p, v, s_a, rng)
        keep = neighbours_within(p, neighbours, self.cfg.world.r_com)
        m = len(keep)
        nb_pos = np.array([_vector(neighbours[k][0], 2, "neighbour position") for k in keep]).reshape(m, 2)
        nb_theta = np.array([_vector(neighbours[k][1], THETA_DIM, "neighbour theta") for k in keep])
        pos = np.concatenate([p[None], nb_pos])
        situation = Situation(
            theta=np.concatenate([self.theta[None], nb_theta.reshape(m, THETA_DIM)]),
            rates=np.concatenate([rates[None], np.zeros((m, THETA_DIM))]),  # the others' are not used
            pos=pos, attacker=s_a[:2], hears=star(m),  # the kept ones are those within r_com
            slots=np.array([self.slot] + [0] * m), team=self.n)
        c = defend_one(situation, self.rules, dt)
        self.theta = c.theta
        self.step += 1
        return TickResult(c.theta.copy(), c.theta_dot, c.p_ref, c.v_ref, c.u, c.v_des, c.v_cmd,
                          bool(c.last_line))

    def track(self, theta: ArrayLike, own_pos: ArrayLike) -> Array:
        """Take ``theta`` as the own estimate (projected) and return the bounded velocity toward its still
        slot: what a defender that broadcasts a given estimate and drives by it commands (the fault
        experiments' misbehaving defender, ``policies.adversary``): the defender step with no rate, no
        neighbour and no last line."""
        f = self.cfg.formation
        self.theta = project_theta(_vector(theta, THETA_DIM, "theta"), f.zeta_min, f.zeta_max, f.beta_max)
        p = _vector(own_pos, 2, "own_pos")
        situation = Situation(theta=self.theta[None], rates=np.zeros((1, THETA_DIM)), pos=p[None],
                              attacker=np.zeros(2), hears=np.zeros((1, 1), dtype=bool),
                              slots=np.array([self.slot]), team=self.n, may_leave=np.zeros(1, dtype=bool))
        return defend_one(situation, self.rules, self.cfg.world.dt).v_cmd


class VelocityEstimator:
    """Planar velocity from successive position measurements (mocap poses), by smoothed differences.

    ``v_k = v_{k-1} + a (dp/dt - v_{k-1})`` with ``a = dt / (tau + dt)`` (``tau = 0``: raw differences).
    A measurement with a stamp not after the previous one is ignored; after a gap longer than ``max_gap``
    [s] the robot counts as freshly seen and the velocity restarts at zero.

    Args:
        tau: smoothing time constant [s] (>= 0).
        max_gap: longest gap between samples still smoothed over [s]; a longer one restarts at zero.
    """

    def __init__(self, tau: float = 0.05, max_gap: float = 0.5) -> None:
        if not (math.isfinite(tau) and tau >= 0):
            raise ValueError(f"tau must be finite and >= 0, got {tau!r}")
        if not (math.isfinite(max_gap) and max_gap > 0):
            raise ValueError(f"max_gap must be finite and > 0, got {max_gap!r}")
        self.tau = float(tau)
        self.max_gap = float(max_gap)
        self._t: float | None = None
        self._p = np.zeros(2)
        self._v = np.zeros(2)

    @property
    def velocity(self) -> Array:
        """The current estimate ``[2]`` [m/s] (zero before two samples)."""
        return self._v.copy()

    @property
    def last_stamp(self) -> float | None:
        """Stamp of the last accepted sample [s], ``None`` before the first."""
        return self._t

    def update(self, stamp: float, position: ArrayLike) -> Array:
        """Add a sample at ``stamp`` [s] of ``position`` ``[2]`` [m]; returns the velocity estimate [m/s]."""
        p = _vector(position, 2, "position")
        t = float(stamp)
        if self._t is None:
            self._t, self._p, self._v = t, p, np.zeros(2)
            return self.velocity
        gap = t - self._t
        if gap <= 0:
            return self.velocity
        if gap > self.max_gap:
            self._v = np.zeros(2)
        else:
            raw = (p - self._p) / gap
            alpha = gap / (self.tau + gap)
            self._v = self._v + alpha * (raw - self._v)
        self._t, self._p = t, p
        return self.velocity


class TickScheduler:
    """When a robot's ``1/dt`` Hz tick runs, so that it uses a pose the moment it arrives.

    A tick on a free-running timer waits on average half a pose interval for nothing (30 Hz mocap: 17 ms
    between a pose's stamp and the command it causes).  Here the pose drives the tick: a pose that arrives
    when a tick is due, or due within half the (smoothed) pose interval, runs it at once; the next tick is
    due ``dt`` after this one was due, so the average rate stays ``1/dt`` for any pose rate above it.  A
    timer calling :meth:`on_timer` every ``dt / 2`` steps in when poses stop (then at ``1/dt`` Hz, half a
    period late), so a robot whose poses went stale still gets its zero commands.

    Times are seconds on one clock (the node's); a clock that steps back (a restarted ``/clock``) restarts
    the schedule at once.  ``stop()`` makes every later call answer ``False``.
    """

    def __init__(self, dt: float, pose_driven: bool = True) -> None:
        """``pose_driven=False``: a plain timer (every :meth:`on_timer` call every ``dt`` ticks)."""
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        self.dt = dt
        self.pose_driven = pose_driven
        self.next_due: float | None = None
        self.last_tick: float | None = None
        self.pose_gap: float | None = None
        self._last_stamp: float | None = None
        self.stopped = False

    @property
    def timer_period(self) -> float:
        return self.dt / 2 if self.pose_driven else self.dt

    def on_pose(self, now: float, stamp: float) -> bool:
        """A pose stamped ``stamp`` arrived at ``now``: whether to tick now."""
        if not self.pose_driven:
            return False
        if self._last_stamp is not None and 0.0 < (gap := stamp - self._last_stamp) < 1.0:
            self.pose_gap = gap if self.pose_gap is None else 0.8 * self.pose_gap + 0.2 * gap
        self._last_stamp = stamp
        early = 0.5 * min(self.pose_gap or 0.0, self.dt)
        # never two ticks within half a period (poses at or below the tick rate, after a fallback tick)
        spaced = self.last_tick is None or now - self.last_tick >= 0.5 * self.dt
        return self._maybe(now, spaced and (self.next_due is None or now >= self.next_due - early))

    def on_timer(self, now: float) -> bool:
        """The fallback timer fired at ``now``: whether to tick (no pose has run the due tick)."""
        if not self.pose_driven:
            return not self.stopped
        return self._maybe(now, self.next_due is None or now >= self.next_due + 0.5 * self.dt)

    def same_frame(self, stamp_a: float, stamp_b: float) -> bool:
        """Whether two bodies' pose stamps belong to one mocap frame: closer than half the pose interval
        (a quarter of ``dt`` until the interval is known)."""
        tol = 0.5 * min(self.pose_gap, self.dt) if self.pose_gap else 0.25 * self.dt
        return abs(stamp_a - stamp_b) < tol

    def stop(self) -> None:
        self.stopped = True

    def _maybe(self, now: float, due: bool) -> bool:
        if self.stopped:
            return False
        if self.next_due is not None and self.next_due - now > 2 * self.dt:  # the clock stepped back
            self.next_due, due = None, True
        if not due:
            return False
        if self.next_due is None or abs(now - self.next_due) > self.dt:  # far behind: restart the grid
            self.next_due = now + self.dt
        else:
            self.next_due += self.dt
        self.last_tick = now
        return True


__all__ = [
    "NEGOTIATION_BOUND_FACTOR",
    "V_DES_FACTOR",
    "DefenderAgent",
    "Neighbour",
    "TickResult",
    "TickScheduler",
    "VelocityEstimator",
    "initial_guess",
    "neighbours_within",
    "slot_reference",
]
