"""The demo's ROS-free half (nimblenav.demo): options, map, robots/mission files, launch file, summary."""
from __future__ import annotations

import json
import math
import os
import socket
import xml.etree.ElementTree as ET
from typing import Any, Dict, List

import cv2
import numpy as np
import pytest
import yaml

from nimblenav import demo
from nimblenav.demo_plan import RobotPlan
from nimblenav.fleet.robot import Pose2D
from nimblenav.fleet import Robot, parse_robots
from nimblenav.fleet.placement import check_poses
from nimblenav.mapping.map_files import FREE, OccupancyMap, read_map
from nimblenav.mission import grid_check, parse_mission


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Dict[str, Any]:
    """One generated scene through the map generator and the planner (shared: it takes a second)."""
    out = str(tmp_path_factory.mktemp("demo"))
    opts = demo.parse_options(["--out", out, "--robots", "2", "--goals-per-robot", "2"])
    image, info = demo.overhead_image(opts)
    generated = demo.make_map(image, opts, out)
    occ = read_map(generated.yaml_path)
    plans = demo.plan_robots(occ, opts)
    return {"opts": opts, "image": image, "info": info, "generated": generated, "occ": occ, "plans": plans,
            "out": out}


def _plans() -> List[RobotPlan]:
    return [RobotPlan(Robot("turtle_0", Pose2D(0.5, 0.5, 0.0)), (Pose2D(2.0, 0.5, 0.0), Pose2D(2.0, 1.5, 1.57))),
            RobotPlan(Robot("turtle_1", Pose2D(0.5, 1.5, 3.14)), (Pose2D(1.0, 1.0, -1.57),))]


def _room() -> OccupancyMap:
    data = np.full((40, 60), 100, np.int8)
    data[2:-2, 2:-2] = FREE
    return OccupancyMap(data, 0.05, (0.0, 0.0, 0.0))


def _mission_summary(results: Dict[str, str], **extra: Any) -> Dict[str, Any]:
    goals = [{"goal": g, "agent": g.split("_g")[0], "result": r, "attempts": 1 if r == "SUCCEEDED" else 2,
              "x": 1.0, "y": 2.0, "text": "" if r == "SUCCEEDED" else "Failed to find a valid plan."}
             for g, r in results.items()]
    ok = sum(1 for r in results.values() if r == "SUCCEEDED")
    summary = {"mission": "demo", "succeeded": ok == len(results), "goals_total": len(results),
               "goals_succeeded": ok, "wall_s": 12.5, "dropped_agents": [], "stopped_reason": None,
               "agents": {}, "goals": goals}
    summary.update(extra)
    return summary


# ------------------------------------------------------------------------------------ options


def test_defaults_are_the_readme_run():
    opts = demo.parse_options([])
    assert opts.image is None and opts.method == "controlled" and opts.scale == "auto"
    assert opts.robots == 2 and opts.rviz is False and opts.nav == "auto" and opts.sim == "lite"
    assert opts.out == os.path.abspath("out/demo")


@pytest.mark.parametrize("argv, needle", [
    (["--robots", "0"], "--robots"),
    (["--goals-per-robot", "0"], "--goals-per-robot"),
    (["--timeout", "-3"], "--timeout"),
    (["--goal-timeout", "inf"], "--goal-timeout"),
    (["--sim-speed", "nan"], "--sim-speed"),
    (["--method", "unet"], "--checkpoint"),
    (["--method", "unet", "--checkpoint", "/nonexistent/unet.pt"], "no such file"),
    (["--image", "/nonexistent/overhead.png"], "no such file"),
    (["--scale", "furlongs:3"], "--scale"),
])
def test_bad_options_exit_2_naming_the_problem(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        demo.parse_options(argv)
    assert exc.value.code == 2
    assert needle in capsys.readouterr().err


def test_user_image_is_read_and_described(tmp_path):
    path = str(tmp_path / "mine.png")
    picture = np.full((50, 80, 3), 200, np.uint8)
    cv2.imwrite(path, picture)
    image, info = demo.overhead_image(demo.parse_options(["--image", path]))
    assert image.shape == (50, 80, 3) and info == {"source": "file", "path": path}


def test_an_image_without_a_robot_asks_for_another_scale(tmp_path):
    opts = demo.parse_options(["--out", str(tmp_path)])
    blank = np.full((200, 300, 3), 230, np.uint8)
    with pytest.raises(demo.DemoError, match="--scale mpp"):
        demo.make_map(blank, opts, str(tmp_path))


# ------------------------------------------------------------------------------------ map and plan


def test_generated_scene_becomes_a_map_with_reachable_poses(built):
    occ, plans, info = built["occ"], built["plans"], built["info"]
    assert info["seed"] == 0 and info["true_free"].dtype == bool
    assert os.path.isfile(os.path.join(built["out"], "map.pgm"))
    assert occ.resolution == pytest.approx(0.05)
    # The auto scale (TurtleBot marker) is within a few percent of the scene's true scale.
    assert built["generated"].scale.m_per_px == pytest.approx(info["true_m_per_px"], rel=0.05)
    assert [p.name for p in plans] == ["turtle_0", "turtle_1"]
    for plan in plans:
        assert len(plan.goals) == 2
        for pose in (plan.start,) + plan.goals:
            row, col = occ.world_to_cell(pose.x, pose.y)
            assert occ.data[row, col] == FREE


def test_robots_document_is_what_the_fleet_reads(built):
    doc = demo.robots_document(built["plans"])
    robots = parse_robots(yaml.safe_load(yaml.safe_dump(doc)), "robots.yaml")
    assert [r.name for r in robots] == ["turtle_0", "turtle_1"]
    check_poses(built["occ"], robots)  # raises if a start is off the map or not free
    start = built["plans"][0].start
    assert (robots[0].x, robots[0].y, robots[0].yaw) == pytest.approx((start.x, start.y, start.yaw), abs=1e-3)


def test_mission_document_is_what_the_dispatcher_accepts(built, tmp_path):
    occ, plans = built["occ"], built["plans"]
    doc = demo.mission_document(plans, demo.goal_timeouts(plans, 77.0))
    path = demo.dump_yaml(str(tmp_path / "mission.yaml"), doc, "# header")
    with open(path, encoding="utf-8") as handle:
        text = handle.read()
    assert text.startswith("# header\n")
    mission = parse_mission(yaml.safe_load(text), None, grid_check(occ.data, occ.resolution, occ.origin))
    assert mission.agents == ("turtle_0", "turtle_1") and mission.goal_timeout_s == 77.0
    assert all(mission.timeout_for(g) == 77.0 for g in mission.goals)
    own = [g for g in mission.goals if g.agent == "turtle_1"]
    np.testing.assert_allclose([(g.x, g.y) for g in own], [(g.x, g.y) for g in plans[1].goals], atol=1e-3)
    assert [g.order for g in own] == [0, 1]


def test_too_many_robots_for_the_map_is_a_clear_error():
    data = np.full((8, 8), 100, np.int8)
    data[1:-1, 1:-1] = FREE  # 0.3 m of floor: no cell has a Burger's clearance
    tiny = OccupancyMap(data, 0.05)
    opts = demo.parse_options(["--robots", "3"])
    with pytest.raises(demo.DemoError, match="fewer --robots"):
        demo.plan_robots(tiny, opts)


# ------------------------------------------------------------------------------------ launch


def test_launch_file_includes_multi_turtle_with_the_generated_files():
    opts = demo.parse_options(["--rviz", "--nav", "lite", "--sim-speed", "2"])
    root = ET.fromstring(demo.demo_launch_xml("/o/map.yaml", "/o/robots.yaml", "/o/launch", opts))
    inc = root.find("include")
    assert inc is not None and inc.get("file") == "$(find nimblenav)/launch/multi_turtle.launch"
    args = {a.get("name"): a.get("value") for a in inc.findall("arg")}
    assert args == {"map": "/o/map.yaml", "robots": "/o/robots.yaml", "nav": "lite", "sim": "lite",
                    "rviz": "true", "out_dir": "/o/launch"}
    assert [(p.get("name"), p.get("value")) for p in root.findall("param")] == [("/simulator/real_time_factor", "2")]
    plain = ET.fromstring(demo.demo_launch_xml("m", "r", "l", demo.parse_options([])))
    assert plain.findall("param") == []


def test_free_port_can_be_bound():
    port = demo.free_port()
    assert 1024 < port < 65536
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", port))


# ------------------------------------------------------------------------------------ results


def _summarise(built, mission, problems=(), code=0, recordings=None):
    return demo.summarise(built["opts"], built["info"], built["generated"], built["occ"], built["plans"],
                          recordings or {}, mission, code, list(problems), {"total": 1.0}, "lite")


def test_every_goal_reached_is_success(built):
    plans = built["plans"]
    goal = plans[0].goals[-1]
    recordings = {"turtle_0": demo.Recording([(plans[0].start.x, plans[0].start.y), (goal.x, goal.y + 0.05)],
                                             [[(0.0, 0.0), (3.0, 4.0)]], collisions=0)}
    mission = _mission_summary({"turtle_0_g0": "SUCCEEDED", "turtle_1_g0": "SUCCEEDED"})
    summary = _summarise(built, mission, recordings=recordings)
    assert summary["succeeded"] is True and summary["exit_code"] == demo.EXIT_OK and summary["failures"] == []
    robot = summary["robots"]["turtle_0"]
    assert robot["planned_m"] == [5.0]
    assert robot["final_distance_to_last_goal_m"] == pytest.approx(0.05, abs=1e-3)
    assert robot["driven_m"] == pytest.approx(math.hypot(goal.x - plans[0].start.x, goal.y + 0.05 - plans[0].start.y),
                                              abs=1e-3)
    assert summary["robots"]["turtle_1"]["final_xy"] is None  # nothing recorded for it
    assert "true_free" not in summary["image"]  # the ground-truth array stays out of the JSON
    assert 0.5 < summary["map"]["free_space_iou"] <= 1.0
    assert "2/2 goals" in demo.headline(summary) and "SUCCEEDED" in demo.headline(summary)


def test_a_failed_goal_is_named_with_its_reason(built):
    mission = _mission_summary({"turtle_0_g0": "SUCCEEDED", "turtle_1_g0": "ABORTED"})
    summary = _summarise(built, mission, code=1)
    assert summary["succeeded"] is False and summary["exit_code"] == demo.EXIT_FAILED
    assert len(summary["failures"]) == 1
    line = summary["failures"][0]
    assert "turtle_1_g0" in line and "ABORTED" in line and "valid plan" in line and "2 attempt" in line
    assert "FAILED" in demo.headline(summary)


def test_orchestrator_problems_and_missing_summary_fail():
    base = {"mission": None, "dispatcher_exit_code": None}
    assert demo.failures(base) == ["the goal dispatcher wrote no mission summary"]
    assert demo.failures(base, ["no /map within 90 s"]) == ["no /map within 90 s"]
    refused = dict(base, mission={"refused": True, "problems": ["pool[0]: x is missing"]})
    assert "pool[0]: x is missing" in demo.failures(refused)[0]
    dropped = dict(base, mission=_mission_summary({"turtle_0_g0": "SUCCEEDED"}, succeeded=False,
                                                  dropped_agents=["turtle_1"],
                                                  agents={"turtle_1": {"reason": "move_base silent"}}))
    assert demo.failures(dropped) == ["turtle_1 was dropped from the mission: move_base silent"]
    unsent = _mission_summary({"turtle_0_g0": "CANCELLED"})
    unsent["goals"][0].update(agent=None, attempts=0, text="mission stopped")
    assert demo.failures(dict(base, mission=unsent)) == [
        "goal turtle_0_g0 (1.0, 2.0) CANCELLED before any robot tried it: mission stopped"]
    vague = dict(base, mission=_mission_summary({"turtle_0_g0": "SUCCEEDED"}, succeeded=False))
    assert demo.failures(vague) == ["the dispatcher reports the mission as failed"]


def test_traces_carry_each_robots_result():
    plans = _plans()
    mission = _mission_summary({"turtle_0_g0": "SUCCEEDED", "turtle_0_g1": "ABORTED", "turtle_1_g0": "SUCCEEDED"})
    traces = demo.build_traces(plans, {"turtle_0": demo.Recording([(0.5, 0.5), (1.0, 0.5)], [])}, mission)
    assert traces["turtle_0"].result == "1/2 goals" and traces["turtle_1"].result == "1/1 goals"
    assert traces["turtle_0"].start == (0.5, 0.5) and traces["turtle_0"].goals == [(2.0, 0.5), (2.0, 1.5)]
    assert traces["turtle_0"].driven == [(0.5, 0.5), (1.0, 0.5)] and traces["turtle_1"].driven == []
    assert demo.build_traces(plans, {}, None)["turtle_1"].result == "no result"


def test_crop_keeps_world_coordinates():
    data = np.full((100, 120), -1, np.int8)
    data[30:50, 40:70] = FREE
    data[30, 40] = 100
    occ = OccupancyMap(data, 0.05, (-3.0, -2.5, 0.0))
    crop = demo.crop_to_known(occ, margin_m=0.25)
    assert crop.data.shape == (20 + 10, 30 + 10)
    x, y = occ.cell_to_world(30, 40)
    assert crop.data[crop.world_to_cell(x, y)] == 100
    assert (crop.data >= 0).sum() == (data >= 0).sum()
    empty = OccupancyMap(np.full((5, 5), -1, np.int8), 0.05)
    assert demo.crop_to_known(empty) is empty


def test_outputs_are_written(built, tmp_path):
    plans = built["plans"]
    mission = _mission_summary({f"{p.name}_g{i}": "SUCCEEDED" for p in plans for i in range(len(p.goals))})
    recordings = {p.name: demo.Recording([(p.start.x, p.start.y), (p.goals[0].x, p.goals[0].y)],
                                         [[(p.start.x, p.start.y), (p.goals[0].x, p.goals[0].y)]]) for p in plans}
    summary = _summarise(built, mission, recordings=recordings)
    traces = demo.build_traces(plans, recordings, mission)
    json_path, png_path = demo.write_outputs(str(tmp_path), summary, built["occ"], traces, built["image"])
    with open(json_path, encoding="utf-8") as handle:
        loaded = json.load(handle)
    assert loaded["succeeded"] is True and set(loaded["robots"]) == {"turtle_0", "turtle_1"}
    with open(png_path, "rb") as handle:
        assert handle.read(8) == b"\x89PNG\r\n\x1a\n"
    picture = cv2.imread(png_path)
    assert picture.shape[1] > picture.shape[0] > 300  # three panels side by side
    assert sorted(os.listdir(tmp_path)) == ["mission.png", "summary.json"]  # no temporary files left


# ------------------------------------------------------------------------------------ rviz screenshot


def _xwd(width: int, height: int, rgb: np.ndarray, byte_order: int = 0, pad: int = 8) -> bytes:
    """An XWD v7 file as Xvfb writes it: 100-byte header, window name, colour map, 32-bpp rows."""
    import struct

    name = b"Xvfb main window\0"
    header_size = 100 + len(name)
    bytes_per_line = width * 4 + pad
    ncolors = 2
    fields = [header_size, 7, 2, 24, width, height, 0, byte_order, 32, byte_order, 32, 32, bytes_per_line,
              4, 0xFF0000, 0xFF00, 0xFF, 8, 256, ncolors, width, height, 0, 0, 0]
    rows = bytearray()
    for y in range(height):
        for x in range(width):
            r, g, b = (int(v) for v in rgb[y, x])
            rows += bytes((b, g, r, 0)) if byte_order == 0 else bytes((0, r, g, b))
        rows += b"\0" * pad
    return struct.pack(">25I", *fields) + name + b"\0" * (12 * ncolors) + bytes(rows)


@pytest.mark.parametrize("byte_order", [0, 1])
def test_xvfb_framebuffer_is_read_as_rgb(tmp_path, byte_order):
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    path = tmp_path / "Xvfb_screen0"
    path.write_bytes(_xwd(7, 5, rgb, byte_order))
    np.testing.assert_array_equal(demo.read_xwd(str(path)), rgb)
    path.write_bytes(_xwd(7, 5, rgb)[:300])
    with pytest.raises(ValueError, match="fewer than"):
        demo.read_xwd(str(path))


def test_free_display_skips_taken_ones():
    n = demo.free_display()
    assert not os.path.exists(f"/tmp/.X{n}-lock") and not os.path.exists(f"/tmp/.X11-unix/X{n}")


def test_arena_options_shape_the_generated_scene():
    opts = demo.parse_options(["--arena-size", "3", "--maze-cells", "4", "--seed", "5"])
    _image, info = demo.overhead_image(opts)
    assert (info["arena_size_m"], info["maze_cells"], info["seed"]) == (3.0, 4, 5)
    with pytest.raises(SystemExit):
        demo.parse_options(["--arena-size", "0.2"])


def test_graph_dot_is_rqt_graphs_nodes_topics_view():
    publishers = [["/map", ["/map_server"]], ["/turtle_0/cmd_vel", ["/turtle_0/move_base_node"]],
                  ["/rosout", ["/map_server", "/turtle_0/move_base_node"]], ["/clock", ["/simulator"]],
                  ["/turtle_0/odom", ["/simulator"]]]
    subscribers = [["/map", ["/turtle_0/move_base_node", "/run_demo"]], ["/turtle_0/cmd_vel", ["/simulator"]],
                   ["/turtle_0/odom", ["/turtle_0/move_base_node"]]]
    dot = demo.graph_dot(publishers, subscribers)
    assert dot.startswith("digraph ros_graph {") and dot.rstrip().endswith("}")
    assert '"/map_server" -> "/map";' in dot and '"/map" -> "/turtle_0/move_base_node";' in dot
    assert '"/turtle_0/move_base_node" -> "/turtle_0/cmd_vel";' in dot and '"/turtle_0/cmd_vel" -> "/simulator";' in dot
    assert '"/simulator" [shape=ellipse];' in dot and '"/map" [shape=box];' in dot
    assert 'subgraph "cluster_turtle_0"' in dot
    # rqt_graph's "hide debug": no rosout, no clock, and not the demo's own observer node.
    assert "/rosout" not in dot and "/clock" not in dot and "/run_demo" not in dot
    assert dot.count("{") == dot.count("}")


def test_last_attempt_follows_reassigned_goals():
    mission = {"goals": [
        {"goal": "turtle_0_g0", "x": 1.0, "y": 2.0, "history": [
            {"agent": "turtle_0", "start": 0.0, "end": 70.0, "outcome": "ABORTED"},
            {"agent": "turtle_1", "start": 70.0, "end": 90.0, "outcome": "SUCCEEDED"}]},
        {"goal": "turtle_1_g0", "x": 3.0, "y": 0.5, "history": [
            {"agent": "turtle_1", "start": 0.0, "end": 20.0, "outcome": "SUCCEEDED"}]},
        {"goal": "turtle_0_g1", "x": -1.0, "y": 0.0, "history": [
            {"agent": "turtle_0", "start": 70.0, "end": None, "outcome": "LOST"}]}]}
    last = demo.last_attempts(mission)
    assert last["turtle_1"] == ("turtle_0_g0", 1.0, 2.0, "SUCCEEDED")
    assert last["turtle_0"] == ("turtle_0_g1", -1.0, 0.0, "LOST")
    assert demo.last_attempts(None) == {}


def test_goal_limits_grow_with_distance():
    plans = _plans()
    limits = demo.goal_timeouts(plans)
    assert set(limits) == {"turtle_0_g0", "turtle_0_g1", "turtle_1_g0"}
    # The arena-sized mission: every goal is under 2 m from every pose, so each gets the 60 s floor.
    assert set(limits.values()) == {60.0}
    # A large map: each limit is from the farthest pose (g1 is 1 m from g0 but 21 m from the start).
    far = [RobotPlan(Robot("turtle_0", Pose2D(0.0, 0.0)), (Pose2D(22.0, 0.0), Pose2D(21.0, 0.0)))]
    far_limits = demo.goal_timeouts(far)
    assert far_limits == pytest.approx({"turtle_0_g0": 30 + 3 * 100, "turtle_0_g1": 30 + 3 * 21 / 0.22}, abs=0.1)
    assert demo.mission_timeout(far, far_limits) == pytest.approx(60 + 2 * sum(far_limits.values()), abs=0.1)
    assert demo.mission_timeout(plans, limits) == pytest.approx(60 + 2 * 120.0, abs=0.1)  # turtle_0: 2 goals
    assert demo.mission_timeout(plans, limits, fixed=99.0) == 99.0
    assert set(demo.goal_timeouts(plans, 45.0).values()) == {45.0}
