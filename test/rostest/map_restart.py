#!/usr/bin/env python3
"""Issue 19: the map source restarts while a robot drives; move_base keeps its costmap, then takes the new map.

map_restart.test serves a copy of maps/test/room.yaml through map.launch with respawn:=true. Once
turtle_0 drives toward its goal the test replaces the map file (atomically: image first, then the
YAML) by one with an obstacle on the robot's way and kills /map_server. While no map source
exists, the goal must stay active, the robot must keep moving and the global costmap must keep the
old map; after roslaunch's restart the costmap must show the obstacle, the plan must go around it,
and the goal must be reached.
"""
from __future__ import annotations

import math
import os
import shutil
import threading
import time
import unittest
from typing import List, Optional, Tuple

import actionlib
import numpy as np
import rosnode
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from map_update import cell_value, with_block
from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal
from nav_msgs.msg import OccupancyGrid, Odometry, Path

from nimblenav.faults import report_fault
from nimblenav.mapping.map_files import OCCUPIED, read_map, write_map
from nimblenav.ros.msg_conv import pose_stamped

NS = "/turtle_0"
GOAL = (3.6, 1.0)
OBSTACLE = (2.8, 1.0)   # 0.3 m square put on the robot's way by the second map
SIDE_M = 0.3


class MapRestart(unittest.TestCase):
    def setUp(self) -> None:
        self.lock = threading.Lock()
        self.xy: Optional[Tuple[float, float]] = None
        self.maps: List[Tuple[float, OccupancyGrid]] = []
        self.costmaps: List[Tuple[float, OccupancyGrid]] = []
        self.plans: List[Tuple[float, Path]] = []
        rospy.Subscriber(NS + "/base_pose_ground_truth", Odometry, self._on_pose, queue_size=1)
        rospy.Subscriber("/map", OccupancyGrid, self._store, callback_args=self.maps, queue_size=2)
        rospy.Subscriber(NS + "/move_base_node/global_costmap/costmap", OccupancyGrid, self._store,
                         callback_args=self.costmaps, queue_size=2)
        rospy.Subscriber(NS + "/move_base_node/NavfnROS/plan", Path, self._store, callback_args=self.plans,
                         queue_size=5)

    def _on_pose(self, msg: Odometry) -> None:
        with self.lock:
            self.xy = (msg.pose.pose.position.x, msg.pose.pose.position.y)

    def _store(self, msg, into: list) -> None:
        with self.lock:
            into.append((time.monotonic(), msg))
            del into[:-20]

    def _wait(self, condition, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if condition():
                    return
            time.sleep(0.02)
        self.fail(f"{what} within {timeout_s:g} s")

    def test_map_server_restart_while_driving(self) -> None:
        map_yaml = rospy.get_param("~map_yaml")
        # the launch's copy, in a directory of this run's own: gone with the test
        self.addCleanup(shutil.rmtree, os.path.dirname(map_yaml), ignore_errors=True)
        room = read_map(map_yaml)
        client = actionlib.SimpleActionClient(NS + "/move_base", MoveBaseAction)
        self.assertTrue(client.wait_for_server(rospy.Duration(60.0)), "move_base did not come up")
        self._wait(lambda: self.costmaps, 20.0, "no global costmap")
        with self.lock:
            wall = self._wall_cell(room)
            self.assertEqual(cell_value(self.costmaps[-1][1], *wall), 100, "the room's wall is not in the costmap")
            self.assertLess(cell_value(self.costmaps[-1][1], *OBSTACLE), 99, "the obstacle is there before")
        client.send_goal(MoveBaseGoal(target_pose=pose_stamped((GOAL[0], GOAL[1], 0.0), "map", rospy.Time.now())))
        self._wait(lambda: self.xy is not None and self.xy[0] > 1.1, 30.0, "the robot never started")
        # the second map, written where the map server reads it; then the map source goes away
        stem = os.path.join(os.path.dirname(map_yaml), "second")
        new = with_block(room, OBSTACLE, SIDE_M)
        image, yaml_path = write_map(stem, new.data, new.resolution, new.origin)
        os.replace(yaml_path, map_yaml)  # the same directory: map.yaml now names second.pgm
        with self.lock:
            maps_before, start_xy = len(self.maps), self.xy
        killed = time.monotonic()
        ok, failed = rosnode.kill_nodes(["/map_server"])
        self.assertEqual((ok, failed), (["/map_server"], []))
        self._wait(lambda: not rosnode.rosnode_ping("/map_server", max_count=1), 5.0, "/map_server still up")
        # down: the goal stays active, the robot drives on, the costmap keeps the old map
        time.sleep(0.5)
        self.assertEqual(client.get_state(), GoalStatus.ACTIVE, client.get_goal_status_text())
        with self.lock:
            during = [m for t, m in self.costmaps if t > killed + 0.3]
        self.assertTrue(during, "no global costmap while the map server was down")
        self.assertEqual(cell_value(during[-1], *wall), 100, "the costmap lost the old map's wall")
        # back: a new latched /map, and move_base's costmap shows the obstacle
        self._wait(lambda: len(self.maps) > maps_before, 30.0, "no /map from the restarted map server")
        with self.lock:
            back_at, new_map = self.maps[-1]
            moved = math.hypot(self.xy[0] - start_xy[0], self.xy[1] - start_xy[1])
            goal_state = client.get_state()
        self.assertEqual(cell_value(new_map, *OBSTACLE), 100, "the restarted map server did not read the new file")
        self.assertEqual(goal_state, GoalStatus.ACTIVE, "the goal ended while the map source was down")
        self.assertGreater(moved, 0.1, "the robot stopped while the map server was down")
        self._wait(lambda: any(t > back_at and cell_value(m, *OBSTACLE) == 100 for t, m in self.costmaps), 20.0,
                   "the global costmap did not take the new map")
        with self.lock:
            taken_at = next(t for t, m in self.costmaps if t > back_at and cell_value(m, *OBSTACLE) == 100)
        self._wait(lambda: any(t > taken_at and p.poses for t, p in self.plans), 20.0, "no plan on the new map")
        with self.lock:
            plan = next(p for t, p in self.plans if t > taken_at and p.poses)
        xy = np.array([(q.pose.position.x, q.pose.position.y) for q in plan.poses])
        inside = (np.abs(xy[:, 0] - OBSTACLE[0]) < SIDE_M / 2) & (np.abs(xy[:, 1] - OBSTACLE[1]) < SIDE_M / 2)
        self.assertFalse(inside.any(), "the plan on the new map crosses the obstacle")
        self.assertTrue(client.wait_for_result(rospy.Duration(60.0)), "the goal did not finish")
        self.assertEqual(client.get_state(), GoalStatus.SUCCEEDED, client.get_goal_status_text())
        self.assertTrue(os.path.exists(image))
        report_fault(f"fault map_source_restart: down {back_at - killed:.1f} s, robot kept driving ({moved:.2f} m "
                     f"covered meanwhile), new map taken after {taken_at - killed:.1f} s (costmap shows the new "
                     f"obstacle, plan goes round it), goal reached")

    @staticmethod
    def _wall_cell(room) -> Tuple[float, float]:
        """The centre of the first wall cell right of the goal on the goal's row (map coordinates)."""
        row = int((GOAL[1] - room.origin[1]) / room.resolution)
        col0 = int((GOAL[0] - room.origin[0]) / room.resolution)
        col = col0 + int(np.argmax(room.data[row, col0:] == OCCUPIED))
        return (room.origin[0] + (col + 0.5) * room.resolution, room.origin[1] + (row + 0.5) * room.resolution)


if __name__ == "__main__":
    rospy.init_node("map_restart_test")
    rostest.rosrun("nimblenav", "map_restart", MapRestart)
