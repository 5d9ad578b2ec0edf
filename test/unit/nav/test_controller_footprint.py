"""The controller's collision check (footprint_cost) against a brute-force footprint-over-cells check.

Issue 7 (c): beside the tip of a one-cell-thick wall the padded footprint was seen over lethal
cells. The reference here rasterises the footprint polygon itself with ``cv2.fillPoly`` on a grid
``SUB`` times finer than the costmap (a cell is covered when any of its sub-cells is), the polygon
first shrunk by ``MARGIN`` so that the raster's own rounding (a line's pixels may lie half a pixel
off it) never claims a cell the polygon misses; the controller's check must call every pose
whose polygon covers a lethal cell illegal.
"""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from nimblenav.nav.controller import footprint_cost
from nimblenav.nav.costmap import LETHAL_OBSTACLE, Costmap
from nimblenav.nav.geometry import transform_points
from nimblenav.nav.params import CostmapParams

BURGER = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]
RES = 0.05
SHIFT = 8  # fillPoly's fractional bits: vertices at 1/256 sub-cell
SUB = 16  # sub-cells per cell side
MARGIN = 0.004  # m the polygon is shrunk by: more than the raster's half sub-cell (1.6 mm)


def wall_tip_costmap(kind: str) -> Costmap:
    """A 3 x 3 m static costmap with one one-cell-thick wall ending in the middle (no inflation)."""
    occ = np.zeros((60, 60), np.int8)
    if kind == "vertical":
        occ[:30, 30] = 100            # tip cell (30, 29): x 1.50-1.55, y 1.45-1.50
    elif kind == "horizontal":
        occ[30, :30] = 100
    else:                             # diagonal, 8-connected staircase
        idx = np.arange(30)
        occ[idx, idx] = 100
    cm = Costmap(CostmapParams(name="global_costmap", static_layer=True, footprint=BURGER,
                               inflation_layer=False))
    cm.set_static_map(occ.ravel(), 60, 60, RES, (0.0, 0.0))
    return cm


def brute_force_hits(cm: Costmap, pose, footprint=None, margin: float = MARGIN) -> bool:
    """Does the footprint polygon at ``pose``, shrunk by ``margin``, cover a lethal cell?"""
    fp = np.asarray(cm.footprint if footprint is None else footprint, dtype=float)
    fp = fp - np.sign(fp) * margin
    poly = transform_points(pose, fp)
    # only the cells around the polygon (off the grid: treated as unknown, i.e. lethal enough)
    cells = (poly - np.asarray(cm.origin)) / cm.resolution
    c0, r0 = np.floor(cells.min(axis=0)).astype(int) - 1
    c1, r1 = np.floor(cells.max(axis=0)).astype(int) + 2
    h, w = cm.costs.shape
    if c0 < 0 or r0 < 0 or c1 > w or r1 > h:
        return True
    # sub-cell centres sit at integer raster coordinates
    pts = (cells - (c0, r0)) * SUB - 0.5
    mask = np.zeros(((r1 - r0) * SUB, (c1 - c0) * SUB), np.uint8)
    cv2.fillPoly(mask, [np.round(pts * (1 << SHIFT)).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=SHIFT)
    covered = mask.reshape(r1 - r0, SUB, c1 - c0, SUB).any(axis=(1, 3))
    return bool((cm.costs[r0:r1, c0:c1][covered] >= LETHAL_OBSTACLE).any())


def poses_near(tip, n: int, seed: int) -> np.ndarray:
    """Poses whose centre is 0.02-0.2 m from the tip, at every yaw: the footprint grazes the tip."""
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.02, 0.20, n)
    a = rng.uniform(-math.pi, math.pi, n)
    yaw = rng.uniform(-math.pi, math.pi, n)
    return np.column_stack((tip[0] + r * np.cos(a), tip[1] + r * np.sin(a), yaw))


@pytest.mark.parametrize("kind, tip", [("vertical", (1.525, 1.475)), ("horizontal", (1.475, 1.525)),
                                       ("diagonal", (1.475, 1.475))])
def test_footprint_cost_never_misses_a_lethal_cell_the_polygon_covers(kind, tip) -> None:
    cm = wall_tip_costmap(kind)
    poses = poses_near(tip, 2000, seed=len(kind))
    costs = footprint_cost(cm, poses)
    hits = np.array([brute_force_hits(cm, p) for p in poses])
    assert hits.any() and (~hits).any()  # the sample straddles the wall tip
    missed = poses[hits & (costs >= 0)]
    assert len(missed) == 0, f"{len(missed)} poses over a lethal cell called legal, e.g. {missed[:3].tolist()}"


def test_footprint_cost_is_exact_up_to_the_margin() -> None:
    """Poses it calls illegal have a lethal cell under the polygon grown by the margin (outline only)."""
    cm = wall_tip_costmap("vertical")
    poses = poses_near((1.525, 1.475), 2000, seed=7)
    costs = footprint_cost(cm, poses)
    assert (costs < 0).any()
    for p in poses[costs < 0]:
        assert brute_force_hits(cm, p, margin=-MARGIN), p


def test_footprint_cost_keeps_base_local_planner_semantics() -> None:
    """Legal poses score the worst cell under the outline or centre; off the map is illegal."""
    cm = wall_tip_costmap("vertical")
    free = footprint_cost(cm, np.array([[0.6, 2.5, 0.3], [2.5, 0.6, -1.0]]))
    assert (free == 0).all()
    assert footprint_cost(cm, np.array([[-0.2, 1.0, 0.0]]))[0] == -1      # centre off the map
    assert footprint_cost(cm, np.array([[2.98, 1.0, 0.0]]))[0] == -1      # outline off the map (unknown)
    assert footprint_cost(cm, np.array([[1.525, 1.0, 0.0]]))[0] == -1     # astride the wall
