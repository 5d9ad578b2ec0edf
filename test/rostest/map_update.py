#!/usr/bin/env python3
"""Issue 17: a new /map replaces the map while a robot drives; its costmap, plan and mission follow."""
from __future__ import annotations

import threading
import time
import unittest
from typing import List, Optional

import numpy as np
import rospy
import rostest
from dispatcher_common import goals_by_id, read_summary, start_dispatcher
from nav_msgs.msg import OccupancyGrid, Odometry, Path

from nimblenav.mapping.map_files import OCCUPIED, OccupancyMap, read_map
from nimblenav.ros.msg_conv import grid_from_msg, occupancy_map_to_msg

NS = "/turtle_0"
ON_THE_WAY = (2.2, 1.0)   # centre of the new 0.3 m obstacle between the robot and its first goal
BLOCKED = (3.4, 2.6)      # the second waypoint, under a new 0.4 m obstacle
MISSION = {
    "name": "map_update", "max_attempts": 1, "goal_timeout_s": 60.0,
    "waypoints": {"turtle_0": [{"id": "around", "x": 3.4, "y": 1.0},
                               {"id": "blocked", "x": BLOCKED[0], "y": BLOCKED[1]}]},
}


def with_block(occ: OccupancyMap, centre: tuple, side_m: float) -> OccupancyMap:
    """``occ`` with an occupied square of ``side_m`` centred on ``centre`` (a copy)."""
    data = occ.data.copy()
    res = occ.resolution
    c0, c1 = (int(round((centre[0] - side_m / 2 - occ.origin[0]) / res)),
              int(round((centre[0] + side_m / 2 - occ.origin[0]) / res)))
    r0, r1 = (int(round((centre[1] - side_m / 2 - occ.origin[1]) / res)),
              int(round((centre[1] + side_m / 2 - occ.origin[1]) / res)))
    data[r0:r1, c0:c1] = OCCUPIED
    return OccupancyMap(data=data, resolution=res, origin=occ.origin)


def cell_value(msg: OccupancyGrid, x: float, y: float) -> int:
    col = int((x - msg.info.origin.position.x) / msg.info.resolution)
    row = int((y - msg.info.origin.position.y) / msg.info.resolution)
    return int(grid_from_msg(msg)[row, col])


class MapUpdate(unittest.TestCase):
    def setUp(self) -> None:
        self.lock = threading.Lock()
        self.x: Optional[float] = None
        self.plans: List[Path] = []
        self.changed_at: Optional[float] = None
        rospy.Subscriber(NS + "/base_pose_ground_truth", Odometry, self._on_pose, queue_size=1)
        rospy.Subscriber(NS + "/move_base_node/NavfnROS/plan", Path, self._on_plan, queue_size=5)
        self.map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)

    def _on_pose(self, msg: Odometry) -> None:
        with self.lock:
            self.x = msg.pose.pose.position.x

    def _on_plan(self, msg: Path) -> None:
        with self.lock:
            self.plans.append(msg)

    def test_new_map_replans_and_fails_the_blocked_goal(self) -> None:
        room = read_map(rospy.get_param("~map_yaml"))
        new_map = with_block(with_block(room, ON_THE_WAY, 0.3), BLOCKED, 0.4)
        proc, summary_path = start_dispatcher(MISSION, {"agents": ["turtle_0"], "server_wait_s": 40.0,
                                                        "map_wait_s": 30.0})
        try:
            # Wait until the robot drives toward its first goal, then replace the map.
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and proc.poll() is None:
                with self.lock:
                    if self.x is not None and self.x > 1.1:
                        break
                time.sleep(0.05)
            self.assertIsNotNone(self.x, "no ground truth pose from the simulator")
            self.assertGreater(self.x, 1.1, "the robot never started toward its first goal")
            before = rospy.wait_for_message(NS + "/move_base_node/global_costmap/costmap", OccupancyGrid, 20)
            self.assertLess(cell_value(before, *ON_THE_WAY), 99, "the obstacle is there before the map change")
            self.map_pub.publish(occupancy_map_to_msg(new_map, "map"))
            changed = rospy.get_time()
            time.sleep(2.0)
            # A fresh subscriber gets the whole costmap (the real publisher sends it on subscription).
            after = rospy.wait_for_message(NS + "/move_base_node/global_costmap/costmap", OccupancyGrid, 20)
            self.assertEqual(cell_value(after, *ON_THE_WAY), 100, "the global costmap did not take the new map")
            self.assertEqual(cell_value(after, *BLOCKED), 100)
            with self.lock:
                later = [p for p in self.plans if p.header.stamp.to_sec() > changed + 0.5 and p.poses]
            self.assertTrue(later, "no global plan was made after the map change")
            xy = np.array([(p.pose.position.x, p.pose.position.y) for p in later[-1].poses])
            inside = (np.abs(xy[:, 0] - ON_THE_WAY[0]) < 0.15) & (np.abs(xy[:, 1] - ON_THE_WAY[1]) < 0.15)
            self.assertFalse(inside.any(), "the plan after the change crosses the new obstacle")
            log, _ = proc.communicate(timeout=60.0)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        summary = read_summary(summary_path)
        self.assertIsNotNone(summary, log)
        self.assertEqual(proc.returncode, 1, "a mission with a failed goal exits 1\n" + log)
        goals = goals_by_id(summary)
        self.assertEqual(goals["around"]["result"], "SUCCEEDED", goals["around"])
        blocked = goals["blocked"]
        self.assertEqual((blocked["result"], blocked["attempts"]), ("MAP_CHANGED", 0), blocked)
        self.assertIn("the new map (from /map, received at", blocked["text"])
        self.assertIn("lies in an obstacle", blocked["text"])
        self.assertIn("the map on /map changed", log)


if __name__ == "__main__":
    rospy.init_node("map_update_test")
    rostest.rosrun("nimblenav", "map_update", MapUpdate)
