#!/usr/bin/env python3
"""rostest node for robot_tf.test: the test plays two robots' tf and listens as turtle_0."""
from __future__ import annotations

import threading
import time
import unittest

import rospy
import rostest
import tf2_ros
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage

from nimblenav.ros.robot_tf import RobotTransformListener

ROBOTS = ("turtle_0", "turtle_1")


def tf(parent: str, child: str, x: float, y: float = 0.0) -> TransformStamped:
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = parent, child
    t.transform.translation.x, t.transform.translation.y = x, y
    t.transform.rotation.w = 1.0
    return t


class RobotTfCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        cls.buffer = tf2_ros.Buffer()
        cls.listener = RobotTransformListener(cls.buffer, "turtle_0/")
        static = rospy.Publisher("/tf_static", TFMessage, queue_size=1, latch=True)
        static.publish(TFMessage([tf(f"{r}/base_footprint", f"{r}/base_scan", 0.1) for r in ROBOTS]))
        cls.static = static
        cls.pub = rospy.Publisher("/tf", TFMessage, queue_size=10)
        cls.stop = threading.Event()
        threading.Thread(target=cls.play, daemon=True).start()

    @classmethod
    def tearDownClass(cls) -> None:
        cls.stop.set()

    @classmethod
    def play(cls) -> None:
        odom = [tf(f"{r}/odom", f"{r}/base_footprint", 1.0 + i) for i, r in enumerate(ROBOTS)]
        loc = [tf("map", f"{r}/odom", 0.0, 2.0 + i) for i, r in enumerate(ROBOTS)]
        while not cls.stop.is_set() and not rospy.is_shutdown():
            now = rospy.Time.now()
            for t in odom + loc:
                t.header.stamp = now
            cls.pub.publish(TFMessage(odom))  # both robots in one message, as the simulator sends
            for t in loc:  # one robot per message, as each fake_localization sends
                cls.pub.publish(TFMessage([t]))
            time.sleep(0.05)

    def test_own_chain_only(self) -> None:
        t = self.buffer.lookup_transform("map", "turtle_0/base_scan", rospy.Time(0), rospy.Duration(10.0))
        self.assertAlmostEqual(t.transform.translation.x, 1.0 + 0.1)
        self.assertAlmostEqual(t.transform.translation.y, 2.0)
        rospy.sleep(0.5)
        for frame in ("turtle_1/base_footprint", "turtle_1/odom", "turtle_1/base_scan"):
            with self.assertRaises(tf2_ros.LookupException, msg=frame):
                self.buffer.lookup_transform("map", frame, rospy.Time(0))
        listener = self.listener
        # turtle_1's map -> odom messages were received and dropped without being read
        self.assertGreater(listener.received, listener.kept + 5, (listener.received, listener.kept))


if __name__ == "__main__":
    rospy.init_node("robot_tf_check")
    rostest.rosrun("nimblenav", "robot_tf", RobotTfCheck)
