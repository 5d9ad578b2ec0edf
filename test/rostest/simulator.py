#!/usr/bin/env python3
"""The simulator's per-robot interface, driven through ROS with fake_localization on top.

World (maps/test/corridor.yaml): free space x in [0.40, 6.20], y in [0.40, 3.20] (unknown border
and walls around it). turtle_0 starts at (1.0, 2.0) facing +x, turtle_1 at (1.6, 2.0) facing
-x: they look at each other from 0.6 m apart.
"""
from __future__ import annotations

import math
import unittest
from typing import Tuple

import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import PoseWithCovarianceStamped, Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, LaserScan
from std_msgs.msg import UInt32
from std_srvs.srv import Empty

from nimblenav.localization import pose_2d, transform
from nimblenav.ros.msg_conv import quaternion_to_yaw as yaw_of
from nimblenav.ros.msg_conv import set_pose2d

R = 0.105  # Burger radius
SCAN_X = -0.032
START = {"turtle_0": (1.0, 2.0, 0.0), "turtle_1": (1.6, 2.0, math.pi)}


def angle_diff(a: float, b: float) -> float:
    return (a - b + math.pi) % (2 * math.pi) - math.pi


class SimulatorCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        cls.buffer = tf2_ros.Buffer()
        cls.listener = tf2_ros.TransformListener(cls.buffer)
        cls.cmd = {ns: rospy.Publisher(f"/{ns}/cmd_vel", Twist, queue_size=1) for ns in START}
        cls.initial = rospy.Publisher("/turtle_0/initialpose", PoseWithCovarianceStamped, queue_size=1,
                                      latch=True)
        rospy.wait_for_message("/clock", Clock, timeout=20)

    # -- helpers ---------------------------------------------------------------------------

    def tf_pose(self, child: str, timeout: float = 10.0) -> Tuple[float, float, float]:
        t = self.buffer.lookup_transform("map", child, rospy.Time(0), rospy.Duration(timeout))
        tr, q = t.transform.translation, t.transform.rotation
        return pose_2d(transform((tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)))

    def msg(self, topic: str, kind, timeout: float = 10.0):
        return rospy.wait_for_message(topic, kind, timeout=timeout)

    def gt(self, ns: str) -> Tuple[float, float, float]:
        p = self.msg(f"/{ns}/base_pose_ground_truth", Odometry).pose.pose
        return p.position.x, p.position.y, yaw_of(p.orientation)

    def drive(self, ns: str, v: float, w: float, seconds: float) -> None:
        """Publish (v, w) at 10 Hz for ``seconds`` of simulated time, then stop publishing."""
        twist = Twist()
        twist.linear.x, twist.angular.z = v, w
        end = rospy.Time.now() + rospy.Duration(seconds)
        rate = rospy.Rate(10)
        while rospy.Time.now() < end and not rospy.is_shutdown():
            self.cmd[ns].publish(twist)
            rate.sleep()

    def assert_pose(self, got, want, tol: float = 1e-3) -> None:
        self.assertAlmostEqual(got[0], want[0], delta=tol, msg=f"{got} vs {want}")
        self.assertAlmostEqual(got[1], want[1], delta=tol, msg=f"{got} vs {want}")
        self.assertAlmostEqual(angle_diff(got[2], want[2]), 0.0, delta=tol, msg=f"{got} vs {want}")

    # -- phases, run in name order ---------------------------------------------------------

    def test_1_frames_messages_and_scan_geometry(self) -> None:
        for ns, start in START.items():
            self.assert_pose(self.tf_pose(f"{ns}/base_footprint", 20.0), start)
            # The whole chain exists: map -> odom -> base_footprint -> base_link -> base_scan.
            t = self.buffer.lookup_transform("map", f"{ns}/base_scan", rospy.Time(0), rospy.Duration(5))
            c, s = math.cos(start[2]), math.sin(start[2])
            self.assertAlmostEqual(t.transform.translation.x, start[0] + c * SCAN_X, delta=1e-3)
            self.assertAlmostEqual(t.transform.translation.y, start[1] + s * SCAN_X, delta=1e-3)
            self.assertAlmostEqual(t.transform.translation.z, 0.182, delta=1e-6)
            odom = self.msg(f"/{ns}/odom", Odometry)
            self.assertEqual((odom.header.frame_id, odom.child_frame_id), (f"{ns}/odom", f"{ns}/base_footprint"))
            self.assertAlmostEqual(odom.pose.pose.position.x, 0.0, delta=1e-9)
            gt = self.msg(f"/{ns}/base_pose_ground_truth", Odometry)
            self.assertEqual(gt.header.frame_id, "map")
            self.assertAlmostEqual(gt.pose.pose.position.x, start[0], delta=1e-9)
            js = self.msg(f"/{ns}/joint_states", JointState)
            self.assertEqual(js.name, [f"{ns}/wheel_left_joint", f"{ns}/wheel_right_joint"])
            self.assertEqual(self.msg(f"/{ns}/collisions", UInt32).data, 0)
            amcl = self.msg(f"/{ns}/amcl_pose", PoseWithCovarianceStamped)
            self.assertEqual(amcl.header.frame_id, "map")
            self.assertAlmostEqual(amcl.pose.pose.position.x, start[0], delta=1e-6)
        scan = self.msg("/turtle_0/scan", LaserScan)
        self.assertEqual(scan.header.frame_id, "turtle_0/base_scan")
        self.assertEqual(len(scan.ranges), 360)
        self.assertAlmostEqual(scan.angle_min, 0.0)
        self.assertAlmostEqual(scan.angle_increment, 2 * math.pi / 360, places=6)
        self.assertAlmostEqual(scan.range_min, 0.12, places=6)
        self.assertAlmostEqual(scan.range_max, 3.5, places=6)
        scanner_x = 1.0 + SCAN_X
        self.assertAlmostEqual(scan.ranges[0], 1.6 - R - scanner_x, delta=1e-4)  # turtle_1's disc
        self.assertAlmostEqual(scan.ranges[90], 3.2 - 2.0, delta=1e-4)  # top wall
        self.assertAlmostEqual(scan.ranges[180], scanner_x - 0.4, delta=1e-4)  # left wall
        self.assertAlmostEqual(scan.ranges[270], 2.0 - 0.4, delta=1e-4)  # bottom wall
        other = self.msg("/turtle_1/scan", LaserScan)
        self.assertAlmostEqual(other.ranges[0], (1.6 - SCAN_X) - (1.0 + R), delta=1e-4)

    def test_1b_other_rates(self) -> None:
        """Ground truth and joint states at 30 Hz, /clock at the 30 Hz step, in simulated time."""
        counts = {"gt": 0, "js": 0, "clock": 0}

        def counter(key):
            def cb(_msg):
                counts[key] += 1
            return cb

        subs = [rospy.Subscriber("/turtle_0/base_pose_ground_truth", Odometry, counter("gt")),
                rospy.Subscriber("/turtle_1/joint_states", JointState, counter("js")),
                rospy.Subscriber("/clock", Clock, counter("clock"))]
        rospy.sleep(1.0)  # connections up
        for key in counts:
            counts[key] = 0
        rospy.sleep(3.0)
        for sub in subs:
            sub.unregister()
        for key, n in counts.items():
            self.assertGreater(n, 0.9 * 90, f"{key}: {n} messages in 3 s")
            self.assertLess(n, 1.1 * 90, f"{key}: {n} messages in 3 s")

    def test_2_robots_cannot_drive_through_each_other(self) -> None:
        self.drive("turtle_1", 0.2, 0.0, 3.0)  # 0.39 m to contact, then pushing
        rospy.sleep(0.5)
        x1 = self.gt("turtle_1")[0]
        self.assertGreaterEqual(x1 - 1.0, 2 * R - 1e-6)
        self.assertLess(x1 - 1.0, 2 * R + 0.02)
        self.assertEqual(self.msg("/turtle_1/collisions", UInt32).data, 1)
        self.assertEqual(self.msg("/turtle_0/collisions", UInt32).data, 0)
        self.assert_pose(self.gt("turtle_0"), START["turtle_0"], 1e-9)

    def test_3_driving_odometry_tf_and_watchdog(self) -> None:
        self.drive("turtle_0", -0.2, 0.0, 1.5)
        rospy.sleep(0.5)  # the watchdog (0.2 s) has stopped it
        gt = self.gt("turtle_0")
        travelled = START["turtle_0"][0] - gt[0]
        self.assertGreater(travelled, 0.25)
        self.assertLess(travelled, 0.40)
        odom = self.msg("/turtle_0/odom", Odometry)
        # odom_error 0.05: the odometry has drifted by a constant scale within 5 %, not more.
        self.assertNotAlmostEqual(odom.pose.pose.position.x, -travelled, delta=1e-6)
        self.assertLess(abs(odom.pose.pose.position.x + travelled), 0.05 * travelled + 1e-9)
        self.assertEqual(odom.twist.twist.linear.x, 0.0)
        rospy.sleep(0.5)
        self.assert_pose(self.gt("turtle_0"), gt, 1e-9)  # still stopped
        # fake_localization's map -> odom absorbs the drift: map -> base is the ground truth.
        self.assert_pose(self.tf_pose("turtle_0/base_footprint"), gt, 1e-3)
        js = self.msg("/turtle_0/joint_states", JointState)
        self.assertAlmostEqual(js.position[0], -travelled / 0.033, delta=1e-3)
        self.assertAlmostEqual(js.position[1], -travelled / 0.033, delta=1e-3)

    def test_4_initialpose_moves_map_to_odom_of_that_robot_only(self) -> None:
        gt0, gt1 = self.gt("turtle_0"), self.gt("turtle_1")
        self.assert_pose(self.tf_pose("turtle_1/base_footprint"), gt1)
        before1 = self.buffer.lookup_transform("map", "turtle_1/odom", rospy.Time(0))
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = "map"
        msg.header.stamp = rospy.Time.now()
        set_pose2d(msg.pose.pose, 3.0, 1.0, 1.0)
        self.initial.publish(msg)
        deadline = rospy.Time.now() + rospy.Duration(5.0)
        got = None
        while rospy.Time.now() < deadline:
            got = self.tf_pose("turtle_0/base_footprint")
            if abs(got[0] - 3.0) < 1e-3 and abs(got[1] - 1.0) < 1e-3:
                break
            rospy.sleep(0.1)
        self.assert_pose(got, (3.0, 1.0, 1.0))
        amcl = self.msg("/turtle_0/amcl_pose", PoseWithCovarianceStamped)
        self.assertAlmostEqual(amcl.pose.pose.position.x, 3.0, delta=1e-6)
        self.assert_pose(self.gt("turtle_0"), gt0, 1e-9)  # the robot itself did not move
        after1 = self.buffer.lookup_transform("map", "turtle_1/odom", rospy.Time(0))
        self.assertAlmostEqual(after1.transform.translation.x, before1.transform.translation.x, delta=1e-9)
        self.assertAlmostEqual(after1.transform.translation.y, before1.transform.translation.y, delta=1e-9)
        self.assert_pose(self.tf_pose("turtle_1/base_footprint"), gt1)


    def test_5_reset_positions_puts_every_robot_back(self) -> None:
        rospy.wait_for_service("/reset_positions", timeout=5)
        rospy.ServiceProxy("/reset_positions", Empty)()
        rospy.sleep(0.3)
        for ns, start in START.items():
            self.assert_pose(self.gt(ns), start, 1e-9)
            odom = self.msg(f"/{ns}/odom", Odometry).pose.pose.position
            self.assertAlmostEqual(math.hypot(odom.x, odom.y), 0.0, delta=1e-9)


if __name__ == "__main__":
    rospy.init_node("simulator_check")
    rostest.rosrun("nimblenav", "simulator_check", SimulatorCheck)
