"""Robots files and the simulator's ~robots: one parser, errors naming the problem."""
from __future__ import annotations

import os

import pytest

from nimblenav.fleet.placement import check_poses
from nimblenav.fleet.robot import FleetError, Machine, Robot
from nimblenav.fleet.robots_file import load_robots, parse_robots
from nimblenav.mapping.map_files import read_map

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
ROOM = os.path.join(ROOT, "maps", "test", "room.yaml")


def test_parse_robots_full_entry() -> None:
    robots = parse_robots({"robots": [
        {"name": "turtle_0", "pose": [1, 2]},
        {"name": "turtle_1", "pose": [3, 4, 1.5],
         "machine": {"address": "10.0.0.5", "user": "ubuntu", "env_loader": "/opt/env.sh"}}]})
    assert robots[0] == Robot.at("turtle_0", 1.0, 2.0, 0.0, None)
    assert robots[1].yaw == 1.5
    assert robots[1].machine == Machine("10.0.0.5", "ubuntu", "/opt/env.sh", 22, 10.0)


@pytest.mark.parametrize(("doc", "message"), [
    ({"robot": []}, "top-level 'robots:'"),
    ({"robots": []}, "non-empty list"),
    ({"robots": [{"name": "0bad", "pose": [0, 0]}]}, "not a ROS base name"),
    ({"robots": [{"name": "a", "pose": [0]}]}, "'pose' must be"),
    ({"robots": [{"name": "a", "pose": [0, "x"]}]}, "y must be a number"),
    ({"robots": [{"name": "a", "pose": [0, 0]}, {"name": "a", "pose": [1, 1]}]}, "repeated: \\['a'\\]"),
    ({"robots": [{"name": "a", "pose": [0, 0], "machine": {"user": "u"}}]}, "needs an 'address'"),
    ({"robots": [{"name": "a", "pose": [0, 0], "machine": {"address": "h", "pwd": 1}}]}, "unknown machine"),
])
def test_parse_robots_errors_name_the_problem(doc: object, message: str) -> None:
    with pytest.raises(FleetError, match=message):
        parse_robots(doc, "fleet.yaml")


def test_load_robots_file_errors(tmp_path) -> None:
    with pytest.raises(FleetError, match="cannot read robots file"):
        load_robots(str(tmp_path / "missing.yaml"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("robots: [ {name: a\n")
    with pytest.raises(FleetError, match="not valid YAML"):
        load_robots(str(bad))


def test_shipped_robot_files_are_valid() -> None:
    folder = os.path.join(ROOT, "config", "robots")
    files = sorted(f for f in os.listdir(folder) if f.endswith(".yaml"))
    assert files, "config/robots/ should ship example fleets"
    room = read_map(ROOM)
    for name in files:
        robots = load_robots(os.path.join(folder, name))
        if name.startswith("uav"):  # the simulated UAV loop's fleet stands in sim_camera's default arena
            from nimblenav.demo.flight import true_map
            from nimblenav.scenes.arena import make_arena_scene

            arena = make_arena_scene(seed=0, shadow=True, marker=False, arena_size_m=4.0, maze_cells=5)
            check_poses(true_map(arena.free, arena.metres_per_pixel), robots)
        elif all(r.machine is None for r in robots):
            check_poses(room, robots)  # simulated fleets start on free cells of the test room
