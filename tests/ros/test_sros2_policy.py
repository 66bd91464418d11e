"""The generated SROS2 access-control policy: each robot may publish only its own topics."""

from __future__ import annotations

from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

pytest.importorskip("std_msgs")

from formpursuit_nodes.launch.sros2_policy import ROS_TOPICS, main, policy_xml


def _grants(xml: str) -> dict[str, dict[str, set[str]]]:
    root = ET.fromstring(xml)
    assert root.tag == "policy" and root.get("version") == "0.2.0"
    out: dict[str, dict[str, set[str]]] = {}
    for enclave in root.iter("enclave"):
        name = enclave.get("path", "").rsplit("/", 1)[-1]
        g = out.setdefault(name, {"publish": set(), "subscribe": set()})
        for topics in enclave.iter("topics"):
            kind = "publish" if topics.get("publish") == "ALLOW" else "subscribe"
            assert topics.get(kind) == "ALLOW"
            g[kind] |= {t.text or "" for t in topics.iter("topic")}
    return out


@pytest.mark.parametrize("real", [False, True])
def test_each_robot_publishes_only_its_own_topics(real: bool) -> None:
    g = _grants(policy_xml(4, real=real))
    for i in range(4):
        own = g[f"d{i}"]["publish"] - set(ROS_TOPICS)
        assert own == {f"/d{i}/shape_estimate", f"/d{i}/cmd_vel"}
        assert f"/d{(i + 1) % 4}/shape_estimate" in g[f"d{i}"]["subscribe"]
        assert f"/d{i}/shape_estimate" not in g[f"d{i}"]["subscribe"]
    assert g["a"]["publish"] - set(ROS_TOPICS) == {"/a/cmd_vel"}
    judge = "ref" if real else "sim"
    status = {name for name, v in g.items() if "/formpursuit/episode_status" in v["publish"]}
    assert status == {judge}  # nobody else may start or stop the team
    poses = {name for name, v in g.items() if "/vrpn_mocap/d0/pose" in v["publish"]}
    assert poses == ({"mocap"} if real else {"sim"})
    cmd = {name for name, v in g.items() if "/d2/cmd_vel" in v["publish"]}
    assert cmd == {"d2"}
    published = set().union(*(v["publish"] for v in g.values()))
    wanted = set().union(*(v["subscribe"] for v in g.values())) - {"/clock"} if real else set()
    assert wanted <= published  # every stream someone reads has a writer


def test_the_command_writes_the_file(tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "policy.xml"
    assert main(["--defenders", "3", "--out", str(out)]) == 0
    assert set(_grants(out.read_text())) == {"d0", "d1", "d2", "a", "sim", "cmdr", "rec"}


def test_a_roster_gives_the_robots_their_mocap_bodies_and_base_topics(tmp_path: Path) -> None:
    roster = tmp_path / "roster.yaml"
    roster.write_text("defaults:\n  all: {backend: real, base: burger, command_topic: '/tb/{name}/cmd_vel'}\n"
                      "  defender: {omega_max: 1.2}\n  attacker: {omega_max: 2.4}\nrobots:\n"
                      "  d0: {role: defender}\n  d1: {role: defender, body: tb3_1}\n  a: {role: attacker}\n")
    out = tmp_path / "policy.xml"
    assert main(["--roster", str(roster), "--out", str(out)]) == 0
    g = _grants(out.read_text())
    assert set(g) == {"d0", "d1", "a", "ref", "mocap", "cmdr", "rec"}  # a real roster: referee and mocap
    assert "/vrpn_mocap/tb3_1/pose" in g["mocap"]["publish"]
    assert "/vrpn_mocap/d1/pose" not in g["mocap"]["publish"]
    assert "/vrpn_mocap/tb3_1/pose" in g["d0"]["subscribe"]
    assert g["d1"]["publish"] - set(ROS_TOPICS) == {"/d1/shape_estimate", "/tb/d1/cmd_vel"}


def test_a_defender_reads_only_the_team_rates_and_its_own() -> None:
    g = _grants(policy_xml(3))
    assert {t for t in g["d1"]["subscribe"] if t.endswith("shape_rate_cmd")} == {
        "/formpursuit/shape_rate_cmd", "/d1/shape_rate_cmd"}
