"""The fleet rviz config: per-robot tools and displays, layout fitted to the map."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest
import yaml

from nimblenav.fleet.placement import place_robots
from nimblenav.fleet.robot import Robot
from nimblenav.fleet.rviz import RvizLayout, render_rviz, rviz_layout
from nimblenav.mapping.map_files import OccupancyMap, read_map

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
ROOM = os.path.join(ROOT, "maps", "test", "room.yaml")


def test_rviz_has_one_pose_and_goal_tool_per_robot() -> None:
    robots = [Robot.at(f"turtle_{i}", i, 0) for i in range(3)]
    doc = yaml.safe_load(render_rviz(robots, RvizLayout()))
    vm = doc["Visualization Manager"]
    assert vm["Global Options"]["Fixed Frame"] == "map"
    tools = [(t["Class"], t.get("Topic")) for t in vm["Tools"]]
    per_robot = [t for t in tools if t[0] in ("rviz/SetInitialPose", "rviz/SetGoal")]
    assert per_robot == [x for i in range(3) for x in (
        ("rviz/SetInitialPose", f"/turtle_{i}/initialpose"), ("rviz/SetGoal", f"/turtle_{i}/move_base_simple/goal"))]
    pose_tool = next(t for t in vm["Tools"] if t["Class"] == "rviz/SetInitialPose")
    assert pose_tool["X std deviation"] == 0.5
    assert pose_tool["Theta std deviation"] == pytest.approx(math.pi / 12)
    groups = {d["Name"]: d for d in vm["Displays"] if d["Class"] == "rviz/Group"}
    assert sorted(groups) == ["turtle_0", "turtle_1", "turtle_2"]
    topics = {d["Class"] + " " + d.get("Topic", d.get("Robot Description", "")) for d in groups["turtle_1"]["Displays"]}
    assert {"rviz/RobotModel turtle_1/robot_description", "rviz/LaserScan /turtle_1/scan",
            "rviz/Path /turtle_1/move_base_node/NavfnROS/plan",
            "rviz/Path /turtle_1/move_base_node/TrajectoryPlannerROS/local_plan",
            "rviz/Polygon /turtle_1/move_base_node/local_costmap/footprint",
            "rviz/PoseWithCovariance /turtle_1/amcl_pose"} <= topics
    assert any(d["Class"] == "rviz/Map" and d["Topic"] == "/map" for d in vm["Displays"])


def test_committed_rviz_config_is_the_generated_default() -> None:
    occ = read_map(ROOM)
    expected = render_rviz(place_robots(occ, 2), rviz_layout(occ), "lite")
    with open(os.path.join(ROOT, "rviz", "multi_turtle.rviz"), encoding="utf-8") as handle:
        assert handle.read() == expected, (
            "rviz/multi_turtle.rviz is stale: scripts/expand_fleet --out /tmp/f.launch "
            "--map maps/test/room.yaml && cp /tmp/f.rviz rviz/multi_turtle.rviz")


def test_rviz_layout_fits_the_map(walled_map) -> None:
    occ = walled_map(200, 100)  # 10 m x 5 m
    layout = rviz_layout(occ, 1200, 800)
    assert (layout.x, layout.y) == pytest.approx((-1.0 + 5.0, 0.5 + 2.5))
    assert layout.scale * 10.0 <= 1200 - 420


def test_rviz_layout_fits_the_known_part_of_a_canvas() -> None:
    # a 4 m x 2 m scene on a 20 m x 20 m unknown canvas, as the map generator pads it
    data = np.full((400, 400), -1, np.int8)
    data[100:140, 200:280] = 0
    occ = OccupancyMap(data=data, resolution=0.05, origin=(-1.0, 0.5, 0.0))
    layout = rviz_layout(occ, 1200, 800, margin=0.5)
    assert (layout.x, layout.y) == pytest.approx((-1.0 + 12.0, 0.5 + 6.0))
    whole = rviz_layout(OccupancyMap(data=np.full((400, 400), 0, np.int8), resolution=0.05), 1200, 800)
    assert layout.scale > 4 * whole.scale  # the scene fills the view, not a corner of it
    assert layout.scale * 5.0 <= 1200 - 420 and layout.scale * 3.0 <= 800 - 140


def test_rviz_lists_each_tools_topic_and_shows_the_robots_seen_in_the_picture() -> None:
    doc = yaml.safe_load(render_rviz([Robot.at("turtle_0", 0, 0)], RvizLayout()))
    assert [p["Class"] for p in doc["Panels"]] == ["rviz/Displays", "rviz/Tool Properties"]
    markers = [d for d in doc["Visualization Manager"]["Displays"] if d["Class"] == "rviz/MarkerArray"]
    assert [m["Marker Topic"] for m in markers] == ["/marker_localizer/markers"]
