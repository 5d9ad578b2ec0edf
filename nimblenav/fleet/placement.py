"""Where robots can start on a map: clearance, the reachable region, and one placement function.

``num_robots:=N`` (no robots file) and the demo both place robots with :func:`place_robots`:
spread as far apart as the map allows (farthest-point sampling, deterministic for a seed) over
the largest connected region with room for the robot, so every robot can reach every other's
start. A robots file's poses are checked with :func:`check_poses` instead.
"""
from __future__ import annotations

from typing import List, Optional, Sequence

import numpy as np
from scipy import ndimage

from nimblenav.fleet.burger import BURGER
from nimblenav.fleet.robot import FleetError, Robot
from nimblenav.mapping.map_files import FREE, OccupancyMap

#: Room kept beyond the robot's radius, so the inflated costmap still leaves the start free.
DEFAULT_MARGIN = 0.15


class NoRoomError(FleetError):
    """The map has too little free space with clearance for the requested robots."""


def clearance_m(occ: OccupancyMap) -> np.ndarray:
    """Distance in metres from every free cell to the nearest non-free (occupied or unknown) cell."""
    return ndimage.distance_transform_edt(occ.data == FREE) * occ.resolution


def reachable_region(occ: OccupancyMap, min_clearance: float) -> np.ndarray:
    """The largest 8-connected region of cells with at least ``min_clearance`` metres of room."""
    ok = clearance_m(occ) >= min_clearance
    labels, count = ndimage.label(ok, structure=np.ones((3, 3)))
    if count == 0:
        raise NoRoomError(f"no free cell has {min_clearance:.2f} m of clearance: the map has no room "
                          "for a robot; give robot poses in a robots YAML, or use another map")
    sizes = ndimage.sum(ok, labels, index=np.arange(1, count + 1))
    return labels == (1 + int(np.argmax(sizes)))


def spread_cells(cells: np.ndarray, k: int, rng: np.random.Generator,
                 avoid: Optional[np.ndarray] = None) -> List[int]:
    """Indices of ``k`` of ``cells`` (M, 2) spread out greedily, each the farthest from those
    already chosen (and from ``avoid``; without it the first is drawn from ``rng``)."""
    if avoid is not None and len(avoid):
        dist = np.min(np.linalg.norm(cells[:, None, :] - avoid[None, :, :], axis=2), axis=1)
        chosen: List[int] = []
    else:
        first = int(rng.integers(len(cells)))
        chosen = [first]
        dist = np.linalg.norm(cells - cells[first], axis=1)
    while len(chosen) < k:
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(cells - cells[nxt], axis=1))
    return chosen


def region_cells(region: np.ndarray) -> np.ndarray:
    """(row, col) of a region's cells as floats, row-major: what :func:`spread_cells` samples."""
    rows, cols = np.nonzero(region)
    return np.stack([rows, cols], axis=1).astype(float)


def place_robots(occ: OccupancyMap, count: int, clearance: float = BURGER.radius + DEFAULT_MARGIN,
                 spacing: float = 0.6, seed: int = 0, rng: Optional[np.random.Generator] = None,
                 prefix: str = "turtle_") -> List[Robot]:
    """``count`` robots ``<prefix>0..`` facing +x, spread over the reachable region with
    ``clearance`` metres of room and at least ``spacing`` apart.

    ``rng`` (else one seeded with ``seed``) picks the first start; the demo passes its own so
    its goals are drawn from the same sequence.
    """
    if count < 1:
        raise FleetError(f"num_robots must be at least 1, got {count}")
    cells = region_cells(reachable_region(occ, clearance))
    chosen = spread_cells(cells, count, rng if rng is not None else np.random.default_rng(seed))
    # farthest-point sampling: the k-th pick is the farthest left, so the first that is too close
    # shows that no more than k-1 robots fit that far apart
    for k in range(1, count):
        gap = np.min(np.linalg.norm(cells[chosen[:k]] - cells[chosen[k]], axis=1)) * occ.resolution
        if gap < spacing:
            raise NoRoomError(f"only {k} of {count} robots fit on the map {spacing} m apart: "
                              "use fewer robots or a robots YAML")
    robots = []
    for i, index in enumerate(chosen):
        x, y = occ.cell_to_world(int(cells[index][0]), int(cells[index][1]))
        robots.append(Robot.at(f"{prefix}{i}", round(x, 3), round(y, 3), 0.0))
    return robots


def check_poses(occ: OccupancyMap, robots: Sequence[Robot]) -> None:
    """Raise if a robot starts off the map or on a cell that is not free."""
    for r in robots:
        if not occ.contains(r.x, r.y):
            raise FleetError(f"{r.name} starts at ({r.x}, {r.y}), outside the map")
        row, col = occ.world_to_cell(r.x, r.y)
        if occ.data[row, col] != FREE:
            raise FleetError(f"{r.name} starts at ({r.x}, {r.y}), on a cell that is not free")

