"""The per-robot defender algorithm reproduces the batched simulator, and the velocity estimator."""

from __future__ import annotations

import numpy as np
import pytest

from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.policies.baselines import ShapeSchedule, StaticArc
from formpursuit.robot.agent import (
    DefenderAgent,
    TickScheduler,
    VelocityEstimator,
    initial_guess,
    slot_reference,
)
from formpursuit.settings.config import Config
from formpursuit.sim.batched import episode_rngs, initial_state, step
from formpursuit.world.attacker import AttackerParams, attacker_input, nearest_defender
from formpursuit.world.dynamics import integrate
from formpursuit.world.formation import formation, reference_velocity


def _run_agents_against_sim(cfg: Config, make_policy: type[Policy], n: int, seed: int, steps: int) -> int:
    """Step ``n`` agents and the attacker by hand next to ``batched.step``; return the steps compared."""
    state = initial_state(cfg, n, episode_rngs(seed, 1))
    rng = np.random.default_rng(0)
    sim_policy = make_policy(cfg)  # type: ignore[call-arg]
    agents = [DefenderAgent(cfg, n, i, make_policy(cfg), state.theta[0, i]) for i in range(n)]  # type: ignore[call-arg]
    dp, dv = state.defender_pos[0].copy(), state.defender_vel[0].copy()
    ap, av = state.attacker_pos[0].copy(), state.attacker_vel[0].copy()
    params = AttackerParams.from_config(cfg.attacker)
    w, d, a = cfg.world, cfg.defender, cfg.attacker
    compared = 0
    for _ in range(steps):
        if not state.active[0]:
            break
        state, _ = step(cfg, state, sim_policy, rng)
        s_a = np.concatenate([ap, av])
        thetas = [ag.theta.copy() for ag in agents]  # broadcasts from before the step
        u = np.zeros((n, 2))
        for i, ag in enumerate(agents):
            nb = [(dp[j], thetas[j]) for j in range(n) if j != i]
            u[i] = ag.tick(dp[i], dv[i], s_a, nb, w.dt, rng).u
        near, _ = nearest_defender(ap, dp)
        ua = attacker_input(ap, dp[near], params, a.u_max)
        dp, dv = integrate(dp, dv, u, d.drag, w.dt)
        ap, av = integrate(ap, av, ua, a.drag, w.dt)
        np.testing.assert_allclose(dp, state.defender_pos[0], atol=1e-9, rtol=0)
        np.testing.assert_allclose(dv, state.defender_vel[0], atol=1e-9, rtol=0)
        np.testing.assert_allclose(ap, state.attacker_pos[0], atol=1e-9, rtol=0)
        np.testing.assert_allclose(np.stack([ag.theta for ag in agents]), state.theta[0], atol=1e-9, rtol=0)
        compared += 1
    return compared


@pytest.mark.parametrize("seed", [0, 5])
def test_agents_reproduce_batched_simulator_schedule(cfg: Config, seed: int) -> None:
    c = cfg.replace(**{"world.timeout_s": "30"})
    compared = _run_agents_against_sim(c, ShapeSchedule, 6, seed, 300)
    assert compared >= 30  # the episode ran (seed 0 captures after 45 steps)


def test_agents_reproduce_batched_simulator_long_run(cfg: Config) -> None:
    """A parked arc never captures: 300 steps of agents on a changing graph, against batched.step."""
    c = cfg.replace(**{"world.timeout_s": "30", "formation.init_noise": "[1.0, 1.0, 0.5, 0.4, 0.4]"})
    assert _run_agents_against_sim(c, StaticArc, 5, 3, 300) == 300


def test_slot_reference_is_slot_of_formation() -> None:
    theta = np.array([1.0, -2.0, 0.7, 1.3, -2.5])
    rate = np.array([0.3, -0.1, 0.4, 0.2, -0.5])
    full = formation(theta, 6)
    vel = reference_velocity(theta, rate, 6)
    for i in range(6):
        ref, v = slot_reference(theta, rate, 6, i)
        np.testing.assert_allclose(ref, full[i], atol=1e-12)
        np.testing.assert_allclose(v, vel[i], atol=1e-12)


def test_tick_outputs_consistent(cfg: Config) -> None:
    ag = DefenderAgent(cfg, 4, 1, ShapeSchedule(cfg), [0.0, 0.0, 0.0, 1.5, 0.0])
    res = ag.tick([0.5, 0.5], [0.0, 0.0], [8.0, 0.0, -2.0, 0.0], [], cfg.world.dt, np.random.default_rng(0))
    d = cfg.defender
    np.testing.assert_allclose(res.v_des, d.k_p * (res.p_ref - [0.5, 0.5]) + res.v_ref)
    assert np.linalg.norm(res.u) <= d.u_max + 1e-12
    assert np.all(np.abs(res.theta_dot) <= np.asarray(cfg.rates.a_max) + 1e-12)  # no neighbours
    np.testing.assert_array_equal(res.theta, ag.theta)
    assert ag.step == 1


def test_direct_policy_is_refused(cfg: Config) -> None:
    class Direct(Policy):
        def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
            return PolicyAction(theta_dot=None, u=np.zeros((1, 1, 2)))

    ag = DefenderAgent(cfg, 3, 0, Direct(), [0, 0, 0, 1.5, 0])
    with pytest.raises(ValueError, match="not a shape policy"):
        ag.tick([0, 0], [0, 0], [5, 5, 0, 0], [], 0.1, np.random.default_rng(0))


def test_bad_slot_and_inputs_rejected(cfg: Config) -> None:
    with pytest.raises(ValueError):
        DefenderAgent(cfg, 3, 3, ShapeSchedule(cfg), [0, 0, 0, 1.5, 0])
    ag = DefenderAgent(cfg, 3, 0, ShapeSchedule(cfg), [0, 0, 0, 1.5, 0])
    with pytest.raises(ValueError):
        ag.tick([0, np.nan], [0, 0], [5, 5, 0, 0], [], 0.1, np.random.default_rng(0))


def test_initial_guess_faces_attacker(cfg: Config) -> None:
    g = initial_guess([1.0, 1.0], [1.0, 5.0], cfg)
    np.testing.assert_allclose(g, [1.0, 1.0, np.pi / 2, cfg.formation.zeta_init, 0.0])


def test_velocity_estimator() -> None:
    est = VelocityEstimator(tau=0.0, max_gap=0.5)
    assert np.all(est.update(0.0, [0.0, 0.0]) == 0)
    np.testing.assert_allclose(est.update(0.1, [0.2, -0.1]), [2.0, -1.0])
    np.testing.assert_allclose(est.update(0.1, [5.0, 5.0]), [2.0, -1.0])  # same stamp: ignored
    assert np.all(est.update(1.0, [3.0, 3.0]) == 0)  # long gap: restart
    smooth = VelocityEstimator(tau=0.1)
    smooth.update(0.0, [0.0, 0.0])
    for k in range(1, 200):
        v = smooth.update(0.01 * k, [0.01 * k * 1.5, 0.0])
    np.testing.assert_allclose(v, [1.5, 0.0], atol=1e-6)


# ---- TickScheduler: the pose that makes a tick due runs it -------------------------------------------

def _schedule_run(dt: float, pose_times: np.ndarray, end: float, delay: float = 0.0005,
                  stop_at: float | None = None) -> tuple[list[float], list[bool]]:
    """Feed poses (arriving ``delay`` after their stamp) and the dt/2 fallback timer in time order;
    return the tick times and whether each tick was run by a pose."""
    sched = TickScheduler(dt)
    events = [(t + delay, "pose", t) for t in pose_times]
    events += [(k * sched.timer_period, "timer", 0.0) for k in range(1, int(end / sched.timer_period) + 1)]
    ticks: list[float] = []
    by_pose: list[bool] = []
    for now, kind, stamp in sorted(events):
        if stop_at is not None and now >= stop_at:
            sched.stop()
        ran = sched.on_pose(now, stamp) if kind == "pose" else sched.on_timer(now)
        if ran:
            ticks.append(now)
            by_pose.append(kind == "pose")
    return ticks, by_pose


@pytest.mark.parametrize("pose_hz", [30.0, 100.0, 120.0])
def test_tick_scheduler_keeps_the_rate_and_ticks_on_poses(pose_hz: float) -> None:
    dt, end = 1 / 15, 20.0
    stamps = np.arange(0.0, end, 1 / pose_hz) + 0.0013  # poses not aligned with the timer's grid
    ticks, by_pose = _schedule_run(dt, stamps, end)
    assert all(by_pose)  # poses flow: the timer never needs to step in
    assert abs(len(ticks) - end / dt) <= 2  # 300 ticks in 20 s: the rate is 15 Hz, not the pose rate
    gaps = np.diff(ticks)
    assert gaps.min() >= dt - 1 / pose_hz - 1e-9 and gaps.max() <= dt + 1 / pose_hz + 1e-9


def test_tick_scheduler_jittery_poses_keep_the_average_rate() -> None:
    dt, end = 1 / 15, 30.0
    rng = np.random.default_rng(7)
    stamps = np.cumsum(rng.uniform(0.5, 1.5, 4000) / 60.0)  # ~60 Hz with +-50% jitter
    stamps = stamps[stamps < end]
    ticks, by_pose = _schedule_run(dt, stamps, end)
    assert all(by_pose)
    assert abs(len(ticks) / end - 15.0) < 0.15


def test_tick_scheduler_falls_back_to_the_timer_when_poses_stop() -> None:
    dt = 1 / 15
    stamps = np.arange(0.0, 5.0, 1 / 30)
    ticks, by_pose = _schedule_run(dt, stamps, end=10.0)
    after = [t for t, p in zip(ticks, by_pose, strict=True) if t > 5.2]
    assert after and not any(p for t, p in zip(ticks, by_pose, strict=True) if t > 5.2)
    assert abs(len(after) - (10.0 - 5.2) / dt) <= 2  # stale poses still get their commands at 15 Hz
    assert max(np.diff(ticks)) < 2 * dt  # no gap of two periods when the poses stop


def test_tick_scheduler_stop_ends_all_ticks_and_rejects_a_bad_period() -> None:
    ticks, _ = _schedule_run(1 / 15, np.arange(0.0, 4.0, 1 / 30), end=4.0, stop_at=2.0)
    assert ticks and max(ticks) < 2.0
    with pytest.raises(ValueError, match="dt"):
        TickScheduler(0.0)


def test_tick_scheduler_slow_poses_never_tick_twice_in_half_a_period() -> None:
    dt = 1 / 15
    ticks, by_pose = _schedule_run(dt, np.arange(0.0, 10.0, 1 / 10), end=10.0)  # 10 Hz poses
    assert min(np.diff(ticks)) >= 0.5 * dt - 1e-9
    assert any(by_pose) and not all(by_pose)  # poses and the timer share the work
    assert 10.0 <= len(ticks) / 10.0 <= 15.5


def test_tick_scheduler_survives_a_clock_that_steps_back() -> None:
    dt = 1 / 15
    sched = TickScheduler(dt)
    assert sched.on_pose(100.0, 100.0)
    # the clock restarts at 0 (a restarted /clock): the very next timer call ticks, and poses go on from there
    assert sched.on_timer(0.01)
    ticks = [t for t in np.arange(0.02, 2.0, 1 / 30) if sched.on_pose(t, t)]
    assert abs(len(ticks) - 2.0 / dt) <= 2


def test_tick_scheduler_as_a_plain_timer() -> None:
    sched = TickScheduler(0.1, pose_driven=False)
    assert sched.timer_period == 0.1
    assert not sched.on_pose(0.0, 0.0) and sched.on_timer(0.1) and sched.on_timer(0.2)
    sched.stop()
    assert not sched.on_timer(0.3)


def test_tick_scheduler_same_frame_uses_the_pose_interval() -> None:
    sched = TickScheduler(1 / 15)
    assert sched.same_frame(1.0, 1.01) and not sched.same_frame(1.0, 1.02)  # dt/4 = 16.7 ms before poses
    for k in range(5):
        sched.on_pose(k / 30, k / 30)  # poses at 30 Hz: half an interval is 16.7 ms
    assert sched.same_frame(2.0, 2.016) and not sched.same_frame(2.0, 2.0 + 1 / 30)
