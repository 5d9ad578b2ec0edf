#!/usr/bin/env python3
"""marker_localizer end to end: a camera frame in, each robot's initialpose and the rviz markers out."""
from __future__ import annotations

import math
import threading
import time
import unittest
from typing import Any, Callable, Dict, List

import rospy
import rostest
from geometry_msgs.msg import PoseWithCovarianceStamped
from sensor_msgs.msg import Image
from std_msgs.msg import Header, String
from visualization_msgs.msg import Marker, MarkerArray

from nimblenav.fleet.robot import robot_rgb
from nimblenav.mapping.generator import GeneratorConfig
from nimblenav.mapping.robot_markers import image_pose_to_map, map_scaling
from nimblenav.ros.msg_conv import image_to_msg, pose_to_pose2d
from nimblenav.scenes.arena import RobotMarkerSpec, make_arena_scene

CAMERA = "/uav/camera/image"
ROBOTS = ["turtle_0", "turtle_1", "turtle_2"]
#: The unit tests hold 1 cm and 3 degrees; the node adds nothing but the messages.
XY_TOL, YAW_TOL = 0.02, math.radians(3.0)


class MarkerLocalizerCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        cls.cond = threading.Condition()
        cls.poses: Dict[str, List[PoseWithCovarianceStamped]] = {name: [] for name in ROBOTS + ["spare_0"]}
        cls.status: Dict[str, List[str]] = {"marker_localizer": [], "marker_localizer_bad": []}
        cls.markers: List[MarkerArray] = []
        cls.subs = [rospy.Subscriber(f"/{name}/initialpose", PoseWithCovarianceStamped, cls._keep(cls.poses[name]))
                    for name in cls.poses]
        for node, seen in cls.status.items():
            rospy.Subscriber(f"/{node}/status", String, cls._keep(seen, lambda msg: msg.data))
        rospy.Subscriber("/marker_localizer/markers", MarkerArray, cls._keep(cls.markers))
        cls.camera = rospy.Publisher(CAMERA, Image, queue_size=1)
        # Both localizers listen to the camera, and the three initialpose publishers reached us.
        cls._wait(lambda: cls.camera.get_num_connections() >= 2
                  and all(s.get_num_connections() > 0 for s in cls.subs[:len(ROBOTS)]), 30)

    @classmethod
    def _keep(cls, into: list, convert: Callable[[Any], Any] = lambda msg: msg) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            with cls.cond:
                into.append(convert(msg))
                cls.cond.notify_all()
        return callback

    @classmethod
    def _wait(cls, condition: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        with cls.cond:
            while not condition() and time.monotonic() < deadline and not rospy.is_shutdown():
                cls.cond.wait(0.2)
            return condition()

    def test_poses_markers_and_mismatch(self) -> None:
        specs = [RobotMarkerSpec(colour=robot_rgb(i), nose=True) for i in range(len(ROBOTS))][::-1]
        scene = make_arena_scene(seed=3, robots=specs)
        scale = rospy.get_param("~scale")
        self.assertAlmostEqual(float(scale.partition(":")[2]), scene.metres_per_pixel, places=12)
        scaled, _ = map_scaling(scene.image, GeneratorConfig(scale=scale))
        # Painted in reverse robot order: turtle_2's colour first.
        truth = {ROBOTS[len(ROBOTS) - 1 - k]: image_pose_to_map(scaled, r.u, r.v, r.heading)
                 for k, r in enumerate(scene.robots)}
        self.camera.publish(image_to_msg(scene.image, Header(stamp=rospy.Time.now())))
        # The status follows the poses and the markers: wait for all of them, both nodes' answers.
        got = self._wait(lambda: all(self.poses[n] for n in ROBOTS) and bool(self.markers)
                         and any(s.startswith("ok: ") for s in self.status["marker_localizer"])
                         and bool(self.status["marker_localizer_bad"][1:]), 40)
        self.assertTrue(got, f"poses {[n for n in ROBOTS if self.poses[n]]}, markers {len(self.markers)}, "
                             f"status {self.status}")
        for name in ROBOTS:
            msg = self.poses[name][-1]
            self.assertEqual(msg.header.frame_id, "map")
            x, y, yaw = pose_to_pose2d(msg.pose.pose)
            tx, ty, tyaw = truth[name]
            self.assertLess(math.hypot(x - tx, y - ty), XY_TOL, f"{name}: ({x}, {y}) vs ({tx}, {ty})")
            self.assertLess(abs(math.atan2(math.sin(yaw - tyaw), math.cos(yaw - tyaw))), YAW_TOL, name)
        self.assertEqual(self.markers[-1].markers[0].action, Marker.DELETEALL)
        arrows = [m for m in self.markers[-1].markers if m.type == Marker.ARROW and m.action == Marker.ADD]
        labels = sorted(m.text for m in self.markers[-1].markers if m.type == Marker.TEXT_VIEW_FACING)
        self.assertEqual(len(arrows), len(ROBOTS))
        self.assertEqual(labels, ROBOTS)
        self.assertTrue(self.status["marker_localizer"][-1].startswith("ok: "), self.status["marker_localizer"])
        bad = self.status["marker_localizer_bad"][-1]
        self.assertIn("3 robot marker(s) in the picture for 4 robot(s)", bad)
        self.assertEqual(self.poses["spare_0"], [])
        # It keeps running: a second picture gets a second answer.
        count = len(self.status["marker_localizer_bad"])
        self.camera.publish(image_to_msg(scene.image, Header(stamp=rospy.Time.now())))
        self.assertTrue(self._wait(lambda: len(self.status["marker_localizer_bad"]) > count, 20))


if __name__ == "__main__":
    rospy.init_node("marker_localizer_check")
    rostest.rosrun("nimblenav", "marker_localizer_end_to_end", MarkerLocalizerCheck)
