"""Shared checks for the controller tests that drive the Burger in a kinematic loop."""
from __future__ import annotations

import math
from typing import Callable, Sequence, Tuple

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
