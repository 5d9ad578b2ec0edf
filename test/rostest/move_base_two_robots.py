#!/usr/bin/env python3
"""Two move_base stand-ins in one map: crossing paths, both arrive, no contact."""
from __future__ import annotations

import math
import os
import sys
import unittest

import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from nav_msgs.msg import Odometry

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from move_base_common import client, collisions, ground_truth, make_goal  # noqa: E402

GOALS = {"turtle_0": (5.7, 2.7, 0.785), "turtle_1": (3.9, 2.7, 2.356)}


class TwoRobots(unittest.TestCase):
    def test_crossing_robots_both_arrive_without_contact(self) -> None:
        poses = {}
        closest = [math.inf]

        def on_pose(msg: Odometry, ns: str) -> None:
            poses[ns] = (msg.pose.pose.position.x, msg.pose.pose.position.y)
            if len(poses) == 2:
                (ax, ay), (bx, by) = poses.values()
                closest[0] = min(closest[0], math.hypot(ax - bx, ay - by))

        for ns in GOALS:
            rospy.Subscriber(f"/{ns}/base_pose_ground_truth", Odometry, on_pose, callback_args=ns)
        clients = {ns: client(ns, 60.0) for ns in GOALS}
        for ns, c in clients.items():
            c.send_goal(make_goal(*GOALS[ns]))
        for ns, c in clients.items():
            self.assertTrue(c.wait_for_result(rospy.Duration(100.0)), f"{ns}: no result")
            self.assertEqual(c.get_state(), GoalStatus.SUCCEEDED, f"{ns}: {c.get_goal_status_text()}")
        for ns, goal in GOALS.items():
            x, y, _ = ground_truth(ns)
            self.assertLess(math.hypot(x - goal[0], y - goal[1]), 0.15, ns)
            self.assertEqual(collisions(ns), 0, ns)
        # two Burger radii (0.105 m) apart at the very least
        self.assertGreater(closest[0], 0.21)
        rospy.loginfo("closest approach %.2f m", closest[0])


if __name__ == "__main__":
    rospy.init_node("move_base_two_robots_test")
    rostest.rosrun("nimblenav", "move_base_two_robots", TwoRobots)
