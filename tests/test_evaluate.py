"""Monte-Carlo evaluation: the Wilson interval, metrics, determinism, chunking, and the policy registry."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from formpursuit.evaluation.evaluate import EvalResult, chunk_bounds, evaluate, wilson_interval
from formpursuit.policies.base import Observation, Policy, PolicyAction
from formpursuit.policies.registry import (
    PolicyError,
    PolicySpec,
    available_policies,
    best_policy,
    make_policy,
    register_policy,
)
from formpursuit.settings.config import Config, from_dict
from formpursuit.sim.batched import Outcome

Z = 1.959963984540054


@pytest.fixture(scope="module")
def short(cfg: Config) -> Config:
    """The paper's setting with an 8 s timeout: every test stays cheap."""
    return cfg.replace(**{"world.timeout_s": "8"})


# --- Wilson interval ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [
        # 0/10: lo = 0, hi = z^2 / (n + z^2) = 3.841459 / 13.841459
        (0, 10, 0.0, 0.277533),
        # 10/10: lo = n / (n + z^2), hi = 1
        (10, 10, 0.722467, 1.0),
        # 5/10: centre 0.5, half = z sqrt(0.025 + z^2/400) / (1 + z^2/10) = 0.364593 / 1.384146
        (5, 10, 0.236593, 0.763407),
        # 401/1000 (the paper's expert): centre 0.402921 / 1.003841, half 0.030437 / 1.003841
        (401, 1000, 0.371058, 0.431699),
    ],
)
def test_wilson_interval_hand_values(k: int, n: int, lo: float, hi: float) -> None:
    got = wilson_interval(k, n)
    assert got == pytest.approx((lo, hi), abs=2e-6)


def test_wilson_bounds_solve_the_score_equation() -> None:
    """Each bound p satisfies (k/n - p)^2 = z^2 p (1 - p) / n, and the interval contains k/n."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = int(rng.integers(1, 5000))
        k = int(rng.integers(0, n + 1))
        lo, hi = wilson_interval(k, n)
        p_hat = k / n
        assert 0.0 <= lo <= p_hat <= hi <= 1.0
        for p in (lo, hi):
            assert (p_hat - p) ** 2 == pytest.approx(Z * Z * p * (1 - p) / n, rel=1e-6, abs=1e-12)


@pytest.mark.parametrize(("k", "n"), [(0, 0), (-1, 10), (11, 10)])
def test_wilson_interval_rejects_impossible_counts(k: int, n: int) -> None:
    with pytest.raises(ValueError):
        wilson_interval(k, n)


# --- metrics --------------------------------------------------------------------------------------------


def test_metrics_from_known_outcomes(short: Config) -> None:
    outcome = np.array([Outcome.CAPTURE, Outcome.CAPTURE, Outcome.BREACH, Outcome.TIMEOUT, Outcome.CAPTURE])
    end_step = np.array([15, 45, 30, 120, 30])
    r = EvalResult("schedule", 6, 5, 0, "paper", short, outcome, end_step, 5, 1, 0.0)
    dt = short.world.dt
    assert r.success_rate == pytest.approx(0.6)
    assert r.breach_rate == pytest.approx(0.2) and r.timeout_rate == pytest.approx(0.2)
    assert r.success_ci95 == wilson_interval(3, 5)
    assert r.mean_capture_time_s == pytest.approx(30 * dt)  # (15 + 45 + 30) / 3 steps
    assert r.median_capture_time_s == pytest.approx(30 * dt)
    none = EvalResult("direct", 6, 2, 0, None, short, np.array([2, 0]), np.array([3, 120]), 2, 1, 0.0)
    assert none.mean_capture_time_s is None and none.median_capture_time_s is None


def test_to_json_holds_the_promised_keys(short: Config) -> None:
    r = evaluate(short, "schedule", 6, 6, seed=1, progress=False, scenario="paper")
    data = json.loads(json.dumps(r.to_json()))
    promised = {
        "episodes", "success_rate", "success_ci95", "mean_capture_time_s", "breach_rate", "timeout_rate",
        "policy", "defenders", "seed", "scenario", "timeout_s", "config",
    }  # fmt: skip
    assert promised <= set(data)
    assert data["episodes"] == 6 and data["policy"] == "schedule" and data["defenders"] == 6
    assert data["seed"] == 1 and data["scenario"] == "paper" and data["timeout_s"] == 8.0
    lo, hi = data["success_ci95"]
    assert 0.0 <= lo <= data["success_rate"] <= hi <= 1.0
    assert data["success_rate"] + data["breach_rate"] + data["timeout_rate"] == pytest.approx(1.0)
    assert data["config"] == short.to_dict()
    assert from_dict(data["config"]) == short  # the resolved configuration reproduces the run


# --- determinism and chunking ---------------------------------------------------------------------------


def _numbers(r: EvalResult) -> dict[str, object]:
    data = r.to_json()
    data.pop("wall_time_s")
    return data


@pytest.mark.parametrize("policy", ["schedule", "direct"])
def test_same_seed_same_numbers(short: Config, policy: str) -> None:
    a = evaluate(short, policy, 6, 10, seed=3, progress=False)
    b = evaluate(short, policy, 6, 10, seed=3, progress=False)
    np.testing.assert_array_equal(a.outcome, b.outcome)
    np.testing.assert_array_equal(a.end_step, b.end_step)
    assert _numbers(a) == _numbers(b)
    c = evaluate(short, policy, 6, 10, seed=4, progress=False)
    assert not np.array_equal(a.end_step, c.end_step)  # another seed draws other episodes


def test_outcomes_do_not_depend_on_chunking(short: Config) -> None:
    whole = evaluate(short, "schedule", 6, 11, seed=5, progress=False)
    for size in (1, 4, 11):
        part = evaluate(short, "schedule", 6, 11, seed=5, batch_size=size, progress=False)
        assert part.batch_size == size
        np.testing.assert_array_equal(whole.outcome, part.outcome)
        np.testing.assert_array_equal(whole.end_step, part.end_step)


def test_chunk_bounds_cover_every_episode_once() -> None:
    assert chunk_bounds(10, 4) == [(0, 4), (4, 4), (8, 2)]
    assert chunk_bounds(3, 10) == [(0, 3)]
    ids = [i for off, cnt in chunk_bounds(1001, 250) for i in range(off, off + cnt)]
    assert ids == list(range(1001))


def test_chunked_recording_matches_one_batch(short: Config) -> None:
    """Chunks are padded along time with each episode's frozen final state, as one batch records them."""
    cfg = short.replace(**{"world.timeout_s": "4"})
    whole = evaluate(cfg, "schedule", 5, 7, seed=2, record=True, progress=False)
    parts = evaluate(cfg, "schedule", 5, 7, seed=2, batch_size=3, record=True, progress=False)
    a, b = whole.trajectories, parts.trajectories
    assert a is not None and b is not None
    for key in ("t", "defender_pos", "defender_vel", "attacker_pos", "attacker_vel", "theta", "outcome",
                "end_step"):  # fmt: skip
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    assert a.dt == b.dt == cfg.world.dt


def test_workers_give_the_same_result(short: Config) -> None:
    one = evaluate(short, "schedule", 6, 8, seed=9, batch_size=4, progress=False)
    two = evaluate(short, "schedule", 6, 8, seed=9, batch_size=4, workers=2, progress=False)
    assert two.workers == 2
    np.testing.assert_array_equal(one.outcome, two.outcome)
    np.testing.assert_array_equal(one.end_step, two.end_step)


def test_progress_callback_counts_every_episode(short: Config) -> None:
    counts: list[int] = []
    evaluate(short, "direct", 6, 9, seed=0, batch_size=4, progress=counts.append)
    assert sum(counts) == 9 and all(k > 0 for k in counts)


@pytest.mark.parametrize(("kw", "match"), [({"episodes": 0}, "episodes"), ({"n": 0}, "n must"),
                                           ({"batch_size": 0}, "batch_size")])  # fmt: skip
def test_evaluate_rejects_bad_sizes(short: Config, kw: dict[str, int], match: str) -> None:
    args: dict[str, int] = {"n": 6, "episodes": 4, **kw}
    with pytest.raises(ValueError, match=match):
        evaluate(short, "direct", seed=0, progress=False, **args)  # type: ignore[arg-type]


# --- registry -------------------------------------------------------------------------------------------


def test_baselines_are_registered_and_built(short: Config) -> None:
    for name in ("direct", "static_arc", "schedule"):
        assert name in available_policies()
        policy = make_policy(name, short)
        assert isinstance(policy, Policy) and policy.name == name
    assert best_policy() in available_policies()


def test_unknown_policy_lists_the_available_ones(short: Config) -> None:
    with pytest.raises(PolicyError, match=r"unknown policy 'nope' \(available: direct, static_arc, schedule"):
        make_policy("nope", short)
    with pytest.raises(PolicyError, match="unknown policy"):
        evaluate(short, "nope", 6, 2, seed=0, progress=False)


def test_learned_policies_need_their_files(short: Config, tmp_path: Path) -> None:
    """actor / expert+actor load the shipped actor by default; a missing or broken file is a clear error."""
    assert {"actor", "expert+actor"} <= set(available_policies())
    with pytest.raises(PolicyError, match="no actor file"):
        make_policy("actor", short, weights=str(tmp_path / "none.npz"))
    bad = tmp_path / "bad.npz"
    np.savez(bad, x=np.zeros(3))
    with pytest.raises(PolicyError, match="cannot load actor"):
        make_policy("actor", short, weights=str(bad))
    import shutil

    from formpursuit.policies.registry import shipped_actor_path

    lone = tmp_path / "lone" / "actor.npz"  # an actor without its model.npz beside it
    lone.parent.mkdir()
    shutil.copy(shipped_actor_path(), lone)
    with pytest.raises(PolicyError, match="learned model"):
        make_policy("expert+actor", short, weights=str(lone))


class _Still(Policy):
    name = "still"

    def act(self, obs: Observation, rng: np.random.Generator) -> PolicyAction:
        return PolicyAction(theta_dot=np.zeros_like(obs.theta), u=None)


def test_register_policy_extends_the_registry(short: Config) -> None:
    register_policy(PolicySpec("test_still", "never moves", lambda cfg, **kw: _Still()))
    try:
        assert "test_still" in available_policies()
        with pytest.raises(ValueError, match="already registered"):
            register_policy(PolicySpec("test_still", "again", lambda cfg, **kw: _Still()))
        r = evaluate(short.replace(**{"world.timeout_s": "1"}), "test_still", 3, 2, seed=0, progress=False)
        assert r.episodes == 2
    finally:
        from formpursuit.policies import registry

        registry._REGISTRY.pop("test_still", None)


def test_tiny_expert_run(short: Config) -> None:
    cfg = short.replace(**{"world.timeout_s": "0.5"})
    r = evaluate(cfg, "expert", 4, 2, seed=0, progress=False)
    assert r.episodes == 2 and r.outcome.shape == (2,)
    assert np.all(r.outcome == 0)  # nobody can capture or breach from the spawn regions within 0.5 s
    again = evaluate(cfg, "expert", 4, 2, seed=0, progress=False)
    np.testing.assert_array_equal(r.end_step, again.end_step)


@pytest.mark.slow
def test_keeping_freed_memory_changes_no_number() -> None:
    """The allocator setting (evaluation.memory) is taken on Linux with glibc and leaves results alone."""
    import platform
    import subprocess
    import sys

    code = (  # run_batch itself never touches the allocator; 'keep' sets it first
        "from formpursuit.evaluation import memory\n"
        "from formpursuit.policies.registry import make_policy\n"
        "from formpursuit.settings.config import load_config\n"
        "from formpursuit.sim.batched import run_batch\n"
        "import sys\n"
        "if sys.argv[1] == 'keep': assert memory.keep_freed_memory() and memory.keep_freed_memory()\n"
        "cfg = load_config()\n"
        "r = run_batch(cfg, make_policy('expert', cfg), 6, 4, 3)\n"
        "print(r.outcome.tolist(), r.end_step.tolist())\n"
    )
    runs = [
        subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True, timeout=120)
        for mode in ("keep", "plain")
    ]
    if platform.system() == "Linux" and platform.libc_ver()[0] == "glibc":
        assert runs[0].returncode == 0, runs[0].stderr
    assert runs[1].returncode == 0, runs[1].stderr
    if runs[0].returncode == 0:
        assert runs[0].stdout == runs[1].stdout and runs[0].stdout.startswith("[")
