"""Shared fleet fixtures: a small walled room with a pillar."""
from __future__ import annotations

from typing import Callable

import numpy as np
import pytest

from nimblenav.mapping.map_files import OccupancyMap


def _walled_map(w: int = 80, h: int = 60, res: float = 0.05) -> OccupancyMap:
    """A room with a one-cell wall all round and a pillar in the middle (int8, 0 free, 100 wall)."""
    data = np.zeros((h, w), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[25:35, 35:45] = 100
    return OccupancyMap(data=data, resolution=res, origin=(-1.0, 0.5, 0.0))


@pytest.fixture
def walled_map() -> Callable[..., OccupancyMap]:
    """``walled_map(w, h, res)``: a room with a one-cell wall all round and a pillar in the middle."""
    return _walled_map
