"""Planar pose helpers shared by the navigation modules (ROS-free).

Poses are ``(x, y, yaw)`` tuples in metres and radians (:class:`Pose2D`, a named tuple, so plain
tuples work wherever one is taken); quaternions are ``(x, y, z, w)``.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Sequence, Tuple

import numpy as np


class Pose2D(NamedTuple):
    """A planar pose: position (m) and heading (rad), in whatever frame the user names."""

    x: float
    y: float
    yaw: float = 0.0


def normalize_angle(angle: float) -> float:
    """Wrap ``angle`` into [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def shortest_angular_distance(from_angle: float, to_angle: float) -> float:
    """Signed smallest rotation that takes ``from_angle`` to ``to_angle`` (angles::shortest_angular_distance)."""
    return normalize_angle(to_angle - from_angle)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw (rotation about z) of a quaternion, as tf2::getYaw computes it."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_from_yaw(yaw: float) -> Tuple[float, float, float, float]:
    """Quaternion ``(x, y, z, w)`` of a pure rotation about z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quaternion_problem(x: float, y: float, z: float, w: float) -> str:
    """Why a goal orientation is unusable for navigation, or ``""`` if it is valid.

    Same three checks, in the same order, as move_base's ``isQuaternionValid``: finite values,
    squared length >= 1e-6, and a rotated z axis that stays vertical (|dot - 1| <= 1e-3).
    """
    values = (x, y, z, w)
    if not all(math.isfinite(v) for v in values):
        return "Quaternion has nans or infs... discarding as a navigation goal"
    length2 = sum(v * v for v in values)
    if length2 < 1e-6:
        return "Quaternion has length close to zero... discarding as navigation goal"
    n = math.sqrt(length2)
    x, y, z, w = (v / n for v in values)
    # z component of R * (0, 0, 1): 1 - 2(x^2 + y^2).
    dot = 1.0 - 2.0 * (x * x + y * y)
    if abs(dot - 1.0) > 1e-3:
        return ("Quaternion is invalid... for navigation the z-axis of the quaternion must be close "
                "to vertical.")
    return ""


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """Pose ``a * b``: ``b`` expressed in ``a``'s frame, returned in ``a``'s parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return Pose2D(a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], normalize_angle(a[2] + b[2]))


def inverse(a: Pose2D) -> Pose2D:
    """Inverse of a planar pose."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return Pose2D(-c * a[0] - s * a[1], s * a[0] - c * a[1], normalize_angle(-a[2]))


def transform_points(pose: Pose2D, points: np.ndarray) -> np.ndarray:
    """Transform an (N, 2) array of points from the frame of ``pose`` into its parent frame."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    return np.column_stack((pose[0] + c * pts[:, 0] - s * pts[:, 1], pose[1] + s * pts[:, 0] + c * pts[:, 1]))


def path_length(points: Sequence[Sequence[float]]) -> float:
    """Length in metres of a polyline given as (x, y[, ...]) rows."""
    pts = np.asarray(points, dtype=float)
    if len(pts) < 2:
        return 0.0
    return float(np.hypot(*np.diff(pts[:, :2], axis=0).T).sum())
