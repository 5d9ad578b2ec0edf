#!/usr/bin/env python3
"""Issue 19: a flood of bad goals and malformed messages at move_base; each refused, the node unharmed.

turtle_0 (move_base_bad_input.test, corridor map) drives to a valid goal while 200 bad goals arrive
on the three ways in (an actionlib client, the raw ``move_base/goal`` topic, ``move_base_simple/goal``)
and malformed ``initialpose`` messages reach fake_localization. Each bad action goal must end
ABORTED with a text naming its problem, the valid goal must still be reached, goals off the map must
fail as the real node's do, and move_base must be the same process afterwards, reaching another goal.
"""
from __future__ import annotations

import math
import os
import sys
import threading
import time
import unittest
import xmlrpc.client
from typing import Dict, List, Tuple

import actionlib
import rosgraph
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from move_base_msgs.msg import MoveBaseAction, MoveBaseActionGoal, MoveBaseActionResult, MoveBaseGoal
from std_msgs.msg import UInt32

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from move_base_common import STATE_NAMES, ground_truth, make_goal  # noqa: E402

from nimblenav.faults import report_fault

NS = "turtle_0"
NODE = f"/{NS}/move_base_node"
VALID = (2.6, 2.6)      # driven to during the flood
BACK = (1.2, 1.2)       # the goal after the flood
OFF_MAP = ((20.0, 20.0), (1e9, -1e9))
NO_PLAN = "Failed to find a valid plan. Even after executing recovery behaviors."
FLOOD = 200
INF, NAN = float("inf"), float("nan")

#: kind -> ((x, y), quaternion, frame, header stamp offset s, words the abort text must hold)
BAD = {
    "nan_position": ((NAN, 1.0), (0.0, 0.0, 0.0, 1.0), "map", 0.0, "non-finite position"),
    "inf_position": ((1.0, INF), (0.0, 0.0, 0.0, 1.0), "map", 0.0, "non-finite position"),
    "zero_quaternion": ((2.0, 1.0), (0.0, 0.0, 0.0, 0.0), "map", 0.0, "invalid quaternion"),
    "nan_quaternion": ((2.0, 1.0), (0.0, 0.0, NAN, 1.0), "map", 0.0, "invalid quaternion"),
    "tilted_quaternion": ((2.0, 1.0), (1.0, 0.0, 0.0, 0.0), "map", 0.0, "invalid quaternion"),
    "unknown_frame": ((2.0, 1.0), (0.0, 0.0, 0.0, 1.0), "nowhere", 0.0, "cannot be transformed"),
    "empty_frame": ((2.0, 1.0), (0.0, 0.0, 0.0, 1.0), "", 0.0, "cannot be transformed"),
    "future_frame": ((0.5, 0.0), (0.0, 0.0, 0.0, 1.0), f"{NS}/odom", 1000.0, "in the future"),
}
KINDS = sorted(BAD)
FUTURE_ID = "future_goal_id"  # a valid pose whose goal_id is stamped 1000 s ahead (raw topic only)
WORDS = {**{k: v[4] for k, v in BAD.items()}, FUTURE_ID: "goal_id is stamped"}


def bad_pose(kind: str) -> PoseStamped:
    (x, y), q, frame, ahead, _ = BAD[kind]
    pose = make_goal(0.0, 0.0, frame=frame, quaternion=q).target_pose
    pose.pose.position.x, pose.pose.position.y = x, y
    pose.header.stamp = rospy.Time.now() + rospy.Duration.from_sec(ahead)
    return pose


def node_pid(name: str) -> int:
    """The pid a node reports over its XML-RPC API (same pid = not restarted)."""
    uri = rosgraph.Master("/move_base_bad_input").lookupNode(name)
    code, _, pid = xmlrpc.client.ServerProxy(uri).getPid("/move_base_bad_input")
    if code != 1:
        raise AssertionError(f"{name} did not answer getPid")
    return int(pid)


class BadInput(unittest.TestCase):
    def setUp(self) -> None:
        self.lock = threading.Lock()
        self.results: Dict[str, Tuple[int, str]] = {}
        self.rejected_total = -1
        rospy.Subscriber(f"/{NS}/move_base/result", MoveBaseActionResult, self._on_result, queue_size=2000)
        rospy.Subscriber(f"{NODE}/rejected_goals", UInt32, self._on_rejected, queue_size=10)
        self.raw_pub = rospy.Publisher(f"/{NS}/move_base/goal", MoveBaseActionGoal, queue_size=1000)
        self.simple_pub = rospy.Publisher(f"/{NS}/move_base_simple/goal", PoseStamped, queue_size=1000)
        self.initial_pub = rospy.Publisher(f"/{NS}/initialpose", PoseWithCovarianceStamped, queue_size=100)
        self.valid = actionlib.SimpleActionClient(f"/{NS}/move_base", MoveBaseAction)
        self.assertTrue(self.valid.wait_for_server(rospy.Duration(60.0)), "move_base did not come up")
        self.flooder = actionlib.ActionClient(f"/{NS}/move_base", MoveBaseAction)  # tracks many goals
        self.assertTrue(self.flooder.wait_for_server(rospy.Duration(10.0)))
        time.sleep(1.0)  # the publishers' connections

    def _on_result(self, msg: MoveBaseActionResult) -> None:
        with self.lock:
            self.results[msg.status.goal_id.id] = (msg.status.status, msg.status.text)

    def _on_rejected(self, msg: UInt32) -> None:
        with self.lock:
            self.rejected_total = msg.data

    def _raw(self, gid: str, pose: PoseStamped, id_ahead_s: float = 0.0) -> None:
        msg = MoveBaseActionGoal()
        msg.header.stamp = rospy.Time.now()
        msg.goal_id.stamp = msg.header.stamp + rospy.Duration.from_sec(id_ahead_s)
        msg.goal_id.id, msg.goal.target_pose = gid, pose
        self.raw_pub.publish(msg)

    def _flood(self) -> Tuple[Dict[str, str], List, int]:
        """FLOOD bad goals, round robin over the kinds and the three ways in.

        Returns (goal id -> kind for the topic goals, [(client handle, kind)], simple goals sent).
        """
        raw: Dict[str, str] = {}
        handles = []
        simple = 0
        for i in range(FLOOD):
            kind, way = KINDS[i % len(KINDS)], (i // len(KINDS)) % 3
            if way == 0:
                handles.append((self.flooder.send_goal(MoveBaseGoal(target_pose=bad_pose(kind))), kind))
            elif way == 1:
                if i % 5 == 0:  # a valid pose under a goal_id from the future
                    kind, pose, ahead = FUTURE_ID, make_goal(*VALID).target_pose, 1000.0
                else:
                    pose, ahead = bad_pose(kind), 0.0
                raw[f"flood-raw-{i}"] = kind
                self._raw(f"flood-raw-{i}", pose, ahead)
            else:
                self.simple_pub.publish(bad_pose(kind))
                simple += 1
            if i % 10 == 0:  # malformed initial poses between the goals
                bad = PoseWithCovarianceStamped()
                bad.header.frame_id, bad.header.stamp = "map", rospy.Time.now()
                bad.pose.pose.position.x = NAN if i % 20 == 0 else 1.0  # else the all-zero quaternion
                self.initial_pub.publish(bad)
            time.sleep(0.002)  # several hundred goals per second
        return raw, handles, simple

    def _check_answers(self, raw: Dict[str, str], handles: List, simple: int) -> Tuple[Dict[str, int], int, int]:
        """Every flood goal answered ABORTED with its reason and counted; (kinds, answered, simple answered)."""
        # every goal sent through actionlib or the raw topic is answered, ABORTED, with its reason
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            with self.lock:
                done = all(h.get_comm_state() == actionlib.CommState.DONE for h, _ in handles)
                if done and all(gid in self.results for gid in raw):
                    break
            time.sleep(0.1)
        kinds: Dict[str, int] = {}
        for handle, kind in handles:
            self.assertEqual(handle.get_goal_status(), GoalStatus.ABORTED, kind)
            self.assertIn(WORDS[kind], handle.get_goal_status_text(), kind)
            kinds[kind] = kinds.get(kind, 0) + 1
        with self.lock:
            results = dict(self.results)
        for gid, kind in raw.items():
            self.assertIn(gid, results, f"{kind} goal {gid} never answered")
            state, text = results[gid]
            self.assertEqual(state, GoalStatus.ABORTED, f"{kind}: {STATE_NAMES.get(state)} {text!r}")
            self.assertIn(WORDS[kind], text, kind)
            kinds[kind] = kinds.get(kind, 0) + 1
        # move_base_simple/goal has a queue of 1, as the real node's: a flood may drop some there,
        # but each that arrives is refused, with its reason, and counted
        ours = {h.comm_state_machine.action_goal.goal_id.id for h, _ in handles} | set(raw)
        simple_results = [(s, t) for gid, (s, t) in results.items() if gid not in ours]
        self.assertTrue(simple_results, "no move_base_simple/goal was answered")
        self.assertTrue(all(s == GoalStatus.ABORTED and "Aborting on goal" in t for s, t in simple_results),
                        simple_results[:5])
        self.assertLessEqual(len(simple_results), simple)
        answered = len(handles) + len(raw) + len(simple_results)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and self.rejected_total != answered:
            time.sleep(0.1)
        self.assertEqual(self.rejected_total, answered, "~rejected_goals does not count every refused goal")
        return kinds, answered, len(simple_results)

    def test_flood_of_bad_goals(self) -> None:
        pid = node_pid(NODE)
        start = ground_truth(NS)
        self.valid.send_goal(make_goal(*VALID))
        time.sleep(1.0)
        t0 = time.monotonic()
        raw, handles, simple = self._flood()
        flood_s = time.monotonic() - t0
        kinds, answered, simple_answered = self._check_answers(raw, handles, simple)
        # the valid goal was never preempted by the flood, and is reached
        self.assertTrue(self.valid.wait_for_result(rospy.Duration(40.0)), "the valid goal did not finish")
        self.assertEqual(self.valid.get_state(), GoalStatus.SUCCEEDED, self.valid.get_goal_status_text())
        x, y, _ = ground_truth(NS)
        self.assertLess(math.hypot(x - VALID[0], y - VALID[1]), 0.35)
        self.assertGreater(math.hypot(x - start[0], y - start[1]), 1.5)
        # goals off the map are accepted and fail as the real move_base's do
        for gx, gy in OFF_MAP:
            self.valid.send_goal(make_goal(gx, gy))
            self.assertTrue(self.valid.wait_for_result(rospy.Duration(30.0)))
            self.assertEqual(self.valid.get_state(), GoalStatus.ABORTED, self.valid.get_goal_status_text())
            self.assertEqual(self.valid.get_goal_status_text(), NO_PLAN)
        # same process, and it still navigates; the malformed initial poses moved nothing
        self.assertEqual(node_pid(NODE), pid, "move_base was restarted")
        t1 = time.monotonic()
        self.valid.send_goal(make_goal(*BACK))
        self.assertTrue(self.valid.wait_for_result(rospy.Duration(40.0)))
        self.assertEqual(self.valid.get_state(), GoalStatus.SUCCEEDED, self.valid.get_goal_status_text())
        reached_s = time.monotonic() - t1
        amcl = rospy.wait_for_message(f"/{NS}/amcl_pose", PoseWithCovarianceStamped, 5.0).pose.pose.position
        x, y, _ = ground_truth(NS)
        self.assertLess(math.hypot(amcl.x - x, amcl.y - y), 0.2, "a malformed initialpose moved the estimate")
        self.assertEqual(node_pid(NODE), pid)
        summary = ", ".join(f"{k} {n}" for k, n in sorted(kinds.items()))
        report_fault(f"fault bad_goals_move_base: {answered} bad goals rejected in {flood_s:.1f} s "
                     f"({len(handles)} actionlib, {len(raw)} raw topic, {simple_answered} of {simple} simple; "
                     f"{summary}), {FLOOD // 10} malformed initialpose ignored, valid goal kept and reached, "
                     f"{len(OFF_MAP)} off-map goals aborted after recovery, move_base alive (pid {pid}), "
                     f"valid goal reached in {reached_s:.1f} s")


if __name__ == "__main__":
    rospy.init_node("move_base_bad_input")
    rostest.rosrun("nimblenav", "move_base_bad_input", BadInput)
