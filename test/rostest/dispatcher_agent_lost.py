#!/usr/bin/env python3
"""Suite 4: a robot's move_base is killed mid-mission and its goal is finished by another robot."""
from __future__ import annotations

import math
import unittest

import rospy
import rostest
from dispatcher_common import goals_by_id, run_dispatcher
from geometry_msgs.msg import PoseStamped

MISSION = {
    "name": "agent_lost", "goal_timeout_s": 30.0,
    "waypoints": {"turtle_0": [{"id": "far", "x": 0.0, "y": 6.0}],
                  "turtle_1": [{"id": "near", "x": 4.0, "y": 1.0}]},
}


class AgentLost(unittest.TestCase):
    def test_dead_agent_dropped_and_goal_finished_by_other(self):
        code, log, summary = run_dispatcher(MISSION, {"agents": ["turtle_0", "turtle_1"], "check_map": False,
                                                      "server_wait_s": 20.0, "server_lost_s": 1.5},
                                            timeout_s=50.0)
        self.assertIsNotNone(summary, log)
        self.assertEqual(code, 0, "every goal was reached, so the mission succeeded\n" + log)
        self.assertEqual(summary["dropped_agents"], ["turtle_0"], log)
        goals = goals_by_id(summary)
        far = goals["far"]
        self.assertEqual(far["result"], "SUCCEEDED")
        self.assertEqual(far["agent"], "turtle_1")
        self.assertEqual([h["agent"] for h in far["history"]], ["turtle_0", "turtle_1"])
        self.assertEqual(far["history"][0]["outcome"], "AGENT_LOST")
        self.assertEqual(goals["near"]["agent"], "turtle_1")
        self.assertIn("gone", summary["agents"]["turtle_0"]["reason"])
        # turtle_1 really drove there: its pose is the far goal.
        pose = rospy.wait_for_message("/turtle_1/fake_pose", PoseStamped, timeout=5.0)
        self.assertLess(math.hypot(pose.pose.position.x - 0.0, pose.pose.position.y - 6.0), 0.05)


if __name__ == "__main__":
    rospy.init_node("dispatcher_agent_lost_test")
    rostest.rosrun("nimblenav", "dispatcher_agent_lost", AgentLost)
