#!/usr/bin/env python3
"""rostest node for demo_end_to_end.test: ``run_demo`` in a subprocess, judged by what it leaves.

One goal per robot keeps the run short; everything else is the README's default run.
"""
from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import unittest
from typing import List, Optional

import cv2
import rosgraph
import roslib.packages
import rospy
import rostest

PKG = "nimblenav"
#: Wall-clock limit for the whole demo (the suite's time-limit is above it).
DEMO_LIMIT_S = 360


def run_demo_executable() -> str:
    found = roslib.packages.find_node(PKG, "run_demo")
    if not found:
        raise RuntimeError("run_demo not found: build the catkin workspace (catkin_make)")
    return found[0]


def processes_using_master(uri: str) -> List[str]:
    """Command lines of live processes whose environment names ``uri`` as their ROS master."""
    needle = f"ROS_MASTER_URI={uri}".encode()
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            with open(f"/proc/{pid}/environ", "rb") as handle:
                env = handle.read().split(b"\0")
            with open(f"/proc/{pid}/cmdline", "rb") as handle:
                cmd = handle.read().replace(b"\0", b" ").decode("utf-8", "replace")
            with open(f"/proc/{pid}/stat", "rb") as handle:
                zombie = handle.read().rsplit(b")", 1)[1].split()[0] == b"Z"
        except OSError:
            continue  # gone, or not ours
        if needle in env and not zombie:
            found.append(f"{pid}: {cmd}")
    return found


def scene_options() -> List[str]:
    """``--maze-cells N`` when the suite's ``maze_cells`` arg is set (the real-stack run sets 1);
    ``--method unet`` when its ``method`` is (a generated road scene, the shipped checkpoint)."""
    cells = str(rospy.get_param("~maze_cells", "")).strip()
    method = str(rospy.get_param("~method", "")).strip()
    return (["--maze-cells", cells] if cells else []) + (["--method", method] if method else [])


class DemoEndToEnd(unittest.TestCase):
    out: Optional[str] = None

    @classmethod
    def setUpClass(cls) -> None:
        cls.out = tempfile.mkdtemp(prefix="nimblenav_demo_")

    @classmethod
    def tearDownClass(cls) -> None:
        if cls.out and os.path.isdir(cls.out):
            shutil.rmtree(cls.out, ignore_errors=True)

    def run_demo(self, *args: str, limit: float = DEMO_LIMIT_S) -> subprocess.CompletedProcess:
        """Run the demo with ``args``; past ``limit`` it gets SIGTERM (it then stops its stack)."""
        log_path = os.path.join(self.out, f"run_demo_{len(os.listdir(self.out))}.log")
        with open(log_path, "wb") as log:
            proc = subprocess.Popen([run_demo_executable(), *args], stdout=log, stderr=subprocess.STDOUT)
            try:
                proc.wait(limit)
            except subprocess.TimeoutExpired:
                proc.terminate()  # run_demo shuts its master and nodes down on SIGTERM
                try:
                    proc.wait(60)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
        with open(log_path, encoding="utf-8", errors="replace") as handle:
            output = handle.read()
        sys.stdout.write(output)  # kept in the rostest log for whoever debugs a failure
        return subprocess.CompletedProcess(proc.args, proc.returncode, output)

    def test_1_bad_input_exits_2_before_starting_anything(self) -> None:
        proc = self.run_demo("--image", "/nonexistent/overhead.png", "--out", os.path.join(self.out, "bad"),
                             limit=60)
        self.assertEqual(proc.returncode, 2, proc.stdout)
        self.assertIn("no such file", proc.stdout)

    def test_2_demo_reaches_every_goal(self) -> None:
        out = os.path.join(self.out, "demo")
        nav, sim = rospy.get_param("~nav", "lite"), rospy.get_param("~sim", "lite")
        uav = bool(rospy.get_param("~uav", False))
        proc = self.run_demo("--out", out, "--goals-per-robot", "1", "--startup-timeout", "120",
                             "--nav", nav, "--sim", sim, *scene_options(), *(["--uav"] if uav else []))
        self.assertEqual(proc.returncode, 0, f"run_demo failed:\n{proc.stdout[-4000:]}")
        self.assertIn("SUCCEEDED", proc.stdout)
        for step in range(1, 9):
            self.assertIn(f"{step}/8 ", proc.stdout, f"progress line for step {step} missing")

        with open(os.path.join(out, "summary.json"), encoding="utf-8") as handle:
            summary = json.load(handle)
        self.assertTrue(summary["succeeded"])
        self.assertEqual((summary["nav"], summary["sim"]), (nav, sim))  # the stack that ran, as asked
        self.assertEqual(summary["exit_code"], 0)
        self.assertEqual(summary["failures"], [])
        self.assertEqual(summary["dispatcher_exit_code"], 0)
        mission = summary["mission"]
        self.assertEqual(mission["goals_total"], 2)
        self.assertEqual(mission["goals_succeeded"], 2)
        self.assertEqual(sorted(summary["robots"]), ["turtle_0", "turtle_1"])
        for name, robot in summary["robots"].items():
            # Each robot really drove (ground truth), planned, and stopped near the goal it reached.
            self.assertGreater(robot["driven_m"], 0.3, name)
            self.assertGreaterEqual(len(robot["planned_m"]), 1, name)
            if robot["last_goal_outcome"] == "SUCCEEDED":
                self.assertLess(robot["final_distance_to_last_goal_m"], 0.3, name)
        self.assertAlmostEqual(summary["map"]["resolution"], 0.05)
        method = str(rospy.get_param("~method", "")).strip() or "controlled"
        if not uav:  # (--uav's map is served live: its made_by is the map_generator's line)
            self.assertEqual(summary["map"]["made_by"]["method"], method)  # which segmentation made the map
            self.assertIn(f"map by {method}", proc.stdout)  # ... as the headline (and mission.png's title) says
        if method == "unet":  # the shipped checkpoint's road mask against the scene's true roads
            self.assertEqual(summary["map"]["made_by"]["checkpoint"], "roads_b8d4.pt")
            self.assertGreater(summary["map"]["free_space_iou"], 0.8)
        if uav:
            self.check_flight(summary, out)
        else:
            self.assertLess(abs(summary["map"]["scale_error_pct"]), 10.0)

        picture = cv2.imread(os.path.join(out, "mission.png"))
        self.assertIsNotNone(picture, "mission.png is missing or not an image")
        self.assertGreater(picture.shape[1], picture.shape[0])  # three panels side by side
        made = ("map_first.png", "map_final.png", "uav/uav_map.yaml") if uav else ("map.pgm", "map.yaml")
        for name in (*made, "robots.yaml", "mission.yaml", "demo.launch", "overhead.png"):
            self.assertTrue(os.path.isfile(os.path.join(out, name)), name)

        # Its own master: this suite's master never saw the robots ...
        ours = rosgraph.Master("/demo_end_to_end")
        self.assertNotEqual(summary["ros_master_uri"], rosgraph.get_master_uri())
        self.assertFalse(ours.hasParam("/nimblenav/fleet"))
        self.assertNotIn("/turtle_0/move_base/goal", [t for t, _ in ours.getPublishedTopics("")])
        # ... and the demo's master and every node it started are gone.
        port = int(summary["ros_master_uri"].rsplit(":", 1)[1].strip("/"))
        with socket.socket() as sock:
            self.assertNotEqual(sock.connect_ex(("127.0.0.1", port)), 0, "the demo's master still listens")
        self.assertEqual(processes_using_master(summary["ros_master_uri"]), [])


    def check_flight(self, summary: dict, out: str) -> None:
        """--uav: a flight with two captures, the poses from the picture, the map against the truth."""
        flight = summary["uav"]
        events = [e["event"] for e in flight["events"]]
        self.assertEqual(events[:2], ["hovering", "capture"])
        self.assertEqual(events.count("capture"), 2, events)  # the second one while the robots drive
        self.assertEqual(flight["maps_served"], 2)
        for name, pose in flight["poses_from_picture"].items():
            self.assertLess(pose["error_m"], 0.05, name)
        self.assertGreater(summary["map"]["free_space_iou"], 0.85)  # the capture's map against the arena's truth
        if flight["obstacle_xy"] is not None:  # the second map holds it
            self.assertLess(flight["map_final"]["free_cells"], flight["map_first"]["free_cells"])


if __name__ == "__main__":
    rospy.init_node("demo_end_to_end", anonymous=True)  # for its ~nav / ~sim parameters
    rostest.rosrun(PKG, "demo_end_to_end", DemoEndToEnd)
