#!/usr/bin/env python3
"""Suite 1: two robots on the stand-in stack each reach their own goals, within goal tolerance."""
from __future__ import annotations

import math
import unittest

import rospy
import rostest
from dispatcher_common import goals_by_id, run_dispatcher
from nav_msgs.msg import Odometry

from nimblenav.ros.msg_conv import quaternion_to_yaw as yaw_of

MISSION = {
    "name": "own_goals", "goal_timeout_s": 60.0,
    "waypoints": {"turtle_0": [{"id": "t0_a", "x": 1.8, "y": 1.0, "yaw": 0.0},
                               {"id": "t0_b", "x": 2.2, "y": 1.5, "yaw": 1.5708}],
                  "turtle_1": [{"id": "t1_a", "x": 2.7, "y": 2.5, "yaw": 3.1416}]},
}


class OwnGoals(unittest.TestCase):
    def test_each_robot_reaches_its_goals(self):
        code, log, summary = run_dispatcher(MISSION, {"agents": ["turtle_0", "turtle_1"], "server_wait_s": 40.0,
                                                      "map_wait_s": 30.0}, timeout_s=100.0)
        self.assertIsNotNone(summary, log)
        self.assertEqual(code, 0, log)
        goals = goals_by_id(summary)
        for gid, agent in (("t0_a", "turtle_0"), ("t0_b", "turtle_0"), ("t1_a", "turtle_1")):
            self.assertEqual(goals[gid]["result"], "SUCCEEDED", goals[gid])
            self.assertEqual(goals[gid]["agent"], agent)
            self.assertGreater(goals[gid]["planned_path_m"], 0.0)
        # Final poses (ground truth from the simulator) within the local planner's tolerances.
        for agent, gid in (("turtle_0", "t0_b"), ("turtle_1", "t1_a")):
            base = f"/{agent}/move_base_node/TrajectoryPlannerROS/"
            xy_tol = rospy.get_param(base + "xy_goal_tolerance", 0.10)
            yaw_tol = rospy.get_param(base + "yaw_goal_tolerance", 0.05)
            odom = rospy.wait_for_message(f"/{agent}/base_pose_ground_truth", Odometry, timeout=10.0)
            p = odom.pose.pose
            goal = goals[gid]
            dist = math.hypot(p.position.x - goal["x"], p.position.y - goal["y"])
            dyaw = abs(math.atan2(math.sin(yaw_of(p.orientation) - goal["yaw"]),
                                  math.cos(yaw_of(p.orientation) - goal["yaw"])))
            # A small margin for the stop after "Goal reached." (the robot decelerates).
            self.assertLess(dist, xy_tol + 0.03, f"{agent} ended {dist:.3f} m from {gid}")
            self.assertLess(dyaw, yaw_tol + 0.05, f"{agent} ended {dyaw:.3f} rad off {gid}'s yaw")


if __name__ == "__main__":
    rospy.init_node("dispatcher_own_goals_test")
    rostest.rosrun("nimblenav", "dispatcher_own_goals", OwnGoals)
