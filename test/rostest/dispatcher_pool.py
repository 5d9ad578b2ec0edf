#!/usr/bin/env python3
"""Suite 2: a pool of six goals shared by three robots is completed, each goal once."""
from __future__ import annotations

import collections
import unittest

import rospy
import rostest
from dispatcher_common import run_dispatcher

AGENTS = ["turtle_0", "turtle_1", "turtle_2"]


class Pool(unittest.TestCase):
    def test_pool_completed_each_goal_once(self):
        with open(rospy.get_param("~mission"), encoding="utf-8") as handle:
            mission = handle.read()
        code, log, summary = run_dispatcher(mission, {"agents": AGENTS, "server_wait_s": 40.0,
                                                      "map_wait_s": 30.0}, timeout_s=130.0)
        self.assertIsNotNone(summary, log)
        self.assertEqual(code, 0, log)
        goals = summary["goals"]
        self.assertEqual(sorted(g["goal"] for g in goals), [f"p{i}" for i in range(6)])
        for goal in goals:
            self.assertEqual(goal["result"], "SUCCEEDED", goal)
            self.assertEqual(goal["attempts"], 1, f"{goal['goal']} was sent more than once: {goal['history']}")
            self.assertIn(goal["agent"], AGENTS)
        # The work was shared: every robot completed at least one goal.
        per_agent = collections.Counter(g["agent"] for g in goals)
        self.assertEqual(set(per_agent), set(AGENTS), per_agent)
        sent = [line for line in log.splitlines() if "] sent goal=" in line]
        self.assertEqual(len(sent), 6, "\n".join(sent))


if __name__ == "__main__":
    rospy.init_node("dispatcher_pool_test")
    rostest.rosrun("nimblenav", "dispatcher_pool", Pool)
