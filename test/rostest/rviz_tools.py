#!/usr/bin/env python3
"""rostest node for rviz_tools.test: rviz used as a person uses it, under Xvfb with software GL.

It starts Xvfb (framebuffer in a file, read as the screenshot) and rviz with the fleet's
generated config, finds each robot's "2D Pose Estimate" (green arrow) and "2D Nav Goal"
(magenta arrow) buttons on the toolbar, clicks one, then presses and drags on the map with
xdotool. Checks: turtle_1's pose tool moves turtle_1's amcl_pose and map -> turtle_1/odom to the
clicked pose and leaves turtle_0 alone; turtle_0's goal tool starts a goal on turtle_0/move_base
and none on turtle_1's. With NIMBLENAV_SCREENSHOT=path.png it saves the final screen there.
"""
from __future__ import annotations

import math
import os
import shutil
import struct
import subprocess
import tempfile
import time
import unittest
from typing import List, Optional, Tuple

import numpy as np
import rospy
import rostest
import tf2_ros
import yaml
from actionlib_msgs.msg import GoalStatus, GoalStatusArray
from geometry_msgs.msg import PoseWithCovarianceStamped
from move_base_msgs.msg import MoveBaseActionGoal
from nav_msgs.msg import OccupancyGrid

from nimblenav.ros.msg_conv import quaternion_to_yaw as yaw_of

PKG = "nimblenav"
ROBOTS = ("turtle_0", "turtle_1")
BACKGROUND = (48, 48, 48)  # the config's "Background Color"


def read_xwd(path: str) -> np.ndarray:
    """Xvfb's -fbdir framebuffer (an XWD file, 32 bpp TrueColor) as an RGB uint8 array."""
    with open(path, "rb") as handle:
        data = handle.read()
    header = struct.unpack(">25I", data[:100])
    header_size, width, height = header[0], header[4], header[5]
    bytes_per_line, ncolors = header[12], header[19]
    offset = header_size + ncolors * 12
    pixels = np.frombuffer(data, np.uint8, count=bytes_per_line * height, offset=offset)
    bgrx = pixels.reshape(height, bytes_per_line)[:, : width * 4].reshape(height, width, 4)
    return bgrx[:, :, [2, 1, 0]].copy()


def runs(columns: np.ndarray) -> List[Tuple[int, int]]:
    """Consecutive runs [start, end] in a sorted array of column indices."""
    out: List[Tuple[int, int]] = []
    for c in columns.tolist():
        if out and c <= out[-1][1] + 2:
            out[-1] = (out[-1][0], c)
        else:
            out.append((c, c))
    return out


def tool_buttons(img: np.ndarray) -> Tuple[List[Tuple[int, int]], List[Tuple[int, int]]]:
    """Screen centres of the SetInitialPose (green icon) and SetGoal (magenta icon) buttons, left to
    right: the order of the Tools list, i.e. robot order."""
    band = img[20:64].astype(int)
    r, g, b = band[:, :, 0], band[:, :, 1], band[:, :, 2]
    green = (g > 150) & (r < 120) & (b < 120)
    magenta = (r > 150) & (b > 150) & (g < 100)
    found = []
    for mask in (green, magenta):
        rows, cols = np.nonzero(mask)
        buttons = []
        for start, end in runs(np.unique(cols)):
            in_run = (cols >= start) & (cols <= end)
            buttons.append(((start + end) // 2, 20 + int(np.mean(rows[in_run]))))
        found.append(buttons)
    return found[0], found[1]


def map_box(img: np.ndarray) -> Optional[Tuple[int, int, int, int]]:
    """(left, top, right, bottom) pixels of the drawn map: the non-background area inside the 3D
    view (the view is the region of background colour; the map is drawn whole inside it)."""
    bg = np.all(img == BACKGROUND, axis=2)
    cols = np.nonzero(bg.sum(axis=0) > 40)[0]
    rows = np.nonzero(bg.sum(axis=1) > 40)[0]
    if cols.size == 0 or rows.size == 0:
        return None
    # A few pixels in from the view's edge: rviz frames the view when it has keyboard focus.
    m = 4
    view = img[rows[0] + m:rows[-1] + 1 - m, cols[0] + m:cols[-1] + 1 - m]
    drawn = ~np.all(view == BACKGROUND, axis=2)
    ys, xs = np.nonzero(drawn)
    if xs.size < 1000:
        return None
    return (cols[0] + m + int(xs.min()), rows[0] + m + int(ys.min()),
            cols[0] + m + int(xs.max()), rows[0] + m + int(ys.max()))


class RvizTools(unittest.TestCase):
    @classmethod
    def setUpClass(cls) -> None:
        rospy.init_node("rviz_tools_test")
        cls.buffer = tf2_ros.Buffer()
        cls.listener = tf2_ros.TransformListener(cls.buffer)
        cls.estimates = {}
        cls.goals = {ns: [] for ns in ROBOTS}
        cls.status = {}
        for ns in ROBOTS:
            rospy.Subscriber(f"/{ns}/amcl_pose", PoseWithCovarianceStamped, cls._on_pose, callback_args=ns)
            rospy.Subscriber(f"/{ns}/move_base/goal", MoveBaseActionGoal, cls._on_goal, callback_args=ns)
            rospy.Subscriber(f"/{ns}/move_base/status", GoalStatusArray, cls._on_status, callback_args=ns)
        cls.grid = rospy.wait_for_message("/map", OccupancyGrid, timeout=30.0)
        fleet = yaml.safe_load(rospy.get_param("/nimblenav/fleet"))
        cls.tmp = tempfile.mkdtemp(prefix="nimblenav_rviz_")
        cls.display = cls._start_xvfb()
        env = dict(os.environ, DISPLAY=cls.display, LIBGL_ALWAYS_SOFTWARE="1")
        cls.rviz_log = open(os.path.join(cls.tmp, "rviz.log"), "w")  # noqa: SIM115 (closed in tearDown)
        cls.rviz = subprocess.Popen(["rviz", "-d", fleet["rviz"], "__name:=rviz"], env=env,
                                    stdout=cls.rviz_log, stderr=subprocess.STDOUT)
        cls.env = env

    @classmethod
    def _start_xvfb(cls) -> str:
        for n in range(91, 160):
            if os.path.exists(f"/tmp/.X{n}-lock") or os.path.exists(f"/tmp/.X11-unix/X{n}"):
                continue
            cls.xvfb = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1280x900x24", "-fbdir", cls.tmp,
                                         "-nolisten", "tcp"], stdout=subprocess.DEVNULL,
                                        stderr=subprocess.DEVNULL)
            time.sleep(1.0)
            if cls.xvfb.poll() is None:
                return f":{n}"
        raise RuntimeError("no free X display for Xvfb")

    @classmethod
    def tearDownClass(cls) -> None:
        shot = os.environ.get("NIMBLENAV_SCREENSHOT")
        if shot:
            from PIL import Image

            Image.fromarray(read_xwd(os.path.join(cls.tmp, "Xvfb_screen0"))[:820, :1220]).save(shot)
        for proc in (cls.rviz, cls.xvfb):
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
        cls.rviz_log.close()
        shutil.rmtree(cls.tmp, ignore_errors=True)

    @classmethod
    def _on_pose(cls, msg, ns: str) -> None:
        cls.estimates[ns] = msg

    @classmethod
    def _on_goal(cls, msg, ns: str) -> None:
        cls.goals[ns].append(msg)

    @classmethod
    def _on_status(cls, msg, ns: str) -> None:
        cls.status[ns] = msg

    # -- helpers ------------------------------------------------------------------------------

    def wait_for(self, condition, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not rospy.is_shutdown():
            value = condition()
            if value:
                return value
            time.sleep(0.1)
        self.fail(f"timed out after {timeout:.0f} s waiting for {what}")
        return None

    def screen(self) -> np.ndarray:
        return read_xwd(os.path.join(self.tmp, "Xvfb_screen0"))

    def ready_screen(self):
        """Wait until rviz shows the map and every robot's two tools; return (pose, goal, box).

        Measured once, before any click, and kept: the view does not move (no camera tool is used).
        """
        if getattr(type(self), "layout", None) is not None:
            return type(self).layout

        def ready():
            img = self.screen()
            poses, goals = tool_buttons(img)
            box = map_box(img)
            if len(poses) == len(ROBOTS) and len(goals) == len(ROBOTS) and box is not None:
                return poses, goals, box
            return None
        self.assertIsNone(self.rviz.poll(), "rviz exited; see its log")
        type(self).layout = self.wait_for(ready, 90.0, "rviz to draw the map and its tools")
        return type(self).layout

    def toward_centre(self, start: Tuple[float, float, float], distance: float) -> Tuple[float, float, float]:
        """A pose ``distance`` m from ``start`` toward the map's centre, facing that way: inside the
        room and the view wherever the fleet placed the robot."""
        info = self.grid.info
        cx = info.origin.position.x + info.width * info.resolution / 2
        cy = info.origin.position.y + info.height * info.resolution / 2
        heading = math.atan2(cy - start[1], cx - start[0])
        return (start[0] + distance * math.cos(heading), start[1] + distance * math.sin(heading), heading)

    def to_pixel(self, box, x: float, y: float) -> Tuple[int, int]:
        """Map-frame point -> screen pixel, from where the whole map is drawn (top-down view)."""
        info = self.grid.info
        w, h = info.width * info.resolution, info.height * info.resolution
        left, top, right, bottom = box
        px = left + (x - info.origin.position.x) / w * (right + 1 - left)
        py = top + (info.origin.position.y + h - y) / h * (bottom + 1 - top)
        return int(round(px)), int(round(py))

    def xdo(self, *args: str) -> None:
        subprocess.run(["xdotool", *args], env=self.env, check=True, timeout=10)
        time.sleep(0.15)

    def click_and_drag(self, button: Tuple[int, int], start: Tuple[int, int], yaw: float) -> None:
        """Click a toolbar button, then press on the map at ``start`` and drag towards ``yaw``."""
        self.xdo("mousemove", str(button[0]), str(button[1]))
        self.xdo("click", "1")
        self.xdo("mousemove", str(start[0]), str(start[1]))
        self.xdo("mousedown", "1")
        for k in range(1, 6):  # screen y grows downwards: map +y is up
            self.xdo("mousemove", str(int(start[0] + 10 * k * math.cos(yaw))),
                     str(int(start[1] - 10 * k * math.sin(yaw))))
        self.xdo("mouseup", "1")

    def base_in_map(self, ns: str):
        t = self.buffer.lookup_transform("map", f"{ns}/base_footprint", rospy.Time(0), rospy.Duration(2.0))
        return t.transform.translation.x, t.transform.translation.y, yaw_of(t.transform.rotation)

    # -- tests --------------------------------------------------------------------------------

    def test_1_pose_estimate_moves_that_robot_only(self) -> None:
        poses, _goals, box = self.ready_screen()
        self.wait_for(lambda: all(ns in self.estimates for ns in ROBOTS), 30.0, "amcl_pose of both robots")
        # At start-up each estimate is the ground truth (no initial pose given yet).
        type(self).truth = {ns: (self.estimates[ns].pose.pose.position.x, self.estimates[ns].pose.pose.position.y,
                                 yaw_of(self.estimates[ns].pose.pose.orientation)) for ns in ROBOTS}
        other_before = self.estimates["turtle_0"].pose.pose
        other_tf = self.base_in_map("turtle_0")
        target = (1.0, 2.5, math.pi / 2)
        self.click_and_drag(poses[1], self.to_pixel(box, target[0], target[1]), target[2])

        def moved():
            est = self.estimates["turtle_1"].pose.pose
            return (math.hypot(est.position.x - target[0], est.position.y - target[1]) < 0.05
                    and abs(math.remainder(yaw_of(est.orientation) - target[2], 2 * math.pi)) < 0.1)
        self.wait_for(moved, 15.0, "turtle_1's amcl_pose at the clicked pose")
        def tf_at_target():
            # map -> odom is future-dated by transform_tolerance, so tf shows the new estimate
            # one ground-truth period + that tolerance after amcl_pose does
            pose = self.base_in_map("turtle_1")
            return pose if pose and math.hypot(pose[0] - target[0], pose[1] - target[1]) < 0.05 else None
        x, y, yaw = self.wait_for(tf_at_target, 5.0, "tf map -> turtle_1 at the clicked pose")
        self.assertLess(abs(math.remainder(yaw - target[2], 2 * math.pi)), 0.1)

        time.sleep(1.0)
        other = self.estimates["turtle_0"].pose.pose
        self.assertAlmostEqual(other.position.x, other_before.position.x, delta=0.01)
        self.assertAlmostEqual(other.position.y, other_before.position.y, delta=0.01)
        for a, b in zip(other_tf, self.base_in_map("turtle_0")):
            self.assertAlmostEqual(a, b, delta=0.01)

        # Put turtle_1's estimate back where the robot really is (the simulator did not move it),
        # with the same tool, so that its scan lines up with the map again.
        truth = self.truth["turtle_1"]
        self.click_and_drag(poses[1], self.to_pixel(box, truth[0], truth[1]), truth[2])
        self.wait_for(lambda: math.hypot(self.estimates["turtle_1"].pose.pose.position.x - truth[0],
                                         self.estimates["turtle_1"].pose.pose.position.y - truth[1]) < 0.05,
                      15.0, "turtle_1's estimate back at its true pose")

    def test_2_nav_goal_starts_that_robots_goal(self) -> None:
        _poses, goals, box = self.ready_screen()
        start = self.base_in_map("turtle_0")
        target = self.toward_centre(start, 0.8)
        before = {ns: len(self.goals[ns]) for ns in ROBOTS}
        self.click_and_drag(goals[0], self.to_pixel(box, target[0], target[1]), target[2])

        goal = self.wait_for(lambda: self.goals["turtle_0"][before["turtle_0"]:], 15.0,
                             "a goal on /turtle_0/move_base/goal")[-1].goal.target_pose
        self.assertEqual(goal.header.frame_id, "map")
        self.assertLess(math.hypot(goal.pose.position.x - target[0], goal.pose.position.y - target[1]), 0.05)
        self.assertLess(abs(math.remainder(yaw_of(goal.pose.orientation) - target[2], 2 * math.pi)), 0.1)

        def active():
            st = self.status.get("turtle_0")
            return st is not None and any(s.status in (GoalStatus.ACTIVE, GoalStatus.SUCCEEDED)
                                          for s in st.status_list)
        self.wait_for(active, 15.0, "turtle_0's move_base to accept the goal")
        time.sleep(1.0)
        self.assertEqual(len(self.goals["turtle_1"]), before["turtle_1"], "turtle_1 got a goal too")

        # And the other robot's goal tool drives the other robot.
        start1 = self.base_in_map("turtle_1")
        target1 = self.toward_centre(start1, 1.0)
        count0 = len(self.goals["turtle_0"])
        self.click_and_drag(goals[1], self.to_pixel(box, target1[0], target1[1]), target1[2])
        goal1 = self.wait_for(lambda: self.goals["turtle_1"][before["turtle_1"]:], 15.0,
                              "a goal on /turtle_1/move_base/goal")[-1].goal.target_pose
        self.assertLess(math.hypot(goal1.pose.position.x - target1[0], goal1.pose.position.y - target1[1]), 0.05)
        self.assertEqual(len(self.goals["turtle_0"]), count0, "turtle_0 got turtle_1's goal")
        time.sleep(3.0)  # let both plans show for the optional screenshot


if __name__ == "__main__":
    rostest.rosrun(PKG, "rviz_tools", RvizTools)
