"""Stack choice: nav:=auto, missing real packages named with how to get them, xacro."""
from __future__ import annotations

import os

import pytest

from nimblenav.fleet import stack
from nimblenav.fleet.launch_xml import FleetConfig, render_fleet_launch
from nimblenav.fleet.robot import FleetError, Robot
from nimblenav.fleet.stack import check_simulator, resolve_nav, xacro_command

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
ROOM = os.path.join(ROOT, "maps", "test", "room.yaml")


def test_resolve_nav() -> None:
    assert resolve_nav("auto", lambda pkg: True) == "ros"
    assert resolve_nav("auto", lambda pkg: pkg != "fake_localization") == "lite"
    assert resolve_nav("lite", lambda pkg: True) == "lite"
    assert resolve_nav("ros", lambda pkg: True) == "ros"
    # asked for but not installed: the error names the package and how to get it
    with pytest.raises(FleetError, match=r"nav:=ros needs map_server.*setup.sh --upstream.*ros-noetic-map-server"):
        resolve_nav("ros", lambda pkg: pkg != "map_server")
    assert resolve_nav("ros", lambda pkg: False, check=False) == "ros"  # a launch file for elsewhere
    with pytest.raises(FleetError, match="nav must be one of"):
        resolve_nav("nav2")


def test_check_simulator() -> None:
    check_simulator("stage", lambda pkg: pkg == "stage_ros")
    check_simulator("lite", lambda pkg: False)
    with pytest.raises(FleetError, match=r"sim:=stage needs stage_ros.*setup.sh --upstream"):
        check_simulator("stage", lambda pkg: pkg != "stage_ros")
    with pytest.raises(FleetError, match="sim must be one of"):
        check_simulator("gazebo")


def test_xacro_command(monkeypatch) -> None:
    monkeypatch.setattr(stack.shutil, "which", lambda name: None)
    assert xacro_command(lambda pkg: pkg == "xacro") == "$(find xacro)/xacro"
    assert xacro_command(lambda pkg: False) == "xacro"
    monkeypatch.setattr(stack.shutil, "which", lambda name: "/venv/bin/xacro")
    assert xacro_command(lambda pkg: True) == "xacro"
    cfg = FleetConfig(robots=[Robot.at("turtle_0", 1, 1)], map_yaml="/m.yaml", xacro="$(find xacro)/xacro")
    assert '<arg name="xacro" value="$(find xacro)/xacro"/>' in render_fleet_launch(cfg)
