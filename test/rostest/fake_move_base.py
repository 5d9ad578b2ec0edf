#!/usr/bin/env python3
"""A move_base whose behaviour a test controls, to exercise the goal dispatcher's failure handling.

Run it in a robot's namespace, named move_base_node. It offers the real interface the dispatcher
uses: the action ``move_base`` (MoveBaseAction, feedback ``base_position``), the service
``~make_plan`` (nav_msgs/GetPlan, a straight line; empty when the goal is in an obstacle). The
robot is a point that drives straight to the goal at ``~speed``; ``fake_pose`` (PoseStamped),
``goals_received`` and ``goals_cancelled`` (Int32), all latched, let the test see what it did.

Private parameters:
    ~start ([x, y], [0, 0]), ~speed (m/s, 1.0), ~frame_id ("map")
    ~obstacles ([[x, y, r], ...]): goals inside are ABORTED after ~abort_delay_s (1.0) with
        move_base's "Failed to find a valid plan. Even after executing recovery behaviors."
    ~hang (bool): goals stay ACTIVE for ever (move_base on stale sensor data)
    ~die_after_s (float, 0 = never): the process exits this long after its first goal starts
"""
from __future__ import annotations

import math
import os
import threading

import actionlib
import rospy
from geometry_msgs.msg import PoseStamped
from move_base_msgs.msg import MoveBaseAction, MoveBaseFeedback
from nav_msgs.srv import GetPlan, GetPlanResponse
from std_msgs.msg import Int32

from nimblenav.ros.msg_conv import pose_stamped

NO_PLAN = "Failed to find a valid plan. Even after executing recovery behaviors."


class FakeMoveBase:
    def __init__(self) -> None:
        start = rospy.get_param("~start", [0.0, 0.0])
        self.x, self.y = float(start[0]), float(start[1])
        self.speed = float(rospy.get_param("~speed", 1.0))
        self.frame = rospy.get_param("~frame_id", "map")
        self.obstacles = [tuple(map(float, o)) for o in rospy.get_param("~obstacles", [])]
        self.abort_delay = float(rospy.get_param("~abort_delay_s", 1.0))
        self.hang = bool(rospy.get_param("~hang", False))
        self.die_after = float(rospy.get_param("~die_after_s", 0.0))
        self.count = 0
        self.cancelled = 0
        self.lock = threading.Lock()
        self.pose_pub = rospy.Publisher("fake_pose", PoseStamped, queue_size=1, latch=True)
        self.count_pub = rospy.Publisher("goals_received", Int32, queue_size=1, latch=True)
        self.count_pub.publish(Int32(0))
        self.cancel_pub = rospy.Publisher("goals_cancelled", Int32, queue_size=1, latch=True)
        self.cancel_pub.publish(Int32(0))
        self.publish_pose()
        rospy.Service("~make_plan", GetPlan, self.make_plan)
        self.server = actionlib.SimpleActionServer("move_base", MoveBaseAction, self.execute, auto_start=False)
        self.server.start()

    def blocked(self, x: float, y: float) -> bool:
        return any(math.hypot(x - ox, y - oy) <= r for ox, oy, r in self.obstacles)

    def pose(self) -> PoseStamped:
        return pose_stamped((self.x, self.y, 0.0), self.frame, rospy.Time.now())

    def publish_pose(self) -> None:
        self.pose_pub.publish(self.pose())

    def make_plan(self, req) -> GetPlanResponse:
        resp = GetPlanResponse()
        gx, gy = req.goal.pose.position.x, req.goal.pose.position.y
        if self.blocked(gx, gy):
            return resp
        sx, sy = self.x, self.y
        if req.start.header.frame_id:
            sx, sy = req.start.pose.position.x, req.start.pose.position.y
        steps = max(1, int(math.hypot(gx - sx, gy - sy) / 0.1))
        for i in range(steps + 1):
            resp.plan.poses.append(pose_stamped((sx + (gx - sx) * i / steps, sy + (gy - sy) * i / steps, 0.0),
                                                self.frame, rospy.Time()))
        resp.plan.header.frame_id = self.frame
        return resp

    def execute(self, goal) -> None:
        with self.lock:
            self.count += 1
            self.count_pub.publish(Int32(self.count))
        if self.die_after > 0:
            threading.Timer(self.die_after, lambda: os._exit(1)).start()
            self.die_after = 0.0
        gx, gy = goal.target_pose.pose.position.x, goal.target_pose.pose.position.y
        q = goal.target_pose.pose.orientation
        if not math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, abs_tol=1e-3):
            self.server.set_aborted(text="Aborting on goal because it was sent with an invalid quaternion")
            return
        rate = rospy.Rate(20)
        started = rospy.get_time()
        while not rospy.is_shutdown():
            if self.server.is_preempt_requested():
                self.cancelled += 1
                self.cancel_pub.publish(Int32(self.cancelled))
                self.server.set_preempted(text="canceled")
                return
            if self.blocked(gx, gy) and rospy.get_time() - started >= self.abort_delay:
                self.server.set_aborted(text=NO_PLAN)
                return
            if not self.hang and not self.blocked(gx, gy):
                dist = math.hypot(gx - self.x, gy - self.y)
                step = self.speed / 20.0
                if dist <= step:
                    self.x, self.y = gx, gy
                    self.publish_pose()
                    self.server.set_succeeded(text="Goal reached.")
                    return
                self.x += (gx - self.x) * step / dist
                self.y += (gy - self.y) * step / dist
                self.publish_pose()
            self.server.publish_feedback(MoveBaseFeedback(base_position=self.pose()))
            rate.sleep()


if __name__ == "__main__":
    rospy.init_node("move_base_node")
    FakeMoveBase()
    rospy.spin()
