"""The expert's two cost kernels: the scalar forms equal their array forms (as plain Python, on every
machine), the compiled rollout costs equal the numpy ones to rounding, and the compiled and numpy experts
take the same decisions from the same random stream (where numba is installed)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from formpursuit.policies import cost
from formpursuit.policies.base import Observation
from formpursuit.policies.expert import ExpertPolicy
from formpursuit.policies.registry import make_policy
from formpursuit.settings.config import Config, load_config
from formpursuit.sim.batched import episode_rngs, initial_state, run_batch
from formpursuit.world import attacker, compiled, control, formation
from formpursuit.world.attacker import AnalyticAttackerModel, AttackerParams, ComplexAttacker
from formpursuit.world.formation import ComplexFormation, _coefficients

needs_numba = pytest.mark.skipif(not compiled.AVAILABLE, reason="numba is not installed (extra 'fast')")

CONFIG_DIR = Path(__file__).resolve().parents[1] / "config"

COST_RTOL = 1e-12
"""Relative bound between the two kernels' costs (measured: below 1e-15 on this project's machines; the
difference is numpy's own arctan2/arcsin/abs against libm's and BLAS sums, a few ulps per term)."""


def py(fn):  # type: ignore[no-untyped-def]
    """The plain-Python form, whether or not this process has compiled it."""
    return compiled.python_form(fn)


def coefficients(n: int) -> tuple[np.ndarray, np.ndarray]:
    return _coefficients(n) if n > 1 else (np.zeros(0), np.zeros((1, 0)))


# ---------------------------------------------------------------------------------------------------------
# Scalar forms against their array forms, as plain Python
# ---------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("k", [1, 2, 4, 6, 9])
def test_covered_scalar_is_the_array_form(k: int) -> None:
    """Same sorts, clips and sums in the same order: the same numbers bit for bit, also for full circles,
    empty intervals and empty windows."""
    rng = np.random.default_rng(k)
    rows = 300
    start = rng.uniform(0, cost.TWO_PI, (rows, k))
    length = rng.uniform(0, cost.TWO_PI, (rows, k)) ** 2 / cost.TWO_PI
    width = rng.uniform(0, cost.TWO_PI, rows)
    length[:20] = cost.TWO_PI  # full circles
    length[20:40] = 0.0
    width[40:60] = 0.0
    width[60:80] = cost.TWO_PI
    ref = cost._covered(start, length, width)
    s, e = np.empty(k), np.empty(k)
    got = [py(cost.covered_scalar)(start[j], length[j], width[j], s, e) for j in range(rows)]
    # exact: sorts (they only move numbers), min, max, + and -; numpy's (pairwise) sum of the gaps has one
    # fixed order on every CPU
    np.testing.assert_array_equal(got, ref)


def test_fmod_two_pi_is_fmod() -> None:
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(0, 4 * cost.TWO_PI, 5000), rng.uniform(-30, 60, 500),
                        [0.0, cost.TWO_PI, 2 * cost.TWO_PI, 4 * cost.TWO_PI, np.nextafter(cost.TWO_PI, 0)]])
    got = [py(cost.fmod_two_pi)(v) for v in x]
    np.testing.assert_array_equal(got, np.fmod(x, cost.TWO_PI))  # exact: fmod and Sterbenz steps don't round


@pytest.mark.parametrize("bounded", [False, True])
def test_open_loop_scalar_is_the_array_form(bounded: bool) -> None:
    """One rollout at a time (the array form's projection check then sees only that rollout): equal bit
    for bit, with and without the step-by-step projection."""
    cfg = load_config()
    f, n_p, n_c = cfg.formation, cfg.expert.n_p, cfg.expert.n_c
    est = control.OpenLoopEstimates(0.1, f.zeta_min, f.zeta_max, f.beta_max)
    hold = np.minimum(np.arange(n_p), n_c - 1)
    rng = np.random.default_rng(int(bounded))
    th = np.empty((n_p + 1, 5))
    for _ in range(100):
        theta0 = rng.normal(size=5) * [3, 3, 4, 0.2, 1] + [0, 0, 0, (f.zeta_min + f.zeta_max) / 2, 0]
        scale = 30.0 if bounded else 0.1
        controls = rng.normal(size=n_c * 5) * scale
        ref = est(theta0, controls.reshape(n_c, 5)[hold])
        py(control.open_loop_scalar)(theta0, controls, hold.astype(np.int64), est.constants(), th)
        # exact: +, *, min and max in the same order (np.cumsum adds in sequence, as the form does)
        np.testing.assert_array_equal(th, ref)


@pytest.mark.parametrize("n", [1, 2, 4, 6, 10])
def test_slots_scalar_is_the_formation(n: int) -> None:
    """The slots of ComplexFormation and of the reference F(theta, n); to rounding (their matrix products
    are BLAS sums), the centroid exactly."""
    rng = np.random.default_rng(n)
    theta = rng.normal(size=(100, 5)) * [3, 3, 4, 1, 2]
    pd, _ = ComplexFormation(n)(theta)
    ref = formation.formation(theta, n)
    c, m = coefficients(n)
    xs, ys = np.empty(n), np.empty(n)
    for b in range(100):
        py(formation.slots_scalar)(theta[b], c, m, xs, ys)
        np.testing.assert_allclose(xs + 1j * ys, pd[b], rtol=0, atol=1e-13)
        np.testing.assert_allclose(np.stack([xs, ys], -1), ref[b], rtol=0, atol=1e-13)
        assert math.isclose(xs.mean(), theta[b, 0], abs_tol=1e-13)


def test_attacker_scalar_step_is_eq1() -> None:
    """nearest_scalar picks argmin's slot; complex_step_scalar is ComplexAttacker's step and the reference
    eq. 1 with the exact step (AnalyticAttackerModel.predict), also on top of a slot and at the disk's
    centre."""
    cfg = load_config()
    n = 6
    model = AnalyticAttackerModel.from_config(cfg.attacker, cfg.world.dt)
    fast = ComplexAttacker(model, n)
    rng = np.random.default_rng(3)
    pa = rng.normal(size=(200, 2)) * 4
    va = rng.normal(size=(200, 2))
    pd = rng.normal(size=(200, n, 2)) * 4
    pd[:10, 2] = pa[:10]  # the attacker on top of a slot
    pa[10:20] = 0.0  # at the protected disk's centre
    pd[20:30, 4] = pd[20:30, 1]  # two slots at the same point
    consts = np.array(fast.consts)
    idx, dist = attacker.nearest_defender(pa, pd)
    pa_c, va_c = fast.steps(pa[:, 0] + 1j * pa[:, 1], va[:, 0] + 1j * va[:, 1],
                            (pd[..., 0] + 1j * pd[..., 1])[:, None, :], 1)
    r = np.empty(n)
    for b in range(200):
        j = py(attacker.nearest_scalar)(pa[b, 0], pa[b, 1], pd[b, :, 0], pd[b, :, 1], r)
        assert j == idx[b]
        np.testing.assert_allclose(r, np.linalg.norm(pd[b] - pa[b], axis=-1), rtol=1e-15, atol=0)
        got = py(attacker.complex_step_scalar)(pa[b, 0], pa[b, 1], va[b, 0], va[b, 1], pd[b, j, 0],
                                               pd[b, j, 1], r[j], consts)
        np.testing.assert_allclose(got, [pa_c[b].real, pa_c[b].imag, va_c[b].real, va_c[b].imag],
                                   rtol=1e-13, atol=1e-13)
        ref = model.predict(np.concatenate([pa[b], va[b]]), np.concatenate([pd[b, j], [0.0, 0.0]]))
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
    assert dist[:10].max() == 0.0


@pytest.mark.parametrize(("n", "capture_model"),
                         [(1, "speed_ratio"), (4, "capture_disk"), (6, "speed_ratio")])
def test_terms_scalar_is_the_array_form(n: int, capture_model: str) -> None:
    """The step terms to rounding (numpy's arctan2 and arcsin against libm's), with attackers inside the
    capture radius, on a slot, inside the protected disk and at its centre."""
    cfg = load_config(overrides=[f"expert.capture_model={capture_model}"])
    w = cfg.world
    rng = np.random.default_rng(n)
    rows = 300
    pa = rng.normal(size=(rows, 2)) * 6
    pd = rng.normal(size=(rows, n, 2)) * 6
    pd[:30, 0] = pa[:30] + rng.normal(size=(30, 2)) * w.r_cap / 3  # inside the capture radius
    pd[30:40, -1] = pa[30:40]  # on a slot
    pa[40:50] *= w.rho_p / np.linalg.norm(pa[40:50], axis=-1, keepdims=True) / 2  # inside the disk
    pa[50:55] = 0.0
    pc = pd.mean(axis=-2)
    cpa, cpd, cpc = (x[..., 0] + 1j * x[..., 1] for x in (pa, pd, pc))
    add = cost._half_width_add(cfg)
    ref = cost._terms_complex(cpa, cpd, cpc, w.r_cap, w.rho_p, add)
    geometry = np.array([w.r_cap, w.rho_p, add])
    r, scratch = np.empty(n), np.empty((5, n))
    for b in range(rows):
        py(attacker.nearest_scalar)(pa[b, 0], pa[b, 1], pd[b, :, 0], pd[b, :, 1], r)
        got = py(cost.terms_scalar)(pa[b, 0], pa[b, 1], pd[b, :, 0], pd[b, :, 1], r, pc[b, 0], pc[b, 1],
                                    geometry, scratch)
        want = [ref.phi_cap[b], ref.phi_pro[b], ref.phi_da[b], ref.mean_dist[b]]
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12, err_msg=f"row {b}")


# ---------------------------------------------------------------------------------------------------------
# The compiled rollout costs against the numpy ones
# ---------------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def compiled_expert() -> ExpertPolicy:
    """Compile the cost kernel once for this module (numba compiles it on its first call)."""
    pol = ExpertPolicy(load_config(), kernel="compiled")
    ro = pol.rollout(6)
    theta0 = np.array([[0.0, 0.0, 0.0, 1.0, 0.0]])
    ro.cost_compiled(theta0, ro.start_compiled(theta0, np.ones((1, 4))), np.zeros((1, 1, pol.hi.size)))
    return pol


def random_problems(cfg: Config, n: int, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Estimates and attacker states drawn from seeded initial states, mixed with edge cases: attackers
    within the capture radius of a slot, estimates with zero spacing (every slot of the start at one
    point), the attacker at the disk's centre."""
    rngs = episode_rngs(seed, count)
    st = initial_state(cfg, n, rngs)
    theta = st.theta[:, 0].copy()
    sa = np.concatenate([st.attacker_pos, st.attacker_vel], axis=-1)
    rng = np.random.default_rng(seed)
    theta[:, 2] += rng.normal(size=count)
    theta[:, 4] = rng.uniform(-cfg.formation.beta_max, cfg.formation.beta_max, count)
    k = count // 6
    slots = formation.formation(theta[:k], n)
    sa[:k, :2] = slots[:, -1] + rng.normal(size=(k, 2)) * cfg.world.r_cap / 3  # inside the capture radius
    theta[k : 2 * k, 3] = 0.0  # coincident slots at the start
    sa[2 * k : 2 * k + 3, :2] = 0.0
    sa[:, 2:] = rng.normal(size=(count, 2)) * cfg.attacker.v_max / 2
    return theta, sa


@needs_numba
@pytest.mark.parametrize(("config", "n"), [(None, 6), (None, 4), ("lab.yaml", 6), ("lab.yaml", 4), (None, 1)])
def test_compiled_costs_equal_the_numpy_costs(compiled_expert: ExpertPolicy, config: str | None,
                                              n: int) -> None:
    cfg = load_config(CONFIG_DIR / config if config else None)
    num = ExpertPolicy(cfg, kernel="numpy").rollout(n)
    com = ExpertPolicy(cfg, kernel="compiled").rollout(n)
    assert (num.kernel, com.kernel) == ("numpy", "compiled")
    theta, sa = random_problems(cfg, n, 120, seed=n)
    rng = np.random.default_rng(7)
    lo, hi = -np.tile(num.a_max, cfg.expert.n_c), np.tile(num.a_max, cfg.expert.n_c)
    x = rng.uniform(lo, hi, size=(120, 5, lo.size))
    x[:, 0] *= 1e-3  # near-zero rates
    x[:, 1] = np.where(rng.uniform(size=lo.size) < 0.5, lo, hi)  # at the bounds: zeta and beta clip
    ref = num.cost(theta[:, None], sa[:, None], num.expand(x.reshape(120, 5, cfg.expert.n_c, 5)))
    got = com.cost_compiled(theta, com.start_compiled(theta, sa), x)
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, ref, rtol=COST_RTOL, atol=COST_RTOL * np.abs(ref).max())
    start = num.start(theta, sa)
    assert start is not None
    first = com.start_compiled(theta, sa)
    np.testing.assert_allclose(first[:, 0] + 1j * first[:, 1], start.pa, rtol=0, atol=1e-12)
    np.testing.assert_allclose(first[:, 2] + 1j * first[:, 3], start.va, rtol=0, atol=1e-12)


@needs_numba
def test_compiled_costs_follow_the_learned_model(compiled_expert: ExpertPolicy) -> None:
    """A structured model's four numbers (expert+actor's predictor) take the compiled path too."""
    cfg = load_config()
    model = AnalyticAttackerModel(AttackerParams(0.8, 2.5, 0.4, 1.9), cfg.attacker.u_max, cfg.attacker.drag,
                                  cfg.world.dt)
    num = cost.Rollout(cfg, 6, model, "numpy")
    com = cost.Rollout(cfg, 6, model, "compiled")
    theta, sa = random_problems(cfg, 6, 60, seed=11)
    x = np.random.default_rng(2).uniform(-1, 1, size=(60, 5, cfg.expert.n_c, 5)) * num.a_max
    ref = num.cost(theta[:, None], sa[:, None], num.expand(x))
    got = com.cost_compiled(theta, com.start_compiled(theta, sa), x)
    np.testing.assert_allclose(got, ref, rtol=COST_RTOL, atol=COST_RTOL * np.abs(ref).max())


class WrappedModel:
    """An attacker model that is not eq. 1's class (a learned network would be one)."""

    def __init__(self, inner: AnalyticAttackerModel) -> None:
        self.inner = inner

    def predict(self, s_a: np.ndarray, s_d: np.ndarray) -> np.ndarray:
        return self.inner.predict(s_a, s_d)


@needs_numba
def test_other_attacker_models_stay_on_numpy(compiled_expert: ExpertPolicy) -> None:
    cfg = load_config()
    model = WrappedModel(AnalyticAttackerModel.from_config(cfg.attacker, cfg.world.dt))
    pol = ExpertPolicy(cfg, model=model, kernel="compiled")
    assert pol.kernel == "compiled" and pol.rollout(6).kernel == "numpy"
    pol.set_model(AnalyticAttackerModel.from_config(cfg.attacker, cfg.world.dt))
    assert pol.rollout(6).kernel == "compiled"


# ---------------------------------------------------------------------------------------------------------
# The experts' decisions
# ---------------------------------------------------------------------------------------------------------


def mid_episode_observation(cfg: Config, n: int, episodes: int, steps: int, seed: int) -> Observation:
    """States a few steps into seeded episodes driven by the schedule (a cheap, moving formation)."""
    pol = make_policy("schedule", cfg)
    res = run_batch(cfg, pol, n, seed=seed, episodes=episodes, record=True, kernel="numpy")
    traj = res.trajectories
    assert traj is not None
    t = min(steps, traj.t.size - 1)
    return Observation(
        theta=traj.theta[:, t].astype(np.float64),
        attacker=np.concatenate([traj.attacker_pos[:, t], traj.attacker_vel[:, t]], -1).astype(np.float64),
        defender_pos=traj.defender_pos[:, t].astype(np.float64),
        defender_vel=traj.defender_vel[:, t].astype(np.float64),
        episode=np.arange(episodes),
        step=t,
    )


@needs_numba
@pytest.mark.parametrize(("config", "n"), [(None, 6), ("lab.yaml", 4)])
def test_compiled_and_numpy_experts_decide_alike(compiled_expert: ExpertPolicy, config: str | None,
                                                 n: int) -> None:
    """Same seeds, same particles (the random stream is untouched), same decisions on a seeded set of
    start and mid-episode states, over three decisions of each episode (warm starts included)."""
    cfg = load_config(CONFIG_DIR / config if config else None)
    observations = [mid_episode_observation(cfg, n, 40, t, seed=5) for t in (0, 30)]
    num, com = ExpertPolicy(cfg, kernel="numpy"), ExpertPolicy(cfg, kernel="compiled")
    assert num.kernel == "numpy" and com.kernel == "compiled"
    for obs in observations:
        rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
        num.reset(40, n, rng_a)
        com.reset(40, n, rng_b)
        for _ in range(3):
            a = num.act(obs, rng_a).theta_dot
            b = com.act(obs, rng_b).theta_dot
            # exact: a decision is a particle, made by the same numpy PSO from the same draws; the costs only
            # rank the particles, and they differ by <= COST_RTOL, so only a near-tie could pick another one
            # (none here: also equal with numpy's transcendental functions 4 ulp off and another BLAS kernel)
            np.testing.assert_array_equal(a, b)
            assert num.last_cost is not None and com.last_cost is not None
            np.testing.assert_allclose(com.last_cost, num.last_cost, rtol=COST_RTOL, atol=1e-12)
        assert rng_a.bit_generator.state == rng_b.bit_generator.state  # the same draws were made
        np.testing.assert_array_equal(num.memory, com.memory)  # exact: the decisions' particles, as above


@needs_numba
def test_evaluate_runs_the_expert_on_the_chosen_kernel(compiled_expert: ExpertPolicy) -> None:
    """--kernel reaches the expert through the registry; both kernels end the episodes alike."""
    from formpursuit.evaluation.evaluate import evaluate

    cfg = load_config()
    assert make_policy("expert", cfg, kernel="numpy").kernel == "numpy"  # type: ignore[attr-defined]
    assert make_policy("expert", cfg, kernel="compiled").kernel == "compiled"  # type: ignore[attr-defined]
    make_policy("schedule", cfg, kernel="compiled")  # a policy without a kernel of its own ignores it
    runs = [evaluate(cfg, "expert", 6, 3, seed=1, progress=False, kernel=k) for k in ("numpy", "compiled")]
    assert [r.kernel for r in runs] == ["numpy", "compiled"]
    # exact: discrete; the experts' decisions coincide (above) and the two runs' states agree to below 1e-12
    # to the end (measured with numpy's transcendental functions 4 ulp off libm's, as on AVX-512 CPUs)
    np.testing.assert_array_equal(runs[0].outcome, runs[1].outcome)
    np.testing.assert_array_equal(runs[0].end_step, runs[1].end_step)


def test_compiled_expert_without_numba_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(compiled, "AVAILABLE", False)
    monkeypatch.setattr(compiled, "_compiled", False)
    with pytest.raises(compiled.KernelUnavailable, match="needs numba"):
        ExpertPolicy(load_config(), kernel="compiled")
    assert ExpertPolicy(load_config()).kernel == "numpy"  # auto falls back
    with pytest.raises(ValueError, match="kernel must be one of"):
        ExpertPolicy(load_config(), kernel="gpu")
