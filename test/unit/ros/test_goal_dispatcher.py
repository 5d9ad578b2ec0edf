"""goal_dispatcher's message helpers (no master needed): goals, plan lengths, the map check."""
from __future__ import annotations

import math

import pytest

rospy = pytest.importorskip("rospy")
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402

from nimblenav.mission import GoalSpec  # noqa: E402
from nimblenav.ros.goal_dispatcher import goal_message, map_check_from_msg, path_length  # noqa: E402


def test_goal_message_frame_position_and_unit_quaternion():
    msg = goal_message(GoalSpec("g", 1.5, -2.0, yaw=2.0), "map", rospy.Time(5))
    pose = msg.target_pose
    assert pose.header.frame_id == "map" and pose.header.stamp == rospy.Time(5)
    assert (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z) == (1.5, -2.0, 0.0)
    q = pose.pose.orientation
    assert q.x == 0.0 and q.y == 0.0
    assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0)
    assert math.isclose(2 * math.atan2(q.z, q.w), 2.0)


def test_path_length_sums_segments():
    poses = []
    for x, y in [(0, 0), (3, 4), (3, 5)]:
        p = PoseStamped()
        p.pose.position.x, p.pose.position.y = x, y
        poses.append(p)
    assert path_length(poses) == pytest.approx(6.0)
    assert path_length(poses[:1]) == 0.0


def test_map_check_from_occupancy_grid_message():
    msg = OccupancyGrid()
    msg.info.resolution, msg.info.width, msg.info.height = 0.5, 4, 2
    msg.info.origin.position.x, msg.info.origin.position.y = -1.0, 0.0
    msg.data = [0, 0, 0, 100,
                0, 0, 0, 0]
    loose = map_check_from_msg(msg, refuse_occupied=False)
    strict = map_check_from_msg(msg, refuse_occupied=True)
    assert loose(0.75, 0.25) is None and "obstacle" in strict(0.75, 0.25)
    assert strict(0.75, 0.75) is None
    assert "off the map" in loose(1.1, 0.5) and "off the map" in loose(-1.1, 0.5)
