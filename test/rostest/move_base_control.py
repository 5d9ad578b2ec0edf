#!/usr/bin/env python3
"""move_base stand-in: no valid velocity for controller_patience ends ABORTED with the real text.

turtle_0 starts at (2.4, 2.6) in front of the corridor map's 0.7 m gap; the local costmap's
0.8 m footprint makes the other side unreachable for the local planner (see the .test file).
"""
from __future__ import annotations

import os
import sys
import unittest

import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from move_base_msgs.msg import RecoveryStatus

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from move_base_common import client, collisions, make_goal  # noqa: E402

NS = "turtle_0"


class Control(unittest.TestCase):
    def test_no_valid_control(self) -> None:
        recoveries = []
        rospy.Subscriber(f"/{NS}/move_base/recovery_status", RecoveryStatus, recoveries.append)
        c = client(NS, 60.0)
        c.send_goal(make_goal(5.0, 2.6))
        self.assertTrue(c.wait_for_result(rospy.Duration(60.0)), "no result")
        self.assertEqual(c.get_state(), GoalStatus.ABORTED, c.get_goal_status_text())
        self.assertEqual(c.get_goal_status_text(),
                         "Failed to find a valid control. Even after executing recovery behaviors.")
        self.assertEqual([r.recovery_behavior_name for r in recoveries], ["conservative_reset"])
        self.assertEqual(collisions(NS), 0)


if __name__ == "__main__":
    rospy.init_node("move_base_control_test")
    rostest.rosrun("nimblenav", "move_base_control", Control)
