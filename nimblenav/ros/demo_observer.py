"""The demo's own ROS node: what it watches (map, ground truth, plans, estimates), the initial poses it
sends, and the master it asks about the graph. Used by :mod:`nimblenav.demo.run`.
"""
from __future__ import annotations

import json
import logging
import math
import os
import shutil
import subprocess
import threading
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import rosgraph
import rospy
from geometry_msgs.msg import PointStamped, PoseWithCovarianceStamped
from move_base_msgs.msg import MoveBaseActionGoal
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from std_msgs.msg import Bool, Float64, String, UInt32
from std_srvs.srv import Trigger

from nimblenav.demo.plan import XY, RobotPlan, _distance
from nimblenav.demo.processes import StackError, wait_until
from nimblenav.demo.report import Recording, graph_dot
from nimblenav.io_utils import atomic_write_text
from nimblenav.ros.msg_conv import path_to_xy, quaternion_to_yaw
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
        self.map_count = 0
        self.last_map: Optional[OccupancyGrid] = None
        self.goal_sent = False  # the dispatcher has sent a goal: the whole graph is connected
        self.goals_succeeded = 0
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

    def _on_map(self, msg: OccupancyGrid) -> None:
        with self.lock:
            if self.map_seen:  # a new map: each robot's next plan is its replan on it
                self.want_plan = dict.fromkeys(self.names, True)
            self.map_seen, self.last_map = True, msg
            self.map_count += 1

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
        if kind == "attempt_end" and event.get("outcome") == "SUCCEEDED":
            self.goals_succeeded += 1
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

class Flight:
    """The fake drone flown through uav_bridge's services, and what its pictures gave the fleet."""

    def __init__(self, plans: Sequence[RobotPlan], recorder: Recorder) -> None:
        self.plans, self.recorder = list(plans), recorder
        self.started = time.monotonic()
        self.link_up = False
        self.altitude: Optional[float] = None
        self.gsd: Optional[float] = None
        self.status: Dict[str, str] = {}
        self.initial: Dict[str, PoseWithCovarianceStamped] = {}
        self.events: List[Dict[str, Any]] = []
        self.subs = [rospy.Subscriber("/uav_bridge/link_up", Bool, self._set, "link_up", queue_size=1),
                     rospy.Subscriber("/uav_bridge/altitude", Float64, self._set, "altitude", queue_size=1),
                     rospy.Subscriber("/uav_bridge/gsd", Float64, self._set, "gsd", queue_size=1)]
        for node in ("map_generator", "marker_localizer"):
            self.subs.append(rospy.Subscriber(f"/{node}/status", String, self._on_status, node, queue_size=5))
        for plan in plans:
            self.subs.append(rospy.Subscriber(initialpose_topic(plan.name), PoseWithCovarianceStamped,
                                              self._on_initial, plan.name, queue_size=5))
        self.obstacle_pub = rospy.Publisher("/sim_camera/obstacle", PointStamped, queue_size=1, latch=True)

    def _set(self, msg: Any, field: str) -> None:
        setattr(self, field, msg.data)

    def _on_status(self, msg: String, node: str) -> None:
        self.status[node] = msg.data

    def _on_initial(self, msg: PoseWithCovarianceStamped, name: str) -> None:
        self.initial[name] = msg

    def _event(self, what: str, **fields: Any) -> None:
        self.events.append({"t": round(time.monotonic() - self.started, 2), "event": what, **fields})
        LOG.info("   flight: %s %s", what, " ".join(f"{k}={v}" for k, v in fields.items()))

    def _trigger(self, service: str, timeout: float) -> str:
        try:
            rospy.wait_for_service(service, timeout=timeout)
            reply = rospy.ServiceProxy(service, Trigger)()
        except (rospy.ROSException, rospy.ServiceException) as exc:
            raise StackError(f"{service}: {exc}") from None
        if not reply.success:
            raise StackError(f"{service} refused: {reply.message}")
        return str(reply.message)

    def take_off(self, altitude: float, timeout: float, alive: Callable[[], Optional[str]]) -> None:
        """Take off and hover at ``altitude``: a frame taken while climbing is not at its GSD."""
        if not wait_until(lambda: self.link_up, timeout, alive):
            raise StackError(f"no MAVLink link to the fake vehicle within {timeout:.0f} s (uav_bridge's ~link_up)")
        self._trigger("/uav_bridge/takeoff", timeout)
        if not wait_until(lambda: self.altitude is not None and abs(self.altitude - altitude) < 0.05, timeout,
                          alive):
            raise StackError(f"the fake vehicle did not reach {altitude:g} m within {timeout:.0f} s")
        time.sleep(1.0)
        self._event("hovering", altitude_m=round(float(self.altitude or 0.0), 2))

    def capture(self, timeout: float, alive: Callable[[], Optional[str]]) -> None:
        """One picture: uav_bridge takes it, map_generator serves the map made of it."""
        before = self.recorder.map_count
        self._trigger("/uav_bridge/capture", timeout)
        if not wait_until(lambda: self.recorder.map_count > before, timeout, alive):
            raise StackError(f"no new /map within {timeout:.0f} s of the capture; map_generator says: "
                             f"{self.status.get('map_generator', 'nothing')}")
        self._event("capture", altitude_m=round(float(self.altitude or 0.0), 2),
                    gsd_mm_per_px=round(1000 * float(self.gsd or 0.0), 3), map=self.status.get("map_generator", ""))

    def drop_obstacle(self, xy: Tuple[float, float]) -> None:
        """A new obstacle on the ground (the simulated camera paints it; the next capture sees it)."""
        spot = PointStamped()
        spot.header.frame_id = "map"
        spot.point.x, spot.point.y = xy
        self.obstacle_pub.publish(spot)
        self._event("obstacle", x=xy[0], y=xy[1])

    def land(self, timeout: float) -> None:
        try:
            self._trigger("/uav_bridge/land", timeout)
            self._event("land")
        except StackError as exc:  # the mission is over: a failed landing is reported, not fatal
            LOG.warning("   %s", exc)

    def localised(self, timeout: float, alive: Callable[[], Optional[str]]) -> List[str]:
        """Wait for marker_localizer's initial pose of every robot and check it against the truth;
        the names whose pose did not come or is off (their errors go into :meth:`record`)."""
        wait_until(lambda: len(self.initial) == len(self.plans), timeout, alive)
        bad = []
        for plan in self.plans:
            msg = self.initial.get(plan.name)
            if msg is None or not pose_matches(msg, plan.start.x, plan.start.y, plan.start.yaw,
                                               POSE_XY_TOL, POSE_YAW_TOL):
                bad.append(plan.name)
        return bad

    def record(self) -> Dict[str, Any]:
        """The flight for the summary: its events and each robot's pose from the picture against the truth."""
        poses: Dict[str, Any] = {}
        for plan in self.plans:
            msg = self.initial.get(plan.name)
            if msg is None:
                poses[plan.name] = None
                continue
            x, y, yaw = msg.pose.pose.position.x, msg.pose.pose.position.y, quaternion_to_yaw(msg.pose.pose.orientation)
            poses[plan.name] = {"x": round(x, 4), "y": round(y, 4), "yaw": round(yaw, 4),
                                "error_m": round(math.hypot(x - plan.start.x, y - plan.start.y), 4),
                                "yaw_error_rad": round(abs(math.remainder(yaw - plan.start.yaw, 2 * math.pi)), 4)}
        return {"events": list(self.events), "poses_from_picture": poses,
                "marker_localizer": self.status.get("marker_localizer", "")}

    def close(self) -> None:
        for sub in self.subs:
            sub.unregister()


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
