"""How a roster's robots become node parameters: the one mapping the launcher and the simulator node use.

The roster (:mod:`formpursuit.settings.roster`) says what each robot is; the nodes take parameters.  A
robot's node and its safety layer get its limits (top speed from the configuration, turn rate from the
roster), its base's command topic and type and the team's mocap bodies, and its safety layer the collision
filter of its body (:func:`guard_params`); the simulator gets every robot's base model, limits and topics,
and the nodes that judge an episode every robot's body radius (``body_radii``: the roster's own radii over
the configuration's).  Pure Python (no rclpy), so the launcher's plan is built without a ROS context.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from formpursuit.settings.config import Config
    from formpursuit.settings.roster import Roster, RosterRobot

SIM_BASES = {"ideal": "ideal", "burger": "burger", "waffle": "waffle_pi", "waffle_pi": "waffle_pi"}
"""The simulator's base model of each roster base (a Waffle's motors and wheels are the Waffle Pi's)."""


def bodies_param(roster: Roster) -> str:
    """The ``mocap_bodies`` parameter of every node of the roster's run (``robot=body,...``)."""
    return ",".join(f"{name}={body}" for name, body in roster.mocap_bodies().items())


def radii_param(roster: Roster) -> str:
    """The ``body_radii`` parameter of the nodes that judge an episode (``robot=radius,...``): the robots
    whose roster gives them a radius of their own (the others take the configuration's for their role)."""
    return ",".join(f"{r.name}={r.radius!r}" for r in roster.robots if r.radius is not None)


def body_radii(text: str, names: Sequence[str], cfg: Config) -> list[float]:
    """Every robot's body radius [m] for ``names`` (defenders, then the attacker): the configuration's
    ``bodies`` per role, overridden by the ``body_radii`` parameter ``"d0=0.12,a=0"``.  A clear
    :class:`ValueError` for a robot not of the team, a radius that is not a number, negative, or beyond
    ``formpursuit.settings.roster.MAX_RADIUS_M`` or what the configuration calls absurd for its field."""
    from formpursuit.settings.roster import MAX_RADIUS_M

    b = cfg.bodies
    out = {name: b.defender_radius for name in names[:-1]} | {names[-1]: b.attacker_radius}
    limit = min(MAX_RADIUS_M, cfg.max_body_radius)
    for part in (p.strip() for p in text.split(",") if p.strip()):
        robot, sep, value = (s.strip() for s in part.partition("="))
        try:
            radius = float(value)
        except ValueError:
            radius = math.nan
        if not sep or robot not in out:
            raise ValueError(f"body_radii {text!r}: expected robot=radius pairs of the team's robots "
                             f"({', '.join(names)}), e.g. d0=0.12; got {part!r}")
        if not (math.isfinite(radius) and 0 <= radius <= limit):
            raise ValueError(f"body_radii {text!r}: {robot}'s radius must be a number of metres in "
                             f"[0, {limit:g}] (0: a point), got {value!r}")
        out[robot] = radius
    return [out[name] for name in names]


def top_speed(robot: RosterRobot, cfg: Config) -> float:
    """The speed ``robot`` drives at and is clamped to: its side's top speed in the configuration."""
    return cfg.defender.v_max if robot.role == "defender" else cfg.attacker.v_max


def team_params(roster: Roster) -> dict[str, object]:
    """Who is in the team: what every node of a run is told (names, size, and the mocap bodies when a
    robot's is not its name)."""
    bodies = bodies_param(roster)
    return {"team_size": roster.team_size, "robot_prefix": roster.prefix,
            "attacker_robot": roster.attacker_name, **({"mocap_bodies": bodies} if bodies else {})}


def robot_params(roster: Roster, name: str, cfg: Config) -> dict[str, object]:
    """The parameters robot ``name``'s own node and its safety layer take from the roster: its limits, its
    base's command topic and type, and the tick rate of the configuration."""
    robot = roster.robot(name)
    return {"v_max": top_speed(robot, cfg), "omega_max": robot.omega_max, "stamped_cmd": robot.stamped,
            "command_topic_template": command_template(robot), "rate_hz": 1.0 / cfg.world.dt}


def body_radius(robot: RosterRobot, cfg: Config) -> float:
    """The radius [m] of ``robot``'s body: the roster's ``radius`` for it, else its role's in the
    configuration's ``bodies`` section."""
    if robot.radius is not None:
        return float(robot.radius)
    return cfg.bodies.defender_radius if robot.role == "defender" else cfg.bodies.attacker_radius


def guard_params(roster: Roster, name: str, cfg: Config) -> dict[str, object]:
    """The collision filter of robot ``name``'s safety layer (docs/bodies.md, "On the robot"), or nothing
    where it has none: the paper's points, ``defence.filter`` off, and for the attacker also
    ``defence.attacker_filter: off`` (the batched simulator's rule,
    ``formpursuit.world.bodies.barrier_rules``).

    A defender avoids its teammates (not the attacker: the capture, contact plus a margin, is the one
    contact allowed); the attacker avoids every defender only with ``attacker_filter: bodies`` (with
    ``walls``, the walls alone).  Teammates share each pair's condition (they all filter); the attacker
    takes all of it (the defenders do not avoid it).  Walls at the field's edges when the world has them."""
    robot = roster.robot(name)
    b, fd, w = cfg.bodies, cfg.defence, cfg.world
    if not (b.any and fd.filter) or (robot.role == "attacker" and fd.attacker_filter == "off"):
        return {}
    if robot.role == "attacker" and fd.attacker_filter != "bodies":
        avoid = ""
    else:
        avoid = ",".join(f"{r.name}:{body_radius(r, cfg)!r}" for r in roster.defenders if r.name != name)
    return {"collision_filter": True, "radius": float(body_radius(robot, cfg)),
            **({"avoid": avoid} if avoid else {}), "margin": float(b.margin),
            "barrier_rate": float(fd.barrier_rate), "sense_range": float(fd.sense_range),
            "lead": float(fd.unicycle_lead), "pair_share": 0.5 if robot.role == "defender" else 1.0,
            "arena_half_x": w.field_x / 2 if w.walls else 0.0,
            "arena_half_y": w.field_y / 2 if w.walls else 0.0}


def command_template(robot: RosterRobot) -> str:
    """The roster's command topic pattern as the nodes' template (``{name}`` becomes ``{robot}``)."""
    return robot.command_topic.replace("{name}", "{robot}")


def sim_robots(roster: Roster) -> list[RosterRobot]:
    """The robots the simulator stands in for (defenders, then the attacker), checked: one base model and
    one command type for all (the simulator's model of the bases is one), an attacker present."""
    robots = list(roster.robots)
    if roster.attacker is None:
        raise ValueError(f"roster {roster.source}: the simulator needs an attacker in the roster")
    models = {SIM_BASES[r.base] for r in robots}
    if len(models) > 1:
        raise ValueError(f"roster {roster.source}: the simulator models one base for every robot, got "
                         f"{', '.join(sorted(models))}")
    if len({r.command_type for r in robots}) > 1:
        raise ValueError(f"roster {roster.source}: the simulator takes one command type for every robot")
    return robots


def sim_params(roster: Roster) -> dict[str, object]:
    """The simulator node's parameters from the roster (the limits are each robot's, read by the node from
    the roster file itself: :func:`sim_robots`)."""
    robots = sim_robots(roster)
    radii = radii_param(roster)
    return {**team_params(roster), "base_model": SIM_BASES[robots[0].base], "stamped_cmd": robots[0].stamped,
            **({"body_radii": radii} if radii else {})}


__all__ = ["SIM_BASES", "bodies_param", "body_radii", "body_radius", "command_template", "guard_params",
           "radii_param", "robot_params",
           "sim_params", "sim_robots", "team_params", "top_speed"]
