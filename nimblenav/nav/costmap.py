"""costmap_2d in numpy: static layer, obstacle layer from scans, inflation, rolling window (ROS-free).

Cost values and formulas are those of costmap_2d (Noetic):

* ``FREE_SPACE`` 0, ``INSCRIBED_INFLATED_OBSTACLE`` 253, ``LETHAL_OBSTACLE`` 254, ``NO_INFORMATION`` 255.
* Static layer (``StaticLayer::interpretValue``): the map value equal to ``unknown_cost_value`` is
  255 if ``track_unknown_space`` else 0; a value ``>= lethal_cost_threshold`` is 254; otherwise 0
  (trinary) or ``value / lethal_cost_threshold * 254``.
* Inflation (``InflationLayer::computeCost``), seeded from lethal cells only, out to
  ``ceil(inflation_radius / resolution)`` cells: 254 at distance 0, 253 within the inscribed radius,
  else ``floor(252 * exp(-cost_scaling_factor * (d - inscribed)))``; merged with
  ``max(old, new)`` except that an unknown (255) cell only takes inscribed-or-worse costs (or any
  non-zero cost with ``inflate_unknown``).
* Layers combine as the master grid does: static overwrites, the obstacle layer is max-merged.

The distance transform is OpenCV's exact Euclidean one (``DIST_MASK_PRECISE``), so distances are
between cell centres like costmap_2d's cached cost table. Updates recompute only the region that
can have changed (the sensor window padded by the inflation radius), which keeps large maps cheap.

Issue 18 (16 robots on 2 cores), both exact (identical costs, tested against a reference):

* Raytracing runs ``_ray_cells_kernel`` when :mod:`nimblenav.compiled` is enabled: the numpy
  path's cells (``ray_cells``; order and duplicates included) from the same float operations.
* Skipping unchanged cells (``skip_unchanged``, on by default): an update's region is compared
  with the base (static + obstacles) its costs were last inflated from, and only the cells
  within the inflation reach of a change are re-inflated, or none; the rolling window moves its
  costs with it (see ``_reset_bookkeeping`` for the invariant, ``_shift_bookkeeping`` for the
  window). ``update_full`` and ``update_region`` still recompute every cell they cover.

One robot of bench/fleet.py's room (the move_base stand-in's global 200 x 120 and local 60 x 60
costmaps, a 360-beam scan at 5 Hz, updates at 10 Hz; medians, shared 2-core AMD EPYC): global
update about 0.68 ms a cycle against 1.27 ms before, local 0.53 ms against 1.01 ms; ``ray_cells``
alone 0.23 ms against 1.2 ms (global), 0.13 ms against 0.85 ms (local).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np

from nimblenav.compiled import enabled, jit, register_warm_up
from nimblenav.nav import footprint as fpk
from nimblenav.nav.cost_values import FREE_SPACE, INSCRIBED_INFLATED_OBSTACLE, LETHAL_OBSTACLE, NO_INFORMATION
from nimblenav.nav.geometry import Pose2D, transform_points
from nimblenav.nav.params import CostmapParams


def static_layer_costs(data: np.ndarray, track_unknown_space: bool = True, unknown_cost_value: int = -1,
                       lethal_cost_threshold: int = 100, trinary_costmap: bool = True) -> np.ndarray:
    """Costs of an OccupancyGrid's data (int8 or int, row 0 = bottom) as the static layer reads them."""
    values = np.asarray(data).astype(np.int64) & 0xFF  # the C++ reads each cell as unsigned char
    unknown = np.uint8(unknown_cost_value & 0xFF)
    lethal = lethal_cost_threshold
    if trinary_costmap:
        out = np.where(values >= lethal, LETHAL_OBSTACLE, FREE_SPACE).astype(np.uint8)
    else:
        scaled = np.floor(values / float(lethal) * LETHAL_OBSTACLE)
        out = np.where(values >= lethal, LETHAL_OBSTACLE, scaled).astype(np.uint8)
    out[values == unknown] = NO_INFORMATION if track_unknown_space else FREE_SPACE
    return out


def inflation_cost(distance_m: np.ndarray, inscribed_radius: float, cost_scaling_factor: float) -> np.ndarray:
    """``InflationLayer::computeCost`` for distances in metres (no radius cut-off applied here)."""
    d = np.asarray(distance_m, dtype=float)
    decay = np.floor(252.0 * np.exp(-cost_scaling_factor * (d - inscribed_radius)))
    cost = np.where(d <= inscribed_radius, INSCRIBED_INFLATED_OBSTACLE, decay)
    cost = np.where(d == 0, LETHAL_OBSTACLE, cost)
    return np.clip(cost, 0, LETHAL_OBSTACLE).astype(np.uint8)


@lru_cache(maxsize=16)
def _inflation_table(resolution: float, inscribed_radius: float, inflation_radius: float,
                     cost_scaling_factor: float) -> np.ndarray:
    """Inflation cost by squared cell distance k = dx^2 + dy^2, zero beyond the cell radius.

    costmap_2d caches the same table (InflationLayer::cached_costs_); the last entry is the
    "farther than the radius" cost (0), which every larger k is clipped to.
    """
    cell_radius = max(0, int(math.ceil(inflation_radius / resolution)))
    k = np.arange(cell_radius * cell_radius + 2, dtype=float)
    table = inflation_cost(np.sqrt(k) * resolution, inscribed_radius, cost_scaling_factor)
    table[k > cell_radius * cell_radius] = FREE_SPACE
    table.setflags(write=False)
    return table


def inflate(base: np.ndarray, resolution: float, inscribed_radius: float, inflation_radius: float,
            cost_scaling_factor: float, inflate_unknown: bool = False) -> np.ndarray:
    """Inflate the lethal cells of ``base`` (uint8 costs) exactly as costmap_2d's inflation layer."""
    base = np.asarray(base, dtype=np.uint8)
    lethal = base == LETHAL_OBSTACLE
    if not lethal.any():
        return base.copy()
    # distance in cells from each cell centre to the nearest lethal cell centre; the precise
    # transform's distances are square roots of whole numbers, so k = rint(d^2) indexes the table
    dist = cv2.distanceTransform((~lethal).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    table = _inflation_table(float(resolution), float(inscribed_radius), float(inflation_radius),
                             float(cost_scaling_factor))
    far = len(table) - 1
    np.minimum(dist, math.sqrt(far), out=dist)  # beyond the radius: all one entry (and no overflow)
    k = np.rint(dist * dist).astype(np.intp)
    cost: np.ndarray = table.take(k)
    unknown = base == NO_INFORMATION
    out = np.maximum(base, cost)
    if unknown.any():
        take = cost > FREE_SPACE if inflate_unknown else cost >= INSCRIBED_INFLATED_OBSTACLE
        out[unknown] = np.where(take[unknown], cost[unknown], NO_INFORMATION)
    return out


_OCC_LUT = np.zeros(256, dtype=np.int8)
_OCC_LUT[1:253] = 1 + (97 * (np.arange(1, 253) - 1)) // 251
_OCC_LUT[INSCRIBED_INFLATED_OBSTACLE] = 99
_OCC_LUT[LETHAL_OBSTACLE] = 100
_OCC_LUT[NO_INFORMATION] = -1


def to_occupancy(costs: np.ndarray) -> np.ndarray:
    """Costmap2DPublisher's translation table: costs 0-255 to OccupancyGrid values (-1, 0-100)."""
    return _OCC_LUT[np.asarray(costs, dtype=np.uint8)]


@dataclass
class Observation:
    """One scan in the costmap's global frame: sensor origin and the end points of valid beams."""

    origin: Tuple[float, float]
    points: np.ndarray  # (N, 2)
    stamp: float
    marking: bool = True
    clearing: bool = True
    obstacle_range: float = 2.5
    raytrace_range: float = 3.0


def scan_to_points(ranges: Sequence[float], angle_min: float, angle_increment: float, range_min: float,
                   range_max: float, sensor_pose: Pose2D, inf_is_valid: bool = False) -> Tuple[np.ndarray, np.ndarray]:
    """Project a LaserScan into the parent frame of ``sensor_pose`` as laser_geometry does.

    Returns ``(points, lengths)`` for beams with ``range_min <= r < range_max`` (others are dropped,
    like projectLaser); with ``inf_is_valid`` an infinite reading becomes a point at range_max,
    used for clearing only.
    """
    r = np.asarray(ranges, dtype=float)
    angles = angle_min + angle_increment * np.arange(len(r))
    if inf_is_valid:
        r = np.where(np.isposinf(r), range_max - 1e-3, r)
    keep = np.isfinite(r) & (r >= range_min) & (r < range_max)
    r, angles = r[keep], angles[keep]
    local = np.column_stack((r * np.cos(angles), r * np.sin(angles)))
    return transform_points(sensor_pose, local), r


# ---------------------------------------------------------------------- raytracing
def ray_cells(points: np.ndarray, origin: Sequence[float], raytrace_range: float, grid_origin: Sequence[float],
              resolution: float, width: int, height: int) -> np.ndarray:
    """Flat indices (row-major, ``my * width + mx``) of the cells the beams from ``origin`` clear.

    Each beam is sampled every half cell from the origin (t = 0, step, 2 step, ...) while
    ``t < min(length, raytrace_range) - resolution / 2``, so the hit cell itself is never
    cleared; samples off the ``width`` x ``height`` grid at ``grid_origin`` are dropped. Beam by
    beam, sample by sample, duplicates included. Compiled: ``_ray_cells_kernel``, the same array
    (the same float operations in the same order); else ``_ray_cells_numpy``.
    """
    pts = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 2))
    if enabled():
        return _ray_cells_kernel(pts, float(origin[0]), float(origin[1]), float(raytrace_range),
                                 float(grid_origin[0]), float(grid_origin[1]), float(resolution), int(width),
                                 int(height))
    return _ray_cells_numpy(pts, origin, raytrace_range, grid_origin, resolution, width, height)


def _ray_cells_numpy(pts: np.ndarray, origin: Sequence[float], raytrace_range: float, grid_origin: Sequence[float],
                     resolution: float, width: int, height: int) -> np.ndarray:
    """``ray_cells`` in numpy: only the samples that exist are generated (a per-beam count and
    np.repeat), not a beams x longest-beam grid with a mask: this runs for every scan in both costmaps."""
    if len(pts) == 0:
        return np.zeros(0, np.intp)
    ox, oy = origin
    vec = pts - (ox, oy)
    length = np.hypot(vec[:, 0], vec[:, 1])
    stop = np.minimum(length, raytrace_range) - resolution * 0.5
    step = resolution * 0.5
    # samples j * step < stop: count = ceil(stop / step), corrected by one where rounding put
    # the boundary sample on the wrong side of the strict comparison
    count = np.ceil(np.maximum(stop, 0.0) / step).astype(np.int64)
    count += (count * step < stop).astype(np.int64)
    count -= ((count > 0) & ((count - 1) * step >= stop)).astype(np.int64)
    total = int(count.sum())
    if total == 0:
        return np.zeros(0, np.intp)
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = np.where(length[:, None] > 0, vec / length[:, None], 0.0)
    beam = np.repeat(np.arange(len(pts)), count)
    first = np.cumsum(count) - count
    t = (np.arange(total) - first[beam]) * step
    mx = np.floor((ox + unit[beam, 0] * t - grid_origin[0]) / resolution).astype(np.int64)
    my = np.floor((oy + unit[beam, 1] * t - grid_origin[1]) / resolution).astype(np.int64)
    inside = (mx >= 0) & (mx < width) & (my >= 0) & (my < height)
    return my[inside] * width + mx[inside]


@jit
def _beam_samples(length: float, raytrace_range: float, resolution: float) -> int:  # pragma: no cover - compiled
    """How many half-cell samples a beam of ``length`` has: ``_ray_cells_numpy``'s count, scalar by scalar."""
    stop = min(length, raytrace_range) - resolution * 0.5
    if math.isnan(stop):  # a NaN end point: no samples (the numpy path rejects it)
        return 0
    step = resolution * 0.5
    count = int(math.ceil(max(stop, 0.0) / step))
    if count * step < stop:
        count += 1
    if count > 0 and (count - 1) * step >= stop:
        count -= 1
    return count


@jit
def _ray_cells_kernel(pts: np.ndarray, ox: float, oy: float, raytrace_range: float, gx: float, gy: float,
                      resolution: float, width: int, height: int) -> np.ndarray:  # pragma: no cover - compiled
    """The compiled ``ray_cells``: two passes, the sample counts (for one allocation), then the cells.

    Each value is computed as the numpy path computes it, operation by operation (``hypot`` is
    libm's in both), so the floors and strict comparisons fall the same way. A beam's samples on
    the grid are consecutive: each coordinate is a monotone function of t (every rounded
    operation is monotone), so each bound holds on a prefix or a suffix of the samples and all
    four on an interval. The beam is left at its first sample past that interval.
    """
    n = pts.shape[0]
    counts = np.empty(n, np.int64)
    total = 0
    for b in range(n):
        counts[b] = _beam_samples(math.hypot(pts[b, 0] - ox, pts[b, 1] - oy), raytrace_range, resolution)
        total += counts[b]
    out = np.empty(total, np.int64)
    step = resolution * 0.5
    k = 0
    for b in range(n):
        vx, vy = pts[b, 0] - ox, pts[b, 1] - oy
        length = math.hypot(vx, vy)
        ux, uy = (vx / length, vy / length) if length > 0 else (0.0, 0.0)
        entered = False
        for j in range(counts[b]):
            t = j * step
            fx = (ox + ux * t - gx) / resolution
            fy = (oy + uy * t - gy) / resolution
            # 0 <= floor(f) < n is 0 <= f < n; tested on the float, a NaN or huge value is dropped
            # before any int conversion (numpy's casts make them INT64_MIN, dropped as well)
            if fx >= 0.0 and fx < width and fy >= 0.0 and fy < height:
                out[k] = int(math.floor(fy)) * width + int(math.floor(fx))
                k += 1
                entered = True
            elif entered:
                break
    return out[:k]


def _warm_up_ray_cells() -> None:
    """Compile (or load) ``ray_cells``' kernel on the argument types the costmap passes."""
    ray_cells(np.array([[0.3, 0.1], [0.0, 0.0]]), (0.0, 0.0), 3.5, (-0.5, -0.5), 0.05, 20, 20)


register_warm_up("costmap.ray_cells", _warm_up_ray_cells)


def _assign(grid: np.ndarray, cells: np.ndarray, value: int) -> None:
    """``np.put(grid, cells, value)``: the same cells set (an index off the grid raises alike), by
    fancy assignment on the flat view where there is one, about twice as fast as np.put."""
    if grid.flags.c_contiguous:
        grid.reshape(-1)[cells] = value
    else:
        np.put(grid, cells, value)


# ---------------------------------------------------------------------- cell boxes
Box = Tuple[int, int, int, int]  # (r0, r1, c0, c1): rows r0..r1-1, columns c0..c1-1


def shifted(a: np.ndarray, dx: int, dy: int, fill: object) -> np.ndarray:
    """``a`` moved with a window whose origin moved by (dx, dy) cells: cell (r, c) of the result
    is ``a[r + dy, c + dx]``, ``fill`` where that lies off ``a``."""
    out = np.full_like(a, fill)
    h, w = a.shape
    nr, nc = h - abs(dy), w - abs(dx)
    if nr > 0 and nc > 0:
        src_r0, src_c0 = max(0, dy), max(0, dx)
        dst_r0, dst_c0 = max(0, -dy), max(0, -dx)
        out[dst_r0:dst_r0 + nr, dst_c0:dst_c0 + nc] = a[src_r0:src_r0 + nr, src_c0:src_c0 + nc]
    return out


def _grown(box: Box, cells: int, height: int, width: int) -> Box:
    """``box`` grown by ``cells`` on every side, clipped to a ``height`` x ``width`` grid."""
    r0, r1, c0, c1 = box
    return max(0, r0 - cells), min(height, r1 + cells), max(0, c0 - cells), min(width, c1 + cells)


def _clamped(box: Box, height: int, width: int) -> Box:
    """The box of the cells of ``box`` (which may lie off the grid) each moved to the nearest grid cell.

    No grid cell is farther from a moved cell than from the original, so every grid cell within
    some reach of the original cells lies within that reach of the clamped box.
    """
    r0, r1, c0, c1 = box
    rr0, cc0 = min(max(r0, 0), height - 1), min(max(c0, 0), width - 1)
    rr1, cc1 = min(max(r1 - 1, 0), height - 1) + 1, min(max(c1 - 1, 0), width - 1) + 1
    return rr0, rr1, cc0, cc1


def bounding_box(mask: np.ndarray, r0: int = 0, c0: int = 0) -> Optional[Box]:
    """The bounding box of the True cells of ``mask`` (its cell (0, 0) at grid cell (r0, c0)); None if none.

    One box, not one per cluster: the inflation window around a box reaches ``_reach`` cells out
    on every side, so windows around nearby clusters overlap and one window costs about as much.
    """
    rows = np.flatnonzero(mask.any(axis=1))
    if len(rows) == 0:
        return None
    cols = np.flatnonzero(mask[rows[0]:rows[-1] + 1].any(axis=0))
    return r0 + int(rows[0]), r0 + int(rows[-1]) + 1, c0 + int(cols[0]), c0 + int(cols[-1]) + 1


class Costmap:
    """A layered costmap: ``static`` + ``obstacles`` -> ``costs`` (inflated master grid).

    Arrays are indexed ``[row, col]`` = ``[my, mx]`` with row 0 at ``origin_y`` (the bottom), like
    an OccupancyGrid's data reshaped to (height, width).
    """

    def __init__(self, params: CostmapParams, skip_unchanged: bool = True) -> None:
        self.params = params
        #: Re-inflate only around cells whose combined base changed (issue 18); False: every update
        #: recomputes its whole region, as before (the reference the tests compare against).
        self.skip_unchanged = skip_unchanged
        self.resolution = params.resolution
        self.origin = (params.origin_x, params.origin_y)
        w = max(1, int(round(params.width / params.resolution)))
        h = max(1, int(round(params.height / params.resolution)))
        self.inscribed_radius, self.circumscribed_radius = params.inscribed_radius, params.circumscribed_radius
        self._alloc(w, h)
        self.static: Optional[np.ndarray] = None
        self.static_origin = (0.0, 0.0)
        self.static_resolution = params.resolution
        self.observations: list = []
        self.footprint = np.asarray(params.padded_footprint, dtype=float)
        self.last_update_robot: Optional[Pose2D] = None
        self._cell_cache: Dict[str, Tuple[Observation, tuple, np.ndarray]] = {}
        self._bounds_cache: Optional[Tuple[Observation, Tuple[float, float, float, float]]] = None

    # ------------------------------------------------------------------ geometry
    def _alloc(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        default = NO_INFORMATION if self.params.obstacle_track_unknown_space else FREE_SPACE
        self.obstacles = np.full((height, width), default, dtype=np.uint8)
        # cells inside some past update's bounds: only there does the obstacle layer's max-merge
        # apply (and turn unknown static cells into the obstacle layer's free value)
        self.touched = np.zeros((height, width), dtype=bool)
        self.costs = np.full((height, width), default, dtype=np.uint8)
        self._version = getattr(self, "_version", 0) + 1
        self._reset_bookkeeping()

    def _reset_bookkeeping(self) -> None:
        """Forget what ``costs`` were computed from: every cell stale, so the next refresh recomputes it.

        ``_basis``: per cell, the combined base (static + obstacles) that ``costs`` were last
        inflated from. ``_stale``: cells whose cost may differ from the inflation of ``_basis``
        (never computed, or a neighbour's base changed while the cell lay outside the region then
        recomputed). Invariant, wherever ``_stale`` is False: ``costs`` equals the inflation of
        ``_basis`` over the whole grid, so where the base still equals ``_basis`` within the
        inflation reach of a cell, recomputing that cell cannot change its cost.
        """
        shape = self.costs.shape
        self._basis = np.full(shape, FREE_SPACE, dtype=np.uint8)
        self._stale = np.ones(shape, dtype=bool)
        self._basis_costs = self.costs  # the costs array the bookkeeping describes
        self._basis_key = self._inflation_key()

    @property
    def size_m(self) -> Tuple[float, float]:
        return self.width * self.resolution, self.height * self.resolution

    def world_to_map(self, x: float, y: float) -> Optional[Tuple[int, int]]:
        """Cell ``(mx, my)`` holding world point ``(x, y)``, or None when it is off the grid."""
        mx = int(math.floor((x - self.origin[0]) / self.resolution))
        my = int(math.floor((y - self.origin[1]) / self.resolution))
        if 0 <= mx < self.width and 0 <= my < self.height:
            return mx, my
        return None

    def map_to_world(self, mx: float, my: float) -> Tuple[float, float]:
        """World coordinates of the centre of cell ``(mx, my)``."""
        return (self.origin[0] + (mx + 0.5) * self.resolution, self.origin[1] + (my + 0.5) * self.resolution)

    def world_to_cells(self, xy: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised world_to_map: ``(mx, my, inside)`` for an (N, 2) array."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        mx = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        my = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        inside = (mx >= 0) & (mx < self.width) & (my >= 0) & (my < self.height)
        return mx, my, inside

    def cost_at(self, x: float, y: float) -> int:
        """Master cost at a world point; off the grid reads as NO_INFORMATION."""
        cell = self.world_to_map(x, y)
        return NO_INFORMATION if cell is None else int(self.costs[cell[1], cell[0]])

    # ------------------------------------------------------------------ layers
    def set_static_map(self, data: np.ndarray, width: int, height: int, resolution: float,
                       origin: Tuple[float, float]) -> bool:
        """Load an OccupancyGrid (row-major data) into the static layer, replacing any earlier map.

        A non-rolling costmap takes the map's size, resolution and origin (StaticLayer::incomingMap
        -> resizeMap); a rolling one samples the map into its own window. As in incomingMap, the
        master grid (and with it the obstacle layer's marks) is reallocated only when the size,
        resolution or origin differ; a new map of the same geometry just overwrites the static
        layer. Returns True when the master grid was resized.
        """
        grid = np.asarray(data).reshape(height, width)
        if resolution <= 0:
            raise ValueError(f"map resolution must be > 0, got {resolution}")
        p = self.params
        self.static = static_layer_costs(grid, p.track_unknown_space, p.unknown_cost_value,
                                         p.lethal_cost_threshold, p.trinary_costmap)
        self.static_origin = (float(origin[0]), float(origin[1]))
        self.static_resolution = float(resolution)
        resized = False
        if not p.rolling_window and ((self.width, self.height, self.resolution, self.origin)
                                     != (width, height, self.static_resolution, self.static_origin)):
            self.resolution = self.static_resolution
            self.origin = self.static_origin
            self._alloc(width, height)
            resized = True
        self.update_full()
        return resized

    def _static_window(self, r0: int, r1: int, c0: int, c1: int) -> Optional[np.ndarray]:
        """Static costs for master cells [r0:r1, c0:c1] (NO_INFORMATION outside the map)."""
        if self.static is None:
            return None
        if not self.params.rolling_window:
            return self.static[r0:r1, c0:c1]
        ys = self.origin[1] + (np.arange(r0, r1) + 0.5) * self.resolution
        xs = self.origin[0] + (np.arange(c0, c1) + 0.5) * self.resolution
        rows = np.floor((ys - self.static_origin[1]) / self.static_resolution).astype(np.int64)
        cols = np.floor((xs - self.static_origin[0]) / self.static_resolution).astype(np.int64)
        sh, sw = self.static.shape
        out = np.full((len(rows), len(cols)), NO_INFORMATION, dtype=np.uint8)
        rv, cv = (rows >= 0) & (rows < sh), (cols >= 0) & (cols < sw)
        out[np.ix_(rv, cv)] = self.static[np.ix_(rows[rv], cols[cv])]
        return out

    def add_observation(self, obs: Observation) -> None:
        """Queue a scan for the next update (observation_persistence 0: only the latest is kept)."""
        self.observations = [obs]

    def update_origin(self, robot_x: float, robot_y: float) -> None:
        """Re-centre a rolling window on the robot, keeping obstacle marks that stay inside."""
        w_m, h_m = self.size_m
        new_x, new_y = robot_x - w_m / 2.0, robot_y - h_m / 2.0
        dx = int(math.floor((new_x - self.origin[0]) / self.resolution))
        dy = int(math.floor((new_y - self.origin[1]) / self.resolution))
        if dx == 0 and dy == 0:
            return
        default = NO_INFORMATION if self.params.obstacle_track_unknown_space else FREE_SPACE
        self.obstacles = shifted(self.obstacles, dx, dy, default)
        self.touched = shifted(self.touched, dx, dy, False)
        if self.skip_unchanged:
            self._shift_bookkeeping(dx, dy)
        self.origin = (self.origin[0] + dx * self.resolution, self.origin[1] + dy * self.resolution)

    def _shift_bookkeeping(self, dx: int, dy: int) -> None:
        """Move ``costs``, ``_basis`` and ``_stale`` with the window, keeping their invariant.

        A cell that stays keeps its cost: it was computed with the cells that now enter lying off
        the grid, which inflation reads as not lethal, so entering cells get a FREE_SPACE basis
        (and are stale themselves). A lethal cell that leaves changes the cost of the cells within
        the inflation reach of it: they are marked stale.
        """
        self._check_bookkeeping()
        h, w = self.costs.shape
        reach = self._reach()
        gone = self._leaving_lethal(dx, dy) if reach else []
        self.costs[:] = shifted(self.costs, dx, dy, NO_INFORMATION)  # in place: callers may hold the array
        self._basis = shifted(self._basis, dx, dy, FREE_SPACE)
        self._stale = shifted(self._stale, dx, dy, True)
        self._version += 1
        for r0, r1, c0, c1 in gone:  # in the new grid's coordinates, off it: clamped onto it
            g0, g1, g2, g3 = _grown(_clamped((r0 - dy, r1 - dy, c0 - dx, c1 - dx), h, w), reach, h, w)
            self._stale[g0:g1, g2:g3] = True

    def _leaving_lethal(self, dx: int, dy: int) -> List[Box]:
        """Boxes (in the grid before the shift) around the lethal ``_basis`` cells that a shift
        by (dx, dy) cells moves off the grid: one for the leaving columns, one for the leaving rows."""
        h, w = self._basis.shape
        strips = []
        if dx:
            strips.append((0, h, 0, min(dx, w)) if dx > 0 else (0, h, max(0, w + dx), w))
        if dy:
            strips.append((0, min(dy, h), 0, w) if dy > 0 else (max(0, h + dy), h, 0, w))
        boxes = [bounding_box(self._basis[r0:r1, c0:c1] == LETHAL_OBSTACLE, r0, c0) for r0, r1, c0, c1 in strips]
        return [box for box in boxes if box is not None]

    def _cells(self, obs: Observation, kind: str) -> np.ndarray:
        """Flat indices of the cells ``obs`` clears (``kind`` "clear") or marks ("mark") in this grid.

        costmap_2d re-applies the latest observation every update until a new one arrives (the
        scan comes at 5 Hz, updates at 10 Hz), so the cells are kept for as long as the same
        Observation object is applied to an unmoved grid of the same size.
        """
        key = (kind, self.origin, self.width, self.height)
        cached = self._cell_cache.get(kind)
        if cached is not None and cached[0] is obs and cached[1] == key:
            return cached[2]
        cells = self._ray_cells(obs) if kind == "clear" else self._mark_cells(obs)
        self._cell_cache[kind] = (obs, key, cells)  # holds obs, so its identity stays unique
        return cells

    def _raytrace(self, obs: Observation) -> None:
        """Clear cells from the sensor origin to each end point (exclusive), up to raytrace_range."""
        _assign(self.obstacles, self._cells(obs, "clear"), FREE_SPACE)

    def _ray_cells(self, obs: Observation) -> np.ndarray:
        """The cells ``_raytrace`` clears, as flat indices (``ray_cells`` on this grid)."""
        return ray_cells(obs.points, obs.origin, obs.raytrace_range, self.origin, self.resolution,
                         self.width, self.height)

    def _mark(self, obs: Observation) -> None:
        """Mark the end points closer than obstacle_range as lethal."""
        _assign(self.obstacles, self._cells(obs, "mark"), LETHAL_OBSTACLE)

    def _mark_cells(self, obs: Observation) -> np.ndarray:
        pts = np.asarray(obs.points, dtype=float).reshape(-1, 2)
        if len(pts) == 0:
            return np.zeros(0, np.intp)
        d = np.hypot(pts[:, 0] - obs.origin[0], pts[:, 1] - obs.origin[1])
        mx, my, inside = self.world_to_cells(pts[d < obs.obstacle_range])
        return my[inside] * self.width + mx[inside]

    def _clear_footprint(self, robot: Pose2D) -> None:
        """ObstacleLayer footprint clearing: the robot never sees itself as an obstacle.

        Cleared: the cells whose centre is inside the footprint polygon, and every cell its outline
        passes through (the cells the controller's outline check reads, so the robot's own pose is
        always legal) -- and nothing else: a mark beside the footprint (a wall tip by its corner)
        is kept.
        """
        fp = fpk.polygon(self.footprint, self.params.robot_radius)  # (a circle: its 16-gon)
        mx, my = fpk.footprint_cells(fp, robot, self.origin, self.resolution, self.obstacles.shape)
        self.obstacles[my, mx] = FREE_SPACE

    def update(self, robot: Pose2D) -> None:
        """One costmap update cycle (UpdateMap): move the window, apply observations, re-inflate.

        ``robot`` is the robot pose in this costmap's global frame.
        """
        p = self.params
        if p.rolling_window:
            self.update_origin(robot[0], robot[1])
        touched = []
        if p.obstacle_layer:
            for obs in self.observations:
                if obs.clearing:
                    self._raytrace(obs)
                if obs.marking:
                    self._mark(obs)
                touched.append(self._bounds(obs))
            self._clear_footprint(robot)
            r = self.circumscribed_radius
            touched.append((robot[0] - r, robot[1] - r, robot[0] + r, robot[1] + r))
            for box in touched:
                self._touch(box)
        self.last_update_robot = robot
        if p.rolling_window or not touched:
            self._refresh((0, self.height, 0, self.width), force=False)
            return
        x0 = min(b[0] for b in touched)
        y0 = min(b[1] for b in touched)
        x1 = max(b[2] for b in touched)
        y1 = max(b[3] for b in touched)
        # InflationLayer::updateBounds: a changed cell changes costs up to inflation_radius away
        grow = p.inflation_radius + self.resolution if p.inflation_layer else 0.0
        region = self._region_cells(x0 - grow, y0 - grow, x1 + grow, y1 + grow)
        if region is not None:
            self._refresh(region, force=False)

    def _bounds(self, obs: Observation) -> Tuple[float, float, float, float]:
        """``_observation_bounds``, kept while the same Observation is re-applied (they are in world
        coordinates, so a moved window does not change them)."""
        cached = self._bounds_cache
        if cached is not None and cached[0] is obs:
            return cached[1]
        bounds = self._observation_bounds(obs)
        self._bounds_cache = (obs, bounds)  # holds obs, so its identity stays unique
        return bounds

    def _observation_bounds(self, obs: Observation) -> Tuple[float, float, float, float]:
        """Box around the sensor origin and its (range-clipped) end points, like updateBounds."""
        pts = np.asarray(obs.points, dtype=float).reshape(-1, 2)
        ox, oy = obs.origin
        if len(pts) == 0:
            return (ox, oy, ox, oy)
        vec = pts - (ox, oy)
        d = np.hypot(vec[:, 0], vec[:, 1])
        reach = max(obs.raytrace_range, obs.obstacle_range)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(d > reach, reach / d, 1.0)
        ends = (ox, oy) + vec * scale[:, None]
        return (min(ox, ends[:, 0].min()), min(oy, ends[:, 1].min()), max(ox, ends[:, 0].max()),
                max(oy, ends[:, 1].max()))

    def _touch(self, box: Tuple[float, float, float, float]) -> None:
        c0 = max(0, int(math.floor((box[0] - self.origin[0]) / self.resolution)))
        r0 = max(0, int(math.floor((box[1] - self.origin[1]) / self.resolution)))
        c1 = min(self.width, int(math.floor((box[2] - self.origin[0]) / self.resolution)) + 1)
        r1 = min(self.height, int(math.floor((box[3] - self.origin[1]) / self.resolution)) + 1)
        if r0 < r1 and c0 < c1:
            self.touched[r0:r1, c0:c1] = True

    def update_full(self) -> None:
        """Recompute the whole master grid from the layers (every cell, whatever changed)."""
        self._refresh((0, self.height, 0, self.width), force=True)

    def update_region(self, x0: float, y0: float, x1: float, y1: float) -> None:
        """Recompute the master grid inside a world-coordinate box (clipped to the grid), every cell."""
        box = self._region_cells(x0, y0, x1, y1)
        if box is not None:
            self._refresh(box, force=True)

    def _region_cells(self, x0: float, y0: float, x1: float, y1: float) -> Optional[Box]:
        """The cells ``(r0, r1, c0, c1)`` of a world-coordinate box, clipped to the grid; None if empty."""
        c0 = max(0, int(math.floor((x0 - self.origin[0]) / self.resolution)))
        r0 = max(0, int(math.floor((y0 - self.origin[1]) / self.resolution)))
        c1 = min(self.width, int(math.ceil((x1 - self.origin[0]) / self.resolution)) + 1)
        r1 = min(self.height, int(math.ceil((y1 - self.origin[1]) / self.resolution)) + 1)
        return (r0, r1, c0, c1) if r0 < r1 and c0 < c1 else None

    # ------------------------------------------------------------------ skipping unchanged cells
    def _refresh(self, region: Box, force: bool) -> None:
        """Bring ``costs`` in ``region`` to what a full recompute there gives (``_recompute``).

        With ``skip_unchanged``, only the cells that can have changed are recomputed: the stale
        ones, which include every cell within the inflation reach of a cell whose lethal status
        changed and every cell whose own base value changed since ``costs`` were computed
        (``_note_changes``). ``force`` recomputes the whole region (update_full, update_region).
        """
        if not self.skip_unchanged:
            self._recompute(*region)
            return
        self._check_bookkeeping()
        r0, r1, c0, c1 = region
        reach = self._reach()
        padded = _grown(region, reach, self.height, self.width)
        base = self._base(*padded)
        self._note_changes(padded, base, reach)
        stale = self._stale[r0:r1, c0:c1]
        box = region if force else bounding_box(stale, r0, c0)
        if box is not None:
            self._inflate_into(box, padded, base, reach)
            stale[:] = False
            self._version += 1

    def _note_changes(self, padded: Box, base: np.ndarray, reach: int) -> None:
        """Compare the current ``base`` over ``padded`` with ``_basis``; mark what that makes stale.

        Inflation reads another cell's base only through whether it is lethal, so a cell whose
        lethal status flipped makes every cell within ``reach`` of it stale (in x and in y: a
        square around the inflation disc, a cell wider): the bounding box of the flipped cells grown
        by ``reach``, which may extend past ``padded``. Any other change of value makes only that
        cell stale. ``_basis`` then takes the current base.
        """
        pr0, pr1, pc0, pc1 = padded
        basis = self._basis[pr0:pr1, pc0:pc1]
        changed = base != basis
        if not changed.any():
            return
        stale = self._stale[pr0:pr1, pc0:pc1]
        np.logical_or(stale, changed, out=stale)
        if reach:
            box = bounding_box((base == LETHAL_OBSTACLE) != (basis == LETHAL_OBSTACLE), pr0, pc0)
            if box is not None:
                g0, g1, g2, g3 = _grown(box, reach, self.height, self.width)
                self._stale[g0:g1, g2:g3] = True
        basis[:] = base

    def _inflate_into(self, box: Box, padded: Box, base: np.ndarray, reach: int) -> None:
        """Recompute ``costs`` in ``box`` from ``base`` (the combined layers over ``padded``, which
        holds ``box`` grown by ``reach``): inflation over that grown window, as ``_recompute``."""
        r0, r1, c0, c1 = box
        pr0, _, pc0, _ = padded
        p = self.params
        if not p.inflation_layer:
            self.costs[r0:r1, c0:c1] = base[r0 - pr0:r1 - pr0, c0 - pc0:c1 - pc0]
            return
        wr0, wr1, wc0, wc1 = _grown(box, reach, self.height, self.width)
        out = inflate(base[wr0 - pr0:wr1 - pr0, wc0 - pc0:wc1 - pc0], self.resolution, self.inscribed_radius,
                      p.inflation_radius, p.cost_scaling_factor, p.inflate_unknown)
        self.costs[r0:r1, c0:c1] = out[r0 - wr0:r1 - wr0, c0 - wc0:c1 - wc0]

    def _reach(self) -> int:
        """Cells around a cell that its inflated cost depends on: ``_recompute``'s pad (radius + 1)."""
        p = self.params
        return int(math.ceil(p.inflation_radius / self.resolution)) + 1 if p.inflation_layer else 0

    def _inflation_key(self) -> tuple:
        """Everything besides the base that the inflated costs depend on."""
        p = self.params
        return (p.inflation_layer, self.resolution, self.inscribed_radius, p.inflation_radius,
                p.cost_scaling_factor, p.inflate_unknown, self.costs.shape)

    def _check_bookkeeping(self) -> None:
        """Start over (every cell stale) if what the bookkeeping describes changed behind its back:
        another ``costs`` array, another grid size, or other inflation parameters."""
        if self._basis_costs is not self.costs or self._basis_key != self._inflation_key():
            self._reset_bookkeeping()

    def _base(self, r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        """Layers combined, before inflation, for master cells [r0:r1, c0:c1]."""
        static = self._static_window(r0, r1, c0, c1) if self.params.static_layer else None
        obstacles = self.obstacles[r0:r1, c0:c1]
        if static is None:
            return obstacles.copy()
        if not self.params.obstacle_layer:
            return static.copy()
        # updateWithMax: an unknown obstacle cell leaves the master alone; an unknown master takes the layer.
        base = static.copy()
        known = (obstacles != NO_INFORMATION) & self.touched[r0:r1, c0:c1]
        take = known & ((base == NO_INFORMATION) | (base < obstacles))
        base[take] = obstacles[take]
        return base

    def _recompute(self, r0: int, r1: int, c0: int, c1: int) -> None:
        self._version += 1
        p = self.params
        if not p.inflation_layer:
            self.costs[r0:r1, c0:c1] = self._base(r0, r1, c0, c1)
            return
        pad = int(math.ceil(p.inflation_radius / self.resolution)) + 1
        pr0, pc0 = max(0, r0 - pad), max(0, c0 - pad)
        pr1, pc1 = min(self.height, r1 + pad), min(self.width, c1 + pad)
        base = self._base(pr0, pr1, pc0, pc1)
        out = inflate(base, self.resolution, self.inscribed_radius, p.inflation_radius,
                      p.cost_scaling_factor, p.inflate_unknown)
        self.costs[r0:r1, c0:c1] = out[r0 - pr0:r1 - pr0, c0 - pc0:c1 - pc0]

    def reset_layers(self) -> None:
        """Costmap2DROS::resetLayers: obstacle marks forgotten, static layer re-applied."""
        default = NO_INFORMATION if self.params.obstacle_track_unknown_space else FREE_SPACE
        self.obstacles[:] = default
        self.touched[:] = False
        self.observations = []
        self.update_full()

    def clear_outside(self, x: float, y: float, reset_distance: float) -> None:
        """ClearCostmapRecovery: forget obstacle marks outside a square of side reset_distance at (x, y)."""
        default = NO_INFORMATION if self.params.obstacle_track_unknown_space else FREE_SPACE
        keep = self.obstacles.copy()
        half = reset_distance / 2.0
        c0 = int(math.floor((x - half - self.origin[0]) / self.resolution))
        r0 = int(math.floor((y - half - self.origin[1]) / self.resolution))
        c1 = int(math.floor((x + half - self.origin[0]) / self.resolution))
        r1 = int(math.floor((y + half - self.origin[1]) / self.resolution))
        self.obstacles[:] = default
        rr0, cc0 = max(0, r0 + 1), max(0, c0 + 1)
        rr1, cc1 = min(self.height, r1), min(self.width, c1)
        if rr0 < rr1 and cc0 < cc1:
            self.obstacles[rr0:rr1, cc0:cc1] = keep[rr0:rr1, cc0:cc1]
        self.update_full()

    def footprint_cells_cost(self, poses: np.ndarray) -> np.ndarray:
        """Worst cost under the footprint outline at each of (N, 3) poses; -1 where the pose is illegal.

        base_local_planner's CostmapModel::footprintCost, by the footprint kernel
        (``footprint.footprint_cost``, as the controller's ``footprint_cost``): a polygon footprint
        is illegal when its outline touches a lethal or unknown cell (or the centre is off the
        map); a footprint of fewer than 3 points is a circle and is illegal on inscribed, lethal or
        unknown cells. Fixed (issue 16): the outline was sampled every half cell here and missed a
        cell that a corner of the outline only clips; its cells are now found exactly.
        """
        return fpk.footprint_cost(self._padded_costs(), self.origin, self.resolution, poses, self.footprint)

    def _padded_costs(self) -> np.ndarray:
        """``costs`` with a one-cell NO_INFORMATION border, cached until ``costs`` changes."""
        key = (id(self.costs), self.costs.ctypes.data, self._version)
        if getattr(self, "_pad_key", None) != key:
            self._pad = np.pad(self.costs, 1, constant_values=NO_INFORMATION)
            self._pad_key = key
        return self._pad
