"""The trained policy shipped in formpursuit/shipped/: it loads without torch, agrees with torch, captures."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from formpursuit.policies.registry import make_policy, shipped_actor_path, shipped_model_path
from formpursuit.settings.config import Config
from formpursuit.sim.batched import Outcome, run_batch


def test_shipped_files_exist_and_are_small() -> None:
    for path in (shipped_actor_path(), shipped_model_path()):
        assert path.is_file(), f"{path.name} is not shipped"
        assert path.stat().st_size < 64 * 1024


def test_shipped_actor_loads_without_torch() -> None:
    code = (
        "import sys; sys.modules['torch'] = None\n"  # any import of torch now fails
        "from formpursuit.settings.config import load_config\n"
        "from formpursuit.policies.registry import make_policy\n"
        "p = make_policy('actor', load_config()); print(p.name)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "actor"


def test_numpy_and_torch_inference_agree_on_the_shipped_actor() -> None:
    pytest.importorskip("torch")
    from formpursuit.learn import nets
    from formpursuit.policies.actor import NumpyActor

    with np.load(shipped_actor_path(), allow_pickle=False) as f:
        torch_actor = nets.actor_from_dict({k: f[k] for k in f.files})
    np_actor = NumpyActor.load(shipped_actor_path())
    rng = np.random.default_rng(0)
    theta = rng.normal(size=(256, 5)) * [5, 5, 2, 1, 3]
    s_a = rng.normal(size=(256, 4)) * [8, 8, 1.5, 1.5]
    n = rng.integers(3, 11, size=(256,)) if np_actor.uses_team_size else None
    np.testing.assert_allclose(np_actor(theta, s_a, n), torch_actor.act(theta, s_a, n), atol=1e-10)


def test_shipped_model_is_the_attacker() -> None:
    with np.load(shipped_model_path(), allow_pickle=False) as f:
        phi = np.array([float(f[k]) for k in ("k_ap", "k_ad", "r_safe", "r_avo")])
    np.testing.assert_allclose(phi, [17.5, 8.0, 1.0, 10.0], rtol=0.05)  # within 5% of the true numbers


@pytest.mark.parametrize(("scenario_k_ap", "n"), [("17.5", 6), ("17.5", 5), ("17.5", 8)])
def test_shipped_actor_captures_in_seeded_scenarios(cfg: Config, scenario_k_ap: str, n: int) -> None:
    c = cfg.replace(**{"attacker.k_ap": scenario_k_ap, "world.timeout_s": "60"})
    res = run_batch(c, make_policy("actor", c), n, seed=123, episodes=64)
    assert (res.outcome == Outcome.CAPTURE).mean() >= 0.85
