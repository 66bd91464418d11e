"""Builders of ``visualization_msgs/Marker`` for the live view (RViz, Foxglove): line strips, spheres,
sphere lists and flat cylinders in one frame, with a lifetime, so that a view whose publisher stops
empties itself."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from numpy.typing import ArrayLike
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from formpursuit_msgs_py.clock import seconds_to_time

__all__ = ["RGBA", "cylinder", "line_strip", "sphere", "sphere_list"]

RGBA = tuple[float, float, float, float]


def _base(kind: int, ns: str, marker_id: int, frame_id: str, stamp: float, rgba: RGBA,
          lifetime_s: float) -> Marker:
    m = Marker()
    m.header.frame_id = frame_id
    m.header.stamp = seconds_to_time(stamp)
    m.ns = ns
    m.id = int(marker_id)
    m.type = kind
    m.action = Marker.ADD
    m.pose.orientation.w = 1.0
    m.color = ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))
    sec = math.floor(lifetime_s)
    m.lifetime = Duration(sec=sec, nanosec=min(round((lifetime_s - sec) * 1e9), 999_999_999))
    m.frame_locked = False
    return m


def _points(points: ArrayLike) -> list[Point]:
    arr = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(arr)):
        raise ValueError("marker points must be finite")
    return [Point(x=float(x), y=float(y), z=0.0) for x, y in arr]


def line_strip(ns: str, marker_id: int, frame_id: str, stamp: float, points: ArrayLike, width: float,
               rgba: RGBA, lifetime_s: float) -> Marker:
    """A line through ``points [k, 2]`` [m] of ``width`` [m]."""
    m = _base(Marker.LINE_STRIP, ns, marker_id, frame_id, stamp, rgba, lifetime_s)
    m.scale.x = float(width)
    m.points = _points(points)
    return m


def sphere_list(ns: str, marker_id: int, frame_id: str, stamp: float, points: ArrayLike, diameter: float,
                rgba: RGBA, lifetime_s: float) -> Marker:
    """Spheres of ``diameter`` [m] at ``points [k, 2]``."""
    m = _base(Marker.SPHERE_LIST, ns, marker_id, frame_id, stamp, rgba, lifetime_s)
    m.scale.x = m.scale.y = m.scale.z = float(diameter)
    m.points = _points(points)
    return m


def sphere(ns: str, marker_id: int, frame_id: str, stamp: float, centre: Sequence[float], diameter: float,
           rgba: RGBA, lifetime_s: float) -> Marker:
    """One sphere of ``diameter`` [m] at ``centre`` (x, y)."""
    m = _base(Marker.SPHERE, ns, marker_id, frame_id, stamp, rgba, lifetime_s)
    (p,) = _points([centre])
    m.pose.position = p
    m.scale.x = m.scale.y = m.scale.z = float(diameter)
    return m


def cylinder(ns: str, marker_id: int, frame_id: str, stamp: float, centre: Sequence[float], radius: float,
             height: float, rgba: RGBA, lifetime_s: float) -> Marker:
    """A flat disk (cylinder of ``height``) of ``radius`` [m] at ``centre``."""
    m = _base(Marker.CYLINDER, ns, marker_id, frame_id, stamp, rgba, lifetime_s)
    (p,) = _points([centre])
    m.pose.position = p
    m.scale.x = m.scale.y = 2.0 * float(radius)
    m.scale.z = float(height)
    return m
