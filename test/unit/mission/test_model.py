"""Mission files: valid ones parse, bad ones are refused naming each bad entry."""
from __future__ import annotations

import math

import numpy as np
import pytest

from nimblenav.mission import MissionError, bounds_check, grid_check, load_mission, loads_mission, parse_mission

AGENTS = ["turtle_0", "turtle_1"]

GOOD = """
name: demo
goal_timeout_s: 30
max_attempts: 3
waypoints:
  turtle_0:
    - {id: a, x: 1.0, y: 2.0, yaw: 1.5707963}
    - {x: 2, y: 2}
  turtle_1:
    - {x: 3.5, y: 0.5, timeout_s: 10}
pool:
  - {id: p, x: 0.5, y: 0.5, yaw: -3.1}
  - {x: 1, y: 1}
"""


def refused(text, agents=AGENTS, map_check=None) -> str:
    with pytest.raises(MissionError) as info:
        loads_mission(text, agents, map_check, source="m.yaml")
    return str(info.value)


def test_good_mission_parses_with_default_ids_and_policy():
    m = loads_mission(GOOD, AGENTS)
    assert m.name == "demo" and m.frame_id == "map" and m.max_attempts == 3
    assert [g.goal_id for g in m.goals] == ["a", "turtle_0/1", "turtle_1/0", "p", "pool/1"]
    assert [g.agent for g in m.goals] == ["turtle_0", "turtle_0", "turtle_1", None, None]
    assert m.timeout_for(m.goal("turtle_1/0")) == 10.0
    assert m.timeout_for(m.goal("a")) == 30.0
    assert m.agents == ("turtle_0", "turtle_1")


@pytest.mark.parametrize("yaw", [0.0, 1.0, -3.1, math.pi, 7.0])
def test_quaternion_is_unit_and_vertical(yaw):
    m = parse_mission({"pool": [{"x": 0, "y": 0, "yaw": yaw}]}, ["r"])
    qx, qy, qz, qw = m.goals[0].quaternion()
    assert qx == 0.0 and qy == 0.0
    assert math.isclose(qz * qz + qw * qw, 1.0, rel_tol=1e-12)
    assert math.isclose(math.atan2(2 * qw * qz, 1 - 2 * qz * qz), math.atan2(math.sin(yaw), math.cos(yaw)),
                        abs_tol=1e-9)


def test_unknown_agent_is_named():
    msg = refused("waypoints:\n  turtle_9:\n    - {x: 1, y: 1}\n")
    assert "waypoints.turtle_9" in msg and "unknown agent 'turtle_9'" in msg and "m.yaml" in msg


def test_missing_field_names_entry_and_id():
    msg = refused("pool:\n  - {x: 1, y: 1}\n  - {id: g1, x: 2}\n")
    assert "pool[1] (id 'g1'): y is missing" in msg


@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf"])
def test_non_finite_number_is_named(value):
    msg = refused(f"waypoints:\n  turtle_1:\n    - {{x: 1, y: 1}}\n    - {{x: {value}, y: 0}}\n")
    assert "waypoints.turtle_1[1]" in msg and "x must be finite" in msg


@pytest.mark.parametrize("value", ["true", "'1.0'", "[1]"])
def test_non_number_is_named(value):
    msg = refused(f"pool:\n  - {{x: 1, y: {value}}}\n")
    assert "pool[0]" in msg and "y must be a number" in msg


def test_unknown_fields_and_keys_are_refused():
    msg = refused("pool:\n  - {x: 1, y: 1, z: 3}\nwaypiont: {}\n")
    assert "unknown field(s) z" in msg and "unknown key(s) waypiont" in msg


def test_every_problem_is_listed_at_once():
    with pytest.raises(MissionError) as info:
        loads_mission("pool:\n  - {x: .nan, y: 1}\n  - {y: 2}\n  - {id: d, x: 0, y: 0}\n  - {id: d, x: 0, y: 0}\n",
                      AGENTS)
    assert len(info.value.problems) == 3
    assert any("already used" in p for p in info.value.problems)


def test_goal_off_the_map_is_refused_by_bounds():
    check = bounds_check(0.0, 0.0, 10.0, 5.0)
    assert check(10.0, 5.0) is None
    msg = refused("pool:\n  - {id: far, x: 12, y: 1}\n  - {x: 1, y: 1}\n", map_check=check)
    assert "pool[0] (id 'far')" in msg and "off the map" in msg and "pool[1]" not in msg


def test_grid_check_bounds_and_optional_occupancy():
    grid = np.zeros((20, 40), dtype=np.int8)   # 2 m x 1 m at 0.05
    grid[10, 20] = 100                         # the cell around (1.025, 0.525) with origin (0, 0)
    grid[0, 0] = -1
    loose = grid_check(grid, 0.05, (0.0, 0.0, 0.0))
    strict = grid_check(grid, 0.05, (0.0, 0.0), refuse_occupied=True, refuse_unknown=True)
    assert loose(1.01, 0.51) is None and loose(0.01, 0.01) is None
    assert "off the map" in loose(2.01, 0.5) and "off the map" in loose(-0.01, 0.5)
    assert "obstacle" in strict(1.01, 0.51) and "unknown" in strict(0.01, 0.01)
    shifted = grid_check(grid, 0.05, (-1.0, -1.0))
    assert shifted(-0.99, -0.99) is None and shifted(1.5, 0.5) is not None
    with pytest.raises(ValueError, match="resolution"):
        grid_check(grid, 0.0)


def test_agents_from_the_mission_and_validation_of_names():
    m = loads_mission("agents: [a, b]\npool:\n  - {x: 0, y: 0}\n")
    assert m.agents == ("a", "b")
    assert "no agents given" in refused("pool:\n  - {x: 0, y: 0}\n", agents=None)
    assert "not a valid namespace" in refused("pool:\n  - {x: 0, y: 0}\n", agents=["0bad"])
    assert "unknown agent 'c'" in refused("agents: [a, c]\npool:\n  - {x: 0, y: 0}\n", agents=["a", "b"])


def test_bad_policy_values_and_empty_missions():
    assert "max_attempts must be an integer >= 1" in refused("max_attempts: 0\npool: [{x: 0, y: 0}]\n")
    assert "goal_timeout_s must be > 0" in refused("goal_timeout_s: -1\npool: [{x: 0, y: 0}]\n")
    assert "no goals" in refused("name: empty\n")
    assert "not valid YAML" in refused("pool: [\n")
    assert "expected a mapping" in refused("- 1\n- 2\n")


def test_load_mission_file(tmp_path):
    path = tmp_path / "m.yaml"
    path.write_text(GOOD)
    assert len(load_mission(str(path), AGENTS).goals) == 5
    with pytest.raises(MissionError, match="cannot read"):
        load_mission(str(tmp_path / "missing.yaml"), AGENTS)
