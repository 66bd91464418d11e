"""The expert's cost geometry (interval unions, capture cones, protected angle, alignment) and rollout."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from formpursuit.policies.cost import (
    Rollout,
    capture_half_width,
    rollout_cost,
    speed_ratio,
    step_cost,
    step_terms,
    union_measure,
    window_measure,
)
from formpursuit.settings.config import Config, load_config
from formpursuit.world.attacker import AnalyticAttackerModel, nearest_defender
from formpursuit.world.control import project_theta
from formpursuit.world.formation import formation, reference_velocity

PI = math.pi


@pytest.fixture(scope="module")
def cfg() -> Config:
    return load_config()


def only(cfg: Config, **weights: float) -> Config:
    """The configuration with every cost weight zero except the given ones."""
    keys = {f"expert.{k}": "0" for k in ("k_cap", "k_pro", "k_dis", "k_ali", "k_ene")}
    keys.update({f"expert.{k}": str(v) for k, v in weights.items()})
    return cfg.replace(**keys)


# ------------------------------------------------------------------------------------------------ unions


@pytest.mark.parametrize(
    ("b", "w", "expected"),
    [
        ([0.0], [0.5], 1.0),
        ([0.0, 2.0], [0.5, 0.5], 2.0),  # disjoint
        ([0.0, 0.6], [0.5, 0.5], 1.6),  # overlapping: [-0.5, 1.1]
        ([0.0, 0.1], [1.0, 0.2], 2.0),  # nested
        ([0.1, 0.0, 0.05], [0.2, 1.0, 0.1], 2.0),  # nested, unsorted
        ([PI - 0.1], [0.3], 0.6),  # wraps across +-pi
        ([PI, -PI + 0.2], [0.3, 0.3], 0.8),  # [pi - 0.3, pi + 0.5] across the cut
        ([7.0], [0.4], 0.8),  # centre outside [-pi, pi)
        ([1.0], [PI], 2 * PI),  # full circle
        ([0.0, PI], [PI / 2 + 0.1, PI / 2 + 0.1], 2 * PI),  # two halves overlap at both ends
        ([0.0, PI], [PI / 2, PI / 2], 2 * PI),  # two halves touching
        ([0.3, -1.0], [0.0, 0.0], 0.0),  # empty intervals
        ([0.0, 0.0], [0.5, 0.5], 1.0),  # identical
    ],
)
def test_union_measure_hand_cases(b: list[float], w: list[float], expected: float) -> None:
    assert union_measure(np.array(b), np.array(w)) == pytest.approx(expected, abs=1e-12)


def test_union_wrap_case_by_hand() -> None:
    # [2.5, 3.5] and [-3.5, -2.5] are the same arc around pi (length 1), plus [-0.1, 0.1].
    assert union_measure(np.array([3.0, -3.0, 0.0]), np.array([0.5, 0.5, 0.1])) == pytest.approx(
        2 * (PI - 2.5) + 0.2, abs=1e-12
    )
    # Disjoint copies across the cut: [2.9, 3.1] and [-3.1, -2.9] -> 0.2 + 0.2, not merged.
    assert union_measure(np.array([3.0, -3.0]), np.array([0.1, 0.1])) == pytest.approx(0.4, abs=1e-12)


@pytest.mark.parametrize(
    ("b", "w", "c", "h", "expected"),
    [
        ([0.0], [0.5], 0.0, 0.2, 0.4),  # window inside the interval
        ([0.0], [0.1], 0.0, 0.5, 0.2),  # interval inside the window
        ([1.0], [0.2], 0.0, 0.5, 0.0),  # disjoint
        ([0.4], [0.2], 0.0, 0.5, 0.3),  # partial: [0.2, 0.5]
        ([-PI + 0.2], [0.1], PI, 0.5, 0.2),  # window across +-pi holds the interval
        (
            [PI - 0.1],
            [0.3],
            -PI + 0.1,
            0.1,
            0.2,
        ),  # both across the cut: window [pi-0.2, pi+0.2] ∩ [pi-0.4, pi+0.2]
        ([0.0, 2.0], [0.5, 0.5], 1.0, PI, 2.0),  # h = pi is the whole circle
        ([2.0], [PI], -1.0, 0.7, 1.4),  # full interval covers any window
        ([0.3, -0.3], [0.2, 0.2], 0.0, 0.5, 0.8),  # two pieces, the gap (-0.1, 0.1) uncovered
    ],
)
def test_window_measure_hand_cases(
    b: list[float], w: list[float], c: float, h: float, expected: float
) -> None:
    assert window_measure(np.array(b), np.array(w), c, h) == pytest.approx(expected, abs=1e-12)


def test_unions_match_a_fine_grid() -> None:
    rng = np.random.default_rng(7)
    B, K = 60, 6
    b = rng.uniform(-8, 8, (B, K))
    w = rng.uniform(0, PI, (B, K)) * rng.uniform(0, 1, (B, 1)) ** 2  # from tiny to nearly full
    w[:4, 0] = PI
    w[4:8] = 0.0
    c = rng.uniform(-8, 8, B)
    h = rng.uniform(0, PI, B)
    h[:3] = PI
    grid = np.linspace(-PI, PI, 40_000, endpoint=False)
    step = 2 * PI / grid.size
    dist = np.abs(np.mod(grid - b[..., None] + PI, 2 * PI) - PI)  # [B, K, G]
    covered = (dist <= w[..., None]).any(axis=1)
    in_window = np.abs(np.mod(grid - c[:, None] + PI, 2 * PI) - PI) <= h[:, None]
    tol = 2 * K * step + 1e-9
    np.testing.assert_allclose(union_measure(b, w), covered.sum(-1) * step, atol=tol)
    np.testing.assert_allclose(window_measure(b, w, c, h), (covered & in_window).sum(-1) * step, atol=tol)


def test_unions_batch_shapes() -> None:
    rng = np.random.default_rng(1)
    b = rng.uniform(-PI, PI, (2, 3, 4))
    w = rng.uniform(0, 1, (2, 3, 4))
    u = union_measure(b, w)
    assert u.shape == (2, 3)
    np.testing.assert_allclose(u[1, 2], union_measure(b[1, 2], w[1, 2]))
    assert np.all((u >= 0) & (u <= 2 * PI + 1e-12))
    win = window_measure(b, w, np.zeros((2, 3)), 0.5)
    assert win.shape == (2, 3)
    assert np.all((win >= 0) & (win <= 1.0 + 1e-12) & (win <= u + 1e-12))


# ------------------------------------------------------------------------------------------------ cones


def test_capture_half_width_hand_cases(cfg: Config) -> None:
    lam = speed_ratio(cfg)
    assert lam == pytest.approx(0.8)
    assert capture_half_width(np.array(2.0), 1.0, "capture_disk") == pytest.approx(PI / 6)
    assert capture_half_width(np.array(2.0), 1.0, "speed_ratio", lam) == pytest.approx(
        PI / 6 + math.asin(0.8)
    )
    # Inside the capture disk every heading is covered, in both models.
    r = np.array([0.2, 1.0])
    np.testing.assert_allclose(capture_half_width(r, 1.0, "capture_disk"), [PI, PI])
    np.testing.assert_allclose(capture_half_width(r, 1.0, "speed_ratio", lam), [PI, PI])
    # Far away the cone tends to asin(lambda) (speed) or 0 (disk); it never exceeds pi.
    assert capture_half_width(np.array(1e6), 1.0, "speed_ratio", lam) == pytest.approx(
        math.asin(0.8), abs=1e-5
    )
    assert capture_half_width(np.array(1e6), 1.0, "capture_disk") == pytest.approx(0.0, abs=1e-5)
    rng = np.random.default_rng(0)
    half = capture_half_width(rng.uniform(0, 5, 1000), 1.0, "speed_ratio", 1.0)
    assert np.all(half <= PI) and np.all(half >= PI / 2)


def test_speed_ratio_cone_is_the_interception_condition() -> None:
    """A heading offset ``alpha`` is inside the cone iff ``r sin(alpha - asin(lambda)) <= r_cap``."""
    lam, r_cap = 0.8, 1.0
    for r in (1.5, 3.0, 10.0):
        half = float(capture_half_width(np.array(r), r_cap, "speed_ratio", lam))
        assert r * math.sin(half - math.asin(lam)) == pytest.approx(r_cap)


# ------------------------------------------------------------------------------------------------ terms


def test_phi_pro_full_when_no_defender_covers_the_disk(cfg: Config) -> None:
    p_a = np.array([10.0, 0.0])
    behind = np.array([[30.0, 1.0], [30.0, -1.0], [31.0, 0.0]])  # far side, cones point away from the disk
    t = step_terms(p_a, behind, cfg)
    assert t.phi_pro == pytest.approx(2 * math.asin(cfg.world.rho_p / 10.0))


@pytest.mark.parametrize("model", ["speed_ratio", "capture_disk"])
def test_phi_pro_zero_when_a_defender_blocks(cfg: Config, model: str) -> None:
    c = cfg.replace(**{"expert.capture_model": model})
    p_a = np.array([10.0, 0.0])
    blocker = np.array([[7.0, 0.0], [30.0, 0.0]])  # 3 m from the attacker on its line to the disk
    assert step_terms(p_a, blocker, c).phi_pro == pytest.approx(0.0, abs=1e-12)
    inside = np.array([[9.5, 0.0]])  # within r_cap
    assert step_terms(p_a, inside, c).phi_pro == pytest.approx(0.0, abs=1e-12)
    assert step_terms(p_a, inside, c).phi_cap == pytest.approx(2 * PI)


def test_phi_pro_partly_covered(cfg: Config) -> None:
    c = cfg.replace(**{"expert.capture_model": "capture_disk"})
    p_a = np.array([0.0, 10.0])  # disk seen at bearing -pi/2, half-width h = asin(0.2)
    h = math.asin(0.2)
    # A defender whose disk cone (half-width asin(1/r)) is centred at -pi/2 + h, covering half the window.
    r = 1 / math.sin(h / 2)  # cone half-width h / 2
    ang = -PI / 2 + h
    p_d = p_a + r * np.array([[math.cos(ang), math.sin(ang)]])
    assert step_terms(p_a, p_d, c).phi_pro == pytest.approx(1.5 * h)


def test_phi_cap_hand_cases(cfg: Config) -> None:
    disk = cfg.replace(**{"expert.capture_model": "capture_disk"})
    p_a = np.array([1.0, -2.0])
    one = p_a + np.array([[2.0, 0.0]])
    assert step_terms(p_a, one, disk).phi_cap == pytest.approx(PI / 3)
    two = p_a + np.array([[2.0, 0.0], [-2.0, 0.0]])
    assert step_terms(p_a, two, disk).phi_cap == pytest.approx(2 * PI / 3)
    overlapping = p_a + np.array([[2.0, 0.0], [2.0 * math.cos(0.5), 2.0 * math.sin(0.5)]])
    assert step_terms(p_a, overlapping, disk).phi_cap == pytest.approx(PI / 3 + 0.5)
    assert step_terms(p_a, one, cfg).phi_cap == pytest.approx(2 * (PI / 6 + math.asin(0.8)))
    ang = np.linspace(-PI, PI, 6, endpoint=False)
    ring = p_a + 1.5 * np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    assert step_terms(p_a, ring, cfg).phi_cap == pytest.approx(2 * PI)
    assert step_terms(p_a, ring, cfg).mean_dist == pytest.approx(1.5)


def test_phi_da_and_alignment(cfg: Config) -> None:
    p_d = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])  # centroid at the origin
    p_a = np.array([0.0, 5.0])
    assert step_terms(p_a, p_d, cfg).phi_da == pytest.approx(PI / 2)
    c = only(cfg, k_ali=2.0)
    zero = np.zeros(5)
    assert step_cost(p_a, p_d, np.array(PI / 2 + 0.3), zero, c) == pytest.approx(2.0 * 0.09)
    assert step_cost(p_a, p_d, np.array(PI / 2 + 0.3 - 4 * PI), zero, c) == pytest.approx(2.0 * 0.09)
    behind = np.array([-5.0, 0.01])  # phi_da just below pi; phi = -pi + 0.1 is 0.1 + ~0.002 away
    err = float(step_cost(behind, p_d, np.array(-PI + 0.1), zero, only(cfg, k_ali=1.0)))
    assert math.sqrt(err) == pytest.approx(0.1 + math.atan2(0.01, 5.0), abs=1e-9)


def test_step_cost_combines_the_terms(cfg: Config) -> None:
    rng = np.random.default_rng(3)
    p_a = rng.normal(size=(4, 2)) * 5
    p_d = rng.normal(size=(4, 6, 2)) * 3
    phi = rng.uniform(-PI, PI, 4)
    a = rng.uniform(-1, 1, (4, 5)) * np.asarray(cfg.rates.a_max)
    t = step_terms(p_a, p_d, cfg)
    e = cfg.expert
    ali = np.mod(phi - t.phi_da + PI, 2 * PI) - PI
    expected = (
        -e.k_cap * t.phi_cap**2
        + e.k_pro * t.phi_pro**2
        + e.k_dis * np.linalg.norm(p_d - p_a[:, None], axis=-1).mean(-1) ** 2
        + e.k_ali * ali**2
        + e.k_ene * ((a / np.asarray(cfg.rates.a_max)) ** 2).sum(-1)
    )
    np.testing.assert_allclose(step_cost(p_a, p_d, phi, a, cfg), expected)
    full = np.tile(np.asarray(cfg.rates.a_max), (4, 1))  # every rate at its bound: energy 5
    np.testing.assert_allclose(step_cost(p_a, p_d, phi, full, only(cfg, k_ene=1.0)), 5.0)


# ------------------------------------------------------------------------------------------------ rollout


@dataclass
class PassThrough:
    """A non-analytic model (takes the generic protocol path) that delegates to the analytic one."""

    inner: AnalyticAttackerModel
    calls: int = 0

    def predict(self, s_a: np.ndarray, s_d: np.ndarray) -> np.ndarray:
        assert s_a.shape[-1] == 4 and s_d.shape[-1] == 4
        self.calls += 1
        return self.inner.predict(s_a, s_d)


def manual_rollout(cfg: Config, theta0: np.ndarray, s_a0: np.ndarray, actions: np.ndarray, n: int) -> float:
    """The rollout of the module doc, one step at a time with the library's own pieces."""
    f, w = cfg.formation, cfg.world
    model = AnalyticAttackerModel.from_config(cfg.attacker, w.dt)
    theta, s_a, total = theta0.copy(), s_a0.copy(), 0.0
    for a in actions:
        slots = formation(theta, n)
        vel = reference_velocity(theta, a, n)
        k, _ = nearest_defender(s_a[:2], slots)
        s_a = model.predict(s_a, np.concatenate([slots[k], vel[k]]))
        theta = project_theta(theta + a * w.dt, f.zeta_min, f.zeta_max, f.beta_max)
        total += float(step_cost(s_a[:2], formation(theta, n), np.array(theta[2]), a, cfg))
    return total


def test_rollout_zero_actions_by_hand(cfg: Config) -> None:
    n = 6
    theta0 = np.array([0.5, -1.0, 0.4, 1.2, -1.5])
    s_a0 = np.array([6.0, 4.0, -1.5, -1.0])
    zeros = np.zeros((cfg.expert.n_p, 5))
    # Fully by hand: the slots never move; the attacker steps against the nearest of them.
    slots = formation(theta0, n)
    model = AnalyticAttackerModel.from_config(cfg.attacker, cfg.world.dt)
    s_a, expected = s_a0.copy(), 0.0
    for _ in range(cfg.expert.n_p):
        k = int(np.argmin(np.linalg.norm(slots - s_a[:2], axis=-1)))
        s_a = model.predict(s_a, np.concatenate([slots[k], np.zeros(2)]))
        t = step_terms(s_a[:2], slots, cfg)
        ali = (theta0[2] - t.phi_da + PI) % (2 * PI) - PI
        e = cfg.expert
        expected += float(
            -e.k_cap * t.phi_cap**2 + e.k_pro * t.phi_pro**2 + e.k_dis * t.mean_dist**2 + e.k_ali * ali**2
        )
    assert rollout_cost(theta0, s_a0, zeros, n, None, cfg) == pytest.approx(expected, rel=1e-12)
    assert manual_rollout(cfg, theta0, s_a0, zeros, n) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("n", [1, 2, 6])
def test_rollout_matches_step_by_step(cfg: Config, n: int) -> None:
    rng = np.random.default_rng(n)
    a_max = np.asarray(cfg.rates.a_max)
    model = PassThrough(AnalyticAttackerModel.from_config(cfg.attacker, cfg.world.dt))
    for _ in range(5):
        theta0 = np.array(
            [*rng.normal(size=2), rng.uniform(-PI, PI), rng.uniform(0.3, 3.0), rng.uniform(-6, 6)]
        )
        s_a0 = np.array([*rng.normal(size=2) * 4, *rng.normal(size=2)])
        actions = rng.uniform(-1, 1, (cfg.expert.n_p, 5)) * a_max
        expected = manual_rollout(cfg, theta0, s_a0, actions, n)
        assert rollout_cost(theta0, s_a0, actions, n, None, cfg) == pytest.approx(expected, rel=1e-10)
        assert rollout_cost(theta0, s_a0, actions, n, model, cfg) == pytest.approx(expected, rel=1e-10)
    assert model.calls == 5 * cfg.expert.n_p


def test_rollout_projects_every_step(cfg: Config) -> None:
    """Near ``zeta_min`` a shrink then a grow: the clip acts at the step, not on the summed rates."""
    f, dt = cfg.formation, cfg.world.dt
    ro = Rollout(cfg, 6)
    theta0 = np.array([0.0, 0.0, 0.0, f.zeta_min + 0.01, f.beta_max - 0.01])
    actions = np.zeros((cfg.expert.n_p, 5))
    actions[0, 3], actions[1:, 3] = -1.0, 1.0
    actions[0, 4], actions[1:, 4] = 2.0, -2.0
    th = ro.theta_trajectory(theta0, actions)
    z, b = theta0[3], theta0[4]
    for m in range(cfg.expert.n_p):
        z = min(max(z + actions[m, 3] * dt, f.zeta_min), f.zeta_max)
        b = min(max(b + actions[m, 4] * dt, -f.beta_max), f.beta_max)
        assert th[m + 1, 3] == pytest.approx(z)
        assert th[m + 1, 4] == pytest.approx(b)
    assert th[-1, 3] > f.zeta_min + 0.01 + 1e-6  # the summed rates would have ended at the start value


def test_rollout_slots_are_the_formation(cfg: Config) -> None:
    rng = np.random.default_rng(5)
    th = np.concatenate(
        [rng.normal(size=(4, 3, 3)), rng.uniform(0.3, 3, (4, 3, 1)), rng.normal(size=(4, 3, 1))], -1
    )
    for n in (1, 2, 5, 8):
        pd, pc = Rollout(cfg, n).slots(th)
        ref = formation(th, n)
        np.testing.assert_allclose(pd, ref[..., 0] + 1j * ref[..., 1], atol=1e-12)
        np.testing.assert_allclose(pc, th[..., 0] + 1j * th[..., 1])


def test_rollout_batch_shapes_and_broadcasting(cfg: Config) -> None:
    rng = np.random.default_rng(11)
    n_p = cfg.expert.n_p
    theta0 = np.array([0.0, 0.0, 0.3, 1.0, -1.0])
    s_a0 = np.array([4.0, 3.0, -1.0, 0.0])
    actions = rng.uniform(-1, 1, (2, 3, n_p, 5)) * np.asarray(cfg.rates.a_max)
    c = rollout_cost(theta0, s_a0, actions, 6, None, cfg)
    assert c.shape == (2, 3)
    full = rollout_cost(np.tile(theta0, (2, 3, 1)), np.tile(s_a0, (2, 3, 1)), actions, 6, None, cfg)
    np.testing.assert_allclose(c, full)
    assert c[1, 2] == pytest.approx(rollout_cost(theta0, s_a0, actions[1, 2], 6, None, cfg))
    with pytest.raises(ValueError, match="N_p"):
        rollout_cost(theta0, s_a0, actions[..., :2, :], 6, None, cfg)


def test_rollout_energy_is_normalised(cfg: Config) -> None:
    c = only(cfg, k_ene=1.0)
    a = np.tile(np.asarray(cfg.rates.a_max), (cfg.expert.n_p, 1)) * 0.5
    cost = rollout_cost(np.array([0, 0, 0, 1.0, 0]), np.array([5.0, 5, 0, 0]), a, 6, None, c)
    assert cost == pytest.approx(cfg.expert.n_p * 5 * 0.25)
