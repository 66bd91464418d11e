"""The launcher's plan with safety layers, its ``--only`` hosts, and the guards of a real run.

A real run refuses (exit status 2, before anything starts) unless every robot of the roster is on a
TurtleBot3 base that can drive the configuration's top speed and the roster's turn rate, and the world is
an arena; the message names the roster to pass.  A parameter file that sets what the roster says is refused
too.  Run as ``python -m formpursuit_nodes.launch.launcher`` so the message is the one a user reads.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from formpursuit_nodes.launch.launcher import SAFETY_SUFFIX, STATION, build_children, parse_args

pytestmark = pytest.mark.ros

REPO = Path(__file__).resolve().parents[2]
LAB = str(REPO / "config" / "lab.yaml")
LAB_ROSTER = str(REPO / "config" / "rosters" / "lab.yaml")
REAL_ROSTER = str(REPO / "config" / "rosters" / "lab_real.yaml")
FIX = "--roster config/rosters/lab_real.yaml"


def _refusal(*argv: str) -> str:
    """The launcher's refusal of ``argv`` (with ``--no-auth``: the key directory a real run asks for is
    another guard, whose message would come first)."""
    done = subprocess.run([sys.executable, "-m", "formpursuit_nodes.launch.launcher", *argv, "--no-auth"],
                          capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode == 2, (done.returncode, done.stdout[-2000:], done.stderr[-2000:])
    assert "[d0]" not in done.stdout and "started" not in done.stdout  # nothing ran
    return done.stderr


def _write(tmp_path: Path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_real_on_the_paper_roster_names_the_lab_roster() -> None:
    err = _refusal("--real", "--defenders", "2")  # the default roster: the simulator's ideal bases
    assert "are on the simulator's ideal base" in err and FIX in err, err


def test_real_with_the_paper_world_is_not_an_arena(tmp_path: Path) -> None:
    open_field = _write(tmp_path, "open.yaml", "world:\n  walls: false\n")
    err = _refusal("--roster", REAL_ROSTER, "--defenders", "2", "--config", open_field)
    assert "is not an arena configuration" in err and "world.walls is false" in err and FIX in err, err
    assert "world.r_cap 1 m is not within 0.05..0.5 m" in err, err


def test_real_refuses_the_paper_field_for_its_capture_radius_and_size(tmp_path: Path) -> None:
    walls = _write(tmp_path, "walls.yaml", "world:\n  walls: true\n")  # the paper's field, with walls
    err = _refusal("--roster", LAB_ROSTER, "--real", "--defenders", "2", "--config", walls)
    assert "is not an arena configuration" in err and "world.r_cap 1 m is not within 0.05..0.5 m" in err, err


def test_real_refuses_robots_without_bodies(tmp_path: Path) -> None:
    points = _write(tmp_path, "points.yaml", (REPO / "config" / "lab.yaml").read_text().replace(
        "defender_radius: 0.105", "defender_radius: 0.0"))
    err = _refusal("--roster", REAL_ROSTER, "--defenders", "2", "--config", points)
    assert "gives the robots no bodies (bodies.defender_radius 0 m" in err and "0.105 m" in err, err


def test_a_parameter_file_may_not_say_what_the_roster_says(tmp_path: Path) -> None:
    fast = _write(tmp_path, "fast.yaml", "/**/defender:\n  ros__parameters:\n    omega_max: 3.0\n"
                  "    k_w: 2.0\n")
    err = _refusal("--roster", LAB_ROSTER, "--defenders", "2", "--params-file", fast)
    assert f"{fast} sets omega_max for the defender node: the roster says these" in err, err
    base = _write(tmp_path, "base.yaml", "/**/sim_bridge:\n  ros__parameters:\n    base_model: ideal\n")
    err = _refusal("--roster", LAB_ROSTER, "--params-file", base)
    assert "sets base_model for the sim_bridge node" in err, err


def test_real_refuses_limits_beyond_the_base(tmp_path: Path) -> None:
    # a Waffle turns slower than the lab's attacker is allowed to (2.4 rad/s)
    err = _refusal("--roster", REAL_ROSTER, "--defenders", "2", "--base", "waffle")
    assert "a: omega_max 2.4 rad/s is beyond its base's 1.82 rad/s (waffle)" in err, err
    assert f"edit the roster ({REAL_ROSTER}), or give --base" in err, err  # the file in use, not another
    # a roster whose defenders turn faster than a Burger can
    quick = _write(tmp_path, "quick.yaml", f"config: {LAB}\n"
                   "defaults:\n  all: {backend: real, base: burger}\nrobots:\n"
                   "  d0: {role: defender, omega_max: 3.0}\n  a: {role: attacker, omega_max: 2.4}\n")
    err = _refusal("--roster", quick)
    assert "d0: omega_max 3 rad/s is beyond its base's 2.84 rad/s (burger)" in err, err


def test_what_a_lab_user_trips_over_is_refused_before_anything_starts(tmp_path: Path) -> None:
    # the old lab command line: the lab's arena with the paper's ideal robots (turning at 4 rad/s)
    err = _refusal("--config", LAB, "--params-file", str(REPO / "config" / "ros_lab.yaml"))
    assert "is a lab's arena but every robot of roster" in err and "--roster config/rosters/lab.yaml" in err
    # a configuration that does not load, and a roster without the attacker
    assert "--config/--scenario: scenario 'nosuch': unknown" in _refusal("--scenario", "nosuch")
    alone = _write(tmp_path, "alone.yaml", "robots:\n  d0: {role: defender, omega_max: 1.0}\n")
    assert f"roster {alone} lists no attacker" in _refusal("--roster", alone)
    # a flag's mistake is blamed on the flag
    err = _refusal("--attacker-robot", "d3")
    assert err.count("--attacker-robot d3 with roster") == 1 and "listed twice: d3" in err, err
    # the simulator models one base for all
    mixed = _write(tmp_path, "mixed.yaml", "defaults: {all: {omega_max: 1.0, base: burger}}\nrobots:\n"
                   "  d0: {role: defender}\n  a: {role: attacker, base: waffle_pi}\n")
    assert "the simulator models one base for every robot" in _refusal("--roster", mixed)


def test_a_real_roster_can_be_rehearsed_in_the_simulator_and_a_person_may_drive_the_attacker(
        tmp_path: Path) -> None:
    args = parse_args(["--roster", REAL_ROSTER, "--sim", "--defenders", "2"])
    assert not args.real and args.roster.backend == "sim"
    assert {r.base for r in args.roster.robots} == {"burger"}
    plan = {c.name: " ".join(c.argv) for c in build_children(args, tmp_path / "r.json", tmp_path)}
    assert "sim" in plan and "ref" not in plan and "base_model:=burger" in plan["sim"]
    from formpursuit.security.keys import init_keys

    keys = tmp_path / "keys"
    init_keys(keys, ["d0", "d1", "a", "ref"])
    human = _write(tmp_path, "human.yaml", f"config: {LAB}\n"
                   "defaults: {all: {backend: real, base: burger}}\nrobots:\n"
                   "  d0: {role: defender, omega_max: 1.2}\n  d1: {role: defender, omega_max: 1.2}\n"
                   "  a: {role: attacker, base: ideal, omega_max: 9.0, body: person}\n")
    args = parse_args(["--roster", human, "--keys", str(keys), "--no-attacker"])  # nobody drives a's base
    assert args.real and args.no_attacker
    plan = {c.name: " ".join(c.argv) for c in build_children(args, tmp_path / "r.json", tmp_path)}
    assert "a" not in plan and "mocap_bodies:=a=person" in plan["ref"]  # the referee tracks the person


def test_real_with_the_lab_roster_is_accepted(tmp_path: Path) -> None:
    from formpursuit.security.keys import init_keys

    keys = tmp_path / "keys"
    init_keys(keys, ["d0", "d1", "a", "ref"])
    args = parse_args(["--roster", REAL_ROSTER, "--defenders", "2", "--keys", str(keys)])
    assert args.real and {r.base for r in args.roster.robots} == {"burger"}
    assert args.config == LAB and args.params_file == [str(REPO / "config" / "ros_lab.yaml")]
    # the simulated lab's roster made real for one run; no attacker node: only the defenders' limits count
    args = parse_args(["--roster", LAB_ROSTER, "--real", "--defenders", "2", "--keys", str(keys),
                       "--no-attacker", "--base", "waffle"])
    assert args.real and args.no_attacker and args.roster.backend == "real"


def test_the_plan_puts_a_safety_layer_before_each_robot_node(tmp_path: Path) -> None:
    args = parse_args(["--roster", LAB_ROSTER, "--defenders", "3", "--cmd-timeout", "0.4"])
    plan = build_children(args, tmp_path / "result.json", tmp_path)
    names = [c.name for c in plan]
    for robot in ("a", "d0", "d1", "d2"):
        assert names.index(f"{robot}{SAFETY_SUFFIX}") < names.index(robot), names
        safety = next(c for c in plan if c.name == f"{robot}{SAFETY_SUFFIX}")
        node = next(c for c in plan if c.name == robot)
        assert safety.host == node.host == robot
        text = " ".join(safety.argv)
        lim = "-p v_max:=0.15 -p omega_max:=2.4" if robot == "a" else "-p v_max:=0.1 -p omega_max:=1.2"
        assert "formpursuit_nodes.robot.safety_node" in text, text
        assert lim in text and "cmd_timeout:=0.4" in text, text
        assert "command_topic_template:=/{robot}/cmd_vel " in text + " "  # the base's topic: the roster's
        assert "via_safety:=true" in " ".join(node.argv)
    sim = next(c for c in plan if c.name == "sim")
    text = " ".join(sim.argv)
    assert sim.host == STATION and "ready_topic_template:=/{robot}/cmd_vel_team" in text
    assert "base_model:=burger" in text and "team_size:=3" in text
    assert "roster:=" + str(tmp_path / "roster.yaml") in text  # three of the six: the run's own copy


def test_only_selects_one_computers_processes(tmp_path: Path) -> None:
    base = ["--roster", LAB_ROSTER]
    whole = build_children(parse_args(base), tmp_path / "r.json", tmp_path)
    one = build_children(parse_args([*base, "--only-robot", "d3"]), tmp_path / "r.json", tmp_path)
    assert [c.name for c in one] == ["d3_safety", "d3"]
    assert [c.argv for c in one] == [c.argv for c in whole if c.host == "d3"]  # the team's very parameters
    station = build_children(parse_args([*base, "--only", "station,a"]), tmp_path / "r.json", tmp_path)
    assert sorted(c.name for c in station) == ["a", "a_safety", "sim", "view"]  # the live view: station
    with pytest.raises(SystemExit):
        parse_args([*base, "--only", "d6"])  # not a robot of a team of 6


def _safety_params(plan: list, robot: str) -> dict[str, str]:
    argv = next(c for c in plan if c.name == f"{robot}{SAFETY_SUFFIX}").argv
    return dict(argv[k + 1].split(":=", 1) for k, a in enumerate(argv) if a == "-p")


def test_the_lab_safety_layers_filter_against_the_defenders_and_the_paper_points_do_not(
        tmp_path: Path) -> None:
    plan = build_children(parse_args(["--roster", LAB_ROSTER, "--defenders", "3"]), tmp_path / "r.json",
                          tmp_path)
    d1, a = _safety_params(plan, "d1"), _safety_params(plan, "a")
    # a defender keeps clear of its teammates, not of the attacker (the capture is the one contact)
    assert d1["collision_filter"] == "true" and d1["avoid"] == "d0:0.105,d2:0.105", d1
    assert (d1["radius"], d1["margin"], d1["lead"], d1["pair_share"]) == ("0.105", "0.02", "0.02", "0.5")
    assert (d1["arena_half_x"], d1["arena_half_y"]) == ("2.0", "2.5")  # the lab's 4 m x 5 m walls
    # the attacker keeps inside the walls (attacker_filter: walls, the lab's): no defender to avoid
    assert a["collision_filter"] == "true" and "avoid" not in a and a["arena_half_x"] == "2.0", a
    dodging = _write(tmp_path, "dodge.yaml", (REPO / "config" / "lab.yaml").read_text().replace(
        "attacker_filter: walls", "attacker_filter: bodies"))
    plan = build_children(parse_args(["--roster", LAB_ROSTER, "--defenders", "3", "--config", dodging]),
                          tmp_path / "r2.json", tmp_path)
    a = _safety_params(plan, "a")
    # with bodies it keeps clear of every defender, taking each pair's whole allowance (they do not avoid it)
    assert a["avoid"] == "d0:0.105,d1:0.105,d2:0.105" and a["pair_share"] == "1.0", a
    paper = build_children(parse_args(["--defenders", "3"]), tmp_path / "p.json", tmp_path)
    for robot in ("a", "d0"):  # points: no filter, the safety layer's command line as before bodies
        params = _safety_params(paper, robot)
        assert not {"collision_filter", "avoid", "radius", "mocap_bodies"} & set(params), params


def test_the_filter_follows_the_configuration(tmp_path: Path) -> None:
    from formpursuit.settings.config import load_config
    from formpursuit.settings.roster import load_roster
    from formpursuit_nodes.kit.roster import guard_params

    roster = load_roster(LAB_ROSTER)

    def lab(*overrides: str) -> object:
        return load_config(LAB, overrides=overrides)

    assert guard_params(roster, "d0", lab("defence.filter=false")) == {}
    off = lab("defence.attacker_filter=off")  # the attacker drives as its strategy says
    assert guard_params(roster, "a", off) == {} and guard_params(roster, "d0", off)["collision_filter"]
    open_field = guard_params(roster, "d0", lab("world.walls=false"))
    assert open_field["arena_half_x"] == open_field["arena_half_y"] == 0.0
    # the robots' bodies as the configuration gives them, per role
    mixed = guard_params(roster, "a", lab("bodies.attacker_radius=0.07", "defence.attacker_filter=bodies"))
    assert mixed["radius"] == 0.07 and str(mixed["avoid"]).startswith("d0:0.105,")


def test_the_safety_node_refuses_a_bad_filter() -> None:
    from formpursuit.world.unicycle import PAPER_LAB_DEFENDER
    from formpursuit_nodes.robot.safety_node import PARAMS, body_guard

    p = {s.name: s.default for s in PARAMS} | {"robot": "d0"}
    assert body_guard(p, PAPER_LAB_DEFENDER) is None  # off by default: the gate alone
    p |= {"collision_filter": True, "radius": 0.105, "avoid": "d1:0.105", "margin": 0.02}
    guard = body_guard(p, PAPER_LAB_DEFENDER)
    assert guard is not None and guard.avoid == {"d1": 0.105} and guard.rules.half_x == 0.0
    for bad, what in (({"avoid": "d0:0.105"}, "cannot avoid itself"), ({"avoid": "d1"}, "name:radius"),
                      ({"arena_half_x": 2.0}, "both 0 \\(no walls\\) or both > 0")):
        with pytest.raises(ValueError, match=what):
            body_guard(p | bad, PAPER_LAB_DEFENDER)
