"""Small occupancy grids with known geometry, for tests and demos of the navigation stack.

The files under ``maps/test/`` are this module's output (``python -m nimblenav.scenes.grids
maps/test``); a unit test regenerates them and checks they are unchanged.
"""
from __future__ import annotations

import argparse
import os
from typing import Callable, Dict, List, Optional

import numpy as np

from nimblenav.mapping.map_files import FREE, OCCUPIED, UNKNOWN, write_map

RESOLUTION = 0.05


def room(width: int = 80, height: int = 60, wall: int = 2) -> np.ndarray:
    """An empty rectangular room (OccupancyGrid order), walls ``wall`` cells thick."""
    grid = np.full((height, width), OCCUPIED, dtype=np.int8)
    grid[wall:height - wall, wall:width - wall] = FREE
    return grid


def corridor(width: int = 120, height: int = 60, wall: int = 2, gap: int = 14) -> np.ndarray:
    """Two rooms joined by one door in a dividing wall: the only way across is the door.

    The door (``gap`` cells, 0.7 m at 0.05 m/cell) is at the top of the dividing wall, so a
    straight line between the rooms' centres is blocked and a plan must bend through it.
    """
    grid = room(width, height, wall)
    mid = width // 2
    grid[:, mid - wall // 2: mid + (wall + 1) // 2 + 1] = OCCUPIED
    top = height - wall
    grid[top - gap - 4: top - 4, mid - wall // 2: mid + (wall + 1) // 2 + 1] = FREE
    return grid


def with_unknown_border(grid: np.ndarray, border: int = 6) -> np.ndarray:
    """The grid framed by unknown cells, as a generated map sits in a grey canvas."""
    out = np.full((grid.shape[0] + 2 * border, grid.shape[1] + 2 * border), UNKNOWN, dtype=np.int8)
    out[border:-border, border:-border] = grid
    return out


MAPS: Dict[str, Callable[[], np.ndarray]] = {
    "room": lambda: with_unknown_border(room()),
    "corridor": lambda: with_unknown_border(corridor()),
}


def write_all(out_dir: str) -> List[str]:
    """Write every map of :data:`MAPS` into ``out_dir``; returns the YAML paths."""
    paths = []
    for name, make in MAPS.items():
        _, yaml_path = write_map(os.path.join(out_dir, name), make(), RESOLUTION, (0.0, 0.0, 0.0))
        paths.append(yaml_path)
    return paths


def main(argv: Optional[List[str]] = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", help="folder for <name>.pgm and <name>.yaml")
    for path in write_all(parser.parse_args(argv).out_dir):
        print(path)


if __name__ == "__main__":
    main()
