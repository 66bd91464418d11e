"""Mocap pose intake shared by every robot-facing node: its topic-template parameters and pose freshness.

``pose_param_specs`` also names the command and shape-estimate templates: they are the per-robot topics
that come with a pose, and every node that reads poses reads or writes some of them.
"""

from __future__ import annotations

import re

from formpursuit_msgs_py.poses import PlanarPose
from formpursuit_msgs_py.topics import pose_topic
from formpursuit_nodes.kit.params import ParamSpec

__all__ = [
    "mocap_bodies",
    "mocap_pose_topic",
    "pose_is_fresh",
    "pose_param_specs",
]

_BODY = re.compile(r"[A-Za-z0-9_]+\Z")


def mocap_bodies(text: str) -> dict[str, str]:
    """The ``mocap_bodies`` parameter, ``"d0=tb3_07,a=tb3_02"``, as ``{robot: body}`` (a robot not named
    is tracked under its own name); a clear :class:`ValueError` for anything else."""
    out: dict[str, str] = {}
    for part in (p.strip() for p in text.split(",") if p.strip()):
        robot, sep, body = (s.strip() for s in part.partition("="))
        if not sep or not _BODY.match(robot) or not _BODY.match(body) or robot in out:
            raise ValueError(f"mocap_bodies {text!r}: expected robot=body pairs (letters, digits, '_'), each "
                             f"robot once, e.g. d0=tb3_07,a=tb3_02; got {part!r}")
        out[robot] = body
    if len(set(out.values())) < len(out):
        raise ValueError(f"mocap_bodies {text!r}: one body given to two robots")
    return out


def mocap_pose_topic(robot: str, template: str, bodies: dict[str, str]) -> str:
    """The pose topic of ``robot``: ``template`` with its mocap body (``bodies``, else its name)."""
    return pose_topic(bodies.get(robot, robot), template)


def pose_param_specs() -> list[ParamSpec]:
    """Topic templates every robot-facing node shares."""
    from formpursuit_msgs_py.topics import (
        DEFAULT_COMMAND_TOPIC_TEMPLATE,
        DEFAULT_POSE_TOPIC_TEMPLATE,
        DEFAULT_SHAPE_ESTIMATE_TOPIC_TEMPLATE,
    )

    return [
        ParamSpec("pose_topic_template", DEFAULT_POSE_TOPIC_TEMPLATE, "mocap pose topic template"),
        ParamSpec("command_topic_template", DEFAULT_COMMAND_TOPIC_TEMPLATE, "cmd_vel topic template"),
        ParamSpec("shape_topic_template", DEFAULT_SHAPE_ESTIMATE_TOPIC_TEMPLATE, "shape topic template"),
        ParamSpec("frame_id", "world", "expected frame of mocap poses (empty: accept any)"),
        ParamSpec("mocap_bodies", "", "robots tracked under another mocap body: robot=body,... (the roster's "
                  "'body'; empty: every robot under its own name)"),
    ]


def pose_is_fresh(pose: PlanarPose | None, now: float, timeout_s: float) -> bool:
    """Whether ``pose`` can be trusted at ``now``: it exists and its stamp is at most ``timeout_s`` [s] old.
    A stamp as far in the future is refused too: the clocks disagree (a mocap host out of sync)."""
    return pose is not None and abs(now - pose.stamp) <= timeout_s
