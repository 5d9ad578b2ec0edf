#!/usr/bin/env python3
"""Suite 3: a goal inside an obstacle is reported ABORTED with its reason; the others complete."""
from __future__ import annotations

import json
import unittest

import rospy
import rostest
from dispatcher_common import goals_by_id, run_dispatcher
from std_msgs.msg import String

MISSION = {
    "name": "obstacle", "max_attempts": 1, "goal_timeout_s": 20.0,
    "pool": [{"id": "in_wall", "x": 3.0, "y": 3.0},
             {"id": "g0", "x": 1.0, "y": 1.0}, {"id": "g1", "x": 5.0, "y": 1.0},
             {"id": "g2", "x": 1.0, "y": 2.0}, {"id": "g3", "x": 5.0, "y": 2.0}],
}


class ObstacleGoal(unittest.TestCase):
    def test_obstacle_goal_aborted_rest_completes(self):
        progress = []
        sub = rospy.Subscriber("/goal_dispatcher/progress", String, lambda m: progress.append(json.loads(m.data)))
        code, log, summary = run_dispatcher(MISSION, {"agents": ["turtle_0", "turtle_1"], "check_map": False,
                                                      "server_wait_s": 20.0}, timeout_s=50.0)
        self.assertIsNotNone(summary, log)
        self.assertEqual(code, 1, "a mission with a failed goal must exit 1\n" + log)
        goals = goals_by_id(summary)
        wall = goals["in_wall"]
        self.assertEqual(wall["result"], "ABORTED", wall)
        self.assertIn("Failed to find a valid plan", wall["text"])
        # max_attempts 1: each of the two agents tried once before it was given up.
        self.assertEqual(sorted(h["agent"] for h in wall["history"]), ["turtle_0", "turtle_1"])
        for gid in ("g0", "g1", "g2", "g3"):
            self.assertEqual(goals[gid]["result"], "SUCCEEDED", goals[gid])
            self.assertEqual(goals[gid]["attempts"], 1)
        self.assertEqual(summary["goals_succeeded"], 4)
        self.assertIn("in_wall: ABORTED", log)
        # Progress went out on ~progress as it happened: sends, ends, the failure and the end.
        rospy.sleep(0.5)
        sub.unregister()
        kinds = [e["event"] for e in progress]
        for kind in ("sent", "attempt_end", "goal_failed", "mission_done", "progress"):
            self.assertIn(kind, kinds)
        failed = [e for e in progress if e["event"] == "goal_failed"]
        self.assertEqual([e["goal"] for e in failed], ["in_wall"])


if __name__ == "__main__":
    rospy.init_node("dispatcher_obstacle_test")
    rostest.rosrun("nimblenav", "dispatcher_obstacle", ObstacleGoal)
