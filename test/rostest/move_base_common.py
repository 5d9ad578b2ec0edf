"""Helpers shared by the move_base rostest nodes (imported, not run by rostest itself)."""
from __future__ import annotations

import math
from typing import Optional, Tuple

import actionlib
import rospy
from actionlib_msgs.msg import GoalStatus
from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal
from nav_msgs.msg import Odometry
from std_msgs.msg import UInt32

from nimblenav.ros.msg_conv import pose_stamped
from nimblenav.ros.msg_conv import quaternion_to_yaw as yaw_of

STATE_NAMES = {v: k for k, v in vars(GoalStatus).items() if k.isupper() and isinstance(v, int)}


def make_goal(x: float, y: float, yaw: float = 0.0, frame: str = "map",
              quaternion: Optional[Tuple[float, float, float, float]] = None) -> MoveBaseGoal:
    goal = MoveBaseGoal(target_pose=pose_stamped((x, y, yaw), frame, rospy.Time.now()))
    if quaternion is not None:  # as given, even when it is not a unit quaternion
        o = goal.target_pose.pose.orientation
        o.x, o.y, o.z, o.w = quaternion
    return goal


def client(ns: str, timeout: float = 30.0) -> actionlib.SimpleActionClient:
    c = actionlib.SimpleActionClient(f"/{ns}/move_base", MoveBaseAction)
    if not c.wait_for_server(rospy.Duration(timeout)):
        raise AssertionError(f"/{ns}/move_base action server did not come up in {timeout} s")
    return c


def ground_truth(ns: str, timeout: float = 10.0) -> Tuple[float, float, float]:
    p = rospy.wait_for_message(f"/{ns}/base_pose_ground_truth", Odometry, timeout=timeout).pose.pose
    return p.position.x, p.position.y, yaw_of(p.orientation)


def collisions(ns: str, timeout: float = 5.0) -> int:
    return int(rospy.wait_for_message(f"/{ns}/collisions", UInt32, timeout=timeout).data)


def angle_diff(a: float, b: float) -> float:
    return (a - b + math.pi) % (2 * math.pi) - math.pi
