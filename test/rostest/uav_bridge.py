#!/usr/bin/env python3
"""uav_bridge end to end against the fake vehicle: telemetry, take-off, capture with GSD, link loss."""
from __future__ import annotations

import json
import threading
import time
import unittest
from typing import Any, Callable, Dict, Optional

import numpy as np
import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import CameraInfo, Image, NavSatFix
from std_msgs.msg import Bool, Float64, Header, String
from std_srvs.srv import Trigger

from nimblenav.ros.msg_conv import image_to_msg
from nimblenav.uav.fake_vehicle import FakeVehicle

NODE = "/uav_bridge"
CAMERA = "/overhead_camera/image_raw"
FOCAL_PX = 500.0
ALTITUDE = 20.0


def camera_frame(width: int = 640, height: int = 480) -> Image:
    """A synthetic overhead frame: a gradient with a white square, bgr8."""
    image = np.zeros((height, width, 3), np.uint8)
    image[..., 1] = np.linspace(0, 255, width, dtype=np.uint8)[None, :]
    image[200:280, 280:360] = 255
    return image_to_msg(image, Header(stamp=rospy.Time.now()))


def stream_camera(stop: threading.Event) -> None:
    """Publish :func:`camera_frame` on CAMERA at 10 Hz (the companion computer's camera) until ``stop``."""
    camera = rospy.Publisher(CAMERA, Image, queue_size=1)

    def stream() -> None:
        while not stop.is_set() and not rospy.is_shutdown():
            camera.publish(camera_frame())
            time.sleep(0.1)

    threading.Thread(target=stream, daemon=True).start()


class Latest:
    """The latest message of every subscribed topic, with a bounded wait."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self.msgs: Dict[str, Any] = {}

    def subscribe(self, name: str, msg_type: Any) -> None:
        rospy.Subscriber(f"{NODE}/{name}", msg_type, lambda msg: self._store(name, msg), queue_size=5)

    def _store(self, name: str, msg: Any) -> None:
        with self._cond:
            self.msgs[name] = msg
            self._cond.notify_all()

    def wait(self, name: str, condition: Callable[[Any], bool] = lambda m: True, timeout_s: float = 10.0) -> Any:
        with self._cond:
            ok = self._cond.wait_for(lambda: name in self.msgs and condition(self.msgs[name]), timeout_s)
            return self.msgs.get(name) if ok else None


class UavBridgeCheck(unittest.TestCase):
    vehicle: FakeVehicle
    latest: Latest
    _stop: threading.Event

    @classmethod
    def setUpClass(cls) -> None:
        port = int(rospy.get_param("~port"))
        cls.vehicle = FakeVehicle(f"udpout:127.0.0.1:{port}", heartbeat_hz=5.0, climb_rate_mps=40.0).start()
        cls.latest = Latest()
        for name, msg_type in (("fix", NavSatFix), ("altitude", Float64), ("pose", PoseStamped), ("mode", String),
                               ("armed", Bool), ("link_up", Bool), ("status", String), ("image", Image),
                               ("camera_info", CameraInfo), ("gsd", Float64), ("capture_fix", NavSatFix),
                               ("capture_altitude", Float64)):
            cls.latest.subscribe(name, msg_type)
        cls._stop = threading.Event()
        stream_camera(cls._stop)
        for service in ("capture", "takeoff", "land"):
            rospy.wait_for_service(f"{NODE}/{service}", timeout=20.0)

    @classmethod
    def tearDownClass(cls) -> None:
        cls._stop.set()
        cls.vehicle.stop()

    def call(self, service: str) -> Any:
        return rospy.ServiceProxy(f"{NODE}/{service}", Trigger)()

    def test_1_telemetry_topics(self) -> None:
        self.assertIsNotNone(self.latest.wait("link_up", lambda m: m.data), "link never came up")
        fix: Optional[NavSatFix] = self.latest.wait("fix")
        self.assertIsNotNone(fix, "no NavSatFix")
        self.assertAlmostEqual(fix.latitude, self.vehicle.config.home[0], places=6)
        self.assertAlmostEqual(fix.longitude, self.vehicle.config.home[1], places=6)
        self.assertAlmostEqual(fix.altitude, self.vehicle.config.home[2], places=2)
        self.assertEqual(self.latest.wait("mode").data, "STABILIZE")
        self.assertFalse(self.latest.wait("armed").data)
        pose = self.latest.wait("pose")
        self.assertIsNotNone(pose)
        self.assertEqual(pose.header.frame_id, "uav/odom")
        self.assertAlmostEqual(pose.pose.orientation.w ** 2 + pose.pose.orientation.z ** 2, 1.0, places=5)
        self.assertAlmostEqual(self.latest.wait("altitude").data, 0.0, places=2)

    def test_2_capture_on_ground_fails_cleanly(self) -> None:
        response = self.call("capture")
        self.assertFalse(response.success)
        self.assertIn("GSD is undefined on the ground", response.message)

    def test_3_takeoff_acknowledged(self) -> None:
        response = self.call("takeoff")
        self.assertTrue(response.success, response.message)
        self.assertIsNotNone(self.latest.wait("armed", lambda m: m.data), "never armed")
        self.assertEqual(self.latest.wait("mode", lambda m: m.data == "GUIDED").data, "GUIDED")
        reached = self.latest.wait("altitude", lambda m: abs(m.data - ALTITUDE) < 0.05, timeout_s=10.0)
        self.assertIsNotNone(reached, "never reached the take-off altitude")

    def test_4_capture_yields_image_with_gsd(self) -> None:
        before = self.vehicle.captures
        response = self.call("capture")
        self.assertTrue(response.success, response.message)
        self.assertEqual(self.vehicle.captures, before + 1)
        image = self.latest.wait("image")
        info = self.latest.wait("camera_info")
        gsd = self.latest.wait("gsd")
        self.assertIsNotNone(image)
        self.assertEqual((image.width, image.height, image.encoding), (640, 480, "bgr8"))
        self.assertEqual(len(image.data), 640 * 480 * 3)
        self.assertEqual(info.header.stamp, image.header.stamp)
        self.assertAlmostEqual(info.K[0], FOCAL_PX)
        self.assertAlmostEqual(gsd.data, ALTITUDE / FOCAL_PX, places=4)
        self.assertAlmostEqual(self.latest.wait("capture_altitude").data, ALTITUDE, places=1)
        capture_fix = self.latest.wait("capture_fix")
        self.assertEqual(capture_fix.header.stamp, image.header.stamp)
        self.assertAlmostEqual(capture_fix.latitude, self.vehicle.config.home[0], places=6)
        self.assertIn("gsd 0.04000 m/px", response.message)

    def test_5_silent_vehicle_detected_and_reconnected(self) -> None:
        self.vehicle.silence()
        self.assertIsNotNone(self.latest.wait("link_up", lambda m: not m.data, timeout_s=5.0), "loss not seen")
        response = self.call("capture")
        self.assertFalse(response.success)
        self.assertIn("link down", response.message)
        self.vehicle.resume()
        self.assertIsNotNone(self.latest.wait("link_up", lambda m: m.data, timeout_s=10.0), "no reconnect")
        status = self.latest.wait("status", lambda m: json.loads(m.data)["reconnects"] >= 1, timeout_s=5.0)
        self.assertIsNotNone(status, "status never counted the reconnect")
        self.assertEqual(json.loads(status.data)["link_losses"], 1)
        self.assertTrue(self.call("capture").success)

    def test_6_land(self) -> None:
        self.assertTrue(self.call("land").success)
        self.assertIsNotNone(self.latest.wait("armed", lambda m: not m.data, timeout_s=10.0), "never disarmed")


if __name__ == "__main__":
    rospy.init_node("uav_bridge_check")
    rostest.rosrun("nimblenav", "uav_bridge_check", UavBridgeCheck)
