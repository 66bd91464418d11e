"""The roster: one file per deployment that lists every robot, so that every robot fact has one source.

A roster names each robot and says what it is: its role (``defender`` or ``attacker``), its backend
(``sim``: the simulator node stands in for its base and its motion capture; ``real``: a TurtleBot3 under
``vrpn_mocap``), its rigid body in the motion capture, the base model, the topic and type its base takes
commands on, its turn-rate limit, and optionally the algorithm configuration and node parameter files of the
deployment.  One run is simulated or real as a whole, and its bases share one command topic pattern and one
message type (the team's nodes take one of each); everything else may differ from robot to robot.  The
launcher, the per-robot bringup and the simulator node all read it; the launcher's flags override it for one
run (:meth:`Roster.overridden`).  ``config/rosters/`` ships the paper's team, the
simulated lab and the real lab.

What is *not* in a roster, because it has a source already: a robot's top speed is the configuration's
(``defender.u_max / defender.drag``, the speed the formation is planned at, and likewise the attacker's);
the tick rate is ``1 / world.dt``.  A roster may state ``v_max`` for a robot only to say what its base can
do, and then it must not be below the configuration's (:meth:`Roster.problems`).

The file (YAML)::

    config: ../lab.yaml                  # optional, relative to this file: the algorithm configuration
    params_files: [../ros_lab.yaml]      # optional: node parameter files (controller gains, models)
    keys: ../../lab_keys                 # optional: the key directory (formpursuit keys init)
    defaults:                            # optional: fields every robot of a role takes unless it says
      all: {backend: real, base: burger}
      defender: {omega_max: 1.2}
      attacker: {omega_max: 2.4}
    robots:
      d0: {role: defender, body: tb3_07}  # body: the mocap rigid body (default: the robot's name)
      d1: {role: defender, radius: 0.12} # radius: its body's disc [m] (default: the configuration's)
      a: {role: attacker}

A robot's body is a disc of the configuration's radius for its role (``bodies.defender_radius``,
``bodies.attacker_radius``); ``radius`` overrides it for one robot (a bumper, another model), 0 is a point.
A radius must be a finite number in ``[0, MAX_RADIUS_M]``, and :meth:`Roster.problems` also refuses one the
configuration would call absurd for its field, or a capture radius inside a defender's and the attacker's
bodies (``docs/bodies.md``).

Defenders are named by one prefix and their index, ``d0 .. d{n-1}`` in order (teammates find each other's
topics by index); there is at most one attacker.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import yaml

from formpursuit.settings.config import Config, ConfigError

ROLES = ("defender", "attacker")
BACKENDS = ("sim", "real")
COMMAND_TYPES = ("TwistStamped", "Twist")
"""``geometry_msgs`` types a base takes (TurtleBot3 on Jazzy: ``TwistStamped``)."""
BASE_LIMITS: dict[str, tuple[float, float] | None] = {
    "ideal": None, "burger": (0.22, 2.84), "waffle": (0.26, 1.82), "waffle_pi": (0.26, 1.82),
}
"""Base models: a TurtleBot3's top speed [m/s] and turn rate [rad/s] (its teleop's limits), or ``None``
for the simulator's ideal unicycle (no limits of its own)."""
DEFAULT_COMMAND_TOPIC = "/{name}/cmd_vel"
FIELDS = ("role", "backend", "body", "base", "command_topic", "command_type", "omega_max", "v_max", "radius")
MAX_RADIUS_M = 1.0
"""The largest body radius a roster accepts [m]: a robot of the lab's floor is far smaller (a Burger's disc
is 0.105 m, a Waffle's 0.22 m); more is a typo (centimetres for metres, a diameter for a radius)."""
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")


@dataclass(frozen=True)
class RosterRobot:
    """One robot of a roster (module doc)."""

    name: str
    role: str
    backend: str = "sim"
    body: str = ""
    """The mocap rigid body (``/vrpn_mocap/<body>/pose``); empty: the robot's name."""
    base: str = "ideal"
    command_topic: str = DEFAULT_COMMAND_TOPIC
    """The base's command topic; ``{name}`` is the robot's name."""
    command_type: str = "TwistStamped"
    omega_max: float = 0.0
    """Turn-rate limit [rad/s] the robot's nodes and its safety layer clamp to (> 0)."""
    v_max: float | None = None
    """What the base can do [m/s] (``None``: the base model's limit); the robot drives at the
    configuration's top speed, which must not exceed it."""
    radius: float | None = None
    """Its body's disc [m] (``None``: the configuration's radius for its role; 0: a point)."""

    @property
    def mocap_body(self) -> str:
        return self.body or self.name

    @property
    def base_command_topic(self) -> str:
        return self.command_topic.replace("{name}", self.name)

    @property
    def stamped(self) -> bool:
        return self.command_type == "TwistStamped"

    def base_limits(self) -> tuple[float, float] | None:
        """The base's own ``(v, omega)`` limits: the roster's ``v_max`` over the model's (``None``: none)."""
        model = BASE_LIMITS[self.base]
        if model is None:
            return None if self.v_max is None else (self.v_max, math.inf)
        return (model[0] if self.v_max is None else self.v_max, model[1])

    def body_radius(self, cfg: Config) -> float:
        """Its body's radius [m]: its own ``radius``, else the configuration's for its role."""
        if self.radius is not None:
            return self.radius
        b = cfg.bodies
        return b.defender_radius if self.role == "defender" else b.attacker_radius


@dataclass(frozen=True)
class Roster:
    """Every robot of one deployment, defenders in index order, then the attacker (if any)."""

    robots: tuple[RosterRobot, ...]
    config: str | None = None
    """The algorithm configuration file (resolved against the roster's folder), or ``None``."""
    params_files: tuple[str, ...] = ()
    keys: str | None = None
    source: str = "flags"
    """Where it came from: the file's path, or ``flags`` for one built by :func:`team_roster`."""

    def __post_init__(self) -> None:
        _check(self)

    @property
    def defenders(self) -> tuple[RosterRobot, ...]:
        return tuple(r for r in self.robots if r.role == "defender")

    @property
    def attacker(self) -> RosterRobot | None:
        return next((r for r in self.robots if r.role == "attacker"), None)

    @property
    def team_size(self) -> int:
        return len(self.defenders)

    @property
    def prefix(self) -> str:
        """The defenders' name prefix (``d`` for ``d0 .. d5``): the first defender's name without its 0."""
        return self.defenders[0].name[:-1]

    @property
    def attacker_name(self) -> str:
        """The attacker's name (``a`` when the roster has none: what the nodes are told to ignore)."""
        a = self.attacker
        return a.name if a is not None else "a"

    @property
    def backend(self) -> str:
        return self.robots[0].backend

    def robot(self, name: str) -> RosterRobot:
        for r in self.robots:
            if r.name == name:
                return r
        raise KeyError(f"no robot {name!r} in the roster ({', '.join(r.name for r in self.robots)})")

    def mocap_bodies(self) -> dict[str, str]:
        """The robots whose mocap body is not their name: ``{name: body}``."""
        return {r.name: r.body for r in self.robots if r.body and r.body != r.name}

    def overridden(self, *, defenders: int | None = None, backend: str | None = None,
                   base: str | None = None, without_attacker: bool = False, prefix: str | None = None,
                   attacker: str | None = None) -> Roster:
        """This roster with a launcher's flags applied for one run: ``defenders`` defenders (the first ones,
        or more made like the last one), renamed ``prefix0 ..`` and ``attacker``, every robot on ``backend``
        and ``base``, or without its attacker."""
        robots = list(self.robots)
        if defenders is not None:
            if defenders < 1:
                raise ConfigError(f"roster {self.source}: --defenders must be >= 1, got {defenders}")
            have, last = self.team_size, self.defenders[-1]
            more = [replace(last, name=f"{self.prefix}{i}", body="") for i in range(have, defenders)]
            robots = [*self.defenders[:defenders], *more, *([self.attacker] if self.attacker else [])]
        if prefix is not None:
            robots = [replace(r, name=f"{prefix}{i}") if r.role == "defender" else r
                      for i, r in enumerate(robots)]
        if attacker is not None:
            robots = [replace(r, name=attacker) if r.role == "attacker" else r for r in robots]
        if without_attacker:
            robots = [r for r in robots if r.role != "attacker"]
        if backend is not None:
            robots = [replace(r, backend=backend) for r in robots]
        if base is not None:  # a v_max said what the other base can do
            robots = [replace(r, base=base, v_max=None) for r in robots]
        return replace(self, robots=tuple(robots))

    def radii(self, cfg: Config) -> dict[str, float]:
        """Every robot's body radius [m] (:meth:`RosterRobot.body_radius`), by name."""
        return {r.name: r.body_radius(cfg) for r in self.robots}

    def problems(self, cfg: Config) -> list[str]:
        """Where a robot cannot do what the configuration plans for it (empty: none): its top speed
        (``defender.v_max``, ``attacker.v_max``) beyond its base's limit; its body radius absurd for the
        configuration's field, or so large that a capture (``world.r_cap``) would be a collision."""
        out = self.body_problems(cfg)
        for r in self.robots:
            limits = r.base_limits()
            speed = cfg.defender.v_max if r.role == "defender" else cfg.attacker.v_max
            if limits is not None and speed > limits[0] * (1 + 1e-9):
                out.append(f"{r.name}: the configuration's {r.role} top speed {speed:.4g} m/s is beyond its "
                           f"base's {limits[0]:.4g} m/s ({r.base})")
            if limits is not None and r.omega_max > limits[1] * (1 + 1e-9):
                out.append(f"{r.name}: omega_max {r.omega_max:.4g} rad/s is beyond its base's "
                           f"{limits[1]:.4g} rad/s ({r.base})")
        return out

    def body_problems(self, cfg: Config) -> list[str]:
        """Where a robot's own radius does not fit the configuration (empty: none): absurd for its field, or a
        defender's and the attacker's bodies meeting beyond ``world.r_cap``."""
        w = cfg.world
        limit = cfg.max_body_radius
        out = [f"{r.name}: radius {r.radius:g} m is absurd for the configuration's {w.field_x:g} m x "
               f"{w.field_y:g} m field (at most {limit:g} m)"
               for r in self.robots if r.radius is not None and r.radius > limit]
        att = self.attacker
        if att is not None and any(r.radius is not None for r in self.robots):
            r_att = att.body_radius(cfg)
            out += [f"{r.name}: its body ({r.body_radius(cfg):g} m) and the attacker's ({r_att:g} m) meet "
                    f"beyond world.r_cap {w.r_cap:g} m: a capture would be a collision (docs/bodies.md)"
                    for r in self.defenders if r.body_radius(cfg) + r_att > w.r_cap]
        return out

    def to_dict(self) -> dict[str, Any]:
        """The roster as the file format (every field written out), for the run's own copy."""
        out: dict[str, Any] = {}
        if self.config:
            out["config"] = self.config
        if self.params_files:
            out["params_files"] = list(self.params_files)
        if self.keys:
            out["keys"] = self.keys
        out["robots"] = {r.name: {k: getattr(r, k) for k in FIELDS if getattr(r, k) not in (None, "")}
                         for r in self.robots}
        return out

    def write(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(yaml.safe_dump(self.to_dict(), sort_keys=False))
        return path


def team_roster(defenders: int, *, prefix: str = "d", attacker: str | None = "a", backend: str = "sim",
                base: str = "ideal", defender_omega_max: float = 4.0,
                attacker_omega_max: float = 6.0) -> Roster:
    """The roster the launcher's team flags describe (``--defenders``, ``--robot-prefix``,
    ``--attacker-robot``): ``prefix0 .. prefix{n-1}`` and the attacker, every field at its default."""
    robots = [RosterRobot(f"{prefix}{i}", "defender", backend=backend, base=base,
                          omega_max=defender_omega_max) for i in range(defenders)]
    if attacker is not None:
        robots.append(RosterRobot(attacker, "attacker", backend=backend, base=base,
                                  omega_max=attacker_omega_max))
    return Roster(tuple(robots))


class _UniqueKeyLoader(yaml.SafeLoader):
    """A safe loader that refuses a key given twice in one mapping (PyYAML keeps the last one silently,
    which would drop a robot listed twice)."""


def _mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
    keys = [loader.construct_object(k, deep=deep) for k, _ in node.value]
    twice = sorted({str(k) for k in keys if keys.count(k) > 1})
    if twice:
        raise yaml.constructor.ConstructorError(None, None, f"key(s) given twice: {', '.join(twice)}",
                                                node.start_mark)
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def load_roster(path: str | Path) -> Roster:
    """Read and check a roster file (module doc); a :class:`ConfigError` names the file and the field."""
    path = Path(path)
    try:
        data = yaml.load(path.read_text(), Loader=_UniqueKeyLoader)  # a SafeLoader
    except OSError as exc:
        raise ConfigError(f"roster {path}: cannot read it: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"roster {path}: not YAML: {exc}") from None
    return roster_from_dict(data, source=str(path), base_dir=path.resolve().parent)


def roster_from_dict(data: Any, source: str = "roster", base_dir: Path | None = None) -> Roster:
    """:func:`load_roster` of data already read; relative paths are resolved against ``base_dir``."""
    where = f"roster {source}"
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping with 'robots', got {type(data).__name__}")
    unknown = set(data) - {"config", "params_files", "keys", "defaults", "robots"}
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(sorted(map(str, unknown)))} (known: config, "
                          "params_files, keys, defaults, robots)")

    def path_of(value: Any, key: str) -> str:
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{where}: {key} must be a path, got {value!r}")
        p = Path(value)
        return str(p if p.is_absolute() or base_dir is None else (base_dir / p).resolve())

    defaults = data.get("defaults") or {}
    if not isinstance(defaults, Mapping) or set(defaults) - {"all", *ROLES}:
        raise ConfigError(f"{where}: defaults must map 'all', 'defender' or 'attacker' to fields")
    for key, value in defaults.items():
        _fields(value or {}, f"{where}: defaults.{key}", allow_role=False)
    robots_data = data.get("robots")
    if not isinstance(robots_data, Mapping) or not robots_data:
        raise ConfigError(f"{where}: robots must map each robot's name to its fields")
    robots = []
    for name, values in robots_data.items():
        if not isinstance(name, str):  # YAML reads on, off, yes, no, 1 ... as other types
            raise ConfigError(f"{where}: robot name {name!r} is not a string (quote it)")
        own = _fields(values if values is not None else {}, f"{where}: robots.{name}", allow_role=True)
        role = own.get("role")
        if role not in ROLES:
            raise ConfigError(f"{where}: robots.{name}.role must be one of {', '.join(ROLES)}, got {role!r}")
        merged = {**_fields(defaults.get("all") or {}, "", False),
                  **_fields(defaults.get(role) or {}, "", False), **own}
        if merged.get("omega_max") is None:
            raise ConfigError(f"{where}: robots.{name}.omega_max: give the robot's turn-rate limit [rad/s] "
                              f"(here or in defaults.{role})")
        robots.append(_robot(str(name), merged, f"{where}: robots.{name}"))
    robots.sort(key=_order)  # defenders by index, then the attacker: the order of the file does not matter
    files = data.get("params_files")
    files = [] if files is None else files
    if not isinstance(files, Sequence) or isinstance(files, str):
        raise ConfigError(f"{where}: params_files must be a list of paths")
    return Roster(
        tuple(robots),
        config=path_of(data["config"], "config") if data.get("config") is not None else None,
        params_files=tuple(path_of(f, "params_files") for f in files),
        keys=path_of(data["keys"], "keys") if data.get("keys") is not None else None,
        source=source,
    )


def _order(r: RosterRobot) -> tuple[int, int, str]:
    """Defenders first, by index (names of one prefix: shorter is smaller), then the attacker."""
    return (ROLES.index(r.role), len(r.name), r.name)


def _fields(values: Any, where: str, allow_role: bool) -> dict[str, Any]:
    if not isinstance(values, Mapping):
        raise ConfigError(f"{where}: expected a mapping of fields, got {values!r}")
    known = FIELDS if allow_role else FIELDS[1:]
    unknown = set(values) - set(known)
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {', '.join(sorted(map(str, unknown)))} (known: "
                          f"{', '.join(known)})")
    return dict(values)


def _robot(name: str, values: Mapping[str, Any], where: str) -> RosterRobot:
    def number(key: str) -> float | None:
        v = values.get(key)
        if v is None:
            return None
        if isinstance(v, str):
            raise ConfigError(f"{where}.{key} must be a finite number > 0, got the text {v!r}")
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
            raise ConfigError(f"{where}.{key} must be a finite number > 0, got {v!r}")
        return float(v)

    omega = number("omega_max")
    assert omega is not None
    for key in ("backend", "body", "base", "command_topic", "command_type"):
        if key in values and not isinstance(values[key], str):
            raise ConfigError(f"{where}.{key} must be a text, got {values[key]!r}")
    return RosterRobot(
        name=name, role=str(values["role"]), backend=str(values.get("backend", "sim")),
        body=str(values.get("body", "") or ""), base=str(values.get("base", "ideal")),
        command_topic=str(values.get("command_topic", DEFAULT_COMMAND_TOPIC)),
        command_type=str(values.get("command_type", "TwistStamped")), omega_max=omega, v_max=number("v_max"),
        radius=_radius(values.get("radius"), f"{where}.radius"),
    )


def _radius(value: Any, where: str) -> float | None:
    """A roster's ``radius``: ``None`` (the configuration's), or a finite number in ``[0, MAX_RADIUS_M]``."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{where} must be a number of metres in [0, {MAX_RADIUS_M:g}], got {value!r}")
    if value < 0:
        raise ConfigError(f"{where} must be >= 0 (0: a point), got {value!r}")
    if value > MAX_RADIUS_M:
        raise ConfigError(f"{where}: {value!r} m is absurd for a robot's body (at most {MAX_RADIUS_M:g} m; "
                          "in metres, a radius, not a diameter)")
    return float(value)


def _check(roster: Roster) -> None:
    where = f"roster {roster.source}"
    robots = roster.robots
    names = [r.name for r in robots]
    for r in robots:
        at = f"{where}: {r.name}"
        if not _NAME.match(r.name):
            raise ConfigError(f"{at}: a robot's name must be letters, digits and '_', starting with a letter")
        if r.role not in ROLES:
            raise ConfigError(f"{at}: role must be one of {', '.join(ROLES)}, got {r.role!r}")
        if r.backend not in BACKENDS:
            raise ConfigError(f"{at}: backend must be one of {', '.join(BACKENDS)}, got {r.backend!r}")
        if r.base not in BASE_LIMITS:
            raise ConfigError(f"{at}: base must be one of {', '.join(BASE_LIMITS)}, got {r.base!r}")
        if r.command_type not in COMMAND_TYPES:
            raise ConfigError(f"{at}: command_type must be one of {', '.join(COMMAND_TYPES)}, "
                              f"got {r.command_type!r}")
        if r.body and not re.fullmatch(r"[A-Za-z0-9_]+", r.body):
            raise ConfigError(f"{at}: body {r.body!r} is not a mocap body name (letters, digits, '_')")
        topic = r.base_command_topic
        if not topic.startswith("/") or "{" in topic or "}" in topic or " " in topic:
            raise ConfigError(f"{at}: command_topic {r.command_topic!r} is not an absolute topic name "
                              "('{name}' is the only placeholder)")
        if not (math.isfinite(r.omega_max) and r.omega_max > 0):
            raise ConfigError(f"{at}: omega_max must be a finite number > 0, got {r.omega_max!r}")
        if r.radius is not None:
            _radius(r.radius, f"{at}: radius")
        model = BASE_LIMITS.get(r.base)
        if r.v_max is not None and model is not None and r.v_max > model[0]:
            raise ConfigError(f"{at}: v_max {r.v_max:g} m/s is above what a {r.base} base does "
                              f"({model[0]:g} m/s)")
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise ConfigError(f"{where}: robot name(s) listed twice: {', '.join(duplicated)}")
    bodies = [r.mocap_body for r in robots]
    shared = sorted({b for b in bodies if bodies.count(b) > 1})
    if shared:
        raise ConfigError(f"{where}: mocap body(ies) {', '.join(shared)} given to two robots")
    defenders = [r for r in robots if r.role == "defender"]
    if not defenders:
        raise ConfigError(f"{where}: lists no defender")
    if sum(r.role == "attacker" for r in robots) > 1:
        raise ConfigError(f"{where}: lists more than one attacker")
    first = defenders[0].name
    prefix = first[:-1] if first.endswith("0") else first.rstrip("0123456789")
    expected = [f"{prefix}{i}" for i in range(len(defenders))]
    if [r.name for r in defenders] != expected:
        raise ConfigError(f"{where}: defenders must be named by one prefix and their index in order "
                          f"({', '.join(expected[:3])}{', ...' if len(expected) > 3 else ''}; teammates find "
                          f"each other by index), got {', '.join(r.name for r in defenders)}")
    if any(r.role == "attacker" and r.name.startswith(prefix) and r.name[len(prefix):].isdigit()
           for r in robots):
        raise ConfigError(f"{where}: the attacker's name must not look like a defender's ({prefix}<index>)")
    if len(robots) > 1 and "{name}" not in robots[0].command_topic:
        raise ConfigError(f"{where}: command_topic {robots[0].command_topic!r} gives every robot the same "
                          "topic: put {name} in it (e.g. /{name}/cmd_vel)")
    for key in ("command_topic", "command_type"):
        values = {getattr(r, key) for r in robots}
        if len(values) > 1:  # the nodes take one template and one type for the whole team
            raise ConfigError(f"{where}: every robot must have the same {key} (a pattern with {{name}} for "
                              f"the topic), got {', '.join(sorted(values))}")
    backends = {r.backend for r in robots}
    if len(backends) > 1:
        raise ConfigError(f"{where}: every robot must have the same backend (one run is either simulated or "
                          f"real), got {', '.join(sorted(backends))}")
    attackers = len(robots) - len(defenders)
    if [r.role for r in robots] != ["defender"] * len(defenders) + ["attacker"] * attackers:
        raise ConfigError(f"{where}: list the defenders first, then the attacker")


__all__ = ["BACKENDS", "BASE_LIMITS", "COMMAND_TYPES", "MAX_RADIUS_M", "ROLES", "Roster", "RosterRobot",
           "load_roster", "roster_from_dict", "team_roster"]
