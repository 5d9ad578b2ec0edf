#!/usr/bin/env python3
"""Fault: a robot's move_base is killed mid-goal and respawned; the dispatcher lets the robot rejoin.

turtle_0's move_base_node is killed (rosnode kill) two seconds into its first goal; roslaunch
starts it again (respawn). The dispatcher must drop turtle_0, take it back once its move_base is
back (an ``agent_back`` event), send the interrupted goal again (to turtle_0 or to turtle_1), give
turtle_0 goals after its return, and reach every goal of the mission.
"""
from __future__ import annotations

import json
import threading
import time
import unittest
from typing import Any, Dict, List, Tuple

import rosnode
import rospy
import rostest
from actionlib_msgs.msg import GoalStatusArray
from dispatcher_common import goals_by_id, read_summary, start_dispatcher
from std_msgs.msg import String

from nimblenav.faults import report_fault

KILLED = "turtle_0"
MISSION = {
    "name": "respawn", "goal_timeout_s": 90.0,
    "waypoints": {"turtle_0": [{"id": "r0_a", "x": 2.3, "y": 1.0}, {"id": "r0_b", "x": 1.2, "y": 2.0}],
                  "turtle_1": [{"id": "r1_a", "x": 2.8, "y": 2.6, "yaw": 3.1416},
                               {"id": "r1_b", "x": 3.6, "y": 1.6}]},
    "pool": [{"id": "p0", "x": 1.8, "y": 2.8}],
}


class Respawn(unittest.TestCase):
    def setUp(self) -> None:
        self.lock = threading.Lock()
        self.events: List[Tuple[float, Dict[str, Any]]] = []  # (wall time, event)
        rospy.Subscriber("/goal_dispatcher/progress", String, self._on_progress, queue_size=200)

    def _on_progress(self, msg: String) -> None:
        event = json.loads(msg.data)
        if event.get("event") != "progress":
            with self.lock:
                self.events.append((time.time(), event))

    def _wait(self, condition, timeout_s: float, what: str) -> None:
        deadline = time.time() + timeout_s
        while not condition():
            self.assertLess(time.time(), deadline, what)
            time.sleep(0.1)

    def _first(self, after: float, **match: Any) -> Tuple[float, Dict[str, Any]]:
        with self.lock:
            for t, event in self.events:
                if t >= after and all(event.get(k) == v for k, v in match.items()):
                    return t, event
        return -1.0, {}

    def test_killed_move_base_respawns_and_the_robot_rejoins(self):
        proc, summary_path = start_dispatcher(MISSION, {
            "agents": ["turtle_0", "turtle_1"], "server_wait_s": 40.0, "map_wait_s": 30.0,
            "server_lost_s": 0.5, "server_back_s": 1.0})

        def active() -> bool:
            msg = rospy.wait_for_message(f"/{KILLED}/move_base/status", GoalStatusArray, timeout=10.0)
            return any(s.status == 1 for s in msg.status_list)

        self._wait(active, 60.0, f"{KILLED} never started a goal")
        time.sleep(2.0)  # mid-goal
        with self.lock:
            running = [e["goal"] for _, e in self.events if e["event"] == "sent" and e["agent"] == KILLED][-1]
        killed_at = time.time()
        _, failed = rosnode.kill_nodes([f"/{KILLED}/move_base_node"])
        self.assertEqual(failed, [])
        try:
            log, _ = proc.communicate(timeout=120.0)
        except Exception:
            proc.kill()
            log, _ = proc.communicate()
            self.fail("the dispatcher did not end the mission within 120 s\n" + log)
        self.assertEqual(proc.returncode, 0, log)
        summary = read_summary(summary_path)
        self.assertIsNotNone(summary, log)
        goals = goals_by_id(summary)
        self.assertTrue(all(g["result"] == "SUCCEEDED" for g in goals.values()), goals)
        self.assertEqual(summary["dropped_agents"], [], "turtle_0 came back, so it is not dropped at the end")

        lost_t, _ = self._first(killed_at, event="agent_lost", agent=KILLED)
        back_t, back = self._first(killed_at, event="agent_back", agent=KILLED)
        self.assertGreater(lost_t, 0, f"no agent_lost for {KILLED}\n{log}")
        self.assertGreater(back_t, lost_t, f"no agent_back for {KILLED} after it was lost\n{log}")
        # the interrupted goal: its first try ended with the robot lost, a later one reached it
        history = goals[running]["history"]
        self.assertEqual(history[0]["agent"], KILLED, history)
        self.assertIn(history[0]["outcome"], ("AGENT_LOST", "LOST"), history)
        self.assertGreaterEqual(len(history), 2, history)
        self.assertEqual(history[-1]["outcome"], "SUCCEEDED", history)
        resent_t, resent = self._first(killed_at, event="sent", goal=running)
        self.assertGreater(resent_t, 0, f"{running} was not sent again after the kill")
        # after its return the respawned robot got goals again
        again_t, again = self._first(back_t, event="sent", agent=KILLED)
        self.assertGreater(again_t, 0, f"{KILLED} got no goal after it came back ({back})")
        after = goals[again["goal"]]["history"]
        self.assertIn((KILLED, "SUCCEEDED"), [(h["agent"], h["outcome"]) for h in after],
                      f"the goal sent to {KILLED} after its return was not reached by it: {after}")
        report_fault(f"fault move_base_respawn: agent back after {back_t - killed_at:.1f} s, goal {running} resent "
                     f"to {resent['agent']} after {resent_t - killed_at:.1f} s, {KILLED} sent {again['goal']} "
                     f"after its return, mission {len(goals)}/{len(goals)}")


if __name__ == "__main__":
    rospy.init_node("dispatcher_respawn_test")
    rostest.rosrun("nimblenav", "dispatcher_respawn", Respawn)
