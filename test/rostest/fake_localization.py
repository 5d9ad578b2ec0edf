#!/usr/bin/env python3
"""fake_localization against hand-made ground truth and odometry, for four robots.

The test node plays the simulator: for each robot it publishes odometry that has drifted from
the truth and ``base_pose_ground_truth`` with the same stamp. The odometry goes as tf
``odom -> base_footprint`` (turtle_0, turtle_1), on the robot's ``odom`` topic alone (turtle_2,
``~use_odom_topic``), or as both, with the topic naming the wrong frames (turtle_3,
``~use_odom_topic``: the node must fall back to tf).
Expected values are written out by hand from the real node's formulas (ros-interfaces.md §2).
"""
from __future__ import annotations

import math
import threading
import unittest
from typing import Tuple

import numpy as np
import rosgraph
import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import PoseArray, PoseWithCovarianceStamped, TransformStamped
from nav_msgs.msg import Odometry

from nimblenav.localization import invert, pose_2d, transform, transform_2d
from nimblenav.ros.msg_conv import set_pose2d, yaw_to_quaternion

# Ground truth G and odometry odom_T_base per robot (x, y, yaw).
TRUTH = {"turtle_0": (2.0, 1.0, 0.5), "turtle_1": (-1.0, 3.0, -2.0), "turtle_2": (0.5, -1.5, 1.5),
         "turtle_3": (3.0, 2.0, -0.7)}
ODOM = {"turtle_0": (0.3, -0.1, 0.2), "turtle_1": (1.0, 0.5, 1.0), "turtle_2": (-0.4, 0.2, -0.3),
        "turtle_3": (0.6, 0.1, 0.4)}
DELTAS = {"turtle_0": (0.5, -0.25, 0.3), "turtle_1": (0.0, 0.0, 0.0), "turtle_2": (0.0, 0.0, 0.0),
          "turtle_3": (0.0, 0.0, 0.0)}
TOLERANCE = {"turtle_0": 0.2, "turtle_1": 0.1, "turtle_2": 0.1, "turtle_3": 0.1}
#: How each robot's odometry is sent: tf, the odom topic, or both with the topic's frames wrong.
ODOM_VIA = {"turtle_0": "tf", "turtle_1": "tf", "turtle_2": "topic", "turtle_3": "both, topic wrong"}


def offset(dx: float, dy: float, dyaw: float) -> np.ndarray:
    # O = [Rz(-dyaw) | (-dx, -dy, 0)], written out rather than taken from the module under test.
    c, s = math.cos(-dyaw), math.sin(-dyaw)
    return np.array([[c, -s, 0, -dx], [s, c, 0, -dy], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def as_pose(T: TransformStamped) -> Tuple[float, float, float]:
    tr, q = T.transform.translation, T.transform.rotation
    return pose_2d(transform((tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)))


class FakeLocalizationCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        cls.buffer = tf2_ros.Buffer()
        cls.listener = tf2_ros.TransformListener(cls.buffer)
        cls.broadcaster = tf2_ros.TransformBroadcaster()
        cls.gt_pubs = {ns: rospy.Publisher(f"/{ns}/base_pose_ground_truth", Odometry, queue_size=10)
                       for ns in TRUTH}
        cls.odom_pubs = {ns: rospy.Publisher(f"/{ns}/odom", Odometry, queue_size=10) for ns in TRUTH}
        cls.published = {ns: set() for ns in TRUTH}  # ground-truth stamps sent
        cls.initialpose_pubs: list = []
        cls.stop = threading.Event()
        cls.thread = threading.Thread(target=cls.play, daemon=True)
        cls.thread.start()

    @classmethod
    def tearDownClass(cls) -> None:
        cls.stop.set()

    @classmethod
    def play(cls) -> None:
        """Publish odom tf, then ground truth, at 20 Hz with equal stamps (as a simulator does)."""
        while not cls.stop.is_set() and not rospy.is_shutdown():
            stamp = rospy.Time.now()
            for ns, truth in TRUTH.items():
                t = TransformStamped()
                t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, f"{ns}/odom", f"{ns}/base_footprint"
                x, y, yaw = ODOM[ns]
                t.transform.translation.x, t.transform.translation.y = x, y
                t.transform.rotation = yaw_to_quaternion(yaw)
                if ODOM_VIA[ns] != "topic":
                    cls.broadcaster.sendTransform(t)
                if ODOM_VIA[ns] != "tf":
                    odom = Odometry()
                    wrong = ODOM_VIA[ns] != "topic"
                    odom.header.stamp = stamp
                    odom.header.frame_id = "odom" if wrong else f"{ns}/odom"
                    odom.child_frame_id = "base_link" if wrong else f"{ns}/base_footprint"
                    set_pose2d(odom.pose.pose, x, y, yaw)
                    cls.odom_pubs[ns].publish(odom)
                gt = Odometry()
                gt.header.stamp, gt.header.frame_id = stamp, "/a/leading/slash/is/ignored"
                set_pose2d(gt.pose.pose, *truth)
                cls.published[ns].add(stamp)
                cls.gt_pubs[ns].publish(gt)
            rospy.sleep(0.05)

    def map_to_odom(self, ns: str, timeout: float = 10.0) -> TransformStamped:
        return self.buffer.lookup_transform("map", f"{ns}/odom", rospy.Time(0), rospy.Duration(timeout))

    def assert_pose(self, got, want, tol: float = 1e-6) -> None:
        self.assertAlmostEqual(got[0], want[0], delta=tol, msg=f"{got} vs {want}")
        self.assertAlmostEqual(got[1], want[1], delta=tol, msg=f"{got} vs {want}")
        dyaw = (got[2] - want[2] + math.pi) % (2 * math.pi) - math.pi
        self.assertAlmostEqual(dyaw, 0.0, delta=tol, msg=f"{got} vs {want}")

    def send_initialpose(self, ns: str, pose: Tuple[float, float, float]) -> rospy.Time:
        """Publish ``pose`` (map frame) on ``ns``'s initialpose, latched; the deadline to see it by."""
        pub = rospy.Publisher(f"/{ns}/initialpose", PoseWithCovarianceStamped, queue_size=1, latch=True)
        self.initialpose_pubs.append(pub)  # kept for the class's life: it is latched
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id, msg.header.stamp = "map", rospy.Time.now()
        set_pose2d(msg.pose.pose, *pose)
        pub.publish(msg)
        return rospy.Time.now() + rospy.Duration(5.0)

    def expected_estimate(self, ns: str) -> np.ndarray:
        return offset(*DELTAS[ns]) @ transform_2d(*TRUTH[ns])

    def test_1_map_to_odom_estimate_and_stamps(self) -> None:
        for ns in TRUTH:
            expected = self.expected_estimate(ns) @ invert(transform_2d(*ODOM[ns]))
            tf_msg = self.map_to_odom(ns)
            self.assert_pose(as_pose(tf_msg), pose_2d(expected))
            if ODOM_VIA[ns] == "topic":
                continue  # no odom -> base on /tf to chain with; the rest as for the others
            # map -> odom -> base composes to the estimate O.G.
            chain = self.buffer.lookup_transform("map", f"{ns}/base_footprint", rospy.Time(0), rospy.Duration(5))
            self.assert_pose(as_pose(chain), pose_2d(self.expected_estimate(ns)))
            # Stamped with a ground-truth stamp + transform_tolerance (future-dated); tf2's
            # Python lookup passes stamps through a double, hence the microsecond.
            lead = tf_msg.header.stamp.to_sec() - TOLERANCE[ns]
            self.assertLess(min(abs(lead - s.to_sec()) for s in self.published[ns]), 1e-6)
            amcl = rospy.wait_for_message(f"/{ns}/amcl_pose", PoseWithCovarianceStamped, timeout=10)
            self.assertIn(amcl.header.stamp, self.published[ns])  # the ground truth's own stamp
            self.assertEqual(amcl.header.frame_id, "map")
            p = amcl.pose.pose
            est = (p.position.x, p.position.y, math.atan2(2 * p.orientation.w * p.orientation.z,
                                                         1 - 2 * p.orientation.z ** 2))
            self.assert_pose(est, pose_2d(self.expected_estimate(ns)))
            self.assertEqual(list(amcl.pose.covariance), [0.0] * 36)
            cloud = rospy.wait_for_message(f"/{ns}/particlecloud", PoseArray, timeout=10)
            self.assertEqual(len(cloud.poses), 1)
            self.assertAlmostEqual(cloud.poses[0].position.x, p.position.x, delta=1e-6)

    def test_2_estimate_topics_are_latched(self) -> None:
        # A subscriber that comes after the last publication still gets the estimate at once.
        msg = rospy.wait_for_message("/turtle_1/amcl_pose", PoseWithCovarianceStamped, timeout=2)
        self.assertAlmostEqual(msg.pose.pose.position.x, TRUTH["turtle_1"][0], delta=1e-6)

    def test_3_initialpose_moves_only_that_robots_map_to_odom(self) -> None:
        before = {ns: as_pose(self.map_to_odom(ns)) for ns in TRUTH}
        P = (4.0, -2.0, 2.5)
        deadline = self.send_initialpose("turtle_0", P)
        got = None
        while rospy.Time.now() < deadline:
            got = as_pose(self.buffer.lookup_transform("map", "turtle_0/base_footprint", rospy.Time(0),
                                                       rospy.Duration(5)))
            if abs(got[0] - P[0]) < 1e-6:
                break
            rospy.sleep(0.05)
        self.assert_pose(got, P)
        # map -> odom is now P . odom_T_base^-1: the jump the rviz tool asks for.
        self.assert_pose(as_pose(self.map_to_odom("turtle_0")),
                         pose_2d(transform_2d(*P) @ invert(transform_2d(*ODOM["turtle_0"]))))
        amcl = rospy.wait_for_message("/turtle_0/amcl_pose", PoseWithCovarianceStamped, timeout=5)
        self.assertAlmostEqual(amcl.pose.pose.position.x, P[0], delta=1e-6)
        self.assert_pose(as_pose(self.map_to_odom("turtle_1")), before["turtle_1"])
        self.assertNotAlmostEqual(before["turtle_0"][0], as_pose(self.map_to_odom("turtle_0"))[0], delta=0.1)

    def test_4_odom_topic_replaces_tf_subscription(self) -> None:
        # turtle_2 built map -> odom without /tf (its odometry is on no tf), and does not listen
        # there; turtle_3, whose odom topic names other frames, went back to /tf.
        self.assert_pose(as_pose(self.map_to_odom("turtle_2")),
                         pose_2d(self.expected_estimate("turtle_2") @ invert(transform_2d(*ODOM["turtle_2"]))))
        _, subscribers, _ = rosgraph.Master("/fake_localization_check").getSystemState()
        tf_listeners = dict(subscribers).get("/tf", [])
        self.assertNotIn("/turtle_2/fake_localization", tf_listeners)
        self.assertIn("/turtle_3/fake_localization", tf_listeners)
        self.assertIn("/turtle_0/fake_localization", tf_listeners)

    def test_5_initialpose_with_odom_topic(self) -> None:
        # initialpose looks up map -> base: from the node's own map -> odom and the odom topic
        P = (-3.0, 1.0, -1.0)
        deadline = self.send_initialpose("turtle_2", P)
        got = None
        while rospy.Time.now() < deadline:
            got = rospy.wait_for_message("/turtle_2/amcl_pose", PoseWithCovarianceStamped, timeout=5).pose.pose
            if abs(got.position.x - P[0]) < 1e-6:
                break
            rospy.sleep(0.05)
        self.assertAlmostEqual(got.position.x, P[0], delta=1e-6)
        self.assertAlmostEqual(got.position.y, P[1], delta=1e-6)
        self.assert_pose(as_pose(self.map_to_odom("turtle_2")),
                         pose_2d(transform_2d(*P) @ invert(transform_2d(*ODOM["turtle_2"]))))


if __name__ == "__main__":
    rospy.init_node("fake_localization_check")
    rostest.rosrun("nimblenav", "fake_localization_check", FakeLocalizationCheck)
