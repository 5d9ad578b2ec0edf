"""Conversions between NimbleNav's ROS-free types and ROS messages, shared by every node.

Every pose, path, map, transform and image message a node builds or reads goes through here, so
each conversion is written once: planar poses are ``(x, y, yaw)`` (:class:`Pose2D`), maps are
int8 (H, W) grids or :class:`OccupancyMap`, images BGR uint8 (:mod:`nimblenav.mapping.image_codec`).
"""
from __future__ import annotations

from typing import Any, List, Optional, Sequence, Tuple

import numpy as np
import rospy
from geometry_msgs.msg import Pose, PoseStamped, Quaternion, TransformStamped
from nav_msgs.msg import MapMetaData, OccupancyGrid, Path
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from nimblenav.localization import transform, translation_quaternion
from nimblenav.mapping.image_codec import image_from_compressed, image_from_raw, image_to_raw
from nimblenav.mapping.map_files import OccupancyMap
from nimblenav.nav.geometry import Pose2D, quaternion_from_yaw, yaw_from_quaternion

# --------------------------------------------------------------------------------------------
# Poses and transforms


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """A unit quaternion for a rotation of ``yaw`` radians about z."""
    x, y, z, w = quaternion_from_yaw(yaw)
    return Quaternion(x=x, y=y, z=z, w=w)


def quaternion_to_yaw(q: Quaternion) -> float:
    """Yaw (rotation about z) of a quaternion; roll and pitch are ignored."""
    return yaw_from_quaternion(q.x, q.y, q.z, q.w)


def set_pose2d(pose: Pose, x: float, y: float, yaw: float) -> Pose:
    """Fill ``pose`` (e.g. an Odometry's ``pose.pose``) in place with a planar pose; returns it."""
    pose.position.x, pose.position.y = float(x), float(y)
    pose.orientation = yaw_to_quaternion(yaw)
    return pose


def pose2d(x: float, y: float, yaw: float) -> Pose:
    """A geometry_msgs/Pose at height 0 rotated ``yaw`` about z."""
    return set_pose2d(Pose(), x, y, yaw)


def pose_to_pose2d(pose: Pose) -> Pose2D:
    """``(x, y, yaw)`` of a geometry_msgs/Pose (height, roll and pitch dropped)."""
    return pose.position.x, pose.position.y, quaternion_to_yaw(pose.orientation)  # type: ignore[return-value]


def transform_to_pose2d(msg: TransformStamped) -> Pose2D:
    """``(x, y, yaw)`` of a geometry_msgs/TransformStamped (height, roll and pitch dropped)."""
    t = msg.transform
    return t.translation.x, t.translation.y, quaternion_to_yaw(t.rotation)  # type: ignore[return-value]


def pose_stamped(pose: Sequence[float], frame_id: str, stamp: rospy.Time) -> PoseStamped:
    """A PoseStamped of a planar pose ``(x, y, yaw)``."""
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    set_pose2d(msg.pose, pose[0], pose[1], pose[2])
    return msg


def path_msg(poses: np.ndarray, frame_id: str, stamp: rospy.Time) -> Path:
    """A nav_msgs/Path of an (N, 3) array of planar poses, every pose stamped like the path."""
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp = stamp
    path.poses = [pose_stamped(p, frame_id, stamp) for p in np.asarray(poses).reshape(-1, 3)]
    return path


def pose_to_matrix(pose: Pose) -> np.ndarray:
    """4x4 transform of a geometry_msgs/Pose; ValueError for a bad quaternion."""
    p, q = pose.position, pose.orientation
    return transform((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


def pose3d(position: Sequence[float], orientation: Sequence[float]) -> Pose:
    """geometry_msgs/Pose of a position ``(x, y, z)`` and a unit quaternion ``(x, y, z, w)``."""
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(c) for c in position)
    q = pose.orientation
    q.x, q.y, q.z, q.w = (float(c) for c in orientation)
    return pose


def pose3d_stamped(position: Sequence[float], orientation: Sequence[float], header: Any) -> PoseStamped:
    """PoseStamped of a 3-D pose (see :func:`pose3d`) under ``header``."""
    return PoseStamped(header=header, pose=pose3d(position, orientation))


def matrix_to_pose(T: np.ndarray) -> Pose:
    """geometry_msgs/Pose of a 4x4 transform."""
    return pose3d(*translation_quaternion(T))


def transform_to_matrix(msg: TransformStamped) -> np.ndarray:
    """4x4 transform of a geometry_msgs/TransformStamped."""
    t, q = msg.transform.translation, msg.transform.rotation
    return transform((t.x, t.y, t.z), (q.x, q.y, q.z, q.w))


# --------------------------------------------------------------------------------------------
# Maps


def map_metadata(occ: OccupancyMap, stamp: Optional[rospy.Time] = None) -> MapMetaData:
    """MapMetaData as map_server fills it (load time = now, origin yaw as a quaternion)."""
    meta = MapMetaData()
    meta.map_load_time = stamp if stamp is not None else rospy.Time.now()
    meta.resolution = float(occ.resolution)
    meta.width, meta.height = occ.width, occ.height
    meta.origin = pose2d(*occ.origin)
    return meta


def occupancy_map_to_msg(occ: OccupancyMap, frame_id: str = "map",
                         stamp: Optional[rospy.Time] = None) -> OccupancyGrid:
    """An OccupancyGrid message; data as a list, which serialises ~8x faster than an array."""
    msg = OccupancyGrid()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp if stamp is not None else rospy.Time.now()
    msg.info = map_metadata(occ, msg.header.stamp)
    msg.data = np.asarray(occ.data, dtype=np.int8).ravel().tolist()
    return msg


def grid_to_msg(data: np.ndarray, resolution: float, origin_xy: Tuple[float, float], frame_id: str,
                stamp: rospy.Time) -> OccupancyGrid:
    """An OccupancyGrid of an int8 (H, W) grid with an unrotated origin, as Costmap2DPublisher sends.

    Unlike :func:`occupancy_map_to_msg` the load time stays zero: a costmap was never loaded.
    """
    msg = OccupancyGrid()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.info.resolution = resolution
    msg.info.height, msg.info.width = int(data.shape[0]), int(data.shape[1])
    msg.info.origin.position.x, msg.info.origin.position.y = origin_xy
    msg.info.origin.orientation.w = 1.0
    msg.data = np.asarray(data, dtype=np.int8).ravel().tolist()
    return msg


def grid_from_msg(msg: OccupancyGrid) -> np.ndarray:
    """The int8 (height, width) grid of an OccupancyGrid, row 0 at the origin (ValueError if sizes disagree)."""
    return np.asarray(msg.data, dtype=np.int8).reshape(msg.info.height, msg.info.width)


def msg_to_occupancy_map(msg: OccupancyGrid) -> OccupancyMap:
    """The ROS-free map of an OccupancyGrid (origin yaw kept; costmaps ignore it)."""
    info = msg.info
    origin: Tuple[float, float, float] = (info.origin.position.x, info.origin.position.y,
                                          quaternion_to_yaw(info.origin.orientation))
    return OccupancyMap(data=grid_from_msg(msg), resolution=float(info.resolution), origin=origin)


# --------------------------------------------------------------------------------------------
# Images


def image_from_msg(msg: Image) -> np.ndarray:
    """BGR uint8 (H, W, 3) of a sensor_msgs/Image (see :func:`image_codec.image_from_raw`)."""
    return image_from_raw(msg.encoding, msg.height, msg.width, msg.step, msg.data, bool(msg.is_bigendian))


def image_from_compressed_msg(msg: CompressedImage) -> np.ndarray:
    """BGR uint8 (H, W, 3) of a sensor_msgs/CompressedImage (JPEG, PNG, ...)."""
    return image_from_compressed(msg.data)


def image_to_msg(image: np.ndarray, header: Any) -> Image:
    """A bgr8 (or mono8) sensor_msgs/Image of a uint8 array, without cv_bridge."""
    raw = image_to_raw(image)
    return Image(header=header, height=raw.height, width=raw.width, encoding=raw.encoding, is_bigendian=0,
                 step=raw.step, data=raw.data)


def camera_info_msg(k: np.ndarray, width: int, height: int, header: Any) -> CameraInfo:
    """CameraInfo of an ideal pinhole camera: 3x3 ``k`` at this image size, no distortion, P = [K | 0]."""
    k = np.asarray(k, dtype=float).reshape(3, 3)
    info = CameraInfo()
    info.header = header
    info.width, info.height = int(width), int(height)
    info.distortion_model = "plumb_bob"
    info.D = [0.0] * 5
    info.K = k.ravel().tolist()
    info.R = np.eye(3).ravel().tolist()
    info.P = np.hstack([k, np.zeros((3, 1))]).ravel().tolist()
    return info


def path_to_xy(msg: Path) -> List[Tuple[float, float]]:
    """The (x, y) of each pose of a nav_msgs/Path, in its frame."""
    return [(float(s.pose.position.x), float(s.pose.position.y)) for s in msg.poses]
