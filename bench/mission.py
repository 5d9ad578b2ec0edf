#!/usr/bin/env python3
"""Benchmark: a shared pool of goals for a fleet on the stand-in stack, through goal_dispatcher.

Builds a 10 m x 8 m arena map (border walls, two pillars) in a temporary folder, launches the
stand-in stack on its own master (map_server, simulator under sim time, and per robot
robot_state_publisher, fake_localization and move_base through launch/include/robot.launch),
then runs ``goal_dispatcher`` one-shot on a pool of ``robots x goals-per-robot`` goals and
reports the mission's wall time, its simulated time and the dispatcher's CPU use (user + system
time of its process over its wall time). Ends with one line::

    mission: robots=8 goals=32 succeeded=... wall_s=... dispatcher_cpu_pct=...

``--hosts`` runs the same mission twice, side by side: on one host, then with each robot's
nodes on a network-namespace host of its own (``nimblenav.hosts``: started over ssh through
roslaunch's ``<machine>``, every message between robot and base crossing a veth link and the
bridge), and ends with the dispatcher's throughput and goal latency of both::

    mission_hosts: robots=4 goals=8 one_host_goals_per_min=... hosts_goals_per_min=...
        one_host_latency_s=... hosts_latency_s=... throughput_ratio=...

(throughput: goals reached per minute of the mission, from its first send to its end; latency: a
goal's time from the dispatcher's send to move_base's result, mean over the goals reached; both
in simulated time, which runs at real time unless the machine falls behind). Needs root.

Usage: ``python bench/mission.py [--robots 8] [--goals-per-robot 4] [--rtf 1.0] [--timeout 900] [--hosts]``
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import yaml

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, ROOT)

from procs import cpu_description, free_port  # noqa: E402 (bench/procs.py)

from nimblenav.mapping.map_files import grid_from_mask, write_map  # noqa: E402

RESOLUTION = 0.05
WIDTH_M, HEIGHT_M = 10.0, 8.0
PILLARS = ((3.3, 4.3), (6.6, 4.3))  # centres of 0.6 m square pillars


def arena_map(stem: str) -> str:
    """Write the arena map; returns its YAML path."""
    h, w = int(HEIGHT_M / RESOLUTION), int(WIDTH_M / RESOLUTION)
    free = np.ones((h, w), dtype=bool)  # image order: row 0 at the top
    wall = 2
    free[:wall, :] = free[-wall:, :] = False
    free[:, :wall] = free[:, -wall:] = False
    for cx, cy in PILLARS:
        c0, c1 = int((cx - 0.3) / RESOLUTION), int((cx + 0.3) / RESOLUTION)
        r0, r1 = int((HEIGHT_M - cy - 0.3) / RESOLUTION), int((HEIGHT_M - cy + 0.3) / RESOLUTION)
        free[r0:r1, c0:c1] = False
    return write_map(stem, grid_from_mask(free), RESOLUTION)[1]


def starts_and_goals(robots: int, per_robot: int) -> Tuple[List[Tuple[float, float, float]], List[dict]]:
    """Robots in a row along the bottom wall; goals on a grid over the rest of the arena."""
    xs = np.linspace(1.0, WIDTH_M - 1.0, robots)
    starts = [(float(x), 0.8, 1.5708) for x in xs]
    total = robots * per_robot
    cols = robots
    rows = int(np.ceil(total / cols))
    ys = [2.2, 3.2, 5.4, 6.6, 7.2][:rows] if rows <= 5 else list(np.linspace(2.0, HEIGHT_M - 0.8, rows))
    goals = []
    for r in range(rows):
        for c in range(cols):
            if len(goals) < total:
                goals.append({"id": f"g{len(goals):02d}", "x": round(float(xs[c]), 3), "y": float(ys[r])})
    return starts, goals


def launch_xml(map_yaml: str, starts: List[Tuple[float, float, float]], rtf: float,
               machines: Optional[List[Dict[str, Any]]] = None) -> str:
    """The stack's launch file; with ``machines`` (one per robot) each robot's nodes go to its machine."""
    robots = [{"name": f"turtle_{i}", "x": x, "y": y, "yaw": yaw} for i, (x, y, yaw) in enumerate(starts)]
    parts = ['<launch>', '  <param name="/use_sim_time" value="true"/>']
    for robot, machine in zip(robots, machines or []):
        parts.append(f'  <machine name="{robot["name"]}" address="{machine["address"]}" user="{machine["user"]}" '
                     f'env-loader="{machine["env_loader"]}" timeout="{machine["timeout"]:g}" default="never"/>')
    parts += [
             '  <include file="$(find nimblenav)/launch/include/map.launch">',
             f'    <arg name="map" value="{map_yaml}"/>', '  </include>',
             '  <node pkg="nimblenav" type="simulator" name="simulator">',
             f'    <rosparam param="robots">{json.dumps(robots)}</rosparam>',
             f'    <param name="real_time_factor" value="{rtf}"/>', '  </node>']
    for robot in robots:
        parts += ['  <include file="$(find nimblenav)/launch/include/robot.launch">',
                  f'    <arg name="name" value="{robot["name"]}"/>', '    <arg name="nav" value="lite"/>',
                  '    <arg name="sim" value="lite"/>',
                  f'    <arg name="machine" value="{robot["name"] if machines else ""}"/>', '  </include>']
    parts.append('</launch>')
    return "\n".join(parts) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robots", type=int, default=None, help="robots (default 8; 4 with --hosts)")
    parser.add_argument("--goals-per-robot", type=int, default=None, help="goals per robot (default 4; 2 with --hosts)")
    parser.add_argument("--rtf", type=float, default=1.0, help="simulator real-time factor")
    parser.add_argument("--timeout", type=float, default=900.0, help="wall-clock limit of the mission (s)")
    parser.add_argument("--goal-timeout", type=float, default=180.0, help="dispatcher per-goal timeout (sim s)")
    parser.add_argument("--plan-candidates", type=int, default=0, help="dispatcher ~plan_candidates")
    parser.add_argument("--hosts", action="store_true",
                        help="also run it with each robot on a namespace host of its own, side by side (root)")
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder (logs, summary)")
    args = parser.parse_args()
    args.robots = args.robots or (4 if args.hosts else 8)
    args.goals_per_robot = args.goals_per_robot or (2 if args.hosts else 4)
    print(f"bench: {cpu_description()}", file=sys.stderr)
    if not args.hosts:
        result = run_mission(args, None)
        return 0 if result["succeeded"] == result["goals"] else 1
    from nimblenav.hosts import can_make_namespaces

    why = can_make_namespaces()
    if why:
        print(f"--hosts: {why}", file=sys.stderr)
        return 2
    one = run_mission(args, None)
    many = run_mission(args, "hosts")
    for label, r in (("one host", one), ("own hosts", many)):
        print(f"{label:>9}: {r['succeeded']}/{r['goals']} goals, mission {r['mission_s']} s "
              f"({r['goals_per_min']:.2f} goals/min), goal latency mean {r['latency_s']:.1f} s "
              f"p95 {r['latency_p95_s']:.1f} s (sim), dispatcher CPU {r['cpu_pct']:.1f} %")
    ratio = many["goals_per_min"] / one["goals_per_min"] if one["goals_per_min"] > 0 else float("nan")
    print(f"mission_hosts: robots={args.robots} goals={one['goals']} one_host_goals_per_min={one['goals_per_min']:.2f} "
          f"hosts_goals_per_min={many['goals_per_min']:.2f} one_host_latency_s={one['latency_s']:.1f} "
          f"hosts_latency_s={many['latency_s']:.1f} throughput_ratio={ratio:.2f}")
    return 0 if one["succeeded"] == one["goals"] and many["succeeded"] == many["goals"] else 1


def run_mission(args: argparse.Namespace, hosts: Optional[str]) -> Dict[str, Any]:
    """One run of the mission on a fresh stack (``hosts``: on namespace hosts); its figures."""
    tmp = tempfile.mkdtemp(prefix="bench_mission_")
    map_yaml = arena_map(os.path.join(tmp, "arena"))
    starts, goals = starts_and_goals(args.robots, args.goals_per_robot)
    agents = [f"turtle_{i}" for i in range(args.robots)]
    mission_path = os.path.join(tmp, "mission.yaml")
    with open(mission_path, "w", encoding="utf-8") as handle:
        yaml.safe_dump({"name": "bench", "goal_timeout_s": args.goal_timeout, "max_attempts": 2,
                        "max_agents_per_goal": 3, "pool": goals}, handle)
    port = free_port()
    env = dict(os.environ, ROS_MASTER_URI=f"http://localhost:{port}/", ROS_HOME=tmp)
    cluster, env, prefix, machines = _hosts(args.robots, tmp, env, port) if hosts else (None, env, [], None)
    launch_path = os.path.join(tmp, "stack.launch")
    with open(launch_path, "w", encoding="utf-8") as handle:
        handle.write(launch_xml(map_yaml, starts, args.rtf, machines))

    log = open(os.path.join(tmp, "stack.log"), "w", encoding="utf-8")  # noqa: SIM115
    stack = subprocess.Popen([*prefix, "roslaunch", "--port", str(port), launch_path], env=env, stdout=log,
                             stderr=subprocess.STDOUT, start_new_session=True)
    summary_path = os.path.join(tmp, "summary.json")
    where = f"{args.robots} namespace hosts + base station" if hosts else "one host"
    print(f"bench: {args.robots} robots, {len(goals)} goals on {where}, stack in {tmp} (master port {port})",
          file=sys.stderr)
    code, wall, cpu = 99, 0.0, 0.0
    try:
        _wait_for_master(prefix, env, 30.0)
        cmd = [*prefix, sys.executable, os.path.join(ROOT, "scripts", "goal_dispatcher"), f"_mission:={mission_path}",
               f"_agents:=[{','.join(agents)}]", f"_summary_file:={summary_path}", "_server_wait_s:=180.0",
               f"_plan_candidates:={args.plan_candidates}",
               f"_mission_timeout_s:={args.timeout}", "_map_wait_s:=60.0"]
        code, wall, cpu = _run_dispatcher(cmd, env, os.path.join(tmp, "dispatcher.log"), args.timeout + 240.0)
    finally:
        os.killpg(stack.pid, signal.SIGINT)
        try:
            stack.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(stack.pid, signal.SIGKILL)
        log.close()
        if cluster is not None:
            cluster.down()

    succeeded, mission_wall, dropped, plan_calls, attempts, latencies = _read_summary(summary_path)
    if code != 0:
        with open(os.path.join(tmp, "dispatcher.log"), encoding="utf-8", errors="replace") as handle:
            print("dispatcher log ends:\n" + "".join(handle.readlines()[-15:]), file=sys.stderr)
    print(f"dispatcher exit code {code}; mission time {mission_wall} s (sim); {attempts} goal sends; "
          f"{plan_calls} make_plan calls; dropped agents {dropped}; "
          f"dispatcher CPU {cpu:.1f} s over {wall:.1f} s wall; logs in {tmp}"
          + ("" if args.keep else " (removed)"), file=sys.stderr if hosts is not None or args.hosts else sys.stdout)
    if not args.keep:
        shutil.rmtree(tmp, ignore_errors=True)
    cpu_pct = 100.0 * cpu / wall if wall > 0 else float("nan")
    if not args.hosts:
        print(f"mission: robots={args.robots} goals={len(goals)} succeeded={succeeded} wall_s={wall:.1f} "
              f"dispatcher_cpu_pct={cpu_pct:.1f}")
    # throughput over the mission's own time (from its first send; sim time), not the start-up's
    return {"goals": len(goals), "succeeded": succeeded, "wall_s": wall, "cpu_pct": cpu_pct, "mission_s": mission_wall,
            "goals_per_min": 60.0 * succeeded / mission_wall if mission_wall and mission_wall > 0 else 0.0,
            "latency_s": float(np.mean(latencies)) if latencies else float("nan"),
            "latency_p95_s": float(np.percentile(latencies, 95)) if latencies else float("nan")}


def _hosts(robots: int, tmp: str, env: Dict[str, str], port: int) -> Tuple[Any, Dict[str, str], List[str], List[Any]]:
    """Namespace hosts for ``robots``: (cluster, the base's env, its exec prefix, each robot's machine)."""
    from nimblenav.hosts import HostCluster

    cluster = HostCluster(robots, os.path.join(tmp, "hosts"))
    cluster.up()
    return (cluster, cluster.base_env(env, master_port=port), cluster.base.exec_prefix(),
            [cluster.machine(i) for i in range(robots)])


def _wait_for_master(prefix: List[str], env: Dict[str, str], limit_s: float) -> None:
    """Until roslaunch's master answers (asked from where the dispatcher will run)."""
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        if subprocess.run([*prefix, "rosnode", "list"], env=env, capture_output=True, check=False).returncode == 0:
            return
        time.sleep(0.5)
    raise RuntimeError(f"the master at {env['ROS_MASTER_URI']} did not answer within {limit_s:.0f} s")


def _run_dispatcher(cmd: List[str], env: Dict[str, str], log_path: str,
                    limit_s: float) -> Tuple[int, float, float]:
    """Runs the dispatcher (SIGINT after ``limit_s`` wall seconds): (exit code, wall s, CPU s)."""
    with open(log_path, "w", encoding="utf-8") as dlog:
        start = time.monotonic()
        proc = subprocess.Popen(cmd, env=env, stdout=dlog, stderr=subprocess.STDOUT)
        deadline = start + limit_s
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() > deadline:
                proc.send_signal(signal.SIGINT)
                pid, status, usage = os.wait4(proc.pid, 0)
                break
            time.sleep(0.2)
        wall = time.monotonic() - start
        code = os.WEXITSTATUS(status) if os.WIFEXITED(status) else -os.WTERMSIG(status)
        return code, wall, usage.ru_utime + usage.ru_stime


def _read_summary(summary_path: str) -> Tuple[int, float, List[str], int, int, List[float]]:
    """(goals succeeded, mission time, dropped agents, make_plan calls, goal sends, each reached goal's
    send-to-result time) of the dispatcher's summary (none written: nothing succeeded); prints the
    goals that failed."""
    succeeded, mission_wall, dropped, plan_calls, attempts = 0, float("nan"), [], 0, 0
    latencies: List[float] = []
    if os.path.exists(summary_path):
        with open(summary_path, encoding="utf-8") as handle:
            summary = json.load(handle)
        succeeded = summary.get("goals_succeeded", 0)
        mission_wall = summary.get("wall_s", float("nan"))
        dropped = summary.get("dropped_agents", [])
        plan_calls = summary.get("plan_calls", 0)
        attempts = sum(g.get("attempts", 0) for g in summary.get("goals", []))
        for goal in summary.get("goals", []):
            for attempt in goal.get("history", []):
                if attempt.get("outcome") == "SUCCEEDED" and attempt.get("end") is not None:
                    latencies.append(float(attempt["end"]) - float(attempt["start"]))
        for goal in summary.get("goals", []):
            if goal.get("result") != "SUCCEEDED":
                print(f"  {goal['goal']}: {goal['result']} by {goal['agent']} ({goal.get('text')})", file=sys.stderr)
    return succeeded, mission_wall, dropped, plan_calls, attempts, latencies


if __name__ == "__main__":
    sys.exit(main())
