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
from scipy.spatial.transform import Rotation

Vector3 = Tuple[float, float, float]
Quat = Tuple[float, float, float, float]


def _finite(values: Sequence[float], what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} has a NaN or infinite component: {list(arr)}")
    return arr


def transform(translation: Sequence[float], quaternion: Sequence[float]) -> np.ndarray:
    """The 4x4 transform of a translation (x, y, z) and a quaternion (x, y, z, w).

    The quaternion is normalised, as tf2's Matrix3x3 does implicitly; a zero-length or
    non-finite one raises ValueError (tf2 would produce garbage or NaNs).
    """
    t = _finite(translation, "translation")
    q = _finite(quaternion, "quaternion")
    if t.shape != (3,) or q.shape != (4,):
        raise ValueError(f"need a 3-vector and a 4-vector (x, y, z, w), got shapes {t.shape}, {q.shape}")
    if float(np.dot(q, q)) < 1e-12:
        raise ValueError("quaternion has zero length: it is not a rotation")
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(q).as_matrix()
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
    """Translation (x, y, z) and unit quaternion (x, y, z, w) of a 4x4 rigid transform."""
    q = Rotation.from_matrix(T[:3, :3]).as_quat()
    if q[3] < 0:  # one canonical sign, so equal rotations print equal
        q = -q
    t = T[:3, 3]
    return (float(t[0]), float(t[1]), float(t[2])), (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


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
