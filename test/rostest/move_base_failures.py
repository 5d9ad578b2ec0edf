#!/usr/bin/env python3
"""move_base stand-in: no plan (wall, off map, unknown) and oscillation end ABORTED with the real texts.

Parameters (move_base_failures.test): planner_patience 1 s, oscillation_timeout 1.5 s with
oscillation_distance 5 m, recovery_behaviors [conservative_reset, rotate_recovery].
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
NO_PLAN = "Failed to find a valid plan. Even after executing recovery behaviors."
OSCILLATING = "Robot is oscillating. Even after executing recovery behaviors."


class Failures(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        cls.client = client(NS, 60.0)
        cls.recoveries = []
        rospy.Subscriber(f"/{NS}/move_base/recovery_status", RecoveryStatus, cls.recoveries.append)

    def _expect(self, goal, state: int, text: str, limit: float = 40.0) -> float:
        t0 = rospy.get_time()
        self.client.send_goal(goal)
        self.assertTrue(self.client.wait_for_result(rospy.Duration(limit)), "no result")
        self.assertEqual(self.client.get_state(), state, self.client.get_goal_status_text())
        self.assertEqual(self.client.get_goal_status_text(), text)
        return rospy.get_time() - t0

    def _no_plan(self, x: float, y: float) -> None:
        del self.recoveries[:]
        took = self._expect(make_goal(x, y), GoalStatus.ABORTED, NO_PLAN)
        # patience before each recovery and after the last one: at least 3 x planner_patience
        self.assertGreater(took, 3 * 1.0)
        self.assertEqual([r.recovery_behavior_name for r in self.recoveries],
                         ["conservative_reset", "rotate_recovery"])
        self.assertEqual([r.current_recovery_number for r in self.recoveries], [0, 1])
        self.assertTrue(all(r.total_number_of_recoveries == 2 for r in self.recoveries))

    def test_1_goal_in_a_wall(self) -> None:
        self._no_plan(3.25, 1.0)

    def test_2_goal_off_the_map(self) -> None:
        self._no_plan(20.0, 20.0)

    def test_3_goal_in_unknown_space(self) -> None:
        self._no_plan(0.1, 0.1)

    def test_4_oscillation(self) -> None:
        del self.recoveries[:]
        self._expect(make_goal(5.5, 1.0), GoalStatus.ABORTED, OSCILLATING)
        self.assertEqual(len(self.recoveries), 2)
        self.assertEqual(collisions(NS), 0)


if __name__ == "__main__":
    rospy.init_node("move_base_failures_test")
    rostest.rosrun("nimblenav", "move_base_failures", Failures)
