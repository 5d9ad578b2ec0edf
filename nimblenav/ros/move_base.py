"""move_base stand-in node: same action, topics, services, parameters and result states as the real one.

Interface (``~`` = ``<ns>/<node name>/``), as move_base.cpp with navfn and TrajectoryPlannerROS:

* action ``<ns>/move_base`` (move_base_msgs/MoveBaseAction, feedback = base position), started
  only once ``global_frame <- robot_base_frame`` and ``odom <- robot_base_frame`` resolve in tf
  and the static map has arrived, as Costmap2DROS blocks;
* sub ``move_base_simple/goal`` (relayed onto ``move_base/goal``), ``map`` (the static layer's
  map_topic), each observation source's topic, ``odom`` (velocity for the local planner);
* pub ``cmd_vel``, ``~current_goal``, ``~NavfnROS/plan``, ``~TrajectoryPlannerROS/global_plan`` and
  ``local_plan``, ``~global_costmap/costmap``, ``~local_costmap/costmap``, ``~*/footprint``,
  ``move_base/recovery_status``;
* srv ``~make_plan`` and ``~NavfnROS/make_plan`` (nav_msgs/GetPlan), ``~clear_costmaps`` (std_srvs/Empty);
* pub ``~rejected_goals`` (std_msgs/UInt32, latched): how many goals were refused on arrival (below).

Goals are screened as they arrive, before the SimpleActionServer may let them preempt the current
goal: an invalid quaternion (the real node's check and text), a non-finite position, a frame that
tf cannot transform into the global frame, or a stamp (header or goal_id) in the future end ABORTED
at once with a text naming the problem, and the goal being driven carries on. The real move_base
lets such a goal preempt the current one first; a flood of bad goals then stops the robot. Goals
off the map are accepted and fail as the real ones do ("Failed to find a valid plan...").

Parameters are read from the private namespace by their real names (nimblenav.nav.params); the
algorithms live in nimblenav.nav; this module only moves messages.
"""
from __future__ import annotations

import copy
import math
import threading
import time
from typing import Dict, List, Optional, Tuple

import actionlib
import numpy as np
import rospy
import tf2_ros
from actionlib_msgs.msg import GoalID
from geometry_msgs.msg import Point32, PolygonStamped, PoseStamped, Twist
from move_base_msgs.msg import MoveBaseAction, MoveBaseActionGoal, MoveBaseFeedback, MoveBaseResult, RecoveryStatus
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from nav_msgs.srv import GetPlan, GetPlanResponse
from sensor_msgs.msg import LaserScan
from std_msgs.msg import UInt32
from std_srvs.srv import Empty, EmptyResponse

from nimblenav import compiled
from nimblenav.nav import executive as ex
from nimblenav.nav.controller import TrajectoryPlanner
from nimblenav.nav.costmap import FREE_SPACE, Costmap, Observation, scan_to_points, to_occupancy
from nimblenav.nav.geometry import Pose2D, compose, inverse, quaternion_problem
from nimblenav.nav.params import CostmapParams, MoveBaseParams, ObservationSourceParams
from nimblenav.nav.planner import NavfnPlanner, make_plan_with_tolerance
from nimblenav.nav.recovery import RotateRecovery, clear_costmaps
from nimblenav.ros.msg_conv import (
    grid_from_msg,
    grid_to_msg,
    path_msg,
    pose_stamped,
    pose_to_pose2d,
    transform_to_pose2d,
)
from nimblenav.ros.robot_tf import listener_for

#: A stamp this far ahead of our clock is "in the future". Generous, because a ground station's clock
#: may lead ours by seconds (NTP not yet settled); what it catches is a wrong clock (wall time under
#: sim time, another epoch), whose goal_id would make the SimpleActionServer refuse every later goal.
FUTURE_TOLERANCE_S = 10.0


class ScreeningActionServer(actionlib.SimpleActionServer):
    """A SimpleActionServer that aborts a goal ``screen`` objects to before it can preempt anything.

    ``screen(goal, goal_id_stamp)`` returns ``""`` for a goal to queue as usual, else the abort text. Runs in the
    goal subscriber's thread, so a flood of bad goals never reaches the execute loop.
    """

    def __init__(self, name: str, spec: type, execute_cb, screen) -> None:
        self._screen = screen
        super().__init__(name, spec, execute_cb=execute_cb, auto_start=False)

    def internal_goal_callback(self, goal) -> None:
        try:
            text = self._screen(goal.get_goal(), goal.get_goal_id().stamp)
        except Exception as err:  # a goal that breaks the checks is itself bad; never die on it
            text = f"Aborting on goal because it could not be checked: {err}"
        if not text:
            super().internal_goal_callback(goal)
            return
        goal.set_accepted("screening")  # actionlib aborts only active goals
        goal.set_aborted(MoveBaseResult(), text)


class CostmapROS:
    """One Costmap2DROS: the numpy costmap, its sensor inputs, update and publish timers."""

    def __init__(self, node: MoveBaseNode, params: CostmapParams) -> None:
        self.node = node
        self.p = params
        self.costmap = Costmap(params)
        self.lock = threading.RLock()
        self.scans: Dict[str, Tuple[ObservationSourceParams, LaserScan, float]] = {}
        self.last_seen: Dict[str, float] = {}
        self.map_received = not params.static_layer
        self.pub = rospy.Publisher(f"~{params.name}/costmap", OccupancyGrid, queue_size=1)
        self.fp_pub = rospy.Publisher(f"~{params.name}/footprint", PolygonStamped, queue_size=1)
        self.timers: List[rospy.Timer] = []
        self._obs_cache: Dict[str, Tuple[LaserScan, Observation]] = {}
        self._last_publish = -float("inf")

    def start(self) -> None:
        """Costmap2DROS::mapUpdateLoop: update at update_frequency, publish from the same loop.

        One thread, as the real node: under sim time every sleeping rospy thread wakes on each
        /clock message, so a second timer for publishing would cost a wake-up per tick per costmap.
        With update_frequency 0 there is no loop, hence no publishing either (as the real node).
        """
        if self.p.update_frequency > 0:
            self.timers.append(rospy.Timer(rospy.Duration(1.0 / self.p.update_frequency), self._update_loop))

    def _update_loop(self, _event: object = None) -> None:
        self._update()
        if self.p.publish_frequency <= 0:
            return
        now = rospy.get_time()
        # a tolerance, since equal rates would otherwise skip every other cycle on rounding; a time
        # that jumped back (a restarted simulator) must not silence publishing
        if now - self._last_publish >= 1.0 / self.p.publish_frequency - 1e-6 or now < self._last_publish:
            self._last_publish = now
            self._publish()

    def on_map(self, msg: OccupancyGrid) -> None:
        """StaticLayer::incomingMap: every new map replaces the last (unless ``first_map_only``).

        The size, resolution and origin may change (a new capture); the executive is told, so
        the current goal is replanned on the new map at the next cycle.
        """
        if self.map_received and self.p.first_map_only:
            return
        info = msg.info
        try:
            grid = grid_from_msg(msg)
            with self.lock:
                resized = self.costmap.set_static_map(grid, info.width, info.height, info.resolution,
                                                      (info.origin.position.x, info.origin.position.y))
        except ValueError as err:
            rospy.logerr("%s: ignoring map: %s", self.p.name, err)
            return
        if self.map_received:
            if resized:
                rospy.loginfo("%s: Resizing costmap to %d X %d at %f m/pix", self.p.name, info.width, info.height,
                              info.resolution)
            rospy.loginfo("%s: new static map (%d X %d at %f m/pix) replaces the previous one", self.p.name,
                          info.width, info.height, info.resolution)
            self.node.executive.map_changed()
        self.map_received = True

    def snapshot(self) -> Tuple[Costmap, np.ndarray]:
        """The costmap's geometry and a copy of its costs, taken together under the lock.

        A new map may resize the grid while a plan is made outside the lock; the shallow copy
        keeps the origin, resolution and size that belong to the copied costs.
        """
        with self.lock:
            return copy.copy(self.costmap), self.costmap.costs.copy()

    def on_scan(self, source: ObservationSourceParams, msg: LaserScan) -> None:
        now = rospy.get_time()
        self.scans[source.name] = (source, msg, now)
        self.last_seen[source.name] = now

    def is_current(self) -> bool:
        """ObservationBuffer::isCurrent: every source with expected_update_rate > 0 is fresh."""
        now = rospy.get_time()
        for s in self.p.observation_sources:
            if s.expected_update_rate > 0 and now - self.last_seen.get(s.name, -math.inf) > s.expected_update_rate:
                return False
        return True

    def robot_pose(self) -> Optional[Pose2D]:
        return self.node.lookup(self.p.global_frame, self.p.robot_base_frame, self.p.transform_tolerance)

    def _observation(self, source: ObservationSourceParams, msg: LaserScan) -> Optional[Observation]:
        """The scan as an Observation in the global frame; the same object while the scan is the same.

        costmap_2d re-applies the latest scan every update until the next one arrives; keeping
        its Observation (projected with the transform at the scan's stamp, which does not change)
        lets the costmap reuse the cells it clears and marks instead of raytracing again.
        """
        cached = self._obs_cache.get(source.name)
        if cached is not None and cached[0] is msg:
            return cached[1]
        frame = source.sensor_frame or msg.header.frame_id
        t = self.node.lookup_transform(self.p.global_frame, frame, msg.header.stamp)
        if t is None:
            return None
        pose, z = transform_to_pose2d(t), t.transform.translation.z
        points, _ = scan_to_points(msg.ranges, msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max,
                                   pose, source.inf_is_valid)
        marking = source.marking and source.min_obstacle_height <= z <= source.max_obstacle_height
        obs = Observation(origin=(pose[0], pose[1]), points=points, stamp=msg.header.stamp.to_sec(),
                          marking=marking, clearing=source.clearing, obstacle_range=source.obstacle_range,
                          raytrace_range=source.raytrace_range)
        if t.header.stamp == msg.header.stamp:  # not the latest-transform fallback, which may still improve
            self._obs_cache[source.name] = (msg, obs)
        return obs

    def _update(self, _event: object = None) -> None:
        try:
            robot = self.robot_pose()
            if robot is None:
                return
            observations = []
            for source, msg, _ in list(self.scans.values()):
                obs = self._observation(source, msg)
                if obs is not None:
                    observations.append(obs)
            with self.lock:
                self.costmap.observations = observations
                self.costmap.update(robot)
        except Exception as err:  # a bad message must never kill the node
            rospy.logerr_throttle(5.0, f"{self.p.name} update failed: {err}")

    def _publish(self, _event: object = None) -> None:
        stamp = rospy.Time.now()
        if self.pub.get_num_connections() > 0:
            with self.lock:
                cm = self.costmap
                msg = grid_to_msg(to_occupancy(cm.costs), cm.resolution, cm.origin, self.p.global_frame, stamp)
            self.pub.publish(msg)
        if self.fp_pub.get_num_connections() > 0:
            robot = self.robot_pose()
            if robot is not None:
                poly = PolygonStamped()
                poly.header.frame_id, poly.header.stamp = self.p.global_frame, stamp
                c, s = math.cos(robot[2]), math.sin(robot[2])
                poly.polygon.points = [Point32(x=robot[0] + c * x - s * y, y=robot[1] + s * x + c * y, z=0.0)
                                       for x, y in self.p.padded_footprint]
                self.fp_pub.publish(poly)


class MoveBaseNode(ex.Backend):
    """The node; also the executive's backend."""

    def __init__(self, config: MoveBaseParams) -> None:
        self.p = config
        if self.p.recovery_list_problem:
            rospy.logerr(self.p.recovery_list_problem)
        for name, lp in (("base_global_planner", self.p.base_global_planner),
                         ("base_local_planner", self.p.base_local_planner)):
            if lp not in ("navfn/NavfnROS", "base_local_planner/TrajectoryPlannerROS"):
                rospy.logwarn("%s %s is not available in the stand-in; using navfn/NavfnROS and "
                              "base_local_planner/TrajectoryPlannerROS behaviour", name, lp)
        self.tf_buffer = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
        # only this robot's frames enter the buffer: /tf carries every robot's (robot_tf)
        self.tf_listener = listener_for(self.tf_buffer, self.p.global_costmap.robot_base_frame)
        self.vel_pub = rospy.Publisher("cmd_vel", Twist, queue_size=1)
        self.goal_pub = rospy.Publisher("~current_goal", PoseStamped, queue_size=1)
        self.action_goal_pub = rospy.Publisher("move_base/goal", MoveBaseActionGoal, queue_size=1)
        self.recovery_pub = rospy.Publisher("move_base/recovery_status", RecoveryStatus, queue_size=1)
        self.plan_pub = rospy.Publisher("~NavfnROS/plan", Path, queue_size=1)
        self.gplan_pub = rospy.Publisher("~TrajectoryPlannerROS/global_plan", Path, queue_size=1)
        self.lplan_pub = rospy.Publisher("~TrajectoryPlannerROS/local_plan", Path, queue_size=1)
        self.planner = NavfnPlanner(self.p.navfn)
        self.controller = TrajectoryPlanner(self.p.planner)
        self.global_cm = CostmapROS(self, self.p.global_costmap)
        self.local_cm = CostmapROS(self, self.p.local_costmap)
        self.recoveries = self.p.recovery_behaviors
        self.executive = ex.Executive(self.p, self, [r.name for r in self.recoveries])
        self.goal: Optional[PoseStamped] = None
        self.odom_vel: Optional[Tuple[float, float]] = None
        self.last_cmd = (0.0, 0.0)
        self.server: Optional[actionlib.SimpleActionServer] = None
        self.rejected: Dict[str, int] = {}
        self._rejected_lock = threading.Lock()
        self.rejected_pub = rospy.Publisher("~rejected_goals", UInt32, queue_size=1, latch=True)
        self._subscribe_sensors()
        rospy.Subscriber("odom", Odometry, self._on_odom, queue_size=1)
        rospy.on_shutdown(lambda: self.publish_velocity(0.0, 0.0))

    # ------------------------------------------------------------------ start-up
    def _subscribe_sensors(self) -> None:
        by_topic: Dict[str, List[Tuple[CostmapROS, ObservationSourceParams]]] = {}
        maps: Dict[str, List[CostmapROS]] = {}
        for cm in (self.global_cm, self.local_cm):
            if cm.p.obstacle_layer:
                for s in cm.p.observation_sources:
                    if s.data_type != "LaserScan":
                        rospy.logwarn("%s: observation source %s has data_type %s; the stand-in reads LaserScan "
                                      "only and ignores it", cm.p.name, s.name, s.data_type)
                        continue
                    by_topic.setdefault(s.topic, []).append((cm, s))
            if cm.p.static_layer:
                maps.setdefault(cm.p.map_topic, []).append(cm)
        for topic, users in by_topic.items():
            rospy.Subscriber(topic, LaserScan, self._fan_scan, callback_args=users, queue_size=1)
        for topic, users in maps.items():
            rospy.Subscriber(topic, OccupancyGrid, self._fan_map, callback_args=users, queue_size=1)

    @staticmethod
    def _fan_scan(msg: LaserScan, users: List[Tuple[CostmapROS, ObservationSourceParams]]) -> None:
        for cm, source in users:
            cm.on_scan(source, msg)

    @staticmethod
    def _fan_map(msg: OccupancyGrid, users: List[CostmapROS]) -> None:
        for cm in users:
            cm.on_map(msg)

    def _on_odom(self, msg: Odometry) -> None:
        self.odom_vel = (msg.twist.twist.linear.x, msg.twist.twist.angular.z)

    def wait_until_ready(self) -> bool:
        """Block as Costmap2DROS does: first the robot's transforms, then the static map."""
        for cm in (self.global_cm, self.local_cm):
            start = time.monotonic()
            last_warn = start
            while not rospy.is_shutdown():
                try:
                    self.tf_buffer.lookup_transform(cm.p.global_frame, cm.p.robot_base_frame, rospy.Time(0),
                                                    rospy.Duration(0.1))
                    break
                except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException,
                        tf2_ros.InvalidArgumentException) as err:
                    if time.monotonic() - last_warn >= 5.0:
                        last_warn = time.monotonic()
                        rospy.logwarn("Timed out waiting for transform from %s to %s to become available before "
                                      "running costmap, tf error: %s", cm.p.robot_base_frame, cm.p.global_frame, err)
                    time.sleep(0.05)
            if cm.p.static_layer and not cm.map_received:
                rospy.loginfo("Requesting the map...")
                while not rospy.is_shutdown() and not cm.map_received:
                    time.sleep(0.05)
                rospy.loginfo("Received a %d X %d map at %f m/pix", cm.costmap.width, cm.costmap.height,
                              cm.costmap.resolution)
        return not rospy.is_shutdown()

    def start(self) -> None:
        self.global_cm._update()
        self.local_cm._update()
        self.global_cm.start()
        self.local_cm.start()
        rospy.Subscriber("move_base_simple/goal", PoseStamped, self._on_simple_goal, queue_size=1)
        rospy.Service("~make_plan", GetPlan, self._make_plan_service)
        rospy.Service("~NavfnROS/make_plan", GetPlan, self._navfn_make_plan_service)
        rospy.Service("~clear_costmaps", Empty, self._clear_costmaps_service)
        self.rejected_pub.publish(UInt32(data=0))
        self.server = ScreeningActionServer("move_base", MoveBaseAction, self._execute, self._screen_goal)
        self.server.start()
        rospy.loginfo("move_base action server ready on %s", rospy.resolve_name("move_base"))

    # ------------------------------------------------------------------ tf helpers
    def lookup_transform(self, target: str, source: str, stamp: rospy.Time):
        try:
            return self.tf_buffer.lookup_transform(target, source, stamp)
        except tf2_ros.ExtrapolationException:
            try:
                return self.tf_buffer.lookup_transform(target, source, rospy.Time(0))
            except tf2_ros.TransformException:
                return None
        except tf2_ros.TransformException as err:
            rospy.logwarn_throttle(5.0, f"tf {target} <- {source} unavailable: {err}")
            return None

    def lookup(self, target: str, source: str, tolerance: float) -> Optional[Pose2D]:
        """Latest pose of ``source`` in ``target``; None when missing or older than ``tolerance``."""
        t = self.lookup_transform(target, source, rospy.Time(0))
        if t is None:
            return None
        age = (rospy.Time.now() - t.header.stamp).to_sec()
        if tolerance > 0 and age > tolerance and not t.header.stamp.is_zero():
            rospy.logwarn_throttle(5.0, f"Costmap2DROS transform timeout. Current time: {rospy.get_time():.4f}, "
                                        f"global_pose stamp: {t.header.stamp.to_sec():.4f}, "
                                        f"tolerance: {tolerance:.4f}")
            return None
        return transform_to_pose2d(t)

    def goal_to_global(self, goal: PoseStamped) -> PoseStamped:
        """goalToGlobalFrame: latest transform into the global frame; untransformed on failure."""
        frame = self.p.global_costmap.global_frame
        if goal.header.frame_id == frame:
            return goal
        t = None
        try:
            t = self.tf_buffer.lookup_transform(frame, goal.header.frame_id, rospy.Time(0))
        except (tf2_ros.TransformException, ValueError) as err:
            rospy.logwarn("Failed to transform the goal pose from %s into the %s frame: %s",
                          goal.header.frame_id, frame, err)
            return goal
        return pose_stamped(compose(transform_to_pose2d(t), pose_to_pose2d(goal.pose)), frame, rospy.Time.now())

    # ------------------------------------------------------------------ executive backend
    def now(self) -> float:
        return rospy.get_time()

    def robot_pose(self) -> Optional[Pose2D]:
        return self.global_cm.robot_pose()

    def costmap_current(self) -> bool:
        ok = self.local_cm.is_current()
        if not ok:
            rospy.logwarn_throttle(1.0, f"[{rospy.get_name()}]:Sensor data is out of date, we're not going to "
                                        "allow commanding of the base for safety")
        return ok

    def _goal_pose(self) -> Optional[Pose2D]:
        g = self.goal
        if g is None:
            return None
        return pose_to_pose2d(g.pose)

    def make_plan(self) -> Optional[np.ndarray]:
        goal = self._goal_pose()
        frame = self.p.global_costmap.global_frame
        if goal is None:
            return None
        if self.goal.header.frame_id != frame:
            rospy.logerr_throttle(1.0, f"The goal pose passed to this planner must be in the {frame} frame.  It "
                                       f"is instead in the {self.goal.header.frame_id} frame.")
            return None
        start = self.robot_pose()
        if start is None:
            rospy.logwarn_throttle(1.0, "Unable to get starting pose of robot, unable to create global plan")
            return None
        costmap, costs = self.global_cm.snapshot()
        result = self.planner.make_plan(costmap, start, goal, costs)
        if not result.ok:
            rospy.logwarn_throttle(1.0, result.reason)
            return None
        if self.plan_pub.get_num_connections() > 0:  # building Path messages is not free in Python
            self.plan_pub.publish(path_msg(result.poses, frame, rospy.Time.now()))
        return result.poses

    def set_plan(self, plan: np.ndarray) -> bool:
        return self.controller.set_plan(plan)

    def goal_reached(self) -> bool:
        return self.controller.is_goal_reached()

    def compute_velocity(self) -> Optional[Tuple[float, float]]:
        robot_local = self.local_cm.robot_pose()
        robot_global = self.robot_pose()
        if robot_local is None or robot_global is None:
            return None
        to_local = compose(robot_local, inverse(robot_global))
        velocity = self.odom_vel if self.odom_vel is not None else self.last_cmd
        with self.local_cm.lock:
            result = self.controller.compute(self.local_cm.costmap, robot_local, velocity, to_local, robot_global)
        stamp = rospy.Time.now()
        frame = self.p.local_costmap.global_frame
        if self.gplan_pub.get_num_connections() > 0:
            self.gplan_pub.publish(path_msg(result.local_plan, frame, stamp))
        if self.lplan_pub.get_num_connections() > 0:
            self.lplan_pub.publish(path_msg(result.trajectory, frame, stamp))
        if not result.ok:
            rospy.logdebug("The local planner could not find a valid plan: %s", result.reason)
            return None
        return result.vx, result.vth

    def publish_velocity(self, vx: float, vth: float) -> None:
        self.last_cmd = (vx, vth)
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = float(vx), float(vth)
        self.vel_pub.publish(cmd)

    def feedback(self, pose: Pose2D) -> None:
        if self.server is not None:
            fb = MoveBaseFeedback()
            fb.base_position = pose_stamped(pose, self.p.global_costmap.global_frame, rospy.Time.now())
            self.server.publish_feedback(fb)

    def log(self, level: str, text: str) -> None:
        {"debug": rospy.logdebug, "info": rospy.loginfo, "warn": rospy.logwarn}.get(level, rospy.logerr)(text)

    def run_recovery(self, index: int, name: str) -> None:
        rec = self.recoveries[index]
        pose = self.robot_pose()
        status = RecoveryStatus()
        if pose is not None:
            status.pose_stamped = pose_stamped(pose, self.p.global_costmap.global_frame, rospy.Time.now())
        status.current_recovery_number = index
        status.total_number_of_recoveries = len(self.recoveries)
        status.recovery_behavior_name = name
        self.recovery_pub.publish(status)
        if rec.kind == "clear":
            rospy.logwarn("Clearing %s costmap%s outside a square (%.2fm) large centered on the robot.",
                          rec.affected_maps, "s" if rec.affected_maps == "both" else "", rec.reset_distance)
            targets = []
            for cm in (self.global_cm, self.local_cm):
                robot = cm.robot_pose()
                if robot is not None:
                    targets.append((cm, robot))
            for cm, _robot in targets:
                cm.lock.acquire()
            try:
                clear_costmaps(rec, [(cm.p.name, cm.costmap, robot) for cm, robot in targets])
            finally:
                for cm, _robot in targets:
                    cm.lock.release()
        elif rec.kind == "rotate":
            self._rotate(rec)
        else:
            rospy.logerr("Recovery behavior %s (%s) is not available in the stand-in; skipping it", name, rec.type)

    def _rotate(self, rec) -> None:
        rotate = RotateRecovery(rec, self.p.planner)
        rate = rospy.Rate(rec.frequency)
        # a full turn at the minimum speed, twice over, bounds the behaviour if the base does not move
        deadline = rospy.get_time() + 2 * (2 * math.pi / max(rotate.min_vel, 1e-3)) + 2.0
        while not rospy.is_shutdown() and rospy.get_time() < deadline:
            robot = self.local_cm.robot_pose()
            if robot is None:
                rospy.logerr("Can't rotate: no robot pose in the local costmap")
                break
            with self.local_cm.lock:
                vel, done, why = rotate.step(self.local_cm.costmap, robot)
            if why:
                rospy.logerr(why)
            if done:
                break
            self.publish_velocity(0.0, vel)
            rate.sleep()
        self.publish_velocity(0.0, 0.0)

    # ------------------------------------------------------------------ action
    def goal_problem(self, target: PoseStamped, goal_id_stamp: rospy.Time) -> Tuple[str, str]:
        """``(kind, abort text)`` of what makes ``target`` unusable, or ``("", "")`` for a usable goal.

        Kinds: ``invalid_quaternion`` (the real node's text; the log says which check failed),
        ``non_finite_position``, ``unknown_frame`` (no transform into the global frame) and
        ``future_stamp`` (a goal_id stamp, or the header stamp of a goal in another frame, more
        than FUTURE_TOLERANCE_S ahead: its transform does not exist yet, and a future goal_id
        would make the SimpleActionServer refuse every later goal as older).
        """
        q, p = target.pose.orientation, target.pose.position
        problem = quaternion_problem(q.x, q.y, q.z, q.w)
        if problem:
            rospy.logdebug(problem)
            return "invalid_quaternion", ex.TEXT_INVALID_QUATERNION  # the real text, word for word
        if not all(math.isfinite(v) for v in (p.x, p.y, p.z)):
            return ("non_finite_position", "Aborting on goal because it was sent with a non-finite position "
                    f"({p.x}, {p.y}, {p.z})")
        now = rospy.Time.now()
        ahead = (goal_id_stamp - now).to_sec()
        if ahead > FUTURE_TOLERANCE_S:
            return "future_stamp", f"Aborting on goal because its goal_id is stamped {ahead:.1f} s in the future"
        return self._frame_problem(target, now)

    def _frame_problem(self, target: PoseStamped, now: rospy.Time) -> Tuple[str, str]:
        """goal_problem's frame checks: a transform into the global frame must exist, and not lie ahead."""
        frame, global_frame = target.header.frame_id, self.p.global_costmap.global_frame
        if frame == global_frame:
            return "", ""  # no transform needed: the stamp does not matter, as in the real node
        try:
            self.tf_buffer.lookup_transform(global_frame, frame, rospy.Time(0))
        except tf2_ros.TransformException as err:
            return ("unknown_frame", f"Aborting on goal because its frame '{frame}' cannot be transformed into "
                    f"the {global_frame} frame: {err}")
        ahead = (target.header.stamp - now).to_sec()
        if not target.header.stamp.is_zero() and ahead > FUTURE_TOLERANCE_S:
            return ("future_stamp", f"Aborting on goal because it is stamped {ahead:.1f} s in the future in frame "
                    f"'{frame}': no transform into the {global_frame} frame exists for that time")
        return "", ""

    def _screen_goal(self, goal, goal_id_stamp: rospy.Time) -> str:
        """ScreeningActionServer's check: count and log a refused goal; its abort text, or ``""``."""
        kind, text = self.goal_problem(goal.target_pose, goal_id_stamp)
        if not kind:
            return ""
        with self._rejected_lock:
            self.rejected[kind] = self.rejected.get(kind, 0) + 1
            total = sum(self.rejected.values())
            summary = ", ".join(f"{k} {n}" for k, n in sorted(self.rejected.items()))
        self.rejected_pub.publish(UInt32(data=total))
        rospy.logwarn_throttle(2.0, f"move_base: {text}")
        rospy.loginfo_throttle(5.0, f"move_base: {total} bad goals rejected so far ({summary})")
        return text

    def _accept(self, target: PoseStamped) -> None:
        """Take a goal (already screened on arrival: ScreeningActionServer / goal_problem)."""
        self.goal = self.goal_to_global(target)
        self.executive.new_goal(rospy.get_time())
        self.goal_pub.publish(self.goal)

    def _execute(self, goal) -> None:
        try:
            self._execute_loop(goal)
        except Exception as err:  # never leave a goal hanging, never die
            rospy.logerr("move_base: goal failed with an internal error: %s", err)
            self.publish_velocity(0.0, 0.0)
            if self.server.is_active():
                self.server.set_aborted(MoveBaseResult(), f"Internal error in the move_base stand-in: {err}")

    def _execute_loop(self, goal) -> None:
        self._accept(goal.target_pose)
        self.publish_velocity(0.0, 0.0)
        rate = rospy.Rate(self.p.controller_frequency)
        while not rospy.is_shutdown():
            if self.server.is_preempt_requested():
                if self.server.is_new_goal_available():
                    self._accept(self.server.accept_new_goal().target_pose)
                else:
                    self.executive.reset()
                    self.server.set_preempted()
                    return
            started = rospy.get_time()
            outcome = self.executive.cycle(started)
            took = rospy.get_time() - started
            if took * self.p.controller_frequency > 1.0 and self.executive.state == ex.CONTROLLING:
                rospy.logwarn("Control loop missed its desired rate of %.4fHz... the loop actually took %.4f seconds",
                              self.p.controller_frequency, took)
            if outcome is not None:
                state, text = outcome
                if state == "SUCCEEDED":
                    self.server.set_succeeded(MoveBaseResult(), text)
                else:
                    self.server.set_aborted(MoveBaseResult(), text)
                return
            try:
                rate.sleep()
            except rospy.ROSInterruptException:
                break
        self.server.set_aborted(MoveBaseResult(), ex.TEXT_KILLED)

    def _on_simple_goal(self, msg: PoseStamped) -> None:
        action_goal = MoveBaseActionGoal()
        action_goal.header.stamp = rospy.Time.now()
        action_goal.goal_id = GoalID()
        action_goal.goal.target_pose = msg
        self.action_goal_pub.publish(action_goal)

    # ------------------------------------------------------------------ services
    def _make_plan_service(self, req):
        if self.server is not None and self.server.is_active():
            rospy.logerr("move_base must be in an inactive state to make a plan for an external user")
            return None
        frame = self.p.global_costmap.global_frame
        if req.start.header.frame_id:
            start = pose_to_pose2d(req.start.pose)
        else:
            start = self.robot_pose()
            if start is None:
                rospy.logerr("move_base cannot make a plan for you because it could not get the start pose of "
                             "the robot")
                return None
        goal = pose_to_pose2d(req.goal.pose)
        if req.goal.header.frame_id and req.goal.header.frame_id != frame:
            rospy.logerr("The goal pose passed to this planner must be in the %s frame.  It is instead in "
                         "the %s frame.", frame, req.goal.header.frame_id)
            return GetPlanResponse()
        cm, costs = self.global_cm.snapshot()
        robot = self.robot_pose()
        if self.p.make_plan_clear_costmap and robot is not None:
            # clearCostmapWindows: the planner sees a window of 2 x clearing_radius around the robot as free
            r = self.p.clearing_radius
            c0 = max(0, int((robot[0] - r - cm.origin[0]) / cm.resolution))
            c1 = min(cm.width, int((robot[0] + r - cm.origin[0]) / cm.resolution) + 1)
            r0 = max(0, int((robot[1] - r - cm.origin[1]) / cm.resolution))
            r1 = min(cm.height, int((robot[1] + r - cm.origin[1]) / cm.resolution) + 1)
            costs[r0:r1, c0:c1] = FREE_SPACE
        result = make_plan_with_tolerance(self.planner, cm, start, goal, float(req.tolerance),
                                          self.p.make_plan_add_unreachable_goal, costs)
        if not result.ok:
            rospy.logwarn(result.reason)
        return GetPlanResponse(plan=path_msg(result.poses, frame, rospy.Time.now()))

    def _navfn_make_plan_service(self, req):
        frame = self.p.global_costmap.global_frame
        goal, start = pose_to_pose2d(req.goal.pose), pose_to_pose2d(req.start.pose)
        costmap, costs = self.global_cm.snapshot()
        result = self.planner.make_plan(costmap, start, goal, costs)
        return GetPlanResponse(plan=path_msg(result.poses, frame, rospy.Time.now()))

    def _clear_costmaps_service(self, _req):
        for cm in (self.local_cm, self.global_cm):
            with cm.lock:
                cm.costmap.reset_layers()
        return EmptyResponse()


def load_config() -> MoveBaseParams:
    """The private parameter tree, read once, as move_base and its plugins read it (ValueError if malformed)."""
    return MoveBaseParams.from_tree(rospy.get_param("~", {}) or {})


def main() -> None:
    """Run the move_base stand-in (see the module docstring for its ROS interface)."""
    rospy.init_node("move_base")
    try:
        node = MoveBaseNode(load_config())
    except ValueError as err:
        rospy.logfatal("move_base: bad parameters: %s", err)
        raise SystemExit(1) from err
    # compile (or load from the per-machine cache) the planner's and controller's kernels before
    # the action server exists, so the first goal does not pay for it
    seconds = compiled.warm_up()
    rospy.loginfo("move_base: kernels %s, ready in %.2f s", compiled.describe(), seconds)
    if node.wait_until_ready():
        node.start()
        rospy.spin()
