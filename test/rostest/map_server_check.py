#!/usr/bin/env python3
"""The map server's topics and services carry the map file's data and metadata."""
from __future__ import annotations

import unittest

import numpy as np
import rospy
import rostest
from nav_msgs.msg import MapMetaData, OccupancyGrid
from nav_msgs.srv import GetMap, LoadMap, LoadMapRequest

from nimblenav.mapping.map_files import read_map


class MapServerCheck(unittest.TestCase):
    def setUp(self) -> None:
        self.expected = read_map(rospy.get_param("~map_yaml"))

    def assert_map(self, msg: OccupancyGrid, expected) -> None:
        self.assertEqual(msg.header.frame_id, "map")
        self.assertEqual((msg.info.width, msg.info.height), (expected.width, expected.height))
        self.assertAlmostEqual(msg.info.resolution, expected.resolution, places=6)
        self.assertAlmostEqual(msg.info.origin.position.x, expected.origin[0])
        self.assertAlmostEqual(msg.info.origin.orientation.w, 1.0)
        np.testing.assert_array_equal(np.array(msg.data, np.int8).reshape(expected.data.shape), expected.data)

    def test_latched_map_and_metadata(self) -> None:
        msg = rospy.wait_for_message("/map", OccupancyGrid, timeout=10)
        self.assert_map(msg, self.expected)
        meta = rospy.wait_for_message("/map_metadata", MapMetaData, timeout=10)
        self.assertEqual((meta.width, meta.height), (self.expected.width, self.expected.height))

    def test_static_map_service(self) -> None:
        rospy.wait_for_service("/static_map", timeout=10)
        self.assert_map(rospy.ServiceProxy("/static_map", GetMap)().map, self.expected)

    def test_change_map_swaps_and_republishes_then_refuses_bad_file(self) -> None:
        rospy.wait_for_service("/change_map", timeout=10)
        change = rospy.ServiceProxy("/change_map", LoadMap)
        bad = change(LoadMapRequest(map_url="/nonexistent/map.yaml"))
        self.assertEqual(bad.result, 255)
        other = read_map(rospy.get_param("~other_map_yaml"))
        try:
            resp = change(LoadMapRequest(map_url=rospy.get_param("~other_map_yaml")))
            self.assertEqual(resp.result, 0)
            self.assert_map(resp.map, other)
            self.assert_map(rospy.wait_for_message("/map", OccupancyGrid, timeout=10), other)
        finally:
            change(LoadMapRequest(map_url=rospy.get_param("~map_yaml")))


if __name__ == "__main__":
    rospy.init_node("map_server_check")
    rostest.rosrun("nimblenav", "map_server_check", MapServerCheck)
