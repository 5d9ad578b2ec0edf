"""Conversions between NimbleNav's ROS-free types and ROS messages, shared by every node."""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
import rospy
from geometry_msgs.msg import Pose, Quaternion
from nav_msgs.msg import MapMetaData, OccupancyGrid

from nimblenav.mapping.map_files import OccupancyMap
from nimblenav.nav.geometry import quaternion_from_yaw, yaw_from_quaternion


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """A unit quaternion for a rotation of ``yaw`` radians about z."""
    x, y, z, w = quaternion_from_yaw(yaw)
    return Quaternion(x=x, y=y, z=z, w=w)


def quaternion_to_yaw(q: Quaternion) -> float:
    """Yaw (rotation about z) of a quaternion; roll and pitch are ignored."""
    return yaw_from_quaternion(q.x, q.y, q.z, q.w)


def pose2d(x: float, y: float, yaw: float) -> Pose:
    pose = Pose()
    pose.position.x, pose.position.y = float(x), float(y)
    pose.orientation = yaw_to_quaternion(yaw)
    return pose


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


def msg_to_occupancy_map(msg: OccupancyGrid) -> OccupancyMap:
    """The ROS-free map of an OccupancyGrid (origin yaw kept; costmaps ignore it)."""
    info = msg.info
    data = np.asarray(msg.data, dtype=np.int8).reshape(info.height, info.width)
    origin: Tuple[float, float, float] = (info.origin.position.x, info.origin.position.y,
                                          quaternion_to_yaw(info.origin.orientation))
    return OccupancyMap(data=data, resolution=float(info.resolution), origin=origin)
