"""Vectorised 2-D lidar: every beam of every robot in a few numpy passes.

Against the grid, every crossing of a beam with the grid's x lines and y lines within range is
computed at once (all robots x beams x crossings in one array); the cell entered at each
crossing is tested, and the nearest crossing into a wall cell is the range. That is exact
(the Amanatides-Woo traversal's cells, without its per-step loop), so it neither quantises
ranges nor misses corners, as fixed-step sampling does. Against the other robots (discs),
beams are intersected analytically.

Ranges follow REP 117, as Gazebo's TurtleBot3 lidar does: +inf when nothing is within
``range_max``, -inf when the first return is closer than ``range_min``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from nimblenav.fleet.burger import BURGER
from nimblenav.sim.grid import GridMap

#: Grid-line crossings per axis tested for every beam before only the unfinished beams go on.
NEAR_CROSSINGS = 20


@dataclass(frozen=True)
class LidarConfig:
    """Beam pattern and mounting of the scanner; the defaults are the TurtleBot3 Burger's LDS-01.

    Angles are counter-clockwise from the scanner's x axis; 360 beams over [0, 2 pi) at 5 Hz,
    0.12-3.5 m; the scanner (``base_scan``) sits at x = -0.032 m from ``base_footprint``.
    """

    n_beams: int = BURGER.beams
    angle_min: float = 0.0
    angle_increment: float = 2.0 * math.pi / BURGER.beams
    range_min: float = BURGER.range_min
    range_max: float = BURGER.range_max
    offset_x: float = BURGER.scan_x
    offset_y: float = 0.0
    rate: float = 5.0

    def __post_init__(self) -> None:
        if self.n_beams < 1:
            raise ValueError(f"n_beams must be >= 1, got {self.n_beams}")
        if not 0 <= self.range_min < self.range_max:
            raise ValueError(f"need 0 <= range_min < range_max, got {self.range_min}, {self.range_max}")
        if not self.rate > 0:
            raise ValueError(f"scan rate must be positive, got {self.rate}")

    @property
    def angle_max(self) -> float:
        """Angle of the last beam (LaserScan.angle_max)."""
        return self.angle_min + (self.n_beams - 1) * self.angle_increment

    @property
    def angles(self) -> np.ndarray:
        """(n_beams,) beam angles in the scanner frame."""
        return self.angle_min + np.arange(self.n_beams) * self.angle_increment


def scanner_poses(poses: np.ndarray, config: LidarConfig) -> np.ndarray:
    """(N, 3) poses of the scanners, given (N, 3) base poses (x, y, yaw)."""
    poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    out = poses.copy()
    out[:, 0] += c * config.offset_x - s * config.offset_y
    out[:, 1] += s * config.offset_x + c * config.offset_y
    return out


def _crossings(o_int: np.ndarray, frac: np.ndarray, d: np.ndarray, o_other: np.ndarray,
               d_other: np.ndarray, k: np.ndarray, max_cells: float, wp: int, flat: np.ndarray,
               along_x: bool) -> Tuple[np.ndarray, np.ndarray]:
    """Distance (cells) to the first wall cell entered across the given grid lines of one axis.

    Returns that distance (inf if none) and the distance of the last crossing tested, up to
    which this axis is covered.

    Positive direction: the k-th line crossed is o+1+k and the cell entered is o+1+k; negative:
    line o-k, cell o-1-k. The other axis' cell is ``floor`` of the beam's coordinate there.
    Arrays are (R, B) per beam and (R, B, K) per crossing; float32 holds padded-cell
    coordinates of any sane map (< 2^24 cells) exactly enough. Indices are computed for
    crossings clamped to ``max_cells``, so they stay inside the padded grid (see :func:`cast`).
    """
    positive = d > 0
    inv = (1.0 / np.maximum(np.abs(d), 1e-9)).astype(np.float32)
    first = np.where(positive, 1.0 - frac, frac).astype(np.float32)
    t = np.add(first[:, :, None], k)
    t *= inv[:, :, None]
    tc = np.minimum(t, np.float32(max_cells))
    step = np.where(positive, 1.0, -1.0).astype(np.float32)
    own = o_int.astype(np.float32)[:, :, None] + step[:, :, None] * (k + 1)  # the cell entered
    other = tc * d_other.astype(np.float32)[:, :, None]
    other += o_other.astype(np.float32)[:, :, None]
    np.floor(other, out=other)
    if along_x:  # own is the column, other the row
        other *= wp
        other += own
    else:
        own *= wp
        other += own
    hit: np.ndarray = np.take(flat, other.astype(np.int32))
    return np.where(hit, t, np.float32(np.inf)).min(axis=-1), t[..., -1]


def _grid_ranges(grid: GridMap, ox: np.ndarray, oy: np.ndarray, dx: np.ndarray, dy: np.ndarray,
                 max_cells: float) -> np.ndarray:
    """Distance in cells to the first wall along each beam, inf if none within ``max_cells``.

    ``ox``/``oy`` are (R, 1) origins in padded-cell coordinates, ``dx``/``dy`` (R, B) unit
    directions. Exact: every cell a beam enters is entered across an x or a y grid line, and
    every such crossing within range is tested (about 2 x range/resolution per beam).
    """
    hp, wp = grid.padded.shape
    # A scanner outside the grid is inside the solid border: hold it just outside the grid so
    # every index stays in the padded array; it reads 0 (in a wall) either way.
    ox = np.clip(ox, grid.pad - 1, wp - grid.pad + 1 - 1e-6)
    oy = np.clip(oy, grid.pad - 1, hp - grid.pad + 1 - 1e-6)
    ix0, iy0 = np.floor(ox), np.floor(oy)
    fx, fy = ox - ix0, oy - iy0
    k = np.arange(int(math.ceil(max_cells)) + 1, dtype=np.float32)
    flat = grid.padded_flat
    beams = [np.broadcast_to(a, dx.shape) for a in (ix0, iy0, fx, fy, ox, oy, dx, dy)]

    def both_axes(arrays: List[np.ndarray], ks: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        ix, iy, fxs, fys, oxs, oys, dxs, dys = arrays
        tx, cx = _crossings(ix, fxs, dxs, oys, dys, ks, max_cells, wp, flat, along_x=True)
        ty, cy = _crossings(iy, fys, dys, oxs, dxs, ks, max_cells, wp, flat, along_x=False)
        return np.minimum(tx, ty), np.minimum(cx, cy)

    # Most beams end within a few cells: test the first crossings of every beam, then go on
    # only with the beams whose nearest hit (if any) lies beyond what both axes have covered.
    near = min(len(k), NEAR_CROSSINGS)
    hit, covered = both_axes(beams, k[:near])
    todo = ~(hit <= covered)
    if near < len(k) and todo.any():
        far, _ = both_axes([a[todo][:, None] for a in beams], k[near:])
        hit[todo] = np.minimum(hit[todo], far[:, 0])
    inside = grid.padded[iy0.astype(np.int64), ix0.astype(np.int64)]  # (R, 1): origin in a wall
    return np.where(inside, 0.0, hit)


def _disc_ranges(ox: np.ndarray, oy: np.ndarray, dx: np.ndarray, dy: np.ndarray, centres: np.ndarray,
                 radii: np.ndarray, own: Optional[np.ndarray]) -> np.ndarray:
    """Distance in metres to the nearest disc along each beam (inf if none); own disc skipped.

    ``ox``/``oy`` (R, 1) origins in metres, ``dx``/``dy`` (R, B), ``centres`` (M, 2),
    ``radii`` (M,), ``own`` (R,) index of each scanner's own disc (or -1).
    """
    rx = centres[None, :, 0] - ox  # (R, M)
    ry = centres[None, :, 1] - oy
    cc = rx * rx + ry * ry - radii[None, :] ** 2  # < 0: the scanner is inside that disc
    b = dx[:, :, None] * rx[:, None, :] + dy[:, :, None] * ry[:, None, :]  # (R, B, M)
    disc = b * b - cc[:, None, :]
    with np.errstate(invalid="ignore"):
        t = b - np.sqrt(disc)
    inside = np.broadcast_to(cc[:, None, :] < 0, t.shape)
    t = np.where(inside, 0.0, t)
    valid = inside | ((disc >= 0) & (t >= 0))
    if own is not None:
        mask = np.arange(len(radii))[None, :] == own[:, None]  # (R, M)
        valid &= ~mask[:, None, :]
    t = np.where(valid, t, np.inf)
    return t.min(axis=-1) if t.shape[-1] else np.full(dx.shape, np.inf)


def cast(grid: GridMap, poses: np.ndarray, config: Optional[LidarConfig] = None,
         disc_centres: Optional[np.ndarray] = None, disc_radii: Optional[np.ndarray] = None,
         own_disc: Optional[np.ndarray] = None, chunk: int = 2) -> np.ndarray:
    """Scan ranges (N, n_beams) float32 for robots at ``poses`` (N, 3) base poses in metres.

    Args:
        grid: the walls.
        poses: (N, 3) base_footprint poses (x, y, yaw); the scanner offset is applied here.
        config: beam pattern, limits and mounting (default: the LDS-01).
        disc_centres, disc_radii: (M, 2) and (M,) robots' discs the beams may hit.
        own_disc: (N,) index into the discs of each scanning robot's own disc (-1 for none), so
            that a robot does not see itself.
        chunk: robots per vectorised batch; small batches stay in cache (2 was fastest here).

    Returns:
        Ranges from the scanner, with +inf (no return within range_max) and -inf (closer than
        range_min) as REP 117 says.
    """
    config = config if config is not None else LidarConfig()
    res = grid.resolution
    if grid.pad < math.ceil(config.range_max / res) + 3:
        raise ValueError(f"GridMap's wall border ({grid.pad} cells = {grid.pad * res:.2f} m) must exceed "
                         f"range_max ({config.range_max} m) by 3 cells: build it with a larger pad_m")
    scan = scanner_poses(poses, config)
    n = len(scan)
    out = np.empty((n, config.n_beams), dtype=np.float32)
    angles = config.angles
    has_discs = disc_centres is not None and disc_radii is not None and len(disc_radii) > 0
    if has_discs:
        centres = np.asarray(disc_centres, dtype=np.float64).reshape(-1, 2)
        radii = np.asarray(disc_radii, dtype=np.float64).reshape(-1)
        own = None if own_disc is None else np.asarray(own_disc).reshape(-1)
    for start in range(0, n, chunk):
        sl = slice(start, min(n, start + chunk))
        theta = scan[sl, 2:3] + angles[None, :]
        dx, dy = np.cos(theta), np.sin(theta)
        ox = (scan[sl, 0:1] - grid.origin[0]) / res + grid.pad
        oy = (scan[sl, 1:2] - grid.origin[1]) / res + grid.pad
        ranges = _grid_ranges(grid, ox, oy, dx, dy, config.range_max / res) * res
        if has_discs:
            ranges = np.minimum(ranges, _disc_ranges(scan[sl, 0:1], scan[sl, 1:2], dx, dy, centres, radii,
                                                     None if own is None else own[sl]))
        ranges = np.where(ranges > config.range_max, np.inf, ranges)
        ranges = np.where(ranges < config.range_min, -np.inf, ranges)
        out[sl] = ranges
    return out
