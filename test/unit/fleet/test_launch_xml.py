"""The expanded fleet launch XML: machines, includes, per-robot args."""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import yaml

from nimblenav.fleet.launch_xml import FleetConfig, render_fleet_launch
from nimblenav.fleet.robot import Machine, Robot

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
ROOM = os.path.join(ROOT, "maps", "test", "room.yaml")


def test_fleet_launch_xml() -> None:
    robots = [Robot.at("turtle_0", 1, 1), Robot.at("scout", 2, 1, 0.5,
                                                            Machine("10.0.0.7", "pi"))]
    cfg = FleetConfig(robots=robots, map_yaml="/m/map.yaml", nav="ros", sim="lite", rviz=True)
    root = ET.fromstring(render_fleet_launch(cfg, "/tmp/f.rviz").split("\n", 1)[1])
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
