"""Rosters (formpursuit.settings.roster): the shipped ones, what a file may say, and clear errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import yaml

from formpursuit.settings.config import ConfigError, config_dir, load_config
from formpursuit.settings.roster import RosterRobot, load_roster, roster_from_dict, team_roster

ROSTERS = config_dir() / "rosters"


def write(tmp_path: Path, data: object) -> Path:
    path = tmp_path / "roster.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def minimal(**robot_a: object) -> dict[str, object]:
    return {"defaults": {"all": {"omega_max": 1.0}},
            "robots": {"d0": {"role": "defender"}, "d1": {"role": "defender"}, "a": {"role": "attacker",
                                                                                     **robot_a}}}


@pytest.mark.parametrize(("name", "backend", "base"), [("paper", "sim", "ideal"), ("lab", "sim", "burger"),
                                                        ("lab_real", "real", "burger")])
def test_the_shipped_rosters_are_the_paper_and_the_lab(name: str, backend: str, base: str) -> None:
    roster = load_roster(ROSTERS / f"{name}.yaml")
    assert [r.name for r in roster.robots] == ["d0", "d1", "d2", "d3", "d4", "d5", "a"]
    assert roster.team_size == 6 and roster.prefix == "d" and roster.attacker_name == "a"
    assert {r.backend for r in roster.robots} == {backend} and {r.base for r in roster.robots} == {base}
    assert all(r.stamped and r.base_command_topic == f"/{r.name}/cmd_vel" for r in roster.robots)
    assert all(r.mocap_body == r.name for r in roster.robots)
    cfg = load_config(roster.config)
    if name != "paper":
        assert roster.config == str((config_dir() / "lab.yaml").resolve())
        assert roster.params_files == (str((config_dir() / "ros_lab.yaml").resolve()),)
        # the paper's lab limits (Sec. V): exact, the files state them
        assert [r.omega_max for r in roster.robots] == [1.2] * 6 + [2.4]
    assert roster.problems(cfg) == []  # every robot's base can drive the planned top speed


def test_the_file_s_order_does_not_matter_and_defaults_apply_by_role(tmp_path: Path) -> None:
    roster = load_roster(write(tmp_path, {
        "defaults": {"all": {"base": "waffle"}, "defender": {"omega_max": 1.5},
                     "attacker": {"omega_max": 1.8}},
        "robots": {"a": {"role": "attacker", "body": "tb3_02"}, "d1": {"role": "defender", "omega_max": 1.0},
                   "d0": {"role": "defender", "base": "burger"}}}))
    assert [r.name for r in roster.robots] == ["d0", "d1", "a"]
    assert [r.omega_max for r in roster.robots] == [1.5, 1.0, 1.8]
    assert roster.mocap_bodies() == {"a": "tb3_02"}
    assert [r.base for r in roster.robots] == ["burger", "waffle", "waffle"]


def test_flags_override_a_roster_for_one_run() -> None:
    roster = load_roster(ROSTERS / "lab.yaml")
    four = roster.overridden(defenders=4, backend="real", base="waffle_pi", without_attacker=True)
    assert [r.name for r in four.robots] == ["d0", "d1", "d2", "d3"] and four.attacker is None
    assert {r.backend for r in four.robots} == {"real"} and {r.base for r in four.robots} == {"waffle_pi"}
    assert four.config == roster.config
    eight = roster.overridden(defenders=8, prefix="r", attacker="x")  # two more made like the last one
    assert [r.name for r in eight.robots] == [*(f"r{i}" for i in range(8)), "x"]
    assert eight.robots[7] == dataclasses.replace(roster.robots[5], name="r7")
    with pytest.raises(ConfigError, match=r"--defenders must be >= 1"):
        roster.overridden(defenders=0)


def test_a_roster_from_the_team_flags_round_trips_through_its_file(tmp_path: Path) -> None:
    roster = team_roster(3, prefix="r", attacker="x", backend="sim", base="ideal")
    assert [r.name for r in roster.robots] == ["r0", "r1", "r2", "x"]
    again = load_roster(roster.write(tmp_path / "run_roster.yaml"))
    assert again.robots == roster.robots


def test_a_base_too_slow_for_the_plan_is_a_problem() -> None:
    cfg = load_config()  # the paper's field: defenders plan 2 m/s, a Burger does 0.22 m/s
    roster = team_roster(2, base="burger", defender_omega_max=3.0)
    problems = roster.problems(cfg)
    assert any("d0: the configuration's defender top speed 2 m/s is beyond its base's 0.22 m/s" in p
               for p in problems)
    assert any("omega_max 3 rad/s is beyond its base's 2.84 rad/s" in p for p in problems)


@pytest.mark.parametrize(("change", "message"), [
    ({"robots": {}}, r"robots must map each robot's name"),
    ({"robots": {"d0": {"role": "pilot", "omega_max": 1}}}, r"robots\.d0\.role must be one of"),
    ({"robots": {"d0": {"role": "defender"}}, "defaults": {}}, r"robots\.d0\.omega_max: give"),
    ({"robots": {"d0": {"role": "defender", "omega_max": -1}}}, r"omega_max must be a finite number > 0"),
    ({"robots": {"d0": {"role": "defender", "omega_max": ".nan"}}}, r"omega_max must be a finite number"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1, "speed": 2}}}, r"unknown field\(s\) speed"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1, "base": "roomba"}}}, r"base must be one of"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1, "backend": "gazebo"}}}, r"backend must be one"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1, "command_type": "Pose"}}}, r"command_type must"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1, "command_topic": "cmd"}}}, r"absolute topic"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1}, "d2": {"role": "defender", "omega_max": 1}}},
     r"named by one prefix and their index in order \(d0, d1;.*got d0, d2"),
    ({"robots": {"a": {"role": "attacker", "omega_max": 1}}}, r"lists no defender"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1}, "a": {"role": "attacker", "omega_max": 1},
                 "b": {"role": "attacker", "omega_max": 1}}}, r"more than one attacker"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1, "body": "x"},
                 "a": {"role": "attacker", "omega_max": 1, "body": "x"}}},
     r"mocap body\(ies\) x given to two"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1, "backend": "real"},
                 "a": {"role": "attacker", "omega_max": 1}}}, r"same backend"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1}, "d1": {"role": "attacker", "omega_max": 1}}},
     r"attacker's name must not look like a defender's"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1}}, "teams": 2}, r"unknown key\(s\) teams"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1, "command_type": "Twist"},
                 "a": {"role": "attacker", "omega_max": 1}}}, r"the same command_type"),
    ({"robots": {"d0": {"role": "defender", "omega_max": 1, "command_topic": "/x/{name}/cmd"},
                 "a": {"role": "attacker", "omega_max": 1}}}, r"the same command_topic"),
    ({"defaults": {"all": {"command_topic": "/cmd_vel"}},
      "robots": {"d0": {"role": "defender", "omega_max": 1}, "a": {"role": "attacker", "omega_max": 1}}},
     r"gives every robot the same topic: put \{name\} in it"),
    ({"robots": {"0d": {"role": "defender", "omega_max": 1}}}, r"a robot's name must be letters"),
])
def test_bad_rosters_are_clear_errors(change: dict[str, object], message: str) -> None:
    data = {"defaults": {"all": {}}, **change}
    with pytest.raises(ConfigError, match=message):
        roster_from_dict(yaml.safe_load(yaml.safe_dump(data)), source="bad.yaml")


def test_what_a_user_trips_over_is_caught(tmp_path: Path) -> None:
    path = tmp_path / "twice.yaml"
    path.write_text("defaults: {all: {omega_max: 1}}\nrobots:\n  d0: {role: defender}\n"
                    "  d1: {role: defender}\n  d1: {role: defender, body: other}\n")
    with pytest.raises(ConfigError, match=r"key\(s\) given twice: d1"):  # not silently one robot fewer
        load_roster(path)
    path.write_text("defaults: {all: {omega_max: 1}}\nrobots:\n  d0: {role: defender}\n"
                    "  on: {role: attacker}\n")
    with pytest.raises(ConfigError, match=r"robot name True is not a string \(quote it\)"):
        load_roster(path)
    with pytest.raises(ConfigError, match=r"robots\.d0\.omega_max: give"):
        roster_from_dict({"defaults": {"all": {"omega_max": 1}}, "robots": {"d0": {"role": "defender",
                                                                                     "omega_max": None}}})
    with pytest.raises(ConfigError, match=r"v_max 5 m/s is above what a burger base does \(0.22 m/s\)"):
        roster_from_dict({"robots": {"d0": {"role": "defender", "omega_max": 1, "base": "burger",
                                            "v_max": 5.0}}})
    with pytest.raises(ConfigError, match=r"robots\.d0\.backend must be a text"):
        roster_from_dict({"robots": {"d0": {"role": "defender", "omega_max": 1, "backend": None}}})
    with pytest.raises(ConfigError, match=r"params_files must be a list"):
        roster_from_dict({"params_files": "", "robots": {"d0": {"role": "defender", "omega_max": 1}}})
    # a prefix that ends in a digit (tb3 -> tb30, tb31, ... tb310) and more than ten defenders
    many = team_roster(11, prefix="tb3")
    assert many.prefix == "tb3" and many.defenders[-1].name == "tb310"
    shuffled = {r.name: {"role": r.role, "omega_max": 1} for r in reversed(many.robots)}
    assert load_roster(write(tmp_path, {"robots": shuffled})).robots == replace_omega(many.robots, 1.0)
    with pytest.raises(ConfigError, match=r"in order \(d0, d1\b.*got d1, d2"):
        roster_from_dict({"robots": {"d1": {"role": "defender", "omega_max": 1},
                                     "d2": {"role": "defender", "omega_max": 1}}})
    # a base given for one run drops the v_max that said what the other base does
    waffle = roster_from_dict({"robots": {"d0": {"role": "defender", "omega_max": 1, "base": "waffle",
                                                 "v_max": 0.26}}})
    assert waffle.overridden(base="burger").robots[0].base_limits() == (0.22, 2.84)


def replace_omega(robots: tuple[RosterRobot, ...], omega: float) -> tuple[RosterRobot, ...]:
    return tuple(dataclasses.replace(r, omega_max=omega) for r in robots)


def test_unreadable_and_malformed_files_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"roster .*missing\.yaml: cannot read it"):
        load_roster(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("robots: [unclosed\n")
    with pytest.raises(ConfigError, match=r"roster .*bad\.yaml: not YAML"):
        load_roster(bad)
    bad.write_text("- just a list\n")
    with pytest.raises(ConfigError, match=r"expected a mapping with 'robots'"):
        load_roster(bad)


def test_relative_paths_are_the_roster_file_s(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "r.yaml"
    path.write_text(yaml.safe_dump({**minimal(), "config": "../lab.yaml", "params_files": ["p.yaml"],
                                    "keys": "/abs/keys"}))
    roster = load_roster(path)
    assert roster.config == str((tmp_path / "lab.yaml").resolve())
    assert roster.params_files == (str((tmp_path / "sub" / "p.yaml").resolve()),)
    assert roster.keys == "/abs/keys"


def test_a_robot_may_have_a_radius_of_its_own_and_the_others_take_the_configuration_s(tmp_path: Path) -> None:
    lab = load_config(config_dir() / "lab.yaml")
    roster = roster_from_dict(minimal(radius=0.12))
    assert roster.robot("d0").radius is None and roster.robot("a").radius == 0.12
    assert roster.radii(lab) == {"d0": 0.105, "d1": 0.105, "a": 0.12}
    assert roster.radii(load_config()) == {"d0": 0.0, "d1": 0.0, "a": 0.12}  # the paper's points
    again = load_roster(roster.write(tmp_path / "copy.yaml"))
    assert again.robots == roster.robots
    assert roster_from_dict(minimal(radius=0)).robot("a").radius == 0.0  # a point
    # a file written before bodies existed reads as before
    assert all(r.radius is None for r in load_roster(ROSTERS / "lab.yaml").robots)


@pytest.mark.parametrize(("radius", "message"), [(-0.1, ">= 0"), (1.5, "absurd"), ("0.1", "number"),
                                                  (float("nan"), "number"), (True, "number")])
def test_a_bad_radius_is_a_clear_error(radius: object, message: str) -> None:
    with pytest.raises(ConfigError, match=f"robots.a.radius.*{message}"):
        roster_from_dict(minimal(radius=radius))


def test_a_radius_the_configuration_cannot_hold_is_a_problem() -> None:
    lab = load_config(config_dir() / "lab.yaml")  # a 4 m x 5 m field, r_cap 0.25 m, Burgers of 0.105 m
    assert roster_from_dict(minimal(radius=0.14)).problems(lab) == []  # contact 0.245 m: within r_cap
    big = roster_from_dict(minimal(radius=0.5)).body_problems(lab)
    assert any("a: radius 0.5 m is absurd" in p for p in big), big
    meets = roster_from_dict(minimal(radius=0.2)).problems(lab)
    assert [p.split(":")[0] for p in meets] == ["d0", "d1"] and "capture would be a collision" in meets[0]


def test_the_judges_body_radii_are_the_configuration_s_with_the_roster_s_own_over_them() -> None:
    from formpursuit_nodes.kit.roster import body_radii, radii_param, sim_params

    lab = load_config(config_dir() / "lab.yaml")
    names = ["d0", "d1", "a"]
    assert body_radii("", names, lab) == [0.105, 0.105, 0.105]
    assert body_radii("d1=0.12, a=0", names, lab) == [0.105, 0.12, 0.0]
    roster = roster_from_dict(minimal(radius=0.14))
    assert radii_param(roster) == "a=0.14" and sim_params(roster)["body_radii"] == "a=0.14"
    assert "body_radii" not in sim_params(roster_from_dict(minimal()))  # nothing of its own: nothing said
    assert body_radii(radii_param(roster), names, lab) == list(roster.radii(lab).values())
    for bad, message in [("d7=0.1", "team's robots"), ("d0", "team's robots"), ("d0=x", "number"),
                         ("d0=-0.1", "number"), ("d0=0.45", r"\[0, 0.4\]")]:
        with pytest.raises(ValueError, match=message):
            body_radii(bad, names, lab)
