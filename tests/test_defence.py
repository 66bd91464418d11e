"""The defender step (formpursuit.world.defence): its two forms agree, and a robot's view of it is the
team's.

The scalar form (what the compiled kernel runs) is held to the array form (the reference) as plain Python
on every machine and compiled where numba is.  Exact where the two do only IEEE basic operations in the same
order (the bounded rates, eq. 3, the estimate's step, the last line's decisions and points); to a stated
bound where they pass through ``cos`` and ``sin`` (the slot and everything after it), which the scalar form
takes from libm and numpy may take from its own vectorised library (SVML on AVX-512 CPUs, a few ulp off).
"""

from __future__ import annotations

import numpy as np
import pytest

from formpursuit.settings.config import Config, load_config
from formpursuit.world import compiled
from formpursuit.world.control import comm_graph
from formpursuit.world.defence import (
    RULES_SIZE,
    WORK_COLS,
    DefenceRules,
    Situation,
    defend,
    defend_one,
    defend_scalar,
    star,
)
from formpursuit.world.formation import _coefficients, own_slot_reference
from formpursuit.world.intercept import FRACTIONS, last_line, last_line_scalar

needs_numba = pytest.mark.skipif(not compiled.AVAILABLE, reason="numba is not installed (extra 'fast')")

SLOT_ATOL = 1e-11
"""[m], [m/s^2]: the slot's position (paper scale: sums of a few terms of at most zeta_max = 6 m times a
cos or sin) and eq. 2's input computed from it (k_p C_d = 22.5 times the slot's difference, then
saturated) differ between libm's and SVML's ``cos``/``sin`` by ~1e-15 relative per term: 1e-11 leaves a
margin of ~100 over the largest measured here."""


def situations(cfg: Config, n: int, batch: int, seed: int) -> tuple[np.ndarray, ...]:
    """Random teams near the disk with attackers close enough that the last line acts in many of them:
    ``theta [B, n, 5]``, ``rates [B, n, 5]`` (some beyond ``a_max``), ``pos [B, n, 2]``,
    ``attacker [B, 2]``."""
    rng = np.random.default_rng(seed)
    f = cfg.formation
    theta = rng.normal(size=(batch, n, 5)) * [2.0, 2.0, 3.0, 1.0, 1.0]
    theta[..., 3] = rng.uniform(f.zeta_min, f.zeta_max, size=(batch, n))
    theta[..., 4] = rng.uniform(-f.beta_max, f.beta_max, size=(batch, n))
    rates = rng.normal(size=(batch, n, 5)) * 2.0 * np.asarray(cfg.rates.a_max)
    pos = rng.normal(size=(batch, n, 2)) * 3.0
    bearing = rng.uniform(-np.pi, np.pi, size=batch)
    reach = cfg.world.rho_p + rng.uniform(0.0, 1.5, size=batch) * cfg.attacker.v_max * cfg.defence.last_line_s
    attacker = np.stack([reach * np.cos(bearing), reach * np.sin(bearing)], axis=-1)
    return theta, rates, pos, attacker


def run_scalar(fn, cfg: Config, rules: DefenceRules, theta: np.ndarray, rates: np.ndarray,  # type: ignore[no-untyped-def]
               pos: np.ndarray, attacker: np.ndarray,
               vel: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    batch, n = theta.shape[:2]
    c, m = _coefficients(n) if n > 1 else (np.zeros(0), np.zeros((1, 0)))
    out_theta, out_u = np.empty_like(theta), np.empty_like(pos)
    out_on = np.zeros((batch, n), dtype=bool)
    packed = rules.packed()
    assert packed.shape == (RULES_SIZE,)
    vel = np.zeros_like(pos) if vel is None else vel
    for b in range(batch):
        fn(theta[b], rates[b], pos[b], vel[b], attacker[b, 0], attacker[b, 1], cfg.world.dt, packed, c, m,
           FRACTIONS, out_theta[b], out_u[b], out_on[b], np.empty((n, WORK_COLS)), np.empty(5 * n + 5),
           np.empty((n + 4, 6)), np.zeros(n + 4, dtype=bool))
    return out_theta, out_u, out_on


def check_forms_agree(fn, n: int, seed: int) -> None:  # type: ignore[no-untyped-def]
    cfg = load_config()
    rules = DefenceRules.of(cfg)
    assert rules.bodies is None  # the paper's points: no filter
    theta, rates, pos, attacker = situations(cfg, n, 200, seed)
    ref = defend(Situation(theta, rates, pos, attacker), rules, cfg.world.dt)
    assert not ref.filtered.any()
    got_theta, got_u, got_on = run_scalar(fn, cfg, rules, theta, rates, pos, attacker)
    # exact: min/max bounds, eq. 3's sums in neighbour order, the wrap's fmod, +, *, / in the same order
    np.testing.assert_array_equal(got_theta, ref.theta)
    # exact: discrete, decided from positions and slots that agree to ~1e-15 (a decision at the margin of a
    # comparison would show here; none does in these random situations)
    np.testing.assert_array_equal(got_on, ref.last_line)
    np.testing.assert_allclose(got_u, ref.u, rtol=0, atol=SLOT_ATOL)
    if n > 1:
        assert 0 < ref.last_line.sum() < ref.last_line.size  # the last line acted, and not everywhere


@pytest.mark.parametrize("n", [1, 2, 3, 6, 10])
def test_the_scalar_step_is_the_array_step(n: int) -> None:
    check_forms_agree(compiled.python_form(defend_scalar), n, seed=n)


@needs_numba
@pytest.mark.parametrize("n", [1, 6])
def test_the_compiled_step_is_the_array_step(n: int) -> None:
    compiled.resolve("compiled", "formpursuit.world.defence")
    check_forms_agree(defend_scalar, n, seed=10 + n)


@pytest.mark.parametrize("n", [2, 5])
def test_the_scalar_last_line_is_the_reference(n: int) -> None:
    """Decisions and points exactly: the same sums, square roots and comparisons."""
    cfg = load_config()
    w, d = cfg.world, cfg.defence
    _, _, pos, attacker = situations(cfg, n, 300, seed=100 + n)
    slots = pos + np.random.default_rng(n).normal(size=pos.shape) * 0.5
    on, aim = last_line(pos, attacker, comm_graph(pos, w.r_com), d.last_line_s, w.rho_p, w.r_cap,
                        cfg.attacker.v_max, cfg.defender.v_max, slots)
    form = compiled.python_form(last_line_scalar)
    for b in range(len(pos)):
        got_on, got_aim = np.zeros(n, dtype=bool), np.zeros((n, 2))
        form(pos[b], attacker[b, 0], attacker[b, 1], slots[b], w.r_com, d.last_line_s, w.rho_p, w.r_cap,
             cfg.attacker.v_max, cfg.defender.v_max, FRACTIONS, got_on, got_aim, np.empty(4 * n))
        np.testing.assert_array_equal(got_on, on[b])
        if on[b].any():
            np.testing.assert_array_equal(got_aim[on[b]], aim[b][on[b]])
    assert on.any() and not on.all()


def test_a_robot_among_its_neighbours_gets_its_row_of_the_team_step() -> None:
    """Row 0 of a star situation (a robot and the neighbours it hears) is the team step's row ``i``: eq. 3
    adds the same differences in the same order (non-neighbours add exact zeros) and the last line ranks a
    defender only against those it hears.  The estimate is then the same bit for bit; the slot and what
    follows from it pass through ``cos`` and ``sin`` in arrays of another shape, which numpy's SIMD loops
    may evaluate on another path (its vector body or its tail), so they agree to ``SLOT_ATOL``."""
    cfg = load_config()
    rules = DefenceRules.of(cfg, trim_f=1, bound_negotiation=True)
    theta, rates, pos, attacker = situations(cfg, 6, 40, seed=7)
    team = defend(Situation(theta, rates, pos, attacker), rules, cfg.world.dt)
    for b in range(len(theta)):
        heard = comm_graph(pos[b], cfg.world.r_com)
        for i in range(6):
            others = [j for j in range(6) if heard[i, j]]
            rows = [i, *others]
            robot = defend_one(Situation(theta[b, rows], np.concatenate([rates[b, i:i + 1],
                                                                           np.zeros((len(others), 5))]),
                                         pos[b, rows], attacker[b], hears=star(len(others)),
                                         slots=np.array([i] + [0] * len(others)), team=6),
                               rules, cfg.world.dt)
            for name in ("theta", "theta_dot"):  # exact: clip, sums in one order, min, max, fmod
                np.testing.assert_array_equal(getattr(robot, name), getattr(team, name)[b, i], err_msg=name)
            for name in ("p_ref", "v_ref", "u", "v_cmd"):
                np.testing.assert_allclose(getattr(robot, name), getattr(team, name)[b, i], rtol=0,
                                           atol=SLOT_ATOL, err_msg=name)
            # exact: discrete, from numbers that agree to SLOT_ATOL (none of these situations is at a margin)
            assert bool(robot.last_line) == bool(team.last_line[b, i])


def test_slots_of_a_smaller_team_are_that_team_s_own_slots() -> None:
    """``slots``/``team`` (a team reformed after a loss) give the slots of the smaller team: exactly from
    arrays of the same shape (the same numpy calls on the same numbers), to rounding from a larger array
    (its ``cos`` and ``sin`` may take another SIMD path)."""
    rng = np.random.default_rng(3)
    theta, rate = rng.normal(size=(2, 8, 5, 5))
    alive = [0, 1, 3, 4]
    ref, vel = own_slot_reference(theta[:, alive], rate[:, alive])
    got, got_vel = own_slot_reference(theta[:, alive], rate[:, alive], np.arange(4), 4)
    np.testing.assert_array_equal(got, ref)
    np.testing.assert_array_equal(got_vel, vel)
    slots = np.array([0, 1, 0, 2, 3])  # row 2 is the lost one: any slot
    got, _ = own_slot_reference(theta, rate, slots, 4)
    np.testing.assert_allclose(got[:, alive], ref, rtol=0, atol=SLOT_ATOL)


def test_a_policy_that_keeps_slots_switches_the_last_line_off_and_faults_need_the_array_form() -> None:
    cfg = load_config()
    assert DefenceRules.of(cfg).last_line_s == cfg.defence.last_line_s > 0
    assert DefenceRules.of(cfg, keeps_slots=True).last_line_s == 0.0
    with pytest.raises(ValueError, match="trim_f"):
        DefenceRules.of(cfg, trim_f=-1)
    with pytest.raises(ValueError, match="use defend"):
        DefenceRules.of(cfg, trim_f=1).packed()
    theta, rates, pos, attacker = situations(cfg, 4, 50, seed=1)
    out = defend(Situation(theta, rates, pos, attacker), DefenceRules.of(cfg, keeps_slots=True), cfg.world.dt)
    assert not out.last_line.any()
    # exact: bounded, then the finite bound itself
    assert np.all(np.abs(out.policy_rate) <= np.asarray(cfg.rates.a_max))
    assert np.all(np.linalg.norm(out.v_cmd, axis=-1) <= 5.0 * cfg.defender.v_max * (1 + 1e-12))


def both_last_lines(cfg: Config, pos: list[list[float]], attacker: list[float],
                    slots: list[list[float]] | None = None) -> np.ndarray:
    """The last line's decisions of one episode by the array form and the scalar form, checked equal."""
    w, d = cfg.world, cfg.defence
    p, a = np.array(pos, dtype=np.float64), np.array(attacker, dtype=np.float64)
    s = p.copy() if slots is None else np.array(slots, dtype=np.float64)
    on, aim = last_line(p, a, comm_graph(p, w.r_com), d.last_line_s, w.rho_p, w.r_cap, cfg.attacker.v_max,
                        cfg.defender.v_max, s)
    got_on, got_aim = np.zeros(len(p), dtype=bool), np.zeros_like(p)
    compiled.python_form(last_line_scalar)(p, a[0], a[1], s, w.r_com, d.last_line_s, w.rho_p, w.r_cap,
                                           cfg.attacker.v_max, cfg.defender.v_max, FRACTIONS, got_on,
                                           got_aim, np.empty(4 * len(p)))
    np.testing.assert_array_equal(got_on, on)  # exact: the same comparisons of the same numbers
    np.testing.assert_array_equal(got_aim[on], aim[on])
    return on


def test_the_two_forms_agree_at_the_edges_of_every_comparison() -> None:
    """Ties and boundaries, where a changed comparison would show: values chosen to be exact in binary."""
    cfg = load_config()  # rho_p 2 m, r_cap 1 m, r_com 4 m, v_a 2.5 m/s, v_d 2 m/s, horizon 2 s
    assert (cfg.world.rho_p, cfg.world.r_com, cfg.attacker.v_max, cfg.defence.last_line_s) == (2, 4, 2.5, 2)
    # two defenders mirrored across the run: the same score and lead; the smaller y goes (x is equal) ...
    on = both_last_lines(cfg, [[3.0, 1.5], [3.0, -1.5]], [6.0, 0.0])
    assert on.tolist() == [False, True]
    # ... and turned by 90 degrees the smaller x goes
    on = both_last_lines(cfg, [[1.5, 3.0], [-1.5, 3.0]], [0.0, 6.0])
    assert on.tolist() == [False, True]
    # the run reaches the disk in exactly the horizon: 7 m from the centre is 5 m from the disk, 2 s at
    # 2.5 m/s (a threat), a little further is none
    assert both_last_lines(cfg, [[4.0, 2.5]], [7.0, 0.0]).tolist() == [True]
    assert both_last_lines(cfg, [[4.0, 2.5]], [7.0 + 1e-9, 0.0]).tolist() == [False]
    # two defenders exactly r_com apart do not hear each other: both go; a little closer, one does
    assert both_last_lines(cfg, [[4.0, 2.0], [4.0, -2.0]], [7.0, 0.0]).tolist() == [True, True]
    assert both_last_lines(cfg, [[4.0, 1.999], [4.0, -1.999]], [7.0, 0.0]).sum() == 1
    # an attacker already inside the disk: every sample is its position, nobody is in time, the least late
    # of two that hear each other goes
    on = both_last_lines(cfg, [[1.5, 2.0], [-1.0, 1.0]], [0.5, 0.0])
    assert on.tolist() == [False, True]
    # a defender on the run whose own slot is there too stays, and so does the one that hears it; with its
    # slot elsewhere it stood there only by the last line: it holds the run
    assert both_last_lines(cfg, [[4.0, 0.5], [4.0, 1.5]], [7.0, 0.0],
                           slots=[[4.0, 0.5], [5.0, 3.0]]).tolist() == [False, False]
    assert both_last_lines(cfg, [[4.0, 0.5], [4.0, 1.5]], [7.0, 0.0],
                           slots=[[4.0, 3.0], [5.0, 3.0]]).tolist() == [True, False]


def test_a_lone_defender_takes_the_last_line_in_both_forms() -> None:
    cfg = load_config()
    rules = DefenceRules.of(cfg)
    theta, rates, pos, attacker = situations(cfg, 1, 200, seed=5)
    ref = defend(Situation(theta, rates, pos, attacker), rules, cfg.world.dt)
    _, _, got_on = run_scalar(compiled.python_form(defend_scalar), cfg, rules, theta, rates, pos, attacker)
    np.testing.assert_array_equal(got_on, ref.last_line)
    assert 0 < ref.last_line.sum() < ref.last_line.size


def test_a_held_row_keeps_its_estimate_and_drives_to_a_still_slot() -> None:
    """The fault experiments' liar: its estimate is exactly what it broadcasts, its slot has no velocity."""
    cfg = load_config()
    theta, rates, pos, attacker = situations(cfg, 4, 20, seed=9)
    theta[..., 2] = np.pi  # a heading at the wrap's edge: a second wrap would move it
    held = np.array([False, True, False, False])
    out = defend(Situation(theta, rates, pos, attacker, held=np.broadcast_to(held, (20, 4))),
                 DefenceRules.of(cfg, trim_f=1, bound_negotiation=True), cfg.world.dt)
    np.testing.assert_array_equal(out.theta[:, 1], theta[:, 1])  # exact: copied
    np.testing.assert_array_equal(out.applied[:, 1], 0.0)
    assert not np.array_equal(out.theta[:, 0], theta[:, 0])
    with pytest.raises(ValueError, match=r"slots must give each of the 4 rows a slot in 0\.\.2"):
        defend(Situation(theta, rates, pos, attacker, slots=np.array([0, 1, 2, 3]), team=3),
               DefenceRules.of(cfg), cfg.world.dt)
