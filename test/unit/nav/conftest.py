"""Shared checks: the controller tests' collision check, and the exact cell references of the footprint tests."""
from __future__ import annotations

import math
from typing import Callable, Sequence, Set, Tuple

import numpy as np
import pytest

from nimblenav.nav.costmap import Costmap


def _assert_no_collision(poses: Sequence[Tuple[float, float, float]], g: Costmap) -> None:
    """The body (unpadded footprint, sampled every 1 cm) never enters a wall cell of ``g``'s static map."""
    xs, ys = np.meshgrid(np.arange(-0.105, 0.0411, 0.01), np.arange(-0.105, 0.1051, 0.01))
    body = np.column_stack((xs.ravel(), ys.ravel()))
    for x, y, yaw in poses:
        c, s = math.cos(yaw), math.sin(yaw)
        pts = np.column_stack((x + c * body[:, 0] - s * body[:, 1], y + s * body[:, 0] + c * body[:, 1]))
        mx, my, _ = g.world_to_cells(pts)
        assert not (g.static[my, mx] == 254).any(), (x, y, yaw)


@pytest.fixture
def assert_no_collision() -> Callable[[Sequence[Tuple[float, float, float]], Costmap], None]:
    return _assert_no_collision


def _segment_meets_cell(a: np.ndarray, b: np.ndarray, x0: float, y0: float, strict: bool = False) -> bool:
    """Liang-Barsky: does segment a-b meet the unit cell [x0, x0 + 1] x [y0, y0 + 1] (its interior if
    ``strict``)? The exact reference the footprint kernel's outline cells are checked against."""
    t0, t1 = 0.0, 1.0
    d = b - a
    for p, q in ((-d[0], a[0] - x0), (d[0], x0 + 1 - a[0]), (-d[1], a[1] - y0), (d[1], y0 + 1 - a[1])):
        if p == 0:
            if q < 0 or (strict and q == 0):
                return False
            continue
        r = q / p
        if p < 0:
            t0 = max(t0, r)
        else:
            t1 = min(t1, r)
    return t0 < t1 if strict else t0 <= t1


def _exact_cells(verts: np.ndarray, strict: bool) -> Set[Tuple[int, int]]:
    """Cells the closed polygon's edges (cell units) pass through (``strict``) or touch."""
    out: Set[Tuple[int, int]] = set()
    for a, b in zip(verts, np.roll(verts, -1, axis=0)):
        lo = np.floor(np.minimum(a, b)).astype(int) - 1
        hi = np.floor(np.maximum(a, b)).astype(int) + 1
        for mx in range(lo[0], hi[0] + 1):
            for my in range(lo[1], hi[1] + 1):
                if _segment_meets_cell(a, b, mx, my, strict):
                    out.add((mx, my))
    return out


@pytest.fixture
def segment_meets_cell() -> Callable[..., bool]:
    return _segment_meets_cell


@pytest.fixture
def exact_cells() -> Callable[[np.ndarray, bool], Set[Tuple[int, int]]]:
    return _exact_cells
