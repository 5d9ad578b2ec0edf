#!/usr/bin/env python3
"""Issue 19: the fake vehicle's process dies as a capture is asked; the bridge reconnects and answers clearly.

uav_link_drop.test: uav_bridge and a respawned fake_vehicle node. After a good capture at 20 m the
test kills /fake_vehicle (SIGKILL) and at once calls ~capture (the bridge has not noticed yet, its link is
still up). The capture must not hang: the link is found lost, the bridge waits for it, reconnects
when the respawned vehicle speaks, and takes the capture again; that vehicle has rebooted on the
ground, so the answer is a refusal naming the lost link and the reason of the second attempt. No
capture topic may change, the node must stay up, and after a new take-off a capture must succeed.
"""
from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
import unittest
import xmlrpc.client
from typing import List, Tuple

import rosgraph
import rosnode
import rospy
import rostest
from sensor_msgs.msg import Image
from std_msgs.msg import Bool, Float64, String
from std_srvs.srv import Trigger

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from uav_bridge import ALTITUDE, NODE, Latest, stream_camera  # noqa: E402

from nimblenav.faults import report_fault


def vehicle_pid() -> int:
    """The fake vehicle node's pid, from its XML-RPC API."""
    uri = rosgraph.Master("/uav_link_drop_check").lookupNode("/fake_vehicle")
    code, _, pid = xmlrpc.client.ServerProxy(uri).getPid("/uav_link_drop_check")
    if code != 1:
        raise AssertionError("/fake_vehicle did not answer getPid")
    return int(pid)


def is_running(pid: int) -> bool:
    """False once ``pid`` has exited (a zombie that roslaunch has not reaped yet counts as exited)."""
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().split(") ", 1)[1][0] != "Z"
    except (OSError, IndexError):
        return False


class UavLinkDrop(unittest.TestCase):
    def setUp(self) -> None:
        self.latest = Latest()
        for name, msg_type in (("altitude", Float64), ("status", String), ("image", Image), ("gsd", Float64)):
            self.latest.subscribe(name, msg_type)
        self.link_changes: List[Tuple[float, bool]] = []
        rospy.Subscriber(f"{NODE}/link_up", Bool, lambda m: self.link_changes.append((time.monotonic(), m.data)))
        self._stop = threading.Event()
        stream_camera(self._stop)
        for service in ("capture", "takeoff"):
            rospy.wait_for_service(f"{NODE}/{service}", timeout=30.0)

    def tearDown(self) -> None:
        self._stop.set()

    def call(self, service: str):
        return rospy.ServiceProxy(f"{NODE}/{service}", Trigger)()

    def _fly_and_capture(self, newer_than: rospy.Time) -> Image:
        deadline = time.monotonic() + 20.0
        while not (self.link_changes and self.link_changes[-1][1]) and time.monotonic() < deadline:
            time.sleep(0.05)
        self.assertTrue(self.link_changes and self.link_changes[-1][1], "the link never came up")
        response = self.call("takeoff")
        self.assertTrue(response.success, response.message)
        reached = self.latest.wait("altitude", lambda m: abs(m.data - ALTITUDE) < 0.05, timeout_s=15.0)
        self.assertIsNotNone(reached, "never reached the take-off altitude")
        response = self.call("capture")
        self.assertTrue(response.success, response.message)
        image = self.latest.wait("image", lambda m: m.header.stamp > newer_than)
        self.assertIsNotNone(image, "the capture's image was not published")
        return image

    def test_vehicle_killed_during_capture(self) -> None:
        before = self._fly_and_capture(rospy.Time(0))
        pid = vehicle_pid()
        os.kill(pid, signal.SIGKILL)  # the process dies at once, mid-flight; roslaunch respawns it
        killed = time.monotonic()
        while time.monotonic() - killed < 2.0 and is_running(pid):
            time.sleep(0.005)
        self.assertFalse(is_running(pid), "the fake vehicle survived SIGKILL")
        response = self.call("capture")
        answered = time.monotonic() - killed
        self.assertFalse(response.success, response.message)
        self.assertTrue(response.message.startswith("UAV link lost during capture; the second attempt, after it "
                                                    "came back, failed: "), response.message)
        self.assertIn("GSD is undefined on the ground", response.message)  # the respawned vehicle rebooted
        # ACK wait 1 s + one link timeout 1 s + the respawn (1 s delay and start-up), far below the 15 s wait
        self.assertLess(answered, 12.0)
        self.assertEqual(self.latest.wait("image").header.stamp, before.header.stamp, "a refused capture was published")
        status = self.latest.wait("status", lambda m: json.loads(m.data)["captures_refused_link_lost"] == 1, 5.0)
        self.assertIsNotNone(status, "~status did not count the refused capture")
        stats = json.loads(status.data)
        self.assertGreaterEqual(stats["link_losses"], 1)
        self.assertGreaterEqual(stats["reconnects"], 1)
        self.assertTrue(rosnode.rosnode_ping(NODE, max_count=1), "uav_bridge died")
        changes = [(t, up) for t, up in self.link_changes if t > killed]
        self.assertEqual([up for _, up in changes][:2], [False, True], changes)
        down_at, up_at = changes[0][0], changes[1][0]
        self._fly_and_capture(before.header.stamp)  # the same bridge flies the restarted vehicle
        report_fault(f"fault uav_link_drop: link lost {up_at - down_at:.1f} s (vehicle process SIGKILLed as a "
                     f"capture was asked, declared down {down_at - killed:.1f} s later), reconnected after "
                     f"{up_at - killed:.1f} s "
                     f"(the respawned vehicle heard), capture taken again and refused in {answered:.1f} s with "
                     f"\"{response.message}\"; nothing published, bridge alive, next capture ok")


if __name__ == "__main__":
    rospy.init_node("uav_link_drop_check")
    rostest.rosrun("nimblenav", "uav_link_drop", UavLinkDrop)
