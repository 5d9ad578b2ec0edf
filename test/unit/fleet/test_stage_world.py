"""The Stage world: floorplan at its walls' extent, one Burger per robot."""
from __future__ import annotations

import math
import os

import numpy as np
import pytest

from nimblenav.fleet.robot import Robot
from nimblenav.fleet.stage_world import render_stage_world, stage_floorplan_extent
from nimblenav.mapping.map_files import read_map, write_map

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
ROOM = os.path.join(ROOT, "maps", "test", "room.yaml")


def test_stage_world(tmp_path, walled_map) -> None:
    data = walled_map().data
    write_map(str(tmp_path / "w"), data, 0.05, (-1.0, 0.5, 0.0))
    occ = read_map(str(tmp_path / "w.yaml"))
    text = render_stage_world([Robot.at("turtle_0", 0.0, 1.0, math.pi / 2),
                                  Robot.at("turtle_1", 1.0, 1.0)], occ)
    assert f'bitmap "{occ.spec.image}"' in text
    assert "size [ 4.000 3.000 0.5 ] pose [ 1.000 2.000 0 0 ]" in text
    assert 'burger( pose [ 0.000 1.000 0 90.00 ] name "turtle_0"' in text  # stage yaw in degrees
    assert "samples 360" in text and "range [ 0.12 3.5 ]" in text
    assert "speedup 1.000" in text and "window( size [ 800 800 ]" in text  # paced by the GUI
    headless = render_stage_world([Robot.at("turtle_0", 0.0, 1.0)], occ, gui=False)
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
    cx, cy, w, h = stage_floorplan_extent(occ)
    assert (w, h) == pytest.approx((30 * 0.05, 20 * 0.05))
    assert (cx, cy) == pytest.approx((-1.0 + 35 * 0.05, 0.5 + 20 * 0.05))
    text = render_stage_world([Robot.at("turtle_0", 0.0, 1.2)], occ)
    assert "size [ 1.500 1.000 0.5 ] pose [ 0.750 1.500 0 0 ]" in text
