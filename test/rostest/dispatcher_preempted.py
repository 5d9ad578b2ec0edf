#!/usr/bin/env python3
"""An operator's goal preempts the dispatcher's: the robot is held until it ends, then resent."""
from __future__ import annotations

import time
import unittest

import actionlib
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from dispatcher_common import goals_by_id, read_summary, start_dispatcher
from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal
from std_msgs.msg import Int32

from nimblenav.ros.msg_conv import pose_stamped

MISSION = {"name": "preempted", "goal_timeout_s": 40.0,
           "waypoints": {"turtle_0": [{"id": "far", "x": 3.0, "y": 0.0}]}}


def received() -> int:
    return rospy.wait_for_message("/turtle_0/goals_received", Int32, timeout=10.0).data


class Preempted(unittest.TestCase):
    def test_operator_goal_supersedes_then_dispatcher_resends(self):
        proc, summary_path = start_dispatcher(MISSION, {"agents": ["turtle_0"], "check_map": False,
                                                        "server_wait_s": 20.0})
        deadline = time.time() + 20.0
        while received() < 1 and time.time() < deadline:
            time.sleep(0.1)
        self.assertEqual(received(), 1, "the dispatcher never sent its goal")
        rospy.sleep(1.0)
        operator = actionlib.SimpleActionClient("/turtle_0/move_base", MoveBaseAction)
        self.assertTrue(operator.wait_for_server(rospy.Duration(10.0)))
        goal = MoveBaseGoal(target_pose=pose_stamped((0.0, 0.5, 0.0), "map", rospy.Time.now()))
        operator.send_goal(goal)
        self.assertTrue(operator.wait_for_result(rospy.Duration(20.0)))
        self.assertEqual(operator.get_state(), GoalStatus.SUCCEEDED)
        operator_done = rospy.get_time()
        log, _ = proc.communicate(timeout=40.0)
        self.assertEqual(proc.returncode, 0, log)
        far = goals_by_id(read_summary(summary_path))["far"]
        self.assertEqual([h["outcome"] for h in far["history"]], ["PREEMPTED", "SUCCEEDED"], far)
        # Nothing was resent while the operator's goal ran.
        self.assertGreaterEqual(far["history"][1]["start"], operator_done - 0.5, far)
        self.assertEqual(received(), 3)
        self.assertIn("agent_held", log)
        self.assertIn("agent_free", log)


if __name__ == "__main__":
    rospy.init_node("dispatcher_preempted_test")
    rostest.rosrun("nimblenav", "dispatcher_preempted", Preempted)
