"""The one footprint kernel: the cells a robot's footprint covers, and its cost, at many poses (ROS-free numpy).

Every footprint question of the stand-in move_base goes through here, so the controller's
collision check, the costmap's ``footprint_cells_cost`` and the obstacle layer's footprint
clearing read the same cells:

* ``outline_cells`` / ``polygon_outline_cells``: an exact supercover of each edge of the polygon,
  every cell the edge passes through, a cell it only clips at a corner included;
* ``inside_cells``: the cells whose centre is inside; ``footprint_cells``: both (what the
  obstacle layer clears under the robot);
* ``footprint_cost``: base_local_planner's ``CostmapModel::footprintCost`` at (N, 3) poses, the
  controller's hot loop;
* ``pad`` / ``unpad``: costmap_2d's ``padFootprint`` and its inverse;
* the circular robot: a footprint of fewer than 3 points is a circle of the robot radius
  (``polygon`` makes costmap_2d's 16-gon of it; ``footprint_cost`` reads the centre cell only, as
  CostmapModel does: inflation has already grown the obstacles by the inscribed radius).

Cell (mx, my) spans [mx, mx + 1) x [my, my + 1) in cell units, ``(x - origin) / resolution``; a
point on a boundary lies in the cell above/right of it. Per-pose arrays are (points, poses), so
the per-pose reductions run down contiguous rows (numpy reduces along a short last axis ~20x
slower). Plain array code, one pass per step.

Compiled (issue 18, :mod:`nimblenav.compiled`): a polygon's ``footprint_cost`` runs
``pose_outline_cost`` per pose, the same float operations in the same order on numpy's cosines
and sines (identical costs, tested), stopping at a pose's first lethal or unknown cell; the
corner cell of each outline step is picked without a branch on the step's direction (those
mispredicted half the time). Speed (bench/controller.py, 20 000 poses, padded Burger; medians on a
shared 2-core AMD EPYC, AVX2): about 4.2 ms compiled (6.6 ms with the branch) against 19 ms for
the numpy path; the circle stays numpy. The poses the controller's rollouts check: about 220 ns
a pose, 290 ns with the branch.
``footprint_cells`` (the obstacle layer's clearing, every costmap update) runs
``_footprint_cells_kernel``: the same cells in the same order, duplicates included (tested), for a
polygon or a circle's 16-gon. Padded Burger at 0.05 m, medians on the same machine: about 15 us a
call against 340 us for the numpy path (almost all numpy call overhead on a few dozen cells); a
3 x 3 m rolling local costmap update with a 360-beam scan (its other kernels compiled) about
0.6 ms against 0.9 ms with this one on the numpy path.

Why the outline is exact: it is walked in points at most ``OUTLINE_SPACING`` (< 1) cells apart,
so two consecutive points lie in the same or in neighbouring cells in x and in y; the segment
between them crosses their two cells and, where both x and y change, one corner cell, which the
segment's crossing of the column boundary picks. Sampling the outline alone, however densely,
misses a cell that a corner of the outline only clips.
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

from nimblenav.compiled import enabled, jit, register_warm_up
from nimblenav.nav.cost_values import INSCRIBED_INFLATED_OBSTACLE, LETHAL_OBSTACLE, NO_INFORMATION

# cells between consecutive outline points: below one, so they are at most one cell apart in x and y
OUTLINE_SPACING = 0.99
CIRCLE_SIDES = 16  # costmap_2d::makeFootprintFromRadius
# elements per scratch array in footprint_cost's pose blocks (64 KiB of float64: all of them fit in L2)
BLOCK_ELEMENTS = 1 << 13


# ---------------------------------------------------------------------- polygons
def circle(radius: float) -> np.ndarray:
    """costmap_2d::makeFootprintFromRadius: the (16, 2) polygon of a circular robot."""
    n = CIRCLE_SIDES
    # math.cos/sin (not numpy's SIMD ones) so the vertices equal the C++ loop's to the last bit
    return np.array([(radius * math.cos(2 * math.pi * i / n), radius * math.sin(2 * math.pi * i / n))
                     for i in range(n)], dtype=float).reshape(-1, 2)


def polygon(footprint: np.ndarray, robot_radius: float) -> np.ndarray:
    """The footprint as a (K >= 3, 2) polygon: itself, or the circle of ``robot_radius`` for fewer than 3 points."""
    fp = np.asarray(footprint, dtype=float).reshape(-1, 2)
    return circle(robot_radius) if len(fp) < 3 else fp


def pad(footprint: npt.ArrayLike, padding: float) -> np.ndarray:
    """costmap_2d::padFootprint: every point moved outwards by ``padding`` along the signs of x and y."""
    fp = np.asarray(footprint, dtype=float).reshape(-1, 2)
    return fp + np.sign(fp) * float(padding)


def unpad(footprint: npt.ArrayLike, padding: float) -> np.ndarray:
    """``pad`` undone: the robot's body from the costmap's padded footprint (a point keeps its sign)."""
    fp = np.asarray(footprint, dtype=float).reshape(-1, 2)
    return fp - np.sign(fp) * float(padding)


@lru_cache(maxsize=64)
def _closed_outline(fp_bytes: bytes, spacing: float) -> np.ndarray:
    fp = np.frombuffer(fp_bytes, dtype=float).reshape(-1, 2)
    pts = []
    for i in range(len(fp)):
        a, b = fp[i], fp[(i + 1) % len(fp)]
        n = max(1, int(math.ceil(math.hypot(*(b - a)) / spacing)))
        pts.append(a + (np.arange(n)[:, None] / n) * (b - a))
    pts.append(fp[:1])  # closed, so point i's successor is i + 1 (slices, no roll)
    out = np.vstack(pts)
    out.setflags(write=False)  # shared by every caller through the cache
    return out


def outline_points(footprint: np.ndarray, spacing: float) -> np.ndarray:
    """(M + 1, 2) points around the polygon, closed (point 0 again last), consecutive ones at most ``spacing`` apart.

    Cached per polygon and spacing (the controller asks for the same few every cycle); read-only.
    """
    fp = np.ascontiguousarray(footprint, dtype=float).reshape(-1, 2)
    return _closed_outline(fp.tobytes(), float(spacing))


_outlines_in_cells: Dict[Tuple[bytes, float], Tuple[np.ndarray, np.ndarray]] = {}


def outline_in_cells(footprint: np.ndarray, resolution: float) -> Tuple[np.ndarray, np.ndarray]:
    """The closed outline's x and y in cells (``pose_outline_cost``'s ``ux``, ``uy``; empty for a circle).

    ``outline_points`` over the resolution, kept per polygon and resolution: the controller asks
    for the same one or two every cycle. (Writable arrays, not read-only ones: numba types those
    apart and would compile its kernels again for them.)
    """
    fp = np.ascontiguousarray(footprint, dtype=float).reshape(-1, 2)
    key = (fp.tobytes(), float(resolution))
    found = _outlines_in_cells.get(key)
    if found is None:
        if len(fp) >= 3:
            outline = outline_points(fp, OUTLINE_SPACING * resolution)
            inv = 1.0 / resolution
            found = (np.ascontiguousarray(outline[:, 0]) * inv, np.ascontiguousarray(outline[:, 1]) * inv)
        else:
            found = (np.zeros(0), np.zeros(0))
        if len(_outlines_in_cells) >= 64:  # a bound, in case footprints keep changing
            _outlines_in_cells.clear()
        _outlines_in_cells[key] = found
    return found


# ---------------------------------------------------------------------- outline cells
def _cell_coords(poses: np.ndarray, outline: np.ndarray, origin: Sequence[float], resolution: float,
                 fx: Optional[np.ndarray] = None, fy: Optional[np.ndarray] = None,
                 tmp: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray]:
    """(M + 1, N) cell coordinates of the body-frame ``outline`` at each pose, shifted by +1.

    The shift is the frame of a grid padded by one cell (``padded_grid``); ``outline_cells``
    undoes it on the integer cells, so it and ``footprint_cost`` read bit-identical coordinates.
    ``fx``, ``fy``, ``tmp``: (M + 1, N) scratch arrays to write into (else new ones).
    """
    xs: np.ndarray
    ys: np.ndarray
    if fx is None or fy is None or tmp is None:
        xs, ys, tmp = (np.empty((len(outline), len(poses))) for _ in range(3))
    else:
        xs, ys = fx, fy
    inv = 1.0 / resolution
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    ux, uy = outline[:, 0:1] * inv, outline[:, 1:2] * inv
    np.multiply(c, ux, out=xs)
    xs -= np.multiply(s, uy, out=tmp)
    xs += (poses[:, 0] - origin[0]) * inv + 1.0
    np.multiply(s, ux, out=ys)
    ys += np.multiply(c, uy, out=tmp)
    ys += (poses[:, 1] - origin[1]) * inv + 1.0
    return xs, ys


def _corner_beside(fx: np.ndarray, fy: np.ndarray, ixf: np.ndarray, iyf: np.ndarray,
                   t: Optional[np.ndarray] = None, y: Optional[np.ndarray] = None,
                   out: Optional[np.ndarray] = None) -> np.ndarray:
    """(M, N): is the corner cell between points i and i + 1 the one beside point i (column i + 1, row i)?

    Where the segment meets the column boundary ``x = max(ix_i, ix_i+1)`` still in row ``iy_i``
    it passes through (ix_i+1, iy_i), else through (ix_i, iy_i+1). For a straight step both are
    end cells, so the rule needs no special case (a vertical step divides by zero: NaN, False).
    ``t``, ``y`` (float) and ``out`` (bool): (M, N) scratch arrays to write into (else new ones).
    """
    t, y = (t, y) if t is not None and y is not None else (np.empty(ixf[1:].shape), np.empty(ixf[1:].shape))
    with np.errstate(invalid="ignore", divide="ignore"):
        np.maximum(ixf[:-1], ixf[1:], out=t)
        t -= fx[:-1]
        t /= np.subtract(fx[1:], fx[:-1], out=y)
        np.subtract(fy[1:], fy[:-1], out=y)
        y *= t
        y += fy[:-1]
        return np.equal(np.floor(y, out=y), iyf[:-1], out=out)


def outline_cells(footprint: np.ndarray, poses: np.ndarray, origin: Sequence[float],
                  resolution: float) -> Tuple[np.ndarray, np.ndarray]:
    """Every cell the polygon's outline passes through at each of (N, 3) poses (an exact supercover).

    Returns ``(mx, my)``, int64 arrays (2M + 1, N): column n holds pose n's cells (duplicates
    possible, off-map cells included). The cells ``footprint_cost`` reads, exactly.
    """
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    outline = outline_points(footprint, OUTLINE_SPACING * resolution)
    fx, fy = _cell_coords(poses, outline, origin, resolution)
    ixf, iyf = np.floor(fx), np.floor(fy)
    beside = _corner_beside(fx, fy, ixf, iyf)
    mx = np.concatenate((ixf, np.where(beside, ixf[1:], ixf[:-1]))) - 1.0
    my = np.concatenate((iyf, np.where(beside, iyf[:-1], iyf[1:]))) - 1.0
    return mx.astype(np.int64), my.astype(np.int64)


def polygon_outline_cells(vertices: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Every cell a closed polygon's edges pass through (a supercover), for (K, 2) vertices in cell units.

    Returns ``(mx, my)`` integer arrays (duplicates possible).
    """
    mx, my = outline_cells(vertices, np.zeros((1, 3)), (0.0, 0.0), 1.0)
    return mx.ravel(), my.ravel()


# ---------------------------------------------------------------------- inside cells
def inside_cells(vertices: np.ndarray, shape: Tuple[int, int]) -> Tuple[np.ndarray, np.ndarray]:
    """The cells of a (rows, cols) ``shape`` grid whose centre is inside the polygon (even-odd rule).

    ``vertices`` (K, 2) in cell units. A centre exactly on an edge may fall either way; that cell
    is an outline cell anyway (``footprint_cells``). Only the polygon's bounding box is tested.
    """
    v = np.asarray(vertices, dtype=float).reshape(-1, 2)
    h, w = shape
    # centres (mx + 0.5) within the bounding box, clipped to the grid
    x0, y0 = (max(0, int(math.floor(q - 0.5))) for q in v.min(axis=0))
    x1, y1 = int(min(w, math.ceil(v[:, 0].max()))), int(min(h, math.ceil(v[:, 1].max())))
    if x1 <= x0 or y1 <= y0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    my, mx = np.mgrid[y0:y1, x0:x1]
    px, py = mx.ravel() + 0.5, my.ravel() + 0.5
    a, b = v[:, None, :], np.roll(v, -1, axis=0)[:, None, :]
    straddles = (a[..., 1] > py) != (b[..., 1] > py)  # (K, P): the edge spans the centre's row
    with np.errstate(invalid="ignore", divide="ignore"):
        x_cross = a[..., 0] + (py - a[..., 1]) * (b[..., 0] - a[..., 0]) / (b[..., 1] - a[..., 1])
    inside = (np.count_nonzero(straddles & (px < x_cross), axis=0) % 2) == 1
    return mx.ravel()[inside].astype(np.int64), my.ravel()[inside].astype(np.int64)


def footprint_cells(footprint: np.ndarray, pose: Sequence[float], origin: Sequence[float], resolution: float,
                    shape: Tuple[int, int]) -> Tuple[np.ndarray, np.ndarray]:
    """The on-grid cells under the polygon at ``pose``: centre inside, or passed by the outline.

    What the obstacle layer clears under the robot: the outline part is ``outline_cells``, so the
    robot's own pose reads cleared cells in ``footprint_cost``. Returns ``(mx, my)`` (duplicates possible).
    Compiled: ``_footprint_cells_kernel``, the same arrays (order and duplicates included).
    """
    fp = np.asarray(footprint, dtype=float).reshape(-1, 2)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    if enabled():
        # the outline's cosine and sine are numpy's, of the same (1,) array outline_cells reads
        # (SIMD builds may differ from libm's in the last bit); the vertices' are math's, as below
        yaw = np.asarray(pose, dtype=float)[None, :3][:, 2]
        return _footprint_cells_kernel(np.ascontiguousarray(fp), float(pose[0]), float(pose[1]), c, s,
                                       outline_points(fp, OUTLINE_SPACING * resolution),
                                       float(np.cos(yaw)[0]), float(np.sin(yaw)[0]), float(origin[0]),
                                       float(origin[1]), float(resolution), int(shape[0]), int(shape[1]))
    verts = np.column_stack(((pose[0] + c * fp[:, 0] - s * fp[:, 1] - origin[0]) / resolution,
                             (pose[1] + s * fp[:, 0] + c * fp[:, 1] - origin[1]) / resolution))
    imx, imy = inside_cells(verts, shape)
    omx, omy = outline_cells(fp, np.asarray(pose, dtype=float)[None, :3], origin, resolution)
    omx, omy = omx.ravel(), omy.ravel()
    on = (omx >= 0) & (omx < shape[1]) & (omy >= 0) & (omy < shape[0])
    return np.concatenate((imx, omx[on])), np.concatenate((imy, omy[on]))


@jit
def _inside_cells_into(vx: np.ndarray, vy: np.ndarray, x0: int, x1: int, y0: int, y1: int, out_x: np.ndarray,
                       out_y: np.ndarray, n: int) -> int:  # pragma: no cover - compiled (its twin is tested)
    """``inside_cells`` of the polygon ``vx``, ``vy`` (cell units) in the box, written from ``out[n]``; the new n."""
    k = vx.shape[0]
    for my in range(y0, y1):  # np.mgrid's order: rows, then columns
        py = my + 0.5
        for mx in range(x0, x1):
            px = mx + 0.5
            crossings = 0
            for i in range(k):
                j = i + 1 if i + 1 < k else 0
                # the edge spans the centre's row (so its divisor is not 0) and crosses it right of the centre
                if ((vy[i] > py) != (vy[j] > py)
                        and px < vx[i] + (py - vy[i]) * (vx[j] - vx[i]) / (vy[j] - vy[i])):
                    crossings += 1
            if crossings % 2 == 1:
                out_x[n], out_y[n] = mx, my
                n += 1
    return n


@jit
def _outline_cells_into(outline: np.ndarray, oc: float, sn: float, bx: float, by: float, inv: float, h: int,
                        w: int, out_x: np.ndarray, out_y: np.ndarray,
                        n: int) -> int:  # pragma: no cover - compiled (its twin is tested)
    """``outline_cells`` at one pose (``_cell_coords`` shifted by +1, ``_corner_beside``), the on-grid ones
    written from ``out[n]``: the M + 1 points' cells, then the M corner cells; the new n."""
    rows = outline.shape[0]
    fx, fy = np.empty(rows), np.empty(rows)
    ixf, iyf = np.empty(rows), np.empty(rows)
    for i in range(rows):
        ux, uy = outline[i, 0] * inv, outline[i, 1] * inv
        fx[i] = oc * ux - sn * uy + bx
        fy[i] = sn * ux + oc * uy + by
        ixf[i], iyf[i] = np.floor(fx[i]), np.floor(fy[i])
        cx, cy = ixf[i] - 1.0, iyf[i] - 1.0
        if cx >= 0.0 and cx < w and cy >= 0.0 and cy < h:  # (floats: the same test on whole numbers)
            out_x[n], out_y[n] = int(cx), int(cy)
            n += 1
    for i in range(rows - 1):
        dx = fx[i + 1] - fx[i]
        beside = False  # a vertical step (0/0 or x/0: NaN or inf in numpy) never picks the cell beside
        if dx != 0.0:
            t = (max(ixf[i], ixf[i + 1]) - fx[i]) / dx
            beside = np.floor((fy[i + 1] - fy[i]) * t + fy[i]) == iyf[i]
        if beside:
            cx, cy = ixf[i + 1] - 1.0, iyf[i] - 1.0
        else:
            cx, cy = ixf[i] - 1.0, iyf[i + 1] - 1.0
        if cx >= 0.0 and cx < w and cy >= 0.0 and cy < h:
            out_x[n], out_y[n] = int(cx), int(cy)
            n += 1
    return n


@jit
def _footprint_cells_kernel(fp: np.ndarray, x: float, y: float, c: float, s: float, outline: np.ndarray,
                            oc: float, sn: float, ox: float, oy: float, res: float, h: int,
                            w: int) -> Tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled (twin tested)
    """The compiled ``footprint_cells``: ``inside_cells`` of the polygon, then ``outline_cells`` on the grid.

    The same cells in the same order, duplicates included, as the numpy path: each float
    operation in its order (``c``, ``s``: math's cosine and sine of the yaw, for the vertices;
    ``oc``, ``sn``: numpy's, for the outline), comparisons on the same values. ``fp`` (K, 2) in
    metres; ``outline``: ``outline_points`` (M + 1, 2); ``h``, ``w``: the grid's shape.
    """
    k = fp.shape[0]
    vx, vy = np.empty(k), np.empty(k)
    for i in range(k):  # the vertices in cell units
        vx[i] = (x + c * fp[i, 0] - s * fp[i, 1] - ox) / res
        vy[i] = (y + s * fp[i, 0] + c * fp[i, 1] - oy) / res
    # inside_cells' box, clamped to [0, w] in floats first (the same box; no int overflow far off)
    x0 = int(min(max(np.floor(vx.min() - 0.5), 0.0), float(w)))
    y0 = int(min(max(np.floor(vy.min() - 0.5), 0.0), float(h)))
    x1 = int(max(min(np.ceil(vx.max()), float(w)), 0.0))
    y1 = int(max(min(np.ceil(vy.max()), float(h)), 0.0))
    nbox = (x1 - x0) * (y1 - y0) if x1 > x0 and y1 > y0 else 0
    size = nbox + 2 * outline.shape[0] - 1
    out_x, out_y = np.empty(size, np.int64), np.empty(size, np.int64)
    n = _inside_cells_into(vx, vy, x0, x1, y0, y1, out_x, out_y, 0) if nbox > 0 else 0
    inv = 1.0 / res
    n = _outline_cells_into(outline, oc, sn, (x - ox) * inv + 1.0, (y - oy) * inv + 1.0, inv, h, w, out_x, out_y, n)
    return out_x[:n], out_y[:n]


# ---------------------------------------------------------------------- cost
def padded_grid(costs: np.ndarray, out: Optional[np.ndarray] = None) -> np.ndarray:
    """``costs`` with a one-cell NO_INFORMATION border: what ``footprint_cost`` reads (off the map = unknown).

    Written into ``out`` where it is a uint8 array of the padded shape (the controller keeps one
    across cycles), else into a new array. Filled, then the costs copied in: ``np.pad`` gives the
    same array but costs about 20x more on a local costmap (its Python-level set-up dominates).
    """
    c = np.asarray(costs, dtype=np.uint8)
    shape = (c.shape[0] + 2, c.shape[1] + 2)
    grid = out if out is not None and out.shape == shape and out.dtype == np.uint8 else np.empty(shape, np.uint8)
    grid.fill(NO_INFORMATION)
    grid[1:-1, 1:-1] = c
    return grid


def _padded_index(fx: np.ndarray, fy: np.ndarray, w2: int, h2: int) -> np.ndarray:
    """Flat index into the padded grid of unshifted fractional cell coordinates.

    Coordinates off the map land in the border; clipping the padded index is exact, since every
    cell left or right of (above or below) the map reads the same border value.
    """
    mx = np.minimum(np.maximum(np.floor(fx) + 1, 0), w2 - 1).astype(np.intp)
    my = np.minimum(np.maximum(np.floor(fy) + 1, 0), h2 - 1).astype(np.intp)
    return my * w2 + mx


def footprint_cost(grid: np.ndarray, origin: Sequence[float], resolution: float, poses: np.ndarray,
                   footprint: np.ndarray) -> np.ndarray:
    """CostmapModel::footprintCost at each of (N, 3) poses: -1 where illegal, else the worst cost (int32 (N,)).

    ``grid`` is the costmap's costs padded by ``padded_grid``. A polygon footprint is illegal when
    its outline crosses a lethal or unknown cell (off the map reads unknown), or its centre is off
    the map; a legal one scores the worst cell under its outline (``outline_cells``) or centre.
    A footprint of fewer than 3 points is a circle: illegal where its centre cell is inscribed,
    lethal or unknown, else that cell's cost.
    """
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    fp = np.asarray(footprint, dtype=float).reshape(-1, 2)
    h2, w2 = grid.shape
    flat = grid.ravel()
    inv = 1.0 / resolution
    if len(fp) >= 3 and enabled():
        # the trigonometry stays numpy's (SIMD builds may differ from libm's in the last bit), so
        # both paths read bit-identical cell coordinates; the rest is the kernel's plain arithmetic
        # (the centre cell too: the numpy lines below are not needed, and on a pose or two, as the
        # controller asks, they cost more than the kernel)
        out = np.empty(len(poses), dtype=np.int32)
        ux, uy = outline_in_cells(fp, resolution)
        _outline_cost_kernel(flat, w2, h2, poses, np.cos(poses[:, 2]), np.sin(poses[:, 2]), ux, uy,
                             float(origin[0]), float(origin[1]), inv, out)
        return out
    cx = (poses[:, 0] - origin[0]) * inv
    cy = (poses[:, 1] - origin[1]) * inv
    centre: np.ndarray = flat.take(_padded_index(cx, cy, w2, h2))
    if len(fp) < 3:
        return np.where(centre >= INSCRIBED_INFLATED_OBSTACLE, -1, centre.astype(np.int32)).astype(np.int32)
    outline = outline_points(fp, OUTLINE_SPACING * resolution)
    inside = (cx >= 0) & (cx < w2 - 2) & (cy >= 0) & (cy < h2 - 2)
    worst = np.empty(len(poses), dtype=np.uint8)
    # in blocks of poses, through scratch arrays allocated once: the working set stays in the CPU
    # cache and no block pays the allocator (fresh pages) for its temporaries; 3-4x faster
    block = max(64, min(len(poses), BLOCK_ELEMENTS // len(outline)))
    work = _Scratch(len(outline), block)
    for i in range(0, len(poses), block):
        _outline_worst(flat, w2, h2, poses[i:i + block], outline, origin, resolution, work, worst[i:i + block])
    bad = (worst >= LETHAL_OBSTACLE) | ~inside
    return np.where(bad, -1, np.maximum(worst, centre).astype(np.int32)).astype(np.int32)


class _Scratch:
    """``footprint_cost``'s scratch arrays for blocks of up to ``block`` poses and ``rows`` outline points."""

    def __init__(self, rows: int, block: int) -> None:
        self.fx, self.fy, self.tmp, self.ixf, self.iyf = (np.empty((rows, block)) for _ in range(5))
        self.t = np.empty((rows - 1, block))
        self.beside = np.empty((rows - 1, block), dtype=bool)
        self.ix, self.cell = (np.empty((rows, block), dtype=np.intp) for _ in range(2))
        self.corner, self.other = (np.empty((rows - 1, block), dtype=np.intp) for _ in range(2))
        self.cost = np.empty((rows, block), dtype=np.uint8)


def _outline_worst(flat: np.ndarray, w2: int, h2: int, poses: np.ndarray, outline: np.ndarray,
                   origin: Sequence[float], resolution: float, work: _Scratch, out: np.ndarray) -> None:
    """``out`` (N,) = the worst cost of the padded grid ``flat`` (h2 x w2) under the closed outline at each pose."""
    n = len(poses)
    fx, fy = _cell_coords(poses, outline, origin, resolution, work.fx[:, :n], work.fy[:, :n], work.tmp[:, :n])
    # clipped into the padded grid: a point off it reads unknown, so the pose is illegal whatever
    # cells its segments are said to cross (maximum/minimum: np.clip's Python wrapper costs more here)
    np.minimum(np.maximum(fx, 0.0, out=fx), w2 - 1e-6, out=fx)
    np.minimum(np.maximum(fy, 0.0, out=fy), h2 - 1e-6, out=fy)
    ixf, iyf = np.floor(fx, out=work.ixf[:, :n]), np.floor(fy, out=work.iyf[:, :n])
    beside = _corner_beside(fx, fy, ixf, iyf, work.t[:, :n], work.tmp[1:, :n], work.beside[:, :n])
    ix, cell = work.ix[:, :n], work.cell[:, :n]
    np.copyto(ix, ixf, casting="unsafe")
    np.copyto(cell, iyf, casting="unsafe")
    cell *= w2  # row starts, then the cells themselves
    corner, other = work.corner[:, :n], work.other[:, :n]
    np.add(cell[1:], ix[:-1], out=corner)
    np.copyto(corner, np.add(cell[:-1], ix[1:], out=other), where=beside)
    cell += ix
    cost = work.cost[:, :n]
    flat.take(cell, out=cost, mode="clip")  # (indices in range: clip mode only skips a buffered copy)
    np.max(cost, axis=0, out=out)
    np.maximum(out, flat.take(corner, out=cost[1:], mode="clip").max(axis=0), out=out)


@jit
def pose_outline_cost(flat: np.ndarray, w2: int, h2: int, x: float, y: float, c: float, s: float,
                      ux: np.ndarray, uy: np.ndarray, ox: float, oy: float,
                      inv: float) -> int:  # pragma: no cover - compiled (its Python twin is tested)
    """The compiled ``footprint_cost`` of a polygon at one pose ``(x, y)`` with yaw cosine/sine ``c``/``s``.

    ``_cell_coords`` + ``_outline_worst`` + the final reduction, one outline point at a time, each
    float operation in the numpy path's order (so every cell is the same); it stops at the first
    lethal or unknown cell (the pose is illegal whatever else it crosses). ``flat``: the padded
    grid (``padded_grid``, h2 x w2) raveled; ``ux``, ``uy``: the closed outline in cells. Returns
    -1 or the worst cost. A kernel for other kernels (the controller's rollout cost) too.
    """
    cx = (x - ox) * inv
    cy = (y - oy) * inv
    if not (cx >= 0 and cx < w2 - 2 and cy >= 0 and cy < h2 - 2):
        return -1
    centre = int(flat[(int(np.floor(cy)) + 1) * w2 + int(np.floor(cx)) + 1])
    bx, by = cx + 1.0, cy + 1.0  # the padded grid's frame, as _cell_coords
    xmax, ymax = w2 - 1e-6, h2 - 1e-6
    px = min(max(c * ux[0] - s * uy[0] + bx, 0.0), xmax)
    py = min(max(s * ux[0] + c * uy[0] + by, 0.0), ymax)
    pixf, piyf = np.floor(px), np.floor(py)  # (np.floor: a float, as numpy's)
    pix, piy = int(pixf), int(piyf)
    worst = int(flat[piy * w2 + pix])
    for i in range(1, ux.shape[0]):
        fx = min(max(c * ux[i] - s * uy[i] + bx, 0.0), xmax)
        fy = min(max(s * ux[i] + c * uy[i] + by, 0.0), ymax)
        ixf, iyf = np.floor(fx), np.floor(fy)
        ix, iy = int(ixf), int(iyf)
        # The corner cell between points i - 1 and i (_corner_beside), without a branch on the
        # step (those mispredict half the time): after a straight step either candidate is point
        # i - 1's or point i's own cell, already in ``worst``, so only a diagonal step's pick
        # matters, and there dx != 0. (A vertical step's 0/0 or x/0 is kept out of the division.)
        dx = fx - px
        t = (max(pixf, ixf) - px) / (dx if dx != 0.0 else 1.0)
        beside = np.floor((fy - py) * t + py) == piyf
        corner = piy * w2 + ix if beside else iy * w2 + pix
        worst = max(worst, int(flat[iy * w2 + ix]), int(flat[corner]))
        if worst >= LETHAL_OBSTACLE:
            return -1
        px, py, pixf, piyf, pix, piy = fx, fy, ixf, iyf, ix, iy
    if worst >= LETHAL_OBSTACLE:  # (an outline of one point)
        return -1
    return max(worst, centre)


@jit
def _outline_cost_kernel(flat: np.ndarray, w2: int, h2: int, poses: np.ndarray, cos_t: np.ndarray,
                         sin_t: np.ndarray, ux: np.ndarray, uy: np.ndarray, ox: float, oy: float, inv: float,
                         out: np.ndarray) -> None:  # pragma: no cover - compiled (its Python twin is tested)
    """``out`` (N,) int32 = ``pose_outline_cost`` at each of (N, 3) poses (``cos_t``, ``sin_t`` of their yaws)."""
    for n in range(poses.shape[0]):
        out[n] = pose_outline_cost(flat, w2, h2, float(poses[n, 0]), float(poses[n, 1]), float(cos_t[n]),
                                   float(sin_t[n]), ux, uy, ox, oy, inv)


def _warm_up() -> None:
    """Compile (or load) the kernel on the argument types ``footprint_cost`` passes."""
    footprint_cost(padded_grid(np.zeros((4, 4), np.uint8)), (0.0, 0.0), 0.05, np.array([[0.1, 0.1, 0.0]]),
                   np.array([[-0.02, -0.02], [-0.02, 0.02], [0.02, 0.02], [0.02, -0.02]]))


register_warm_up("footprint.outline_cost", _warm_up)


def _warm_up_cells() -> None:
    """Compile (or load) ``footprint_cells``' kernel on the argument types the costmap passes."""
    footprint_cells(np.array([[-0.02, -0.02], [-0.02, 0.02], [0.02, 0.02], [0.02, -0.02]]), (0.1, 0.1, 0.0),
                    (0.0, 0.0), 0.05, (4, 4))


register_warm_up("footprint.cells", _warm_up_cells)
