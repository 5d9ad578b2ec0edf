"""goal_dispatcher: drives every agent's move_base through a mission, cooperatively.

A thin adapter around :class:`nimblenav.mission.MissionScheduler`: one
``actionlib.SimpleActionClient('<ns>/move_base', MoveBaseAction)`` per agent, plan costs from
``<ns>/move_base_node/make_plan``, results and feedback queued from actionlib's threads and fed to
the scheduler from the main loop, which carries out its commands (send, cancel).

Result handling: SUCCEEDED ends a goal; ABORTED (or the dispatcher's own timeout, after which the
goal is cancelled) retries it up to the mission's ``max_attempts`` on that robot, then on others;
PREEMPTED means someone else's goal took the robot (rviz's 2D Nav Goal, another client), so the
robot is held until its move_base is idle again and the goal is retried; a robot whose move_base
disappears is dropped and its goals go to the others. A dropped robot rejoins when its move_base
is back (connected and sending status for ~server_back_s): whatever its move_base still runs from
before is cancelled (cancel-all), and it takes goals again, its own pending waypoints first. On
shutdown every running goal is cancelled.

Faults of the ground station: with ~state_file the progress is saved after every change of a
goal's state (:mod:`nimblenav.mission.progress`), and a dispatcher started again with the same
mission and state file does not send the goals already reached (failed ones are tried again). The
ROS master is polled every second (rospy does not notice it is gone); after ~master_lost_s
without it the dispatcher cancels its goals, saves its progress and summary, and exits with code 3,
to be restarted with the master. Malformed maps on ~map_topic (data length not width x height,
resolution not positive, origin not finite) are rejected, counted (``rejected_messages`` in the
progress snapshots, the summary and the state file) and never change the goal check.

ROS Parameters:
    ~mission (str): path of the mission YAML (see :mod:`nimblenav.mission.model`).
    ~mission_yaml (str or dict): the mission inline, used when ~mission is empty.
    ~agents (list of str or "a,b"): agent namespaces (turtle_0, ...); default: the mission's.
    ~action_name (str, "move_base"): the action, relative to each namespace.
    ~make_plan_service (str, "move_base_node/make_plan"): relative to each namespace; "" = no
        planner, costs are straight-line distances.
    ~plan_tolerance (float, 0.0), ~plan_timeout_s (float, 5.0), ~plan_candidates (int, 0 = all).
    ~base_frame (str, "base_footprint"): the robot frame is ``<ns>/<base_frame>``, for the start
        of plans and for straight-line estimates.
    ~server_wait_s (float, 30.0): how long to wait for the move_base servers at start.
    ~server_lost_s (float, 3.0): the agent is dropped when its move_base has been disconnected
        (the process is gone: its status topic has no publisher connected) for this long ...
    ~server_silent_s (float, 30.0): ... or, still connected, has sent no action status for this
        long (hung, or its network is cut: TCP stays connected). Kept long, because an
        overloaded machine delays status messages.
    ~server_back_s (float, 1.0): a dropped agent rejoins once its status topic is connected and
        has sent fresh status (each message less than 1 s after the previous) for this long.
    ~state_file (str, ""): save the mission's progress there (JSON, atomically) and resume from
        it at start; a file of another mission or a corrupt one is refused (exit code 2).
    ~master_lost_s (float, 5.0): exit (code 3) when the ROS master has not answered for this long
        (polled every second, wall clock); 0 = never.
    ~map_topic (str, "/map"), ~map_wait_s (float, 10.0), ~check_map (bool, true): refuse goals
        off the map; ~refuse_occupied (bool, false): also refuse goals in occupied cells.
        With ~check_map the topic stays subscribed: a new map (a new capture from map_generator)
        is logged, and every goal still waiting that it puts in an occupied cell or off the map
        fails at once (result MAP_CHANGED, the text naming the map and when it came); running
        goals are replanned by move_base on the new map and end through its result as usual.
    ~rate_hz (float, 10.0), ~cancel_wait_s (float, 2.0), ~mission_timeout_s (float, 0 = none).
    ~summary_file (str, ""): write the summary there (.json or .csv).
    ~one_shot (bool, true): exit when the mission ends; exit code 0 = every goal succeeded,
        1 = the mission ran but some goal failed, 2 = refused or could not start (also: a state
        file of another mission, or a corrupt one), 3 = the ROS master was lost (progress saved
        in ~state_file: restart the master, then the dispatcher with the same ~mission and
        ~state_file to resume).

Publishers:
    ~progress (std_msgs/String, JSON): every mission event, and a snapshot every second.
    ~summary (std_msgs/String, JSON, latched): the summary when the mission ends (or is refused).

Actions (clients):
    <ns>/move_base (move_base_msgs/MoveBaseAction), one per agent.

Services (clients):
    <ns>/move_base_node/make_plan (nav_msgs/GetPlan).
"""
from __future__ import annotations

import concurrent.futures
import dataclasses
import http.client
import json
import math
import os
import queue
import sys
import threading
import time
import xmlrpc.client
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import actionlib
import numpy as np
import rosgraph
import rospy
import tf2_ros
import yaml
from actionlib_msgs.msg import GoalStatusArray
from geometry_msgs.msg import PoseStamped
from move_base_msgs.msg import MoveBaseAction, MoveBaseGoal
from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import GetPlan, GetPlanRequest
from std_msgs.msg import String

from nimblenav.mission import (
    AgentStatus,
    CancelGoal,
    GoalSpec,
    MapCheck,
    Mission,
    MissionError,
    MissionProgress,
    MissionScheduler,
    MissionSummary,
    Outcome,
    ProgressError,
    SchedulerConfig,
    SendGoal,
    apply_progress,
    grid_check,
    load_mission,
    load_progress,
    outcome_from_status,
    parse_mission,
    progress_of,
    summary_lines,
    write_progress,
    write_summary,
)
from nimblenav.net import xmlrpc_call
from nimblenav.ros.msg_conv import grid_from_msg

EXIT_OK, EXIT_FAILED, EXIT_REFUSED, EXIT_MASTER_LOST = 0, 1, 2, 3

#: Mission events after which the state file is rewritten: each changes some goal's state.
_STATE_EVENTS = frozenset({"attempt_end", "goal_failed", "goal_resumed", "reassigned", "agent_back",
                           "map_changed", "mission_done"})
#: A rejoining agent's status messages must come at most this far apart to count as "back"
#: (actionlib servers publish status at 5 Hz by default).
_FRESH_STATUS_S = 1.0


@dataclass(frozen=True)
class DispatcherConfig:
    """Every ~parameter, read once at start."""

    mission: str
    mission_yaml: Any
    agents: Optional[Tuple[str, ...]]
    action_name: str
    make_plan_service: str
    plan_tolerance: float
    plan_timeout_s: float
    plan_candidates: int
    base_frame: str
    server_wait_s: float
    server_lost_s: float
    server_silent_s: float
    server_back_s: float
    state_file: str
    master_lost_s: float
    map_topic: str
    map_wait_s: float
    check_map: bool
    refuse_occupied: bool
    rate_hz: float
    cancel_wait_s: float
    mission_timeout_s: float
    summary_file: str
    one_shot: bool


def load_config() -> DispatcherConfig:
    """Read the node's parameters (see the module docstring)."""
    agents = rospy.get_param("~agents", None)
    if isinstance(agents, str):
        agents = [a.strip() for a in agents.replace(" ", ",").split(",") if a.strip()]
    return DispatcherConfig(
        mission=str(rospy.get_param("~mission", "")),
        mission_yaml=rospy.get_param("~mission_yaml", ""),
        agents=tuple(str(a).strip("/") for a in agents) if agents else None,
        action_name=str(rospy.get_param("~action_name", "move_base")),
        make_plan_service=str(rospy.get_param("~make_plan_service", "move_base_node/make_plan")),
        plan_tolerance=float(rospy.get_param("~plan_tolerance", 0.0)),
        plan_timeout_s=float(rospy.get_param("~plan_timeout_s", 5.0)),
        plan_candidates=int(rospy.get_param("~plan_candidates", 0)),
        base_frame=str(rospy.get_param("~base_frame", "base_footprint")),
        server_wait_s=float(rospy.get_param("~server_wait_s", 30.0)),
        server_lost_s=float(rospy.get_param("~server_lost_s", 3.0)),
        server_silent_s=float(rospy.get_param("~server_silent_s", 30.0)),
        server_back_s=float(rospy.get_param("~server_back_s", 1.0)),
        state_file=str(rospy.get_param("~state_file", "")),
        master_lost_s=float(rospy.get_param("~master_lost_s", 5.0)),
        map_topic=str(rospy.get_param("~map_topic", "/map")),
        map_wait_s=float(rospy.get_param("~map_wait_s", 10.0)),
        check_map=bool(rospy.get_param("~check_map", True)),
        refuse_occupied=bool(rospy.get_param("~refuse_occupied", False)),
        rate_hz=float(rospy.get_param("~rate_hz", 10.0)),
        cancel_wait_s=float(rospy.get_param("~cancel_wait_s", 2.0)),
        mission_timeout_s=float(rospy.get_param("~mission_timeout_s", 0.0)),
        summary_file=str(rospy.get_param("~summary_file", "")),
        one_shot=bool(rospy.get_param("~one_shot", True)),
    )


def path_length(poses: List[PoseStamped]) -> float:
    """The length of a nav_msgs/Path's poses, in metres."""
    return sum(math.hypot(b.pose.position.x - a.pose.position.x, b.pose.position.y - a.pose.position.y)
               for a, b in zip(poses, poses[1:]))


def map_problem(msg: OccupancyGrid) -> Optional[str]:
    """Why an OccupancyGrid cannot be a map (None if it can): its cells and geometry must agree.

    Checked before anything else reads it: a grid whose data do not fill width x height, or
    with a resolution or origin that is not a finite positive / finite number, would make the
    goal check index out of range or compare against NaN (every goal on or off the map).
    """
    info = msg.info
    if info.width <= 0 or info.height <= 0:
        return f"empty grid ({info.width} x {info.height} cells)"
    if len(msg.data) != info.width * info.height:
        return f"{len(msg.data)} cells of data for {info.width} x {info.height} = {info.width * info.height}"
    if not (math.isfinite(info.resolution) and info.resolution > 0):
        return f"resolution {info.resolution!r} m/cell is not a positive number"
    p, q = info.origin.position, info.origin.orientation
    if not all(math.isfinite(v) for v in (p.x, p.y, p.z, q.x, q.y, q.z, q.w)):
        return f"origin ({p.x!r}, {p.y!r}, {p.z!r}) or its orientation is not finite"
    return None


def server_ready(client: actionlib.SimpleActionClient) -> bool:
    """Is the action server connected on all five topics now? (actionlib's wait_for_server, no wait).

    actionlib only offers a blocking wait, whose timeout follows ROS time (stalled under sim time
    when /clock stops); the liveness check runs every cycle of the main loop and must not block.
    """
    ac = client.action_client
    status = ac.last_status_msg
    if not status:
        return False
    header = getattr(status, "_connection_header", None) or {}  # set by rospy on received messages
    server_id = header.get("callerid")
    if not server_id or not (ac.pub_goal.impl.has_connection(server_id)
                             and ac.pub_cancel.impl.has_connection(server_id)):
        return False
    return (any(c.callerid_pub == server_id for c in ac.result_sub.impl.connections)
            and any(c.callerid_pub == server_id for c in ac.feedback_sub.impl.connections))


class MasterWatch:
    """Polls the ROS master's getPid every ``period_s`` in a daemon thread; rospy never notices a
    master that is gone (topics keep flowing peer to peer), so the dispatcher asks itself.

    ``silent_s()`` is how long the master has not answered (wall clock: sim time may stop with it).
    """

    def __init__(self, uri: str, caller_id: str, period_s: float = 1.0, timeout_s: float = 2.0) -> None:
        self.uri = uri
        self.caller_id = caller_id
        self.period_s = period_s
        self.timeout_s = timeout_s
        self.last_ok = time.monotonic()
        self.last_error = ""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="master_watch", daemon=True)

    def start(self) -> MasterWatch:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()

    def silent_s(self) -> float:
        return time.monotonic() - self.last_ok

    def poll(self) -> bool:
        """Ask the master once; True if it answered."""
        try:
            code, _msg, _pid = xmlrpc_call(self.uri, "getPid", self.caller_id, timeout_s=self.timeout_s)
        except (OSError, xmlrpc.client.Error, http.client.HTTPException, ValueError) as exc:
            self.last_error = str(exc) or type(exc).__name__
            return False
        if code != 1:
            self.last_error = f"getPid answered code {code}"
            return False
        self.last_ok = time.monotonic()
        return True

    def _loop(self) -> None:
        while not self._stop.wait(self.period_s):
            self.poll()


def map_check_from_msg(msg: OccupancyGrid, refuse_occupied: bool) -> MapCheck:
    """A mission map check for an OccupancyGrid message."""
    grid = grid_from_msg(msg)
    origin = (msg.info.origin.position.x, msg.info.origin.position.y)
    return grid_check(grid, msg.info.resolution, origin, refuse_occupied=refuse_occupied)


def map_key(msg: OccupancyGrid) -> Tuple[Any, ...]:
    """What makes two maps the same map: geometry and cells (not the stamps, which a re-send may renew)."""
    info = msg.info
    origin = info.origin.position
    return (info.width, info.height, info.resolution, origin.x, origin.y, bytes(np.asarray(msg.data, np.int8)))


def goal_message(goal: GoalSpec, frame_id: str, stamp: Optional[rospy.Time] = None) -> MoveBaseGoal:
    """A MoveBaseGoal in ``frame_id`` with the goal's normalised yaw quaternion, stamped now.

    A fresh stamp matters: move_base cancels at once a goal stamped older than its current one.
    """
    msg = MoveBaseGoal()
    msg.target_pose.header.frame_id = frame_id
    msg.target_pose.header.stamp = rospy.Time.now() if stamp is None else stamp
    msg.target_pose.pose.position.x, msg.target_pose.pose.position.y = goal.x, goal.y
    q = msg.target_pose.pose.orientation
    q.x, q.y, q.z, q.w = goal.quaternion()
    return msg


class Agent:
    """One agent's action client, planner proxy and liveness."""

    def __init__(self, name: str, cfg: DispatcherConfig) -> None:
        self.name = name
        self.client = actionlib.SimpleActionClient(f"/{name}/{cfg.action_name}", MoveBaseAction)
        self.plan_name = f"/{name}/{cfg.make_plan_service}" if cfg.make_plan_service else ""
        self.plan_proxy = rospy.ServiceProxy(self.plan_name, GetPlan) if self.plan_name else None
        self.frame = f"{name}/{cfg.base_frame}"
        self.last_status = None  # ROS time of the last action status message
        self.last_connected = None  # ROS time its status publisher was last seen connected
        self.busy = False  # does the latest status show any goal (ours or not) still running?
        self.last_xy: Optional[Tuple[float, float]] = None
        self.active_token: Optional[int] = None
        self.warned_plan = False
        self.dropped_at: Optional[float] = None  # ROS time it was dropped (None while live)
        self.back_since: Optional[float] = None  # since when its dropped server looks back
        self.prev_status: Optional[float] = None  # the status message before last_status
        self.status_sub = rospy.Subscriber(f"/{name}/{cfg.action_name}/status", GoalStatusArray,
                                            self._on_status, queue_size=1)

    def _on_status(self, msg: GoalStatusArray) -> None:
        self.prev_status, self.last_status = self.last_status, rospy.get_time()
        # PENDING, ACTIVE, PREEMPTING, RECALLING: move_base is still busy with some goal.
        self.busy = any(s.status in (0, 1, 6, 7) for s in msg.status_list)


class GoalDispatcher:
    """The node: mission in, goals out, summary at the end."""

    def __init__(self, cfg: DispatcherConfig, mission: Mission, first_map: Optional[OccupancyGrid] = None,
                 resume: Optional[MissionProgress] = None) -> None:
        self.cfg = cfg
        self.mission = mission
        # the map the mission was checked against: the latched copy the subscriber gets first is no change
        self._map_key = map_key(first_map) if first_map is not None else None
        self.events: queue.Queue = queue.Queue()
        self.progress_pub = rospy.Publisher("~progress", String, queue_size=100, latch=True)
        self.summary_pub = rospy.Publisher("~summary", String, queue_size=1, latch=True)
        self.tf_buffer = tf2_ros.Buffer()
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.agents: Dict[str, Agent] = {n: Agent(n, cfg) for n in mission.agents}
        self.pool = concurrent.futures.ThreadPoolExecutor(max_workers=max(2, len(self.agents)))
        # Batches run one worker per agent; their service calls go through self.pool (kept apart,
        # so a full batch cannot starve the calls it waits for).
        self.batch_pool = concurrent.futures.ThreadPoolExecutor(max_workers=max(1, len(self.agents)))
        self.scheduler = MissionScheduler(
            mission, cost_fn=self.plan_cost, estimate_fn=self.estimate, clock=rospy.get_time,
            batch_cost_fn=self.batch_plan_costs,
            config=SchedulerConfig(plan_candidates=cfg.plan_candidates, cancel_wait_s=cfg.cancel_wait_s,
                                   mission_timeout_s=cfg.mission_timeout_s))
        self.rejected_messages = 0  # malformed input messages (maps), counted in the callbacks
        self.master_lost = ""  # why the master is considered lost ("" while it answers)
        self.master_watch: Optional[MasterWatch] = None
        if resume is not None:
            reached = apply_progress(self.scheduler, resume)
            self.rejected_messages = resume.rejected_messages
            rospy.loginfo("resuming mission %s from %s: %d of %d goals already reached%s", mission.name,
                          cfg.state_file, len(reached), len(mission.goals),
                          f" ({', '.join(reached)}): not sent again" if reached else "")
        self.lock = threading.Lock()
        self.map_sub = (rospy.Subscriber(cfg.map_topic, OccupancyGrid, self._on_map, queue_size=1, buff_size=2 ** 24)
                        if cfg.check_map else None)
        rospy.on_shutdown(self.shutdown)

    def _on_map(self, msg: OccupancyGrid) -> None:
        """A map on ~map_topic: if it differs from the last one, queue its check for the main loop.

        A malformed one is rejected first (counted, one throttled warning): it must not replace
        the map the goals are checked against.
        """
        problem = map_problem(msg)
        if problem is not None:
            self.rejected_messages += 1  # only this callback's thread writes it
            rospy.logwarn_throttle(5.0, f"rejected a malformed map on {self.cfg.map_topic} ({problem}); "
                                        f"{self.rejected_messages} rejected so far, the goal check is unchanged")
            return
        key = map_key(msg)
        if key == self._map_key:
            return
        first = self._map_key is None
        self._map_key = key
        if first:
            return  # no mission map to compare with (not expected with ~check_map)
        try:
            check = map_check_from_msg(msg, refuse_occupied=True)
        except ValueError as exc:
            rospy.logerr("ignoring a bad map on %s: %s", self.cfg.map_topic, exc)
            return
        info = msg.info
        described = (f"{info.width} x {info.height} cells at {info.resolution:g} m/cell, origin "
                     f"({info.origin.position.x:g}, {info.origin.position.y:g})")
        self.events.put(("map", "", 0, check, described))

    # --------------------------------------------------------------------- positions and costs
    def pose_xy(self, agent: Agent) -> Optional[Tuple[float, float]]:
        """The agent's position in the mission frame: tf first, else its last feedback."""
        try:
            # The latest transform, without waiting: a wait would follow sim time, which may stall.
            tf = self.tf_buffer.lookup_transform(self.mission.frame_id, agent.frame, rospy.Time(0))
            return (tf.transform.translation.x, tf.transform.translation.y)
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException):
            return agent.last_xy

    def estimate(self, name: str, goal: GoalSpec) -> Optional[float]:
        """The straight-line distance from the agent to the goal (None if its pose is unknown)."""
        xy = self.pose_xy(self.agents[name])
        return None if xy is None else math.hypot(goal.x - xy[0], goal.y - xy[1])

    def plan_cost(self, name: str, goal: GoalSpec) -> Optional[float]:
        """The planned path length from make_plan; None when the planner finds no path.

        When the service is missing or fails (it refuses while a goal is active), the
        straight-line estimate stands in, so a mission still runs on a stack without make_plan.
        """
        agent = self.agents[name]
        if agent.plan_proxy is None:
            return self.estimate(name, goal)
        req = GetPlanRequest()
        xy = self.pose_xy(agent)
        if xy is not None:
            req.start.header.frame_id = self.mission.frame_id
            req.start.pose.position.x, req.start.pose.position.y = xy
            req.start.pose.orientation.w = 1.0
        # else: an empty start frame asks move_base to plan from the robot's own pose
        req.goal = goal_message(goal, self.mission.frame_id).target_pose
        req.tolerance = self.cfg.plan_tolerance
        try:
            agent.plan_proxy.wait_for_service(timeout=min(1.0, self.cfg.plan_timeout_s))
            future = self.pool.submit(agent.plan_proxy.call, req)
            resp = future.result(timeout=self.cfg.plan_timeout_s)
        except (rospy.ROSException, rospy.ServiceException, concurrent.futures.TimeoutError) as exc:
            if not agent.warned_plan:
                rospy.logwarn("%s: make_plan (%s) unavailable (%s); using straight-line costs",
                              name, agent.plan_name, exc)
                agent.warned_plan = True
            return self.estimate(name, goal)
        if not resp.plan.poses:
            return None
        return path_length(resp.plan.poses)

    def batch_plan_costs(self, pairs: List[Tuple[str, GoalSpec]]) -> Dict[Tuple[str, str], Optional[float]]:
        """Plan many pairs: each agent's in turn on its own move_base, the agents in parallel."""
        by_agent: Dict[str, List[GoalSpec]] = {}
        for name, goal in pairs:
            by_agent.setdefault(name, []).append(goal)

        def plan_all(name: str) -> Dict[Tuple[str, str], Optional[float]]:
            return {(name, g.goal_id): self.plan_cost(name, g) for g in by_agent[name]}

        results: Dict[Tuple[str, str], Optional[float]] = {}
        for future in [self.batch_pool.submit(plan_all, n) for n in by_agent]:
            results.update(future.result())
        return results

    # --------------------------------------------------------------------- start
    def wait_for_servers(self) -> List[str]:
        """Wait for every move_base at once, up to ~server_wait_s of wall time; returns those up.

        Each wait runs in its own daemon thread, joined against a wall-clock deadline: under sim
        time, actionlib's own timeout never expires while /clock has not started.
        """
        up: List[str] = []

        def wait(name: str) -> None:
            if self.agents[name].client.wait_for_server(rospy.Duration(self.cfg.server_wait_s)):
                up.append(name)  # list.append is atomic

        threads = [threading.Thread(target=wait, args=(n,), daemon=True) for n in self.agents]
        for thread in threads:
            thread.start()
        deadline = time.monotonic() + self.cfg.server_wait_s
        for thread in threads:
            thread.join(max(0.0, deadline - time.monotonic()))
        ready = [n for n in self.agents if n in up]
        for name, agent in self.agents.items():
            if name in ready:
                agent.last_status = agent.last_connected = rospy.get_time()
            else:
                rospy.logerr("%s: no move_base action server at %s within %.0f s: dropped",
                             name, agent.client.action_client.ns, self.cfg.server_wait_s)
        return ready

    # --------------------------------------------------------------------- actionlib callbacks
    def _done_cb(self, name: str, token: int):
        def done(state: int, _result: Any) -> None:
            text = self.agents[name].client.get_goal_status_text()
            self.events.put(("result", name, token, state, text))
        return done

    def _feedback_cb(self, name: str, token: int):
        def feedback(fb: Any) -> None:
            p = fb.base_position.pose.position
            self.events.put(("feedback", name, token, p.x, p.y))
        return feedback

    # --------------------------------------------------------------------- the loop
    def _drain_inputs(self) -> None:
        while True:
            try:
                kind, name, token, *rest = self.events.get_nowait()
            except queue.Empty:
                return
            if kind == "map":
                check, described = rest
                rospy.logwarn("the map on %s changed (%s): re-checking the goals still waiting", self.cfg.map_topic,
                              described)
                failed = self.scheduler.on_map_change(check, self.cfg.map_topic)
                if failed:
                    rospy.logwarn("the new map makes goal(s) %s unreachable: failed", ", ".join(failed))
                continue
            if kind == "feedback":
                self.agents[name].last_xy = (rest[0], rest[1])
                self.scheduler.on_feedback(name, token, rest[0], rest[1])
                continue
            state, text = rest
            try:
                outcome = outcome_from_status(state)
            except ValueError:
                outcome = Outcome.LOST
            if self.agents[name].active_token == token:
                self.agents[name].active_token = None
            self.scheduler.on_result(name, token, outcome, text or "")

    def _check_rejoin(self, name: str, agent: Agent, now: float) -> None:
        """A dropped agent whose move_base is back (connected, fresh status for ~server_back_s) rejoins."""
        fresh = (agent.status_sub.get_num_connections() > 0 and agent.last_status is not None
                 and agent.prev_status is not None
                 and agent.last_status > (agent.dropped_at if agent.dropped_at is not None else -math.inf)
                 and now - agent.last_status < _FRESH_STATUS_S
                 and agent.last_status - agent.prev_status < _FRESH_STATUS_S
                 and server_ready(agent.client))
        if not fresh:
            agent.back_since = None
            return
        if agent.back_since is None:
            agent.back_since = now
        if now - agent.back_since < self.cfg.server_back_s:
            return
        # Whatever it still runs from before its drop (a cut network hid our cancel) must stop.
        agent.client.cancel_all_goals()
        lost_for = now - agent.dropped_at if agent.dropped_at is not None else 0.0
        agent.dropped_at = agent.back_since = None
        agent.active_token = None
        agent.last_connected = now
        if self.scheduler.on_agent_back(name):
            rospy.logwarn("%s: move_base server %s is back after %.1f s: cancelled whatever it still ran, "
                          "the agent rejoins the mission", name, agent.client.action_client.ns, lost_for)

    def _check_liveness(self) -> None:
        """Release held agents whose move_base is idle; drop agents whose move_base is gone;
        let dropped agents whose move_base is back rejoin."""
        now = rospy.get_time()
        live = self.scheduler.live_agents()
        for name, agent in self.agents.items():
            if name not in live:
                if not self.scheduler.done:
                    if agent.dropped_at is None:
                        agent.dropped_at = now  # dropped at start: its server never came up
                    self._check_rejoin(name, agent, now)
                continue
            if agent.last_status is None:
                continue
            info = self.scheduler.agents[name]
            if info.status is AgentStatus.HELD and agent.last_status > info.since and not agent.busy:
                rospy.loginfo("%s: move_base is idle again after someone else's goal", name)
                self.scheduler.on_agent_free(name)
            if agent.status_sub.get_num_connections() > 0:
                agent.last_connected = now
            gone = now - (agent.last_connected or agent.last_status)
            silent = now - agent.last_status
            if gone > self.cfg.server_lost_s:
                reason = f"move_base server {agent.client.action_client.ns} gone (disconnected {gone:.1f} s)"
            elif silent > self.cfg.server_silent_s:
                reason = f"move_base server {agent.client.action_client.ns} silent for {silent:.1f} s"
            else:
                continue
            rospy.logerr("%s: %s: dropped, its goals go to the others", name, reason)
            agent.client.cancel_goal()  # in case it only stalled: it must not drive on
            agent.active_token = None
            agent.dropped_at, agent.back_since = now, None
            self.scheduler.on_agent_lost(name, reason)

    def _execute(self, commands: List[Any]) -> None:
        for cmd in commands:
            agent = self.agents[cmd.agent]
            if isinstance(cmd, SendGoal):
                agent.client.send_goal(goal_message(cmd.goal, cmd.frame_id),
                                       done_cb=self._done_cb(cmd.agent, cmd.token),
                                       feedback_cb=self._feedback_cb(cmd.agent, cmd.token))
                agent.active_token = cmd.token
            elif isinstance(cmd, CancelGoal):
                rospy.logwarn("%s: cancelling goal %s: %s", cmd.agent, cmd.goal_id, cmd.reason)
                if agent.active_token == cmd.token:
                    agent.client.cancel_goal()

    def _publish_events(self) -> None:
        changed = False
        for event in self.scheduler.drain_events():
            self.progress_pub.publish(String(data=json.dumps(event)))
            rospy.loginfo("mission: %s", _event_text(event))
            changed = changed or event.get("event") in _STATE_EVENTS
        if changed:
            self.save_state()

    def _publish_snapshot(self) -> None:
        snap = self.scheduler.progress()
        snap["event"] = "progress"
        snap["rejected_messages"] = self.rejected_messages
        self.progress_pub.publish(String(data=json.dumps(snap)))

    def save_state(self) -> None:
        """Rewrite ~state_file (atomically) with every goal's state; a failure is logged, not fatal."""
        if not self.cfg.state_file:
            return
        try:
            write_progress(progress_of(self.scheduler, self.rejected_messages), self.cfg.state_file)
        except (OSError, ValueError) as exc:
            rospy.logerr_throttle(10.0, f"cannot write the state file {self.cfg.state_file}: {exc}")

    def _check_master(self) -> bool:
        """True (and ``master_lost`` set) once the master has not answered for ~master_lost_s."""
        watch = self.master_watch
        if watch is None or self.cfg.master_lost_s <= 0 or watch.silent_s() < self.cfg.master_lost_s:
            return False
        saved = f"progress saved in {self.cfg.state_file}" if self.cfg.state_file else "no ~state_file set"
        self.master_lost = (f"ROS master at {watch.uri} unreachable for {watch.silent_s():.0f} s "
                            f"({watch.last_error}): exiting; {saved}; restart the master and the dispatcher "
                            "with the same ~mission and ~state_file to resume")
        return True

    def run(self) -> int:
        """Run the mission to its end; returns the exit code."""
        up = self.wait_for_servers()
        with self.lock:
            for name in self.agents:
                if name not in up:
                    self.scheduler.on_agent_lost(name, "no move_base action server at start")
        if not up:
            rospy.logerr("mission %s: no agent's move_base came up; nothing to do", self.mission.name)
        self.master_watch = MasterWatch(rosgraph.get_master_uri(), rospy.get_name()).start()
        rate = rospy.Rate(self.cfg.rate_hz)
        last_snapshot = 0.0
        while not rospy.is_shutdown():
            if self._check_master():
                break
            with self.lock:
                try:
                    self._drain_inputs()
                    self._check_liveness()
                    self._execute(self.scheduler.step())
                    self._publish_events()
                    if time.monotonic() - last_snapshot >= 1.0:
                        self._publish_snapshot()
                        last_snapshot = time.monotonic()
                except Exception as exc:  # one bad cycle must not end the mission
                    rospy.logerr_throttle(5.0, f"dispatcher cycle failed: {exc!r}")
                if self.scheduler.done:
                    break
            try:
                self._sleep_cycle(rate)
            except rospy.ROSInterruptException:
                break
        self.master_watch.stop()
        if self.master_lost:
            rospy.logerr("%s", self.master_lost)
            with self.lock:  # cancels go peer to peer: they still reach the robots
                self._execute(self.scheduler.stop("ROS master lost"))
            self.finish()
            return EXIT_MASTER_LOST
        if not self.scheduler.done:  # interrupted: the shutdown hook has cancelled the goals
            with self.lock:
                self.scheduler.stop("dispatcher shut down")
            self.finish()
            return EXIT_FAILED
        self.finish()
        if not up:
            return EXIT_REFUSED
        return EXIT_OK if self.scheduler.succeeded else EXIT_FAILED

    def _sleep_cycle(self, rate: rospy.Rate) -> None:
        """``rate.sleep()``, but under sim time one that also ends once the master is lost.

        Under sim time ``rate.sleep()`` waits for ``/clock``; when the simulator goes with the
        master (roslaunch stopped on the base station) the clock never comes, and the loop would
        hang instead of exiting with the progress saved.
        """
        if rospy.rostime.is_wallclock():
            rate.sleep()
            return
        end = rospy.get_time() + 1.0 / self.cfg.rate_hz
        cond = rospy.rostime.get_rostime_cond()
        while rospy.get_time() < end:
            if rospy.is_shutdown():
                raise rospy.ROSInterruptException("ROS shutdown request")
            watch = self.master_watch
            if watch is not None and 0 < self.cfg.master_lost_s <= watch.silent_s():
                return  # the loop's master check says the rest
            with cond:
                cond.wait(0.1)  # notified on every /clock message

    def finish(self) -> None:
        """Log, publish and write the summary; save the state file a last time."""
        self.save_state()
        summary = dataclasses.replace(self.scheduler.summary(), rejected_messages=self.rejected_messages)
        for line in summary_lines(summary):
            (rospy.loginfo if summary.succeeded else rospy.logwarn)(line)
        if not rospy.is_shutdown() and not self.master_lost:
            self._publish_snapshot()
            self.summary_pub.publish(String(data=json.dumps(summary.to_dict())))
        if self.cfg.summary_file:
            try:
                write_summary(summary, self.cfg.summary_file)
                rospy.loginfo("summary written to %s", self.cfg.summary_file)
            except (OSError, ValueError) as exc:
                rospy.logerr("cannot write the summary to %s: %s", self.cfg.summary_file, exc)

    def shutdown(self) -> None:
        """Cancel every goal this dispatcher still has running (rospy calls this on shutdown)."""
        # No lock: the main loop may hold it while rospy shuts down; cancel_goal is thread-safe.
        cancelled = [n for n, a in self.agents.items() if a.active_token is not None]
        for name in cancelled:
            self.agents[name].client.cancel_goal()
            self.agents[name].active_token = None
        if cancelled:
            rospy.logwarn("shutdown: cancelled the goals of %s", ", ".join(cancelled))
            time.sleep(0.3)  # let the cancel messages leave before the connections close
        self.pool.shutdown(wait=False)
        self.batch_pool.shutdown(wait=False)


def _event_text(event: Dict[str, Any]) -> str:
    fields = " ".join(f"{k}={v}" for k, v in event.items() if k not in ("event", "t"))
    return f"[{event.get('t', 0):.1f} s] {event.get('event')} {fields}"


def wait_for_map(cfg: DispatcherConfig) -> OccupancyGrid:
    """The first well-formed map on ~map_topic within ~map_wait_s (MissionError if none came).

    Malformed maps are skipped with a warning: the mission is checked against a real map or not at all.
    """
    deadline = time.monotonic() + cfg.map_wait_s
    last_problem = ""
    while True:
        left = deadline - time.monotonic()
        try:
            if left <= 0:
                raise rospy.ROSException("timeout")
            msg = rospy.wait_for_message(cfg.map_topic, OccupancyGrid, timeout=left)
        except rospy.ROSException:
            why = f" (the last one was malformed: {last_problem})" if last_problem else ""
            raise MissionError([f"no map on {cfg.map_topic} within {cfg.map_wait_s:g} s{why}, so goals cannot "
                                "be checked against it (start the map server, or set ~check_map false)"],
                               cfg.mission or "~mission_yaml") from None
        last_problem = map_problem(msg) or ""
        if not last_problem:
            return msg
        rospy.logwarn_throttle(5.0, f"skipping a malformed map on {cfg.map_topic}: {last_problem}")


def read_mission(cfg: DispatcherConfig) -> Tuple[Mission, Optional[OccupancyGrid]]:
    """Load and validate the mission named by the parameters (MissionError if refused).

    Returns the mission and the map it was checked against (None without ~check_map).
    """
    map_check = None
    msg = None
    if cfg.check_map:
        msg = wait_for_map(cfg)
        map_check = map_check_from_msg(msg, cfg.refuse_occupied)
    agents = list(cfg.agents) if cfg.agents else None
    if cfg.mission:
        return load_mission(cfg.mission, agents, map_check), msg
    if isinstance(cfg.mission_yaml, dict):
        return parse_mission(cfg.mission_yaml, agents, map_check, "~mission_yaml"), msg
    if isinstance(cfg.mission_yaml, str) and cfg.mission_yaml.strip():
        try:
            data = yaml.safe_load(cfg.mission_yaml)
        except yaml.YAMLError as exc:
            raise MissionError([f"not valid YAML: {exc}"], "~mission_yaml") from exc
        return parse_mission(data, agents, map_check, "~mission_yaml"), msg
    raise MissionError(["no mission: set ~mission (a YAML file) or ~mission_yaml"], rospy.get_name())


def refuse(cfg: DispatcherConfig, error: MissionError) -> None:
    """Report a refused mission: log each problem, publish and write a summary saying so."""
    rospy.logerr("%s", error)
    summary = MissionSummary.refusal(error.source, list(error.problems))
    pub = rospy.Publisher("~summary", String, queue_size=1, latch=True)
    pub.publish(String(data=json.dumps(summary.to_dict())))
    if cfg.summary_file:
        try:
            write_summary(summary, cfg.summary_file)
        except (OSError, ValueError) as exc:
            rospy.logerr("cannot write the summary to %s: %s", cfg.summary_file, exc)


def main() -> None:
    """Entry point of scripts/goal_dispatcher."""
    rospy.init_node("goal_dispatcher")
    cfg = load_config()
    try:
        mission, first_map = read_mission(cfg)
    except MissionError as error:
        refuse(cfg, error)
        code = EXIT_REFUSED
    else:
        rospy.loginfo("mission %s from %s: %d goal(s) for %s", mission.name, mission.source,
                      len(mission.goals), ", ".join(mission.agents))
        try:
            resume = load_progress(cfg.state_file, mission) if cfg.state_file else None
        except ProgressError as exc:
            # Refused, and the file is left as it is: it is the evidence of what happened.
            refuse(cfg, MissionError([str(exc)], cfg.state_file))
            code = EXIT_REFUSED
        else:
            node = GoalDispatcher(cfg, mission, first_map, resume)
            code = node.run()
    if code == EXIT_MASTER_LOST:
        _exit_without_master(code)
    if not cfg.one_shot and not rospy.is_shutdown():
        rospy.spin()
    time.sleep(0.2)  # latched summary: let subscribers that are connecting get it
    rospy.signal_shutdown(f"mission ended, exit code {code}")
    sys.exit(code)


def _exit_without_master(code: int) -> None:
    """Shut rospy down and exit, not waiting long: unregistering from a master that is gone can
    hang on a cut network (rospy's XML-RPC calls have no timeout)."""
    done = threading.Event()

    def shut() -> None:
        rospy.signal_shutdown("ROS master lost")
        done.set()

    threading.Thread(target=shut, daemon=True).start()
    done.wait(3.0)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
