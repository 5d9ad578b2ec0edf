"""2-D lidar: every beam of every robot, exact against the grid and the other robots' discs.

Against the grid, a beam's range is the nearest of its crossings of the grid's x lines and y lines
(within range) into a wall cell. That is exact (the Amanatides-Woo traversal's cells), so it
neither quantises ranges nor misses corners, as fixed-step sampling does. Against the other
robots (discs), beams are intersected analytically.

Two paths (:mod:`nimblenav.compiled`) give identical ranges (``np.array_equal``, tested):

* the numpy path (``NIMBLENAV_NUMBA=0`` or no numba): every crossing of every beam within range
  at once (all robots x beams x crossings in one array), the cell entered at each tested, the
  nearest such crossing into a wall the range;
* compiled (issue 18): ``_cast_kernel`` walks each beam's crossings, one axis then the other, and
  stops at the first wall cell, with the numpy path's float32 crossing arithmetic and float64
  disc arithmetic, operation for operation. Distance along one axis never decreases with the
  crossing's number, so the first wall met is the numpy path's minimum; a beam also stops where
  a wall would read +inf anyway. 16 Burgers x 360 beams (their discs included) in bench/fleet.py's
  10 x 6 m room at 0.05 m: about 2.2 ms of CPU a cast against 21 ms for the numpy path (medians
  on a shared 2-core AMD EPYC); bench/world.py's scans about 0.2 ms a robot against 1.5 ms.

Ranges follow REP 117, as Gazebo's TurtleBot3 lidar does: +inf when nothing is within
``range_max``, -inf when the first return is closer than ``range_min``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from nimblenav.compiled import Scalar, enabled, jit, register_warm_up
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


# ---------------------------------------------------------------------- the compiled path
# Plain loops for numba (0.58 and 0.61 alike). Every crossing's arithmetic is _crossings' in the
# same float32 operations, in the same order (so each tested cell and each distance is the same
# number), and the discs' is _disc_ranges' float64; only which crossings are tested differs.


@jit
def _crossing_t(first: np.float32, k: int, inv: np.float32) -> np.float32:  # pragma: no cover - compiled
    """Distance (cells, float32) to an axis' ``k``-th grid-line crossing: ``(first + k) * inv``."""
    return np.float32(np.float32(first + np.float32(k)) * inv)


@jit
def _entered_cell(t: np.float32, k: int, step: np.float32, own0: np.float32, o_other: np.float32,
                  d_other: np.float32, max_cells: np.float32, wp: int,
                  along_x: bool) -> int:  # pragma: no cover - compiled
    """Flat index into the padded grid of the cell the ``k``-th crossing (at ``t``) enters.

    _crossings' float32 sums: the own axis' cell ``own0 + step * (k + 1)``, the other's ``floor``
    of the beam's coordinate at ``t`` clamped to ``max_cells`` (so it stays in the padded grid),
    and the flat index formed in float32 too before the int32 conversion.
    """
    tc = t if t < max_cells else max_cells  # np.minimum (never NaN here)
    own = np.float32(own0 + np.float32(step * np.float32(np.float32(k) + np.float32(1.0))))
    other = np.float32(np.floor(np.float32(np.float32(tc * d_other) + o_other)))
    if along_x:  # own is the column, other the row
        index = np.float32(np.float32(other * np.float32(wp)) + own)
    else:
        index = np.float32(other + np.float32(own * np.float32(wp)))
    return int(np.int32(index))


@jit
def _first_wall(flat: np.ndarray, wp: int, first: np.float32, inv: np.float32, step: np.float32, own0: np.float32,
                o_other: np.float32, d_other: np.float32, max_cells: np.float32, n_k: int, along_x: bool,
                best: np.float32) -> np.float32:  # pragma: no cover - compiled
    """The lesser of ``best`` and the distance (cells) of one axis' first crossing into a wall.

    Along one axis the distance never decreases with k (float32 rounding is monotonic), so the
    first wall met is that axis' minimum, and no crossing from one as far as ``best`` on is
    nearer: the walk stops there.
    """
    for k in range(n_k):
        t = _crossing_t(first, k, inv)
        if not t < best:
            break
        if flat[_entered_cell(t, k, step, own0, o_other, d_other, max_cells, wp, along_x)]:
            return t
    return best


@jit
def _beam_cells(flat: np.ndarray, wp: int, ox: Scalar, oy: Scalar, dx: Scalar, dy: Scalar, max_cells: np.float32,
                n_k: int, beyond: np.float32) -> np.float32:  # pragma: no cover - compiled
    """Distance (cells, float32) to the first wall cell a beam enters, inf if none of its ``n_k``
    crossings per axis enters one closer than ``beyond``: the lesser of _crossings' two minima.

    ``ox``, ``oy``: the (clipped) origin in padded cells; ``dx``, ``dy``: its unit direction. The
    x crossings are walked to their first wall, then the y crossings up to that distance. (Walking
    both merged in order of distance tests fewer crossings, but then every step is a branch the
    CPU cannot predict: about 20 % slower here.) ``beyond``: ``_beyond_range``, from which on a
    wall reads +inf in the scan anyway (a quarter of the beams in a room: they stop there).
    """
    ix0, iy0 = np.floor(ox), np.floor(oy)
    fx, fy = ox - ix0, oy - iy0
    # per axis: _crossings' inv, first and step (float64 maths, rounded to float32 once)
    inv_x = np.float32(1.0 / max(abs(dx), 1e-9))
    inv_y = np.float32(1.0 / max(abs(dy), 1e-9))
    first_x = np.float32(1.0 - fx) if dx > 0 else np.float32(fx)
    first_y = np.float32(1.0 - fy) if dy > 0 else np.float32(fy)
    step_x = np.float32(1.0) if dx > 0 else np.float32(-1.0)
    step_y = np.float32(1.0) if dy > 0 else np.float32(-1.0)
    col, row = np.float32(ix0), np.float32(iy0)
    ox32, oy32, dx32, dy32 = np.float32(ox), np.float32(oy), np.float32(dx), np.float32(dy)
    best = _first_wall(flat, wp, first_x, inv_x, step_x, col, oy32, dy32, max_cells, n_k, True, beyond)
    best = _first_wall(flat, wp, first_y, inv_y, step_y, row, ox32, dx32, max_cells, n_k, False, best)
    return best if best < beyond else np.float32(np.inf)


@jit
def _disc_t(dx: Scalar, dy: Scalar, rx: float, ry: float, cc: float) -> float:  # pragma: no cover - compiled
    """Distance (m) along the beam to a disc (centre ``rx``, ``ry`` from the scanner; ``cc`` its
    power ``|r|^2 - radius^2``): 0 from inside it, inf if missed or behind; _disc_ranges' maths."""
    if cc < 0:
        return 0.0
    b = dx * rx + dy * ry
    if b < 0:  # behind: b - sqrt(...) <= b < 0 whatever the root, so skip it
        return np.inf
    disc = b * b - cc
    if disc >= 0:
        t = b - np.sqrt(disc)
        if t >= 0:
            return t
    return np.inf


@jit
def _cast_kernel(flat: np.ndarray, wp: int, sx: np.ndarray, sy: np.ndarray, ox: np.ndarray, oy: np.ndarray,
                 dx: np.ndarray, dy: np.ndarray, res: float, range_min: float, range_max: float,
                 centres: np.ndarray, radii: np.ndarray, own: np.ndarray, has_discs: bool, beyond: np.float32,
                 out: np.ndarray) -> None:  # pragma: no cover - compiled (its numpy twin is tested)
    """``out`` (N, B) float32 = the ranges :func:`cast` returns, robot by robot, beam by beam.

    ``sx``, ``sy``: scanner positions (m); ``ox``, ``oy``: the same in padded cells, clipped as
    _grid_ranges clips them; ``dx``, ``dy``: (N, B) beam directions; ``own``: each robot's own
    disc or -1. ``has_discs`` picks cast's dtype: with discs the limits compare in float64 (the
    grid's float32 range meets the discs' float64 one), without them in float32. ``beyond``:
    ``_beyond_range`` for that comparison.
    """
    max_cells = np.float32(range_max / res)
    n_k = int(math.ceil(range_max / res)) + 1
    res32, lo32, hi32 = np.float32(res), np.float32(range_min), np.float32(range_max)
    # per robot: the other discs' centres from its scanner and their powers (_disc_ranges' rx, ry, cc)
    rxs, rys, ccs = np.empty(radii.shape[0]), np.empty(radii.shape[0]), np.empty(radii.shape[0])
    for r in range(dx.shape[0]):
        n_discs = 0
        for m in range(radii.shape[0]):
            if m != own[r]:
                rx, ry = centres[m, 0] - sx[r], centres[m, 1] - sy[r]
                rxs[n_discs], rys[n_discs] = rx, ry
                ccs[n_discs] = rx * rx + ry * ry - radii[m] * radii[m]
                n_discs += 1
        ix, iy = int(np.floor(ox[r])), int(np.floor(oy[r]))
        inside = flat[iy * wp + ix]  # the origin in a wall: range 0 on every beam
        for b in range(dx.shape[1]):
            cells = np.float32(0.0) if inside else _beam_cells(flat, wp, ox[r], oy[r], dx[r, b], dy[r, b],
                                                                max_cells, n_k, beyond)
            metres = np.float32(cells * res32)
            if has_discs:
                rng = float(metres)
                for j in range(n_discs):
                    rng = min(rng, _disc_t(dx[r, b], dy[r, b], rxs[j], rys[j], ccs[j]))
                if rng > range_max:
                    rng = np.inf
                if rng < range_min:
                    rng = -np.inf
                out[r, b] = rng
            else:
                if metres > hi32:
                    metres = np.float32(np.inf)
                if metres < lo32:
                    metres = np.float32(-np.inf)
                out[r, b] = metres


def _beyond_range(res: float, range_max: float, in_float64: bool) -> np.float32:
    """The least distance in cells (float32) whose range ``cast`` reports as +inf (beyond ``range_max``).

    The range of ``t`` cells is ``float32(t * float32(res))``, compared with ``range_max`` in float64
    (with discs) or in float32 (without), as the numpy path's dtypes have it: both rounding and
    comparison are monotonic in ``t``, so every wall from this distance on reads +inf, and a beam
    need not look further. Found ulp by ulp from ``range_max / res``.
    """
    res32, limit32 = np.float32(res), np.float32(range_max)

    def reads_inf(t: np.float32) -> bool:
        metres = np.float32(t * res32)
        return bool(float(metres) > range_max if in_float64 else metres > limit32)

    t = np.float32(range_max / res)
    while reads_inf(t):
        t = np.nextafter(t, np.float32(0.0))
    while not reads_inf(t):
        t = np.nextafter(t, np.float32(np.inf))
    return np.float32(t)


def _cast_compiled(grid: GridMap, scan: np.ndarray, config: LidarConfig,
                   discs: Optional[Tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]]) -> np.ndarray:
    """:func:`cast` by ``_cast_kernel``: (N, 3) scanner poses, ``discs`` (centres, radii, own) or None.

    The beam directions and the clipped origins are the numpy path's own expressions, on all
    robots at once instead of a chunk (element by element the same numbers: numba's cosine
    may differ from numpy's in the last bit).
    """
    # a NaN cell index would read anywhere (the numpy path raises IndexError on these)
    if np.isnan(scan).any() or np.isinf(scan[:, 2]).any():
        raise ValueError(f"scanner poses must be numbers with finite yaws, got {scan.tolist()}")
    res = grid.resolution
    hp, wp = grid.padded.shape
    n = len(scan)
    theta = scan[:, 2:3] + config.angles[None, :]
    dx, dy = np.cos(theta), np.sin(theta)
    ox = np.clip((scan[:, 0] - grid.origin[0]) / res + grid.pad, grid.pad - 1, wp - grid.pad + 1 - 1e-6)
    oy = np.clip((scan[:, 1] - grid.origin[1]) / res + grid.pad, grid.pad - 1, hp - grid.pad + 1 - 1e-6)
    if discs is None:
        centres, radii, own = np.zeros((0, 2)), np.zeros(0), np.full(n, -1, np.int64)
    else:
        centres, radii = np.ascontiguousarray(discs[0]), np.ascontiguousarray(discs[1])
        own = np.full(n, -1, np.int64) if discs[2] is None else np.ascontiguousarray(discs[2], dtype=np.int64)
        # the kernel does not check its indices (the numpy path fails on these in broadcasting)
        if len(centres) != len(radii) or len(own) != n:
            raise ValueError(f"{len(centres)} disc centres, {len(radii)} radii and {len(own)} own discs "
                             f"for {n} robots: need as many centres as radii and one own disc per robot")
    out = np.empty((n, config.n_beams), dtype=np.float32)
    _cast_kernel(grid.padded_flat, int(wp), np.ascontiguousarray(scan[:, 0]), np.ascontiguousarray(scan[:, 1]),
                 ox, oy, dx, dy, float(res), float(config.range_min), float(config.range_max), centres, radii,
                 own, discs is not None, _beyond_range(res, config.range_max, discs is not None), out)
    return out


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
        chunk: robots per vectorised batch of the numpy path; small batches stay in cache (2 was
            fastest here). The compiled path (when :func:`nimblenav.compiled.enabled`) goes
            beam by beam and returns the same ranges.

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
    if enabled():
        return _cast_compiled(grid, scan, config, (centres, radii, own) if has_discs else None)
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


def _warm_up() -> None:
    """Compile (or load) ``_cast_kernel`` on the argument types the simulator's scans pass."""
    grid = GridMap(np.zeros((4, 4), np.int8), 0.05)
    poses = np.array([[0.1, 0.1, 0.0], [0.15, 0.1, 0.0]])
    cast(grid, poses, LidarConfig(n_beams=4), poses[:, :2], np.full(2, 0.02), np.arange(2))


register_warm_up("lidar.cast", _warm_up)
