"""NimbleNav's simulator: stage_ros's role for several TurtleBot3 Burgers on the shared map.

The world is the map the map server serves (``~map_topic``, latched, or the ``~map_service``
GetMap service); its walls (cells >= ``~occupied_threshold``, and unknown cells while
``~unknown_is_occupied``) stop the robots and the lidar. Robots come from ``~robots``::

    robots: [{name: turtle_0, x: 1.0, y: 1.0, yaw: 0.0}, {name: turtle_1, x: 2.0, y: 1.0}]

Per robot ``<name>`` (relative to the node's namespace; frames without a leading slash):

* sub ``<name>/cmd_vel`` (geometry_msgs/Twist), clamped to 0.22 m/s and 2.84 rad/s, zeroed
  after ``~base_watchdog_timeout`` (0.2 s, stage_ros's default) without a command;
* ``<name>/odom`` (nav_msgs/Odometry, frame ``<name>/odom``, child ``<name>/base_footprint``,
  pose relative to the start pose, body-frame twist) and tf ``<name>/odom ->
  <name>/base_footprint`` at ``~odom_rate`` (30 Hz, as TurtleBot3's Gazebo diff drive);
* ``<name>/base_pose_ground_truth`` (nav_msgs/Odometry, frame ``~world_frame`` = ``map``) at
  ``~ground_truth_rate`` (default: the odom rate): the pose in the map frame, what
  fake_localization consumes. fake_localization sends one ``map -> odom`` tf per message, and
  every tf listener of every robot receives it, so a large fleet may want 10 Hz here (Stage's
  rate; with transform_tolerance 0.1 s the future-dated tf still covers the gap);
* ``<name>/scan`` (sensor_msgs/LaserScan, frame ``<name>/base_scan``; the LDS-01: 360 beams over
  [0, 2 pi), 0.12-3.5 m, ``~scan_rate`` 5 Hz; +inf for no return), seeing walls and other robots;
* ``<name>/joint_states`` (sensor_msgs/JointState for ``<name>/wheel_left_joint`` and
  ``<name>/wheel_right_joint``, as the project's prefixed URDF names them) at
  ``~joint_states_rate`` (30 Hz);
* ``<name>/collisions`` (std_msgs/UInt32, latched): how many times the robot has run into a wall
  or another robot (each one is also logged as a warning).

Global: ``/clock`` (rosgraph_msgs/Clock) every step when ``/use_sim_time`` is true, starting
before the map is loaded (the map server waits for it); ``reset_positions`` (std_srvs/Empty).
With ``~publish_static_frames`` (false) it also sends the Burger's static tf
``base_footprint -> base_link -> base_scan`` for set-ups without robot_state_publisher.
Frame names are templates: ``~odom_frame`` ({name}/odom), ``~base_frame``
({name}/base_footprint), ``~base_link_frame`` ({name}/base_link), ``~scan_frame``
({name}/base_scan); ``~scan_topic`` (scan) is the per-robot scan topic.

Odometry is perfect unless ``~odom_error`` ([linear, angular] or Stage's [x, y, z, a]; 0)
gives each robot constant scale errors drawn in +-those bounds (``~seed`` makes them
repeatable), as Stage does; then ``odom`` drifts from ``base_pose_ground_truth`` and
fake_localization's ``map -> odom`` corrects it.

Timing: the world steps at ``~step_rate`` (30 Hz) and, under sim time, runs at
``~real_time_factor`` (1.0) times real time (0 or less: as fast as it can). Without sim time it
follows the wall clock. The physics, lidar and collisions live in :mod:`nimblenav.sim`.
"""
from __future__ import annotations

import threading
import time
import warnings
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import TransformStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from nav_msgs.srv import GetMap
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, LaserScan
from std_msgs.msg import UInt32
from std_srvs.srv import Empty, EmptyResponse
from tf2_msgs.msg import TFMessage

from nimblenav import compiled
from nimblenav.fleet import BURGER, Robot, parse_robots
from nimblenav.ros.msg_conv import msg_to_occupancy_map, set_pose2d, yaw_to_quaternion
from nimblenav.sim.grid import GridMap
from nimblenav.sim.lidar import LidarConfig
from nimblenav.sim.world import World
from nimblenav.validators import as_bool, as_float, as_int

#: The Burger's fixed frames (turtlebot3_description urdf): footprint -> link -> scan.
BASE_LINK_Z = BURGER.base_link_z
SCAN_X, SCAN_Z = BURGER.scan_x, BURGER.scan_z


def parse_odom_error(value: Any) -> Tuple[float, float]:
    """``~odom_error`` as (linear, angular): [linear, angular], or Stage's [x, y, z, a]."""
    try:
        values = [float(v) for v in value]
    except (TypeError, ValueError):
        raise ValueError(f"~odom_error must be a list of numbers, got {value!r}") from None
    if len(values) not in (2, 4):
        raise ValueError(f"~odom_error must be [linear, angular] or Stage's [x, y, z, a], got {value!r}")
    linear, angular = values[0], values[-1]
    if not (0 <= linear < 1 and 0 <= angular < 1):
        raise ValueError(f"~odom_error bounds must be in [0, 1), got {value!r}")
    return linear, angular


#: ``~robots`` when the parameter is not set: one robot at the map's origin.
DEFAULT_ROBOTS = ({"name": "turtle_0", "x": 0.0, "y": 0.0, "yaw": 0.0},)


@dataclass(frozen=True)
class SimulatorConfig:
    """The node's parameters, read once (see the module docstring; defaults as stage_ros's)."""

    robots: Tuple[Robot, ...] = tuple(parse_robots(list(DEFAULT_ROBOTS), "~robots"))
    step_rate: float = 30.0
    odom_rate: float = 30.0
    #: None: at the rate odometry is actually published.
    ground_truth_rate: Optional[float] = None
    joint_states_rate: float = 30.0
    scan_rate: float = 5.0
    use_sim_time: bool = False
    #: Used only under sim time (the wall clock paces the world otherwise).
    real_time_factor: float = 1.0
    base_watchdog_timeout: float = 0.2
    world_frame: str = "map"
    occupied_threshold: int = 65
    unknown_is_occupied: bool = True
    odom_error: Tuple[float, float] = (0.0, 0.0)
    seed: Optional[int] = None
    odom_frame: str = "{name}/odom"
    base_frame: str = "{name}/base_footprint"
    base_link_frame: str = "{name}/base_link"
    scan_frame: str = "{name}/base_scan"
    wheel_left_joint_name: str = "{name}/wheel_left_joint"
    wheel_right_joint_name: str = "{name}/wheel_right_joint"
    scan_topic: str = "scan"
    publish_static_frames: bool = False
    map_topic: str = "map"
    map_service: str = "static_map"

    @property
    def frame_templates(self) -> Dict[str, str]:
        """Frame-name templates by role (``odom``, ``base``, ``base_link``, ``scan``)."""
        return {"odom": self.odom_frame, "base": self.base_frame, "base_link": self.base_link_frame,
                "scan": self.scan_frame}


_RATES = ("step_rate", "odom_rate", "joint_states_rate", "scan_rate")
_STRINGS = ("world_frame", "odom_frame", "base_frame", "base_link_frame", "scan_frame", "wheel_left_joint_name",
            "wheel_right_joint_name", "scan_topic", "map_topic", "map_service")


def load_config() -> SimulatorConfig:
    """Read every private parameter (and ``/use_sim_time``) once; ValueError naming a bad one."""
    d = SimulatorConfig()

    def get(key: str) -> Any:
        return rospy.get_param(f"~{key}", getattr(d, key))

    def rate(key: str, value: Any) -> float:
        return as_float(value, f"~{key}", minimum=0, exclusive_minimum=True)

    gt_rate = get("ground_truth_rate")
    seed = get("seed")
    use_sim_time = as_bool(rospy.get_param("/use_sim_time", d.use_sim_time), "/use_sim_time")
    return SimulatorConfig(
        robots=tuple(parse_robots(rospy.get_param("~robots", list(DEFAULT_ROBOTS)), "~robots")),
        **{key: rate(key, get(key)) for key in _RATES},
        ground_truth_rate=None if gt_rate is None else rate("ground_truth_rate", gt_rate),
        use_sim_time=use_sim_time,
        real_time_factor=(as_float(get("real_time_factor"), "~real_time_factor", finite=False)
                          if use_sim_time else d.real_time_factor),
        base_watchdog_timeout=as_float(get("base_watchdog_timeout"), "~base_watchdog_timeout", finite=False),
        occupied_threshold=as_int(get("occupied_threshold"), "~occupied_threshold"),
        unknown_is_occupied=as_bool(get("unknown_is_occupied"), "~unknown_is_occupied"),
        odom_error=parse_odom_error(get("odom_error")),
        seed=None if seed is None else as_int(seed, "~seed"),
        publish_static_frames=as_bool(get("publish_static_frames"), "~publish_static_frames"),
        **{key: str(get(key)) for key in _STRINGS})


class RobotIO:
    """One robot's publishers and reusable messages (rospy serialises on publish, so reuse is safe)."""

    def __init__(self, name: str, frames: Dict[str, str], world_frame: str, lidar: LidarConfig,
                 joints: List[str], scan_topic: str) -> None:
        self.name = name
        self.odom_pub = rospy.Publisher(f"{name}/odom", Odometry, queue_size=10)
        self.gt_pub = rospy.Publisher(f"{name}/base_pose_ground_truth", Odometry, queue_size=10)
        self.scan_pub = rospy.Publisher(f"{name}/{scan_topic}", LaserScan, queue_size=5)
        self.js_pub = rospy.Publisher(f"{name}/joint_states", JointState, queue_size=10)
        self.collisions_pub = rospy.Publisher(f"{name}/collisions", UInt32, queue_size=1, latch=True)
        self.odom = Odometry()
        self.odom.header.frame_id = frames["odom"]
        self.odom.child_frame_id = frames["base"]
        self.gt = Odometry()
        self.gt.header.frame_id = world_frame
        self.gt.child_frame_id = frames["base"]
        self.tf = TransformStamped()
        self.tf.header.frame_id = frames["odom"]
        self.tf.child_frame_id = frames["base"]
        self.js = JointState()
        self.js.header.frame_id = frames["base"]
        self.js.name = list(joints)
        self.scan = LaserScan()
        self.scan.header.frame_id = frames["scan"]
        self.scan.angle_min = lidar.angle_min
        self.scan.angle_max = lidar.angle_max
        self.scan.angle_increment = lidar.angle_increment
        self.scan.time_increment = 0.0  # Gazebo's TurtleBot3 lidar: all beams at once
        self.scan.scan_time = 1.0 / lidar.rate
        self.scan.range_min = lidar.range_min
        self.scan.range_max = lidar.range_max


class SimulatorNode:
    """Owns the world, steps it in :meth:`run`, and turns its state into messages."""

    def __init__(self, config: SimulatorConfig) -> None:
        self.config = config
        self.robots: List[Robot] = list(config.robots)
        self.step_rate = config.step_rate
        self.dt = 1.0 / self.step_rate
        self.odom_every = self._every("~odom_rate", config.odom_rate)
        gt_rate = config.ground_truth_rate
        self.gt_every = self._every("~ground_truth_rate", self.step_rate / self.odom_every if gt_rate is None
                                    else gt_rate)
        self.js_every = self._every("~joint_states_rate", config.joint_states_rate)
        self.scan_every = self._every("~scan_rate", config.scan_rate)
        self.lidar = LidarConfig(rate=self.step_rate / self.scan_every)
        self.use_sim_time = config.use_sim_time
        self.rtf = config.real_time_factor
        self.world_frame = config.world_frame
        templates = config.frame_templates
        joints = [config.wheel_left_joint_name, config.wheel_right_joint_name]
        scan_topic = config.scan_topic
        self.frames = [{k: v.format(name=r.name).lstrip("/") for k, v in templates.items()} for r in self.robots]
        self.io = [RobotIO(r.name, f, self.world_frame, self.lidar, [j.format(name=r.name) for j in joints],
                           scan_topic) for r, f in zip(self.robots, self.frames)]
        # /clock and /tf go to every node of every robot: publish them synchronously. A queued
        # publisher hands each message to one thread per subscriber (2 x 30 Hz x ~2N + 2 threads
        # woken per second); these messages are small and local, so writing inline never blocks.
        with warnings.catch_warnings():  # rospy's warning about queue_size=None
            warnings.simplefilter("ignore")
            self.clock_pub = rospy.Publisher("/clock", Clock, queue_size=None) if self.use_sim_time else None
            self.tf_pub = rospy.Publisher("/tf", TFMessage, queue_size=None)
        self.world: Optional[World] = None
        self.time = 0.0  # simulated seconds (while waiting for the map, the clock runs on)
        self.steps = 0
        self._map_lock = threading.Lock()
        self._pending_map: Optional[GridMap] = None
        self._have_map = False  # set once any map arrived: the service is only a fallback
        self._reset = False
        if config.publish_static_frames:
            self._publish_static_frames()
        self._clock = Clock()
        for i, robot in enumerate(self.robots):
            rospy.Subscriber(f"{robot.name}/cmd_vel", Twist, self._cmd_vel, callback_args=i, queue_size=1)
            self.io[i].collisions_pub.publish(UInt32(0))
        rospy.Subscriber(config.map_topic, OccupancyGrid, self._map_msg, queue_size=1)
        self._map_service = config.map_service
        threading.Thread(target=self._map_from_service, daemon=True).start()
        rospy.Service("reset_positions", Empty, self._reset_positions)

    def _every(self, param: str, rate: float) -> int:
        """Publication period in steps for a rate (the nearest whole number >= 1)."""
        every = max(1, int(round(self.step_rate / rate)))
        if abs(self.step_rate / every - rate) > 1e-6:
            rospy.logwarn("%s = %g Hz is not a divisor of ~step_rate %g Hz: publishing at %g Hz",
                          param, rate, self.step_rate, self.step_rate / every)
        return every

    # -- inputs --------------------------------------------------------------------------------

    def _grid(self, msg: OccupancyGrid) -> GridMap:
        occ = msg_to_occupancy_map(msg)
        if abs(occ.origin[2]) > 1e-9:
            rospy.logwarn("map origin yaw %.3f ignored, as costmap_2d ignores it", occ.origin[2])
        return GridMap.from_occupancy_map(occ, occupied_threshold=self.config.occupied_threshold,
                                          unknown_is_occupied=self.config.unknown_is_occupied)

    def _map_msg(self, msg: OccupancyGrid) -> None:
        try:
            grid = self._grid(msg)
        except ValueError as exc:
            rospy.logerr("simulator: ignoring a bad map: %s", exc)
            return
        with self._map_lock:
            self._pending_map = grid
            self._have_map = True

    def _map_from_service(self) -> None:
        """Fallback when the map topic is silent: ask the GetMap service once it appears."""
        while not rospy.is_shutdown():
            with self._map_lock:
                if self._have_map:
                    return
            try:
                rospy.wait_for_service(self._map_service, timeout=1.0)
                response = rospy.ServiceProxy(self._map_service, GetMap)()
            except (rospy.ROSException, rospy.ServiceException):
                continue
            except rospy.ROSInterruptException:
                return
            with self._map_lock:
                if self._have_map:  # the topic won the race
                    return
            self._map_msg(response.map)
            return

    def _cmd_vel(self, msg: Twist, i: int) -> None:
        world = self.world
        if world is None:
            return  # no world yet: the robot does not exist
        try:
            world.set_command(i, msg.linear.x, msg.angular.z)
        except ValueError as exc:
            rospy.logwarn_throttle(5.0, "%s/cmd_vel ignored: %s", self.robots[i].name, exc)

    def _reset_positions(self, _req: Any) -> EmptyResponse:
        self._reset = True
        return EmptyResponse()

    def _publish_static_frames(self) -> None:
        self._static = tf2_ros.StaticTransformBroadcaster()
        transforms = []
        for frames in self.frames:
            for parent, child, x, z in ((frames["base"], frames["base_link"], 0.0, BASE_LINK_Z),
                                        (frames["base_link"], frames["scan"], SCAN_X, SCAN_Z)):
                t = TransformStamped()
                t.header.stamp = rospy.Time(0)
                t.header.frame_id, t.child_frame_id = parent, child
                t.transform.translation.x, t.transform.translation.z = x, z
                t.transform.rotation.w = 1.0
                transforms.append(t)
        self._static.sendTransform(transforms)

    # -- the loop ------------------------------------------------------------------------------

    def _take_map(self) -> None:
        with self._map_lock:
            grid, self._pending_map = self._pending_map, None
        if grid is None:
            return
        if self.world is None:
            self.world = World(grid, self.robots, self.dt, watchdog_timeout=self.config.base_watchdog_timeout,
                               lidar=self.lidar, start_time=self.time, odom_error=self.config.odom_error,
                               seed=self.config.seed)
            rospy.loginfo("simulator: world %.1f x %.1f m with %d robots", *grid.size_m, len(self.robots))
            clear = grid.clearance(self.world.poses[:, :2], float(self.world.radii.max()))
            for i in np.flatnonzero(clear < self.world.radii):
                rospy.logwarn("simulator: %s starts overlapping a wall at (%.2f, %.2f)", self.robots[i].name,
                              *self.world.poses[i, :2])
        else:
            self.world.set_map(grid)
            rospy.loginfo("simulator: map replaced (%d x %d cells)", grid.width, grid.height)

    def _stamp(self) -> rospy.Time:
        return rospy.Time.from_sec(self.time) if self.use_sim_time else rospy.Time.now()

    @staticmethod
    def _fill_odometry(msg: Odometry, stamp: rospy.Time, x: float, y: float, yaw: float,
                       vel: np.ndarray) -> None:
        msg.header.stamp = stamp
        set_pose2d(msg.pose.pose, x, y, yaw)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(vel[0]), float(vel[1])

    def _publish(self, world: World, stamp: rospy.Time) -> None:
        step = world.steps
        vel = world.velocities
        if step % self.odom_every == 0:
            odom = world.odom_poses
            tfs = []
            for i, io in enumerate(self.io):
                ox, oy, oyaw = (float(c) for c in odom[i])
                self._fill_odometry(io.odom, stamp, ox, oy, oyaw, vel[i])
                io.odom_pub.publish(io.odom)
                io.tf.header.stamp = stamp
                io.tf.transform.translation.x, io.tf.transform.translation.y = ox, oy
                io.tf.transform.rotation = yaw_to_quaternion(oyaw)
                tfs.append(io.tf)
            self.tf_pub.publish(TFMessage(transforms=tfs))  # one message for all robots
        if step % self.gt_every == 0:
            gt = world.poses
            for i, io in enumerate(self.io):
                self._fill_odometry(io.gt, stamp, float(gt[i, 0]), float(gt[i, 1]), float(gt[i, 2]), vel[i])
                io.gt_pub.publish(io.gt)
        if step % self.js_every == 0:
            pos, vel = world.wheel_positions, world.wheel_velocities
            for i, io in enumerate(self.io):
                if io.js_pub.get_num_connections() == 0:
                    continue  # nobody listens (no robot_state_publisher): building it is the cost
                io.js.header.stamp = stamp
                io.js.position = [float(pos[i, 0]), float(pos[i, 1])]
                io.js.velocity = [float(vel[i, 0]), float(vel[i, 1])]
                io.js_pub.publish(io.js)
        # Robots take turns: robot i scans on steps i, i + every, ... so the cost is spread.
        due = [i for i in range(len(self.io)) if (step - i) % self.scan_every == 0]
        if due:
            ranges = world.scan(due)
            for row, i in enumerate(due):
                io = self.io[i]
                io.scan.header.stamp = stamp
                io.scan.ranges = ranges[row].tolist()
                io.scan_pub.publish(io.scan)

    def _tick(self) -> None:
        self._take_map()
        world = self.world
        if world is not None:
            if self._reset:
                self._reset = False
                world.reset()
            events = world.step()
            self.time = world.time
            for event in events:
                rospy.logwarn("simulator: %s", event.describe())
                i = world.index[event.robot]
                self.io[i].collisions_pub.publish(UInt32(int(world.collision_counts[i])))
        else:
            self.steps += 1
            self.time = self.steps * self.dt
        stamp = self._stamp()
        if self.clock_pub is not None:
            self._clock.clock = stamp
            self.clock_pub.publish(self._clock)
        if world is not None:
            self._publish(world, stamp)

    def run(self) -> None:
        """Step until shutdown, paced to ``real_time_factor`` x the wall clock."""
        period = self.dt / self.rtf if self.rtf > 0 else 0.0
        next_wall = time.monotonic()
        while not rospy.is_shutdown():
            try:
                self._tick()
            except Exception as exc:  # one bad tick must not stop the world for every robot
                # topics closed under us while shutting down (is_shutdown turns true only after
                # the shutdown hooks that close them)
                if rospy.is_shutdown() or rospy.core.is_shutdown_requested():
                    return
                rospy.logerr_throttle(5.0, "simulator: tick failed: %r", exc)
            if period <= 0:
                continue
            next_wall += period
            delay = next_wall - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            elif delay < -0.5:  # far behind: do not try to catch up in a burst
                rospy.logwarn_throttle(10.0, "simulator: running %.2f s behind real_time_factor %.2f",
                                       -delay, self.rtf)
                next_wall = time.monotonic()


def main() -> None:
    """Entry point of ``scripts/simulator``."""
    rospy.init_node("simulator")
    try:
        node = SimulatorNode(load_config())
    except ValueError as exc:
        rospy.logfatal("simulator: %s", exc)
        raise SystemExit(1) from exc
    # load the lidar kernel before the first step, which would otherwise stall the clock for it
    seconds = compiled.warm_up()
    rospy.loginfo("simulator: kernels %s, ready in %.2f s", compiled.describe(), seconds)
    # Step in a worker thread: rospy's SIGINT handler runs in the main thread and closes every
    # topic; had it interrupted the loop inside publish(), it would deadlock on that topic's lock.
    threading.Thread(target=node.run, name="simulator_loop", daemon=True).start()
    rospy.spin()
