#!/usr/bin/env python3
"""rostest node for multi_turtle.test: two robots on the stand-in stack, as a client sees them.

/map is served; each robot's tf chain map -> turtle_i/odom -> turtle_i/base_footprint ->
turtle_i/base_link -> turtle_i/base_scan exists with exactly those parents; each
turtle_i/move_base action server is up; ``set_initial_pose`` (the shell's 2D Pose Estimate)
moves turtle_0's estimate (amcl_pose and map -> odom) to the pose and leaves turtle_1's alone.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
import time
import unittest

import actionlib
import rospkg
import rospy
import rostest
import tf2_ros
import yaml
from geometry_msgs.msg import PoseWithCovarianceStamped
from move_base_msgs.msg import MoveBaseAction
from nav_msgs.msg import OccupancyGrid

from nimblenav.ros.msg_conv import quaternion_to_yaw as yaw_of

PKG = "nimblenav"
ROBOTS = ("turtle_0", "turtle_1")
CHAIN = ("map", "{ns}/odom", "{ns}/base_footprint", "{ns}/base_link", "{ns}/base_scan")


class MultiTurtle(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("multi_turtle_test")
        cls.buffer = tf2_ros.Buffer()
        cls.listener = tf2_ros.TransformListener(cls.buffer)
        cls.estimates = {}
        for ns in ROBOTS:
            rospy.Subscriber(f"/{ns}/amcl_pose", PoseWithCovarianceStamped, cls._on_pose, callback_args=ns)

    @classmethod
    def _on_pose(cls, msg: PoseWithCovarianceStamped, ns: str) -> None:
        cls.estimates[ns] = msg

    def wait_for(self, condition, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not rospy.is_shutdown():
            if condition():
                return
            time.sleep(0.05)
        self.fail(f"timed out after {timeout:.0f} s waiting for {what}")

    def map_to_odom(self, ns: str):
        t = self.buffer.lookup_transform("map", f"{ns}/odom", rospy.Time(0), rospy.Duration(5.0)).transform
        return t.translation.x, t.translation.y, yaw_of(t.rotation)

    def test_1_map_served(self) -> None:
        grid = rospy.wait_for_message("/map", OccupancyGrid, timeout=30.0)
        self.assertEqual(grid.header.frame_id, "map")
        self.assertEqual((grid.info.width, grid.info.height), (92, 72))  # maps/test/room
        self.assertAlmostEqual(grid.info.resolution, 0.05, places=6)

    def test_2_tf_chains(self) -> None:
        for ns in ROBOTS:
            frames = [f.format(ns=ns) for f in CHAIN]
            self.wait_for(lambda frames=frames: self.buffer.can_transform(frames[0], frames[-1], rospy.Time(0)),
                          30.0, f"tf {frames[0]} -> {frames[-1]}")
        tree = yaml.safe_load(self.buffer.all_frames_as_yaml()) or {}
        for ns in ROBOTS:
            frames = [f.format(ns=ns) for f in CHAIN]
            for parent, child in zip(frames, frames[1:]):
                self.assertIn(child, tree, f"{child} is not in tf")
                self.assertEqual(tree[child]["parent"], parent, f"parent of {child}")

    def test_3_move_base_actions(self) -> None:
        for ns in ROBOTS:
            client = actionlib.SimpleActionClient(f"/{ns}/move_base", MoveBaseAction)
            self.assertTrue(client.wait_for_server(rospy.Duration(40.0)), f"/{ns}/move_base action server")

    def test_4_initial_pose_moves_that_robot_only(self) -> None:
        self.wait_for(lambda: all(ns in self.estimates for ns in ROBOTS), 30.0, "amcl_pose of both robots")
        self.wait_for(lambda: all(self.buffer.can_transform("map", f"{ns}/odom", rospy.Time(0)) for ns in ROBOTS),
                      30.0, "map -> odom for both robots")
        before = {ns: self.estimates[ns].pose.pose for ns in ROBOTS}
        other_tf = self.map_to_odom("turtle_1")
        target = (before["turtle_0"].position.x + 0.6, before["turtle_0"].position.y + 0.4, 1.2)

        script = os.path.join(rospkg.RosPack().get_path(PKG), "scripts", "set_initial_pose")
        done = subprocess.run([sys.executable, script, "turtle_0", *map(str, target), "--confirm",
                               "--timeout", "20"], timeout=40, check=False,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.assertEqual(done.returncode, 0, done.stdout)

        est = self.estimates["turtle_0"].pose.pose
        self.assertAlmostEqual(est.position.x, target[0], delta=0.03)
        self.assertAlmostEqual(est.position.y, target[1], delta=0.03)
        self.assertAlmostEqual(yaw_of(est.orientation), target[2], delta=0.03)
        # map -> turtle_0/odom now places the robot at the given pose: compose with odom -> base.
        self.wait_for(lambda: self._base_in_map("turtle_0", target), 10.0, "map -> turtle_0 at the new pose")

        time.sleep(1.0)  # let any wrong cross-talk arrive
        other = self.estimates["turtle_1"].pose.pose
        self.assertAlmostEqual(other.position.x, before["turtle_1"].position.x, delta=0.01)
        self.assertAlmostEqual(other.position.y, before["turtle_1"].position.y, delta=0.01)
        after_tf = self.map_to_odom("turtle_1")
        for a, b in zip(other_tf, after_tf):
            self.assertAlmostEqual(a, b, delta=0.01)

    def _base_in_map(self, ns: str, target) -> bool:
        try:
            t = self.buffer.lookup_transform("map", f"{ns}/base_footprint", rospy.Time(0)).transform
        except tf2_ros.TransformException:
            return False
        return (math.hypot(t.translation.x - target[0], t.translation.y - target[1]) < 0.03
                and abs(math.remainder(yaw_of(t.rotation) - target[2], 2 * math.pi)) < 0.03)


if __name__ == "__main__":
    rostest.rosrun(PKG, "multi_turtle", MultiTurtle)
