"""multi_turtle.launch across hosts: each robot's nodes on its own network-namespace host.

The base station runs the master, map server, simulator and dispatcher; roslaunch starts every
robot's robot_state_publisher, fake_localization and move_base_node over ssh (``<machine>`` and
``launch/env_loader.sh``), and the tests check from /proc where each node really runs.
"""
from __future__ import annotations

import os
from typing import Iterator

import pytest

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
