"""The wall grid: which cells are walls, point lookups, and disc clearance against cell squares."""
from __future__ import annotations

import numpy as np
import pytest

from nimblenav.sim.grid import GridMap

RES = 0.05


def test_thresholds_and_unknown_cells():
    data = np.array([[0, 64, 65, 100, -1]], dtype=np.int8)
    assert GridMap(data, RES).walls.tolist() == [[False, False, True, True, True]]
    assert GridMap(data, RES, unknown_is_occupied=False).walls.tolist() == [[False, False, True, True, False]]
    # uint8 views of int8 data (255 = -1) mean the same.
    assert GridMap(data.view(np.uint8), RES).walls.tolist() == [[False, False, True, True, True]]


def test_is_wall_uses_occupancy_grid_orientation_and_outside_is_solid():
    data = np.zeros((4, 6), dtype=np.int8)
    data[0, 5] = 100  # row 0 is the bottom: x in [0.25, 0.30), y in [0, 0.05) with origin (0, 0)
    grid = GridMap(data, RES, (0.0, 0.0, 0.7))  # the origin yaw is ignored
    assert grid.is_wall(np.array([0.27, 0.27, 0.02]), np.array([0.02, 0.18, 0.02])).tolist() == [True, False, False]
    assert grid.is_wall(np.array([-0.01, 0.31]), np.array([0.1, 0.1])).tolist() == [True, True]


def test_clearance_matches_brute_force_point_to_square_distance():
    rng = np.random.default_rng(5)
    data = np.where(rng.random((30, 30)) < 0.05, 100, 0).astype(np.int8)
    grid = GridMap(data, RES, (1.0, -2.0))
    rows, cols = np.nonzero(data >= 65)
    pts = np.column_stack([rng.uniform(1.1, 2.4, 300), rng.uniform(-1.9, -0.6, 300)])
    got = grid.clearance(pts, 0.105)
    for (x, y), c in zip(pts, got):
        dx = np.maximum(np.maximum(1.0 + cols * RES - x, x - (1.0 + (cols + 1) * RES)), 0)
        dy = np.maximum(np.maximum(-2.0 + rows * RES - y, y - (-2.0 + (rows + 1) * RES)), 0)
        # Outside the grid is solid too: distance to the grid's border.
        border = min(x - 1.0, 2.5 - x, y + 2.0, -0.5 - y)
        true = min(np.sqrt(dx * dx + dy * dy).min(), border)
        if true < 0.105:
            assert c == pytest.approx(true, abs=1e-12)
        else:
            assert c >= 0.105


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"data": np.zeros((0, 3))}, "non-empty 2-D"),
    ({"resolution": 0.0}, "resolution"),
    ({"origin": (float("nan"), 0.0)}, "origin"),
])
def test_bad_grids_are_refused(kwargs, match):
    args = {"data": np.zeros((3, 3), dtype=np.int8), "resolution": RES, "origin": (0.0, 0.0)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        GridMap(**args)
