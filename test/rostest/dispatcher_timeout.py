#!/usr/bin/env python3
"""The endless-ACTIVE case ends by the dispatcher's timeout; SIGINT cancels the running goals."""
from __future__ import annotations

import signal
import time
import unittest

import rospy
import rostest
from dispatcher_common import goals_by_id, read_summary, run_dispatcher, start_dispatcher
from std_msgs.msg import Int32

PARAMS = {"agents": ["turtle_0"], "check_map": False, "server_wait_s": 20.0, "cancel_wait_s": 1.0}


def counter(topic: str) -> int:
    return rospy.wait_for_message(topic, Int32, timeout=10.0).data


class TimeoutAndShutdown(unittest.TestCase):
    def test_a_timeout_cancels_and_retries_then_reports(self):
        mission = {"name": "hang", "goal_timeout_s": 1.5, "max_attempts": 2,
                   "waypoints": {"turtle_0": [{"id": "stuck", "x": 2.0, "y": 0.0}]}}
        cancels_before = counter("/turtle_0/goals_cancelled")
        code, log, summary = run_dispatcher(mission, PARAMS, timeout_s=40.0)
        self.assertEqual(code, 1, log)
        stuck = goals_by_id(summary)["stuck"]
        self.assertEqual(stuck["result"], "TIMEOUT", stuck)
        self.assertEqual([h["outcome"] for h in stuck["history"]], ["TIMEOUT", "TIMEOUT"])
        self.assertIn("timeout of 1.5 s", stuck["text"])
        deadline = time.time() + 5.0
        while counter("/turtle_0/goals_cancelled") < cancels_before + 2 and time.time() < deadline:
            time.sleep(0.1)
        self.assertEqual(counter("/turtle_0/goals_cancelled"), cancels_before + 2,
                         "each timed-out goal must be cancelled on move_base")

    def test_b_shutdown_cancels_running_goal(self):
        mission = {"name": "interrupted", "goal_timeout_s": 60.0,
                   "waypoints": {"turtle_0": [{"id": "long", "x": 2.0, "y": 0.0}]}}
        received = counter("/turtle_0/goals_received")
        cancels_before = counter("/turtle_0/goals_cancelled")
        proc, summary_path = start_dispatcher(mission, PARAMS, name="interrupted_dispatcher")
        deadline = time.time() + 20.0
        while counter("/turtle_0/goals_received") <= received and time.time() < deadline:
            time.sleep(0.1)
        self.assertGreater(counter("/turtle_0/goals_received"), received, "the goal was never sent")
        proc.send_signal(signal.SIGINT)
        log, _ = proc.communicate(timeout=20.0)
        self.assertNotEqual(proc.returncode, 0, log)
        self.assertIn("cancelled the goals of turtle_0", log)
        deadline = time.time() + 5.0
        while counter("/turtle_0/goals_cancelled") <= cancels_before and time.time() < deadline:
            time.sleep(0.1)
        self.assertEqual(counter("/turtle_0/goals_cancelled"), cancels_before + 1, log)
        summary = read_summary(summary_path)  # interrupted: the summary says so
        self.assertIsNotNone(summary, log)
        self.assertFalse(summary["succeeded"])
        self.assertEqual(summary["stopped_reason"], "dispatcher shut down")
        self.assertEqual(goals_by_id(summary)["long"]["result"], "CANCELLED")


if __name__ == "__main__":
    rospy.init_node("dispatcher_timeout_test")
    rostest.rosrun("nimblenav", "dispatcher_timeout", TimeoutAndShutdown)
