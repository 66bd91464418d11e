"""The batched simulator's two kernels: the compiled loop gives the numpy step's numbers, and the scalar
forms it is made of equal their references (as plain Python everywhere, compiled where numba is)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from formpursuit.policies.registry import make_policy
from formpursuit.settings.config import load_config
from formpursuit.sim import batched
from formpursuit.sim.batched import episode_rngs, initial_state, resolve_kernel, run_batch, step
from formpursuit.world import compiled, control, dynamics, formation
from formpursuit.world.formation import _coefficients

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
    for k in range(200):
        for q in range(2):
            assert py(dynamics.integrate_scalar)(p[k, q], v[k, q], u[k, q], drag, dt, g.decay, g.b_v) == (
                p1[k, q], v1[k, q])
            assert py(dynamics.clamp_scalar)(p[k, q], v[k, q], (2.0, 3.0)[q]) == (wall_p[k, q], wall_v[k, q])
        assert py(dynamics.saturate_scalar)(u[k, 0], u[k, 1], 2.5) == (sat[k, 0], sat[k, 1])
    angles = np.concatenate([rng.uniform(-20, 20, 100), [-np.pi, np.pi, 0.0, 3 * np.pi]])
    assert [py(dynamics.wrap_scalar)(a) for a in angles] == list(dynamics.wrap_angle(angles))
    assert py(dynamics.saturate_scalar)(0.0, 0.0, 1.0) == (0.0, 0.0)  # the zero vector stays zero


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
            py(control.negotiation_scalar)(theta[b], p[b], i, r_com, c_neg, td)
            np.testing.assert_array_equal(td, theta_dot[b, i])
            got_next, got_applied = np.empty(5), np.empty(5)
            py(control.advance_scalar)(theta[b, i], td, dt, zmin, zmax, bmax, got_next, got_applied)
            np.testing.assert_array_equal(got_next, nxt[b, i])
            np.testing.assert_array_equal(got_applied, applied[b, i])
            rx, ry, vx, vy = py(formation.own_slot_scalar)(nxt[b, i], applied[b, i], i, c, m)
            assert (rx, ry, vx, vy) == (ref[b, i, 0], ref[b, i, 1], vel[b, i, 0], vel[b, i, 1])
            ux, uy = py(control.tracking_scalar)(p[b, i, 0], p[b, i, 1], rx, ry, vx, vy, 2.0, 1.0, 4.0)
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


@needs_numba
@pytest.mark.parametrize(
    ("scenario", "policy", "n"),
    [("paper", "actor", 6), ("paper", "static_arc", 6), ("arena", "schedule", 6), ("evasive", "actor", 4),
     ("paper", "schedule", 1), ("paper", "actor", 10)],
)
def test_compiled_steps_give_the_numpy_numbers(scenario: str, policy: str, n: int) -> None:
    """From the same states, both kernels give the same next state: equal on this project's machines
    (same libm); the bound allows an ulp-level difference of another platform's ``cos``."""
    cfg = load_config(scenario=scenario)
    pol = make_policy(policy, cfg)
    a = b = initial_state(cfg, n, episode_rngs(3, 64))
    for t in range(120):
        a, info_a = step(cfg, a, pol, np.random.default_rng(t), kernel="numpy")
        b, info_b = step(cfg, b, pol, np.random.default_rng(t), kernel="compiled")
        np.testing.assert_array_equal(a.outcome, b.outcome)
        np.testing.assert_array_equal(a.end_step, b.end_step)
        for name in STATE_FIELDS:
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-9, err_msg=name)
        np.testing.assert_array_equal(info_a.nearest, info_b.nearest)
        if not a.active.any():
            break


@needs_numba
@pytest.mark.filterwarnings("ignore::formpursuit.settings.units.SimilarityWarning")  # a smaller arena
def test_compiled_kernel_keeps_finished_episodes_frozen_and_honours_walls() -> None:
    cfg = load_config(scenario="arena")
    pol = make_policy("direct", cfg)  # a direct policy (planar inputs) runs the numpy path in both kernels
    res_a = run_batch(cfg, pol, 6, seed=1, episodes=16, kernel="numpy")
    res_b = run_batch(cfg, pol, 6, seed=1, episodes=16, kernel="compiled")
    np.testing.assert_array_equal(res_a.outcome, res_b.outcome)
    cfg = load_config(scenario="arena", overrides=["world.field_x=10", "world.field_y=12"])
    pol = make_policy("schedule", cfg)
    res = run_batch(cfg, pol, 6, seed=2, episodes=32, record=True, kernel="compiled")
    traj = res.trajectories
    assert traj is not None
    assert np.abs(traj.defender_pos[..., 0]).max() == 5.0  # the walls are reached and never crossed
    assert np.abs(traj.attacker_pos[..., 1]).max() == 6.0
    ref = run_batch(cfg, pol, 6, seed=2, episodes=32, kernel="numpy")
    np.testing.assert_array_equal(res.outcome, ref.outcome)
    np.testing.assert_array_equal(res.end_step, ref.end_step)
    assert batched.resolve_kernel("auto") == "compiled"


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
