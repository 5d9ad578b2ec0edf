"""``run_demo``: NimbleNav's main job in one command, headless, from an overhead image to goals reached.

    rosrun nimblenav run_demo [--image overhead.png] [--robots 2] [--rviz] [--out out/demo]

Steps (each logged as ``[demo] n/8 ...``):

1. the overhead image: the user's (``--image``) or a generated arena with a hard shadow;
2. the map: segmentation (controlled or U-Net) and scaling to ``<out>/map.pgm`` + ``map.yaml``;
3. the plan: reachable, spread-out starts and goals -> ``robots.yaml`` and ``mission.yaml``;
4. the stack: ``roslaunch`` of ``<out>/demo.launch`` (multi_turtle.launch: map server,
   simulator, per robot robot_state_publisher, fake_localization, move_base) on a master of its
   own, on a free port, so a roscore already running is never touched;
5. the stack is up: /map served, every robot's ground truth and ``initialpose`` subscriber seen;
6. localisation: each robot's initial pose published on ``<ns>/initialpose`` as rviz's
   "2D Pose Estimate" does (:mod:`nimblenav.ros.set_initial_pose`), confirmed on ``amcl_pose``;
7. the mission: ``goal_dispatcher`` (one-shot) drives every robot to its goals, while this node
   records each robot's ground-truth path and the global plan of each goal;
8. the results: ``summary.json`` and ``mission.png`` written atomically, a plain verdict printed,
   everything shut down (roslaunch, then its whole process group if anything lingers).

Exit status: 0 when every goal was reached, 1 when the mission failed (the log and the summary
say which goal and why), 2 on bad input or when the stack did not come up.
ROS-free work (options, files, summary) lives in :mod:`nimblenav.demo`.
"""
from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from typing import Callable, Dict, List, Optional, Sequence

import yaml

from nimblenav import demo
from nimblenav.mapping.map_files import read_map
from nimblenav.mission import MissionError, grid_check, parse_mission

LOG = logging.getLogger("nimblenav.demo")
STEPS = 8
#: Exit status after Ctrl-C or SIGTERM (the shell's 128 + SIGINT).
EXIT_INTERRUPTED = 130
#: Initial poses must be confirmed this closely on amcl_pose (fake_localization: exactly).
POSE_XY_TOL, POSE_YAW_TOL = 0.05, 0.05
#: Driven-path samples closer than this to the previous one are dropped (m).
PATH_STEP_M = 0.01


def step(n: int, text: str) -> None:
    """A progress line for step ``n`` of :data:`STEPS`."""
    LOG.info("%d/%d %s", n, STEPS, text)


def wait_until(condition: Callable[[], bool], timeout: float, alive: Callable[[], Optional[str]],
               period: float = 0.1) -> bool:
    """Poll ``condition`` on the wall clock (sim time may not run yet) until true or ``timeout``.

    ``alive`` returns a reason when waiting is pointless (roslaunch died); it raises then.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        reason = alive()
        if reason:
            raise StackError(reason)
        time.sleep(period)
    return bool(condition())


class StackError(RuntimeError):
    """The ROS stack did not come up or died; the message says what was missing."""


class Child:
    """One command in a session of its own, its output in a log file, stopped with escalation."""

    def __init__(self, name: str, cmd: Sequence[str], log_path: str, env: Dict[str, str]) -> None:
        self.name = name
        self.log_path = log_path
        self._log = open(log_path, "ab")  # noqa: SIM115 (kept open for the child's lifetime)
        self.proc = subprocess.Popen(list(cmd), stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=env, start_new_session=True)

    def dead(self) -> Optional[str]:
        """Why the command is gone (with its log's last lines), or None while it runs."""
        code = self.proc.poll()
        if code is None:
            return None
        return f"{self.name} exited with code {code}; its log ({self.log_path}) ends:\n{tail(self.log_path)}"

    def stop(self, grace_s: float = 20.0) -> None:
        """SIGINT (roslaunch stops its nodes), then TERM, then KILL what is left of the session.

        The group is the child's own session (``start_new_session``): its pid is the group id,
        so a node that outlived roslaunch is still found and ended, and nothing else is touched.
        """
        pgid = self.proc.pid
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(grace_s)
            except subprocess.TimeoutExpired:
                LOG.warning("%s did not stop within %.0f s of SIGINT", self.name, grace_s)
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if not _group_alive(pgid):
                break
            LOG.warning("sending %s to what is left of %s's process group %d", sig.name, self.name, pgid)
            _signal_group(pgid, sig)
            deadline = time.monotonic() + 5.0
            while _group_alive(pgid) and time.monotonic() < deadline:
                self.proc.poll()  # reap the child itself, or the group never looks empty
                time.sleep(0.1)
        self.proc.wait()
        self._log.close()


class Launch:
    """The demo's own ROS master on ``port``, then ``roslaunch`` of the demo's launch file on it.

    The master is started first, and waited for as long as the start-up allows: roslaunch gives
    a master it starts itself only 10 s, which a busy machine can exceed.
    """

    def __init__(self, launch_file: str, port: int, logs: str, env: Dict[str, str]) -> None:
        self.launch_file = launch_file
        self.logs = logs
        self.env = env
        self.master = Child("rosmaster", ["rosmaster", "--core", "-p", str(port), "-w", "3"],
                            os.path.join(logs, "rosmaster.log"), env)
        self.roslaunch: Optional[Child] = None
        self.log_path = os.path.join(logs, "roslaunch.log")

    def start_roslaunch(self) -> None:
        """roslaunch the demo's file (the master is up): it adds rosout and every node."""
        self.roslaunch = Child("roslaunch", ["roslaunch", self.launch_file], self.log_path, self.env)

    def dead(self) -> Optional[str]:
        """Why the stack is gone, or None while the master (and roslaunch, once started) run."""
        return self.master.dead() or (self.roslaunch.dead() if self.roslaunch is not None else None)

    def stop(self) -> None:
        """roslaunch first (it stops its nodes), then the master."""
        if self.roslaunch is not None:
            self.roslaunch.stop()
        self.master.stop(10.0)


def _signal_group(pgid: int, sig: signal.Signals) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pgid, sig)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def tail(path: str, lines: int = 15) -> str:
    """The last ``lines`` lines of a text file ('' if it cannot be read)."""
    try:
        with open(path, "rb") as handle:
            data = handle.read()[-20000:]
    except OSError:
        return ""
    return "\n".join(data.decode("utf-8", "replace").splitlines()[-lines:])


class Recorder:
    """Subscribes to what the figure and the summary need, per robot, from the demo's own node."""

    def __init__(self, names: Sequence[str]) -> None:
        import rospy
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from move_base_msgs.msg import MoveBaseActionGoal
        from nav_msgs.msg import OccupancyGrid, Odometry, Path
        from std_msgs.msg import String, UInt32

        self.lock = threading.Lock()
        self.names = list(names)
        self.driven: Dict[str, List[demo.XY]] = {n: [] for n in names}
        self.plans: Dict[str, List[List[demo.XY]]] = {n: [] for n in names}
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
            if not path or demo._distance(path[-1], (p.x, p.y)) >= PATH_STEP_M:
                path.append((float(p.x), float(p.y)))

    def _on_goal(self, _msg: object, name: str) -> None:
        with self.lock:
            self.want_plan[name] = True  # the first plan after a new goal is that goal's plan

    def _on_plan(self, msg, name: str) -> None:
        if not msg.poses:
            return
        with self.lock:
            if self.want_plan[name]:
                self.plans[name].append([(float(s.pose.position.x), float(s.pose.position.y))
                                         for s in msg.poses])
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

    def recordings(self) -> Dict[str, demo.Recording]:
        """A copy of what was recorded, per robot."""
        with self.lock:
            return {n: demo.Recording(list(self.driven[n]), [list(p) for p in self.plans[n]],
                                      self.collisions.get(n)) for n in self.names}

    def close(self) -> None:
        for sub in self.subs:
            sub.unregister()


def localise(plans: Sequence[demo.RobotPlan], recorder: Recorder, timeout: float,
             alive: Callable[[], Optional[str]]) -> List[str]:
    """Publish each robot's start as its initial pose until amcl_pose confirms it; unconfirmed names."""
    import rospy
    from geometry_msgs.msg import PoseWithCovarianceStamped

    from nimblenav.ros.set_initial_pose import initial_pose_msg, initialpose_topic, pose_matches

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


def node_executable(name: str, pkg: str = "nimblenav") -> str:
    """The executable roslaunch would run for ``<node pkg=pkg type=name>``.

    Not ``rosrun``: it asks which copy to run when it finds more than one (and in this
    repository's layout, the workspace inside the package, it always does).
    """
    import roslib.packages

    found = roslib.packages.find_node(pkg, name)
    if not found:
        raise StackError(f"cannot find the {pkg} node {name}: is the catkin workspace built and sourced?")
    return found[0]


def run_dispatcher(opts: demo.DemoOptions, mission_yaml: str, summary_path: str, log_path: str,
                   env: Dict[str, str], alive: Callable[[], Optional[str]],
                   children: List[Child], on_tick: Callable[[], None] = lambda: None) -> Optional[int]:
    """Run ``goal_dispatcher`` one-shot to the mission's end; its exit code (None if it hung).

    It is appended to ``children`` at once, so that an interrupt stops it too (SIGINT: it
    cancels its goals and writes its summary). ``on_tick`` is called every 0.2 s while it runs.
    """
    cmd = [node_executable("goal_dispatcher"), "__name:=goal_dispatcher", f"_mission:={mission_yaml}",
           f"_summary_file:={summary_path}", f"_mission_timeout_s:={opts.timeout:g}",
           f"_server_wait_s:={opts.startup_timeout:g}", "_one_shot:=true"]
    child = Child("goal_dispatcher", cmd, log_path, env)
    children.append(child)
    # The dispatcher enforces the mission limit itself (sim time); this wall-clock limit is the backstop.
    limit = time.monotonic() + opts.timeout + opts.startup_timeout + 30.0
    while child.proc.poll() is None and time.monotonic() < limit:
        if alive():
            LOG.error("the stack died during the mission")
            break
        on_tick()
        time.sleep(0.2)
    if child.proc.poll() is None:
        LOG.error("stopping goal_dispatcher (SIGINT: it cancels its goals and writes its summary)")
    hung = not _stops_within(child, 15.0)
    child.stop(15.0)
    return None if hung else child.proc.returncode


def _stops_within(child: Child, seconds: float) -> bool:
    """SIGINT ``child`` if it still runs; True if it then ends by itself within ``seconds``."""
    if child.proc.poll() is not None:
        return True
    child.proc.send_signal(signal.SIGINT)
    try:
        child.proc.wait(seconds)
    except subprocess.TimeoutExpired:
        return False
    return True


class GraphSnapshot:
    """Writes the ROS graph once, as soon as the first goal is on its way (every node connected)."""

    def __init__(self, master, recorder: Recorder, path: str) -> None:
        self.master, self.recorder, self.path = master, recorder, path
        self.done = False

    def tick(self) -> None:
        if self.done or not self.recorder.goal_sent:
            return
        self.done = True
        time.sleep(1.0)  # move_base's plan and cmd_vel connections follow the goal within a moment
        try:
            publishers, subscribers, _services = self.master.getSystemState()
        except OSError as exc:
            LOG.warning("   no ROS graph snapshot: %s", exc)
            return
        from nimblenav.io_utils import atomic_write_text

        atomic_write_text(self.path, demo.graph_dot(publishers, subscribers))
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


def start_xvfb(env: Dict[str, str], logs: str) -> Child:
    """A virtual screen for ``--rviz`` without a display; sets DISPLAY and software GL in ``env``.

    Xvfb keeps its screen in ``<logs>/xvfb/Xvfb_screen0`` (``-fbdir``), which
    :func:`save_screenshot` turns into ``rviz.png``: the paper's rviz figures, headless.
    """
    number = demo.free_display()
    fbdir = os.path.join(logs, "xvfb")
    os.makedirs(fbdir, exist_ok=True)
    child = Child("Xvfb", ["Xvfb", f":{number}", "-screen", "0", "1280x900x24", "-fbdir", fbdir,
                           "-nolisten", "tcp"], os.path.join(logs, "xvfb.log"), env)
    env.update(DISPLAY=f":{number}", LIBGL_ALWAYS_SOFTWARE="1")
    LOG.info("   rviz on a virtual screen (Xvfb :%d); its view is saved as %s at the end", number, demo.RVIZ_PNG)
    return child


def save_screenshot(logs: str, path: str) -> None:
    """Save the virtual screen (rviz's window, at the top left) as a PNG; a warning if it cannot."""
    import cv2

    time.sleep(2.0)  # let rviz draw the final poses and plans
    try:
        rgb = demo.read_xwd(os.path.join(logs, "xvfb", "Xvfb_screen0"))
        demo.write_png(path, cv2.cvtColor(rgb[:820, :1220], cv2.COLOR_RGB2BGR))
        LOG.info("   rviz view saved to %s", path)
    except (OSError, ValueError) as exc:
        LOG.warning("   no rviz screenshot: %s", exc)


def _load_json(path: str) -> Optional[dict]:
    try:
        with open(path, encoding="utf-8") as handle:
            return json.load(handle)
    except (OSError, ValueError):
        return None


def _configure_logging() -> None:
    handler = logging.StreamHandler(sys.stdout)
    handler.setFormatter(logging.Formatter("[demo %(asctime)s] %(message)s", "%H:%M:%S"))
    LOG.handlers[:] = [handler]
    LOG.setLevel(logging.INFO)
    LOG.propagate = False


def _interrupt(signum: int, _frame: object) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # once: the clean-up that follows must not be cut short
    raise KeyboardInterrupt(f"signal {signum}")


def run(argv: Sequence[str]) -> int:
    """The whole demo (see the module docstring); returns the exit status."""
    _configure_logging()
    # A test's time limit or a service manager sends SIGTERM: clean up as for Ctrl-C.
    signal.signal(signal.SIGTERM, _interrupt)
    opts = demo.parse_options(argv)
    started = time.monotonic()
    timings: Dict[str, float] = {}
    os.makedirs(opts.out, exist_ok=True)
    logs = os.path.join(opts.out, "logs")
    os.makedirs(logs, exist_ok=True)
    LOG.info("NimbleNav demo: %d robot(s), %d goal(s) each, output in %s", opts.robots, opts.goals_per_robot,
             opts.out)
    try:
        step(1, "overhead image: " + (opts.image or f"generated arena scene (seed {opts.scene_seed}, hard shadow)"))
        image, image_info = demo.overhead_image(opts)
        demo.write_png(os.path.join(opts.out, demo.OVERHEAD_PNG), image)
        step(2, f"map: {opts.method} segmentation, scale {opts.scale}")
        t0 = time.monotonic()
        generated = demo.make_map(image, opts, opts.out)
        timings["map"] = time.monotonic() - t0
        LOG.info("   %s", generated.summary())
        occ = read_map(generated.yaml_path or "")
        step(3, "plan: starts and goals on the reachable free space")
        plans = demo.plan_robots(occ, opts)
        for plan in plans:
            goals = ", ".join(f"({g.x:.2f}, {g.y:.2f})" for g in plan.goals)
            LOG.info("   %s starts at (%.2f, %.2f); goals %s", plan.name, plan.start.x, plan.start.y, goals)
        robots_yaml = demo.dump_yaml(os.path.join(opts.out, demo.ROBOTS_YAML), demo.robots_document(plans),
                                     "# Generated by run_demo: the robots multi_turtle.launch starts.")
        timeouts = demo.goal_timeouts(plans, opts.goal_timeout)
        timeout = demo.mission_timeout(plans, timeouts, opts.timeout)
        LOG.info("   limits: %s s per goal, %.0f s for the mission",
                 ", ".join(f"{v:.0f}" for v in timeouts.values()), timeout)
        opts = dataclasses.replace(opts, timeout=timeout)  # resolved: the summary shows what was used
        mission_doc = demo.mission_document(plans, timeouts)
        mission_yaml = demo.dump_yaml(os.path.join(opts.out, demo.MISSION_YAML), mission_doc,
                                      "# Generated by run_demo: the goal dispatcher's mission.")
        try:  # the dispatcher would refuse it later; say so now, before anything starts
            parse_mission(mission_doc, None, grid_check(occ.data, occ.resolution, occ.origin), mission_yaml)
        except MissionError as exc:
            raise demo.DemoError(str(exc)) from None
    except demo.DemoError as exc:
        LOG.error("cannot run the demo: %s", exc)
        return demo.EXIT_ERROR
    return _run_stack(opts, image, image_info, generated, occ, plans, robots_yaml, mission_yaml, timings,
                      started, logs)


def _run_stack(opts: demo.DemoOptions, image, image_info, generated, occ, plans, robots_yaml: str,
               mission_yaml: str, timings: Dict[str, float], started: float, logs: str) -> int:
    launch_file = os.path.join(opts.out, demo.LAUNCH_FILE)
    from nimblenav.io_utils import atomic_write_text

    atomic_write_text(launch_file, demo.demo_launch_xml(generated.yaml_path, robots_yaml,
                                                        os.path.join(opts.out, "launch"), opts))
    port = demo.free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://127.0.0.1:{port}", ROS_LOG_DIR=logs)
    os.environ.update(ROS_MASTER_URI=env["ROS_MASTER_URI"], ROS_LOG_DIR=logs)
    step(4, f"stack: roslaunch {launch_file} on its own master, port {port} (logs: logs/)")
    t0 = time.monotonic()
    xvfb: Optional[Child] = None
    launch: Optional[Launch] = None
    children: List[Child] = []  # the dispatcher, once started
    problems: List[str] = []
    recorder: Optional[Recorder] = None
    dispatcher_code: Optional[int] = None
    nav = ""
    interrupted = False
    code = demo.EXIT_ERROR
    try:
        if opts.rviz and not env.get("DISPLAY"):
            xvfb = start_xvfb(env, logs)
        launch = Launch(launch_file, port, logs, env)
        import rosgraph
        import rospy

        master = rosgraph.Master("/run_demo", master_uri=env["ROS_MASTER_URI"])

        def master_up() -> bool:
            try:
                master.getPid()
            except OSError:
                return False  # not listening yet
            return True

        def has_params() -> bool:
            try:
                return master.hasParam("/nimblenav/fleet") and master.hasParam("/use_sim_time")
            except OSError:
                return False

        if not wait_until(master_up, opts.startup_timeout, launch.dead):
            raise StackError(f"the ROS master on port {port} did not answer within {opts.startup_timeout:.0f} s")
        launch.start_roslaunch()
        if not wait_until(has_params, opts.startup_timeout, launch.dead):
            raise StackError(f"roslaunch did not load {launch_file} within {opts.startup_timeout:.0f} s; "
                             f"see {launch.log_path}")
        fleet = master.getParam("/nimblenav/fleet")  # expand_fleet's YAML summary, as text
        fleet = yaml.safe_load(fleet) if isinstance(fleet, str) else fleet
        nav = str(fleet.get("nav", "")) if isinstance(fleet, dict) else ""
        LOG.info("   stack: %s", demo.stack_label(nav, opts.sim))
        rospy.init_node("run_demo", disable_signals=True)
        recorder = Recorder([p.name for p in plans])
        step(5, "waiting for the map server, the simulator and each robot's localisation")
        if not wait_until(lambda: recorder.map_seen, opts.startup_timeout, launch.dead):
            raise StackError(f"no /map within {opts.startup_timeout:.0f} s (map server not up?); "
                             f"see {launch.log_path} and {logs}")
        if not wait_until(lambda: all(recorder.driven[n] for n in recorder.names), opts.startup_timeout,
                          launch.dead):
            missing = [n for n in recorder.names if not recorder.driven[n]]
            raise StackError(f"no base_pose_ground_truth from {', '.join(missing)} within "
                             f"{opts.startup_timeout:.0f} s (simulator not up?)")
        timings["stack_up"] = time.monotonic() - t0
        step(6, "initial poses on <ns>/initialpose (rviz's 2D Pose Estimate), confirmed on amcl_pose")
        unconfirmed = localise(plans, recorder, opts.startup_timeout, launch.dead)
        if unconfirmed:
            raise StackError(f"initial pose not confirmed on amcl_pose for {', '.join(unconfirmed)} within "
                             f"{opts.startup_timeout:.0f} s (fake_localization not running?)")
        step(7, f"mission: goal_dispatcher sends {sum(len(p.goals) for p in plans)} goal(s) "
                f"(log: logs/goal_dispatcher.log)")
        t0 = time.monotonic()
        summary_path = os.path.join(opts.out, demo.DISPATCHER_SUMMARY)
        if os.path.exists(summary_path):
            os.unlink(summary_path)  # an old run's summary must not pass for this one's
        graph = GraphSnapshot(master, recorder, os.path.join(opts.out, demo.GRAPH_DOT))
        dispatcher_code = run_dispatcher(opts, mission_yaml, summary_path, os.path.join(logs, "goal_dispatcher.log"),
                                         env, launch.dead, children, graph.tick)
        timings["mission"] = time.monotonic() - t0
        if dispatcher_code is None:
            problems.append("the goal dispatcher did not stop and was killed")
        elif dispatcher_code == 2:
            problems.append("the goal dispatcher refused the mission or could not start "
                            f"(see {os.path.join(logs, 'goal_dispatcher.log')})")
        reason = launch.dead()
        if reason:
            problems.append("the stack died during the mission: " + reason.splitlines()[0])
        if xvfb is not None:
            save_screenshot(logs, os.path.join(opts.out, demo.RVIZ_PNG))
        mission_summary = _load_json(summary_path)
        code = demo.EXIT_FAILED
    except (StackError, OSError) as exc:  # OSError: a program of the stack could not be started
        problems.append(str(exc))
        mission_summary = None
    except KeyboardInterrupt:
        interrupted = True
        problems.append("interrupted (Ctrl-C or SIGTERM)")
        for child in children:  # the dispatcher first: it cancels its goals and writes its summary
            child.stop(15.0)
        mission_summary = _load_json(os.path.join(opts.out, demo.DISPATCHER_SUMMARY)) if children else None
    finally:
        recordings = recorder.recordings() if recorder is not None else {}
        if recorder is not None:
            recorder.close()
        try:
            import rospy

            if rospy.core.is_initialized():
                rospy.signal_shutdown("demo finished")
        except ImportError:
            pass
        step(8, "results; stopping the stack")
        if launch is not None:
            launch.stop()
        if xvfb is not None:
            xvfb.stop(5.0)
    timings["total"] = time.monotonic() - started
    summary = demo.summarise(opts, image_info, generated, occ, plans, recordings, mission_summary,
                             dispatcher_code, problems, timings, nav)
    if code == demo.EXIT_ERROR:  # the stack never reached the mission
        summary["exit_code"] = demo.EXIT_ERROR
    if interrupted:
        summary["exit_code"] = EXIT_INTERRUPTED
    summary["ros_master_uri"] = env["ROS_MASTER_URI"]  # the demo's own master (stopped by now)
    summary["logs"] = logs
    traces = demo.build_traces(plans, recordings, mission_summary)
    summary_path, png = demo.write_outputs(opts.out, summary, occ, traces, image)
    for name, robot in summary["robots"].items():
        LOG.info("   %s: drove %.2f m (%d plan(s)), ended %s m from its last goal, collisions %s", name,
                 robot["driven_m"], len(robot["planned_m"]), robot["final_distance_to_last_goal_m"],
                 robot["collisions"])
    LOG.info("wrote %s and %s", summary_path, png)
    if summary["succeeded"]:
        LOG.info("%s in %.0f s", demo.headline(summary), timings["total"])
    else:
        LOG.error("%s", demo.headline(summary))
        for line in summary["failures"]:
            LOG.error("   FAILED: %s", line)
    return int(summary["exit_code"])


def main(argv: Optional[Sequence[str]] = None) -> None:
    """Entry point of ``scripts/run_demo``."""
    args = list(sys.argv[1:] if argv is None else argv)
    sys.exit(run(args))
