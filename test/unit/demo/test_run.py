"""The run's launch file: the fleet expanded in-process, included with sim time and its summary."""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import yaml

from nimblenav.demo.options import parse_options
from nimblenav.demo.run import demo_launch_xml
from nimblenav.fleet.expand import write_fleet


def test_launch_file_includes_the_fleet_expanded_for_the_prepared_plan(built, tmp_path):
    prepared = built["prepared"]
    fleet = write_fleet(str(tmp_path / "launch" / "fleet.launch"), [p.robot for p in prepared.plans], prepared.occ,
                        prepared.generated.yaml_path, nav="lite", sim="lite", finder=lambda pkg: False)
    assert os.path.isfile(fleet.launch) and fleet.nav == "lite"
    assert [r.name for r in fleet.robots] == [p.name for p in prepared.plans]
    root = ET.fromstring(demo_launch_xml(fleet, parse_options(["--nav", "lite", "--sim-speed", "2"])).split("\n", 1)[1])
    assert [i.get("file") for i in root.findall("include")] == [fleet.launch]
    params = [(p.get("name"), p.get("value")) for p in root.findall("param")]
    assert params == [("/use_sim_time", "true"), ("/simulator/real_time_factor", "2")]
    (summary,) = root.findall("rosparam")
    assert summary.get("param") == "/nimblenav/fleet"
    assert yaml.safe_load(summary.text) == fleet.summary()
    plain = ET.fromstring(demo_launch_xml(fleet, parse_options([])).split("\n", 1)[1])
    assert [p.get("name") for p in plain.findall("param")] == ["/use_sim_time"]
