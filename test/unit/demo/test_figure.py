"""The mission figure is a real PNG of the expected size, and path lengths are right."""
from __future__ import annotations

import numpy as np
from PIL import Image

from nimblenav.demo.figure import RobotTrace, path_length, render_mission
from nimblenav.mapping.map_files import OccupancyMap
from nimblenav.scenes import grids


def test_render_writes_a_png_with_the_paths_drawn(tmp_path):
    occ = OccupancyMap(grids.with_unknown_border(grids.corridor()), 0.05)
    trace = RobotTrace(start=(1.0, 1.0), goals=[(5.0, 2.0)], planned=[[(1.0, 1.0), (3.0, 3.0), (5.0, 2.0)]],
                       driven=[(1.0, 1.0), (2.9, 3.0), (5.0, 2.1)], result="SUCCEEDED")
    overhead = np.full((60, 80, 3), 200, np.uint8)
    out = render_mission(str(tmp_path / "m.png"), occ, {"turtle_0": trace}, overhead)
    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[1] > img.shape[0] > 300
    # The robot's colour (tab10 blue) appears: the path was drawn, not just the map.
    blue = (np.abs(img.astype(int) - [31, 119, 180]).sum(axis=2) < 40).sum()
    assert blue > 200


def test_path_length():
    assert path_length([(0, 0), (3, 4), (3, 5)]) == 6.0
    assert path_length([(1, 1)]) == 0.0


def test_a_replaced_map_is_shown_beside_the_final_one(tmp_path):
    first = OccupancyMap(np.zeros((40, 60), np.int8), 0.05)
    final = OccupancyMap(first.data.copy(), 0.05)
    final.data[10:20, 20:30] = 100  # the new obstacle
    plain = np.asarray(Image.open(render_mission(str(tmp_path / "a.png"), final, {})))
    both = np.asarray(Image.open(render_mission(str(tmp_path / "b.png"), final, {}, first_map=first)))
    assert plain.shape == both.shape
    assert (plain != both).any()  # the left panel shows the first map, without the obstacle
