"""Scale-free policies: a dynamically similar world gives the same episodes after rescaling (the oracle),
the lab profile's exceptions to similarity are exactly the named ones, and learned files carry their units."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from formpursuit.policies.actor import ACTOR_FORMAT, ACTOR_FORMAT_VERSION, NumpyActor
from formpursuit.policies.base import Observation
from formpursuit.policies.registry import PolicyError, learned_attacker_model, make_policy, shipped_model_path
from formpursuit.policies.scaled import Conversion, ScaledPolicy
from formpursuit.settings.config import Config, config_dir, load_config, with_scenario
from formpursuit.settings.units import (
    Scale,
    SimilarityWarning,
    in_units,
    reference_of,
    scale_of,
    similar_config,
    similarity_groups,
    similarity_report,
)
from formpursuit.sim.batched import run_batch

K_LEN, K_SPEED = 0.2, 0.05  # the paper's lab: lengths x 0.2, the defenders' speed x 0.05
K_TIME = K_LEN / K_SPEED


def _episodes(cfg: Config, policy_name: str, n: int, seed: int, episodes: int) -> dict[str, np.ndarray]:
    """Every step of ``episodes`` episodes in float64: positions, velocities, estimates, outcomes."""
    frames: list[tuple[np.ndarray, ...]] = []

    def keep(prev: object, new: object, info: object) -> None:
        s = new
        frames.append(tuple(np.array(a, dtype=np.float64) for a in (
            s.defender_pos, s.defender_vel, s.attacker_pos, s.attacker_vel, s.theta)))  # type: ignore[attr-defined]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SimilarityWarning)
        policy = make_policy(policy_name, cfg)
    res = run_batch(cfg, policy, n, seed=seed, episodes=episodes, on_step=keep)
    names = ("defender_pos", "defender_vel", "attacker_pos", "attacker_vel", "theta")
    out = {k: np.stack([f[i] for f in frames]) for i, k in enumerate(names)}
    out["outcome"], out["end_step"] = res.outcome, res.end_step
    return out


@pytest.fixture(scope="module")
def paper_short() -> Config:
    return load_config(overrides=["world.timeout_s=6"])  # 90 steps: long enough to assemble and close in


@pytest.mark.parametrize("policy", ["direct", "static_arc", "schedule", "actor", "expert", "expert+actor"])
def test_similar_world_gives_the_same_episodes(paper_short: Config, policy: str) -> None:
    """The oracle: lengths x 0.2 and speeds x 0.05 give the paper-scale episodes, rescaled, to float
    tolerance, for every policy (the shipped actor and model were made at paper scale)."""
    small = similar_config(paper_short, K_LEN, K_SPEED)
    assert small.world.dt == pytest.approx(paper_short.world.dt * K_TIME, rel=1e-15)
    a = _episodes(paper_short, policy, n=6, seed=3, episodes=4)
    b = _episodes(small, policy, n=6, seed=3, episodes=4)
    np.testing.assert_array_equal(a["outcome"], b["outcome"])
    np.testing.assert_array_equal(a["end_step"], b["end_step"])
    tol = {"rtol": 1e-7, "atol": 1e-8}
    np.testing.assert_allclose(b["defender_pos"] / K_LEN, a["defender_pos"], **tol)
    np.testing.assert_allclose(b["attacker_pos"] / K_LEN, a["attacker_pos"], **tol)
    np.testing.assert_allclose(b["defender_vel"] / K_SPEED, a["defender_vel"], **tol)
    np.testing.assert_allclose(b["attacker_vel"] / K_SPEED, a["attacker_vel"], **tol)
    theta_b = Conversion(1 / K_LEN, 1 / K_SPEED).theta(b["theta"])
    np.testing.assert_allclose(theta_b, a["theta"], **tol)
    assert np.abs(a["defender_pos"][-1] - a["defender_pos"][0]).max() > 1.0  # the robots did move


def test_policies_run_unwrapped_in_their_own_units(paper_short: Config) -> None:
    for name in ("schedule", "static_arc", "actor"):
        assert not isinstance(make_policy(name, paper_short), ScaledPolicy)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a similar world raises no similarity warning
        small = make_policy("actor", similar_config(paper_short, K_LEN, K_SPEED))
    assert isinstance(small, ScaledPolicy) and small.name == "actor"


def test_similar_config_keeps_every_similarity_number() -> None:
    cfg = load_config(scenario="arena")
    for k_len, k_speed in ((0.2, 0.05), (3.0, 0.7), (1e-3, 1e-2)):
        other = similar_config(cfg, k_len, k_speed)
        assert scale_of(other).length == pytest.approx(k_len * scale_of(cfg).length)
        assert similarity_report(other, reference_of([cfg])) == []
        ga, gb = similarity_groups(cfg), similarity_groups(other)
        assert ga.keys() == gb.keys()
        for key in ga:
            assert gb[key] == pytest.approx(ga[key], rel=1e-12), key
    assert in_units(cfg, scale_of(cfg)) is cfg


def test_lab_profile_differs_from_the_paper_only_where_named() -> None:
    """config/lab.yaml is the paper's `arena` world with lab-like bodies (config/bodies.yaml) in lab units
    except for the exceptions it names: its 15 Hz control (finer steps), the 4 m x 5 m arena (similar: 4 m x
    6 m) and the paper's lab attacker (0.15 m/s, 1.5 x the defenders' speed where the simulation has 1.25 x).
    Against the paper's points, the bodies and the capture at contact plus a margin differ too."""
    lab = load_config(config_dir() / "lab.yaml")
    assert (scale_of(lab).length, scale_of(lab).speed) == (0.2, pytest.approx(0.1))
    bodies = load_config(config_dir() / "bodies.yaml", scenario="arena")
    lines = similarity_report(lab, reference_of([bodies]))
    names = sorted(line.split(" = ")[0] for line in lines)
    assert names == ["attacker.k_ap/A", "attacker.u_max/A", "world.dt/T", "world.field_y/L"]
    points = sorted(line.split(" = ")[0] for line in similarity_report(
        lab, reference_of([load_config(scenario="arena")])))
    assert sorted(set(points) - set(names)) == ["bodies.attacker_radius/L", "bodies.defender_radius/L",
                                                "bodies.margin/L", "world.r_cap/L"]
    groups = similarity_groups(lab)
    assert groups["world.dt/T"] == pytest.approx((1 / 15) / 2.0)
    assert groups["attacker.u_max/A"] / groups["attacker.drag*T"] == pytest.approx(1.5)  # speed ratio
    assert groups["world.field_y/L"] == pytest.approx(25.0)
    # the expert keeps the paper's horizon in the lab's time unit
    assert lab.expert.prediction_step(lab.world.dt) / scale_of(lab).time == pytest.approx((1 / 15) / 0.5)


def test_not_similar_world_warns_naming_the_numbers() -> None:
    lab = load_config(config_dir() / "lab.yaml")
    for name in ("actor", "schedule", "expert"):
        with pytest.warns(SimilarityWarning, match=r"world\.dt/T = 0\.03333 \(made for 0\.1333\)"):
            make_policy(name, lab)


def test_scenarios_are_merged_in_the_papers_units(tmp_path: Path) -> None:
    small = similar_config(load_config(), K_LEN, K_SPEED)
    evasive = with_scenario(small, "evasive")
    assert evasive.attacker.k_ap == pytest.approx(8.0 * K_SPEED**2 / K_LEN)
    assert similarity_report(evasive, reference_of([load_config(scenario="evasive")])) == []
    lab = load_config(config_dir() / "lab.yaml")
    changed = {k for k, v in with_scenario(lab, "evasive").to_dict()["attacker"].items()
               if v != lab.to_dict()["attacker"][k]}
    assert changed == {"k_ap"}  # nothing else moves, not even by a rounding
    assert with_scenario(lab, "arena") == lab  # the lab already has walls
    # load_config brings the scenario to the units of the profile: a lab profile that leaves the
    # attacker's pull to the scenario gets the scenario's attacker at lab scale
    profile = (config_dir() / "lab.yaml").read_text().replace("  k_ap: 0.2625", "  # k_ap from the scenario")
    (tmp_path / "lab_no_kap.yaml").write_text(profile)
    assert "k_ap" not in profile.split("attacker:")[1].split("formation:")[0].replace("# k_ap", "")
    cautious = load_config(tmp_path / "lab_no_kap.yaml", scenario="cautious")
    assert cautious.attacker.k_ap == pytest.approx(5.0 * 0.05**2 / 0.2)
    assert load_config(tmp_path / "lab_no_kap.yaml", scenario="cautious",
                       overrides=["world.rho_p=0.8"]).attacker.k_ap == pytest.approx(5.0 * 0.05**2 / 0.4)


DIMENSIONLESS = {
    "world.walls", "formation.beta_max", "expert.n_p", "expert.n_c", "expert.particles", "expert.iterations",
    "expert.c1", "expert.c2", "expert.inertia", "expert.init_velocity_frac", "expert.init_sigma_frac",
    "expert.capture_model", "expert.k_cap", "expert.k_pro", "expert.k_dis", "expert.k_ali", "expert.k_ene",
    "attacker.strategy", "attacker.params", "defence.filter", "defence.attacker_filter",
}
"""Every key that is not in DIMENSIONS, with the reason it is a pure number: a flag, an angle, a count,
PSO settings, cost weights of scale-free terms (formpursuit.policies.cost), the attacker strategy's name and
its parameters (the suite's are stated in the units L and L / v_d_max, docs/attackers.md)."""


def test_every_config_key_has_a_dimension() -> None:
    """A key added to the world or the expert must be listed in DIMENSIONS or here, else similar worlds
    would silently keep it unscaled."""
    from formpursuit.settings.units import DIMENSIONS

    data = load_config().to_dict()
    sections = ("world", "defender", "defence", "bodies", "attacker", "formation", "rates", "negotiation",
                "expert")
    keys = {f"{section}.{name}" for section in sections for name in data[section]}
    keys.discard("formation.init_noise")  # per component: INIT_NOISE_DIMENSIONS
    keys.discard("bodies.footprint")  # every coordinate a length (rescale_values)
    assert keys - set(DIMENSIONS) == DIMENSIONLESS
    assert set(DIMENSIONS) <= keys


def test_corrupt_units_in_an_actor_file_are_clear_errors(tmp_path: Path) -> None:
    from formpursuit.learn.nets import units_dict

    rng = np.random.default_rng(1)
    good = _actor_params(rng, units_dict(Scale(0.2, 0.1), {"world.dt/T": [0.1]}))
    for key, bad in (("scale_length", np.zeros(2)), ("scale_speed", np.array(-1.0)),
                     ("scale_length", np.array("x")), ("made_for", np.array("{}")),
                     ("made_for", np.array('{"world.dt/T": [NaN]}')), ("made_for", np.array("[1, 2]"))):
        np.savez(tmp_path / "a.npz", **{**good, key: bad})
        with pytest.raises(PolicyError, match="cannot load actor"):
            make_policy("actor", load_config(), weights=str(tmp_path / "a.npz"))
    lone = {k: v for k, v in good.items() if k != "scale_speed"}
    np.savez(tmp_path / "a.npz", **lone)
    with pytest.raises(PolicyError, match="go together"):
        make_policy("actor", load_config(), weights=str(tmp_path / "a.npz"))


def _actor_params(rng: np.random.Generator, units: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    dims = [9, 18, 18, 5]
    p: dict[str, np.ndarray] = {
        "format": np.array(ACTOR_FORMAT), "version": np.array(ACTOR_FORMAT_VERSION),
        "activation": np.array("tanh"), "input_transform": np.array("raw"), "bounded": np.array(1),
        "n_layers": np.array(3), "in_offset": np.zeros(9), "in_scale": np.full(9, 2.0),
        "out_scale": np.array([0.08, 0.08, 0.375, 0.05, 0.5]), **units,
    }
    for i in range(3):
        p[f"W{i}"] = rng.normal(size=(dims[i], dims[i + 1])) / np.sqrt(dims[i])
        p[f"b{i}"] = rng.normal(size=dims[i + 1]) * 0.1
    return p


def test_an_actor_trained_at_lab_scale_serves_the_paper(tmp_path: Path) -> None:
    """An actor file that says it was made at 0.2 m / 0.1 m/s gets lab-unit inputs at paper scale and its
    rates come back in paper units."""
    from formpursuit.learn.nets import units_dict

    rng = np.random.default_rng(7)
    lab_scale = Scale(0.2, 0.1)
    lab_like = similar_config(load_config(), 0.2, 0.05)
    params = _actor_params(rng, units_dict(lab_scale, reference_of([lab_like])))
    np.savez(tmp_path / "lab_actor.npz", **params)
    raw = NumpyActor(params)
    assert raw.scale == lab_scale
    paper = load_config()
    policy = make_policy("actor", paper, weights=str(tmp_path / "lab_actor.npz"))
    theta = np.array([[[1.0, -2.0, 0.3, 1.5, -1.0], [0.5, 0.1, -2.0, 0.8, -3.0]]])
    s_a = np.array([[6.0, -4.0, -1.5, 1.0]])
    obs = Observation(theta=theta, attacker=s_a, defender_pos=np.zeros((1, 2, 2)),
                      defender_vel=np.zeros((1, 2, 2)), episode=np.array([0]), step=0)
    got = policy.act(obs, rng).theta_dot
    assert Conversion.between(scale_of(paper), lab_scale) == Conversion(0.2, 0.05)
    theta_lab = theta * [0.2, 0.2, 1.0, 0.2, 1.0]  # p_c and zeta are lengths, phi and beta angles
    s_a_lab = s_a * [0.2, 0.2, 0.05, 0.05]
    want = raw(theta_lab, s_a_lab[:, None, :])
    want[..., [0, 1, 3]] /= 0.05
    want[..., [2, 4]] *= 0.2 / 0.05
    np.testing.assert_allclose(got, want, rtol=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # made for the similar lab world: no warning at paper scale
        make_policy("actor", paper, weights=str(tmp_path / "lab_actor.npz"))


def test_learned_model_is_brought_to_the_run_units(tmp_path: Path) -> None:
    paper = load_config()
    at_paper = learned_attacker_model(paper)
    small = similar_config(paper, K_LEN, K_SPEED)
    at_lab = learned_attacker_model(small)
    assert at_lab.params.k_ap == pytest.approx(at_paper.params.k_ap * K_SPEED**2 / K_LEN, rel=1e-12)
    assert at_lab.params.k_ad == pytest.approx(at_paper.params.k_ad * K_SPEED**2, rel=1e-12)
    assert at_lab.params.r_safe == pytest.approx(at_paper.params.r_safe * K_LEN, rel=1e-12)
    assert at_lab.params.r_avo == pytest.approx(at_paper.params.r_avo * K_LEN, rel=1e-12)
    assert at_lab.dt == pytest.approx(small.world.dt)
    with np.load(shipped_model_path()) as f:
        data = {k: f[k] for k in f.files}
    data.update(scale_length=np.array(0.2), scale_speed=np.array(0.1))  # the same numbers, "learned" at lab
    np.savez(tmp_path / "model.npz", **data)
    lab_units = learned_attacker_model(paper, tmp_path / "model.npz")
    assert lab_units.params.k_ap == pytest.approx(float(data["k_ap"]) * 20.0**2 / 5.0, rel=1e-12)
    assert lab_units.params.k_ad == pytest.approx(float(data["k_ad"]) * 20.0**2, rel=1e-12)
    assert lab_units.params.r_safe == pytest.approx(float(data["r_safe"]) * 5.0, rel=1e-12)
    assert lab_units.params.r_avo == pytest.approx(float(data["r_avo"]) * 5.0, rel=1e-12)
    for key, bad in (("k_ap", np.nan), ("r_safe", -1.0), ("r_avo", 0.5 * float(data["r_safe"]))):
        np.savez(tmp_path / "bad.npz", **{**data, key: np.array(bad)})
        with pytest.raises(PolicyError, match="not an attacker's"):
            learned_attacker_model(paper, tmp_path / "bad.npz")


def test_scale_rejects_bad_units() -> None:
    for bad in ((0.0, 1.0), (1.0, -2.0), (float("nan"), 1.0), (1.0, float("inf"))):
        with pytest.raises(ValueError, match="finite number > 0"):
            Scale(*bad)
    with pytest.raises(ValueError):
        similar_config(load_config(), 0.0, 1.0)


def test_command_line_says_which_numbers_differ(capsys: pytest.CaptureFixture[str]) -> None:
    from formpursuit.cli import main

    lab = str(config_dir() / "lab.yaml")
    assert main(["evaluate", "--policy", "schedule", "--config", lab, "--episodes", "2", "--seed", "0",
                 "--set", "world.timeout_s=2", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert err.count("formpursuit: warning: policy 'schedule' runs in a world that is not similar") == 1
    assert "world.field_y/L = 25 (made for 30)" in err and "world.dt/T" in err


def test_a_policy_made_when_the_unit_was_r_cap_still_compares_the_capture_distance() -> None:
    """References stored before the unit of length became rho_p / 2 hold ``world.rho_p/L`` (then rho_p /
    r_cap) and no ``world.r_cap/L``: the capture distance is compared through it."""
    old = {"world.rho_p/L": [2.0], "world.dt/T": [2.0 / 15]}
    assert similarity_report(load_config(), old) == []
    lines = similarity_report(load_config(overrides=["world.r_cap=2.5"]), old)
    assert lines == ["world.r_cap/L = 2.5 (made for 1)"], lines
