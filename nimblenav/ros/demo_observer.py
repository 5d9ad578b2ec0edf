"""The demo's own ROS node: what it watches (map, ground truth, plans, estimates), the initial poses it
sends, and the master it asks about the graph. Used by :mod:`nimblenav.demo.run`.
"""
from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import threading
import time
from typing import Any, Callable, Dict, List, Optional, Sequence

import rosgraph
import rospy
from geometry_msgs.msg import PoseWithCovarianceStamped
from move_base_msgs.msg import MoveBaseActionGoal
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from std_msgs.msg import String, UInt32

from nimblenav.demo.plan import XY, RobotPlan, _distance
from nimblenav.demo.processes import wait_until
from nimblenav.demo.report import Recording, graph_dot
from nimblenav.io_utils import atomic_write_text
from nimblenav.ros.msg_conv import path_to_xy
from nimblenav.ros.set_initial_pose import initial_pose_msg, initialpose_topic, pose_matches

LOG = logging.getLogger("nimblenav.demo")
#: Initial poses must be confirmed this closely on amcl_pose (fake_localization: exactly).
POSE_XY_TOL, POSE_YAW_TOL = 0.05, 0.05
#: Driven-path samples closer than this to the previous one are dropped (m).
PATH_STEP_M = 0.01


class Master:
    """The demo's ROS master, asked over XML-RPC (it answers before any node exists)."""

    def __init__(self, uri: str) -> None:
        self.api = rosgraph.Master("/run_demo", master_uri=uri)

    def up(self) -> bool:
        try:
            self.api.getPid()
        except OSError:
            return False  # not listening yet
        return True

    def has_params(self, *names: str) -> bool:
        try:
            return all(self.api.hasParam(n) for n in names)
        except OSError:
            return False

    def system_state(self) -> Any:
        return self.api.getSystemState()


def start_node() -> None:
    """The demo's observer node (signals stay the demo's: it stops the stack itself)."""
    rospy.init_node("run_demo", disable_signals=True)


def stop_node() -> None:
    if rospy.core.is_initialized():
        rospy.signal_shutdown("demo finished")


class Recorder:
    """Subscribes to what the figure and the summary need, per robot, from the demo's own node."""

    def __init__(self, names: Sequence[str]) -> None:
        self.lock = threading.Lock()
        self.names = list(names)
        self.driven: Dict[str, List[XY]] = {n: [] for n in names}
        self.plans: Dict[str, List[List[XY]]] = {n: [] for n in names}
        self.want_plan: Dict[str, bool] = dict.fromkeys(names, False)
        self.estimates: Dict[str, object] = {}
        self.collisions: Dict[str, int] = {}
        self.map_seen = False
        self.goal_sent = False  # the dispatcher has sent a goal: the whole graph is connected
        self.subs = [rospy.Subscriber("/map", OccupancyGrid, self._on_map, queue_size=1),
                     rospy.Subscriber("/goal_dispatcher/progress", String, self._on_progress, queue_size=100)]
        for n in names:
            self.subs += [
                rospy.Subscriber(f"/{n}/base_pose_ground_truth", Odometry, self._on_truth, n, queue_size=50),
                rospy.Subscriber(f"/{n}/move_base/goal", MoveBaseActionGoal, self._on_goal, n, queue_size=10),
                rospy.Subscriber(f"/{n}/move_base_node/NavfnROS/plan", Path, self._on_plan, n, queue_size=10),
                rospy.Subscriber(f"/{n}/amcl_pose", PoseWithCovarianceStamped, self._on_estimate, n,
                                 queue_size=10),
                rospy.Subscriber(f"/{n}/collisions", UInt32, self._on_collisions, n, queue_size=10)]

    def _on_map(self, _msg: object) -> None:
        self.map_seen = True

    def _on_truth(self, msg, name: str) -> None:
        p = msg.pose.pose.position
        with self.lock:
            path = self.driven[name]
            if not path or _distance(path[-1], (p.x, p.y)) >= PATH_STEP_M:
                path.append((float(p.x), float(p.y)))

    def _on_goal(self, _msg: object, name: str) -> None:
        with self.lock:
            self.want_plan[name] = True  # the first plan after a new goal is that goal's plan

    def _on_plan(self, msg, name: str) -> None:
        if not msg.poses:
            return
        with self.lock:
            if self.want_plan[name]:
                self.plans[name].append(path_to_xy(msg))
                self.want_plan[name] = False

    def _on_estimate(self, msg, name: str) -> None:
        self.estimates[name] = msg

    def _on_collisions(self, msg, name: str) -> None:
        self.collisions[name] = int(msg.data)

    def _on_progress(self, msg) -> None:
        try:
            event = json.loads(msg.data)
        except ValueError:
            return
        kind = event.get("event")
        if kind == "sent":
            self.goal_sent = True
        if kind == "progress":
            return  # the 1 Hz snapshot: too chatty for the log
        fields = " ".join(f"{k}={v}" for k, v in event.items() if k not in ("event", "t"))
        LOG.info("   mission: %s %s", kind, fields)

    def recordings(self) -> Dict[str, Recording]:
        """A copy of what was recorded, per robot."""
        with self.lock:
            return {n: Recording(list(self.driven[n]), [list(p) for p in self.plans[n]],
                                      self.collisions.get(n)) for n in self.names}

    def close(self) -> None:
        for sub in self.subs:
            sub.unregister()

def localise(plans: Sequence[RobotPlan], recorder: Recorder, timeout: float,
             alive: Callable[[], Optional[str]]) -> List[str]:
    """Publish each robot's start as its initial pose until amcl_pose confirms it; unconfirmed names."""
    pubs = {p.name: rospy.Publisher(initialpose_topic(p.name), PoseWithCovarianceStamped, queue_size=1)
            for p in plans}
    wait_until(lambda: all(pub.get_num_connections() > 0 for pub in pubs.values()), timeout, alive)
    # Under /use_sim_time, "now" is 0 until the simulator's /clock ticks; rviz stamps a running clock.
    wait_until(lambda: not rospy.get_rostime().is_zero(), timeout, alive)
    pending = {p.name: p for p in plans}
    deadline = time.monotonic() + timeout
    while pending and time.monotonic() < deadline:
        for name, plan in pending.items():
            pubs[name].publish(initial_pose_msg(plan.start.x, plan.start.y, plan.start.yaw,
                                                stamp=rospy.Time.now()))

        def confirmed(name: str) -> bool:
            msg = recorder.estimates.get(name)
            p = pending[name].start
            return msg is not None and pose_matches(msg, p.x, p.y, p.yaw, POSE_XY_TOL, POSE_YAW_TOL)

        wait_until(lambda: all(confirmed(n) for n in pending), 2.0, alive)
        for name in [n for n in pending if confirmed(n)]:
            LOG.info("   %s localised at (%.2f, %.2f, %.2f rad)", name, pending[name].start.x,
                     pending[name].start.y, pending[name].start.yaw)
            del pending[name]
    for pub in pubs.values():
        pub.unregister()
    return sorted(pending)

class GraphSnapshot:
    """Writes the ROS graph once, as soon as the first goal is on its way (every node connected)."""

    def __init__(self, master: Master, recorder: Recorder, path: str) -> None:
        self.master, self.recorder, self.path = master, recorder, path
        self.done = False

    def tick(self) -> None:
        if self.done or not self.recorder.goal_sent:
            return
        self.done = True
        time.sleep(1.0)  # move_base's plan and cmd_vel connections follow the goal within a moment
        try:
            publishers, subscribers, _services = self.master.system_state()
        except OSError as exc:
            LOG.warning("   no ROS graph snapshot: %s", exc)
            return
        atomic_write_text(self.path, graph_dot(publishers, subscribers))
        LOG.info("   ROS graph (the paper's Fig. 13) written to %s", self.path)
        if shutil.which("dot"):  # Graphviz, where installed: the picture too
            png = os.path.splitext(self.path)[0] + ".png"
            result = subprocess.run(["dot", "-Tpng", self.path, "-o", png + ".tmp"], check=False,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=60)
            if result.returncode == 0:
                os.replace(png + ".tmp", png)  # atomic, as every output
                LOG.info("   ... and drawn as %s", png)
            else:
                LOG.warning("   Graphviz could not draw %s: %s", self.path, result.stderr.decode()[-300:])
