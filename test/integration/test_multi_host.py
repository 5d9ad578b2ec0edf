"""multi_turtle.launch across hosts: each robot's nodes on its own network-namespace host.

The base station runs the master, map server, simulator and dispatcher; roslaunch starts every
robot's robot_state_publisher, fake_localization and move_base_node over ssh (``<machine>`` and
``launch/env_loader.sh``), and the tests check from /proc where each node really runs.
"""
from __future__ import annotations

import os
import re
import time
from typing import Iterator, Tuple

import pytest

from nimblenav.faults import report_fault
from nimblenav.hosts import can_make_namespaces
from nimblenav.hosts.fleet import BASE_NODES, ROBOT_NODES, HostFleet, wait_exit

pytestmark = pytest.mark.skipif(can_make_namespaces() is not None, reason=str(can_make_namespaces()))
ROBOTS = ("turtle_0", "turtle_1")
POSES = ([1.0, 1.0, 0.0], [3.5, 2.5, 3.1416])  # config/robots/two.yaml, on maps/test/room.yaml


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[HostFleet]:
    hosts = HostFleet(str(tmp_path_factory.mktemp("multi_host")), POSES)
    try:
        hosts.start()
        yield hosts
    finally:
        hosts.close()
    assert not os.path.exists(os.path.join(hosts.cluster.folder, "cluster.json")), "the hosts were not all removed"


def test_each_robots_nodes_run_on_its_own_host(stack: HostFleet) -> None:
    robot_nodes = [f"/{r}/{n}" for r in ROBOTS for n in ROBOT_NODES]
    where = stack.placement(robot_nodes + list(BASE_NODES))
    for i, robot in enumerate(ROBOTS):
        host = stack.cluster.robots[i]
        in_namespace = set(host.pids())
        for node in ROBOT_NODES:
            entry = where[f"/{robot}/{node}"]
            assert entry["host"] == host.name, f"/{robot}/{node} runs on {entry}, not on {host.name}"
            assert entry["pid"] in in_namespace, f"/{robot}/{node} (pid {entry['pid']}) is not in {host.netns}"
    for node in BASE_NODES:
        assert where[node]["host"] == "base", f"{node} runs on {where[node]}, not on the base station"
    print("multi-host: " + ", ".join(f"{n} on {where[n]['host']} (pid {where[n]['pid']})" for n in sorted(where)))


def test_mission_across_hosts_succeeds(stack: HostFleet) -> None:
    mission = {"name": "across_hosts", "frame_id": "map", "goal_timeout_s": 90.0, "agents": list(ROBOTS),
               "waypoints": {"turtle_0": [{"id": "t0_a", "x": 2.0, "y": 1.0, "yaw": 0.0}],
                             "turtle_1": [{"id": "t1_a", "x": 2.5, "y": 2.5, "yaw": 3.1416}]}}
    code = wait_exit(stack.dispatcher("across_hosts", mission), 150.0)
    summary = stack.summary("across_hosts")
    assert code == 0, f"dispatcher exit {code}: {summary}"
    assert summary["succeeded"], summary
    reached = {g["goal"]: g["agent"] for g in summary["goals"] if g["state"] == "SUCCEEDED"}
    print(f"multi-host mission: {len(reached)}/2 goals reached: {reached}")
    assert len(reached) == 2


def _log_time(line: str) -> Tuple[float, float]:
    """(wall, sim) seconds of a rospy log line ``[INFO] [wall, sim]: ...``."""
    stamp = re.search(r"\[(\d+\.\d+), (\d+\.\d+)\]", line)
    assert stamp, line
    return float(stamp.group(1)), float(stamp.group(2))


def _wait_for_line(path: str, pattern: str, timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with open(path, encoding="utf-8", errors="replace") as handle:
            for line in handle:
                if re.search(pattern, line):
                    return line
        time.sleep(0.2)
    raise AssertionError(f"no line matching {pattern!r} in {path} within {timeout_s:.0f} s")


def test_network_cut_robot_goal_reassigned_and_robot_rejoins(stack: HostFleet) -> None:
    """A robot host's link cut for longer than the dispatcher's liveness limits, then restored."""
    pool = [{"id": f"p{i}", "x": x, "y": y} for i, (x, y) in
            enumerate([(1.5, 1.0), (2.3, 1.0), (3.2, 1.0), (1.5, 2.6), (2.3, 2.6), (3.2, 2.6)])]
    mission = {"name": "network_cut", "goal_timeout_s": 90.0, "max_attempts": 2, "max_agents_per_goal": 0,
               "agents": list(ROBOTS), "pool": pool}
    cut_s = 8.0
    child = stack.dispatcher("network_cut", mission, ["_server_lost_s:=3.0", "_server_silent_s:=4.0",
                                                       "_server_back_s:=1.0"])
    _wait_for_line(child.log_path, r"sent goal=\S+ agent=turtle_1", 60.0)
    stack.cluster.cut(1)
    t_cut = time.time()
    time.sleep(cut_s)
    stack.cluster.restore(1)
    t_restore = time.time()
    code = wait_exit(child, 240.0)
    summary = stack.summary("network_cut")
    assert code == 0, f"dispatcher exit {code}: {summary}"
    assert summary["goals_succeeded"] == len(pool), summary
    dropped = _wait_for_line(child.log_path, r"turtle_1: .*dropped", 1.0)
    back = _wait_for_line(child.log_path, r"agent_back agent=turtle_1", 1.0)
    lost_goals = [g["goal"] for g in summary["goals"]
                  if any(a["agent"] == "turtle_1" and a["outcome"] == "AGENT_LOST" for a in g["history"])]
    assert lost_goals, "the goal turtle_1 ran when its link went down was not taken from it"
    for goal in summary["goals"]:
        if goal["goal"] in lost_goals:
            assert goal["state"] == "SUCCEEDED", goal  # reassigned (or resent) and reached
    back_sim = _log_time(back)[1]
    after = [g["goal"] for g in summary["goals"] for a in g["history"]
             if a["agent"] == "turtle_1" and a["outcome"] == "SUCCEEDED" and a["start"] >= back_sim]
    assert after, "turtle_1 took no goal after it rejoined"
    report_fault(f"fault network_cut: link down {cut_s:.0f} s; turtle_1 dropped {_log_time(dropped)[0] - t_cut:.1f} s "
                 f"after the cut, goal {lost_goals} reassigned, back {_log_time(back)[0] - t_restore:.1f} s after the "
                 f"restore, then reached {after}; mission {summary['goals_succeeded']}/{len(pool)}")
