#!/usr/bin/env python3
"""Suite 5: a bad mission file is refused with a clear message and no robot moves."""
from __future__ import annotations

import unittest

import numpy as np
import rospy
import rostest
from dispatcher_common import run_dispatcher
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import Int32

from nimblenav.ros.msg_conv import grid_to_msg

BAD = """
name: bad
waypoints:
  turtle_0:
    - {id: ok, x: 2.0, y: 2.0}
    - {id: no_y, x: 3.0}
  turtle_7:
    - {x: 1.0, y: 1.0}
pool:
  - {id: nan_x, x: .nan, y: 1.0}
  - {id: outside, x: 25.0, y: 3.0}
"""
GOOD = {"name": "good", "waypoints": {"turtle_0": [{"id": "a", "x": 1.5, "y": 1.0}]}}


def map_msg() -> OccupancyGrid:
    return grid_to_msg(np.zeros((100, 100), np.int8), 0.1, (0.0, 0.0), "map", rospy.Time())


class Refused(unittest.TestCase):
    def setUp(self):
        self.map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)
        self.map_pub.publish(map_msg())

    def goals_received(self, ns: str) -> int:
        return rospy.wait_for_message(f"/{ns}/goals_received", Int32, timeout=10.0).data

    def test_bad_mission_refused_and_nothing_moves(self):
        before = {ns: self.goals_received(ns) for ns in ("turtle_0", "turtle_1")}
        params = {"agents": ["turtle_0", "turtle_1"], "server_wait_s": 20.0, "map_wait_s": 10.0}
        code, log, summary = run_dispatcher(BAD, params, timeout_s=40.0)
        self.assertEqual(code, 2, log)
        for needle in ("waypoints.turtle_7: unknown agent 'turtle_7'",
                       "waypoints.turtle_0[1] (id 'no_y'): y is missing",
                       "pool[0] (id 'nan_x'): x must be finite",
                       "pool[1] (id 'outside'): (25, 3) is off the map"):
            self.assertIn(needle, log)
        self.assertTrue(summary["refused"])
        self.assertEqual(len(summary["problems"]), 4, summary["problems"])
        for ns in ("turtle_0", "turtle_1"):
            self.assertEqual(self.goals_received(ns), before[ns], f"{ns} was sent a goal")
        if before == {"turtle_0": 0, "turtle_1": 0}:  # this test ran first: the robots are where they began
            for ns, start in (("turtle_0", 1.0), ("turtle_1", 2.0)):
                pose = rospy.wait_for_message(f"/{ns}/fake_pose", PoseStamped, timeout=5.0)
                self.assertEqual((pose.pose.position.x, pose.pose.position.y), (start, 1.0))

    def test_same_stack_runs_a_good_mission(self):
        # The fixture is sound: a good mission on it does move a robot (so the check above can fail).
        code, log, summary = run_dispatcher(GOOD, {"agents": ["turtle_0", "turtle_1"], "server_wait_s": 20.0},
                                            timeout_s=40.0, name="good_dispatcher")
        self.assertEqual(code, 0, log)
        self.assertEqual(summary["goals_succeeded"], 1)
        self.assertGreaterEqual(self.goals_received("turtle_0"), 1)

    def test_mission_from_parameters(self):
        # ~mission_yaml as a structure (rosparam) and as YAML text; the bad one is refused too.
        params = {"agents": ["turtle_0", "turtle_1"], "server_wait_s": 20.0, "mission_yaml": GOOD}
        code, log, summary = run_dispatcher(None, params, timeout_s=40.0, name="param_dispatcher")
        self.assertEqual(code, 0, log)
        self.assertEqual(summary["source"], "~mission_yaml")
        params["mission_yaml"] = "pool:\n  - {id: far, x: 1.0, y: 99.0}\n"
        code, log, summary = run_dispatcher(None, params, timeout_s=40.0, name="param_dispatcher2")
        self.assertEqual(code, 2, log)
        self.assertIn("pool[0] (id 'far'): (1, 99) is off the map", log)


if __name__ == "__main__":
    rospy.init_node("dispatcher_refused_test")
    rostest.rosrun("nimblenav", "dispatcher_refused", Refused)
