"""One test matrix for the world's equations: every path that evaluates one of them holds to its reference.

Each equation has one reference in ``src/formpursuit/world/``.  For each, the matrix checks the reference
against an oracle written here from the paper's formula (plain Python floats, one element at a time;
complex-step derivatives for the Jacobian), and every other path against the reference: the fast forms
beside it (complex numbers, the diagonal of the slots, the open-loop estimates), the torch path (the
structured model network), the one-robot agent's use and the batched simulator's use.  Inputs are seeded
random draws plus the edge cases: zero vectors, an attacker exactly at (or 1e-12 m from) the protected
disk's centre, a defender on top of the attacker, distances at ``r_safe`` and ``r_avo``, the saturation
boundary, theta at its bounds, ``phi`` across +-pi, team sizes 1..10.

Tolerance: 1e-12 relative (float64), with an absolute floor of 1e-12 times the quantity's own scale
(``u_max`` for inputs, the field for positions) where the reference is exactly zero.
"""

from __future__ import annotations

import cmath
import inspect
import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.policies.cost import Rollout
from formpursuit.robot.agent import DefenderAgent, neighbours_within, slot_reference
from formpursuit.settings.config import Config
from formpursuit.sim.batched import Outcome, State, step
from formpursuit.world.attacker import (
    G_FLOOR,
    AnalyticAttackerModel,
    AttackerParams,
    ComplexAttacker,
    attacker_input,
    avoidance_weight,
    eq1,
)
from formpursuit.world.compiled import KernelUnavailable
from formpursuit.world.control import (
    OpenLoopEstimates,
    advance_estimate,
    clip_rates,
    comm_graph,
    negotiation_for,
    negotiation_term,
    neighbours_of,
    own_slots,
    project_theta,
    tracking_input,
    tracking_velocity,
)
from formpursuit.world.dynamics import (
    EPS,
    clamp_position,
    clamp_to_field,
    integrate,
    saturate,
    scaled_unit,
    step_gains,
    torch_ops,
)
from formpursuit.world.formation import (
    ComplexFormation,
    formation,
    formation_jacobian,
    own_slot_reference,
    reference_velocity,
)
from formpursuit.world.intercept import LATE, SAMPLES

RTOL = 1e-12
PI = math.pi


def _simulator_kernels() -> list[str | None]:
    """The batched simulator's ways of computing a step: each named kernel it offers (``None``: it
    offers no choice)."""
    if "kernel" not in inspect.signature(step).parameters:
        return [None]
    from formpursuit.sim import batched

    return [k for k in getattr(batched, "KERNELS", ("numpy",)) if k != "auto"]


SIM_KERNELS = _simulator_kernels()
PARAMS = AttackerParams(k_ap=17.5, k_ad=8.0, r_safe=1.0, r_avo=10.0)
U_A, C_A, U_D, C_D, DT = 17.5, 7.0, 15.0, 7.5, 1 / 15
TEAM_SIZES = list(range(1, 11))


def close(got: Any, ref: Any, scale: float = 1.0) -> None:
    """``got`` equals ``ref`` to 1e-12 relative, or 1e-12 of ``scale`` absolute where ``ref`` is ~0."""
    np.testing.assert_allclose(np.asarray(got, dtype=np.float64), np.asarray(ref, dtype=np.float64),
                               rtol=RTOL, atol=RTOL * scale)


def wrap(a: float) -> float:
    return (a + PI) % (2 * PI) - PI


def torch_or_skip() -> Any:
    return pytest.importorskip("torch")


# ===================================================================================================
# Eq. 1: the avoidance weight g and the attacker's input
# ===================================================================================================


def oracle_g(r: float, r1: float, r2: float) -> float:
    """``g(r, r1, r2)`` of docs/paper.md #1, ``r <= r1`` evaluated at ``r1 (1 + G_FLOOR)``."""
    if r > r2:
        return 0.0
    x = max(r - r1, G_FLOOR * r1)
    return (1.0 + math.cos(PI * min(x / max(r2 - r1, EPS), 1.0))) / x


def oracle_eq1(pa: np.ndarray, pd: np.ndarray, p: AttackerParams, u_max: float) -> list[float]:
    ax, ay = float(pa[0]), float(pa[1])
    d_p = math.hypot(ax, ay)
    wx, wy = ax - float(pd[0]), ay - float(pd[1])
    r = math.hypot(wx, wy)
    g = oracle_g(r, p.r_safe, p.r_avo)
    ux = -p.k_ap * ax / max(d_p, EPS) + p.k_ad * wx / max(r, EPS) * g
    uy = -p.k_ap * ay / max(d_p, EPS) + p.k_ad * wy / max(r, EPS) * g
    s = min(1.0, u_max / max(math.hypot(ux, uy), EPS))
    return [ux * s, uy * s]


def _g_inputs() -> Iterator[tuple[str, np.ndarray, float, float]]:
    rng = np.random.default_rng(11)
    for r1, r2 in [(1.0, 10.0), (0.5, 3.0), (0.2, 2.0), (2.0, 2.0 + 1e-12)]:
        edges = [0.0, r1 * 0.5, r1, r1 * (1 + G_FLOOR / 2), r1 * (1 + G_FLOOR), r1 * (1 + 2 * G_FLOOR),
                 r2 * (1 - 1e-12), r2, r2 * (1 + 1e-12), 2 * r2]
        grid = np.linspace(0.0, 12.0, 2001)
        yield f"r1={r1},r2={r2}", np.concatenate([edges, grid, rng.uniform(0.0, 1.3 * r2, 500)]), r1, r2


G_CASES = list(_g_inputs())


@pytest.mark.parametrize("path", ["numpy", "torch"])
@pytest.mark.parametrize(("label", "r", "r1", "r2"), G_CASES, ids=[c[0] for c in G_CASES])
def test_avoidance_weight(path: str, label: str, r: np.ndarray, r1: float, r2: float) -> None:
    ref = avoidance_weight(r, r1, r2)
    scale = 2.0 / (G_FLOOR * r1)  # the largest value g takes
    if path == "numpy":
        close(ref, [oracle_g(float(x), r1, r2) for x in r], scale)
        assert np.all(np.isfinite(ref)) and np.all(ref >= 0)
    else:
        torch = torch_or_skip()
        got = avoidance_weight(torch.tensor(r), torch.tensor(r1, dtype=torch.float64),
                               torch.tensor(r2, dtype=torch.float64), torch_ops())
        # the same operations, but numpy's and torch's own cos: a few ulp (~1e-15) of 1 + cos, over x >=
        # G_FLOOR r1, where g ~ 0 (r near r2, 1 + cos(pi) cancels): 1e-15 of g's largest value
        np.testing.assert_allclose(got.numpy(), ref, rtol=1e-13, atol=1e-15 * scale)


def _eq1_cases() -> list[tuple[str, np.ndarray, np.ndarray, AttackerParams]]:
    """``(label, p_a [B, 2], p_d [B, 2], params)``: the nearest defender's position for each attacker."""
    rng = np.random.default_rng(1)
    B = 400
    pa = rng.uniform(-15, 15, (B, 2))
    dist = np.concatenate([rng.uniform(0.0, 1.2, B // 4), rng.uniform(1.0, 12.0, B - B // 4)])
    ang = rng.uniform(-PI, PI, B)
    pd = pa + dist[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
    cases = [("random", pa, pd, PARAMS),
             ("random, other numbers", pa, pd, AttackerParams(5.3, 22.0, 0.7, 4.1))]
    unit = np.stack([np.cos(ang), np.sin(ang)], -1)[:8]
    far = pa[:8] + 50.0 * unit
    cases.append(("attacker at the disk centre", np.zeros((8, 2)), far * 0.1, PARAMS))
    cases.append(("attacker 1e-12..1e-10 m from the centre", unit * np.logspace(-12, -10, 8)[:, None],
                  far, PARAMS))
    cases.append(("defender on the attacker", pa[:8], pa[:8].copy(), PARAMS))
    cases.append(("both at the centre", np.zeros((2, 2)), np.zeros((2, 2)), PARAMS))
    rs = np.array([PARAMS.r_safe, PARAMS.r_safe * (1 + G_FLOOR), PARAMS.r_avo, PARAMS.r_avo * (1 + 1e-12),
                   PARAMS.r_avo * (1 - 1e-12), 0.5 * PARAMS.r_safe])
    cases.append(("r at r_safe and r_avo", pa[:6], pa[:6] + rs[:, None] * unit[:6], PARAMS))
    # saturation boundary: no push (defender far), pull k_ap against u_max = 17.5
    for label, k_ap in [("|u| = u_max", U_A), ("|u| just below u_max", U_A * (1 - 1e-12)),
                        ("|u| just above u_max", U_A * (1 + 1e-12))]:
        cases.append((label, pa[:8], far, AttackerParams(k_ap, 8.0, 1.0, 10.0)))
    return cases


EQ1_CASES = _eq1_cases()
EQ1_IDS = [c[0] for c in EQ1_CASES]


def _eq1_numpy(pa: np.ndarray, pd: np.ndarray, p: AttackerParams) -> np.ndarray:
    return attacker_input(pa, pd, p, U_A)


def _eq1_torch(pa: np.ndarray, pd: np.ndarray, p: AttackerParams) -> np.ndarray:
    torch = torch_or_skip()
    k = [torch.tensor(x, dtype=torch.float64) for x in (p.k_ap, p.k_ad, p.r_safe, p.r_avo)]
    return np.asarray(eq1(torch.tensor(pa), torch.tensor(pd), *k, U_A, torch_ops()).numpy())


def _eq1_structured(pa: np.ndarray, pd: np.ndarray, p: AttackerParams) -> tuple[np.ndarray, AttackerParams]:
    """The structured model's control (its four numbers pass through log/exp, so compare with its own)."""
    torch = torch_or_skip()
    from formpursuit.learn.nets import StructuredModel

    model = StructuredModel(p, U_A, C_A, DT)
    s_a = torch.tensor(np.concatenate([pa, np.zeros_like(pa)], -1))
    s_d = torch.tensor(np.concatenate([pd, np.zeros_like(pd)], -1))
    with torch.no_grad():
        return np.asarray(model.control(s_a, s_d).numpy()), model.params()


class GivenRates(Policy):
    """A shape policy that returns fixed rates ``[B, n, 5]`` (for the episodes still active)."""

    def __init__(self, rates: np.ndarray) -> None:
        self.rates = rates

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        return PolicyAction(theta_dot=self.rates[obs.episode][:, : obs.theta.shape[1]], u=None)


def _make_state(dp: np.ndarray, dv: np.ndarray, ap: np.ndarray, av: np.ndarray, theta: np.ndarray) -> State:
    B = ap.shape[0]
    return State(defender_pos=dp, defender_vel=dv, attacker_pos=ap, attacker_vel=av, theta=theta,
                 outcome=np.full(B, Outcome.RUNNING, dtype=np.int64), end_step=np.zeros(B, dtype=np.int64))


def _eq1_sim(pa: np.ndarray, pd: np.ndarray, p: AttackerParams, cfg: Config) -> np.ndarray:
    """``StepInfo.attacker_input`` of the batched simulator, the given defender nearest, a second one 30 m
    further out on the same line."""
    B = pa.shape[0]
    away = pd - pa
    direction = away / np.maximum(np.linalg.norm(away, axis=-1, keepdims=True), 1e-300)
    direction[np.linalg.norm(away, axis=-1) == 0] = [1.0, 0.0]
    dp = np.stack([pd, pd + 30.0 * direction], axis=1)
    theta = np.tile([0.0, 0.0, 0.0, 1.0, 0.0], (B, 2, 1))
    state = _make_state(dp, np.zeros_like(dp), pa, np.zeros_like(pa), theta)
    c = cfg.replace(**{"attacker.u_max": str(U_A)})
    _, info = step(c, state, GivenRates(np.zeros((B, 2, 5))), np.random.default_rng(0), attacker_params=p)
    assert info.attacker_input is not None and info.nearest is not None
    assert np.all(info.nearest == 0)
    return info.attacker_input


@pytest.mark.parametrize("path", ["oracle", "torch", "structured_model", "batched_sim"])
@pytest.mark.parametrize(("label", "pa", "pd", "params"), EQ1_CASES, ids=EQ1_IDS)
def test_eq1_input(cfg: Config, path: str, label: str, pa: np.ndarray, pd: np.ndarray,
                   params: AttackerParams) -> None:
    ref = _eq1_numpy(pa, pd, params)
    assert np.all(np.isfinite(ref)) and np.all(np.linalg.norm(ref, axis=-1) <= U_A * (1 + 1e-15))
    if path == "oracle":
        close(ref, [oracle_eq1(a, d, params, U_A) for a, d in zip(pa, pd, strict=True)], U_A)
    elif path == "torch":
        close(_eq1_torch(pa, pd, params), ref, U_A)
    elif path == "structured_model":
        got, own = _eq1_structured(pa, pd, params)
        close(got, _eq1_numpy(pa, pd, own), U_A)
    else:
        close(_eq1_sim(pa, pd, params, cfg), ref, U_A)


def test_eq1_edges_by_hand() -> None:
    """The documented edge values: no pull at the disk's centre (and none of unit size just beside it),
    no push on top of the defender, saturation exactly at u_max."""
    far = np.array([[60.0, 0.0]])
    assert np.all(attacker_input(np.zeros((1, 2)), far, PARAMS, U_A) == 0.0)
    near = attacker_input(np.array([[1e-12, 0.0]]), far, PARAMS, U_A)
    close(near, [[-PARAMS.k_ap * 1e-12 / EPS, 0.0]], U_A)  # continuous below EPS (docs/paper.md #12)
    on_top = attacker_input(np.array([[5.0, 0.0]]), np.array([[5.0, 0.0]]), PARAMS, U_A)
    close(on_top, [[-PARAMS.k_ap, 0.0]], U_A)
    close(saturate(np.array([[3.0 * U_A, 4.0 * U_A]]), U_A), [[0.6 * U_A, 0.8 * U_A]], U_A)


# ===================================================================================================
# Saturation, the exact step, and one attacker step (eq. 1 + step) through every path
# ===================================================================================================


def _sat_cases() -> list[tuple[str, np.ndarray, float]]:
    rng = np.random.default_rng(2)
    u_max = 15.0
    cases = [("random", rng.normal(scale=20.0, size=(300, 2)), u_max)]
    cases.append(("zero", np.zeros((3, 2)), u_max))
    ang = rng.uniform(-PI, PI, 6)
    unit = np.stack([np.cos(ang), np.sin(ang)], -1)
    cases.append(("on the boundary", np.array([[u_max, 0.0], [0.0, -u_max]]), u_max))
    for f in (1 - 1e-12, 1 + 1e-12, 1e-12, 1e6):
        cases.append((f"|u| = {f:g} u_max", unit * u_max * f, u_max))
    return cases


SAT_CASES = _sat_cases()


@pytest.mark.parametrize("path", ["oracle", "torch"])
@pytest.mark.parametrize(("label", "u", "u_max"), SAT_CASES, ids=[c[0] for c in SAT_CASES])
def test_saturation(path: str, label: str, u: np.ndarray, u_max: float) -> None:
    ref = saturate(u, u_max)
    if path == "oracle":
        scale = [min(1.0, u_max / max(math.hypot(x, y), EPS)) for x, y in u]
        exp = [[x * s, y * s] for (x, y), s in zip(u, scale, strict=True)]
        close(ref, exp, u_max)
        assert np.all(np.linalg.norm(ref, axis=-1) <= u_max * (1 + 1e-15))
    else:
        torch = torch_or_skip()
        close(saturate(torch.tensor(u), u_max, torch_ops()).numpy(), ref, u_max)


def test_scaled_unit_is_the_one_direction_rule() -> None:
    """``gain x / max(|x|, EPS)``: unit length times gain above EPS, zero at zero, linear below EPS."""
    x = np.array([[3.0, 4.0], [0.0, 0.0], [3e-12, -4e-12]])
    close(scaled_unit(x, 2.0), [[1.2, 1.6], [0.0, 0.0], [2 * 3e-12 / EPS, -2 * 4e-12 / EPS]], 2.0)


STEP_WORLDS = [(C_A, DT), (C_D, DT), (C_A, 4 / 15), (7.5 / 4, 1 / 15), (0.5, 0.3)]


@pytest.mark.parametrize("path", ["oracle", "torch"])
@pytest.mark.parametrize(("drag", "dt"), STEP_WORLDS)
def test_exact_step(path: str, drag: float, dt: float) -> None:
    rng = np.random.default_rng(3)
    p, v, u = rng.normal(size=(3, 64, 2)) * np.array([5.0, 2.0, 15.0])[:, None, None]
    v[:4] = 0.0
    u[4:8] = 0.0
    p[8:10] = v[8:10] = u[8:10] = 0.0
    ref_p, ref_v = integrate(p, v, u, drag, dt)
    if path == "oracle":
        e = math.exp(-drag * dt)
        exp_v = u / drag + (v - u / drag) * e
        exp_p = p + u / drag * dt + (v - u / drag) * (1 - e) / drag
        close(ref_v, exp_v, 2.0)
        close(ref_p, exp_p, 10.0)
    else:
        torch = torch_or_skip()
        tp, tv = integrate(torch.tensor(p), torch.tensor(v), torch.tensor(u), drag, dt)
        close(tp.numpy(), ref_p, 10.0)
        close(tv.numpy(), ref_v, 2.0)


@pytest.mark.parametrize(("drag", "dt"), STEP_WORLDS)
def test_step_gains_forms_agree(drag: float, dt: float) -> None:
    """The integrator's ``1 - e^{-C dt}`` and the loss weights' ``-expm1(-C dt)`` are the same numbers."""
    a, b = step_gains(drag, dt), step_gains(drag, dt, expm1=True)
    for x, y in zip(a, b, strict=True):
        assert x == pytest.approx(y, rel=1e-14)
    b_v = (1 - math.exp(-drag * dt)) / drag
    close([a.b_v, a.b_p], [b_v, (dt - b_v) / drag], dt)


def _attacker_states(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    s_a = np.concatenate([rng.uniform(-15, 15, (count, 2)), rng.uniform(-2.5, 2.5, (count, 2))], -1)
    dist = np.concatenate([rng.uniform(0.0, 1.2, count // 4), rng.uniform(1.0, 12.0, count - count // 4)])
    ang = rng.uniform(-PI, PI, count)
    p_d = s_a[:, :2] + dist[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
    s_d = np.concatenate([p_d, rng.uniform(-2, 2, (count, 2))], -1)
    s_a[0, :2] = 0.0  # at the disk centre
    s_a[1, :2] = [1e-12, -3e-12]  # below EPS from it
    s_d[2, :2] = s_a[2, :2]  # defender on the attacker
    s_a[3, 2:] = 2.5 * np.array([0.6, 0.8])  # at top speed
    return s_a, s_d


def _step_complex(model: AnalyticAttackerModel, s_a: np.ndarray, s_d: np.ndarray) -> np.ndarray:
    fast = ComplexAttacker(model, 1)
    pd = (s_d[:, 0] + 1j * s_d[:, 1])[:, None, None]
    pa, va = fast.steps(s_a[:, 0] + 1j * s_a[:, 1], s_a[:, 2] + 1j * s_a[:, 3], pd, 1)
    return np.stack([pa.real, pa.imag, va.real, va.imag], -1)


def _step_structured(model: AnalyticAttackerModel, s_a: np.ndarray, s_d: np.ndarray) -> np.ndarray:
    """The structured network's forward pass with exactly the reference's four numbers (the log/exp round
    trip of its parameters is bypassed so the comparison is of the formulas alone)."""
    torch = torch_or_skip()
    from formpursuit.learn.nets import StructuredModel

    net = StructuredModel(model.params, model.u_max, model.drag, model.dt)
    p = model.params
    phi = torch.tensor([p.k_ap, p.k_ad, p.r_safe, p.r_avo], dtype=torch.float64)
    net.phi = lambda: phi  # type: ignore[method-assign]
    with torch.no_grad():
        return np.asarray(net(torch.tensor(s_a), torch.tensor(s_d)).numpy())


@pytest.mark.parametrize("path", ["complex", "structured_model", "to_analytic"])
@pytest.mark.parametrize(
    "params", [PARAMS, AttackerParams(5.0, 8.0, 1.0, 10.0), AttackerParams(22.7, 5.3, 0.7, 4.1)]
)
@pytest.mark.parametrize("dt", [DT, 4 / 15])
def test_attacker_step(path: str, params: AttackerParams, dt: float) -> None:
    model = AnalyticAttackerModel(params, U_A, C_A, dt)
    s_a, s_d = _attacker_states(np.random.default_rng(4), 600)
    ref = model.predict(s_a, s_d)
    scale = 20.0
    if path == "complex":
        close(_step_complex(model, s_a, s_d), ref, scale)
    elif path == "structured_model":
        close(_step_structured(model, s_a, s_d), ref, scale)
    else:
        torch_or_skip()
        from formpursuit.learn.nets import StructuredModel

        net = StructuredModel(params, U_A, C_A, dt)
        close(net.to_analytic().predict(s_a, s_d), net.predict(s_a, s_d), scale)


@pytest.mark.parametrize("n", TEAM_SIZES)
def test_attacker_steps_against_nearest_slot(n: int) -> None:
    """The expert's recursion: several steps, each against the nearest of ``n`` moving slots."""
    model = AnalyticAttackerModel(PARAMS, U_A, C_A, DT)
    rng = np.random.default_rng(100 + n)
    B, steps = 50, 5
    s_a, _ = _attacker_states(rng, B)
    slots = s_a[:, None, None, :2] + rng.uniform(-6, 6, (B, steps, n, 2))
    ref, sa = [], s_a.copy()
    for m in range(steps):
        d = np.linalg.norm(slots[:, m] - sa[:, None, :2], axis=-1)
        near = slots[np.arange(B), m, d.argmin(-1)]
        sa = model.predict(sa, np.concatenate([near, np.zeros_like(near)], -1))
        ref.append(sa[:, :2])
    fast = ComplexAttacker(model, n)
    out = np.empty((B, steps), dtype=np.complex128)
    pd = slots[..., 0] + 1j * slots[..., 1]
    fast.steps(s_a[:, 0] + 1j * s_a[:, 1], s_a[:, 2] + 1j * s_a[:, 3], pd, steps, out=out)
    close(np.stack([out.real, out.imag], -1), np.stack(ref, 1), 20.0)


# ===================================================================================================
# F(theta, n), its Jacobian and the reference velocity
# ===================================================================================================


def oracle_formation(theta: Any, n: int) -> list[tuple[Any, Any]]:
    """Slots of docs/paper.md #2 by the recursion, on real or complex numbers (for the complex step)."""
    pcx, pcy, phi, zeta, beta = theta
    q = [(0.0 * zeta, 0.0 * zeta)]
    for i in range(2, n + 1):
        psi = phi + PI / 2 + (2 * i - n - 2) * beta / (2 * (n - 1))
        q.append((q[-1][0] + zeta * cmath.cos(psi), q[-1][1] + zeta * cmath.sin(psi)))
    mx = sum(x for x, _ in q) / n
    my = sum(y for _, y in q) / n
    return [(pcx + x - mx, pcy + y - my) for x, y in q]


def oracle_jacobian(theta: np.ndarray, n: int) -> np.ndarray:
    """``dF / dtheta`` by the complex step: exact to rounding, no difference quotient."""
    h = 1e-30
    out = np.zeros((n, 2, 5))
    for k in range(5):
        th = [complex(x) for x in theta]
        th[k] += 1j * h
        out[:, :, k] = np.array([[c.imag / h for c in slot] for slot in oracle_formation(th, n)])
    return out


def theta_cases(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    """``[K, 5]`` estimates: random, and at every bound and convention point."""
    k = 40
    rnd = np.stack([rng.uniform(-10, 10, k), rng.uniform(-10, 10, k), rng.uniform(-PI, PI, k),
                    rng.uniform(0.3, 3.0, k), rng.uniform(-2 * PI, 2 * PI, k)], -1)
    ring = -2 * PI * (n - 1) / n
    edges = np.array([
        [0.0, 0.0, 0.0, 1.0, 0.0],  # straight line
        [1.0, -2.0, PI - 1e-15, 0.3, -2 * PI],  # phi at the cut, zeta_min, beta at -beta_max
        [1.0, -2.0, -PI, 3.0, 2 * PI],  # zeta_max, beta at +beta_max
        [3.0, 4.0, 0.3, 1.5, ring],  # closed ring
        [0.0, 0.0, 0.0, 0.0, 0.0],  # all zero (zero spacing: every slot on p_c)
    ])
    return {"random": rnd, "bounds and conventions": edges}


@pytest.mark.parametrize("n", TEAM_SIZES)
def test_formation_paths(n: int) -> None:
    rng = np.random.default_rng(n)
    for label, theta in theta_cases(rng, n).items():
        ref = formation(theta, n)
        assert ref.shape == (theta.shape[0], n, 2), label
        oracle = np.array([[[complex(x).real, complex(y).real] for x, y in oracle_formation(t, n)]
                           for t in theta])
        close(ref, oracle, 10.0)
        pts, pc = ComplexFormation(n)(theta)  # the expert's rollout
        close(np.stack([pts.real, pts.imag], -1), ref, 10.0)
        close(np.stack([pc.real, pc.imag], -1), theta[:, :2], 10.0)
        for slot in range(n):  # the one-robot agent's reference
            for t, full in zip(theta[:5], ref[:5], strict=True):
                close(slot_reference(t, np.zeros(5), n, slot)[0], full[slot], 10.0)


@pytest.mark.parametrize("n", TEAM_SIZES)
def test_formation_jacobian_and_reference_velocity(n: int) -> None:
    rng = np.random.default_rng(20 + n)
    for label, theta in theta_cases(rng, n).items():
        jac = formation_jacobian(theta, n)
        oracle = np.stack([oracle_jacobian(t, n) for t in theta])
        close(jac, oracle, 10.0 * n)
        rate = rng.normal(size=theta.shape) * [1, 1, 0.5, 0.3, 1]
        rate[0] = 0.0
        vel = reference_velocity(theta, rate, n)
        close(vel, np.einsum("bidk,bk->bid", oracle, rate), 10.0 * n)
        assert vel.shape == (theta.shape[0], n, 2), label
        for slot in range(n):
            for t, r, full in zip(theta[:5], rate[:5], vel[:5], strict=True):
                close(slot_reference(t, r, n, slot)[1], full[slot], 10.0 * n)


@pytest.mark.parametrize("n", TEAM_SIZES)
def test_own_slot_reference_is_the_diagonal(n: int) -> None:
    """Each defender's own slot of its own estimate (the simulator's fast path) against the reference."""
    rng = np.random.default_rng(40 + n)
    cases = theta_cases(rng, n)
    theta = np.concatenate([cases["random"][: 4 * n], cases["bounds and conventions"]])
    theta = theta[: (theta.shape[0] // n) * n].reshape(-1, n, 5)
    rate = rng.normal(size=theta.shape)
    ref, vel = own_slot_reference(theta, rate)
    idx = np.arange(n)
    close(ref, formation(theta, n)[:, idx, idx], 10.0)
    close(vel, reference_velocity(theta, rate, n)[:, idx, idx], 10.0 * n)
    a, b = own_slots(theta, rate)  # exact: own_slots is own_slot_reference (the same numpy calls)
    np.testing.assert_array_equal(a, ref)
    np.testing.assert_array_equal(b, vel)


# ===================================================================================================
# The projection of theta
# ===================================================================================================

ZMIN, ZMAX, BMAX = 0.3, 3.0, 2 * PI


def oracle_project(t: np.ndarray) -> list[float]:
    return [float(t[0]), float(t[1]), wrap(float(t[2])), min(max(float(t[3]), ZMIN), ZMAX),
            min(max(float(t[4]), -BMAX), BMAX)]


def _projection_inputs() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``(theta [K, 5], rates [K, N, 5])``."""
    rng = np.random.default_rng(5)
    k, steps = 200, 6
    theta = np.stack([rng.normal(size=k) * 5, rng.normal(size=k) * 5, rng.uniform(-PI, PI, k),
                      rng.uniform(ZMIN, ZMAX, k), rng.uniform(-BMAX, BMAX, k)], -1)
    rates = rng.uniform(-1, 1, (k, steps, 5)) * [2.0, 2.0, 3.0, 3.0, 6.0]
    bound = theta[:8].copy()
    bound[:, 3] = [ZMIN, ZMAX, ZMIN, ZMAX, ZMIN, ZMAX, ZMIN, ZMAX]
    bound[:, 4] = [BMAX, -BMAX, -BMAX, BMAX, 0.0, 0.0, BMAX, -BMAX]
    bound[:, 2] = [PI - 1e-3, -PI, -PI + 1e-3, PI - 1e-12, 0.0, 0.0, 3.0, -3.0]
    push = np.zeros((8, steps, 5))
    push[..., 3] = np.sign(bound[:, 3:4] - 1.0) * 2.0  # outward along zeta
    push[..., 4] = np.sign(bound[:, 4:5] + 1e-9) * 5.0  # outward along beta
    push[..., 2] = np.where(bound[:, 2:3] > 0, 1.0, -1.0) * 0.6  # phi across the cut
    return {"random": (theta, rates), "theta at its bounds, pushed out": (bound, push)}


PROJ = _projection_inputs()


@pytest.mark.parametrize("path", ["oracle", "open_loop_estimates", "advance_estimate"])
@pytest.mark.parametrize("label", list(PROJ))
def test_projection(path: str, label: str) -> None:
    theta, rates = PROJ[label]
    ref = project_theta(theta, ZMIN, ZMAX, BMAX)
    if path == "oracle":
        close(ref, [oracle_project(t) for t in theta], 10.0)
        return
    # reference trajectory: one advance_estimate per step
    traj, th = [theta], theta
    for m in range(rates.shape[1]):
        th, applied = advance_estimate(th, rates[:, m], DT, ZMIN, ZMAX, BMAX)
        traj.append(th)
        if path == "advance_estimate":
            close(th, [oracle_project(t) for t in traj[-2] + rates[:, m] * DT], 10.0)
            moved = th - traj[-2]
            moved[:, 2] = [wrap(a - b) for a, b in zip(th[:, 2], traj[-2][:, 2], strict=True)]
            close(applied * DT, moved, 10.0)  # the rate it really moved by (phi through the wrap)
    if path == "open_loop_estimates":
        fast = OpenLoopEstimates(DT, ZMIN, ZMAX, BMAX)(theta, rates)  # the expert's rollout
        ref_traj = np.stack(traj, 1)
        close(fast[..., [0, 1, 3, 4]], ref_traj[..., [0, 1, 3, 4]], 10.0)
        dphi = np.vectorize(wrap)(fast[..., 2] - ref_traj[..., 2])  # phi is left unwrapped there
        close(dphi, np.zeros_like(dphi), PI)


def test_rollout_uses_the_fast_paths(cfg: Config) -> None:
    """The expert's rollout calls the world's fast paths: its slots, estimates and first attacker step
    equal the references."""
    rng = np.random.default_rng(6)
    f = cfg.formation
    for n in (1, 2, 6, 10):
        ro = Rollout(cfg, n)
        theta0 = np.stack([rng.normal(size=20), rng.normal(size=20), rng.uniform(-PI, PI, 20),
                           rng.uniform(f.zeta_min, f.zeta_max, 20),
                           rng.uniform(-f.beta_max, f.beta_max, 20)], -1)
        actions = rng.uniform(-1, 1, (20, cfg.expert.n_p, 5)) * np.asarray(cfg.rates.a_max) * 3
        th = ro.theta_trajectory(theta0, actions)
        th_ref, t = [theta0], theta0
        for m in range(cfg.expert.n_p):
            t = project_theta(t + actions[:, m] * ro.dt, f.zeta_min, f.zeta_max, f.beta_max)
            th_ref.append(t)
        close(th[..., 3:], np.stack(th_ref, 1)[..., 3:], 10.0)
        pts, _ = ro.slots(theta0)
        close(np.stack([pts.real, pts.imag], -1), formation(theta0, n), 10.0)
        s_a0, _ = _attacker_states(rng, 20)
        st = ro.start(theta0, s_a0)
        assert st is not None
        slots = formation(theta0, n)
        near = slots[np.arange(20), np.linalg.norm(slots - s_a0[:, None, :2], axis=-1).argmin(-1)]
        model = AnalyticAttackerModel.from_config(cfg.attacker, ro.dt)
        ref = model.predict(s_a0, np.concatenate([near, np.zeros_like(near)], -1))
        close(np.stack([st.pa.real, st.pa.imag, st.va.real, st.va.imag], -1), ref, 20.0)


# ===================================================================================================
# Eq. 3 (negotiation), eq. 2 (tracking), the wall clamp
# ===================================================================================================


def oracle_negotiation(theta: np.ndarray, adj: np.ndarray, c_neg: float) -> np.ndarray:
    n = theta.shape[0]
    out = np.zeros((n, 5))
    for i in range(n):
        for j in range(n):
            if adj[i, j]:
                d = [float(theta[j, k] - theta[i, k]) for k in range(5)]
                d[2] = wrap(float(theta[j, 2]) - float(theta[i, 2]))
                out[i] += np.array(d) * c_neg
    return out


def _team(rng: np.random.Generator, n: int, spread: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    p = rng.uniform(-spread, spread, (n, 2))
    theta = np.stack([rng.normal(size=n) * 3, rng.normal(size=n) * 3, rng.uniform(-PI, PI, n),
                      rng.uniform(ZMIN, ZMAX, n), rng.uniform(-BMAX, BMAX, n)], -1)
    return p, theta


@pytest.mark.parametrize("n", TEAM_SIZES)
@pytest.mark.parametrize("path", ["oracle", "negotiation_for", "agent_neighbours"])
def test_negotiation(n: int, path: str) -> None:
    rng = np.random.default_rng(60 + n)
    r_com, c_neg = 4.0, 1.5
    for trial in range(6):
        p, theta = _team(rng, n, spread=[1.0, 4.0, 40.0][trial % 3])
        if trial == 3:
            theta[:, 2] = rng.choice([-1.0, 1.0], n) * (PI - rng.uniform(0, 0.1, n))  # phi around the cut
        if trial == 4 and n > 1:
            p[1] = p[0] + [r_com, 0.0]  # exactly r_com apart: not neighbours
        adj = comm_graph(p, r_com)
        ref = negotiation_term(theta, adj, c_neg)
        if path == "oracle":
            close(ref, oracle_negotiation(theta, adj, c_neg), 30.0)
            exp_adj = [[i != j and math.hypot(*(p[i] - p[j])) < r_com for j in range(n)] for i in range(n)]
            np.testing.assert_array_equal(adj, exp_adj)
            continue
        for i in range(n):
            others = [j for j in range(n) if j != i]
            if path == "negotiation_for":
                keep = np.flatnonzero(neighbours_of(p[i], p[others], r_com))
                got = negotiation_for(theta[i], theta[others][keep], c_neg)
            else:
                nb = [(p[j], theta[j]) for j in others]
                kept = neighbours_within(p[i], nb, r_com)
                assert kept == [k for k, j in enumerate(others) if adj[i, j]]
                got = negotiation_for(theta[i], np.array([nb[k][1] for k in kept]).reshape(-1, 5), c_neg)
            # the same sum, bit for bit: exact, the neighbours' differences (phi's through the fmod wrap)
            # summed in index order by the same numpy reduction over j (non-neighbours there add zeros)
            np.testing.assert_array_equal(got, ref[i])


def oracle_tracking(p: np.ndarray, pr: np.ndarray, vr: np.ndarray, k_p: float, drag: float,
                    u_max: float) -> list[float]:
    ux = drag * (k_p * (float(pr[0]) - float(p[0])) + float(vr[0]))
    uy = drag * (k_p * (float(pr[1]) - float(p[1])) + float(vr[1]))
    s = min(1.0, u_max / max(math.hypot(ux, uy), EPS))
    return [ux * s, uy * s]


def _tracking_cases() -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(7)
    p, pr, vr = rng.normal(size=(3, 200, 2)) * np.array([5.0, 5.0, 1.0])[:, None, None]
    on = p[:4].copy()
    boundary = np.array([[U_D / (C_D * 3.0), 0.0], [0.0, -U_D / (C_D * 3.0)]])  # |C k_p e| = u_max
    return {
        "random": (p, pr, vr),
        "on the reference, at rest": (on, on.copy(), np.zeros_like(on)),
        "saturation boundary": (np.zeros((2, 2)), boundary, np.zeros((2, 2))),
        "just beyond it": (np.zeros((2, 2)), boundary * (1 + 1e-12), np.zeros((2, 2))),
    }


TRACK = _tracking_cases()


@pytest.mark.parametrize("label", list(TRACK))
def test_tracking_law(label: str) -> None:
    p, pr, vr = TRACK[label]
    k_p = 3.0
    ref = tracking_input(p, pr, vr, k_p, C_D, U_D)
    close(ref, [oracle_tracking(*row, k_p, C_D, U_D) for row in zip(p, pr, vr, strict=True)], U_D)
    close(tracking_velocity(p, pr, vr, k_p), k_p * (pr - p) + vr, 10.0)
    assert np.all(np.linalg.norm(ref, axis=-1) <= U_D * (1 + 1e-15))


def _wall_cases() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(8)
    hx, hy = 10.0, 15.0
    p = rng.uniform(-1.3, 1.3, (300, 2)) * [hx, hy]
    v = rng.normal(size=(300, 2))
    edges = np.array([[hx, 0.0], [-hx, hy], [hx * (1 + 1e-15), -hy * (1 + 1e-15)], [11.0, -16.0], [0.0, 0.0]])
    return np.concatenate([p, edges]), np.concatenate([v, [[1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [-1.0, 1.0],
                                                            [0.0, 0.0]]])


@pytest.mark.parametrize("path", ["oracle", "clamp_position"])
def test_wall_clamp(path: str) -> None:
    p, v = _wall_cases()
    hx, hy = 10.0, 15.0
    ref_p, ref_v = clamp_to_field(p, v, hx, hy)
    if path == "oracle":  # exact: comparisons and copies only
        lim = (hx, hy)
        exp_p = [[min(lim[k], max(-lim[k], x[k])) for k in range(2)] for x in p]
        exp_v = [[0.0 if (x[k] > lim[k] and w[k] > 0) or (x[k] < -lim[k] and w[k] < 0) else w[k]
                  for k in range(2)] for x, w in zip(p, v, strict=True)]
        np.testing.assert_array_equal(ref_p, exp_p)
        np.testing.assert_array_equal(ref_v, exp_v)
    else:  # what the simulator node applies to its unicycle poses
        np.testing.assert_array_equal(clamp_position(p, hx, hy), ref_p)


# ===================================================================================================
# The batched simulator's and the one-robot agent's use of all of them
# ===================================================================================================


def last_line_oracle(cfg: Config, dp: np.ndarray, ap: np.ndarray, heard: np.ndarray,
                     slots: np.ndarray) -> list[Any]:
    """The last line of one episode, from ``world.intercept``'s module doc, one defender and one instant at
    a time: ``None`` for a defender that keeps its slot, else its point ``[2]`` (``slots``: each one's own
    slot of its estimate before the step)."""
    w, d, a = cfg.world, cfg.defender, cfg.attacker
    n = len(dp)
    r = math.hypot(ap[0], ap[1])
    t_b = max(r - w.rho_p, 0.0) / a.v_max
    horizon = cfg.defence.last_line_s
    if not (horizon > 0 and t_b <= horizon):
        return [None] * n
    e = -ap / r
    rank, aims, covers, slot_covers = [], [], [], []
    for i in range(n):
        best: tuple[float, float, np.ndarray] | None = None
        least: tuple[float, float, np.ndarray] | None = None
        for k in range(SAMPLES):
            t = t_b * (1.0 if k == SAMPLES - 1 else k * (1.0 / (SAMPLES - 1)))
            q = ap + e * (a.v_max * t)
            late = math.hypot(*(q - dp[i])) - w.r_cap - d.v_max * t
            if math.hypot(*(q - dp[i])) - w.r_cap <= 0.0 and len(covers) == i:
                covers.append(True)
            if math.hypot(*(q - slots[i])) - w.r_cap <= 0.0 and len(slot_covers) == i:
                slot_covers.append(True)
            if late <= 0.0 and best is None:
                best = (t, late, q)
            if least is None or late < least[1]:
                least = (LATE + late, late, q)
        assert least is not None
        if len(covers) == i:
            covers.append(False)
        if len(slot_covers) == i:
            slot_covers.append(False)
        score, margin, q = best if best is not None else least
        rank.append((score, margin, dp[i, 0], dp[i, 1]))
        aims.append(q)
    mates = [[j for j in range(n) if j != i and heard[i, j]] for i in range(n)]
    return [aims[i] if not (covers[i] and slot_covers[i]) and not any(covers[j] for j in mates[i])
            and not any(rank[j] < rank[i] for j in mates[i]) else None for i in range(n)]


def reference_step(cfg: Config, state: State, rates: np.ndarray) -> tuple[np.ndarray, ...]:
    """One simulator step composed from the references alone (``formation`` rather than the diagonal)."""
    w, d, a, f = cfg.world, cfg.defender, cfg.attacker, cfg.formation
    B, n = state.theta.shape[:2]
    theta_dot = clip_rates(rates, np.asarray(cfg.rates.a_max))
    theta_dot = theta_dot + negotiation_term(state.theta, comm_graph(state.defender_pos, w.r_com),
                                             cfg.negotiation.c_neg)
    theta, applied = advance_estimate(state.theta, theta_dot, w.dt, f.zeta_min, f.zeta_max, f.beta_max)
    p_ref = np.empty((B, n, 2))
    v_ref = np.empty((B, n, 2))
    for b in range(B):
        for i in range(n):
            p_ref[b, i] = formation(theta[b, i], n)[i]
            v_ref[b, i] = reference_velocity(theta[b, i], applied[b, i], n)[i]
        heard = comm_graph(state.defender_pos[b], w.r_com)
        for i, aim in enumerate(last_line_oracle(cfg, state.defender_pos[b], state.attacker_pos[b], heard,
                                                 p_ref[b].copy())):
            if aim is not None:
                p_ref[b, i], v_ref[b, i] = aim, 0.0
    u = tracking_input(state.defender_pos, p_ref, v_ref, d.k_p, d.drag, d.u_max)
    dist = np.linalg.norm(state.defender_pos - state.attacker_pos[:, None], axis=-1)
    near = state.defender_pos[np.arange(B), dist.argmin(-1)]
    ua = attacker_input(state.attacker_pos, near, AttackerParams.from_config(a), a.u_max)
    dp, dv = integrate(state.defender_pos, state.defender_vel, u, d.drag, w.dt)
    ap, av = integrate(state.attacker_pos, state.attacker_vel, ua, a.drag, w.dt)
    if w.walls:
        dp, dv = clamp_to_field(dp, dv, w.field_x / 2, w.field_y / 2)
        ap, av = clamp_to_field(ap, av, w.field_x / 2, w.field_y / 2)
    return dp, dv, ap, av, theta, ua


def _random_state(cfg: Config, rng: np.random.Generator, B: int, n: int) -> tuple[State, np.ndarray]:
    hx, hy = cfg.world.field_x / 2, cfg.world.field_y / 2
    centre = rng.uniform(-0.9, 0.9, (B, 1, 2)) * [hx, hy]
    dp = centre + rng.uniform(-3, 3, (B, n, 2))
    dv = rng.normal(size=(B, n, 2))
    ap = centre[:, 0] + rng.uniform(-8, 8, (B, 2))
    av = rng.normal(size=(B, 2))
    # against the walls, moving outward (the clamp acts when walls are on)
    dp[0, 0] = [hx - 1e-3, 0.0]
    dv[0, 0] = [2.0, 0.0]
    ap[1] = [0.0, -hy + 1e-3]
    av[1] = [0.0, -2.5]
    ap[3] = [3.0, 1.0]  # 0.46 s from the disk: someone takes the last line
    ap[4] = [-2.5, -4.0]  # 1.5 s from it, with the team spread around it
    dp[4] = ap[4] + rng.uniform(-4, 4, (n, 2))
    f = cfg.formation
    centroid = dp.mean(1)
    theta = np.stack([centroid[:, 0, None] + rng.normal(size=(B, n)),
                      centroid[:, 1, None] + rng.normal(size=(B, n)),
                      rng.uniform(-PI, PI, (B, n)),
                      rng.uniform(f.zeta_min, f.zeta_max, (B, n)),
                      rng.uniform(-f.beta_max, f.beta_max, (B, n))], -1)
    theta[2, :, 3] = f.zeta_min  # at a bound, pushed out below
    rates = rng.uniform(-1.5, 1.5, (B, n, 5)) * np.asarray(cfg.rates.a_max)  # some beyond a_max
    rates[2, :, 3] = -np.asarray(cfg.rates.a_max)[3]
    return _make_state(dp, dv, ap, av, theta), rates


@pytest.mark.parametrize("kernel", SIM_KERNELS)
@pytest.mark.parametrize("walls", [False, True])
@pytest.mark.parametrize("n", TEAM_SIZES)
def test_batched_simulator_step(cfg: Config, n: int, walls: bool, kernel: str | None) -> None:
    c = cfg.replace(**{"world.walls": str(walls).lower()})
    state, rates = _random_state(c, np.random.default_rng(80 + n), 12, n)
    kw = {} if kernel is None else {"kernel": kernel}
    try:
        new, info = step(c, state, GivenRates(rates), np.random.default_rng(0), **kw)
    except KernelUnavailable as exc:  # a compiled kernel without its compiler on this machine
        pytest.skip(str(exc))
    dp, dv, ap, av, theta, ua = reference_step(c, state, rates)
    slots = np.array([[formation(theta[b, i], n)[i] for i in range(n)] for b in range(12)])
    took = [aim is not None for b in range(12)
            for aim in last_line_oracle(c, state.defender_pos[b], state.attacker_pos[b],
                                        comm_graph(state.defender_pos[b], c.world.r_com), slots[b])]
    assert 1 <= sum(took) < len(took)  # the last line was exercised, and so were the slots
    close(new.defender_pos, dp, 20.0)
    close(new.defender_vel, dv, 2.0)
    close(new.attacker_pos, ap, 20.0)
    close(new.attacker_vel, av, 2.5)
    close(new.theta, theta, 10.0)
    close(info.attacker_input, ua, c.attacker.u_max)
    if walls:
        assert new.defender_pos[0, 0, 0] == c.world.field_x / 2 and new.defender_vel[0, 0, 0] == 0.0
        assert new.attacker_pos[1, 1] == -c.world.field_y / 2 and new.attacker_vel[1, 1] == 0.0


@pytest.mark.parametrize("n", TEAM_SIZES)
def test_agent_tick(cfg: Config, n: int) -> None:
    """One defender's tick (what a robot node runs) against the references composed for that defender."""
    rng = np.random.default_rng(120 + n)
    state, rates = _random_state(cfg, rng, 5, n)
    took = 0
    w, d, f = cfg.world, cfg.defender, cfg.formation
    for b in range(5):
        p, v, theta = state.defender_pos[b], state.defender_vel[b], state.theta[b]
        s_a = np.concatenate([state.attacker_pos[b], state.attacker_vel[b]])
        adj = comm_graph(p, w.r_com)
        for i in range(n):
            agent = DefenderAgent(cfg, n, i, GivenRates(rates[b : b + 1, i : i + 1]), theta[i])
            nb = [(p[j], theta[j]) for j in range(n) if j != i]
            res = agent.tick(p[i], v[i], s_a, nb, w.dt, rng)
            rate = clip_rates(rates[b, i], np.asarray(cfg.rates.a_max))
            rate = rate + negotiation_term(theta, adj, cfg.negotiation.c_neg)[i]
            th, applied = advance_estimate(theta[i], rate, w.dt, f.zeta_min, f.zeta_max, f.beta_max)
            p_ref = formation(th, n)[i]
            v_ref = reference_velocity(th, applied, n)[i]
            slots = np.array([formation(advance_estimate(theta[j], clip_rates(rates[b, j], np.asarray(
                cfg.rates.a_max)) + negotiation_term(theta, adj, cfg.negotiation.c_neg)[j], w.dt, f.zeta_min,
                f.zeta_max, f.beta_max)[0], n)[j] for j in range(n)])  # each one's slot reference of the tick
            aim = last_line_oracle(cfg, p, state.attacker_pos[b], adj, slots)[i]
            assert res.last_line == (aim is not None)
            if aim is not None:
                p_ref, v_ref = aim, np.zeros(2)
                took += 1
            close(res.theta_dot, rate, 10.0)
            close(res.theta, th, 10.0)
            close(res.p_ref, p_ref, 20.0)
            close(res.v_ref, v_ref, 10.0 * n)
            close(res.u, tracking_input(p[i], p_ref, v_ref, d.k_p, d.drag, d.u_max), d.u_max)
            close(res.v_des, tracking_velocity(p[i], p_ref, v_ref, d.k_p), 20.0)
    assert took >= 1  # the last line was exercised
