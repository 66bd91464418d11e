"""Mocap pose intake shared by every robot-facing node: its topic-template parameters and pose freshness.

``pose_param_specs`` also names the command and shape-estimate templates: they are the per-robot topics
that come with a pose, and every node that reads poses reads or writes some of them.
"""

from __future__ import annotations

from formpursuit_msgs_py.poses import PlanarPose
from formpursuit_nodes.kit.params import ParamSpec

__all__ = [
    "pose_is_fresh",
    "pose_param_specs",
]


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
    ]


def pose_is_fresh(pose: PlanarPose | None, now: float, timeout_s: float) -> bool:
    """Whether ``pose`` can be trusted at ``now``: it exists and its stamp is at most ``timeout_s`` [s] old.
    A stamp as far in the future is refused too: the clocks disagree (a mocap host out of sync)."""
    return pose is not None and abs(now - pose.stamp) <= timeout_s
