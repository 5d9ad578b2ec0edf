"""Placement: robots spread over the reachable free space, clear and apart; poses checked."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from nimblenav.fleet.placement import check_poses, place_robots
from nimblenav.fleet.robot import FleetError, Robot

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
ROOM = os.path.join(ROOT, "maps", "test", "room.yaml")


def test_place_robots_free_clear_and_apart(walled_map) -> None:
    occ = walled_map()
    robots = place_robots(occ, 5, clearance=0.3, spacing=0.6)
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
    assert place_robots(occ, 5, clearance=0.3, spacing=0.6) == robots  # deterministic


def test_place_robots_refuses_what_does_not_fit(walled_map) -> None:
    occ = walled_map(20, 20)  # 1 m square room
    with pytest.raises(FleetError, match="only 1 of 4 robots fit"):
        place_robots(occ, 4, clearance=0.3, spacing=0.6)
    with pytest.raises(FleetError, match="no free cell"):
        place_robots(occ, 1, clearance=2.0)
    with pytest.raises(FleetError, match="at least 1"):
        place_robots(occ, 0)


def test_check_poses(walled_map) -> None:
    occ = walled_map()
    check_poses(occ, [Robot.at("a", 0.0, 1.5)])
    with pytest.raises(FleetError, match="outside the map"):
        check_poses(occ, [Robot.at("a", -5.0, 1.5)])
    with pytest.raises(FleetError, match="not free"):
        check_poses(occ, [Robot.at("a", -1.0 + 40 * 0.05, 0.5 + 30 * 0.05)])  # the pillar
