#!/usr/bin/env python3
"""Suite 4 on the stand-in stack: a robot's move_base is killed mid-mission, another robot finishes its goal."""
from __future__ import annotations

import math
import time
import unittest

import rosnode
import rospy
import rostest
from actionlib_msgs.msg import GoalStatusArray
from dispatcher_common import goals_by_id, read_summary, start_dispatcher
from nav_msgs.msg import Odometry

MISSION = {
    "name": "agent_lost_stack", "goal_timeout_s": 90.0,
    "waypoints": {"turtle_0": [{"id": "far", "x": 3.3, "y": 1.0}],
                  "turtle_1": [{"id": "near", "x": 2.7, "y": 2.5, "yaw": 3.1416}]},
}


def active(ns: str) -> bool:
    msg = rospy.wait_for_message(f"/{ns}/move_base/status", GoalStatusArray, timeout=10.0)
    return any(s.status == 1 for s in msg.status_list)


class AgentLostOnStack(unittest.TestCase):
    def test_killed_move_base_goal_finished_by_other_robot(self):
        proc, summary_path = start_dispatcher(MISSION, {"agents": ["turtle_0", "turtle_1"], "server_wait_s": 40.0,
                                                        "map_wait_s": 30.0, "server_lost_s": 2.0})
        deadline = time.time() + 60.0
        while not active("turtle_0") and time.time() < deadline:
            time.sleep(0.2)
        self.assertTrue(active("turtle_0"), "turtle_0 never started its goal")
        rospy.sleep(2.0)  # mid-way
        killed, failed = rosnode.kill_nodes(["/turtle_0/move_base_node"])
        self.assertEqual(failed, [])
        log, _ = proc.communicate(timeout=110.0)
        self.assertEqual(proc.returncode, 0, log)
        summary = read_summary(summary_path)
        self.assertEqual(summary["dropped_agents"], ["turtle_0"], log)
        far = goals_by_id(summary)["far"]
        self.assertEqual(far["result"], "SUCCEEDED", far)
        self.assertEqual(far["agent"], "turtle_1", far)
        self.assertEqual(far["history"][0]["agent"], "turtle_0")
        odom = rospy.wait_for_message("/turtle_1/base_pose_ground_truth", Odometry, timeout=10.0)
        p = odom.pose.pose.position
        self.assertLess(math.hypot(p.x - 3.3, p.y - 1.0), 0.2)


if __name__ == "__main__":
    rospy.init_node("dispatcher_agent_lost_stack_test")
    rostest.rosrun("nimblenav", "dispatcher_agent_lost_stack", AgentLostOnStack)
