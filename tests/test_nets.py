"""Torch networks: the structured model (4 numbers), the FC comparison, the actor, losses and export."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

torch = pytest.importorskip("torch")

if TYPE_CHECKING:
    from torch import Tensor

from formpursuit.learn import nets  # noqa: E402
from formpursuit.learn.buffers import model_buffer  # noqa: E402
from formpursuit.settings.config import load_config  # noqa: E402
from formpursuit.world.attacker import AnalyticAttackerModel, AttackerModel, AttackerParams  # noqa: E402
from formpursuit.world.attacker import nearest_defender as nearest  # noqa: E402
from formpursuit.world.dynamics import integrate  # noqa: E402

DT = 1.0 / 15.0
U_A, C_A, U_D, C_D = 17.5, 7.0, 15.0, 7.5
TRUE = AttackerParams(k_ap=17.5, k_ad=8.0, r_safe=1.0, r_avo=10.0)
TRUE_VEC = np.array([17.5, 8.0, 1.0, 10.0])


def episode_transitions(
    rng: np.random.Generator, count: int, params: AttackerParams = TRUE, n_def: int = 4, max_steps: int = 150
) -> dict[str, np.ndarray]:
    """Model-buffer samples ``(s_a, s_d, s_a_next)`` as real episodes produce them.

    The attacker starts 9-15 m from the protected disk (near the field's edge) and plays eq. 1 toward the
    origin; ``n_def`` defenders start in the 2.5-4.5 m annulus and either charge it at full input, creep
    toward it at 40 %, or stand still (so it passes them at a few metres).  An episode ends at capture
    (1 m), breach (2 m) or ``max_steps``; episodes are generated until ``count`` transitions exist.
    """
    true = AnalyticAttackerModel(params, U_A, C_A, DT)
    rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    while len(rows) < count:
        ang = rng.uniform(-np.pi, np.pi)
        pa = rng.uniform(9.0, 15.0) * np.array([np.cos(ang), np.sin(ang)])
        va = rng.normal(size=2) * 0.5
        r = np.sqrt(rng.uniform(2.5**2, 4.5**2, size=n_def))
        a = rng.uniform(-np.pi, np.pi, size=n_def)
        pd = np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)
        vd = np.zeros_like(pd)
        mode = rng.integers(0, 3)  # 0 charge, 1 stand still, 2 creep
        for _ in range(max_steps):
            idx, _ = nearest(pa, pd)
            s_a = np.concatenate([pa, va])
            s_d = np.concatenate([pd[idx], vd[idx]])
            nxt = true.predict(s_a, s_d)
            rows.append((s_a, s_d, nxt))
            pa, va = nxt[:2], nxt[2:]
            if mode != 1:
                d = pa - pd
                u = (U_D if mode == 0 else 0.4 * U_D) * d / np.linalg.norm(d, axis=-1, keepdims=True)
                pd, vd = integrate(pd, vd, u, C_D, DT)
            captured = np.linalg.norm(pd - pa, axis=-1).min() <= 1.0
            if len(rows) >= count or captured or np.linalg.norm(pa) <= 2.0:
                break
    return {k: np.array([row[i] for row in rows]) for i, k in enumerate(("s_a", "s_d", "s_a_next"))}


def _rel_err(model: nets.StructuredModel, truth: np.ndarray = TRUE_VEC) -> np.ndarray:
    p = model.params()
    return np.abs(np.array([p.k_ap, p.k_ad, p.r_safe, p.r_avo]) / truth - 1.0)


def _random_states(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Attacker/defender pairs at every distance regime, including the captured and far-away ones."""
    s_a = np.concatenate([rng.uniform(-15, 15, size=(count, 2)), rng.uniform(-2.5, 2.5, size=(count, 2))], -1)
    dist = np.concatenate([rng.uniform(0.0, 1.2, count // 4), rng.uniform(1.0, 12.0, count - count // 4)])
    ang = rng.uniform(-np.pi, np.pi, size=count)
    p_d = s_a[:, :2] + dist[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
    s_d = np.concatenate([p_d, rng.uniform(-2, 2, size=(count, 2))], -1)
    return s_a, s_d


# ----------------------------------------------------------------------------------------------------
# structured model: exact mirror of the analytic attacker
# ----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "params",
    [
        TRUE,
        AttackerParams(5.0, 8.0, 1.0, 10.0),
        AttackerParams(22.7, 5.3, 0.7, 4.1),
        AttackerParams(8.0, 0.5, 1.0, 2.0),
    ],
)
def test_structured_model_matches_analytic_model(params: AttackerParams) -> None:
    rng = np.random.default_rng(0)
    s_a, s_d = _random_states(rng, 4000)
    s_a[0, :2] = 0.0  # attacker at the protected disk's centre
    s_d[1, :2] = s_a[1, :2]  # defender on top of the attacker
    model = nets.StructuredModel(params, U_A, C_A, DT)
    ref = AnalyticAttackerModel(params, U_A, C_A, DT)
    got = model.predict(s_a, s_d)
    assert got.dtype == np.float64 and got.shape == (4000, 4)
    np.testing.assert_allclose(got, ref.predict(s_a, s_d), rtol=0, atol=1e-12)
    # the four numbers read back; to_analytic gives the same predictions without torch
    back = model.params()
    assert np.allclose([back.k_ap, back.k_ad, back.r_safe, back.r_avo], [params.k_ap, params.k_ad,
                                                                          params.r_safe, params.r_avo])
    np.testing.assert_allclose(model.to_analytic().predict(s_a, s_d), got, atol=1e-12)
    # it satisfies the AttackerModel protocol the expert calls, also for batched leading shapes
    m: AttackerModel = model
    assert m.predict(s_a.reshape(40, 100, 4), s_d.reshape(40, 100, 4)).shape == (40, 100, 4)


def test_parameterisation_keeps_the_numbers_physical() -> None:
    model = nets.StructuredModel(TRUE, U_A, C_A, DT)
    with torch.no_grad():
        model.raw.add_(torch.tensor([-30.0, 5.0, 3.0, -20.0], dtype=torch.float64))
    p = model.params()
    assert p.k_ap > 0 and p.k_ad > 0 and p.r_safe > 0 and p.r_avo > p.r_safe
    model.set_params(TRUE)
    assert np.allclose(_rel_err(model), 0.0, atol=1e-14)
    with pytest.raises(ValueError):
        nets.StructuredModel(AttackerParams(17.5, 8.0, 2.0, 1.0), U_A, C_A, DT)


# ----------------------------------------------------------------------------------------------------
# gradients
# ----------------------------------------------------------------------------------------------------


def _loss_of_phi(model: nets.StructuredModel, batch: dict[str, np.ndarray]) -> Callable[[Tensor], Tensor]:
    s_a, s_d, s_n = (torch.tensor(batch[k]) for k in ("s_a", "s_d", "s_a_next"))

    def f(phi: Tensor) -> Tensor:
        raw = torch.stack([phi[0].log(), phi[1].log(), phi[2].log(), (phi[3] - phi[2]).log()])
        pred = torch.func.functional_call(model, {"raw": raw}, (s_a, s_d))
        return nets.weighted_sq_error(s_n - pred, model.loss_weights, "mean")

    return f


def test_loss_gradient_matches_finite_differences() -> None:
    batch = episode_transitions(np.random.default_rng(5), 400)
    model = nets.StructuredModel(AttackerParams(15.1, 9.3, 0.83, 8.1), U_A, C_A, DT)
    f = _loss_of_phi(model, batch)
    phi = torch.tensor([15.1, 9.3, 0.83, 8.1], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(f, (phi,), eps=1e-6, atol=1e-6, rtol=1e-4)
    # the model's own parameter (log space) agrees with the chain rule through the physical numbers
    loss = nets.model_loss(model, batch["s_a"], batch["s_d"], batch["s_a_next"], reduction="mean")
    loss.backward()
    g_phi = torch.autograd.grad(f(phi), phi)[0].detach().numpy()
    e = np.exp(model.raw.detach().numpy())
    # r_avo = r_safe + exp(raw_3): d/d raw_2 collects both r_safe and r_avo
    g_raw_expected = np.array([g_phi[0], g_phi[1], g_phi[2] + g_phi[3], g_phi[3]]) * e
    assert model.raw.grad is not None
    np.testing.assert_allclose(model.raw.grad.numpy(), g_raw_expected, rtol=1e-9)
    assert np.all(g_phi != 0.0)  # every one of the four numbers is informed by episode data


def test_gradients_are_finite_at_edge_cases() -> None:
    rng = np.random.default_rng(6)
    s_a, s_d = _random_states(rng, 400)
    s_a[0, :2] = 0.0  # at the origin
    s_d[1, :2] = s_a[1, :2]  # r = 0
    s_d[2, :2] = s_a[2, :2] + np.array([1.0, 0.0])  # r = r_safe exactly
    s_d[3, :2] = s_a[3, :2] + np.array([10.0, 0.0])  # r = r_avo exactly
    s_n = AnalyticAttackerModel(TRUE, U_A, C_A, DT).predict(s_a, s_d)
    for params in (TRUE, AttackerParams(12.0, 8.0, 1.0, 10.0)):
        model = nets.StructuredModel(params, U_A, C_A, DT)
        nets.model_loss(model, s_a, s_d, s_n + 0.01).backward()
        assert model.raw.grad is not None and torch.isfinite(model.raw.grad).all()
    fc = nets.FCModel(U_A, C_A, DT, seed=0)
    nets.model_loss(fc, s_a, s_d, s_n).backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in fc.parameters())


def test_default_model_weights_make_the_loss_the_squared_input_error() -> None:
    """An input error du over one step costs exactly |du|^2 (position and velocity half each)."""
    w = nets.default_model_weights(C_A, DT)
    rng = np.random.default_rng(7)
    p, v, u = rng.normal(size=(3, 50, 2))
    du = rng.normal(size=(50, 2))
    p1, v1 = integrate(p, v, u, C_A, DT)
    p2, v2 = integrate(p, v, u + du, C_A, DT)
    diff = torch.tensor(np.concatenate([p2 - p1, v2 - v1], -1))
    pos = nets.weighted_sq_error(diff[:, :2], torch.tensor(w[:2]))
    vel = nets.weighted_sq_error(diff[:, 2:], torch.tensor(w[2:]))
    np.testing.assert_allclose(float(pos), float((du**2).sum()) / 2, rtol=1e-9)
    np.testing.assert_allclose(float(vel), float((du**2).sum()) / 2, rtol=1e-9)


# ----------------------------------------------------------------------------------------------------
# learning: recovery of the attacker's four numbers, SN vs FCN
# ----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("truth", [TRUE, AttackerParams(8.0, 8.0, 1.0, 10.0)], ids=["k_ap=17.5", "k_ap=8"])
def test_structured_model_recovers_the_attacker_within_2000_transitions(truth: AttackerParams) -> None:
    """Streamed like training: one transition arrives, one Adam step (alpha_m, mini-batch 16) follows.

    Measured over 10 seeds (k_ap = 17.5, start +-30 %): every number is within 5 % after 54-376
    transitions (= steps) and stays there; after 2000 all are exact to < 1e-4.
    """
    truth_vec = np.array([truth.k_ap, truth.k_ad, truth.r_safe, truth.r_avo])
    data = episode_transitions(np.random.default_rng(1000), 2000, truth)
    start = nets.perturbed_params(truth, 0.3, np.random.default_rng(200))
    model = nets.StructuredModel(start, U_A, C_A, DT)
    assert _rel_err(model, truth_vec).max() > 0.1
    opt = nets.model_optimizer(model)
    assert opt.param_groups[0]["lr"] == nets.ALPHA_M == 0.01
    buf = model_buffer(4000)
    rng = np.random.default_rng(0)
    within_since: int | None = None
    for t in range(2000):
        buf.add(**{k: v[t] for k, v in data.items()})
        nets.model_train_step(model, opt, buf.sample(16, rng))
        ok = _rel_err(model, truth_vec).max() < 0.05
        within_since = (within_since or t + 1) if ok else None
    err = _rel_err(model, truth_vec)
    assert np.all(err < 0.05), f"final relative errors {err}"
    assert within_since is not None and within_since <= 1000, f"within 5 % since transition {within_since}"


def test_structured_model_loss_beats_the_fully_connected_one() -> None:
    """Paper Fig. 4a: on the same stream and mini-batches the SN's loss is below the FCN's early on."""
    data = episode_transitions(np.random.default_rng(1001), 600)
    held_out = episode_transitions(np.random.default_rng(9001), 1000)
    sn = nets.StructuredModel(nets.perturbed_params(TRUE, 0.3, np.random.default_rng(201)), U_A, C_A, DT)
    fc = nets.FCModel(U_A, C_A, DT, seed=1)
    o_sn, o_fc = nets.model_optimizer(sn), nets.model_optimizer(fc)
    buf = model_buffer(1000)
    rng = np.random.default_rng(1)

    def held_out_loss(m: nets.AttackerNet) -> float:
        with torch.no_grad():
            h = held_out
            loss = nets.model_loss(m, h["s_a"], h["s_d"], h["s_a_next"], reduction="mean")
        return float(loss)

    curve: list[tuple[int, float, float]] = []
    for step in range(601):
        if step in (0, 10, 30, 50, 100, 200, 400, 600):
            curve.append((step, held_out_loss(sn), held_out_loss(fc)))
        if step < len(data["s_a"]):
            buf.add(**{k: v[step] for k, v in data.items()})
        batch = buf.sample(16, rng)
        nets.model_train_step(sn, o_sn, batch)
        nets.model_train_step(fc, o_fc, batch)
    for step, l_sn, l_fc in curve:
        assert l_sn < l_fc, curve
        if step >= 30:
            assert l_sn < 0.1 * l_fc, curve
    assert curve[-1][1] < 1e-3 * curve[0][1]  # the SN has converged (to the exact numbers)


# ----------------------------------------------------------------------------------------------------
# actor
# ----------------------------------------------------------------------------------------------------


def test_actor_architecture_bounds_and_defaults() -> None:
    cfg = load_config()
    actor = nets.ActorNet.from_config(cfg, seed=0)
    dims = [(layer.in_features, layer.out_features) for layer in actor.linears()]
    assert dims == [(9, 18), (18, 18), (18, 5)]
    a_max = np.asarray(cfg.rates.a_max)
    np.testing.assert_allclose(actor.loss_weights.numpy(), 1.0 / a_max**2)
    assert nets.actor_optimizer(actor).param_groups[0]["lr"] == nets.ALPHA_PI == 0.001
    with torch.no_grad():
        for layer in actor.linears():
            layer.weight.mul_(50.0)  # saturate
    rng = np.random.default_rng(0)
    theta = rng.normal(size=(3, 6, 5)) * 10
    s_a = rng.normal(size=(3, 1, 4)) * 10
    out = actor.act(theta, s_a)
    assert out.shape == (3, 6, 5) and np.all(np.abs(out) <= a_max)
    # same seed, same network
    a1, a2 = nets.ActorNet.from_config(cfg, seed=3), nets.ActorNet.from_config(cfg, seed=3)
    assert all(torch.equal(p, q) for p, q in zip(a1.parameters(), a2.parameters(), strict=True))


def test_actor_imitation_reduces_the_weighted_loss() -> None:
    cfg = load_config()
    a_max = np.asarray(cfg.rates.a_max)
    rng = np.random.default_rng(1)
    theta = np.concatenate([rng.uniform(-8, 8, (512, 2)), rng.uniform(-3, 3, (512, 1)),
                            rng.uniform(0.3, 3, (512, 1)), rng.uniform(-5, 0, (512, 1))], -1)
    s_a = np.concatenate([rng.uniform(-12, 12, (512, 2)), rng.uniform(-2.5, 2.5, (512, 2))], -1)
    # a smooth "expert": move p_c toward the attacker, phi toward its bearing, hold the shape
    d = s_a[:, :2] - theta[:, :2]
    label = np.zeros((512, 5))
    label[:, :2] = np.clip(0.5 * d, -a_max[:2], a_max[:2])
    label[:, 2] = np.clip(np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - theta[:, 2]))), -1.5, 1.5)
    label[:, 4] = -0.5
    actor = nets.ActorNet.from_config(cfg, seed=0)
    opt = nets.make_optimizer(actor, lr=0.01)
    first = float(nets.actor_loss(actor, theta, s_a, label, reduction="mean").detach())
    for _ in range(300):
        i = rng.choice(512, 16, replace=False)
        nets.actor_train_step(actor, opt, {"theta": theta[i], "s_a": s_a[i], "theta_dot": label[i]})
    last = float(nets.actor_loss(actor, theta, s_a, label, reduction="mean").detach())
    assert last < 0.3 * first, (first, last)


def test_actor_export_round_trip(tmp_path: Path) -> None:
    cfg = load_config()
    actor = nets.ActorNet.from_config(cfg, input_transform="phi_sincos", seed=2)
    d = nets.actor_to_dict(actor)
    assert str(d["format"]) == "formpursuit.actor" and int(d["version"]) == 1
    assert str(d["activation"]) == "tanh" and d["W0"].shape == (10, 18)
    path = tmp_path / "actor.npz"
    nets.save_actor(actor, path)
    assert path.stat().st_size < 20_000
    with np.load(path, allow_pickle=False) as f:
        back = nets.actor_from_dict({k: f[k] for k in f.files})
    rng = np.random.default_rng(3)
    theta, s_a = rng.normal(size=(20, 5)), rng.normal(size=(20, 4)) * 5
    # exact: the same torch forward pass with the same float64 weights (the file keeps them bit for bit)
    np.testing.assert_array_equal(back.act(theta, s_a), actor.act(theta, s_a))
    assert torch.equal(back.in_scale, actor.in_scale) and back.input_transform == "phi_sincos"


def test_structured_params_export_round_trip(tmp_path: Path) -> None:
    model = nets.StructuredModel(AttackerParams(16.0, 7.5, 0.9, 9.0), U_A, C_A, DT)
    d = nets.structured_params_dict(model)
    assert {k: float(d[k]) for k in nets.PARAM_NAMES} == pytest.approx(
        {"k_ap": 16.0, "k_ad": 7.5, "r_safe": 0.9, "r_avo": 9.0}, rel=1e-12
    )
    nets.save_structured_params(model, tmp_path / "sn.npz")
    back = nets.load_structured_params(tmp_path / "sn.npz")
    assert back.params() == pytest.approx(model.params())
    assert (back.u_max, back.drag, back.dt) == (U_A, C_A, DT)


def test_fc_model_interface() -> None:
    fc = nets.FCModel(U_A, C_A, DT, seed=0)
    assert sum(p.numel() for p in fc.parameters()) == 8 * 16 + 16 + 16 * 4 + 4
    s_a, s_d = _random_states(np.random.default_rng(4), 10)
    out = fc.predict(s_a, s_d)
    assert out.shape == (10, 4) and out.dtype == np.float64
    np.testing.assert_array_equal(out, nets.FCModel(U_A, C_A, DT, seed=0).predict(s_a, s_d))
    # a fresh FCN predicts increments of a plausible one-step size
    assert np.abs(out - s_a).max() < 5.0
    with pytest.raises(ValueError):
        nets.make_optimizer(fc, 0.01, "rmsprop")  # type: ignore[arg-type]
