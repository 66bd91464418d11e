"""Configuration: loads Table I, overrides, and promised errors for bad input."""

from __future__ import annotations

from pathlib import Path

import pytest

from formpursuit.settings.config import (
    CaptureModel,
    Config,
    ConfigError,
    config_dir,
    load_config,
    scenario_names,
)


def test_paper_values(cfg: Config) -> None:
    assert cfg.defender.u_max == 15.0 and cfg.defender.drag == 7.5
    assert cfg.attacker.u_max == 17.5 and cfg.attacker.drag == 7.0
    assert cfg.defender.v_max == pytest.approx(2.0)
    assert cfg.attacker.v_max == pytest.approx(2.5)
    assert (cfg.world.r_cap, cfg.world.r_com, cfg.world.rho_p) == (1.0, 4.0, 2.0)
    assert (cfg.attacker.r_safe, cfg.attacker.r_avo, cfg.attacker.k_ad) == (1.0, 10.0, 8.0)
    assert (cfg.expert.n_p, cfg.expert.n_c, cfg.expert.c1, cfg.expert.c2) == (5, 2, 0.1, 0.1)
    assert cfg.world.max_steps == 1800  # 120 s at 15 Hz
    assert isinstance(cfg.expert.capture_model, CaptureModel)


def test_scenarios_override(cfg: Config) -> None:
    assert set(scenario_names()) >= {"paper", "evasive", "cautious", "arena"}
    assert load_config(scenario="evasive").attacker.k_ap == 8.0
    assert load_config(scenario="cautious").attacker.k_ap == 5.0
    arena = load_config(scenario="arena")
    assert arena.world.walls and arena.attacker.k_ap == cfg.attacker.k_ap
    assert not cfg.world.walls


def test_set_overrides_and_file_layer(tmp_path: Path) -> None:
    f = tmp_path / "lab.yaml"
    f.write_text("attacker:\n  k_ap: 9.0\nworld:\n  timeout_s: 60\n")
    c = load_config(f, scenario="cautious", overrides=["world.walls=true", "expert.particles=7"])
    assert c.attacker.k_ap == 9.0  # the file overrides the scenario
    assert c.world.timeout_s == 60.0 and isinstance(c.world.timeout_s, float)
    assert c.world.walls is True and c.expert.particles == 7


def test_to_dict_round_trip(cfg: Config) -> None:
    from formpursuit.settings.config import from_dict

    assert from_dict(cfg.to_dict()) == cfg


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("attacker.r_safe=-1", "attacker.r_safe"),
        ("world.rho_p=-2", "world.rho_p"),
        ("defender.u_max=20", "defender.u_max"),
        ("defender.u_max=17.5", "defender.u_max"),
        ("attacker.k_ap=fast", "attacker.k_ap"),
        ("expert.particles=2.5", "expert.particles"),
        ("world.walls=3", "world.walls"),
        ("expert.capture_model=laser", "expert.capture_model"),
        ("attacker.speed=3", "attacker.speed"),
        ("nosuch.key=1", "nosuch"),
        ("formation.init_noise=[1,2]", "formation.init_noise"),
        ("world.timeout_s=.nan", "world.timeout_s"),
        ("attacker.r_avo=0.5", "attacker.r_avo"),
        ("defender.drag=5", "defender.drag"),
        ("train.scenarios=[paper,moon]", "train.scenarios"),
        ("train.scenarios=paper", "train.scenarios"),
        ("train.validate_scenarios=[paper,paper]", "train.validate_scenarios"),
        ("train.team_sizes=[5,0]", "train.team_sizes"),
        ("train.validate_defenders=[5,x]", r"train.validate_defenders\[1\]"),
        ("train.lr_actor_final=0", "train.lr_actor_final"),
        ("train.actor_minibatch=-1", "train.actor_minibatch"),
        ("train.parallel_episodes=3", "train.parallel_episodes"),
    ],
)
def test_bad_values_name_the_key(override: str, key: str) -> None:
    extra = ["train.scenarios=[paper,evasive]", "train.team_sizes=[5,6]"] if "parallel" in key else []
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_config(overrides=[*extra, override])


def test_training_lists_and_with_scenario(cfg: Config) -> None:
    from formpursuit.settings.config import with_scenario

    assert cfg.train.scenarios == () and cfg.train.team_sizes == () and cfg.train.lr_actor_final == 1.0
    c = load_config(overrides=["train.scenarios=[evasive, arena]", "train.validate_defenders=[5, 8]",
                               "attacker.k_ad=7"])
    assert c.train.scenarios == ("evasive", "arena") and c.train.validate_defenders == (5, 8)
    ev, ar = with_scenario(c, "evasive"), with_scenario(c, "arena")
    assert ev.attacker.k_ap == 8.0 and not ev.world.walls and ev.attacker.k_ad == 7  # merged over c
    assert ar.world.walls and ar.attacker.k_ap == c.attacker.k_ap
    assert with_scenario(c, "paper").train == c.train
    with pytest.raises(ConfigError, match="scenario 'moon'"):
        with_scenario(c, "moon")


def test_unknown_key_in_file_is_an_error(tmp_path: Path) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text("defender:\n  k_pp: 3\n")
    with pytest.raises(ConfigError, match=r"defender\.k_pp: unknown key"):
        load_config(f)


def test_unknown_scenario_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="scenario 'moon'"):
        load_config(scenario="moon")
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "absent.yaml")
    bad = tmp_path / "broken.yaml"
    bad.write_text("world: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)


def test_malformed_set() -> None:
    with pytest.raises(ConfigError, match=r"expected section\.key=value"):
        load_config(overrides=["walls"])


def test_a_stored_configuration_of_an_older_version_loads_with_the_new_defaults(cfg: Config) -> None:
    from formpursuit.settings.config import from_stored

    old = cfg.replace(**{"attacker.k_ap": "8.0"}).to_dict()
    del old["train"]["mirror_augment"]  # a key added after that file was written
    loaded = from_stored(old)
    assert loaded.attacker.k_ap == 8.0 and loaded.train.mirror_augment is False
    old["train"]["no_such_key"] = 1
    with pytest.raises(ConfigError, match="no_such_key"):
        from_stored(old)


def test_robot_settings_must_fit_the_configuration(cfg: Config) -> None:
    assert cfg.robot_settings_problems(15.0, 2.0) == []
    problems = cfg.robot_settings_problems(10.0, 0.22)
    assert len(problems) == 2
    assert "tick rate 10 Hz but world.dt = 0.0666667 s (15 Hz)" in problems[0]
    assert "speed limit 0.22 m/s but the team's top speed defender.v_max = 2 m/s" in problems[1]
    lab = load_config(config_dir() / "lab.yaml")
    assert lab.robot_settings_problems(15.0, 0.1) == []
