"""The batched simulator's two kernels: the compiled loop gives the numpy step's numbers, and the scalar
forms it is made of equal their references (as plain Python everywhere, compiled where numba is).

Bit for bit where a form and its reference do only IEEE basic operations in the same order; to rounding
where they pass through ``cos`` and ``sin``, which the forms take from libm and numpy takes from its own
vectorised library on AVX-512 CPUs (SVML: a few ulp from libm's)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.policies.registry import make_policy
from formpursuit.settings.config import Config, config_dir, load_config
from formpursuit.sim import batched
from formpursuit.sim.batched import State, episode_rngs, initial_state, resolve_kernel, run_batch, step
from formpursuit.world import compiled, control, dynamics, formation
from formpursuit.world.formation import BETA, PHI, ZETA, _coefficients

needs_numba = pytest.mark.skipif(not compiled.AVAILABLE, reason="numba is not installed (extra 'fast')")

STATE_FIELDS = ("defender_pos", "defender_vel", "attacker_pos", "attacker_vel", "theta")


def py(fn):  # type: ignore[no-untyped-def]
    """The plain-Python form, whether or not this process has compiled it."""
    return compiled.python_form(fn)


# ---------------------------------------------------------------------------------------------------------
# Scalar forms against their references, as plain Python
# ---------------------------------------------------------------------------------------------------------


def test_scalar_dynamics_equal_the_references() -> None:
    rng = np.random.default_rng(0)
    p, v, u = rng.normal(size=(3, 200, 2)) * 3.0
    drag, dt = 1.7, 1 / 15
    g = dynamics.step_gains(drag, dt)
    p1, v1 = dynamics.integrate(p, v, u, drag, dt)
    sat = dynamics.saturate(u, 2.5)
    wall_p, wall_v = dynamics.clamp_to_field(p, v, 2.0, 3.0)
    # exact: +, -, *, /, sqrt, min, max, fmod (the wrap's %) and comparisons only, in the same order in both
    # forms (step_gains' exp is evaluated once, by math.exp, and its numbers are shared)
    for k in range(200):
        for q in range(2):
            assert py(dynamics.integrate_scalar)(p[k, q], v[k, q], u[k, q], drag, dt, g.decay, g.b_v) == (
                p1[k, q], v1[k, q])
            assert py(dynamics.clamp_scalar)(p[k, q], v[k, q], (2.0, 3.0)[q]) == (wall_p[k, q], wall_v[k, q])
        assert py(dynamics.saturate_scalar)(u[k, 0], u[k, 1], 2.5) == (sat[k, 0], sat[k, 1])
    angles = np.concatenate([rng.uniform(-20, 20, 100), [-np.pi, np.pi, 0.0, 3 * np.pi]])
    assert [py(dynamics.wrap_scalar)(a) for a in angles] == list(dynamics.wrap_angle(angles))
    assert py(dynamics.saturate_scalar)(0.0, 0.0, 1.0) == (0.0, 0.0)  # the zero vector stays zero


def slot_tolerance(theta: np.ndarray, rate: np.ndarray, c: np.ndarray,
                   m_row: np.ndarray) -> tuple[float, float]:
    """Absolute bounds ``(position [m], velocity [m/s])`` between :func:`formation.own_slot_scalar` (libm's
    ``cos`` and ``sin``) and :func:`formation.own_slot_reference` (numpy's: SVML on AVX-512 CPUs, within a
    few ulp, i.e. ~1e-15 relative, of libm's) for one defender's estimate and rate ``[5]``.

    Each segment term is ``cos`` or ``sin`` times ``w zeta`` (the slot) or ``w (zeta' + zeta psi')`` (its
    velocity), so the two differ by ~1e-15 of the summed size of those terms; 1e-12 of it (plus 1e-12 for
    the centroid and its rate, which both copy) leaves a margin of ~1000.
    """
    w = np.abs(m_row)
    position = float((w * theta[ZETA]).sum())
    velocity = float((w * (abs(rate[ZETA]) + theta[ZETA] * np.abs(rate[PHI] + c * rate[BETA]))).sum())
    return 1e-12 * (1.0 + position), 1e-12 * (1.0 + velocity)


@pytest.mark.parametrize("n", [1, 2, 3, 6, 10])
def test_scalar_team_terms_equal_the_references(n: int) -> None:
    rng = np.random.default_rng(n)
    batch = 40
    theta = rng.normal(size=(batch, n, 5)) * [3, 3, 4, 1, 2]
    theta[..., 3] = np.abs(theta[..., 3]) + 0.1
    rates = rng.normal(size=(batch, n, 5))
    p = rng.normal(size=(batch, n, 2)) * 3.0
    r_com, c_neg, dt, zmin, zmax, bmax = 4.0, 1.5, 1 / 15, 0.3, 3.0, 5.0
    theta_dot = rates + control.negotiation_term(theta, control.comm_graph(p, r_com), c_neg)
    nxt, applied = control.advance_estimate(theta, theta_dot, dt, zmin, zmax, bmax)
    ref, vel = formation.own_slot_reference(nxt, applied)
    u = control.tracking_input(p, ref, vel, 2.0, 1.0, 4.0)
    c, m = _coefficients(n) if n > 1 else (np.zeros(0), np.zeros((1, 0)))
    for b in range(batch):
        for i in range(n):
            td = rates[b, i].copy()
            py(control.negotiation_scalar)(theta[b], p[b], i, r_com, c_neg, td, np.empty(5))
            # exact: the neighbour test (sqrt of a 2-term sum), then each component's differences (phi's
            # through the fmod wrap) summed over the neighbours in index order, as numpy's sum over j does
            np.testing.assert_array_equal(td, theta_dot[b, i])
            got_next, got_applied = np.empty(5), np.empty(5)
            py(control.advance_scalar)(theta[b, i], td, dt, zmin, zmax, bmax, got_next, got_applied)
            # exact: +, *, /, the fmod wrap, min and max, in the same order
            np.testing.assert_array_equal(got_next, nxt[b, i])
            np.testing.assert_array_equal(got_applied, applied[b, i])
            rx, ry, vx, vy = py(formation.own_slot_scalar)(nxt[b, i], applied[b, i], i, c, m)
            pos_tol, vel_tol = slot_tolerance(nxt[b, i], applied[b, i], c, m[i])  # libm vs numpy cos, sin
            np.testing.assert_allclose([rx, ry], ref[b, i], rtol=0, atol=pos_tol)
            np.testing.assert_allclose([vx, vy], vel[b, i], rtol=0, atol=vel_tol)
            # eq. 2 from the reference's slot: exact, only +, -, *, /, sqrt, min and max in the same order
            ux, uy = py(control.tracking_scalar)(p[b, i, 0], p[b, i, 1], ref[b, i, 0], ref[b, i, 1],
                                                 vel[b, i, 0], vel[b, i, 1], 2.0, 1.0, 4.0)
            assert (ux, uy) == (u[b, i, 0], u[b, i, 1])


# ---------------------------------------------------------------------------------------------------------
# The compiled loop against the numpy step
# ---------------------------------------------------------------------------------------------------------


def test_unknown_kernel_is_refused() -> None:
    with pytest.raises(ValueError, match="kernel must be one of"):
        resolve_kernel("fortran")


def test_compiled_kernel_without_numba_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(compiled, "AVAILABLE", False)
    monkeypatch.setattr(compiled, "_compiled", False)
    with pytest.raises(RuntimeError, match="needs numba"):
        resolve_kernel("compiled")
    assert resolve_kernel("auto") == "numpy"


def step_both(cfg: Config, a: State, b: State, policy: Policy, t: int) -> tuple[State, State]:
    """One step of ``a`` with the numpy kernel and of ``b`` with the compiled one, checked to agree: equal
    outcomes, end steps and nearest defenders, states within 1e-9.

    The states are equal where numpy and numba both take ``cos`` and ``sin`` from libm (AVX2 and older
    CPUs); on AVX-512 CPUs numpy takes them from SVML, a few ulp off, and ``a`` and ``b`` each continue from
    their own state, so the difference can grow over an episode: measured at most 5e-13 over these runs
    with numpy's transcendental functions shifted by up to 4 ulp, far inside 1e-9."""
    a, info_a = step(cfg, a, policy, np.random.default_rng(t), kernel="numpy")
    b, info_b = step(cfg, b, policy, np.random.default_rng(t), kernel="compiled")
    # exact: discrete, decided from states that agree to 1e-9 (checked below, step after step)
    np.testing.assert_array_equal(a.outcome, b.outcome)
    np.testing.assert_array_equal(a.end_step, b.end_step)
    np.testing.assert_array_equal(info_a.nearest, info_b.nearest)
    for name in STATE_FIELDS:
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-9, err_msg=name)
    return a, b


@needs_numba
@pytest.mark.parametrize(
    ("scenario", "policy", "n"),
    [("paper", "actor", 6), ("paper", "static_arc", 6), ("arena", "schedule", 6), ("evasive", "actor", 4),
     ("paper", "schedule", 1), ("paper", "actor", 10), ("lab", "actor", 6), ("lab", "schedule", 8)],
)
@pytest.mark.filterwarnings("ignore::formpursuit.settings.units.SimilarityWarning")  # the lab
def test_compiled_steps_give_the_numpy_numbers(scenario: str, policy: str, n: int) -> None:
    """From the same states, both kernels give the same next state, to the end of every episode; in the
    lab with bodies, the collision filter of both sides included."""
    cfg = load_config(config_dir() / "lab.yaml") if scenario == "lab" else load_config(scenario=scenario)
    pol = make_policy(policy, cfg)
    a = b = initial_state(cfg, n, episode_rngs(3, 64))
    for t in range(120):
        a, b = step_both(cfg, a, b, pol, t)
        if not a.active.any():
            break


@needs_numba
@pytest.mark.filterwarnings("ignore::formpursuit.settings.units.SimilarityWarning")  # a smaller arena
def test_compiled_kernel_honours_the_walls() -> None:
    cfg = load_config(scenario="arena", overrides=["world.field_x=10", "world.field_y=12"])
    pol = make_policy("schedule", cfg)
    res = run_batch(cfg, pol, 6, seed=2, episodes=32, record=True, kernel="compiled")
    traj = res.trajectories
    assert traj is not None
    assert np.abs(traj.defender_pos[..., 0]).max() == 5.0  # the walls are reached and never crossed
    assert np.abs(traj.attacker_pos[..., 1]).max() == 6.0
    ref = run_batch(cfg, pol, 6, seed=2, episodes=32, kernel="numpy")
    # exact: discrete, and the two runs' states agree to below 1e-13 to the end (measured with numpy's cos
    # and sin shifted by up to 4 ulp, as SVML may shift them on AVX-512 CPUs)
    np.testing.assert_array_equal(res.outcome, ref.outcome)
    np.testing.assert_array_equal(res.end_step, ref.end_step)
    assert batched.resolve_kernel("auto") == "compiled"


@needs_numba
def test_compiled_kernel_times_each_episode_from_its_own_start_and_freezes_it() -> None:
    """The learning loop restarts episodes mid-batch (``start_step``): each times out ``max_steps`` after
    its own start, and a finished episode's state no longer changes."""
    cfg = load_config(overrides=["world.timeout_s=2"])  # 30 steps
    pol = make_policy("static_arc", cfg)  # a parked arc never captures: episodes time out or are breached
    start = np.arange(8) * 3 + 15
    a = b = replace(initial_state(cfg, 6, episode_rngs(5, 8)), step=20, start_step=start)
    ended: dict[int, tuple[np.ndarray, ...]] = {}
    for t in range(50):
        a, b = step_both(cfg, a, b, pol, t)
        for e in np.flatnonzero(~b.active):
            frozen = tuple(getattr(b, name)[e].copy() for name in STATE_FIELDS)
            for before, now in zip(ended.setdefault(int(e), frozen), frozen, strict=True):
                np.testing.assert_array_equal(before, now)  # exact: a frozen episode is only copied
    timed_out = b.outcome == int(batched.Outcome.TIMEOUT)
    assert timed_out.sum() >= 4 and not b.active.any()
    np.testing.assert_array_equal(b.end_step[timed_out], (start + cfg.world.max_steps)[timed_out])


class OneRateForTheTeam(Policy):
    """Shape rates of shape ``[B, 1, 5]``: one row for the whole team, which a step broadcasts."""

    name = "one_rate"

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        rate = np.array([0.3, -0.2, 0.1, 0.05, -0.1])
        return PolicyAction(theta_dot=np.broadcast_to(rate, (obs.theta.shape[0], 1, 5)).copy(), u=None)


@needs_numba
def test_compiled_kernel_broadcasts_rates_as_numpy_does() -> None:
    cfg = load_config()
    a = b = initial_state(cfg, 6, episode_rngs(1, 16))
    for t in range(20):
        a, b = step_both(cfg, a, b, OneRateForTheTeam(), t)


def test_cli_kernel_option(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
                           tmp_path: Path) -> None:
    from formpursuit.cli import main

    out = tmp_path / "r.json"
    args = ["evaluate", "--policy", "schedule", "--episodes", "3", "--no-progress", "--json", str(out)]
    monkeypatch.setattr(compiled, "AVAILABLE", False)
    monkeypatch.setattr(compiled, "_compiled", False)
    assert main([*args, "--kernel", "compiled"]) == 2
    err = capsys.readouterr().err
    assert "needs numba" in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()  # refused before any work
    assert main(args) == 0  # auto falls back to numpy
    assert json.loads(out.read_text())["kernel"] == "numpy"
