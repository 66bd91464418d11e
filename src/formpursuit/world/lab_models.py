"""Models of the lab's hardware: TurtleBot3 bases (ROS 2 Jazzy) and VRPN motion capture.

Numpy only, no ROS: the simulator node (``sim_bridge.sim_node``) drives these models; tests drive them with
explicit times.  Nothing here reads a clock or keeps global state; randomness comes from a generator the
caller passes in.  ``docs/lab_models.md`` lists every behaviour with its source.

TurtleBot3 base (:class:`TurtleBot3Base`), what happens to a ``cmd_vel`` on a real robot:

1. Driver (package ``turtlebot3_node``, ``src/turtlebot3.cpp``, the cmd_vel callback): ``linear.x`` and
   ``angular.z`` (``TwistStamped`` on Jazzy, parameter ``enable_stamped_cmd_vel`` in
   ``turtlebot3_bringup/param/<model>.yaml``) are multiplied by 100 in double precision and cast to
   ``int32_t``: steps of 0.01 m/s and 0.01 rad/s, truncated toward zero.  The cast truncates the *product*,
   so ``0.29 * 100 = 28.999999999999996`` becomes 28 (0.28 rad/s): :func:`driver_steps` does the same.  The
   driver writes the steps to the OpenCR control table at once; it has no command timeout (it only writes a
   heartbeat counter every 100 ms, whatever the commands).
2. Firmware (OpenCR, library ``turtlebot3_ros2``, ``src/turtlebot3/turtlebot3.cpp``, the control-table
   write callback): the steps times ``0.01f`` (single precision), clamped to the model's limits
   ``v_max = wheel_radius * 2 pi * rpm / 60`` and ``omega_max = v_max / turning_radius`` (Burger: 61 rpm,
   radius 0.033 m, turning radius 0.080 m -> 0.2108 m/s, 2.635 rad/s; Waffle: 77 rpm, 0.1435 m -> 0.2661
   m/s, 1.854 rad/s).  The goal is kept until the next write: the firmware has no command timeout.  It zeroes
   the goal only when the driver's heartbeat stops for 500 ms (the driver process or its USB link died),
   which ``cmd_timeout`` can stand in for.
3. Motor control (same file, ``run()``): every 20 ms (``INTERVAL_MS_TO_CONTROL_MOTOR``) the goal goes to the
   wheels (``src/turtlebot3/turtlebot3_motor_driver.cpp``, ``control_motors``): wheel speeds
   ``v -/+ omega * separation / 2`` times 1263.632956882 (Dynamixel velocity units of 0.229 rev/min on a
   0.033 m wheel), clamped to +-337 units and truncated to integers.  The wheels then turn at those integer
   speeds, so the base's actual ``(v, omega)`` follows from the two wheel speeds.
4. Acceleration: neither the firmware nor the driver ramps velocities.  The Dynamixels' Profile Acceleration
   (0 = no profile, the X-series default) is only written when the driver parameter
   ``motors.profile_acceleration`` (0.0 in the shipped parameter files) changes at run time, so the default
   is a velocity step.  ``accel_v``/``accel_omega`` (default ``None``) add a per-axis ramp for experiments.

Motion capture (:class:`MocapModel`): the ``vrpn_mocap`` client (``src/client.cpp``, ``src/tracker.cpp``,
``config/client.yaml``) polls the VRPN connection at ``update_freq`` (100 Hz by default) and publishes every
tracker report it finds as a ``PoseStamped`` on ``/vrpn_mocap/<tracker>/pose`` (sensor-data QoS by default),
stamped with the node's clock at publication (``use_vrpn_timestamps: false``), frame ``world``.  The model
publishes at a fixed rate with Gaussian position and yaw noise and random (optionally bursty) dropouts.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from formpursuit.world.dynamics import wrap_angle
from formpursuit.world.unicycle import Pose2D, integrate_pose

__all__ = [
    "BURGER",
    "FIRMWARE_CONTROL_PERIOD",
    "VRPN_UPDATE_FREQ",
    "WAFFLE",
    "WHEEL_LIMIT_STEPS",
    "WHEEL_STEPS_PER_MPS",
    "MocapModel",
    "Segment",
    "TurtleBot3Base",
    "TurtleBot3Spec",
    "drive",
    "driver_steps",
    "firmware_limits",
]

VRPN_UPDATE_FREQ = 100.0
"""``vrpn_mocap``'s default ``update_freq`` [Hz] (``config/client.yaml``, ``src/client.cpp``)."""

FIRMWARE_CONTROL_PERIOD = 0.020
"""OpenCR ``turtlebot3_ros2``: the wheels get the goal velocity every 20 ms (``INTERVAL_MS_TO_CONTROL_MOTOR``
in ``include/turtlebot3/turtlebot3.h``)."""

WHEEL_STEPS_PER_MPS = 1263.632956882
"""Dynamixel goal-velocity units per m/s of wheel rim speed (``VELOCITY_CONSTANT_VALUE`` in the firmware's
``turtlebot3_motor_driver.cpp``: 0.229 rev/min per unit on a 0.033 m wheel)."""

WHEEL_LIMIT_STEPS = 337
"""The firmware's clamp of each wheel's goal velocity [units] (``LIMIT_X_MAX_VELOCITY``: 77 rev/min)."""

_INT32_LO, _INT32_HI = -(2**31), 2**31 - 1


class TurtleBot3Spec(NamedTuple):
    """Geometry and motor speed of a TurtleBot3 model as the OpenCR firmware has them (``TB3ModelInfo`` and
    ``model_motor_rpm`` in ``turtlebot3_ros2/src/turtlebot3/turtlebot3.cpp``)."""

    name: str
    wheel_radius: float  # m
    wheel_separation: float  # m
    turning_radius: float  # m
    motor_rpm: int  # rev/min


BURGER = TurtleBot3Spec("burger", 0.033, 0.160, 0.080, 61)
WAFFLE = TurtleBot3Spec("waffle", 0.033, 0.287, 0.1435, 77)
"""Waffle and Waffle Pi run the same firmware model ("Waffle", ``examples/turtlebot3_waffle``)."""


def firmware_limits(spec: TurtleBot3Spec) -> tuple[float, float]:
    """``(v_max, omega_max)`` [m/s, rad/s] exactly as the firmware computes them in ``begin()``: the wheel's
    rim speed at ``motor_rpm`` (double arithmetic stored in a ``float``), and that over the turning radius
    (``float`` division).  Burger: (0.21080087, 2.63501096); Waffle: (0.26609290, 1.85430586)."""
    radius = float(np.float32(spec.wheel_radius))
    v_max = np.float32(radius * 2 * math.pi * spec.motor_rpm / 60)
    omega_max = np.float32(v_max / np.float32(spec.turning_radius))
    return float(v_max), float(omega_max)


def driver_steps(value: float, scale: float = 100.0) -> int | None:
    """What ``turtlebot3_node`` writes for one velocity component: ``static_cast<int32_t>(value * scale)``.

    The product is formed in double precision and truncated toward zero, as C++ converts a floating value
    to an integer (``0.0999 -> 9``, ``-0.0999 -> -9``, ``0.29 -> 28``).  ``None`` where C++ leaves the cast
    undefined (a non-finite product or one outside ``int32``): the base model rejects such a command.
    """
    x = float(value) * scale
    if not (math.isfinite(x) and _INT32_LO - 1 < x < _INT32_HI + 1):
        return None
    return int(x)  # int() truncates toward zero


class Segment(NamedTuple):
    """``dt`` [s] of driving at ``(v, omega)`` [m/s, rad/s] (the mean over the segment while ramping)."""

    dt: float
    v: float
    omega: float


def drive(pose: Pose2D, segments: Sequence[Segment]) -> Pose2D:
    """The pose after driving ``segments`` in order, each an exact arc (``integrate_pose``)."""
    for seg in segments:
        pose = integrate_pose(pose, seg.v, seg.omega, seg.dt)
    return pose


def _check(name: str, value: float | None, *, allow_none: bool = False, allow_zero: bool = False) -> None:
    if value is None:
        if not allow_none:
            raise ValueError(f"{name} is required")
        return
    ok = isinstance(value, (int, float)) and math.isfinite(value)
    ok = ok and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise ValueError(f"{name} must be finite and {'>= 0' if allow_zero else '> 0'}, got {value!r}")


@dataclass
class TurtleBot3Base:
    """One TurtleBot3 base: driver quantisation, firmware limits, latency, wheel steps, optional ramps.

    Commands go in with :meth:`receive` (at their arrival time); :meth:`advance` moves the base's actual
    velocity over ``[t, t + h)`` and returns the piecewise-constant :class:`Segment` s to integrate.  Times
    are any monotonic time axis [s] shared by both calls.

    Attributes:
        v_max, omega_max: the firmware's clamp of the goal velocity [m/s, rad/s] (the base's own limits).
        resolution_v, resolution_omega: driver step [m/s, rad/s]; the driver multiplies by ``1 / resolution``
            (exactly 100 for 0.01) and truncates; ``None``: no quantisation.
        accel_v, accel_omega: per-axis ramp of the actual velocity [m/s^2, rad/s^2]; ``None`` (the
            firmware's behaviour): the velocity steps to the goal.
        latency: a command takes effect this long after it arrives [s] (transport, driver, USB).
        control_period: the firmware's motor-control period [s]: a command takes effect at the first tick
            (``control_phase + k * control_period``) at or after ``arrival + latency``; ``None``: at once.
        control_phase: time of one firmware tick [s].
        cmd_timeout: ``None`` (the real base): the last command is kept forever; else the goal becomes zero
            this long after the last command took effect [s] (stands in for the firmware's heartbeat stop).
        wheel_separation: [m]: convert the goal into integer wheel speeds as the firmware does (clamped to
            ``wheel_limit_steps``); ``None``: the base drives the goal itself.
        wheel_steps_per_mps, wheel_limit_steps: the firmware's wheel units and clamp.

    Counters: ``accepted``; ``rejected`` (non-finite or out-of-``int32`` commands: they never reach the
    state, the previous command stays in force).
    """

    v_max: float
    omega_max: float
    resolution_v: float | None = 0.01
    resolution_omega: float | None = 0.01
    accel_v: float | None = None
    accel_omega: float | None = None
    latency: float = 0.0
    control_period: float | None = None
    control_phase: float = 0.0
    cmd_timeout: float | None = None
    wheel_separation: float | None = None
    wheel_steps_per_mps: float = WHEEL_STEPS_PER_MPS
    wheel_limit_steps: int = WHEEL_LIMIT_STEPS
    accepted: int = field(default=0, init=False)
    rejected: int = field(default=0, init=False)
    _pending: deque[tuple[float, float, float]] = field(default_factory=deque, init=False, repr=False)
    _target: tuple[float, float] = field(default=(0.0, 0.0), init=False, repr=False)
    _velocity: tuple[float, float] = field(default=(0.0, 0.0), init=False, repr=False)
    _t_recv: float = field(default=-math.inf, init=False, repr=False)
    _t_end: float = field(default=-math.inf, init=False, repr=False)
    _t_effective: float | None = field(default=None, init=False, repr=False)
    _expired: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        _check("v_max", self.v_max)
        _check("omega_max", self.omega_max)
        for name in ("resolution_v", "resolution_omega", "accel_v", "accel_omega", "control_period",
                     "cmd_timeout", "wheel_separation"):
            _check(name, getattr(self, name), allow_none=True)
        _check("latency", self.latency, allow_zero=True)
        _check("wheel_steps_per_mps", self.wheel_steps_per_mps)
        _check("wheel_limit_steps", self.wheel_limit_steps)
        if not math.isfinite(self.control_phase):
            raise ValueError(f"control_phase must be finite, got {self.control_phase!r}")

    # -- presets ----------------------------------------------------------------------------------------
    @classmethod
    def from_spec(cls, spec: TurtleBot3Spec, **overrides: Any) -> TurtleBot3Base:
        """A base with the firmware's limits, control period and wheel conversion of ``spec``."""
        v_max, omega_max = firmware_limits(spec)
        params: dict[str, Any] = {"v_max": v_max, "omega_max": omega_max,
                                  "control_period": FIRMWARE_CONTROL_PERIOD,
                                  "wheel_separation": spec.wheel_separation}
        params.update(overrides)
        return cls(**params)

    @classmethod
    def burger(cls, **overrides: Any) -> TurtleBot3Base:
        """TurtleBot3 Burger (0.2108 m/s, 2.635 rad/s at the firmware; 0.160 m wheel separation)."""
        return cls.from_spec(BURGER, **overrides)

    @classmethod
    def waffle_pi(cls, **overrides: Any) -> TurtleBot3Base:
        """TurtleBot3 Waffle Pi (firmware model "Waffle": 0.2661 m/s, 1.854 rad/s; 0.287 m separation)."""
        return cls.from_spec(WAFFLE, **overrides)

    # -- the command path ---------------------------------------------------------------------------------
    def quantize(self, v: float, omega: float) -> tuple[float, float] | None:
        """The firmware's goal velocity for a command: driver truncation, then ``* 0.01f`` and the clamp to
        ``v_max``/``omega_max`` in single precision.  ``None`` for a command the driver cannot convert."""
        out = []
        for value, res, lim in ((v, self.resolution_v, self.v_max),
                                (omega, self.resolution_omega, self.omega_max)):
            if res is None:
                if not math.isfinite(value):
                    return None
                out.append(min(lim, max(-lim, float(value))))
                continue
            steps = driver_steps(value, 1.0 / res)
            if steps is None:
                return None
            goal = np.float32(steps) * np.float32(res)
            lim32 = np.float32(lim)
            out.append(float(min(lim32, max(-lim32, goal))))
        return out[0], out[1]

    def wheel_output(self, v: float, omega: float) -> tuple[float, float]:
        """The ``(v, omega)`` the wheels realise for goal ``(v, omega)``: the firmware's single-precision
        wheel speeds in integer Dynamixel units, clamped; identity without ``wheel_separation``."""
        if self.wheel_separation is None:
            return v, omega
        sep = np.float32(self.wheel_separation)
        half = np.float32(omega) * sep / np.float32(2)
        k, lim = np.float32(self.wheel_steps_per_mps), np.float32(self.wheel_limit_steps)
        wheels = []
        for w in (np.float32(v) - half, np.float32(v) + half):  # left, right
            wheels.append(int(min(lim, max(-lim, w * k))) / self.wheel_steps_per_mps)
        left, right = wheels
        return 0.5 * (left + right), (right - left) / self.wheel_separation

    def command_velocity(self, v: float, omega: float) -> tuple[float, float] | None:
        """The steady ``(v, omega)`` the base ends up driving for a command (``None``: rejected)."""
        goal = self.quantize(v, omega)
        return None if goal is None else self.wheel_output(*goal)

    def receive(self, t: float, v: float, omega: float) -> bool:
        """A command ``(v, omega)`` [m/s, rad/s] arrives at time ``t`` [s]; ``False`` if rejected.

        Raises ``ValueError`` for a non-finite ``t`` or one before the previous command's arrival.
        """
        if not math.isfinite(t):
            raise ValueError(f"non-finite time {t!r}")
        if t < self._t_recv:
            raise ValueError(f"command time {t} is before the previous one ({self._t_recv})")
        self._t_recv = t
        goal = self.quantize(v, omega)
        if goal is None:
            self.rejected += 1
            return False
        self.accepted += 1
        due = t + self.latency
        if self.control_period is not None:  # the first firmware tick at or after ``due`` (1e-9 slack)
            k = math.ceil((due - self.control_phase) / self.control_period - 1e-9)
            due = self.control_phase + k * self.control_period
        self._pending.append((due, *self.wheel_output(*goal)))
        return True

    @property
    def velocity(self) -> tuple[float, float]:
        """The base's actual ``(v, omega)`` at the end of the last :meth:`advance`."""
        return self._velocity

    @property
    def target(self) -> tuple[float, float]:
        """The velocity the wheels are driven toward (the last command in force, or zero)."""
        return self._target

    def _apply_due(self, now: float) -> None:
        while self._pending and self._pending[0][0] <= now:
            due, v, omega = self._pending.popleft()
            self._target, self._t_effective, self._expired = (v, omega), due, False
        if (self.cmd_timeout is not None and self._t_effective is not None and not self._expired
                and now >= self._t_effective + self.cmd_timeout):
            self._target, self._expired = (0.0, 0.0), True

    def _next_event(self, now: float, end: float) -> float:
        nxt = end
        if self._pending:
            nxt = min(nxt, self._pending[0][0])
        if self.cmd_timeout is not None and self._t_effective is not None and not self._expired:
            nxt = min(nxt, self._t_effective + self.cmd_timeout)
        return max(nxt, now)

    def _ramp(self, duration: float) -> list[Segment]:
        """Segments of ``duration`` [s] toward the current target (a step, or per-axis linear ramps)."""
        out: list[Segment] = []
        left = duration
        while left > 0:
            vel = list(self._velocity)
            rates = []
            for i, acc in enumerate((self.accel_v, self.accel_omega)):
                gap = self._target[i] - vel[i]
                if acc is None or gap == 0.0:
                    vel[i] = self._target[i]
                    rates.append((0.0, math.inf))
                else:
                    rates.append((math.copysign(acc, gap), abs(gap) / acc))
            dt = min(left, *(tau for _, tau in rates))
            means, ends = [], []
            for i, (rate, tau) in enumerate(rates):
                if rate == 0.0:
                    means.append(vel[i])
                    ends.append(vel[i])
                elif tau <= dt:  # reaches the target within this segment (dt == tau)
                    means.append(vel[i] + 0.5 * rate * dt)
                    ends.append(self._target[i])
                else:
                    means.append(vel[i] + 0.5 * rate * dt)
                    ends.append(vel[i] + rate * dt)
            out.append(Segment(dt, means[0], means[1]))
            self._velocity = (ends[0], ends[1])
            left -= dt
        return out

    def advance(self, t: float, h: float) -> list[Segment]:
        """Drive over ``[t, t + h)``: commands due by then take effect in order (at their due time), the
        timeout (if any) applies, the velocity steps or ramps.  Returns the segments (their ``dt`` sum to
        ``h``) and leaves :attr:`velocity` at the value reached at ``t + h``.
        """
        if not (math.isfinite(t) and math.isfinite(h) and h >= 0):
            raise ValueError(f"need a finite t and h >= 0, got t={t!r}, h={h!r}")
        if t < self._t_end - 1e-9:
            raise ValueError(f"advance from {t} is before the end of the previous step ({self._t_end})")
        end = t + h
        now = t
        segments: list[Segment] = []
        while True:
            self._apply_due(now)
            if now >= end:
                break
            nxt = self._next_event(now, end)  # > now: every event at ``now`` was applied above
            segments += self._ramp(nxt - now)
            now = nxt
        self._t_end = end
        return [s for s in segments if s.dt > 0]


@dataclass(kw_only=True)
class MocapModel:
    """Motion capture as ``vrpn_mocap`` delivers it: a fixed publication rate, Gaussian noise, dropouts.

    Attributes:
        rng: the generator of every noise and dropout draw (explicit: runs are reproducible).
        rate: publications per second [Hz] (``vrpn_mocap``'s ``update_freq``, 100 Hz by default).
        pos_std: std of the noise on x and y [m]; yaw_std: on the heading [rad] (the result is wrapped).
        drop_prob: fraction of messages lost, per robot.
        burst_mean: ``None``: each message is lost independently with ``drop_prob``; else losses come in
            bursts of this mean length [frames] (a two-state Markov chain per robot whose long-run loss
            fraction is ``drop_prob``).

    Draw order per robot and frame (fixed, so a seed gives one run): the loss draw (if ``drop_prob > 0``),
    then x and y noise (if ``pos_std > 0``), then yaw noise (if ``yaw_std > 0``).  Counters: ``frames``,
    and over all robots ``published`` and ``dropped`` messages.
    """

    rng: np.random.Generator
    rate: float = VRPN_UPDATE_FREQ
    pos_std: float = 0.0
    yaw_std: float = 0.0
    drop_prob: float = 0.0
    burst_mean: float | None = None
    published: int = field(default=0, init=False)
    dropped: int = field(default=0, init=False)
    frames: int = field(default=0, init=False)
    _lost: list[bool] | None = field(default=None, init=False, repr=False)
    _t_last: float = field(default=-math.inf, init=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy Generator, got {type(self.rng).__name__}")
        _check("rate", self.rate)
        _check("pos_std", self.pos_std, allow_zero=True)
        _check("yaw_std", self.yaw_std, allow_zero=True)
        p = self.drop_prob
        if not (isinstance(p, (int, float)) and 0.0 <= p < 1.0):
            raise ValueError(f"drop_prob must be in [0, 1), got {p!r}")
        if self.burst_mean is not None:
            if not (math.isfinite(self.burst_mean) and self.burst_mean >= 1.0):
                raise ValueError(f"burst_mean must be >= 1 frame, got {self.burst_mean!r}")
            if self._enter_prob() > 1.0:
                raise ValueError(f"drop_prob {p} needs bursts of at least {p / (1 - p):.3g} frames on "
                                 f"average, got burst_mean {self.burst_mean}")

    @property
    def period(self) -> float:
        """Time between publications [s]."""
        return 1.0 / self.rate

    def _enter_prob(self) -> float:
        """Per-frame chance that a burst starts after a received frame (stationary loss = ``drop_prob``)."""
        assert self.burst_mean is not None
        return self.drop_prob / (self.burst_mean * (1.0 - self.drop_prob))

    def publication_times(self, duration: float, t0: float = 0.0) -> np.ndarray:
        """Publication times in ``[t0, t0 + duration)`` [s]: ``t0 + k / rate``."""
        if not (math.isfinite(duration) and duration >= 0 and math.isfinite(t0)):
            raise ValueError(f"need a finite duration >= 0 and t0, got {duration!r}, {t0!r}")
        n = max(0, math.ceil(duration * self.rate - 1e-9))
        return t0 + np.arange(n, dtype=np.float64) / self.rate

    def _is_lost(self, k: int) -> bool:
        if self.drop_prob <= 0.0:
            return False
        u = float(self.rng.uniform())
        if self.burst_mean is None:
            return u < self.drop_prob
        assert self._lost is not None
        if self._lost[k]:
            lost = u < 1.0 - 1.0 / self.burst_mean
        elif self.frames == 0:  # the first frame: lost with the long-run loss fraction
            lost = u < self.drop_prob
        else:
            lost = u < self._enter_prob()
        self._lost[k] = lost
        return lost

    def observe(self, poses: Sequence[Pose2D], t: float) -> list[Pose2D | None]:
        """The frame published at time ``t`` [s] for the true ``poses``: per robot the measured pose, or
        ``None`` if its message is lost.  A published message is stamped ``t`` (``vrpn_mocap`` stamps with
        its node clock when it publishes).  The number of robots is fixed by the first call.
        """
        if not math.isfinite(t) or t < self._t_last:
            raise ValueError(f"frame time {t!r} is not finite or before the previous frame ({self._t_last})")
        self._t_last = t
        if self._lost is None:
            self._lost = [False] * len(poses)
        elif len(poses) != len(self._lost):
            raise ValueError(f"got {len(poses)} poses, the model tracks {len(self._lost)} robots")
        out: list[Pose2D | None] = []
        for k, q in enumerate(poses):
            if not all(math.isfinite(c) for c in q):
                raise ValueError(f"non-finite true pose {q!r} of robot {k}")
            lost = self._is_lost(k)
            self.published += 0 if lost else 1
            self.dropped += 1 if lost else 0
            if lost:
                out.append(None)
                continue
            x, y, yaw = q.x, q.y, q.yaw
            if self.pos_std > 0:
                x, y = x + self.rng.normal() * self.pos_std, y + self.rng.normal() * self.pos_std
            if self.yaw_std > 0:
                yaw = float(wrap_angle(yaw + self.rng.normal() * self.yaw_std))
            out.append(Pose2D(x, y, yaw))
        self.frames += 1
        return out
