"""Torch-free actor inference: equality with the torch actor, the file format, the ``actor`` policy."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from formpursuit.policies.actor import (
    ACTOR_FORMAT,
    ACTOR_FORMAT_VERSION,
    ActorPolicy,
    NumpyActor,
    actor_features,
)
from formpursuit.policies.base import Observation
from formpursuit.settings.config import load_config

A_MAX = np.array([1.6, 1.6, 1.5, 1.0, 2.0])


def _random_params(rng: np.random.Generator, transform: str = "raw", activation: str = "tanh") -> dict:
    d_in = 9 if transform == "raw" else 10
    dims = [d_in, 18, 18, 5]
    p: dict = {
        "format": np.array(ACTOR_FORMAT),
        "version": np.array(ACTOR_FORMAT_VERSION),
        "activation": np.array(activation),
        "input_transform": np.array(transform),
        "bounded": np.array(1),
        "n_layers": np.array(3),
        "in_offset": rng.normal(size=d_in) * 0.1,
        "in_scale": rng.uniform(0.5, 5.0, size=d_in),
        "out_scale": A_MAX.copy(),
    }
    for i in range(3):
        p[f"W{i}"] = rng.normal(size=(dims[i], dims[i + 1])) / np.sqrt(dims[i])
        p[f"b{i}"] = rng.normal(size=dims[i + 1]) * 0.1
    return p


def _random_inputs(rng: np.random.Generator, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    theta = np.concatenate(
        [
            rng.uniform(-10, 10, size=(*shape, 2)),
            rng.uniform(-np.pi, np.pi, size=(*shape, 1)),
            rng.uniform(0.3, 3.0, size=(*shape, 1)),
            rng.uniform(-6.0, 1.0, size=(*shape, 1)),
        ],
        axis=-1,
    )
    pos = rng.uniform(-15, 15, size=(*shape, 2))
    s_a = np.concatenate([pos, rng.uniform(-2.5, 2.5, size=(*shape, 2))], -1)
    return theta, s_a


def _reference(p: dict, theta: np.ndarray, s_a: np.ndarray) -> np.ndarray:
    """Sample-by-sample evaluation written out independently of NumpyActor's batching."""
    out = np.empty((*theta.shape[:-1], 5))
    act = np.tanh if str(p["activation"]) == "tanh" else (lambda z: np.maximum(z, 0.0))
    for idx in np.ndindex(*theta.shape[:-1]):
        t, s = theta[idx], s_a[idx]
        x = np.concatenate([t, s])
        if str(p["input_transform"]) == "phi_sincos":
            x = np.concatenate([t[:2], [np.cos(t[2]), np.sin(t[2])], t[3:], s])
        h = (x - p["in_offset"]) / p["in_scale"]
        for i in range(3):
            h = p[f"W{i}"].T @ h + p[f"b{i}"]
            if i < 2:
                h = act(h)
        out[idx] = p["out_scale"] * np.tanh(h)
    return out


@pytest.mark.parametrize("transform", ["raw", "phi_sincos"])
@pytest.mark.parametrize("activation", ["tanh", "relu"])
def test_numpy_actor_matches_a_per_sample_reference(transform: str, activation: str) -> None:
    rng = np.random.default_rng(0)
    p = _random_params(rng, transform, activation)
    actor = NumpyActor(p)
    theta, s_a = _random_inputs(rng, (7, 3))
    np.testing.assert_allclose(actor(theta, s_a), _reference(p, theta, s_a), rtol=0, atol=1e-12)


def test_broadcasting_and_bounds() -> None:
    rng = np.random.default_rng(1)
    p = _random_params(rng)
    p["W2"] = p["W2"] * 100.0  # drive the output tanh into saturation
    actor = NumpyActor(p)
    theta, s_a = _random_inputs(rng, (4, 6))
    out = actor(theta, s_a[:, :1, :])  # one attacker per episode, 6 defenders
    assert out.shape == (4, 6, 5)
    np.testing.assert_allclose(out[:, 2], actor(theta[:, 2], s_a[:, 0]), atol=1e-14)
    assert np.all(np.abs(out) <= A_MAX)
    assert np.abs(out).max() > 0.9 * A_MAX.min()
    assert actor(theta[0, 0], s_a[0, 0]).shape == (5,)
    assert actor_features(theta, s_a, "phi_sincos").shape == (4, 6, 10)


def test_format_is_validated(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    good = _random_params(rng)
    np.savez(tmp_path / "a.npz", **good)
    theta, s_a = _random_inputs(rng, (3,))
    loaded = NumpyActor.load(tmp_path / "a.npz")
    np.testing.assert_array_equal(loaded(theta, s_a), NumpyActor(good)(theta, s_a))
    for key, value, match in [
        ("format", np.array("something.else"), "not an exported actor"),
        ("version", np.array(99), "version"),
        ("activation", np.array("sigmoid"), "activation"),
        ("input_transform", np.array("polar"), "transform"),
        ("W1", np.zeros((17, 18)), "layer 1"),
    ]:
        bad = dict(good)
        bad[key] = value
        with pytest.raises(ValueError, match=match):
            NumpyActor(bad)


def _obs(rng: np.random.Generator, B: int, n: int) -> Observation:
    theta, _ = _random_inputs(rng, (B, n))
    _, s_a = _random_inputs(rng, (B,))
    return Observation(
        theta=theta,
        attacker=s_a,
        defender_pos=rng.normal(size=(B, n, 2)),
        defender_vel=np.zeros((B, n, 2)),
        episode=np.arange(B),
        step=0,
    )


def test_actor_policy_shapes_bounds_and_sim_step(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    p = _random_params(rng)
    np.savez(tmp_path / "actor.npz", **p)
    policy = ActorPolicy.from_file(tmp_path / "actor.npz")
    assert policy.name == "actor"
    for n in (5, 6, 8):  # the actor does not depend on n
        obs = _obs(rng, 3, n)
        act = policy.act(obs, rng)
        assert act.u is None and act.theta_dot is not None
        assert act.theta_dot.shape == (3, n, 5)
        assert np.all(np.abs(act.theta_dot) <= A_MAX)
        for i in range(n):
            own = policy.actor(obs.theta[:, i], obs.attacker)
            np.testing.assert_allclose(act.theta_dot[:, i], own, atol=1e-14)
    # it plugs into the simulator
    from formpursuit.sim import batched as sim

    cfg = load_config()
    state = sim.initial_state(cfg, 6, sim.episode_rngs(0, 4))
    for _ in range(3):
        state, info = sim.step(cfg, state, policy, rng)
    assert info.theta_dot_policy is not None and info.theta_dot_policy.shape == (4, 6, 5)
    assert np.all(np.isfinite(state.theta))


def test_inference_modules_do_not_import_torch() -> None:
    """Robots run without torch: importing these must not pull it in (a blocked import would fail)."""
    code = (
        "import sys; sys.modules['torch'] = None\n"
        "import formpursuit.policies.actor, formpursuit.learn.buffers\n"
        "assert sys.modules['torch'] is None\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_torch_actor_equals_numpy_actor(tmp_path: Path) -> None:
    torch = pytest.importorskip("torch")
    from formpursuit.learn import nets

    cfg = load_config()
    rng = np.random.default_rng(4)
    theta, s_a = _random_inputs(rng, (64,))
    for transform in ("raw", "phi_sincos"):
        for activation in ("tanh", "relu"):
            actor = nets.ActorNet.from_config(cfg, activation=activation, input_transform=transform, seed=7)
            with torch.no_grad():  # make the output non-trivial (beyond the init's small weights)
                for layer in actor.linears():
                    layer.weight.mul_(3.0)
            ref = actor.act(theta, s_a)
            nets.save_actor(actor, tmp_path / "a.npz")
            got = NumpyActor.load(tmp_path / "a.npz")(theta, s_a)
            assert np.abs(got - ref).max() < 1e-12
            # float32 torch actor vs float64 numpy
            a32 = nets.actor_from_dict(nets.actor_to_dict(actor), dtype=torch.float32)
            assert np.abs(a32.act(theta, s_a) - got).max() < 1e-5
