#!/usr/bin/env python3
"""Benchmark: the real navigation stack (nav ros) against NimbleNav's stand-ins (nav lite), side by side.

Run it (after ``. env.sh``, with the real stack built by ``./setup.sh --upstream``)::

    python bench/nav_compare.py                        # 3 maps x 2 stacks, Stage, 2 robots x 2 goals
    python bench/nav_compare.py --maps room --goals-per-robot 1 --sim lite   # a quick look

The default run takes about 10 minutes on 2 cores (each (stack, map) ~10 s to start plus its
goals; at most ``--goal-timeout`` sim seconds per goal, about 16 minutes if every goal of both
stacks timed out).

What runs: for every map of ``--maps`` and both stacks, one worker subprocess starts its own ROS
master and ``roslaunch nimblenav multi_turtle.launch map:=... robots:=... nav:=<stack>
sim:=<--sim> rviz:=false`` on a free port, so each (stack, map) has a fresh graph: map_server,
the simulator (Stage through NimbleNav's ``stage`` wrapper, paced to real time on a private Xvfb,
or NimbleNav's simulator), and per robot robot_state_publisher, fake_localization and
move_base_node (navfn + TrajectoryPlannerROS for nav ros; the Python stand-ins for nav lite),
all reading the same config/*.yaml. Both stacks get the same robots, start poses and goals.

The maps (0.05 m cells, written in code into a temporary folder):

* ``room``: an open 6 x 4 m room, no obstacles; robot i shuttles along its own lane, 1 m apart.
* ``maze``: one serpentine per robot (walled off from the others): three 0.6 m lanes joined at
  alternate ends by 0.6 m gaps, so every trip takes two 180-degree U-turns around 0.15 m walls;
  goals alternate between the far end and the start.
* ``arena``: the demo's generated arena (``nimblenav.demo``: the seed-0 overhead scene with a
  hard shadow through the controlled pipeline to a map), with the demo's own starts and goals
  (``nimblenav.demo.plan.plan_demo``, seed 0).

Per (stack, map), measured by the worker:

* goals reached: actionlib straight to ``<ns>/move_base`` (no dispatcher, no reassignment);
  every robot runs its own goals in order, all robots at once. A goal ends SUCCEEDED (reached),
  ABORTED/REJECTED by move_base, or is cancelled after ``--goal-timeout`` sim seconds (timeout);
  either way the robot goes on to its next goal from where it stands.
* time to goal: sim seconds from sending the goal to its SUCCEEDED result, mean over goals
  reached (``both_s``: over the goals both stacks reached, the fair comparison).
* path driven: the length of each robot's ``base_pose_ground_truth`` track (the simulator's
  ground truth, every message) while the goals run, summed over the robots.
* contacts: counted from the same ground truth against the map, identically for both
  simulators (Stage reports no contacts through stage_ros; NimbleNav's simulator's own
  ``<ns>/collisions`` count is shown beside it as ``sim``). The robot is the Burger's 0.105 m
  disc (the lite simulator's body and the costmaps' inscribed radius; Stage's 0.138 x 0.178 m
  box fits inside it but for its rear corners). A wall contact begins at a ground-truth sample
  where the disc overlaps an occupied map cell (exact point-to-square distance below 0.105 m)
  after one where it did not; a robot contact where two robots' centres (the other's latest
  sample) come closer than 0.21 m. ``clear_m`` is the closest any centre came to a wall.
  Stage stops a body at contact, so under Stage a "contact" means touching or grazing within
  ~1.6 cm at the sides, never passing through.
* CPU per robot: user + system time from ``/proc/<pid>/stat`` of every process under roslaunch
  whose command line contains ``move_base`` (the move_base_node; real: the C++ node, lite: the
  Python one), and ``fake_localization``, over the wall time the goals ran, per robot, in % of
  one core: ``mb%`` (move_base alone) and ``mb+fl%``. The machine's other load shares the cores.
* plan latency: before any goal, ``<ns>/move_base_node/make_plan`` (nav_msgs/GetPlan, start =
  the robot's ground-truth pose, goal = its first goal, tolerance 0; a fresh rospy ServiceProxy
  call as the goal dispatcher makes) ``--plan-calls`` times per robot; the median wall ms of all
  calls (move_base answers make_plan only while idle, hence before the goals). ``plan_m`` is the
  plans' mean length, a sanity check with a caveat: before make_plan, move_base (both stacks)
  clears a 0.92 m square around the robot in its global costmap (``make_plan_clear_costmap``,
  ``clearing_radius`` = ``circumscribed_radius``, 0.46 m by default), so in the maze a plan may
  cut through the 0.15 m wall beside the start; the goals themselves are planned without it.

Printed: the CPU the run had (model, cores, SIMD flags from /proc/cpuinfo), a table per map, one
per-goal line per stack (robot.goal, outcome, time to goal / distance of the ground truth from
the goal when SUCCEEDED came, or move_base's result text) and the stack's most frequent
move_base warnings from /rosout, a yes/no line per map: does the stand-in meet the goal "at
least the real stack's success count, within 1.2x its mean time to goal", the per-stack totals
over all maps, and last::

    nav_compare: real_succeeded=<n> lite_succeeded=<n> real_mean_s=<x> lite_mean_s=<x> real_cpu_pct=<x> lite_cpu_pct=<x>

(``*_mean_s`` over every goal the stack reached; ``*_cpu_pct``: move_base + fake_localization
per robot, all maps' CPU seconds over all maps' wall seconds.) A stack that does not start, or
dies, is reported in its row and counts no goals; the run goes on. Every child process (workers,
roslaunch, its nodes, Stage's Xvfb) is stopped on exit, Ctrl-C and SIGTERM included.
Options: ``--maps``, ``--robots``, ``--goals-per-robot``, ``--goal-timeout``, ``--sim``,
``--plan-calls``, ``--keep`` (keep the temporary folder: maps, launch logs, worker output).
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import yaml

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, ROOT)

from procs import cpu_description, cpu_seconds, descendants, free_port, proc_stat  # noqa: E402 (bench/procs.py)

from nimblenav.mapping.map_files import OCCUPIED, read_map, write_map  # noqa: E402

RES = 0.05
STACKS = ("ros", "lite")
LABEL = {"ros": "real", "lite": "lite"}
MAPS = ("room", "maze", "arena")
#: The Burger as a disc (m): the lite simulator's body, the costmaps' inscribed radius.
RADIUS = 0.105
#: Command-line needles of the per-robot nodes whose CPU is measured.
KINDS = ("move_base", "fake_localization")
Pose = Tuple[float, float, float]


# --------------------------------------------------------------------------------------------
# Maps, starts and goals (parent side, ROS-free)


def room_map(robots: int, per_robot: int) -> Tuple[np.ndarray, List[Pose], List[List[Pose]]]:
    """An open 6 x 4 m room; robot i shuttles along its own lane (y fixed), facing where it goes."""
    w, h, wall = 6.0, max(4.0, 1.0 * robots + 1.0), 3
    occ = np.zeros((int(round(h / RES)), int(round(w / RES))), np.int8)
    occ[:wall, :] = occ[-wall:, :] = occ[:, :wall] = occ[:, -wall:] = OCCUPIED
    ys = np.linspace(1.0, h - 1.0, robots) if robots > 1 else np.array([h / 2])
    starts = [(1.0, float(y), 0.0) for y in ys]
    goals = [[(w - 1.0, float(y), 0.0) if k % 2 == 0 else (1.0, float(y), math.pi) for k in range(per_robot)]
             for y in ys]
    return occ, starts, goals


def maze_map(robots: int, per_robot: int, lanes: int = 3, lane_cells: int = 62
             ) -> Tuple[np.ndarray, List[Pose], List[List[Pose]]]:
    """One serpentine per robot: ``lanes`` 0.6 m lanes joined at alternate ends (U-turns).

    Cells: walls 3 (0.15 m), lanes and gaps 12 (0.6 m); lane length ``lane_cells`` (3.1 m).
    Robot i starts at the bottom of its first lane facing up; its goals alternate between the
    end of its last lane and its start.
    """
    wall, lane = 3, 12
    seg = lanes * lane + (lanes - 1) * wall
    width = wall + robots * (seg + wall)
    height = 2 * wall + lane_cells
    occ = np.zeros((height, width), np.int8)
    occ[:wall, :] = occ[-wall:, :] = occ[:, :wall] = OCCUPIED
    starts: List[Pose] = []
    goals: List[List[Pose]] = []
    for r in range(robots):
        c0 = wall + r * (seg + wall)  # first column of this robot's serpentine
        occ[:, c0 + seg:c0 + seg + wall] = OCCUPIED  # the wall closing it (and the outer wall)
        for d in range(lanes - 1):  # divider between lane d and d + 1
            cd = c0 + (d + 1) * lane + d * wall
            if d % 2 == 0:  # gap at the top
                occ[:height - wall - lane, cd:cd + wall] = OCCUPIED
            else:  # gap at the bottom
                occ[wall + lane:, cd:cd + wall] = OCCUPIED

        def lane_x(k: int, c0: int = c0) -> float:
            return (c0 + k * (lane + wall) + lane / 2) * RES

        y_low, y_high = (wall + 9) * RES, (height - wall - 9) * RES  # 0.45 m from the end walls
        last_up = (lanes - 1) % 2 == 0  # the last lane is driven upwards
        far = (lane_x(lanes - 1), y_high if last_up else y_low, math.pi / 2 if last_up else -math.pi / 2)
        home = (lane_x(0), y_low, -math.pi / 2)
        starts.append((lane_x(0), y_low, math.pi / 2))
        goals.append([far if k % 2 == 0 else home for k in range(per_robot)])
    return occ, starts, goals


def write_maps(names: Sequence[str], robots: int, per_robot: int, out: str) -> Dict[str, Dict[str, Any]]:
    """Map files, starts and goals for each name; a map that cannot be made carries ``error``."""
    made: Dict[str, Dict[str, Any]] = {}
    for name in names:
        try:
            if name == "arena":
                # the demo's own arena, map and plan
                from nimblenav.demo.options import DemoOptions
                from nimblenav.demo.plan import plan_demo
                from nimblenav.demo.prepare import make_map, overhead_image

                opts = DemoOptions(robots=robots, goals_per_robot=per_robot)
                image, _ = overhead_image(opts)
                generated = make_map(image, opts, os.path.join(out, "arena"))
                yaml_path = generated.yaml_path or ""
                plans = plan_demo(generated.occupancy(), robots, per_robot, seed=opts.plan_seed)
                starts = [(p.start.x, p.start.y, p.start.yaw) for p in plans]
                goals = [[(g.x, g.y, g.yaw) for g in p.goals] for p in plans]
                what = f"the demo's generated arena ({opts.arena_size_m:g} m, {opts.maze_cells}x{opts.maze_cells} maze)"
            else:
                occ, starts, goals = (room_map if name == "room" else maze_map)(robots, per_robot)
                os.makedirs(os.path.join(out, name), exist_ok=True)
                yaml_path = write_map(os.path.join(out, name, name), occ, RES)[1]
                h, w = occ.shape
                what = (f"open room {w * RES:g} x {h * RES:g} m" if name == "room" else
                        f"serpentine maze {w * RES:g} x {h * RES:g} m, 0.6 m lanes, 2 U-turns per trip")
            made[name] = {"map_yaml": os.path.abspath(yaml_path), "what": what,
                          "starts": [[round(float(v), 3) for v in s] for s in starts],
                          "goals": [[[round(float(v), 3) for v in g] for g in gs] for gs in goals]}
        except Exception as exc:  # noqa: BLE001 (reported, the other maps still run)
            made[name] = {"error": f"{type(exc).__name__}: {exc}", "what": name}
    return made


# --------------------------------------------------------------------------------------------
# Processes


def same_process(pid: int, start: str) -> bool:
    fields = proc_stat(pid)
    return bool(fields) and len(fields) > 19 and fields[19] == start and fields[0] != "Z"


def kill_leftovers(known: Dict[int, str]) -> None:
    """SIGTERM, then SIGKILL, every still-running process of ``known`` (by pid and start time)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        alive = [pid for pid, start in known.items() if same_process(pid, start)]
        for pid in alive:
            with contextlib.suppress(OSError):
                os.kill(pid, sig)
        deadline = time.monotonic() + 3.0
        while alive and time.monotonic() < deadline:
            time.sleep(0.1)
            alive = [pid for pid in alive if same_process(pid, known[pid])]
        if not alive:
            return


def stop_tree(proc: subprocess.Popen, known: Dict[int, str], grace_s: float) -> None:
    """SIGINT to ``proc`` (roslaunch or a worker stops its own children), then whatever is left."""
    known.update(descendants(proc.pid))
    if proc.poll() is None:
        try:
            os.kill(proc.pid, signal.SIGINT)
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            known.update(descendants(proc.pid))
            proc.kill()
            proc.wait()
        except OSError:
            pass
    kill_leftovers(known)


def _raise_interrupt(_signum: int, _frame: Any) -> None:
    raise KeyboardInterrupt


def _handle_signals() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt, even where the shell started us with SIGINT
    ignored (a background job): children then start with SIGINT at its default, so roslaunch
    and the workers stop cleanly when told to."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _raise_interrupt)


# --------------------------------------------------------------------------------------------
# Measures on ground truth (ROS-free)


def wall_distance(occupied: np.ndarray, origin: Sequence[float], xy: np.ndarray, reach: float) -> np.ndarray:
    """Distance (m) from each point of ``xy`` (N x 2) to the nearest occupied cell's square;
    ``inf`` where none lies within ``reach``. ``occupied``: bool grid, row 0 at origin y."""
    if len(xy) == 0:
        return np.zeros(0)
    h, w = occupied.shape
    cols = np.floor((xy[:, 0] - origin[0]) / RES).astype(int)
    rows = np.floor((xy[:, 1] - origin[1]) / RES).astype(int)
    k = int(math.ceil(reach / RES)) + 1
    off = np.arange(-k, k + 1)
    rr = rows[:, None, None] + off[None, :, None]
    cc = cols[:, None, None] + off[None, None, :]
    rr, cc = np.broadcast_arrays(rr, cc)
    inside = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
    occ = np.zeros(rr.shape, bool)
    occ[inside] = occupied[np.clip(rr, 0, h - 1), np.clip(cc, 0, w - 1)][inside]
    x0 = origin[0] + cc * RES
    y0 = origin[1] + rr * RES
    px, py = xy[:, 0][:, None, None], xy[:, 1][:, None, None]
    dx = np.maximum(np.maximum(x0 - px, 0.0), px - (x0 + RES))
    dy = np.maximum(np.maximum(y0 - py, 0.0), py - (y0 + RES))
    d = np.where(occ, np.hypot(dx, dy), np.inf)
    return d.reshape(len(xy), -1).min(axis=1)


def rising_edges(flags: np.ndarray) -> int:
    """How many times ``flags`` turns True (a contact beginning)."""
    if len(flags) == 0:
        return 0
    f = flags.astype(int)
    return int(f[0] + np.sum(np.diff(f) == 1))


def track_figures(tracks: Dict[str, List[Tuple[float, float, float]]], map_yaml: str) -> Dict[str, Any]:
    """Path driven, wall and robot contacts and the least wall clearance from ground-truth tracks."""
    occ = read_map(map_yaml)
    occupied = occ.data == OCCUPIED
    driven, wall_contacts, clearance = 0.0, 0, math.inf
    arrays = {n: np.asarray(t, float).reshape(-1, 3) for n, t in tracks.items()}
    for a in arrays.values():
        if len(a) > 1:
            driven += float(np.sum(np.hypot(np.diff(a[:, 1]), np.diff(a[:, 2]))))
        d = wall_distance(occupied, occ.origin, a[:, 1:3], RADIUS + 0.3)
        if len(d):
            wall_contacts += rising_edges(d < RADIUS)
            clearance = min(clearance, float(d.min()))
    robot_contacts = 0
    names = sorted(arrays)
    for i, ni in enumerate(names):
        for nj in names[i + 1:]:
            a, b = arrays[ni], arrays[nj]
            if len(a) == 0 or len(b) == 0:
                continue
            j = np.clip(np.searchsorted(b[:, 0], a[:, 0], side="right") - 1, 0, len(b) - 1)
            robot_contacts += rising_edges(np.hypot(a[:, 1] - b[j, 1], a[:, 2] - b[j, 2]) < 2 * RADIUS)
    return {"driven_m": driven, "wall_contacts": wall_contacts, "robot_contacts": robot_contacts,
            "clearance_m": clearance if math.isfinite(clearance) else None}


# --------------------------------------------------------------------------------------------
# Worker: one (stack, map) on its own master


def worker(spec: Dict[str, Any]) -> Dict[str, Any]:
    """Bring the stack up, time make_plan, drive every robot through its goals; the figures."""
    _handle_signals()
    tmp = spec["dir"]
    port = free_port()
    os.environ.update(ROS_MASTER_URI=f"http://localhost:{port}", ROS_HOME=tmp, ROS_LOG_DIR=os.path.join(tmp, "log"))
    names = [f"turtle_{i}" for i in range(len(spec["starts"]))]
    robots_yaml = os.path.join(tmp, "robots.yaml")
    with open(robots_yaml, "w") as f:
        yaml.safe_dump({"robots": [{"name": n, "pose": list(s)} for n, s in zip(names, spec["starts"])]}, f)
    log_path = os.path.join(tmp, "roslaunch.log")
    log = open(log_path, "w")  # noqa: SIM115 (closed in finally)
    proc = subprocess.Popen(["roslaunch", "-p", str(port), "nimblenav", "multi_turtle.launch",
                             f"map:={spec['map_yaml']}", f"robots:={robots_yaml}", f"nav:={spec['nav']}",
                             f"sim:={spec['sim']}", "rviz:=false", f"out_dir:={os.path.join(tmp, 'launch')}"],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    run = _Run(spec, names, proc, log_path)
    try:
        run.measure()
    except KeyboardInterrupt:
        run.out["error"] = "interrupted"
    except Exception as exc:  # noqa: BLE001 (reported in the table, the run goes on)
        run.out["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        try:
            import rospy

            if rospy.core.is_initialized():
                rospy.signal_shutdown("nav_compare worker done")
        except ImportError:
            pass
        stop_tree(proc, run.known, 30.0)
        log.close()
    return run.out


class _Run:
    """One worker's run against its launched stack: start-up, make_plan timings, the goals, the figures."""

    def __init__(self, spec: Dict[str, Any], names: List[str], proc: subprocess.Popen, log_path: str) -> None:
        self.spec, self.names, self.proc, self.log_path = spec, names, proc, log_path
        self.out: Dict[str, Any] = {"ok": False, "error": "", "goals": [], "log": log_path}
        self.known: Dict[int, str] = {}
        self.startup = float(spec["startup_timeout"])
        self.deadline = math.inf  # set as the start-up begins (measure)
        self.latest: Dict[str, Tuple[float, float, float]] = {}
        self.tracks: Dict[str, List[Tuple[float, float, float]]] = {n: [] for n in names}
        self.recording = False
        self.sim_collisions: Dict[str, int] = {}
        self.warnings: Counter = Counter()
        self.clients: List[Any] = []
        self.done: Dict[int, Tuple[int, int, float, str]] = {}
        self.active: Dict[int, Tuple[int, int, float, float]] = {}  # robot -> (seq, goal index, sim sent, wall sent)
        self.seq = 0

    def tail(self) -> str:
        with open(self.log_path, errors="replace") as f:
            return "\n".join(f.read().splitlines()[-15:])

    def check_alive(self, what: str) -> None:
        if self.proc.poll() is not None:
            raise RuntimeError(f"roslaunch exited ({self.proc.returncode}) {what}; it said:\n{self.tail()}")

    def measure(self) -> None:
        import rospy

        self.deadline = time.monotonic() + self.startup
        self._wait_for_sim_time()
        rospy.init_node("nav_compare", anonymous=True, disable_signals=True)
        subs = self._subscribe()
        self._wait_for_stack()
        self._time_plans()
        pids = list(descendants(self.proc.pid))
        self.known.update(descendants(self.proc.pid))
        cpu0 = {k: cpu_seconds(pids, k) for k in KINDS}
        sim0, wall0 = rospy.get_time(), time.monotonic()
        self.recording = True
        self._drive_goals()
        self.recording = False
        sim1, wall1 = rospy.get_time(), time.monotonic()
        pids = list(descendants(self.proc.pid))
        cpu1 = {k: cpu_seconds(pids, k) for k in KINDS}
        wall = max(wall1 - wall0, 1e-6)
        n = len(self.names)
        self.out.update(ok=True, sim_s=sim1 - sim0, wall_s=wall,
                        cpu_s={k: cpu1[k] - cpu0[k] for k in KINDS},
                        mb_pct=100.0 * (cpu1["move_base"] - cpu0["move_base"]) / wall / n,
                        mbfl_pct=100.0 * sum(cpu1[k] - cpu0[k] for k in KINDS) / wall / n,
                        sim_collisions=sum(self.sim_collisions.values()) if self.sim_collisions else None,
                        warnings=self.warnings.most_common(3),
                        **track_figures(self.tracks, self.spec["map_yaml"]))
        for sub in subs:
            sub.unregister()

    def _wait_for_sim_time(self) -> None:
        """Waits for roslaunch to set /use_sim_time (rospy reads it once, in init_node)."""
        import rosgraph

        master = rosgraph.Master("/nav_compare")
        while True:
            self.check_alive("before setting /use_sim_time")
            try:
                if master.hasParam("/use_sim_time"):
                    break
            except Exception:  # noqa: BLE001 (the master is not up yet)
                pass
            if time.monotonic() > self.deadline:
                raise RuntimeError(f"roslaunch did not set /use_sim_time within {self.startup:.0f} s:\n{self.tail()}")
            time.sleep(0.2)

    def _subscribe(self) -> List[Any]:
        import rospy
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Log
        from std_msgs.msg import UInt32

        def on_gt(msg: Odometry, name: str) -> None:
            p = msg.pose.pose.position
            sample = (msg.header.stamp.to_sec(), p.x, p.y)
            self.latest[name] = sample
            if self.recording:
                self.tracks[name].append(sample)

        def on_collisions(msg: UInt32, name: str) -> None:
            self.sim_collisions[name] = int(msg.data)

        def on_log(msg: Log) -> None:
            if self.recording and msg.level >= Log.WARN and "move_base" in msg.name:
                self.warnings[re.sub(r"-?\d+(\.\d+)?(e-?\d+)?", "#", msg.msg)[:110]] += 1

        names = self.names
        subs = [rospy.Subscriber(f"/{n}/base_pose_ground_truth", Odometry, on_gt, callback_args=n, queue_size=20)
                for n in names]
        subs += [rospy.Subscriber(f"/{n}/collisions", UInt32, on_collisions, callback_args=n) for n in names]
        subs.append(rospy.Subscriber("/rosout", Log, on_log, queue_size=500))
        return subs

    def _wait_for_stack(self) -> None:
        """Waits for /clock, every move_base server and every robot's ground truth, then a few scans."""
        import actionlib
        import rospy
        from move_base_msgs.msg import MoveBaseAction

        startup, deadline, names = self.startup, self.deadline, self.names
        while rospy.get_rostime().is_zero():  # actionlib's waits run on sim time: let /clock tick first
            self.check_alive("before the simulator's /clock ticked")
            if time.monotonic() > deadline:
                raise RuntimeError(f"no /clock from the simulator within {startup:.0f} s; roslaunch said:\n"
                                   f"{self.tail()}")
            time.sleep(0.2)
        self.clients = [actionlib.SimpleActionClient(f"/{n}/move_base", MoveBaseAction) for n in names]
        for n, c in zip(names, self.clients):
            while not c.wait_for_server(rospy.Duration(1.0)):
                self.known.update(descendants(self.proc.pid))
                self.check_alive(f"before {n}/move_base came up")
                if time.monotonic() > deadline:
                    raise RuntimeError(f"/{n}/move_base did not come up within {startup:.0f} s; roslaunch said:\n"
                                       f"{self.tail()}")
        while len(self.latest) < len(names):
            self.check_alive("before every robot's ground truth")
            if time.monotonic() > deadline:
                raise RuntimeError(f"no base_pose_ground_truth from {sorted(set(names) - set(self.latest))} "
                                   f"within {startup:.0f} s")
            time.sleep(0.2)
        self.out["startup_s"] = startup - (deadline - time.monotonic())
        t_ready = rospy.get_time()
        while rospy.get_time() - t_ready < 3.0 and time.monotonic() < deadline + 30.0:
            time.sleep(0.1)  # a few scans into the costmaps
        self.known.update(descendants(self.proc.pid))

    @staticmethod
    def _pose(p: Sequence[float], frame: str = "map") -> Any:
        import rospy
        from geometry_msgs.msg import PoseStamped

        ps = PoseStamped()
        ps.header.frame_id = frame
        ps.header.stamp = rospy.Time.now()
        ps.pose.position.x, ps.pose.position.y = float(p[0]), float(p[1])
        ps.pose.orientation.z, ps.pose.orientation.w = math.sin(p[2] / 2), math.cos(p[2] / 2)
        return ps

    def _time_plans(self) -> None:
        """make_plan from each robot to its first goal, ``plan_calls`` times: median time and mean length."""
        import rospy
        from nav_msgs.srv import GetPlan, GetPlanRequest

        plan_ms: List[float] = []
        plan_m: List[float] = []
        plan_empty = 0
        plan_errors: List[str] = []
        for i, n in enumerate(self.names):
            service = f"/{n}/move_base_node/make_plan"
            try:
                rospy.wait_for_service(service, timeout=30.0)
            except rospy.ROSException:
                plan_errors.append(f"{service} not offered")
                continue
            yaw = 0.0  # the planner ignores the start's orientation
            for _ in range(int(self.spec["plan_calls"])):
                gt = self.latest[n]
                req = GetPlanRequest(start=self._pose((gt[1], gt[2], yaw)), goal=self._pose(self.spec["goals"][i][0]),
                                     tolerance=0.0)
                t0 = time.perf_counter()
                try:
                    resp = rospy.ServiceProxy(service, GetPlan)(req)
                except (rospy.ServiceException, rospy.ROSException) as exc:
                    plan_errors.append(f"{n}: {exc}")
                    continue
                plan_ms.append(1000.0 * (time.perf_counter() - t0))
                xy = np.array([(q.pose.position.x, q.pose.position.y) for q in resp.plan.poses]).reshape(-1, 2)
                if len(xy) < 2:
                    plan_empty += 1
                else:
                    plan_m.append(float(np.sum(np.hypot(*np.diff(xy, axis=0).T))))
        self.out.update(plan_ms=statistics.median(plan_ms) if plan_ms else None, plan_calls=len(plan_ms),
                        plan_empty=plan_empty, plan_m=statistics.mean(plan_m) if plan_m else None,
                        plan_errors=plan_errors[:3])

    def _send(self, i: int, k: int) -> None:
        import rospy
        from move_base_msgs.msg import MoveBaseGoal

        self.seq += 1
        s = self.seq

        def on_done(state: int, _result: Any, s: int = s) -> None:
            self.done[s] = (i, state, rospy.get_time(), self.clients[i].get_goal_status_text())

        goal = MoveBaseGoal()
        goal.target_pose = self._pose(self.spec["goals"][i][k])
        self.active[i] = (s, k, rospy.get_time(), time.monotonic())
        self.clients[i].send_goal(goal, done_cb=on_done)

    def _record(self, i: int, k: int, outcome: str, t: float, text: str) -> None:
        g = self.spec["goals"][i][k]
        gt = self.latest.get(self.names[i], (0.0, math.nan, math.nan))
        self.out["goals"].append({"robot": self.names[i], "k": k, "outcome": outcome, "t": t, "text": text,
                                  "err_m": math.hypot(gt[1] - g[0], gt[2] - g[1])})

    def _drive_goals(self) -> None:
        """Every robot through its goals in turn, each until done or timed out (or the stack dies)."""
        import rospy

        for i in range(len(self.names)):
            self._send(i, 0)
        last_snapshot = time.monotonic()
        while self.active:
            time.sleep(0.05)
            if time.monotonic() - last_snapshot > 2.0:
                self.known.update(descendants(self.proc.pid))
                last_snapshot = time.monotonic()
            if self.proc.poll() is not None:
                for i, (_s, k, _t, _w) in list(self.active.items()):
                    for kk in range(k, len(self.spec["goals"][i])):
                        self._record(i, kk, "stack died", math.nan, "")
                self.out["error"] = f"roslaunch exited ({self.proc.returncode}) during the goals"
                self.active.clear()
                break
            self._settle_goals(rospy.get_time())

    def _settle_goals(self, now: float) -> None:
        """Records each active goal that finished or timed out (sim or wall) and sends the robot its next."""
        from actionlib_msgs.msg import GoalStatus

        names_state = {GoalStatus.ABORTED: "aborted", GoalStatus.REJECTED: "rejected",
                       GoalStatus.PREEMPTED: "preempted", GoalStatus.RECALLED: "recalled", GoalStatus.LOST: "lost"}
        goal_timeout = float(self.spec["goal_timeout"])
        wall_limit = 3.0 * goal_timeout + 30.0  # backstop should sim time stop
        for i, (s, k, t0, w0) in list(self.active.items()):
            if s in self.done:
                _, state, t1, text = self.done[s]
                ok = state == GoalStatus.SUCCEEDED
                self._record(i, k, "reached" if ok else names_state.get(state, str(state)),
                             t1 - t0 if ok else math.nan, text)
            elif now - t0 > goal_timeout or time.monotonic() - w0 > wall_limit:
                self.clients[i].cancel_goal()
                cancel_by = time.monotonic() + 5.0
                while s not in self.done and time.monotonic() < cancel_by:
                    time.sleep(0.05)
                self._record(i, k, "timeout", math.nan, f"cancelled after {now - t0:.0f} sim s")
            else:
                continue
            del self.active[i]
            if k + 1 < len(self.spec["goals"][i]):
                self._send(i, k + 1)


# --------------------------------------------------------------------------------------------
# Parent: every (map, stack), tables, verdicts, last line


def run_worker(spec: Dict[str, Any], children: List[subprocess.Popen]) -> Dict[str, Any]:
    os.makedirs(spec["dir"], exist_ok=True)
    spec_path = os.path.join(spec["dir"], "spec.json")
    with open(spec_path, "w") as f:
        json.dump(spec, f)
    out_path, err_path = os.path.join(spec["dir"], "worker.out"), os.path.join(spec["dir"], "worker.err")
    # a backstop only: the worker keeps its own limits (startup, per goal in sim and in wall time)
    limit = float(spec["startup_timeout"]) + 120.0 + len(spec["goals"][0]) * (3.0 * float(spec["goal_timeout"]) + 40.0)
    with open(out_path, "w") as fout, open(err_path, "w") as ferr:
        proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker", spec_path],
                                stdout=fout, stderr=ferr, start_new_session=True)
        children.append(proc)
        try:
            proc.wait(timeout=limit)
        except subprocess.TimeoutExpired:
            pass
        finally:
            if proc.poll() is None:
                stop_tree(proc, {}, 60.0)
            children.remove(proc)
    with open(out_path) as f:
        lines = [ln for ln in f.read().splitlines() if ln.startswith("{")]
    if lines:
        return json.loads(lines[-1])
    with open(err_path, errors="replace") as f:
        err = "\n".join(f.read().splitlines()[-8:])
    return {"ok": False, "goals": [], "error": f"worker gave no result (exit {proc.returncode}): {err}"}


def fmt(value: Optional[float], spec: str = ".1f") -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)


def reached_times(r: Dict[str, Any]) -> Dict[Tuple[str, int], float]:
    return {(g["robot"], g["k"]): g["t"] for g in r.get("goals", []) if g["outcome"] == "reached"}


def mean(values: Sequence[float]) -> Optional[float]:
    return float(np.mean(values)) if len(values) else None


def print_map(name: str, info: Dict[str, Any], results: Dict[str, Dict[str, Any]], sent: int, args: Any) -> None:
    print(f"\nmap {name}: {info['what']}; {args.robots} robot(s) x {args.goals_per_robot} goal(s), sim {args.sim}, "
          f"goal timeout {args.goal_timeout:g} sim s")
    both = set.intersection(*(set(reached_times(results[s])) for s in STACKS))
    print(f"  {'stack':5s} {'reached':>7s} {'abort':>5s} {'t/out':>5s} {'mean_s':>6s} {'both_s':>6s} {'driven_m':>8s} "
          f"{'wall/robot/sim contacts':>23s} {'clear_m':>7s} {'mb%':>5s} {'mb+fl%':>6s} {'plan_ms':>7s} {'plan_m':>6s}"
          f" {'up_s':>5s}")
    for s in STACKS:
        r = results[s]
        times = reached_times(r)
        goals = r.get("goals", [])
        aborted = sum(g["outcome"] not in ("reached", "timeout") for g in goals)
        timeouts = sum(g["outcome"] == "timeout" for g in goals)
        sim_c = r.get("sim_collisions")
        clear = fmt(r.get("clearance_m"), ".3f") if r.get("clearance_m") is not None or not r.get("ok") else ">0.405"
        contacts = (f"{r.get('wall_contacts', '-')}/{r.get('robot_contacts', '-')}/"
                    f"{'-' if sim_c is None else sim_c}")
        print(f"  {LABEL[s]:5s} {len(times):>3d}/{sent:<3d} {aborted:>5d} {timeouts:>5d} "
              f"{fmt(mean(list(times.values()))):>6s} {fmt(mean([times[k] for k in both])):>6s} "
              f"{fmt(r.get('driven_m')):>8s} {contacts:>23s} {clear:>7s} "
              f"{fmt(r.get('mb_pct')):>5s} {fmt(r.get('mbfl_pct')):>6s} {fmt(r.get('plan_ms'), '.2f'):>7s} "
              f"{fmt(r.get('plan_m'), '.2f'):>6s} {fmt(r.get('startup_s'), '.0f'):>5s}")
    for s in STACKS:
        r = results[s]
        if r.get("error"):
            print(f"  {LABEL[s]}: ERROR {r['error'].splitlines()[0][:300]}")
            rest = r["error"].splitlines()[1:]
            for line in rest[-6:]:
                print(f"      | {line[:200]}")
        per = "; ".join(f"{g['robot'].rsplit('_', 1)[-1]}.g{g['k']} {g['outcome']}"
                        + (f" {g['t']:.1f} s/{g['err_m']:.2f} m" if g["outcome"] == "reached" else "")
                        + (f" ({g['text'][:70]})" if g["outcome"] not in ("reached", "timeout") and g["text"] else "")
                        for g in r.get("goals", []))
        if per:
            print(f"  {LABEL[s]} goals: {per}")
        if r.get("plan_empty") or r.get("plan_errors"):
            print(f"  {LABEL[s]} make_plan: {r.get('plan_empty', 0)} empty plan(s); "
                  f"{'; '.join(r.get('plan_errors', []))}")
        for text, count in r.get("warnings", []):
            print(f"  {LABEL[s]} move_base warned x{count}: {text}")
    real, lite = reached_times(results["ros"]), reached_times(results["lite"])
    real_mean, lite_mean = mean(list(real.values())), mean(list(lite.values()))
    if not (results["ros"].get("ok") and results["lite"].get("ok")):
        verdict = "no (a stack did not run)"
    else:
        ok = len(lite) >= len(real) and (real_mean is None or (lite_mean is not None and lite_mean <= 1.2 * real_mean))
        verdict = "yes" if ok else "no"
    print(f"  {name}: stand-in {len(lite)} reached, mean {fmt(lite_mean)} s; real {len(real)} reached, mean "
          f"{fmt(real_mean)} s (1.2x = {fmt(None if real_mean is None else 1.2 * real_mean)} s)")
    print(f"{name}: stand-in meets the goal (at least the real stack's successes, within 1.2x its mean time to "
          f"goal): {verdict}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--maps", nargs="+", choices=MAPS, default=list(MAPS))
    ap.add_argument("--robots", type=int, default=2)
    ap.add_argument("--goals-per-robot", type=int, default=2)
    ap.add_argument("--goal-timeout", type=float, default=90.0, help="per goal, sim seconds, then cancelled")
    ap.add_argument("--sim", choices=("stage", "lite"), default="stage")
    ap.add_argument("--plan-calls", type=int, default=5, help="make_plan calls per robot for the latency")
    ap.add_argument("--startup-timeout", type=float, default=120.0, help="wall seconds for a stack to come up")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder (maps, logs, worker output)")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        with open(args.worker) as f:
            print(json.dumps(worker(json.load(f))), flush=True)
        return 0
    if args.robots < 1 or args.goals_per_robot < 1 or args.goal_timeout <= 0 or args.plan_calls < 1:
        ap.error("--robots, --goals-per-robot, --plan-calls must be at least 1 and --goal-timeout positive")
    if shutil.which("roslaunch") is None:
        ap.error("roslaunch is not on PATH: source env.sh first")

    children: List[subprocess.Popen] = []
    _handle_signals()
    tmp = tempfile.mkdtemp(prefix="bench_nav_compare_")
    started = time.monotonic()
    print(cpu_description())
    print(f"nav_compare: real move_base (nav ros) vs stand-in (nav lite) on sim {args.sim}, maps "
          f"{' '.join(args.maps)}; work folder {tmp}" + ("" if args.keep else " (removed at the end)"), flush=True)
    try:
        results, sent_total, interrupted = _run_all(args, tmp, started, children)
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    if interrupted:
        print("\ninterrupted: the figures below count only what finished")
    _print_totals(results, sent_total, args.robots, started)
    return 0


def _run_all(args: argparse.Namespace, tmp: str, started: float,
             children: List[subprocess.Popen]) -> Tuple[Dict[str, Dict[str, Dict[str, Any]]], int, bool]:
    """Every (map, stack) in turn, each map's table printed as it is done: (results, goals sent per stack,
    interrupted). Ctrl-C stops every child; what did not run then counts nothing."""
    results: Dict[str, Dict[str, Dict[str, Any]]] = {}
    sent_total = 0
    try:
        maps = write_maps(args.maps, args.robots, args.goals_per_robot, tmp)
        for name in args.maps:
            info = maps[name]
            sent = args.robots * args.goals_per_robot
            sent_total += sent
            results[name] = {}
            for stack in STACKS:
                results[name][stack] = _run_stack(name, info, stack, sent, args, tmp, started, children)
            print_map(name, info, results[name], sent, args)
            sys.stdout.flush()
    except KeyboardInterrupt:
        print("\ninterrupted: stopping every child process", file=sys.stderr)
        for proc in list(children):
            stop_tree(proc, {}, 60.0)
        for name in args.maps:  # what did not run counts nothing
            results.setdefault(name, {})
            for stack in STACKS:
                results[name].setdefault(stack, {"ok": False, "goals": [], "error": "interrupted"})
        return results, sent_total, True
    return results, sent_total, False


def _run_stack(name: str, info: Dict[str, Any], stack: str, sent: int, args: argparse.Namespace, tmp: str,
               started: float, children: List[subprocess.Popen]) -> Dict[str, Any]:
    """One stack on one map, in its worker (progress on stderr)."""
    if "error" in info:
        return {"ok": False, "goals": [], "error": f"map not made: {info['error']}"}
    t0 = time.monotonic()
    print(f"[{time.monotonic() - started:5.0f} s] {name}: {LABEL[stack]} stack (nav {stack}) ...",
          file=sys.stderr, flush=True)
    spec = dict(info, nav=stack, sim=args.sim, goal_timeout=args.goal_timeout, plan_calls=args.plan_calls,
                startup_timeout=args.startup_timeout, dir=os.path.join(tmp, f"{name}_{stack}"))
    r = run_worker(spec, children)
    print(f"[{time.monotonic() - started:5.0f} s] {name}: {LABEL[stack]} done in "
          f"{time.monotonic() - t0:.0f} s: {len(reached_times(r))}/{sent} reached"
          + (f"; {r['error'].splitlines()[0][:160]}" if r.get("error") else ""),
          file=sys.stderr, flush=True)
    return r


def _print_totals(results: Dict[str, Dict[str, Dict[str, Any]]], sent_total: int, robots: int,
                  started: float) -> None:
    """The table over every map, then the summary line."""
    print(f"\ntotal over {len(results)} map(s), {sent_total} goals per stack "
          f"({time.monotonic() - started:.0f} s wall):")
    print(f"  {'stack':5s} {'reached':>9s} {'mean_s':>6s} {'driven_m':>8s} {'wall/robot contacts':>19s} {'mb%':>5s} "
          f"{'mb+fl%':>6s} {'plan_ms':>7s}  per map")
    summary: Dict[str, Tuple[int, Optional[float], Optional[float]]] = {}
    for s in STACKS:
        rs = [results[m][s] for m in results if s in results[m]]
        times = [t for r in rs for t in reached_times(r).values()]
        wall = sum(r.get("wall_s", 0.0) for r in rs if r.get("ok"))
        cpu_mb = sum(r["cpu_s"]["move_base"] for r in rs if r.get("ok"))
        cpu_all = sum(sum(r["cpu_s"].values()) for r in rs if r.get("ok"))
        mb = 100.0 * cpu_mb / wall / robots if wall > 0 else None
        mbfl = 100.0 * cpu_all / wall / robots if wall > 0 else None
        plans = [r["plan_ms"] for r in rs if r.get("plan_ms") is not None]
        per_map = " ".join(f"{m}={len(reached_times(results[m][s]))}" for m in results if s in results[m])
        print(f"  {LABEL[s]:5s} {len(times):>4d}/{sent_total:<4d} {fmt(mean(times)):>6s} "
              f"{fmt(sum(r.get('driven_m', 0.0) for r in rs)):>8s} "
              f"{sum(r.get('wall_contacts', 0) for r in rs):>9d}/{sum(r.get('robot_contacts', 0) for r in rs):<9d} "
              f"{fmt(mb):>5s} {fmt(mbfl):>6s} {fmt(statistics.median(plans) if plans else None, '.2f'):>7s}  {per_map}")
        summary[s] = (len(times), mean(times), mbfl)

    def num(v: Optional[float]) -> str:
        return "nan" if v is None else f"{v:.1f}"

    print(f"nav_compare: real_succeeded={summary['ros'][0]} lite_succeeded={summary['lite'][0]} "
          f"real_mean_s={num(summary['ros'][1])} lite_mean_s={num(summary['lite'][1])} "
          f"real_cpu_pct={num(summary['ros'][2])} lite_cpu_pct={num(summary['lite'][2])}")

if __name__ == "__main__":
    sys.exit(main())
