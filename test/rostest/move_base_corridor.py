#!/usr/bin/env python3
"""move_base stand-in, corridor map: reach a goal through the gap; make_plan; goal relay; preemption.

Map (maps/test/corridor.yaml): free x in [0.40, 6.20], y in [0.40, 3.20], a middle wall at
x ~ 3.2-3.3 open for y ~ 2.3-3.0. turtle_0 starts at (1.0, 1.0) facing +x.
"""
from __future__ import annotations

import math
import os
import sys
import unittest

import rospy
import rostest
from actionlib_msgs.msg import GoalStatus, GoalStatusArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan, GetPlanRequest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from move_base_common import angle_diff, client, collisions, ground_truth, make_goal  # noqa: E402

NS = "turtle_0"
GOAL = (5.5, 1.0, math.pi / 2)


class Corridor(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        cls.client = client(NS, 60.0)

    def _plan(self, gx: float, gy: float, tolerance: float = 0.0) -> Path:
        rospy.wait_for_service(f"/{NS}/move_base_node/make_plan", 10.0)
        srv = rospy.ServiceProxy(f"/{NS}/move_base_node/make_plan", GetPlan)
        req = GetPlanRequest()
        req.goal = make_goal(gx, gy).target_pose
        req.tolerance = tolerance
        return srv(req).plan

    def test_1_make_plan(self) -> None:
        plan = self._plan(*GOAL[:2])
        self.assertGreater(len(plan.poses), 20)
        xs = [p.pose.position.x for p in plan.poses]
        ys = [p.pose.position.y for p in plan.poses]
        self.assertAlmostEqual(xs[-1], GOAL[0], delta=0.01)
        self.assertAlmostEqual(ys[-1], GOAL[1], delta=0.01)
        # it crosses the middle wall through the gap, never through the wall
        crossing = [y for x, y in zip(xs, ys) if 3.1 < x < 3.4]
        self.assertTrue(crossing)
        self.assertTrue(all(2.2 < y < 3.1 for y in crossing), crossing)
        length = sum(math.hypot(xs[i + 1] - xs[i], ys[i + 1] - ys[i]) for i in range(len(xs) - 1))
        self.assertGreater(length, math.hypot(4.5, 0.0))
        # a goal inside the middle wall has no exact plan; with tolerance the nearest free goal is used
        self.assertEqual(len(self._plan(3.25, 1.0).poses), 0)
        tol = self._plan(3.25, 1.0, tolerance=0.6).poses
        self.assertGreater(len(tol), 0)
        self.assertAlmostEqual(tol[-1].pose.position.x, 3.25, delta=1e-6)  # the unreachable goal is appended

    def test_2_invalid_quaternion(self) -> None:
        self.client.send_goal(make_goal(2.0, 1.0, quaternion=(0.0, 0.0, 0.0, 0.0)))
        self.assertTrue(self.client.wait_for_result(rospy.Duration(10.0)))
        self.assertEqual(self.client.get_state(), GoalStatus.ABORTED)
        self.assertEqual(self.client.get_goal_status_text(),
                         "Aborting on goal because it was sent with an invalid quaternion")

    def test_3_preempt(self) -> None:
        self.client.send_goal(make_goal(2.0, 2.0))
        rospy.sleep(1.0)
        self.client.cancel_goal()
        self.assertTrue(self.client.wait_for_result(rospy.Duration(10.0)))
        self.assertEqual(self.client.get_state(), GoalStatus.PREEMPTED)
        # a new goal replaces an active one: the first ends PREEMPTED with actionlib's text
        first = client(NS)
        first.send_goal(make_goal(2.0, 2.0))
        rospy.sleep(1.0)
        self.client.send_goal(make_goal(1.5, 1.5))
        self.assertTrue(first.wait_for_result(rospy.Duration(10.0)))
        self.assertEqual(first.get_state(), GoalStatus.PREEMPTED)
        self.assertEqual(first.get_goal_status_text(),
                         "This goal was canceled because another goal was received by the simple action server")
        self.client.cancel_goal()
        self.client.wait_for_result(rospy.Duration(10.0))

    def test_4_simple_goal_relay(self) -> None:
        pub = rospy.Publisher(f"/{NS}/move_base_simple/goal", PoseStamped, queue_size=1, latch=True)
        goal = make_goal(1.2, 1.2).target_pose
        pub.publish(goal)
        deadline = rospy.get_time() + 10.0
        active = False
        while rospy.get_time() < deadline and not active:
            status = rospy.wait_for_message(f"/{NS}/move_base/status", GoalStatusArray, timeout=5.0)
            active = any(s.status == GoalStatus.ACTIVE for s in status.status_list)
        self.assertTrue(active, "the relayed goal never became ACTIVE")
        self.client.cancel_all_goals()
        rospy.sleep(1.0)

    def test_5_reach_goal_through_corridor(self) -> None:
        plans = []
        sub = rospy.Subscriber(f"/{NS}/move_base_node/NavfnROS/plan", Path, plans.append)
        t0 = rospy.get_time()
        self.client.send_goal(make_goal(*GOAL))
        self.assertTrue(self.client.wait_for_result(rospy.Duration(90.0)), "no result in 90 s (sim time)")
        sub.unregister()
        self.assertEqual(self.client.get_state(), GoalStatus.SUCCEEDED, self.client.get_goal_status_text())
        self.assertEqual(self.client.get_goal_status_text(), "Goal reached.")
        x, y, yaw = ground_truth(NS)
        # TrajectoryPlannerROS tolerances from config/base_local_planner_params.yaml (+ margin for drift)
        self.assertLess(math.hypot(x - GOAL[0], y - GOAL[1]), 0.10 + 0.05)
        self.assertLess(abs(angle_diff(yaw, GOAL[2])), 0.17 + 0.05)
        self.assertEqual(collisions(NS), 0)
        self.assertTrue(plans, "no plan published on ~NavfnROS/plan")
        rospy.loginfo("corridor goal reached in %.1f s (sim)", rospy.get_time() - t0)


if __name__ == "__main__":
    rospy.init_node("move_base_corridor_test")
    rostest.rosrun("nimblenav", "move_base_corridor", Corridor)
