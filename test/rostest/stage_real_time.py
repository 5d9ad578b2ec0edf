#!/usr/bin/env python3
"""rostest node for stage_real_time.test: headless Stage's sim clock against the wall clock."""
from __future__ import annotations

import threading
import time
import unittest
from typing import List, Tuple

import rospy
import rostest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock

#: Wall seconds the factor is measured over (after Stage's first tick).
WINDOW_S = 20.0


class StageRealTime(unittest.TestCase):
    def test_sim_clock_keeps_real_time(self) -> None:
        samples: List[Tuple[float, float]] = []
        lock = threading.Lock()

        def on_clock(msg: Clock) -> None:
            with lock:
                samples.append((time.monotonic(), msg.clock.to_sec()))

        rospy.Subscriber("/clock", Clock, on_clock, queue_size=50)
        rospy.wait_for_message("/turtle_0/base_pose_ground_truth", Odometry, timeout=40.0)
        # a robot turning in place: Stage updates a moving model every step
        cmd = rospy.Publisher("/turtle_0/cmd_vel", Twist, queue_size=1)
        twist = Twist()
        twist.angular.z = 0.5
        with lock:
            samples.clear()
        end = time.monotonic() + WINDOW_S
        while time.monotonic() < end:
            cmd.publish(twist)
            time.sleep(0.1)
        cmd.publish(Twist())
        with lock:
            got = list(samples)
        self.assertGreater(len(got), 20, "too few /clock messages from Stage")
        (w0, s0), (w1, s1) = got[0], got[-1]
        factor = (s1 - s0) / (w1 - w0)
        steps = sorted(b[1] - a[1] for a, b in zip(got, got[1:]))
        print(f"stage real-time factor: {factor:.3f} over {w1 - w0:.1f} s wall "
              f"({len(got)} /clock messages, median step {steps[len(steps) // 2]:.3f} s)")
        self.assertGreater(factor, 0.9, f"Stage ran slower than real time: factor {factor:.3f}")
        self.assertLess(factor, 1.1, f"Stage raced ahead of real time: factor {factor:.3f}")


if __name__ == "__main__":
    rospy.init_node("stage_real_time")
    rostest.rosrun("nimblenav", "stage_real_time", StageRealTime)
