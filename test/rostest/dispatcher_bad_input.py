#!/usr/bin/env python3
"""Fault: malformed OccupancyGrids flooded on /map while the dispatcher runs a mission.

The test serves a good 10 m x 10 m map itself (latched), starts the dispatcher with ~check_map,
waits for the first goal, then publishes 200 malformed maps at 100 Hz (three kinds in turn). The
dispatcher must stay alive, never treat them as a map change, count them (``rejected_messages``
in its progress snapshots and its summary) and still reach every goal.
"""
from __future__ import annotations

import json
import threading
import time
import unittest
from typing import Any, Dict, List

import rospy
import rostest
from dispatcher_common import goals_by_id, read_summary, start_dispatcher
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import String

from nimblenav.faults import report_fault

FLOOD = 200
MISSION = {
    "name": "bad_input", "goal_timeout_s": 30.0,
    "waypoints": {"turtle_0": [{"id": "a0", "x": 0.0, "y": 3.0}, {"id": "a1", "x": 1.0, "y": 4.0}],
                  "turtle_1": [{"id": "b0", "x": 4.0, "y": 3.0}]},
    "pool": [{"id": "p0", "x": 2.0, "y": 1.0}],
}


def grid(width: int = 100, height: int = 100, resolution: float = 0.1) -> OccupancyGrid:
    msg = OccupancyGrid()
    msg.header.frame_id = "map"
    msg.info.width, msg.info.height, msg.info.resolution = width, height, resolution
    msg.info.origin.position.x = msg.info.origin.position.y = -5.0
    msg.info.origin.orientation.w = 1.0
    msg.data = [0] * (width * height)
    return msg


def malformed(i: int) -> OccupancyGrid:
    msg = grid()
    kind = i % 3
    if kind == 0:
        msg.data = msg.data[:-7]  # data length != width x height
    elif kind == 1:
        msg.info.resolution = 0.0
    else:
        msg.info.origin.position.x = float("nan")
    return msg


class BadInput(unittest.TestCase):
    def test_malformed_maps_are_rejected_and_counted(self):
        lock = threading.Lock()
        events: List[Dict[str, Any]] = []

        def on_progress(msg: String) -> None:
            with lock:
                events.append(json.loads(msg.data))

        rospy.Subscriber("/goal_dispatcher/progress", String, on_progress, queue_size=200)
        map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=FLOOD + 10, latch=True)
        map_pub.publish(grid())
        proc, summary_path = start_dispatcher(MISSION, {"agents": ["turtle_0", "turtle_1"], "server_wait_s": 20.0,
                                                        "map_wait_s": 10.0})
        deadline = time.time() + 30.0
        while not any(e.get("event") == "sent" for e in list(events)):
            self.assertIsNone(proc.poll(), "the dispatcher ended before sending a goal")
            self.assertLess(time.time(), deadline, "no goal was sent")
            time.sleep(0.1)
        rate = rospy.Rate(100)  # the test runs on wall time (no simulator here)
        t0 = time.time()
        for i in range(FLOOD):
            map_pub.publish(malformed(i))
            rate.sleep()
        flood_s = time.time() - t0
        time.sleep(1.5)  # a progress snapshot (1 Hz) after the flood
        self.assertIsNone(proc.poll(), "the dispatcher died under the flood of malformed maps")
        with lock:
            counted = [e["rejected_messages"] for e in events if e.get("event") == "progress"]
        self.assertTrue(counted and counted[-1] >= FLOOD * 0.9, f"snapshots counted {counted[-3:]} of {FLOOD}")
        map_pub.publish(grid())  # the good map again: latched for anyone who joins later
        log, _ = proc.communicate(timeout=60.0)
        self.assertEqual(proc.returncode, 0, log)
        summary = read_summary(summary_path)
        goals = goals_by_id(summary)
        self.assertTrue(all(g["result"] == "SUCCEEDED" for g in goals.values()), goals)
        rejected = summary["rejected_messages"]
        # queue_size 1 on the map topic may drop a few under a flood; each one it got is counted
        self.assertGreaterEqual(rejected, FLOOD * 0.9, log)
        self.assertLessEqual(rejected, FLOOD)
        with lock:
            kinds = [e.get("event") for e in events]
        self.assertNotIn("map_changed", kinds, "a malformed map was taken as a new map")
        self.assertIn("rejected a malformed map", log)
        self.assertLess(log.count("rejected a malformed map"), 10, "the warning is not throttled")
        report_fault(f"fault bad_input_dispatcher: {rejected} of {FLOOD} malformed maps rejected "
                     f"({flood_s:.1f} s flood), "
                     f"dispatcher alive, mission {sum(g['result'] == 'SUCCEEDED' for g in goals.values())}"
                     f"/{len(goals)}")


if __name__ == "__main__":
    rospy.init_node("dispatcher_bad_input_test")
    rostest.rosrun("nimblenav", "dispatcher_bad_input", BadInput)
