"""fake_localization's offset algebra, ROS-free (navigation/fake_localization/fake_localization.cpp).

The real node turns a ground-truth pose ``G`` (``base_pose_ground_truth``, the robot in the
simulator's world) into a localisation estimate and a ``map -> odom`` transform:

* the offset ``O`` starts as Rz(-delta_yaw) with translation (-delta_x, -delta_y, 0);
* the estimate (``amcl_pose``) is ``map_T_base = O . G``;
* the transform sent is ``map_T_odom = (O . G) . odom_T_base^-1``, with ``odom_T_base`` read
  from tf, so that ``map -> odom -> base`` composes to the estimate;
* an ``initialpose`` P sets ``O <- P . base_T_map . O`` (``base_T_map`` the latest tf lookup),
  so the next estimate is exactly P while the ground truth is unchanged.

Transforms are 4x4 homogeneous matrices (float64); ``a_T_b`` maps coordinates in frame b to
frame a. Quaternions are (x, y, z, w), as in ROS messages.
"""
from __future__ import annotations

import math
from typing import Sequence, Tuple

import numpy as np

Vector3 = Tuple[float, float, float]
Quat = Tuple[float, float, float, float]


def _finite(values: Sequence[float], what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} has a NaN or infinite component: {list(arr)}")
    return arr


def _rotation_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def transform(translation: Sequence[float], quaternion: Sequence[float]) -> np.ndarray:
    """The 4x4 transform of a translation (x, y, z) and a quaternion (x, y, z, w).

    The quaternion is normalised, as tf2's Matrix3x3 does implicitly; a zero-length or
    non-finite one raises ValueError (tf2 would produce garbage or NaNs).

    The conversion is the closed-form one rather than scipy's Rotation: it runs for every
    ground-truth message of every robot, and Rotation's per-call overhead (validation,
    orthogonalisation) measured ~10-100x the arithmetic here.
    """
    t = _finite(translation, "translation")
    q = _finite(quaternion, "quaternion")
    if t.shape != (3,) or q.shape != (4,):
        raise ValueError(f"need a 3-vector and a 4-vector (x, y, z, w), got shapes {t.shape}, {q.shape}")
    norm2 = float(np.dot(q, q))
    if norm2 < 1e-12:
        raise ValueError("quaternion has zero length: it is not a rotation")
    out = np.eye(4)
    out[:3, :3] = _rotation_matrix(q / math.sqrt(norm2))
    out[:3, 3] = t
    return out


def transform_2d(x: float, y: float, yaw: float) -> np.ndarray:
    """The 4x4 transform of a planar pose: translation (x, y, 0), rotation ``yaw`` about z."""
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.eye(4)
    out[0, 0], out[0, 1], out[1, 0], out[1, 1] = c, -s, s, c
    out[0, 3], out[1, 3] = x, y
    return out


def translation_quaternion(T: np.ndarray) -> Tuple[Vector3, Quat]:
    """Translation (x, y, z) and unit quaternion (x, y, z, w, with w >= 0) of a rigid transform.

    Shepperd's method: pick the largest of w, x, y, z to divide by, so it stays accurate for
    every rotation (scipy's Rotation.from_matrix does the same, with more overhead).
    """
    m = T[:3, :3]
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > max(m[0, 0], m[1, 1], m[2, 2]):
        s = 2.0 * math.sqrt(1.0 + trace)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4)
    elif m[0, 0] >= m[1, 1] and m[0, 0] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s)
    norm = math.sqrt(sum(c * c for c in q))
    sign = -1.0 if q[3] < 0 else 1.0  # one canonical sign, so equal rotations print equal
    qx, qy, qz, qw = (float(sign * c / norm) for c in q)
    return (float(T[0, 3]), float(T[1, 3]), float(T[2, 3])), (qx, qy, qz, qw)


def pose_2d(T: np.ndarray) -> Tuple[float, float, float]:
    """(x, y, yaw) of a transform; yaw is the heading of its x axis projected on the plane."""
    return float(T[0, 3]), float(T[1, 3]), math.atan2(T[1, 0], T[0, 0])


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (R^T, -R^T t), exact rather than a general matrix inverse."""
    out = np.eye(4)
    rot_t = T[:3, :3].T
    out[:3, :3] = rot_t
    out[:3, 3] = -rot_t @ T[:3, 3]
    return out


class FakeLocalizer:
    """The state of one fake_localization node: the offset ``O`` and the maths around it.

    Args:
        delta_x, delta_y, delta_yaw: fake_localization's ``~delta_*`` parameters (metres,
            radians): the ground-truth frame's offset from the map frame.
    """

    def __init__(self, delta_x: float = 0.0, delta_y: float = 0.0, delta_yaw: float = 0.0) -> None:
        _finite([delta_x, delta_y, delta_yaw], "delta_x/delta_y/delta_yaw")
        # As the C++: tf2::Transform(Quaternion(axis z, -delta_yaw), Vector3(-delta_x, -delta_y, 0)).
        # The translation is not rotated: O = [Rz(-dyaw) | (-dx, -dy, 0)].
        self.offset = transform_2d(-delta_x, -delta_y, -delta_yaw)

    def estimate(self, ground_truth: np.ndarray) -> np.ndarray:
        """``map_T_base = O . G``: the pose published on ``amcl_pose`` and ``particlecloud``."""
        return self.offset @ ground_truth

    def map_to_odom(self, ground_truth: np.ndarray, odom_to_base: np.ndarray) -> np.ndarray:
        """``map_T_odom = (O . G) . odom_T_base^-1``: the tf ``global_frame -> odom_frame``."""
        return self.estimate(ground_truth) @ invert(odom_to_base)

    def set_initial_pose(self, pose: np.ndarray, map_to_base: np.ndarray) -> None:
        """Apply an ``initialpose`` P: ``O <- P . base_T_map . O``.

        ``map_to_base`` is the latest ``map -> base`` transform (the real node looks up
        ``base_T_map`` in tf). With it equal to the current estimate ``O . G``, the next
        estimate for the same G is exactly P.
        """
        self.offset = pose @ invert(map_to_base) @ self.offset
