#!/usr/bin/env python3
"""map_generator as a live map source: map_server's interface, per-capture GSD, refused frames."""
from __future__ import annotations

import os
import shutil
import threading
import time
import unittest
from typing import Any, List, Optional

import numpy as np
import rospy
import rostest
from nav_msgs.msg import MapMetaData, OccupancyGrid
from nav_msgs.srv import GetMap
from sensor_msgs.msg import Image
from std_msgs.msg import Float64, Header, String

from nimblenav.mapping.map_files import FREE, read_map
from nimblenav.ros.msg_conv import grid_from_msg, image_to_msg

PICTURE_FREE_PX = 40 * 20


def picture() -> np.ndarray:
    """A 60 x 40 px overhead frame: a 40 x 20 px white (free) floor in black (occupied)."""
    img = np.zeros((40, 60, 3), np.uint8)
    img[10:30, 10:50] = 255
    return img


class MapGeneratorServe(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        cls.cond = threading.Condition()
        cls.statuses: List[str] = []
        cls.maps: List[OccupancyGrid] = []
        cls.metas: List[MapMetaData] = []
        rospy.Subscriber("/map_generator/status", String, cls._keep, callback_args=cls.statuses)
        rospy.Subscriber("/map", OccupancyGrid, cls._keep, callback_args=cls.maps)
        rospy.Subscriber("/map_metadata", MapMetaData, cls._keep, callback_args=cls.metas)
        cls.image_pub = rospy.Publisher("/uav_bridge/image", Image, queue_size=1, latch=True)
        cls.gsd_pub = rospy.Publisher("/uav_bridge/gsd", Float64, queue_size=1, latch=True)
        deadline = time.monotonic() + 20
        while (cls.image_pub.get_num_connections() == 0 or cls.gsd_pub.get_num_connections() == 0) \
                and time.monotonic() < deadline:
            time.sleep(0.05)

    @classmethod
    def tearDownClass(cls) -> None:
        shutil.rmtree(rospy.get_param("~out_dir"), ignore_errors=True)

    @classmethod
    def _keep(cls, msg, into: list) -> None:
        with cls.cond:
            into.append(msg)
            cls.cond.notify_all()

    def wait_for(self, what: list, after: int, prefix: str = "", timeout: float = 20.0) -> Any:
        deadline = time.monotonic() + timeout
        with self.cond:
            while time.monotonic() < deadline:
                for item in what[after:]:
                    if not prefix or item.data.startswith(prefix):
                        return item
                self.cond.wait(0.1)
        self.fail(f"nothing{' starting ' + repr(prefix) if prefix else ''} within {timeout} s; "
                  f"statuses {self.statuses}")
        return None

    def send(self, gsd: Optional[float] = None) -> int:
        """Publish a GSD (if given), then the frame, as uav_bridge does; returns the status count before."""
        with self.cond:
            seen = len(self.statuses)
        if gsd is not None:
            self.gsd_pub.publish(Float64(data=gsd))
            time.sleep(0.3)  # uav_bridge publishes the GSD first; give it its head start here too
        self.image_pub.publish(image_to_msg(picture(), Header(stamp=rospy.Time.now())))
        return seen

    def test_live_map_source(self) -> None:
        self.assertGreater(self.image_pub.get_num_connections(), 0, "map_generator never subscribed")
        # 1. A frame before any GSD: refused, nothing served.
        seen = self.send()
        refused = self.wait_for(self.statuses, seen, "refused:").data
        self.assertIn("no ground sample distance received on /uav_bridge/gsd", refused)
        with self.assertRaises(rospy.ROSException):
            rospy.wait_for_service("/static_map", timeout=1.0)
        self.assertEqual(self.maps, [])

        # 2. GSD 0.05 m/px = the map's 0.05 m/cell: one cell per pixel; /map, /map_metadata,
        # static_map and the files all say the same.
        seen = self.send(0.05)
        self.assertIn("scale 50.000 mm/px", self.wait_for(self.statuses, seen, "ok:").data)  # not ~scale
        first = self.wait_for(self.maps, 0)
        grid = grid_from_msg(first)
        self.assertEqual((first.info.width, first.info.height), (160, 120))
        self.assertEqual(int(np.count_nonzero(grid == FREE)), PICTURE_FREE_PX)
        self.assertEqual(first.header.frame_id, "map")
        meta = self.wait_for(self.metas, 0)
        self.assertEqual((meta.width, meta.height, meta.resolution), (160, 120, first.info.resolution))
        rospy.wait_for_service("/static_map", timeout=10.0)
        served = rospy.ServiceProxy("/static_map", GetMap)().map
        self.assertEqual(served.data, first.data)
        occ = read_map(os.path.join(rospy.get_param("~out_dir"), "live.yaml"))
        np.testing.assert_array_equal(occ.data, grid)

        # 3. A GSD that is not positive: refused, the first map stays served.
        seen = self.send(-1.0)
        self.assertIn("is not positive", self.wait_for(self.statuses, seen, "refused:").data)
        self.assertEqual(rospy.ServiceProxy("/static_map", GetMap)().map.data, first.data)
        with self.cond:
            self.assertEqual(len(self.maps), 1)

        # 4. A second capture from twice the height (0.1 m/px): the same picture, twice the size
        # on each side; it replaces the map for every subscriber.
        seen = self.send(0.1)
        self.wait_for(self.statuses, seen, "ok:")
        second = self.wait_for(self.maps, 1)
        self.assertEqual(int(np.count_nonzero(grid_from_msg(second) == FREE)), 4 * PICTURE_FREE_PX)
        self.assertEqual(rospy.ServiceProxy("/static_map", GetMap)().map.data, second.data)
        late = rospy.wait_for_message("/map", OccupancyGrid, timeout=10.0)  # a late subscriber: the newest
        self.assertEqual(late.data, second.data)


if __name__ == "__main__":
    rospy.init_node("map_generator_serve_check")
    rostest.rosrun("nimblenav", "map_generator_serve", MapGeneratorServe)
