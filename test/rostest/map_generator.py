#!/usr/bin/env python3
"""map_generator end to end: camera frames in, map files and a latched grid out, map_server serves it."""
from __future__ import annotations

import os
import shutil
import subprocess
import threading
import time
import unittest
from typing import List

import cv2
import numpy as np
import roslib.packages
import rospkg
import rospy
import rostest
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import Header, String

from nimblenav.mapping.map_files import FREE, OCCUPIED, read_map, read_provenance
from nimblenav.ros.msg_conv import grid_from_msg, image_to_msg
from nimblenav.scenes.arena import make_arena_scene

CAMERA = "/uav/camera/image"


def image_msg(bgr: np.ndarray) -> Image:
    """A bgr8 camera frame stamped now."""
    return image_to_msg(bgr, Header(stamp=rospy.Time.now()))


def map_server_command(yaml_path: str) -> List[str]:
    """The real map_server where it is installed, NimbleNav's stand-in otherwise (no rosrun here)."""
    for package in ("map_server", "nimblenav"):
        try:
            found = roslib.packages.find_node(package, "map_server")
        except rospkg.ResourceNotFound:
            continue
        if found:
            return [found[0], yaml_path, "__name:=map_server_under_test"]
    raise RuntimeError("no map_server executable found (neither map_server's nor nimblenav's)")


class MapGeneratorCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        cls.out_dir = rospy.get_param("~out_dir")
        cls.statuses: List[str] = []
        cls.cond = threading.Condition()
        cls.maps: List[OccupancyGrid] = []
        rospy.Subscriber("/map_generator/status", String, cls._on_status)
        rospy.Subscriber("/map_generator/map", OccupancyGrid, cls._on_map)
        cls.raw = rospy.Publisher(CAMERA, Image, queue_size=1)
        cls.compressed = rospy.Publisher(CAMERA + "/compressed", CompressedImage, queue_size=1)
        deadline = time.monotonic() + 20
        while (cls.raw.get_num_connections() == 0 or cls.compressed.get_num_connections() == 0) \
                and time.monotonic() < deadline:
            time.sleep(0.05)

    @classmethod
    def tearDownClass(cls) -> None:
        shutil.rmtree(cls.out_dir, ignore_errors=True)

    @classmethod
    def _on_status(cls, msg: String) -> None:
        with cls.cond:
            cls.statuses.append(msg.data)
            cls.cond.notify_all()

    @classmethod
    def _on_map(cls, msg: OccupancyGrid) -> None:
        with cls.cond:
            cls.maps.append(msg)
            cls.cond.notify_all()

    def wait_status(self, prefix: str, after: int, timeout: float = 20.0) -> str:
        deadline = time.monotonic() + timeout
        with self.cond:
            while time.monotonic() < deadline:
                for text in self.statuses[after:]:
                    if text.startswith(prefix):
                        return text
                self.cond.wait(0.1)
        self.fail(f"no '{prefix}' status within {timeout} s; got {self.statuses}")
        return ""

    def assert_grid_is_file(self, msg: OccupancyGrid, yaml_path: str) -> None:
        occ = read_map(yaml_path)
        self.assertEqual((msg.info.width, msg.info.height), (occ.width, occ.height))
        self.assertAlmostEqual(msg.info.resolution, occ.resolution, places=6)
        self.assertAlmostEqual(msg.info.origin.position.x, occ.origin[0], places=5)
        self.assertAlmostEqual(msg.info.origin.position.y, occ.origin[1], places=5)
        np.testing.assert_array_equal(grid_from_msg(msg), occ.data)

    def test_a_bad_frame_then_scene_frame_then_served_by_map_server(self) -> None:
        self.assertGreater(self.raw.get_num_connections(), 0, "map_generator never subscribed")
        scene = make_arena_scene(640, 384, seed=5)
        seen = len(self.statuses)
        bad = image_msg(scene.image)
        bad.encoding = "bayer_rggb8"
        self.raw.publish(bad)
        error = self.wait_status("error:", seen)
        self.assertIn("unsupported image encoding 'bayer_rggb8'", error)

        seen = len(self.statuses)
        self.raw.publish(image_msg(scene.image))
        ok = self.wait_status("ok:", seen)  # the node survived the bad frame
        self.assertIn("384x384 cells @ 0.050 m/cell", ok)
        with self.cond:
            msg = self.maps[-1]
        self.assertEqual(msg.header.frame_id, "map")
        self.assertEqual((msg.info.width, msg.info.height), (384, 384))
        self.assertAlmostEqual(msg.info.resolution, 0.05, places=6)
        self.assertAlmostEqual(msg.info.origin.position.x, -9.6, places=5)
        self.assertAlmostEqual(msg.info.origin.position.y, -9.6, places=5)
        yaml_path = os.path.join(self.out_dir, "arena.yaml")
        self.assert_grid_is_file(msg, yaml_path)
        # ~sigma_rule reached the pipeline, and the file says which rules made the map.
        record = read_provenance(yaml_path)
        self.assertEqual((record["method"], record["map_rule"], record["sigma_rule"]),
                         ("controlled", "refined", "paper"))
        self.assertAlmostEqual(record["sigma"][0], 7.8, places=3)
        # The arena floor's area in cells, to within 10 %.
        truth_cells = scene.free.sum() * (scene.metres_per_pixel / 0.05) ** 2
        free_cells = int(np.count_nonzero(grid_from_msg(msg) == FREE))
        self.assertLess(abs(free_cells - truth_cells), 0.1 * truth_cells)

        # The YAML's nimblenav: record must not stop map_server (real or stand-in) loading it.
        server = subprocess.Popen(map_server_command(yaml_path))
        try:
            served = rospy.wait_for_message("/map", OccupancyGrid, timeout=20)
        finally:
            server.terminate()
            server.wait(10)
        self.assertEqual((served.info.width, served.info.height), (384, 384))
        self.assertAlmostEqual(served.info.resolution, 0.05, places=6)
        self.assertAlmostEqual(served.info.origin.position.x, -9.6, places=5)
        self.assertAlmostEqual(served.info.origin.position.y, -9.6, places=5)
        self.assertEqual(list(served.data), list(msg.data))

    def test_b_compressed_frame(self) -> None:
        scene = make_arena_scene(640, 384, seed=6)
        ok, png = cv2.imencode(".png", scene.image)
        self.assertTrue(ok)
        seen = len(self.statuses)
        self.compressed.publish(CompressedImage(format="png", data=png.tobytes()))
        text = self.wait_status("ok:", seen)
        self.assertIn("auto roi", text)
        with self.cond:
            msg = self.maps[-1]
        self.assert_grid_is_file(msg, os.path.join(self.out_dir, "arena.yaml"))
        seen = len(self.statuses)
        self.compressed.publish(CompressedImage(format="jpeg", data=b"garbage"))
        self.assertIn("could not be decoded", self.wait_status("error:", seen))

    def test_c_image_file_input(self) -> None:
        msg = rospy.wait_for_message("/map_generator_file/map", OccupancyGrid, timeout=20)
        room = read_map(rospy.get_param("~room_yaml"))
        self.assertEqual((msg.info.width, msg.info.height), (384, 384))
        self.assertAlmostEqual(msg.info.origin.position.x, 0.0)
        grid = grid_from_msg(msg)
        row0, col0 = (384 - room.height) // 2, (384 - room.width) // 2
        # The room picture at 0.05 m/px lands cell for cell in the canvas centre; method "mask"
        # reads every pixel brighter than 127 (map_saver's free 254 and unknown 205) as free.
        np.testing.assert_array_equal(grid[row0:row0 + room.height, col0:col0 + room.width] == FREE,
                                      room.data != OCCUPIED)
        self.assertEqual(int(np.count_nonzero(grid == FREE)), int(np.count_nonzero(room.data != OCCUPIED)))
        self.assert_grid_is_file(msg, os.path.join(self.out_dir, "room.yaml"))


if __name__ == "__main__":
    rospy.init_node("map_generator_check")
    rostest.rosrun("nimblenav", "map_generator_check", MapGeneratorCheck)
