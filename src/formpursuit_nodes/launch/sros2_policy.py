"""The team's SROS2 (DDS-Security) access-control policy: each robot may publish only its own topics.

    python -m formpursuit_nodes.launch.sros2_policy --defenders 6 --out policy.xml

writes an SROS2 policy document (format ``policy version="0.2.0"``, as ``ros2 security create_permission``
reads it) with one enclave per process of a run: ``/formpursuit/<robot>`` for every defender and the
attacker, ``/formpursuit/sim`` (simulation) or ``/formpursuit/ref`` (referee of a real run), and
``/formpursuit/rec`` for the recorder.  A defender may publish only ``/<robot>/shape_estimate`` and
``/<robot>/cmd_vel``; only the simulator and the referee may publish the episode status; only the mocap
driver's enclave (``/formpursuit/mocap``, or the simulator) may publish poses.  The wheels' Fast DDS has no
security plugins, so this applies on an apt installation of ROS 2 (docs/security.md: the steps).  The
message codes of ``formpursuit.security`` stay on: SROS2 decides who may write a topic, the codes whose
key signed a message.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from xml.etree import ElementTree as ET

from formpursuit_msgs_py.topics import (
    CLOCK_TOPIC,
    EPISODE_STATUS_TOPIC,
    RECORDER_READY_TOPIC,
    pose_topic,
    shape_estimate_topic,
    shape_rate_command_topic,
)
from formpursuit_msgs_py.topics import command_topic as base_command_topic

ENCLAVE_ROOT = "/formpursuit"
ROS_TOPICS = ("/rosout", "/parameter_events")
"""What every rclpy node publishes (its log and parameter changes)."""
PARAMETER_SERVICES = ("describe_parameters", "get_parameter_types", "get_parameters", "get_type_description",
                      "list_parameters", "set_parameters", "set_parameters_atomically")
"""The services every rclpy node offers (``~/<name>``)."""


def _profile(parent: ET.Element, ns: str, node: str, publish: Iterable[str],
             subscribe: Iterable[str]) -> None:
    prof = ET.SubElement(parent, "profile", ns=ns, node=node)
    pub = ET.SubElement(prof, "topics", publish="ALLOW")
    for t in sorted(set(publish) | set(ROS_TOPICS)):
        ET.SubElement(pub, "topic").text = t
    sub = ET.SubElement(prof, "topics", subscribe="ALLOW")
    for t in sorted(set(subscribe) | {"/parameter_events"}):
        ET.SubElement(sub, "topic").text = t
    srv = ET.SubElement(prof, "services", reply="ALLOW")
    for s in PARAMETER_SERVICES:
        ET.SubElement(srv, "service").text = f"~/{s}"


def _enclave(root: ET.Element, name: str) -> ET.Element:
    enclave = ET.SubElement(root, "enclave", path=f"{ENCLAVE_ROOT}/{name}")
    return ET.SubElement(enclave, "profiles")


def team_policy(defenders: int, prefix: str = "d", attacker: str = "a", real: bool = False,
                bodies: dict[str, str] | None = None,
                command_template: str = "/{robot}/cmd_vel") -> ET.Element:
    """The policy document of a run of ``defenders`` defenders (module doc); ``bodies``: robots tracked under
    another mocap body (the roster's), ``command_template``: the bases' command topics."""
    robots = [f"{prefix}{i}" for i in range(defenders)]
    poses = [pose_topic((bodies or {}).get(r, r)) for r in [*robots, attacker]]

    def command_topic(robot: str) -> str:
        return base_command_topic(robot, command_template)

    shapes = [shape_estimate_topic(r) for r in robots]
    rates = [shape_rate_command_topic(), *(shape_rate_command_topic(r) for r in robots)]
    policy = ET.Element("policy", version="0.2.0")
    enclaves = ET.SubElement(policy, "enclaves")
    for r in robots:
        others = [shape_estimate_topic(o) for o in robots if o != r]
        _profile(_enclave(enclaves, r), f"/{r}", "defender", [shape_estimate_topic(r), command_topic(r)],
                 [*poses, *others, EPISODE_STATUS_TOPIC, CLOCK_TOPIC, rates[0], shape_rate_command_topic(r)])
    _profile(_enclave(enclaves, attacker), f"/{attacker}", "attacker", [command_topic(attacker)],
             [*poses, EPISODE_STATUS_TOPIC, CLOCK_TOPIC])
    judge = "ref" if real else "sim"
    commands = [command_topic(r) for r in [*robots, attacker]]
    judge_pub = [EPISODE_STATUS_TOPIC] + ([] if real else [*poses, CLOCK_TOPIC])
    _profile(_enclave(enclaves, judge), f"/{judge}", "referee" if real else "sim_bridge", judge_pub,
             [*poses, *commands, RECORDER_READY_TOPIC, CLOCK_TOPIC])
    if real:
        _profile(_enclave(enclaves, "mocap"), "/", "vrpn_mocap_client_node", poses, [])
    _profile(_enclave(enclaves, "cmdr"), "/commander", "shape_commander", rates,
             [EPISODE_STATUS_TOPIC, CLOCK_TOPIC])
    _profile(_enclave(enclaves, "rec"), "/recorder", "recorder", [RECORDER_READY_TOPIC],
             [*poses, *commands, *shapes, *rates, EPISODE_STATUS_TOPIC, CLOCK_TOPIC])
    return policy


def policy_xml(defenders: int, prefix: str = "d", attacker: str = "a", real: bool = False,
               bodies: dict[str, str] | None = None, command_template: str = "/{robot}/cmd_vel") -> str:
    root = team_policy(defenders, prefix, attacker, real, bodies, command_template)
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m formpursuit_nodes.launch.sros2_policy",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--roster", default="", metavar="FILE.yaml",
                    help="the deployment's roster: its robots, mocap bodies, command topics and backend (the "
                         "flags below override it, as the launcher's do)")
    ap.add_argument("--defenders", type=int, default=None, help="team size (default: the roster's, or 6)")
    ap.add_argument("--robot-prefix", default=None, help="defender names <prefix><i> (default: d)")
    ap.add_argument("--attacker-robot", default=None, help="the attacker's name (default: a)")
    ap.add_argument("--real", action="store_true",
                    help="the referee and a mocap driver instead of the simulator")
    ap.add_argument("--out", default="", help="file to write (default: standard output)")
    ns = ap.parse_args(argv)
    if ns.defenders is not None and ns.defenders < 1:
        ap.error("--defenders must be >= 1")
    if ns.roster:
        from formpursuit.settings.config import ConfigError
        from formpursuit.settings.roster import load_roster
        from formpursuit_nodes.kit.roster import command_template

        try:
            roster = load_roster(ns.roster).overridden(
                defenders=ns.defenders, prefix=ns.robot_prefix, attacker=ns.attacker_robot,
                backend="real" if ns.real else None)
        except ConfigError as exc:
            ap.error(str(exc))
        text = policy_xml(roster.team_size, roster.prefix, roster.attacker_name, roster.backend == "real",
                          roster.mocap_bodies(), command_template(roster.robots[0]))
    else:
        text = policy_xml(ns.defenders or 6, ns.robot_prefix or "d", ns.attacker_robot or "a", ns.real)
    if ns.out:
        Path(ns.out).write_text(text)
        print(f"wrote {ns.out}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
