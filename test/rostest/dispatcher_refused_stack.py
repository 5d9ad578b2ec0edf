#!/usr/bin/env python3
"""Suite 5 on the stand-in stack: a bad mission file is refused with a clear message; no robot moves."""
from __future__ import annotations

import math
import unittest

import rospy
import rostest
from actionlib_msgs.msg import GoalStatusArray
from dispatcher_common import run_dispatcher
from move_base_msgs.msg import MoveBaseActionGoal
from nav_msgs.msg import Odometry

AGENTS = ("turtle_0", "turtle_1")
BAD = """
name: bad_on_stack
waypoints:
  turtle_0:
    - {id: fine, x: 2.0, y: 1.0}
    - {id: off_map, x: 9.0, y: 1.0}
  turtle_2:
    - {x: 1.0, y: 1.0}
pool:
  - {id: no_x, y: 2.0}
  - {id: inf_yaw, x: 2.0, y: 2.0, yaw: .inf}
"""


def truth(ns: str):
    p = rospy.wait_for_message(f"/{ns}/base_pose_ground_truth", Odometry, timeout=20.0).pose.pose.position
    return p.x, p.y


class RefusedOnStack(unittest.TestCase):
    def test_bad_mission_refused_no_robot_moves(self):
        goals = []
        subs = [rospy.Subscriber(f"/{ns}/move_base/goal", MoveBaseActionGoal, goals.append) for ns in AGENTS]
        for ns in AGENTS:  # the stack is up: the action servers publish their status
            rospy.wait_for_message(f"/{ns}/move_base/status", GoalStatusArray, timeout=60.0)
        before = {ns: truth(ns) for ns in AGENTS}
        code, log, summary = run_dispatcher(BAD, {"agents": list(AGENTS), "server_wait_s": 40.0,
                                                  "map_wait_s": 30.0}, timeout_s=60.0)
        self.assertEqual(code, 2, log)
        for needle in ("waypoints.turtle_0[1] (id 'off_map'): (9, 1) is off the map",
                       "waypoints.turtle_2: unknown agent 'turtle_2'",
                       "pool[0] (id 'no_x'): x is missing",
                       "pool[1] (id 'inf_yaw'): yaw must be finite"):
            self.assertIn(needle, log)
        self.assertTrue(summary["refused"])
        rospy.sleep(2.0)
        for sub in subs:
            sub.unregister()
        self.assertEqual(goals, [], "a goal was sent although the mission was refused")
        for ns in AGENTS:
            x, y = truth(ns)
            self.assertLess(math.hypot(x - before[ns][0], y - before[ns][1]), 0.01, f"{ns} moved")
            status = rospy.wait_for_message(f"/{ns}/move_base/status", GoalStatusArray, timeout=10.0)
            self.assertEqual(status.status_list, [], f"{ns}'s move_base has goals")


if __name__ == "__main__":
    rospy.init_node("dispatcher_refused_stack_test")
    rostest.rosrun("nimblenav", "dispatcher_refused_stack", RefusedOnStack)
