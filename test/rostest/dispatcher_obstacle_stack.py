#!/usr/bin/env python3
"""Suite 3 on the stand-in stack: move_base aborts a goal inside a wall, with its reason; the rest completes."""
from __future__ import annotations

import unittest

import rospy
import rostest
from dispatcher_common import goals_by_id, run_dispatcher

MISSION = {
    "name": "wall_goal", "goal_timeout_s": 90.0, "max_attempts": 1, "max_agents_per_goal": 1,
    # x = 4.25 is inside the room map's right wall (cells 84-85 of the grid are lethal).
    "waypoints": {"turtle_0": [{"id": "in_wall", "x": 4.25, "y": 1.5}]},
    "pool": [{"id": "a", "x": 1.8, "y": 1.0}, {"id": "b", "x": 2.7, "y": 2.5, "yaw": 3.1416}],
}


class ObstacleOnStack(unittest.TestCase):
    def test_wall_goal_aborted_by_move_base_rest_completes(self):
        code, log, summary = run_dispatcher(MISSION, {"agents": ["turtle_0", "turtle_1"], "server_wait_s": 40.0,
                                                      "map_wait_s": 30.0}, timeout_s=130.0)
        self.assertIsNotNone(summary, log)
        self.assertEqual(code, 1, log)
        goals = goals_by_id(summary)
        wall = goals["in_wall"]
        self.assertEqual(wall["result"], "ABORTED", wall)
        self.assertTrue(wall["text"], "move_base gave no reason")
        self.assertIn("plan", wall["text"].lower(), wall)
        self.assertEqual(wall["attempts"], 1)
        for gid in ("a", "b"):
            self.assertEqual(goals[gid]["result"], "SUCCEEDED", goals[gid])


if __name__ == "__main__":
    rospy.init_node("dispatcher_obstacle_stack_test")
    rostest.rosrun("nimblenav", "dispatcher_obstacle_stack", ObstacleOnStack)
