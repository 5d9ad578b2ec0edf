"""Benchmark: NimbleNav's simulator with N robots navigating with the move_base stand-in.

For N = 2, 4, 8, 16 (``--robots``; 32 where it runs): a generated 10 x 6 m room with pillars (0.05 m cells), one
``map_server``, the ``simulator`` (target real-time factor ``--rtf``, sim time) and per robot
``fake_localization`` + ``move_base`` (the shipped YAML, via launch/include/navigation.launch): the
stand-ins by default, the real map_server, fake_localization and move_base (navfn +
TrajectoryPlannerROS) with ``--nav ros``, both side by side in one run with ``--nav ros lite``.
Robots start in a column on the left and shuttle between their start and a mirrored goal on the
right, so their paths cross (the room is crowded at 8: expect waiting and detours). Each N runs
in its own ROS master (a worker subprocess) for
``--duration`` wall seconds after every action server is up, and reports the achieved real-time
factor (sim seconds per wall second), the share of control cycles that missed move_base's
controller_frequency (its "Control loop missed its desired rate" warnings on /rosout), the CPU
used by each robot's nodes (move_base + fake_localization, % of one core, from /proc; also each
kind apart, and the simulator's), the
goals reached / aborted and the distance driven (mean speed: with the CPU saturated the
controller runs late and the robots slow down, which rtf alone does not show). The simulator
steps (one ``/clock`` each) at Stage's 10 Hz (``--step-rate``), publishes odometry at Stage's
10 Hz (as ``simulator.launch``; fake_localization reads it from the robot's ``odom`` topic, its
``~use_odom_topic`` as ``robot.launch`` sets it) and ground truth at
``--ground-truth-rate`` (Stage's 10 Hz by default, as the real
Stage + fake_localization stack; every message becomes one ``map -> odom`` tf that every tf
listener of every robot receives). ``--idle`` sends no goals: the cost of sensing, costmaps and
tf alone. ``--rtf 0.5`` halves the CPU each sim second needs: the same fleet with CPU to spare,
the baseline for the mean speed: each N runs again at ``--baseline-rtf`` (0.5) and
``speed_ratio`` is the mean speed at ``--rtf`` over the baseline's, over the same simulated time. Last line:
``fleet: rtf_2=... rtf_4=... rtf_8=... rtf_16=... late_pct_16=... speed_ratio_16=... cpu_per_robot_pct=...``
(late cycles, speed ratio and CPU per robot at N = 16, else at the largest N; a larger N, e.g.
``--robots 2 4 8 16 32``, adds its own ``late_pct_32=... speed_ratio_32=... cpu_per_robot_pct_32=...``);
with any other ``--nav`` than the
default ``lite`` alone, one ``fleet[nav=<stack>]: ...`` line per stack instead, in the order given
(the CPU needles ``move_base`` and ``fake_localization`` match the real nodes' command lines as
well as the stand-ins'). It prints the CPU's flags and whether the compiled kernels ran first.
Targets (issue 18): 16 robots at real-time factor 1.0 with <= 2 % late control cycles, mean
speed within 5 % of the spare-CPU baseline, CPU per robot <= 8 % of a core.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import yaml
from procs import cpu_description, cpu_seconds, descendants, free_port  # bench/procs.py

from nimblenav import compiled
from nimblenav.mapping.map_files import write_map

# the shipped move_base parameters the robots run with (launch/include/navigation.launch)
with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "config", "move_base_params.yaml")) as _f:
    CONTROLLER_FREQUENCY = float(yaml.safe_load(_f)["controller_frequency"])
#: Odometry (and its tf) per robot, Hz: Stage's rate, as launch/include/simulator.launch sets it.
ODOM_RATE = 10.0
#: The fleet size issue 18's targets are set for: the last line's late cycles, speed and CPU are at it.
TARGET_ROBOTS = 16
#: World steps (and /clock messages) per simulated second: Stage's, as simulator.launch sets it.
STEP_RATE = 10.0
#: Command-line needles of the nodes whose CPU is reported separately (simulator: the whole fleet's).
NODE_KINDS = ("move_base", "fake_localization", "simulator")


def room(n: int) -> Tuple[np.ndarray, List[Tuple[float, float, float]], List[Tuple[float, float, float]]]:
    """(OccupancyGrid data 120 x 200, start poses, goal poses) for ``n`` robots."""
    occ = np.zeros((120, 200), np.int8)
    occ[:4, :] = occ[-4:, :] = occ[:, :4] = occ[:, -4:] = 100
    for cx, cy in ((70, 40), (70, 80), (130, 40), (130, 80), (100, 60)):
        occ[cy - 4:cy + 4, cx - 4:cx + 4] = 100
    ys = np.linspace(0.8, 5.2, n) if n > 1 else np.array([3.0])
    starts = [(1.0, float(y), 0.0) for y in ys]
    goals = [(9.0, float(5.2 + 0.8 - y), 0.0) for y in ys]  # mirrored: the paths cross
    return occ, starts, goals


def launch_xml(map_yaml: str, starts: List[Tuple[float, float, float]], rtf: float, gt_rate: float = 10.0,
               nav: str = "lite", odom_rate: float = ODOM_RATE, step_rate: float = STEP_RATE) -> str:
    """The fleet's launch file; ``nav`` ros: the real map_server, fake_localization and move_base."""
    pkg = {name: name if nav == "ros" else "nimblenav" for name in ("map_server", "fake_localization")}
    robots = "\n".join(f"        - {{name: turtle_{i}, x: {x}, y: {y}, yaw: {yaw}}}"
                       for i, (x, y, yaw) in enumerate(starts))
    groups = "\n".join(f"""  <group ns="turtle_{i}">
    <node pkg="{pkg['fake_localization']}" type="fake_localization" name="fake_localization">
      <param name="odom_frame_id" value="turtle_{i}/odom"/>
      <param name="base_frame_id" value="turtle_{i}/base_footprint"/>
      <param name="use_odom_topic" value="true"/>
    </node>
    <include file="$(find nimblenav)/launch/include/navigation.launch">
      <arg name="name" value="turtle_{i}"/><arg name="nav" value="{nav}"/>
    </include>
  </group>""" for i in range(len(starts)))
    return f"""<launch>
  <param name="/use_sim_time" value="true"/>
  <node pkg="{pkg['map_server']}" type="map_server" name="map_server" args="{map_yaml}"/>
  <node pkg="nimblenav" type="simulator" name="simulator">
    <rosparam>
      robots:
{robots}
      publish_static_frames: true
      real_time_factor: {rtf}
      ground_truth_rate: {gt_rate}
      odom_rate: {odom_rate}
      joint_states_rate: {odom_rate}
      step_rate: {step_rate}
    </rosparam>
  </node>
{groups}
</launch>
"""


def worker(n: int, duration: float, rtf: float, idle: bool = False, gt_rate: float = 10.0, odom_rate: float = ODOM_RATE,
           nav: str = "lite", step_rate: float = STEP_RATE) -> Dict[str, float]:
    """One fleet size in its own master; returns the measured figures."""
    port = free_port()
    os.environ["ROS_MASTER_URI"] = f"http://localhost:{port}"
    tmp = tempfile.mkdtemp(prefix="nimblenav_fleet_")
    occ, starts, goals = room(n)
    _, map_yaml = write_map(os.path.join(tmp, "room"), occ, 0.05)
    launch = os.path.join(tmp, "fleet.launch")
    with open(launch, "w") as f:
        f.write(launch_xml(map_yaml, starts, rtf, gt_rate, nav, odom_rate, step_rate))
    log = open(os.path.join(tmp, "roslaunch.log"), "w")  # noqa: SIM115 (closed in finally)
    proc = subprocess.Popen(["roslaunch", "-p", str(port), launch], stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        import rospy

        _wait_for_sim_time()
        rospy.init_node("fleet_bench", anonymous=True)
        if rospy.rostime.is_wallclock():
            raise RuntimeError("the bench node runs on wall time: its real-time factor would be meaningless")
        clients = _move_base_clients(n, log.name)
        watch = _FleetWatch(n)
        pids = list(descendants(proc.pid))
        kinds0 = {k: cpu_seconds(pids, k) for k in NODE_KINDS}
        all0 = cpu_seconds(pids, "")
        sim0, wall0 = rospy.get_time(), time.monotonic()
        watch.measuring = True
        reached, aborted = _drive(clients if not idle else [], starts, goals, duration, wall0)
        sim1, wall1 = rospy.get_time(), time.monotonic()
        watch.measuring = False
        pids = list(descendants(proc.pid))
        kinds1 = {k: cpu_seconds(pids, k) for k in NODE_KINDS}
        all1 = cpu_seconds(pids, "")
        wall = wall1 - wall0
        kind_pct = {k: 100.0 * (kinds1[k] - kinds0[k]) / wall for k in NODE_KINDS}
        sim_s = sim1 - sim0
        return {"n": n, "rtf": sim_s / wall,
                "cpu_per_robot_pct": (kind_pct["move_base"] + kind_pct["fake_localization"]) / n,
                "move_base_pct": kind_pct["move_base"] / n, "fake_localization_pct": kind_pct["fake_localization"] / n,
                "simulator_pct": kind_pct["simulator"],
                "cpu_total_pct": 100.0 * (all1 - all0) / wall, "reached": reached, "aborted": aborted,
                "sim_s": sim_s, "driven_m": float(np.mean(watch.driven)),
                "speed": float(np.mean(watch.driven)) / sim_s if sim_s > 0 else float("nan"),
                # of the control cycles the fleet would run at the shipped controller_frequency
                "late_pct": 100.0 * watch.late / max(1.0, n * CONTROLLER_FREQUENCY * sim_s)}
    finally:
        log.close()
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)


def _wait_for_sim_time() -> None:
    """Waits until roslaunch has set /use_sim_time.

    rospy reads /use_sim_time once, in init_node: before it is set this node would measure wall
    time and every real-time factor would read 1.0.
    """
    import rosgraph

    deadline = time.monotonic() + 60.0
    master = rosgraph.Master("/fleet_bench")
    while True:
        try:
            if master.hasParam("/use_sim_time"):
                break
        except Exception:  # master not up yet
            pass
        if time.monotonic() > deadline:
            raise RuntimeError("roslaunch did not set /use_sim_time within 60 s")
        time.sleep(0.2)


def _move_base_clients(n: int, log_path: str) -> List[Any]:
    """One connected move_base action client per robot (roslaunch's log tail in the error if one never comes)."""
    import actionlib
    import rospy
    from move_base_msgs.msg import MoveBaseAction

    clients = [actionlib.SimpleActionClient(f"/turtle_{i}/move_base", MoveBaseAction) for i in range(n)]
    up_deadline = time.monotonic() + 120.0  # wall clock: /clock may not tick yet
    for i, c in enumerate(clients):
        while not c.wait_for_server(rospy.Duration(1.0)):
            if time.monotonic() > up_deadline or rospy.is_shutdown():
                with open(log_path) as f:
                    tail = f.read()[-3000:]
                raise RuntimeError(f"/turtle_{i}/move_base did not come up; roslaunch said:\n{tail}")
    return clients


def _send(client: Any, target: Tuple[float, float, float]) -> None:
    import rospy
    from move_base_msgs.msg import MoveBaseGoal

    g = MoveBaseGoal()
    g.target_pose.header.frame_id = "map"
    g.target_pose.header.stamp = rospy.Time.now()
    g.target_pose.pose.position.x, g.target_pose.pose.position.y = target[0], target[1]
    g.target_pose.pose.orientation.w = 1.0
    client.send_goal(g)


class _FleetWatch:
    """What the fleet did while measured: metres each robot drove (ground truth) and late control cycles."""

    def __init__(self, n: int) -> None:
        import rospy
        from nav_msgs.msg import Odometry
        from rosgraph_msgs.msg import Log

        self.driven = [0.0] * n
        self._last: Dict[int, Tuple[float, float]] = {}
        self.late = 0  # control cycles that took longer than 1 / controller_frequency (move_base's warning)
        self.measuring = False
        for i in range(n):
            rospy.Subscriber(f"/turtle_{i}/base_pose_ground_truth", Odometry, self._on_gt, callback_args=i,
                             queue_size=5)
        rospy.Subscriber("/rosout", Log, self._on_log, queue_size=1000)

    def _on_gt(self, msg: Any, i: int) -> None:
        p = (msg.pose.pose.position.x, msg.pose.pose.position.y)
        if i in self._last:
            self.driven[i] += float(np.hypot(p[0] - self._last[i][0], p[1] - self._last[i][1]))
        self._last[i] = p

    def _on_log(self, msg: Any) -> None:
        if self.measuring and msg.msg.startswith("Control loop missed its desired rate"):
            self.late += 1


def _drive(clients: List[Any], starts: List[Tuple[float, float, float]], goals: List[Tuple[float, float, float]],
           duration: float, wall0: float) -> Tuple[int, int]:
    """Sends each robot back and forth between its start and goal until ``duration`` wall seconds
    after ``wall0``; returns (goals reached, goals aborted). No clients: the fleet idles."""
    from actionlib_msgs.msg import GoalStatus

    legs = [0] * len(clients)
    reached = aborted = 0
    for i, c in enumerate(clients):
        _send(c, goals[i])
    while time.monotonic() - wall0 < duration:
        time.sleep(0.2)
        for i, c in enumerate(clients):
            state = c.get_state()
            if state in (GoalStatus.SUCCEEDED, GoalStatus.ABORTED):
                reached += state == GoalStatus.SUCCEEDED
                aborted += state == GoalStatus.ABORTED
                legs[i] += 1
                _send(c, goals[i] if legs[i] % 2 == 0 else starts[i])
    return reached, aborted


def _run_worker(n: int, args: argparse.Namespace, nav: str, rtf: float) -> Optional[Dict[str, float]]:
    """One fleet size in a subprocess of its own (its own master); None if it failed (said why).

    The run lasts the same simulated time whatever ``rtf``: ``--duration`` wall seconds at ``--rtf``.
    """
    duration = args.duration * args.rtf / rtf
    cmd = [sys.executable, __file__, "--worker", str(n), "--duration", str(duration), "--rtf",
           str(rtf), "--ground-truth-rate", str(args.ground_truth_rate), "--odom-rate", str(args.odom_rate),
           "--step-rate", str(args.step_rate), "--nav", nav]
    out = subprocess.run(cmd + (["--idle"] if args.idle else []), capture_output=True, text=True,
                         timeout=900, check=False)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        print(f"{n} robots (nav={nav}, rtf {rtf}): failed\n{out.stderr[-2000:]}")
        return None
    return dict(json.loads(lines[-1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[2, 4, 8, 16])
    ap.add_argument("--duration", type=float, default=45.0, help="wall seconds measured per fleet size")
    ap.add_argument("--rtf", type=float, default=1.0, help="the simulator's target real-time factor")
    ap.add_argument("--baseline-rtf", type=float, default=0.5,
                    help="real-time factor of the spare-CPU run each fleet size's mean speed is compared "
                         "with (0: no baseline runs)")
    ap.add_argument("--ground-truth-rate", type=float, default=10.0,
                    help="the simulator's ~ground_truth_rate (Hz): Stage's 10 Hz, as the real Stage + "
                         "fake_localization stack runs; each message becomes one map -> odom tf for every listener")
    ap.add_argument("--odom-rate", type=float, default=ODOM_RATE,
                    help="the simulator's ~odom_rate (Hz, odom and its tf): Stage's 10 Hz, as simulator.launch "
                         "sets it (30: TurtleBot3's Gazebo rate, the simulator's own default)")
    ap.add_argument("--step-rate", type=float, default=STEP_RATE,
                    help="the simulator's ~step_rate (Hz; also the /clock rate, which wakes every sleeping "
                         "thread of every node): Stage's 10 Hz, as simulator.launch sets it (30: the code's default)")
    ap.add_argument("--idle", action="store_true",
                    help="send no goals: the cost of sensing, costmaps and tf alone (a profiling baseline)")
    ap.add_argument("--nav", nargs="+", choices=("ros", "lite"), default=["lite"],
                    help="navigation stack(s): NimbleNav's stand-ins (lite, the default), the real map_server, "
                         "fake_localization and move_base (ros), or both side by side (--nav ros lite)")
    ap.add_argument("--worker", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(worker(args.worker, args.duration, args.rtf, args.idle, args.ground_truth_rate,
                                args.odom_rate, args.nav[0], args.step_rate)), flush=True)
        return
    print(cpu_description())
    print(f"kernels: {compiled.describe()}")
    stacks = list(dict.fromkeys(args.nav))  # each once, in the order given
    results: Dict[str, Dict[int, Dict[str, float]]] = {}
    for nav in stacks:
        results[nav] = {}
        label = f"[nav={nav}] " if stacks != ["lite"] else ""
        for n in args.robots:
            r = _run_worker(n, args, nav, args.rtf)
            if r is None:
                continue
            base = _run_worker(n, args, nav, args.baseline_rtf) if args.baseline_rtf > 0 and not args.idle else None
            r["speed_ratio"] = r["speed"] / base["speed"] if base and base["speed"] > 0 else float("nan")
            results[nav][n] = r
            print(f"{label}{n} robots: rtf {r['rtf']:.2f} (target {args.rtf}), cpu per robot "
                  f"{r['cpu_per_robot_pct']:.1f} % of a core, all nodes {r['cpu_total_pct']:.0f} %, goals reached "
                  f"{r['reached']}, aborted {r['aborted']} in {r['sim_s']:.0f} sim s, {r['driven_m']:.1f} m driven "
                  f"per robot ({r['speed']:.3f} m/s mean), control cycles late {r['late_pct']:.1f} %")
            if base:
                print(f"  spare-CPU baseline (rtf {args.baseline_rtf}): {base['speed']:.3f} m/s mean, "
                      f"late {base['late_pct']:.1f} %: speed ratio {r['speed_ratio']:.3f}")
            print(f"  cpu: move_base {r['move_base_pct']:.1f} % + fake_localization {r['fake_localization_pct']:.1f} % "
                  f"per robot, simulator {r['simulator_pct']:.0f} %")
    # the figures at its target size (16; else the largest N), then the same for any larger N
    target = TARGET_ROBOTS if TARGET_ROBOTS in args.robots else max(args.robots)
    for nav in stacks:
        res = results[nav]
        rtfs = " ".join(f"rtf_{n}={res[n]['rtf']:.2f}" if n in res else f"rtf_{n}=nan" for n in args.robots)
        tag = "fleet" if stacks == ["lite"] else f"fleet[nav={nav}]"
        print(f"{tag}: {rtfs} {_figures(res, target)} cpu_per_robot_pct="
              f"{res.get(target, {}).get('cpu_per_robot_pct', float('nan')):.1f}"
              + "".join(f" {_figures(res, n)} cpu_per_robot_pct_{n}={res[n]['cpu_per_robot_pct']:.1f}"
                        for n in sorted(args.robots) if n > target and n in res))


def _figures(res: Dict[int, Dict[str, float]], n: int) -> str:
    """``late_pct_N=... speed_ratio_N=...`` for fleet size ``n`` (nan where it did not run)."""
    r = res.get(n, {})
    nan = float("nan")
    return f"late_pct_{n}={r.get('late_pct', nan):.1f} speed_ratio_{n}={r.get('speed_ratio', nan):.3f}"


if __name__ == "__main__":
    main()
