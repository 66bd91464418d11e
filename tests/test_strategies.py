"""Attacker strategies: eq. 1 through the interface is today's simulator, the suite's strategies keep the
physical limits and breach an empty field, a user's file runs across worker processes, memory restarts with
its episode, and every loader failure is a clear error."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from formpursuit.attackers.registry import attacker_rngs, make_strategy, strategy_class, strategy_names
from formpursuit.evaluation.attackers import distance_from_rest, free_run, stoppable
from formpursuit.evaluation.evaluate import evaluate
from formpursuit.learn.collect import restart_finished
from formpursuit.policies.registry import make_policy
from formpursuit.settings.config import Config, ConfigError, load_config
from formpursuit.sim.batched import Outcome, State, episode_rngs, initial_state, run_batch, step
from formpursuit.world.strategy import (
    AttackerStrategy,
    AttackerView,
    Eq1Strategy,
    StrategyError,
    enforce_limit,
)

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).with_name("data")
EXAMPLE = ROOT / "examples" / "zigzag_attacker.py"
SUITE = [name for name in strategy_names() if name != "eq1"]
COMMITTING = [name for name in SUITE if name not in ("orbit", "parked")]
"""The strategies that attack: ``orbit`` never commits, ``parked`` stands still (not an attack: the
shape-manipulation experiment's target)."""
EQ1_STATE_ATOL = 1e-9
"""Bound on a final state's difference from the recorded one [m; m/s]: see the test below."""


def _reference_module():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("make_eq1_reference", DATA / "make_eq1_reference.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("kernel", ["numpy", "compiled"])
def test_eq1_through_the_interface_is_the_recorded_simulator(kernel: str) -> None:
    """Seeded batches end as the simulator recorded them before strategies were pluggable
    (tests/data/eq1_reference.npz): the same outcome and end step for every episode (discrete: exact), and
    final float64 states within ``EQ1_STATE_ATOL``.

    The file was written on one CPU; numpy picks its SIMD kernels (and OpenBLAS its matmul kernel) from the
    CPU it runs on, so the last bits of a sum or a ``cos`` differ between machines and the difference grows
    through a closed loop of up to 1800 steps. Measured against the file, numpy and compiled kernels alike:
    6.7e-13 m at most on an AVX2 CPU without AVX-512, 2.9e-12 m with numpy's dispatch held to SSE4.2 and
    numba compiling for a generic CPU. ``EQ1_STATE_ATOL`` (1e-9 m, m/s) is over 300 times that, and a
    millionth of any change to the simulator's gains or rules would move these states by more."""
    if kernel == "compiled":
        pytest.importorskip("numba")
    ref = np.load(DATA / "eq1_reference.npz")
    now = _reference_module().record(kernel)
    assert sorted(now) == sorted(ref.files)
    for key in ref.files:
        if ref[key].dtype.kind == "f":
            np.testing.assert_allclose(now[key], ref[key], rtol=0, atol=EQ1_STATE_ATOL, err_msg=key)
        else:
            np.testing.assert_array_equal(now[key], ref[key], err_msg=key)
    # the batches are not trivial: captures and breaches both occur
    outcomes = np.concatenate([ref[k] for k in ref.files if k.endswith("_outcome")])
    assert {int(Outcome.CAPTURE), int(Outcome.BREACH)} <= set(outcomes.tolist())


def test_eq1_is_the_default_strategy(cfg: Config) -> None:
    assert cfg.attacker.strategy == "eq1" and cfg.attacker.params == {}
    assert isinstance(make_strategy(cfg), Eq1Strategy)


def _random_views(cfg: Config, rng: np.random.Generator, batch: int, n: int) -> AttackerView:
    pos = rng.uniform(-15, 15, size=(batch, 2))
    vel = rng.normal(size=(batch, 2))
    vel *= np.minimum(1.0, cfg.attacker.v_max / np.maximum(np.linalg.norm(vel, axis=-1), 1e-9))[:, None]
    dp = rng.uniform(-15, 15, size=(batch, n, 2))
    dp[: batch // 4] = pos[: batch // 4, None, :] + rng.normal(scale=0.5, size=(batch // 4, n, 2))  # crowding
    dv = rng.normal(size=(batch, n, 2))
    return AttackerView(position=pos, velocity=vel, defender_pos=dp, defender_vel=dv,
                        time_s=rng.uniform(0, 60, size=batch), episode=np.arange(batch))


@pytest.mark.parametrize("name", strategy_names())
@pytest.mark.parametrize("n", [0, 1, 6])
def test_strategies_respect_the_input_limit(cfg: Config, name: str, n: int) -> None:
    """Over random seeded states (defenders crowding the attacker included) every registered strategy's own
    output is finite and within u_max (so the speed stays within v_max), before the simulator's limit."""
    rng = np.random.default_rng(3)
    strategy = make_strategy(cfg, name, {})
    batch = 64
    strategy.begin(batch, n)
    strategy.restart(np.arange(batch), attacker_rngs(5, batch))
    for _ in range(5):
        view = _random_views(cfg, rng, batch, n)
        u = np.asarray(strategy.act(view))
        assert u.shape == (batch, 2) and np.isfinite(u).all()
        assert np.linalg.norm(u, axis=-1).max() <= cfg.attacker.u_max * (1 + 1e-9)


@pytest.mark.parametrize("name", [*SUITE, "example"])
def test_simulated_speed_stays_within_the_attackers_top_speed(name: str) -> None:
    spec = f"{EXAMPLE}:Zigzag" if name == "example" else name
    cfg = load_config(strategy=spec)
    speeds: list[float] = []

    def watch(_prev: State, new: State, _info: object) -> None:
        speeds.append(float(np.linalg.norm(new.attacker_vel, axis=-1).max()))

    run_batch(cfg, make_policy("schedule", cfg), 6, 0, 8, on_step=watch, kernel="numpy")
    assert speeds and max(speeds) <= cfg.attacker.v_max * (1 + 1e-9)


def test_enforce_limit_scales_only_what_is_too_long() -> None:
    u = np.array([[3.0, 4.0], [30.0, 40.0], [0.0, 0.0]])
    out = enforce_limit(u, 10.0)
    np.testing.assert_array_equal(out[[0, 2]], u[[0, 2]])
    np.testing.assert_allclose(out[1], [6.0, 8.0])


@pytest.mark.parametrize("name", COMMITTING)
def test_every_committing_suite_strategy_breaches_an_empty_field(name: str) -> None:
    cfg = load_config(scenario=name if name in ("gap",) else "paper", strategy=name)
    outcome, end = free_run(cfg, seed=0, episodes=40)
    assert np.all(outcome == Outcome.BREACH), name
    assert end.max() * cfg.world.dt < 30.0  # no dawdling: the straight run takes ~5 s


def test_a_parked_attacker_stands_where_it_started() -> None:
    from formpursuit.world.strategy import AttackerView

    cfg = load_config(strategy="parked")
    outcome, end = free_run(cfg, seed=0, episodes=5)
    assert np.all(outcome == Outcome.TIMEOUT) and np.all(end == cfg.world.max_steps)  # exact: discrete
    strategy = make_strategy(cfg)
    view = AttackerView(position=np.ones((3, 2)), velocity=np.ones((3, 2)), defender_pos=np.zeros((3, 2, 2)),
                        defender_vel=np.zeros((3, 2, 2)), time_s=np.zeros(3), episode=np.arange(3))
    np.testing.assert_array_equal(strategy.act(view), np.zeros((3, 2)))  # exact: no input at all


def test_scenario_strategies_breach_an_empty_field() -> None:
    for scenario in ("avoid_all", "gap", "circle", "feint", "mpc", "close"):
        outcome, _ = free_run(load_config(scenario=scenario), seed=1, episodes=20)
        assert np.all(outcome == Outcome.BREACH), scenario


def test_the_orbit_never_commits() -> None:
    cfg = load_config(scenario="orbit", overrides=["world.timeout_s=30"])
    outcome, end = free_run(cfg, seed=0, episodes=20)
    assert np.all(outcome == Outcome.TIMEOUT) and np.all(end == cfg.world.max_steps)


def test_the_example_file_breaches_an_empty_field() -> None:
    outcome, _ = free_run(load_config(strategy=f"{EXAMPLE}:Zigzag"), seed=0, episodes=10)
    assert np.all(outcome == Outcome.BREACH)


def test_a_user_file_runs_the_same_with_two_workers_and_any_batch_size() -> None:
    """The example strategy (loaded as path.py:Class, with a random phase per episode) gives the same
    outcome per episode in 1 or 2 worker processes and in any chunking; the random phase matters."""
    cfg = load_config(strategy=f"{EXAMPLE}:Zigzag", overrides=["attacker.params.amplitude=60"])
    one = evaluate(cfg, "schedule", 6, 24, 0, batch_size=24, progress=False)
    two = evaluate(cfg, "schedule", 6, 24, 0, batch_size=7, workers=2, progress=False)
    assert two.workers == 2
    np.testing.assert_array_equal(one.outcome, two.outcome)
    np.testing.assert_array_equal(one.end_step, two.end_step)
    other = evaluate(cfg.replace(**{"attacker.params": "{amplitude: 60, period: 3.0}"}), "schedule", 6, 24, 1,
                     progress=False)
    assert other.end_step.tolist() != one.end_step.tolist()


def test_random_phases_come_from_the_episode_seed(cfg: Config) -> None:
    cls = strategy_class(f"{EXAMPLE}:Zigzag")
    a, b = cls(cfg), cls(cfg)
    a.begin(10, 6)
    a.restart(np.arange(10), attacker_rngs(4, 10))
    b.begin(3, 6)
    b.restart(np.arange(3), attacker_rngs(4, 3, offset=5))
    np.testing.assert_array_equal(a.phase[5:8], b.phase)  # type: ignore[attr-defined]
    assert len(set(a.phase.tolist())) == 10  # type: ignore[attr-defined]


@pytest.mark.parametrize("name", ["feint", "circle", "orbit"])
def test_memory_restarts_with_its_episode(name: str) -> None:
    """An episode restarted in a running batch (the learning loop's restart) plays exactly as the same
    episode run alone from the start: the strategy's memory of the previous episode is gone."""
    cfg = load_config(strategy=name, overrides=["world.timeout_s=8"])
    policy = make_policy("schedule", cfg)
    n, seed = 6, 3
    rng = np.random.default_rng(0)
    # a batch of 2 that runs episode ids 0, 1; when one ends, episode 2 takes its slot
    strategy = make_strategy(cfg)
    state = initial_state(cfg, n, episode_rngs(seed, 2))
    policy.reset(2, n, rng)
    strategy.begin(2, n)
    strategy.restart(np.arange(2), attacker_rngs(seed, 2))
    restarted: list[tuple[int, int]] = []  # (slot, batch step)
    trace: list[np.ndarray] = []
    while not restarted or state.active[restarted[0][0]]:
        state, _ = step(cfg, state, policy, rng, attacker=strategy)
        if not restarted and not state.active.all():
            slot = int(np.flatnonzero(~state.active)[0])
            state, _ = restart_finished(cfg, state, seed, 2, attacker=strategy)
            restarted.append((slot, state.step))
            policy.reset(2, n, rng)  # the schedule is memoryless per step; nothing else carries over
        elif restarted:
            trace.append(state.attacker_pos[restarted[0][0]].copy())
        assert state.step < 10 * cfg.world.max_steps
    # the same episode 2 alone
    alone: list[np.ndarray] = []

    def keep(_prev: State, new: State, _info: object) -> None:
        alone.append(new.attacker_pos[0].copy())

    fresh = make_strategy(cfg)
    run_batch(cfg, make_policy("schedule", cfg), n, seed, 1, offset=2, on_step=keep, attacker=fresh,
              kernel="numpy")
    assert len(trace) >= 10
    np.testing.assert_allclose(np.array(trace), np.array(alone), rtol=0, atol=1e-9)


def test_a_stateful_strategy_needs_its_object_in_step(cfg: Config) -> None:
    c = load_config(strategy="feint")
    state = initial_state(c, 6, episode_rngs(0, 2))
    with pytest.raises(StrategyError, match="per-episode memory"):
        step(c, state, make_policy("schedule", c), np.random.default_rng(0))


class _Broken(AttackerStrategy):
    name = "broken"
    stateless = True

    def act(self, view: AttackerView) -> np.ndarray:
        return np.full((view.batch, 2), np.nan)


def test_a_non_finite_input_is_a_clear_error(cfg: Config) -> None:
    state = initial_state(cfg, 6, episode_rngs(0, 2))
    with pytest.raises(StrategyError, match="'broken' returned a non-finite input"):
        step(cfg, state, make_policy("schedule", cfg), np.random.default_rng(0), attacker=_Broken(cfg))


def test_loader_errors_are_clear(tmp_path: Path, cfg: Config) -> None:
    with pytest.raises(StrategyError, match=r"unknown attacker strategy 'nope'.*registered: eq1"):
        make_strategy(cfg, "nope")
    with pytest.raises(StrategyError, match="does not exist"):
        make_strategy(cfg, str(tmp_path / "missing.py") + ":X")
    with pytest.raises(StrategyError, match="defines no 'Missing'"):
        make_strategy(cfg, f"{EXAMPLE}:Missing")
    not_a = tmp_path / "not_a_strategy.py"
    not_a.write_text("class Plain:\n    pass\nvalue = 3\n")
    with pytest.raises(StrategyError, match="Plain is not an attacker strategy"):
        make_strategy(cfg, f"{not_a}:Plain")
    with pytest.raises(StrategyError, match="value is not an attacker strategy"):
        make_strategy(cfg, f"{not_a}:value")
    broken = tmp_path / "broken.py"
    broken.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(StrategyError, match=r"failed to import.*RuntimeError: boom"):
        make_strategy(cfg, f"{broken}:X")
    with pytest.raises(StrategyError, match="module 'no_such_module_xyz' cannot be imported"):
        make_strategy(cfg, "no_such_module_xyz:X")
    with pytest.raises(StrategyError, match="unknown parameter 'bogus' \\(known: amplitude, period\\)"):
        make_strategy(cfg, f"{EXAMPLE}:Zigzag", {"bogus": 1})
    with pytest.raises(StrategyError, match="'amplitude' must be a finite number"):
        make_strategy(cfg, f"{EXAMPLE}:Zigzag", {"amplitude": "wide"})
    with pytest.raises(StrategyError, match="period must be > 0"):
        make_strategy(cfg, f"{EXAMPLE}:Zigzag", {"period": 0})
    with pytest.raises(StrategyError, match="max_turn"):
        make_strategy(cfg, "gap", {"max_turn": 0})
    assert "formpursuit_user_strategy" not in " ".join(m for m in sys.modules if "broken" in m)


def test_module_colon_class_loads(cfg: Config) -> None:
    strategy = make_strategy(cfg, "formpursuit.attackers.suite:WidestGap", {"max_turn": 60})
    assert strategy.name == "gap" and strategy.params["max_turn"] == 60.0


def test_configuration_of_strategies() -> None:
    cfg = load_config(scenario="feint", overrides=["attacker.params.angle=30"])
    assert cfg.attacker.strategy == "feint" and cfg.attacker.params["angle"] == 30
    assert cfg.attacker.params["cut"] == 35.0  # the scenario's other parameters stay
    # naming another strategy drops the parameters of the one it replaces
    assert load_config(scenario="feint", strategy="gap").attacker.params == {}
    assert load_config(scenario="feint", overrides=["attacker.strategy=gap"]).attacker.params == {}
    with pytest.raises(ConfigError, match=r"attacker.params.x: expected a number"):
        load_config(overrides=["attacker.params.x={a: 1}"])
    with pytest.raises(ConfigError, match=r"attacker.strategy: must name"):
        load_config(overrides=["attacker.strategy=' '"])
    with pytest.raises(ConfigError, match=r"attacker.nope: unknown key"):
        load_config(overrides=["attacker.nope=1"])


def test_distance_from_rest_is_the_exact_step() -> None:
    from formpursuit.world.dynamics import integrate

    p, v = np.zeros(2), np.zeros(2)
    for _ in range(30):
        p, v = integrate(p, v, np.array([17.5, 0.0]), 7.0, 0.05)
    assert distance_from_rest(np.array(1.5), 2.5, 7.0) == pytest.approx(p[0], rel=1e-12)


def test_stoppable_on_constructed_states(cfg: Config) -> None:
    """A defender on the attacker's line is stoppable; one far behind the attacker, or none near, is not."""
    base = initial_state(cfg, 1, episode_rngs(0, 3))
    ap = np.array([[10.0, 0.0], [10.0, 0.0], [10.0, 0.0]])
    dp = np.array([[[4.0, 0.0]], [[19.0, 0.0]], [[0.0, 9.0]]])
    state = State(**{**base.__dict__, "attacker_pos": ap, "defender_pos": dp})
    assert stoppable(cfg, state).tolist() == [True, False, False]
    # nearer the line: a defender 1.5 m beside the run's end meets it
    state = State(**{**base.__dict__, "attacker_pos": ap, "defender_pos": np.array([[[2.5, 1.5]]] * 3)})
    assert stoppable(cfg, state).all()


def test_evaluate_reports_the_stoppable_fraction() -> None:
    cfg = load_config(scenario="close")
    res = evaluate(cfg, "schedule", 6, 60, 0, progress=False)
    assert res.stoppable is not None and res.stoppable.shape == (60,)
    assert 0.5 < (res.stoppable_rate or 0) < 1.0  # the spawn variant leaves some episodes open
    assert res.attacker == "gap"
    assert res.to_json()["stoppable_rate"] == res.stoppable_rate


@pytest.mark.parametrize("name", [*SUITE, "example"])
def test_restart_gives_the_rows_a_fresh_memory(cfg: Config, name: str) -> None:
    """After some steps, restarting rows leaves them with exactly the memory a fresh strategy restarted
    with the same generators has (every per-episode array of the strategy, row by row)."""
    spec = f"{EXAMPLE}:Zigzag" if name == "example" else name
    used, fresh = make_strategy(cfg, spec, {}), make_strategy(cfg, spec, {})
    used.begin(4, 6)
    used.restart(np.arange(4), attacker_rngs(1, 4))
    rng = np.random.default_rng(2)
    for _ in range(30):
        view = _random_views(cfg, rng, 4, 6)
        used.act(AttackerView(position=view.position * 0.4, velocity=view.velocity,
                              defender_pos=view.defender_pos, defender_vel=view.defender_vel,
                              time_s=view.time_s * 3, episode=view.episode))
    used.restart([1, 3], attacker_rngs(9, 2))
    fresh.begin(4, 6)
    fresh.restart([1, 3], attacker_rngs(9, 2))
    arrays = [k for k, v in vars(used).items() if isinstance(v, np.ndarray) and v.shape[:1] == (4,)]
    for key in arrays:
        np.testing.assert_array_equal(getattr(used, key)[[1, 3]], getattr(fresh, key)[[1, 3]], err_msg=key)
    # the two generators carry on identically too
    assert [g.uniform() for g in (used.rngs[1], used.rngs[3])] == [g.uniform() for g in (fresh.rngs[1],
                                                                                       fresh.rngs[3])]


def test_command_line_attacker_and_sanity_rows(capsys: pytest.CaptureFixture[str],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    from formpursuit.cli import main

    assert main(["table", "--policies", "schedule", "--scenarios", "orbit,feint", "--episodes", "3",
                 "--sanity", "--set", "world.timeout_s=20", "--no-progress"]) == 0
    out = capsys.readouterr().out
    rows = {tuple(c.strip() for c in line.split("|")[1:3]): [c.strip() for c in line.split("|")[3:-1]]
            for line in out.splitlines() if line.startswith("| ") and "---" not in line}
    assert rows[("no defenders", "orbit")][5] == "1.000"  # timeout column: the orbit never commits
    assert rows[("no defenders", "feint")][4] == "1.000"  # breach column: alone, the feint gets in
    assert ("schedule", "feint") in rows and "stoppable" in out
    assert main(["evaluate", "--policy", "schedule", "--attacker", f"{EXAMPLE}:Nope", "--episodes", "2"]) == 2
    assert "defines no 'Nope'" in capsys.readouterr().err
    monkeypatch.chdir(ROOT)  # a relative file is made absolute for the workers
    assert main(["evaluate", "--policy", "schedule", "--attacker", "examples/zigzag_attacker.py:Zigzag",
                 "--episodes", "2", "--no-progress", "--set", "attacker.params.period=2"]) == 0
    assert f"attacker {EXAMPLE}:Zigzag" in capsys.readouterr().out


def test_constant_velocity_model_and_the_offered_model(cfg: Config) -> None:
    from formpursuit.world.attacker import ConstantVelocityModel

    s_a = np.array([[1.0, 2.0, 0.5, -1.0]])
    np.testing.assert_array_equal(ConstantVelocityModel(0.1).predict(s_a, s_a), [[1.05, 1.9, 0.5, -1.0]])
    offered = ConstantVelocityModel(cfg.world.dt)

    class Offering(Eq1Strategy):
        def prediction_model(self, dt: float) -> ConstantVelocityModel:
            return offered

    short = cfg.replace(**{"world.timeout_s": "0.2"})
    plain, given = make_policy("expert", short), make_policy("expert_cv", short)
    for policy in (plain, given):
        run_batch(short, policy, 3, 0, 2, attacker=Offering(short), kernel="numpy")
    assert plain.model is offered  # type: ignore[attr-defined]  # the plain expert takes the offer
    assert given.model is not offered  # type: ignore[attr-defined]  # a policy built with a model keeps it
    assert isinstance(given.model, ConstantVelocityModel)  # type: ignore[attr-defined]
