"""The simulator's static world: which cells of an occupancy grid are walls.

Cells follow nav_msgs/OccupancyGrid: ``data[row, col]``, row 0 at the bottom (lowest y), cell
(row, col) covering ``origin + [col, col+1) x [row, row+1)`` times the resolution. The origin's
yaw is ignored, as costmap_2d's static layer ignores it.
"""
from __future__ import annotations

import math
from typing import Any, Sequence, Tuple

import numpy as np

#: Cells at or above this occupancy (percent) are walls. map_server's trinary maps only hold
#: 0, 100 and -1; scale-mode maps hold 1..99 too, and 65 matches map_saver's default ``--occ``.
DEFAULT_OCCUPIED_THRESHOLD = 65


class GridMap:
    """A boolean wall grid with a border of walls, ready for ray casting and collision checks.

    Args:
        data: int8 occupancy, shape (height, width), OccupancyGrid order (0 free, 100 occupied,
            -1 unknown).
        resolution: metres per cell.
        origin: (x, y) or (x, y, yaw) of cell (0, 0)'s outer corner; yaw is ignored.
        occupied_threshold: cells with occupancy >= this are walls.
        unknown_is_occupied: whether unknown (-1) cells are walls. True by default: a generated
            map sits in a grey canvas, and the robots must not drive off the known world.
        pad_m: metres of wall added around the grid, so that everything outside it is solid and
            a lidar beam's lookups never leave the array: it must exceed the lidar's range.
    """

    def __init__(self, data: np.ndarray, resolution: float, origin: Sequence[float] = (0.0, 0.0),
                 occupied_threshold: int = DEFAULT_OCCUPIED_THRESHOLD,
                 unknown_is_occupied: bool = True, pad_m: float = 4.0) -> None:
        data = np.asarray(data)
        if data.ndim != 2 or data.size == 0:
            raise ValueError(f"occupancy data must be a non-empty 2-D array, got shape {data.shape}")
        if not (np.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be a positive number of metres per cell, got {resolution}")
        if len(origin) < 2 or not np.all(np.isfinite(np.asarray(origin[:2], dtype=float))):
            raise ValueError(f"origin must be (x, y[, yaw]) with finite numbers, got {origin}")
        signed: np.ndarray = data.astype(np.int16)  # int8 data may also arrive as 0..255 (uint8 views)
        signed[signed > 127] -= 256
        walls = signed >= occupied_threshold
        if unknown_is_occupied:
            walls |= signed < 0
        self.height, self.width = walls.shape
        self.resolution = float(resolution)
        self.origin = (float(origin[0]), float(origin[1]))
        self.pad = int(math.ceil(pad_m / self.resolution)) + 2
        self.walls = walls
        self.padded = np.pad(walls, self.pad, mode="constant", constant_values=True)
        self.padded_flat = self.padded.ravel()

    @classmethod
    def from_occupancy_map(cls, occ: Any, **kwargs: Any) -> GridMap:
        """From an object with ``data``, ``resolution`` and ``origin`` (mapping.map_files.OccupancyMap)."""
        return cls(occ.data, occ.resolution, occ.origin, **kwargs)

    @property
    def size_m(self) -> Tuple[float, float]:
        """The grid's width and height in metres."""
        return self.width * self.resolution, self.height * self.resolution

    def is_wall(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether the points (x, y) in metres lie in a wall cell (outside the grid: yes)."""
        col = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(np.int64) + self.pad
        row = np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(np.int64) + self.pad
        np.clip(col, 0, self.width + 2 * self.pad - 1, out=col)
        np.clip(row, 0, self.height + 2 * self.pad - 1, out=row)
        return self.padded[row, col]

    def clearance(self, xy: np.ndarray, reach: float) -> np.ndarray:
        """Distance from each point to the nearest wall cell (as a square), capped near ``reach``.

        Vectorised over points: only a window of cells within ``reach`` of each point is examined,
        so the result is exact when it is below ``ceil(reach / resolution)`` cells and equal to that
        bound (>= ``reach``) otherwise.

        Args:
            xy: (N, 2) points in metres.
            reach: the largest distance of interest (e.g. the largest robot radius).
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        res = self.resolution
        half = int(np.ceil(reach / res))
        # Cell coordinates of each point, and the window of cells around its own cell.
        cx = (xy[:, 0] - self.origin[0]) / res
        cy = (xy[:, 1] - self.origin[1]) / res
        col0 = np.floor(cx).astype(np.int64)
        row0 = np.floor(cy).astype(np.int64)
        offs = np.arange(-half, half + 1)
        cols = col0[:, None] + offs[None, :]  # (N, K)
        rows = row0[:, None] + offs[None, :]
        # Distance (in cells) from the point to each cell's square along each axis.
        dx = np.maximum(np.maximum(cols - cx[:, None], cx[:, None] - (cols + 1)), 0.0)
        dy = np.maximum(np.maximum(rows - cy[:, None], cy[:, None] - (rows + 1)), 0.0)
        pc = np.clip(cols + self.pad, 0, self.width + 2 * self.pad - 1)
        pr = np.clip(rows + self.pad, 0, self.height + 2 * self.pad - 1)
        wall = self.padded[pr[:, :, None], pc[:, None, :]]  # (N, K rows, K cols)
        d2 = dy[:, :, None] ** 2 + dx[:, None, :] ** 2
        d2 = np.where(wall, d2, np.inf)
        nearest = np.sqrt(d2.reshape(len(xy), -1).min(axis=1)) * res
        return np.minimum(nearest, half * res)
