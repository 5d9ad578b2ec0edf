"""roslaunch's own loader reads multi_turtle.launch for every nav/sim combination: the nodes,
remaps and parameters are the expected per-robot names with prefixed frames. Loading resolves no
executables, so this needs neither move_base nor stage_ros (nor a master)."""
from __future__ import annotations

import itertools
import os
import xml.etree.ElementTree as ET
from typing import Dict, List

import pytest

pytest.importorskip("roslaunch")
import roslaunch.config  # noqa: E402
import roslaunch.core  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
LAUNCH = os.path.join(ROOT, "launch", "multi_turtle.launch")
ROOM = os.path.join(ROOT, "maps", "test", "room.yaml")
CONFIG_FILES = ("move_base_params", "costmap_common_params", "global_costmap_params",
                "local_costmap_params", "base_local_planner_params", "navfn_params")


@pytest.fixture(scope="module")
def config_dir() -> str:
    """The package's own navigation YAMLs (empty = multi_turtle.launch's default, config/)."""
    for name in CONFIG_FILES:
        assert os.path.exists(os.path.join(ROOT, "config", name + ".yaml")), f"config/{name}.yaml"
    return ""


def load(tmp_path, config_dir: str, **args: str) -> roslaunch.config.ROSLaunchConfig:
    # check_installed:=false: loading must not depend on which stacks this machine has built
    args.setdefault("check_installed", "false")
    argv = [f"{k}:={v}" for k, v in args.items()] + [f"out_dir:={tmp_path}"]
    if config_dir:
        argv.append(f"config_dir:={config_dir}")
    return roslaunch.config.load_config_default([(LAUNCH, argv)], None, verbose=False)


def nodes_by_name(cfg) -> Dict[str, roslaunch.core.Node]:
    return {n.namespace + n.name: n for n in cfg.nodes}


def param(cfg, name: str):
    assert name in cfg.params, f"missing parameter {name}"
    return cfg.params[name].value


def urdf_names(xml_text: str) -> List[str]:
    root = ET.fromstring(xml_text)
    return [e.get("name") for e in root if e.tag in ("link", "joint")]


COMBOS = list(itertools.product(("ros", "lite"), ("lite", "stage", "none")))


@pytest.mark.parametrize(("nav", "sim"), COMBOS)
def test_every_combination(tmp_path, config_dir: str, nav: str, sim: str) -> None:
    cfg = load(tmp_path, config_dir, nav=nav, sim=sim, rviz="false", num_robots="2")
    nodes = nodes_by_name(cfg)
    real = nav == "ros"

    # One map server on /map, frame "map" without a slash.
    ms = nodes["/map_server"]
    assert (ms.package, ms.type) == (("map_server" if real else "nimblenav"), "map_server")
    assert os.path.samefile(ms.args, ROOM)
    assert param(cfg, "/map_server/frame_id") == "map"

    _check_simulator(cfg, nodes, sim)
    assert param(cfg, "/use_sim_time") is (sim != "none")
    assert "/rviz" not in nodes

    for i in range(2):
        _check_robot(cfg, nodes, f"turtle_{i}", real, sim)
        _check_move_base(cfg, nodes, f"turtle_{i}", real, sim)

    assert not any(k.endswith("/tf_prefix") for k in cfg.params)
    # Every frame parameter is a tf2 frame: no leading slash.
    for key, p in cfg.params.items():
        if key.endswith(("_frame", "_frame_id")) and isinstance(p.value, str):
            assert not p.value.startswith("/"), f"{key} = {p.value!r} has a leading slash"


def _check_simulator(cfg, nodes, sim: str) -> None:
    """The simulator: one node for every robot, or none for real robots."""
    sims = {k: n for k, n in nodes.items() if k in ("/simulator", "/stageros")}
    if sim == "lite":
        assert list(sims) == ["/simulator"] and sims["/simulator"].package == "nimblenav"
        assert [r["name"] for r in param(cfg, "/simulator/robots")] == ["turtle_0", "turtle_1"]
    elif sim == "stage":
        st = sims["/stageros"]
        # stage_ros's stageros, through nimblenav's stage (paced to real time without a display)
        assert (list(sims), st.package, st.type) == (["/stageros"], "nimblenav", "stage")
        world = st.args.split()[-1]
        assert "-u" in st.args.split() and "-g" in st.args.split()
        with open(world, encoding="utf-8") as handle:
            text = handle.read()
        assert 'name "turtle_0"' in text and 'name "turtle_1"' in text
    else:
        assert sims == {}


def _check_robot(cfg, nodes, ns: str, real: bool, sim: str) -> None:
    """One robot's description and localisation."""
    # robot_state_publisher with the prefixed URDF; no tf_prefix anywhere (it would double).
    rsp = nodes[f"/{ns}/robot_state_publisher"]
    assert (rsp.package, rsp.type) == ("robot_state_publisher", "robot_state_publisher")
    names = urdf_names(param(cfg, f"/{ns}/robot_description"))
    assert names and all(n.startswith(ns + "/") for n in names)
    assert f"{ns}/base_scan" in names and f"{ns}/base_link" in names
    assert (f"{ns}/base_footprint" in names) is (sim != "stage")  # stage publishes it itself

    fl = nodes[f"/{ns}/fake_localization"]
    assert (fl.package, fl.type) == (("fake_localization" if real else "nimblenav"), "fake_localization")
    assert param(cfg, f"/{ns}/fake_localization/odom_frame_id") == f"{ns}/odom"
    assert param(cfg, f"/{ns}/fake_localization/base_frame_id") == f"{ns}/base_footprint"
    assert param(cfg, f"/{ns}/fake_localization/global_frame_id") == "map"
    expected_gt = [["base_pose_ground_truth", "odom"]] if sim == "none" else []
    assert fl.remap_args == expected_gt


def _check_move_base(cfg, nodes, ns: str, real: bool, sim: str) -> None:
    """One robot's move_base: the frames, the scan source and the shared YAML files."""
    mb = nodes[f"/{ns}/move_base_node"]
    assert (mb.package, mb.type) == (("move_base" if real else "nimblenav"), "move_base")
    assert ["map", "/map"] in mb.remap_args
    assert not any(src in ("cmd_vel", "odom") for src, _ in mb.remap_args)  # stay ns-relative
    base = f"/{ns}/move_base_node/"
    assert param(cfg, base + "global_costmap/global_frame") == "map"
    assert param(cfg, base + "global_costmap/robot_base_frame") == f"{ns}/base_footprint"
    assert param(cfg, base + "local_costmap/global_frame") == f"{ns}/odom"
    assert param(cfg, base + "local_costmap/robot_base_frame") == f"{ns}/base_footprint"
    scan_frame = f"{ns}/base_laser_link" if sim == "stage" else f"{ns}/base_scan"
    scan_topic = "scan"  # under stage, scan_frame_fix relays base_scan to scan
    relay = nodes.get(f"/{ns}/scan_frame_fix")
    assert (relay is not None) is (sim == "stage")
    for costmap in ("global_costmap", "local_costmap"):
        # pre-Hydro observation source "scan" (config/costmap_common_params.yaml)
        assert param(cfg, f"{base}{costmap}/scan/sensor_frame") == scan_frame
        assert param(cfg, f"{base}{costmap}/scan/topic") == scan_topic
        assert param(cfg, f"{base}{costmap}/scan/data_type") == "LaserScan"
    # Both stacks read the same YAML files, under the node's private namespace, where the real
    # move_base, navfn and TrajectoryPlannerROS look for them.
    assert param(cfg, base + "base_global_planner") == "navfn/NavfnROS"
    assert param(cfg, base + "base_local_planner") == "base_local_planner/TrajectoryPlannerROS"
    assert param(cfg, base + "TrajectoryPlannerROS/holonomic_robot") is False
    assert param(cfg, base + "NavfnROS/allow_unknown") is True
    for costmap in ("global_costmap", "local_costmap"):
        assert len(param(cfg, f"{base}{costmap}/footprint")) == 4
        assert param(cfg, f"{base}{costmap}/observation_sources") == "scan"
    assert param(cfg, base + "local_costmap/rolling_window") is True


def test_rviz_and_nav_auto(tmp_path, config_dir: str) -> None:
    cfg = load(tmp_path, config_dir, rviz="true", num_robots="3")
    nodes = nodes_by_name(cfg)
    rviz = nodes["/rviz"]
    config = rviz.args.split()[-1]
    assert rviz.package == "rviz" and os.path.exists(config)
    with open(config, encoding="utf-8") as handle:
        text = handle.read()
    assert all(f"/turtle_{i}/initialpose" in text and f"/turtle_{i}/move_base_simple/goal" in text
               for i in range(3))
    assert {f"/turtle_{i}/move_base_node" for i in range(3)} <= set(nodes)
    # nav:=auto: this machine has no move_base, so the stand-ins (run where the real one is not).
    import rospkg
    try:
        rospkg.RosPack().get_path("move_base")
        expected = "move_base"
    except rospkg.ResourceNotFound:
        expected = "nimblenav"
    assert nodes["/turtle_0/move_base_node"].package == expected
    assert "nav: " + ("ros" if expected == "move_base" else "lite") in param(cfg, "/nimblenav/fleet")


def test_robots_yaml_with_machines(tmp_path, config_dir: str) -> None:
    robots = os.path.join(ROOT, "config", "robots", "distributed.yaml")
    cfg = load(tmp_path, config_dir, robots=robots, sim="none", nav="ros", rviz="false")
    machines = cfg.machines
    assert machines["turtle_1"].address == "192.168.1.22"
    assert machines["turtle_1"].user == "ubuntu"
    assert machines["turtle_1"].env_loader.endswith("nimblenav/launch/env_loader.sh")
    for n in cfg.nodes:
        if n.namespace.startswith("/turtle_"):
            # each robot's nodes run on that robot's own computer
            assert n.machine_name == n.namespace.strip("/"), (n.namespace, n.name, n.machine_name)
        else:
            assert n.machine_name in (None, ""), n.name  # the ground station
    assert param(cfg, "/use_sim_time") is False


def test_named_robots_and_poses(tmp_path, config_dir: str) -> None:
    robots = tmp_path / "fleet.yaml"
    robots.write_text("robots:\n  - {name: alpha, pose: [1.0, 1.0, 0.5]}\n  - {name: beta, pose: [3.0, 2.0]}\n")
    cfg = load(tmp_path, config_dir, robots=str(robots), nav="lite", sim="lite", rviz="false")
    assert param(cfg, "/simulator/robots") == [{"name": "alpha", "x": 1.0, "y": 1.0, "yaw": 0.5},
                                               {"name": "beta", "x": 3.0, "y": 2.0, "yaw": 0.0}]
    assert param(cfg, "/beta/move_base_node/local_costmap/global_frame") == "beta/odom"


def test_bad_robots_file_fails_loading_with_its_reason(tmp_path, config_dir: str) -> None:
    robots = tmp_path / "fleet.yaml"
    robots.write_text("robots:\n  - {name: alpha, pose: [100.0, 1.0]}\n")
    with pytest.raises(roslaunch.core.RLException, match="fleet"):
        load(tmp_path, config_dir, robots=str(robots), rviz="false")


@pytest.mark.parametrize(("nav", "sim", "missing"),
                         [("ros", "lite", "nav:=ros needs"), ("lite", "stage", "sim:=stage needs")])
def test_missing_real_stack_stops_loading_naming_the_setup(tmp_path, config_dir: str, monkeypatch, capfd,
                                                           nav: str, sim: str, missing: str) -> None:
    # a package path with NimbleNav alone: neither the upstream build nor apt packages are seen
    monkeypatch.setenv("ROS_PACKAGE_PATH", ROOT)
    with pytest.raises(roslaunch.core.RLException, match="fleet"):
        load(tmp_path, config_dir, nav=nav, sim=sim, rviz="false", check_installed="true")
    err = capfd.readouterr().err
    assert missing in err and "./setup.sh --upstream" in err


def test_overhead_image_generates_the_map_first(tmp_path, config_dir: str) -> None:
    cv2 = pytest.importorskip("cv2")
    from nimblenav.scenes.arena import make_arena_scene

    image = tmp_path / "overhead.png"
    cv2.imwrite(str(image), make_arena_scene(640, 384, seed=3).image)
    cfg = load(tmp_path, config_dir, image=str(image), map_args="--fast", rviz="false", nav="lite")
    served = nodes_by_name(cfg)["/map_server"].args
    assert served == str(tmp_path / "generated_map.yaml")
    assert (tmp_path / "generated_map.pgm").exists()
    # the robots were placed on the generated map's free space
    from nimblenav.fleet import parse_robots
    from nimblenav.fleet.placement import check_poses
    from nimblenav.mapping.map_files import read_map

    check_poses(read_map(served), parse_robots(param(cfg, "/simulator/robots"), "/simulator/robots"))


def test_map_rule_args_reach_generate_map_and_map_args_win(tmp_path, config_dir: str) -> None:
    cv2 = pytest.importorskip("cv2")
    from nimblenav.mapping.map_files import read_provenance
    from nimblenav.scenes.arena import make_arena_scene

    image = tmp_path / "overhead.png"
    cv2.imwrite(str(image), make_arena_scene(640, 384, seed=3).image)
    # map_args come after the args on generate_map's command line, so what they say wins.
    load(tmp_path, config_dir, image=str(image), map_rule="paper", sigma_rule="paper",
         map_args="--fast --sigma-rule opencv", rviz="false", nav="lite")
    record = read_provenance(str(tmp_path / "generated_map.yaml"))
    assert (record["map_rule"], record["sigma_rule"], record["fast"]) == ("paper", "opencv", True)
