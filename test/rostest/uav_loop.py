#!/usr/bin/env python3
"""rostest node for uav_loop.test: fly, capture, map, localise, and a second capture that changes the map."""
from __future__ import annotations

import math
import time
import unittest
from typing import Callable, Dict, List, Optional, Tuple, TypeVar

import numpy as np
import rospy
import rostest
from geometry_msgs.msg import PointStamped, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import Bool, Float64, String
from std_srvs.srv import Trigger

from nimblenav.fleet import load_robots
from nimblenav.ros.msg_conv import grid_from_msg, msg_to_occupancy_map, quaternion_to_yaw

PKG = "nimblenav"
T = TypeVar("T")
ALTITUDE = 8.5  # multi_turtle.launch's take-off altitude for the simulated camera
FOCAL_PX, IMAGE_WIDTH = 1100.0, 1280  # ... and its simulated camera
ARENA_M = 4.0  # sim_camera's default arena


class UavLoop(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("uav_loop_test")
        cls.robots = load_robots(rospy.get_param("~robots_file"))
        cls.maps: List[OccupancyGrid] = []
        cls.costmaps: Dict[str, List[OccupancyGrid]] = {r.name: [] for r in cls.robots}
        cls.initial: Dict[str, PoseWithCovarianceStamped] = {}
        cls.altitude: Optional[float] = None
        cls.status: Dict[str, str] = {}
        rospy.Subscriber("/map", OccupancyGrid, cls.maps.append, queue_size=5)
        rospy.Subscriber("/uav_bridge/altitude", Float64, lambda m: setattr(cls, "altitude", m.data), queue_size=1)
        cls.link_up = False
        rospy.Subscriber("/uav_bridge/link_up", Bool, lambda m: setattr(cls, "link_up", m.data), queue_size=1)
        for node in ("map_generator", "marker_localizer"):
            rospy.Subscriber(f"/{node}/status", String, lambda m, n=node: cls.status.__setitem__(n, m.data))
        for r in cls.robots:
            rospy.Subscriber(f"/{r.name}/initialpose", PoseWithCovarianceStamped,
                             lambda m, n=r.name: cls.initial.__setitem__(n, m))
            rospy.Subscriber(f"/{r.name}/move_base_node/global_costmap/costmap", OccupancyGrid,
                             cls.costmaps[r.name].append, queue_size=5)

    def wait_for(self, check: Callable[[], T], timeout: float, what: str) -> T:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not rospy.is_shutdown():
            value = check()
            if value:
                return value
            time.sleep(0.1)
        raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}; status {self.status}")

    def call(self, name: str) -> None:
        rospy.wait_for_service(name, timeout=30.0)
        reply = rospy.ServiceProxy(name, Trigger)()
        self.assertTrue(reply.success, f"{name}: {reply.message}")

    def capture(self, maps_before: int) -> OccupancyGrid:
        self.call("/uav_bridge/capture")
        return self.wait_for(lambda: len(self.maps) > maps_before and self.maps[-1], 40.0, "a new /map")

    def test_fly_map_localise_and_update(self) -> None:
        self.wait_for(lambda: self.link_up, 30.0, "the MAVLink link to the fake vehicle")
        self.call("/uav_bridge/takeoff")
        # hovering: a frame taken while climbing shows the ground from lower than the GSD says
        self.wait_for(lambda: self.altitude is not None and abs(self.altitude - ALTITUDE) < 0.05, 30.0, "the altitude")
        time.sleep(1.0)
        first = self.capture(len(self.maps))
        self.assertAlmostEqual(first.info.resolution, 0.05)
        grid = grid_from_msg(first)
        # the frame covers width x GSD on the ground, and the arena's floor spans its 4 m: a wrong GSD resizes both
        known_m = np.count_nonzero(np.any(grid >= 0, axis=0)) * first.info.resolution
        self.assertAlmostEqual(known_m, IMAGE_WIDTH * ALTITUDE / FOCAL_PX, delta=0.15)
        cols = np.nonzero(np.any(grid == 0, axis=0))[0]  # the floor inside the arena
        self.assertAlmostEqual((cols.max() - cols.min() + 1) * first.info.resolution, ARENA_M, delta=0.25)

        # each robot's initial pose from its marker, near where the simulated robot really is
        self.wait_for(lambda: len(self.initial) == len(self.robots), 20.0, "every robot's initialpose")
        for r in self.robots:
            p = self.initial[r.name].pose.pose
            self.assertEqual(self.initial[r.name].header.frame_id, "map")
            self.assertLess(math.hypot(p.position.x - r.x, p.position.y - r.y), 0.08, r.name)
            self.assertLess(abs(math.remainder(quaternion_to_yaw(p.orientation) - r.yaw, 2 * math.pi)), 0.2, r.name)
            # and its cell is free: the markers are robots, not obstacles
            self.assertEqual(grid[msg_to_occupancy_map(first).world_to_cell(r.x, r.y)], 0, f"{r.name}'s cell")

        # every robot's global costmap took the map
        for r in self.robots:
            cm = self.wait_for(lambda n=r.name: self.costmaps[n] and self.costmaps[n][-1], 30.0, f"{r.name}'s costmap")
            self.assertEqual((cm.info.width, cm.info.height), (first.info.width, first.info.height))

        # a new obstacle on the ground, a second capture: the map and the costmaps change there
        target = self.free_spot(grid, first)
        obstacle = rospy.Publisher("/sim_camera/obstacle", PointStamped, queue_size=1, latch=True)
        spot = PointStamped()
        spot.header.frame_id = "uav/odom"
        spot.point.x, spot.point.y = target
        obstacle.publish(spot)
        time.sleep(1.0)  # a frame or two with the obstacle
        costmaps_before = {n: len(c) for n, c in self.costmaps.items()}
        second = self.capture(len(self.maps))
        cell = msg_to_occupancy_map(second).world_to_cell(*target)
        self.assertEqual(grid_from_msg(second)[cell], 100, "the new obstacle in the new map")
        for r in self.robots:
            cm = self.wait_for(lambda n=r.name: len(self.costmaps[n]) > costmaps_before[n] and self.costmaps[n][-1],
                               30.0, f"{r.name}'s costmap after the second capture")
            ccell = msg_to_occupancy_map(cm).world_to_cell(*target)
            self.wait_for(lambda n=r.name, c=ccell: grid_from_msg(self.costmaps[n][-1])[c] >= 99, 20.0,
                          f"the obstacle lethal in {r.name}'s costmap")

    def free_spot(self, grid: np.ndarray, msg: OccupancyGrid) -> Tuple[float, float]:
        """A free cell 0.5 m or more from every robot and 0.25 m from anything else."""
        from scipy import ndimage

        res, ox, oy = msg.info.resolution, msg.info.origin.position.x, msg.info.origin.position.y
        clear = ndimage.distance_transform_edt(grid == 0) * res
        rows, cols = np.nonzero(clear >= 0.25)
        for row, col in zip(rows, cols):
            x, y = ox + (col + 0.5) * res, oy + (row + 0.5) * res
            if all(math.hypot(x - r.x, y - r.y) >= 0.5 for r in self.robots):
                return (x, y)
        raise AssertionError("no free spot for the obstacle")


if __name__ == "__main__":
    rostest.rosrun(PKG, "uav_loop", UavLoop)
