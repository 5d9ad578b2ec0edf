"""launch_gen: robots files, automatic placement, nav:=auto, and the generated launch/rviz/world."""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from nimblenav import launch_gen as lg
from nimblenav.mapping.map_files import OccupancyMap, read_map, write_map

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
ROOM = os.path.join(ROOT, "maps", "test", "room.yaml")


def walled_map(w: int = 80, h: int = 60, res: float = 0.05) -> OccupancyMap:
    """A room with a one-cell wall all round and a pillar in the middle (int8, 0 free, 100 wall)."""
    data = np.zeros((h, w), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[25:35, 35:45] = 100
    return OccupancyMap(data=data, resolution=res, origin=(-1.0, 0.5, 0.0))


# -- robots files ----------------------------------------------------------------------------

def test_parse_robots_full_entry() -> None:
    robots = lg.parse_robots({"robots": [
        {"name": "turtle_0", "pose": [1, 2]},
        {"name": "turtle_1", "pose": [3, 4, 1.5],
         "machine": {"address": "10.0.0.5", "user": "ubuntu", "env_loader": "/opt/env.sh"}}]})
    assert robots[0] == lg.RobotSpec("turtle_0", 1.0, 2.0, 0.0, None)
    assert robots[1].yaw == 1.5
    assert robots[1].machine == lg.MachineSpec("10.0.0.5", "ubuntu", "/opt/env.sh", 22, 10.0)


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
    with pytest.raises(lg.FleetError, match=message):
        lg.parse_robots(doc, "fleet.yaml")


def test_load_robots_file_errors(tmp_path) -> None:
    with pytest.raises(lg.FleetError, match="cannot read robots file"):
        lg.load_robots(str(tmp_path / "missing.yaml"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("robots: [ {name: a\n")
    with pytest.raises(lg.FleetError, match="not valid YAML"):
        lg.load_robots(str(bad))


def test_shipped_robot_files_are_valid() -> None:
    folder = os.path.join(ROOT, "config", "robots")
    files = sorted(f for f in os.listdir(folder) if f.endswith(".yaml"))
    assert files, "config/robots/ should ship example fleets"
    room = read_map(ROOM)
    for name in files:
        robots = lg.load_robots(os.path.join(folder, name))
        if all(r.machine is None for r in robots):
            lg.check_poses(room, robots)  # simulated fleets start on free cells of the test room


# -- placement ---------------------------------------------------------------------------------

def test_place_robots_free_clear_and_apart() -> None:
    occ = walled_map()
    robots = lg.place_robots(occ, 5, clearance=0.3, spacing=0.6)
    assert [r.name for r in robots] == [f"turtle_{i}" for i in range(5)]
    walls = np.argwhere(occ.data != 0)
    for r in robots:
        row, col = occ.world_to_cell(r.x, r.y)
        assert occ.data[row, col] == 0
        d = np.min(np.hypot(walls[:, 0] - row, walls[:, 1] - col)) * occ.resolution
        assert d >= 0.3 - 1e-9
    for i, a in enumerate(robots):
        for b in robots[i + 1:]:
            assert math.hypot(a.x - b.x, a.y - b.y) >= 0.6 - 1e-9
    assert lg.place_robots(occ, 5, clearance=0.3, spacing=0.6) == robots  # deterministic


def test_place_robots_refuses_what_does_not_fit() -> None:
    occ = walled_map(20, 20)  # 1 m square room
    with pytest.raises(lg.FleetError, match="only 1 of 4 robots fit"):
        lg.place_robots(occ, 4, clearance=0.3, spacing=0.6)
    with pytest.raises(lg.FleetError, match="no free cell"):
        lg.place_robots(occ, 1, clearance=2.0)
    with pytest.raises(lg.FleetError, match="at least 1"):
        lg.place_robots(occ, 0)


def test_check_poses() -> None:
    occ = walled_map()
    lg.check_poses(occ, [lg.RobotSpec("a", 0.0, 1.5)])
    with pytest.raises(lg.FleetError, match="outside the map"):
        lg.check_poses(occ, [lg.RobotSpec("a", -5.0, 1.5)])
    with pytest.raises(lg.FleetError, match="not free"):
        lg.check_poses(occ, [lg.RobotSpec("a", -1.0 + 40 * 0.05, 0.5 + 30 * 0.05)])  # the pillar


# -- choices -----------------------------------------------------------------------------------

def test_resolve_nav() -> None:
    assert lg.resolve_nav("auto", lambda pkg: True) == "ros"
    assert lg.resolve_nav("auto", lambda pkg: pkg != "fake_localization") == "lite"
    assert lg.resolve_nav("lite", lambda pkg: True) == "lite"
    assert lg.resolve_nav("ros", lambda pkg: True) == "ros"
    # asked for but not installed: the error names the package and how to get it
    with pytest.raises(lg.FleetError, match=r"nav:=ros needs map_server.*setup.sh --upstream.*ros-noetic-map-server"):
        lg.resolve_nav("ros", lambda pkg: pkg != "map_server")
    assert lg.resolve_nav("ros", lambda pkg: False, check=False) == "ros"  # a launch file for elsewhere
    with pytest.raises(lg.FleetError, match="nav must be one of"):
        lg.resolve_nav("nav2")


def test_check_simulator() -> None:
    lg.check_simulator("stage", lambda pkg: pkg == "stage_ros")
    lg.check_simulator("lite", lambda pkg: False)
    with pytest.raises(lg.FleetError, match=r"sim:=stage needs stage_ros.*setup.sh --upstream"):
        lg.check_simulator("stage", lambda pkg: pkg != "stage_ros")
    with pytest.raises(lg.FleetError, match="sim must be one of"):
        lg.check_simulator("gazebo")


def test_parse_bool() -> None:
    assert lg.parse_bool("True", "x") and lg.parse_bool("1", "x")
    assert not lg.parse_bool("false", "x")
    with pytest.raises(lg.FleetError, match="rviz must be true or false"):
        lg.parse_bool("maybe", "rviz")


# -- rendering ---------------------------------------------------------------------------------

def test_fleet_launch_xml() -> None:
    robots = [lg.RobotSpec("turtle_0", 1, 1), lg.RobotSpec("scout", 2, 1, 0.5,
                                                            lg.MachineSpec("10.0.0.7", "pi"))]
    cfg = lg.FleetConfig(robots=robots, map_yaml="/m/map.yaml", nav="ros", sim="lite", rviz=True)
    root = ET.fromstring(lg.render_fleet_launch(cfg, "/tmp/f.rviz").split("\n", 1)[1])
    machines = root.findall("machine")
    assert len(machines) == 1
    assert machines[0].attrib == {"name": "scout", "address": "10.0.0.7", "user": "pi",
                                  "env-loader": "$(find nimblenav)/launch/env_loader.sh",
                                  "ssh-port": "22", "timeout": "10", "default": "never"}
    includes = [(os.path.basename(i.get("file")), {a.get("name"): a.get("value") for a in i})
                for i in root.findall("include")]
    assert [f for f, _ in includes] == ["map.launch", "simulator.launch", "robot.launch",
                                        "robot.launch", "rviz.launch"]
    assert includes[0][1] == {"map": "/m/map.yaml", "nav": "ros"}
    assert yaml.safe_load(includes[1][1]["robots"]) == [
        {"name": "turtle_0", "x": 1.0, "y": 1.0, "yaw": 0.0}, {"name": "scout", "x": 2.0, "y": 1.0, "yaw": 0.5}]
    assert includes[2][1]["machine"] == "" and includes[3][1]["machine"] == "scout"
    assert includes[4][1] == {"config": "/tmp/f.rviz"}


def test_rviz_has_one_pose_and_goal_tool_per_robot() -> None:
    robots = [lg.RobotSpec(f"turtle_{i}", i, 0) for i in range(3)]
    doc = yaml.safe_load(lg.render_rviz(robots, lg.RvizLayout()))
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
    expected = lg.render_rviz(lg.place_robots(occ, 2), lg.rviz_layout(occ), "lite")
    with open(os.path.join(ROOT, "rviz", "multi_turtle.rviz"), encoding="utf-8") as handle:
        assert handle.read() == expected, (
            "rviz/multi_turtle.rviz is stale: scripts/expand_fleet --out /tmp/f.launch "
            "--map maps/test/room.yaml && cp /tmp/f.rviz rviz/multi_turtle.rviz")


def test_rviz_layout_fits_the_map() -> None:
    occ = walled_map(200, 100)  # 10 m x 5 m
    layout = lg.rviz_layout(occ, 1200, 800)
    assert (layout.x, layout.y) == pytest.approx((-1.0 + 5.0, 0.5 + 2.5))
    assert layout.scale * 10.0 <= 1200 - 420


def test_rviz_layout_fits_the_known_part_of_a_canvas() -> None:
    # a 4 m x 2 m scene on a 20 m x 20 m unknown canvas, as the map generator pads it
    data = np.full((400, 400), -1, np.int8)
    data[100:140, 200:280] = 0
    occ = OccupancyMap(data=data, resolution=0.05, origin=(-1.0, 0.5, 0.0))
    layout = lg.rviz_layout(occ, 1200, 800, margin=0.5)
    assert (layout.x, layout.y) == pytest.approx((-1.0 + 12.0, 0.5 + 6.0))
    whole = lg.rviz_layout(OccupancyMap(data=np.full((400, 400), 0, np.int8), resolution=0.05), 1200, 800)
    assert layout.scale > 4 * whole.scale  # the scene fills the view, not a corner of it
    assert layout.scale * 5.0 <= 1200 - 420 and layout.scale * 3.0 <= 800 - 140


def test_stage_world(tmp_path) -> None:
    data = walled_map().data
    write_map(str(tmp_path / "w"), data, 0.05, (-1.0, 0.5, 0.0))
    occ = read_map(str(tmp_path / "w.yaml"))
    text = lg.render_stage_world([lg.RobotSpec("turtle_0", 0.0, 1.0, math.pi / 2),
                                  lg.RobotSpec("turtle_1", 1.0, 1.0)], occ)
    assert f'bitmap "{occ.spec.image}"' in text
    assert "size [ 4.000 3.000 0.5 ] pose [ 1.000 2.000 0 0 ]" in text
    assert 'burger( pose [ 0.000 1.000 0 90.00 ] name "turtle_0"' in text  # stage yaw in degrees
    assert "samples 360" in text and "range [ 0.12 3.5 ]" in text
    assert "speedup 1.000" in text and "window( size [ 800 800 ]" in text  # paced by the GUI
    headless = lg.render_stage_world([lg.RobotSpec("turtle_0", 0.0, 1.0)], occ, gui=False)
    assert "speedup 1.000" in headless and "window( size [ 64 64 ]" in headless and "show_data 0" in headless


def test_stage_floorplan_is_the_extent_of_its_walls(tmp_path) -> None:
    # Stage scales a bitmap's dark pixels to fill the floorplan's size: a map with an unknown
    # margin (every generated map) must get its walls' extent, or Stage stretches it.
    data = np.full((60, 80), -1, dtype=np.int8)
    data[10:30, 20:50] = 0
    data[10, 20:50] = data[29, 20:50] = 100  # walls: rows 10..29, cols 20..49 (row 0 = bottom)
    data[10:30, 20] = data[10:30, 49] = 100
    write_map(str(tmp_path / "m"), data, 0.05, (-1.0, 0.5, 0.0))
    occ = read_map(str(tmp_path / "m.yaml"))
    cx, cy, w, h = lg.stage_floorplan_extent(occ)
    assert (w, h) == pytest.approx((30 * 0.05, 20 * 0.05))
    assert (cx, cy) == pytest.approx((-1.0 + 35 * 0.05, 0.5 + 20 * 0.05))
    text = lg.render_stage_world([lg.RobotSpec("turtle_0", 0.0, 1.2)], occ)
    assert "size [ 1.500 1.000 0.5 ] pose [ 0.750 1.500 0 0 ]" in text


def test_expand_writes_files_and_resolves_nav(tmp_path) -> None:
    out = tmp_path / "fleet_t.launch"
    summary = lg.expand(str(out), num_robots=3, map_yaml=ROOM, nav="auto", sim="stage", rviz=False,
                        finder=lambda pkg: True)
    assert summary["nav"] == "ros"
    assert [r["name"] for r in summary["robots"]] == ["turtle_0", "turtle_1", "turtle_2"]
    assert out.exists() and (tmp_path / "fleet_t.rviz").exists() and (tmp_path / "fleet_t.world").exists()
    with pytest.raises(lg.FleetError, match="sim must be one of"):
        lg.expand(str(out), map_yaml=ROOM, sim="gazebo")
    with pytest.raises(lg.FleetError, match="a map YAML is needed"):
        lg.expand(str(out), finder=lambda pkg: True)
    with pytest.raises(lg.FleetError, match="sim:=stage needs stage_ros"):
        lg.expand(str(out), map_yaml=ROOM, sim="stage", finder=lambda pkg: False)
    summary = lg.expand(str(out), map_yaml=ROOM, nav="ros", sim="stage", finder=lambda pkg: False,
                        check_installed=False)
    assert (summary["nav"], summary["sim"]) == ("ros", "stage")


def test_cli_exit_code_on_bad_input(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as info:
        lg.main(["--out", str(tmp_path / "f.launch"), "--map", ROOM, "--sim", "gazebo"])
    assert info.value.code == 2
    assert "sim must be one of" in capsys.readouterr().err


def test_xacro_command(monkeypatch) -> None:
    monkeypatch.setattr(lg.shutil, "which", lambda name: None)
    assert lg.xacro_command(lambda pkg: pkg == "xacro") == "$(find xacro)/xacro"
    assert lg.xacro_command(lambda pkg: False) == "xacro"
    monkeypatch.setattr(lg.shutil, "which", lambda name: "/venv/bin/xacro")
    assert lg.xacro_command(lambda pkg: True) == "xacro"
    cfg = lg.FleetConfig(robots=[lg.RobotSpec("turtle_0", 1, 1)], map_yaml="/m.yaml", xacro="$(find xacro)/xacro")
    assert '<arg name="xacro" value="$(find xacro)/xacro"/>' in lg.render_fleet_launch(cfg)
