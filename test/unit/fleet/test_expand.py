"""expand_fleet: files written, nav resolved, clear exit code on bad input."""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import pytest

from nimblenav.fleet.expand import expand, main
from nimblenav.fleet.robot import FleetError

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
ROOM = os.path.join(ROOT, "maps", "test", "room.yaml")


def test_expand_writes_files_and_resolves_nav(tmp_path) -> None:
    out = tmp_path / "fleet_t.launch"
    summary = expand(str(out), num_robots=3, map_yaml=ROOM, nav="auto", sim="stage", rviz=False,
                        finder=lambda pkg: True)
    assert summary["nav"] == "ros"
    assert [r["name"] for r in summary["robots"]] == ["turtle_0", "turtle_1", "turtle_2"]
    assert out.exists() and (tmp_path / "fleet_t.rviz").exists() and (tmp_path / "fleet_t.world").exists()
    with pytest.raises(FleetError, match="sim must be one of"):
        expand(str(out), map_yaml=ROOM, sim="gazebo")
    with pytest.raises(FleetError, match="a map YAML is needed"):
        expand(str(out), finder=lambda pkg: True)
    with pytest.raises(FleetError, match="sim:=stage needs stage_ros"):
        expand(str(out), map_yaml=ROOM, sim="stage", finder=lambda pkg: False)
    summary = expand(str(out), map_yaml=ROOM, nav="ros", sim="stage", finder=lambda pkg: False,
                        check_installed=False)
    assert (summary["nav"], summary["sim"]) == ("ros", "stage")


def test_cli_exit_code_on_bad_input(tmp_path, capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--out", str(tmp_path / "f.launch"), "--map", ROOM, "--sim", "gazebo"])
    assert info.value.code == 2
    assert "sim must be one of" in capsys.readouterr().err


def test_a_live_map_starts_no_map_server_and_needs_a_robots_file(tmp_path) -> None:
    robots = os.path.join(ROOT, "config", "robots", "two.yaml")
    out = tmp_path / "fleet_live.launch"
    summary = expand(str(out), robots_file=robots, map_yaml=ROOM, nav="lite", sim="lite", live_map=True,
                     finder=lambda pkg: False)
    assert summary["map"] == "" and [r["name"] for r in summary["robots"]] == ["turtle_0", "turtle_1"]
    files = [os.path.basename(i.get("file")) for i in ET.parse(str(out)).getroot().findall("include")]
    assert "map.launch" not in files and files.count("robot.launch") == 2
    with pytest.raises(FleetError, match="needs a robots file"):
        expand(str(out), map_yaml=ROOM, live_map=True)
    with pytest.raises(FleetError, match="sim:=stage builds its world from a map file"):
        expand(str(out), robots_file=robots, sim="stage", live_map=True, finder=lambda pkg: True)
