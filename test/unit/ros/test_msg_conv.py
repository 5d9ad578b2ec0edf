"""msg_conv: poses, paths, transforms, maps and images to and from messages (no master needed)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import rospy
from geometry_msgs.msg import TransformStamped
from std_msgs.msg import Header

from nimblenav.mapping.map_files import OccupancyMap
from nimblenav.ros import msg_conv as mc

STAMP = rospy.Time(12, 5)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.9, math.pi / 2])
def test_pose_round_trips(yaw: float) -> None:
    msg = mc.pose_stamped((1.5, -2.0, yaw), "map", STAMP)
    assert (msg.header.frame_id, msg.header.stamp) == ("map", STAMP)
    x, y, back = mc.pose_to_pose2d(msg.pose)
    assert (x, y) == (1.5, -2.0) and back == pytest.approx(yaw)
    o = msg.pose.orientation
    assert (o.x, o.y) == (0.0, 0.0) and o.z ** 2 + o.w ** 2 == pytest.approx(1.0)


def test_transform_and_matrix() -> None:
    t = TransformStamped()
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = 1.0, 2.0, 0.3
    t.transform.rotation = mc.yaw_to_quaternion(0.5)
    assert mc.transform_to_pose2d(t) == pytest.approx((1.0, 2.0, 0.5))
    T = mc.transform_to_matrix(t)
    np.testing.assert_allclose(T[:3, 3], [1.0, 2.0, 0.3])
    back = mc.matrix_to_pose(mc.pose_to_matrix(mc.matrix_to_pose(T)))
    assert mc.pose_to_pose2d(back) == pytest.approx((1.0, 2.0, 0.5))
    assert back.position.z == pytest.approx(0.3)


def test_path_stamps_every_pose() -> None:
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 1.0]])
    path = mc.path_msg(poses, "odom", STAMP)
    assert [p.header.frame_id for p in path.poses] == ["odom", "odom"]
    assert [mc.pose_to_pose2d(p.pose) for p in path.poses] == [pytest.approx(tuple(p)) for p in poses]
    assert mc.path_msg(np.zeros((0, 3)), "odom", STAMP).poses == []


def test_grids_round_trip() -> None:
    data = np.array([[0, 100, -1], [50, 0, 0]], np.int8)
    occ = OccupancyMap(data=data, resolution=0.05, origin=(-1.0, 2.0, 0.25))
    msg = mc.occupancy_map_to_msg(occ, "map", STAMP)
    assert (msg.info.width, msg.info.height, msg.info.map_load_time) == (3, 2, STAMP)
    back = mc.msg_to_occupancy_map(msg)
    np.testing.assert_array_equal(back.data, data)
    assert back.origin == pytest.approx((-1.0, 2.0, 0.25)) and back.resolution == pytest.approx(0.05)

    costmap = mc.grid_to_msg(data, 0.1, (3.0, 4.0), "odom", STAMP)
    assert costmap.info.map_load_time == rospy.Time() and costmap.info.origin.orientation.w == 1.0
    assert (costmap.info.origin.position.x, costmap.info.origin.position.y) == (3.0, 4.0)
    np.testing.assert_array_equal(mc.grid_from_msg(costmap), data)
    costmap.info.width = 4
    with pytest.raises(ValueError):
        mc.grid_from_msg(costmap)


def test_images_round_trip() -> None:
    bgr = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    header = Header(frame_id="uav/camera", stamp=STAMP)
    msg = mc.image_to_msg(bgr, header)
    assert (msg.encoding, msg.step, msg.header.frame_id) == ("bgr8", 9, "uav/camera")
    np.testing.assert_array_equal(mc.image_from_msg(msg), bgr)
    mono = mc.image_to_msg(bgr[:, :, 0], header)
    assert (mono.encoding, mono.step) == ("mono8", 3)


def test_pose3d_keeps_height_and_full_rotation() -> None:
    q = (0.1, -0.2, 0.3, math.sqrt(1 - 0.14))
    msg = mc.pose3d_stamped((1.0, 2.0, 30.0), q, Header(frame_id="local_enu", stamp=STAMP))
    assert (msg.header.frame_id, msg.header.stamp) == ("local_enu", STAMP)
    p, o = msg.pose.position, msg.pose.orientation
    assert (p.x, p.y, p.z) == (1.0, 2.0, 30.0)
    assert (o.x, o.y, o.z, o.w) == pytest.approx(q)
    T = mc.pose_to_matrix(msg.pose)
    back = mc.matrix_to_pose(T)
    assert (back.position.z, back.orientation.w) == pytest.approx((30.0, q[3]))


def test_camera_info_is_an_ideal_pinhole() -> None:
    k = np.array([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
    info = mc.camera_info_msg(k, 640, 480, Header(frame_id="camera"))
    assert (info.width, info.height, info.header.frame_id, info.distortion_model) == (640, 480, "camera", "plumb_bob")
    assert list(info.D) == [0.0] * 5
    assert list(info.K) == k.ravel().tolist()
    assert list(info.R) == np.eye(3).ravel().tolist()
    assert np.array(info.P).reshape(3, 4).tolist() == np.hstack([k, np.zeros((3, 1))]).tolist()
