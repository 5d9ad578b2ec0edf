"""navfn-like global planner on an exact 8-connected Dijkstra (ROS-free).

Costs follow navfn (navfn.h / navfn.cpp ``setCostmap``): a costmap value ``v < 253`` becomes
``COST_NEUTRAL + COST_FACTOR * v`` = ``50 + 0.8 v`` (truncated), 253 and 254 are impassable, and
255 (unknown) costs 253 when ``allow_unknown`` else is impassable. The search
(:mod:`nimblenav.nav.dijkstra`: a numba kernel, or scikit-image's ``MCP_Geometric`` where numba is
missing or ``NIMBLENAV_NUMBA=0``; the same metric and exact both) runs Dijkstra on the 8-connected
grid with edge cost = mean of the two cell costs x step length (1 or sqrt 2), so the plan is the
least-cost 8-connected path; it is then shortened by line-of-sight pulls that never raise the
path's cost (navfn's gradient descent gives the same kind of smooth path), and resampled every
cell like navfn's output.

Speed (``bench/planner.py``, maze corner to corner, a plan after a costmap change: the search
settles about 88 k cells at 384x384, 1.5 M at 2000x2000). The search is a bucket queue (navfn's
costs span 50..253, so buckets of half the cheapest step are exact with O(1) queue operations),
and what follows it is compiled too, each kernel beside a numpy path that gives the same plan:
the smoothing (:func:`smooth_cells`, its line checks :func:`segment_costs`), the poses
(:func:`plan_poses`) and the refresh of the kept costs, which rewrites only the cells that changed;
:class:`GoalSearch` keeps one search per costmap shape reading the costs from one buffer, as navfn
keeps its arrays while the size is unchanged, and the traceback walks the search's own array.
Measured on a 2-core AMD EPYC (avx2, no avx512) shared with other jobs (load about 5), both paths
in the same runs, medians of three runs, with the line checks the only compiled part after the
search: 384x384 16.2 ms wall, 11.4 ms CPU (search alone 8.5 ms CPU) against 61.0 ms wall, 40.3 ms
CPU with the numpy path (MCP and numpy smoothing); 2000x2000 281 ms wall, 189 ms CPU (search 155
ms) against 1142 ms wall, 759 ms CPU: 3.5 to 4x faster. With the rest compiled (issue 18; the same
machine at load 3 to 4, three runs each alternating with that code, CPU medians ranged): 384x384
cold 8.4 to 9.3 ms against 10.7 to 15.5 (search alone 7.8 to 8.1), warm 0.6 against 2.4 to 4.1;
2000x2000 cold 156 to 164 ms against 177 to 186, warm 10.3 against 20 to 22; a robot replanning
on a 200x120 costmap 1.3 to 1.5 ms a plan against 2.2 to 2.3.
Kernels compile or load from numba's cache in about 1 s, once per process, before the first plan
(:func:`nimblenav.compiled.warm_up`). The issue's targets (10 ms and 200 ms) are now met in CPU
time at both sizes on this loaded machine, and in wall time in its quieter runs.

``coarse_factor > 1`` (opt-in; the default is the exact search) first plans on a grid
``coarse_factor`` times coarser whose blocks are passable only when wholly free, then runs scipy's
Dijkstra on the fine cells of a corridor around that coarse path, trying ``coarse_factor / 2``
and finally the exact search when a tier has no path: a plan is still found whenever one
exists, but passages narrower than about two blocks are invisible to the coarse tiers, so the
plan can detour (seen: +60 % cost on cluttered random grids). It is several times faster on
large open maps; the benchmark prints both.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import List, Optional, Tuple, Union

import cv2
import numpy as np

from nimblenav.compiled import Scalar, enabled, jit, register_warm_up
from nimblenav.nav.costmap import FREE_SPACE, INSCRIBED_INFLATED_OBSTACLE, NO_INFORMATION, Costmap
from nimblenav.nav.dijkstra import CompiledSearch, make_search, shortest_path
from nimblenav.nav.params import CostmapParams, NavfnParams

COST_NEUTRAL = 50
COST_FACTOR = 0.8
COST_UNKNOWN_NAVFN = 253  # navfn's COST_OBS - 1


def navfn_lut(allow_unknown: bool = True) -> np.ndarray:
    """navfn's traversal cost for each costmap value 0..255 (float, ``inf`` = impassable)."""
    v = np.arange(256, dtype=np.float64)
    lut = np.floor(COST_NEUTRAL + COST_FACTOR * v)
    lut[INSCRIBED_INFLATED_OBSTACLE:] = np.inf
    if allow_unknown:
        lut[NO_INFORMATION] = COST_UNKNOWN_NAVFN
    return lut


_LUTS = {flag: navfn_lut(flag).reshape(1, 256) for flag in (False, True)}  # built once: cv2.LUT's table


def navfn_cost_grid(costs: np.ndarray, allow_unknown: bool = True, out: Optional[np.ndarray] = None) -> np.ndarray:
    """navfn's per-cell traversal cost (float, ``inf`` = impassable) from costmap values.

    One table look-up per cell (:func:`navfn_lut`, OpenCV's ``LUT``); ``out`` (C-contiguous float64,
    same shape) receives it in place, as the planner's search reads its costs from a kept buffer.
    """
    c = np.asarray(costs)
    if c.ndim != 2:
        raise ValueError(f"costs must be a 2-D grid, got shape {c.shape}")
    if c.dtype != np.uint8:
        if c.size and (c.min() < 0 or c.max() > 255):
            raise ValueError(f"costmap values must lie in 0..255, got {c.min()}..{c.max()}")
        c = c.astype(np.uint8)
    c = np.ascontiguousarray(c)
    if out is None:
        out = np.empty(c.shape, dtype=np.float64)
    elif out.shape != c.shape or out.dtype != np.float64 or not out.flags.c_contiguous:
        raise ValueError(f"out must be C-contiguous float64 of shape {c.shape}, got {out.dtype} {out.shape}")
    if c.size:
        res = cv2.LUT(c, _LUTS[bool(allow_unknown)], dst=out)
        if res is not out:  # OpenCV allocated anew (it should not for a matching dst): keep the contract
            out[...] = res
    return out


def path_cost(cost_grid: np.ndarray, cells: np.ndarray) -> float:
    """Cost of an 8-connected cell path under MCP_Geometric's metric (mean cost x step length)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(cells) < 2:
        return 0.0
    c = cost_grid[cells[:, 0], cells[:, 1]]
    step = np.hypot(*np.diff(cells, axis=0).T)
    return float(np.sum(0.5 * (c[:-1] + c[1:]) * step))


class GoalSearch:
    """Dijkstra from a goal on one navfn cost grid, kept so later plans on the same grid reuse it.

    The search (:mod:`nimblenav.nav.dijkstra`: the compiled kernel, or scikit-image's MCP where
    numba is missing or turned off; ``compiled`` forces one) is built once per shape and reads
    the costs from this object's own buffer (:attr:`cost_grid`, C order); :meth:`set_costs` writes
    a changed costmap into that buffer, as navfn keeps its arrays while the size is unchanged.
    move_base plans many times on an unchanged costmap too (the ``make_plan`` tolerance rings,
    replanning at ``planner_frequency``): the last propagation is kept for those.

    navfn's ``clearRobotCell`` (the robot's own cell costs as free) is applied without touching
    the grid, so the grid, and the search, do not depend on the start: the propagation from the
    goal stops once every passable neighbour ``n`` of the start is settled, and the plan is
    ``start -> n*`` with ``n*`` minimising ``edge(start, n) + D(n)``. That equals the least-cost
    path on the grid with the start cell set to free (an optimal path leaves the start once; a
    ``D(n)`` through the start is never the minimum, since cutting its loop is cheaper). A later
    start whose neighbours are all settled (a finite cost is final in both searches) is answered
    from the same propagation (traceback only).
    """

    def __init__(self, cost_grid: np.ndarray, compiled: Optional[bool] = None) -> None:
        grid = np.asarray(cost_grid, dtype=np.float64)
        if grid.ndim != 2 or grid.size == 0:
            raise ValueError(f"cost_grid must be a non-empty 2-D array, got shape {grid.shape}")
        self._costs = np.array(grid, dtype=np.float64, order="C")  # own copy: callers keep theirs
        self._search = make_search(self._costs, compiled)
        self._forget()

    @property
    def compiled(self) -> bool:
        """Whether the compiled kernel searches (else scikit-image's MCP)."""
        return isinstance(self._search, CompiledSearch)

    @property
    def cost_grid(self) -> np.ndarray:
        """The navfn costs searched (rows, cols); edit only through :meth:`set_costs`."""
        return self._costs

    def set_costs(self, cost_grid: Optional[np.ndarray] = None) -> None:
        """Search new costs of the same shape from now on (``None``: :attr:`cost_grid` was written in place)."""
        if cost_grid is not None:
            grid = np.asarray(cost_grid)
            if grid.shape != self._costs.shape:
                raise ValueError(f"set_costs needs the shape {self._costs.shape}, got {grid.shape}: "
                                 "build a new GoalSearch for a resized costmap")
            np.copyto(self._costs, grid)
        self._search.costs_changed()
        self._forget()

    def _forget(self) -> None:
        self._goal: Optional[Tuple[int, int]] = None
        self._cum: Optional[np.ndarray] = None  # the last propagation's costs (finite: settled, final)
        self._trace: Optional[np.ndarray] = None  # its traceback (dijkstra's flat contract)
        self._complete = False  # it ran out of cells (an end unreachable): every reachable cell is settled

    def _walk(self, cell: Tuple[int, int]) -> np.ndarray:
        """(N, 2) [row, col] cells from ``cell`` back to the goal along the last propagation's tree.

        ``RuntimeError`` if the walk leaves the tree (``cell`` was never reached).
        """
        assert self._trace is not None
        return self._search.walk(self._trace, cell)

    def _neighbours(self, start: Tuple[int, int]) -> List[Tuple[Tuple[int, int], float, float]]:
        """The passable 8-neighbours of ``start``: ``(cell, step length, cell cost)`` (Python floats)."""
        h, w = self._costs.shape
        out = []
        for dr, dc in _OFFSETS:
            r, c = start[0] + dr, start[1] + dc
            if 0 <= r < h and 0 <= c < w:
                cost = self._costs.item(r, c)  # a Python float: numpy scalars are slow to read and add
                if math.isfinite(cost):
                    out.append(((r, c), math.hypot(dr, dc), cost))
        return out

    def plan(self, start: Tuple[int, int], goal: Tuple[int, int],
             start_cost: float = COST_NEUTRAL + COST_FACTOR * FREE_SPACE) -> Optional[np.ndarray]:
        """Least-cost (N, 2) [row, col] path start -> goal, the start cell costing ``start_cost``; or None."""
        h, w = self._costs.shape
        for name, cell in (("start", start), ("goal", goal)):
            if not (0 <= cell[0] < h and 0 <= cell[1] < w):
                raise ValueError(f"the {name} cell {cell} is outside the {h}x{w} grid")
        start, goal = (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1]))
        if not np.isfinite(self._costs[goal]):
            return None
        if start == goal:
            return np.asarray([start], dtype=np.int64)
        nbrs = self._neighbours(start)
        if not nbrs:
            return None
        cells = [n for n, _, _ in nbrs]
        reusable = (self._goal == goal and self._cum is not None
                    and (self._complete or all(math.isfinite(self._cum.item(*n)) for n in cells)))
        if not reusable:
            fresh, trace = self._search.run(goal, cells)  # valid until the search's next run
            self._goal, self._cum, self._trace = goal, fresh, trace
            self._complete = not all(math.isfinite(fresh.item(*n)) for n in cells)
        cum = self._cum
        assert cum is not None
        totals = [cum.item(*n) + 0.5 * (start_cost + cost) * step for n, step, cost in nbrs]
        k = _first_min(totals)
        if not math.isfinite(totals[k]):
            return None
        tail = self._walk(nbrs[k][0])
        path = np.empty((len(tail) + 1, 2), dtype=np.int64)  # what vstack gave, without its list of arrays
        path[0] = start
        path[1:] = tail
        return path


def _first_min(values: List[float]) -> int:
    """``np.argmin(values)`` without building an array: the first least value, or the first NaN."""
    k = 0
    for i in range(1, len(values)):
        v, best = values[i], values[k]
        if v < best or (math.isnan(v) and not math.isnan(best)):  # argmin returns the first NaN
            k = i
    return k


def _coarse_corridor(cost_grid: np.ndarray, start: Tuple[int, int], goal: Tuple[int, int],
                     factor: int, margin: int) -> Optional[np.ndarray]:
    """Boolean fine-grid mask around a path found on a grid ``factor`` times coarser.

    A coarse block is passable only when all its cells are (its cost is their mean), so a coarse
    path always has a fine path inside it; the blocks holding the start and the goal are
    passable whatever else they hold. None when the coarse grid has no path (narrow passages).
    """
    h, w = cost_grid.shape
    hc, wc = -(-h // factor), -(-w // factor)
    padded = np.full((hc * factor, wc * factor), np.inf)
    padded[:h, :w] = cost_grid
    blocks = padded.reshape(hc, factor, wc, factor).swapaxes(1, 2).reshape(hc, wc, factor * factor)
    coarse = blocks.mean(axis=2)  # inf as soon as one cell is impassable
    cs, cg = (start[0] // factor, start[1] // factor), (goal[0] // factor, goal[1] // factor)
    coarse[cs] = cost_grid[start]
    coarse[cg] = cost_grid[goal]
    cpath = shortest_path(coarse, cs, cg)
    if cpath is None:
        return None
    cmask = np.zeros((hc, wc), dtype=np.uint8)
    cmask[cpath[:, 0], cpath[:, 1]] = 1
    if margin > 0:
        cmask = cv2.dilate(cmask, np.ones((2 * margin + 1, 2 * margin + 1), np.uint8))
    return np.repeat(np.repeat(cmask > 0, factor, axis=0), factor, axis=1)[:h, :w]


def plan_cells(cost_grid: np.ndarray, start: Tuple[int, int], goal: Tuple[int, int],
               coarse_factor: int = 0, corridor_margin: int = 1) -> Optional[np.ndarray]:
    """Least-cost cell path (rows, cols) from ``start`` to ``goal`` on a navfn cost grid, or None.

    ``coarse_factor`` 0 is the exact search; see the module docstring for the coarse tiers.
    """
    factor = coarse_factor
    # coarse tiers: factor, factor / 2, ... (a finer tier passes narrower corridors), then exact
    while factor and factor > 1:
        if min(cost_grid.shape) >= 8 * factor:
            mask = _coarse_corridor(cost_grid, start, goal, factor, corridor_margin)
            if mask is not None:
                path = _masked_dijkstra(cost_grid, mask, start, goal)
                if path is not None:
                    return path
        factor //= 2
    return shortest_path(cost_grid, start, goal)


_OFFSETS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def _masked_dijkstra(cost_grid: np.ndarray, mask: np.ndarray, start: Tuple[int, int],
                     goal: Tuple[int, int]) -> Optional[np.ndarray]:
    """Least-cost path inside ``mask`` with MCP_Geometric's metric, on a graph of the masked cells only.

    MCP's set-up cost grows with the whole array (about 13 ms at 384x384); a corridor holds a
    fraction of the cells, so scipy's C Dijkstra on just those cells is several times faster.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    keep = mask & np.isfinite(cost_grid)
    if not (keep[start] and keep[goal]):
        return None
    rows, cols = np.nonzero(keep)
    index = np.full(cost_grid.shape, -1, dtype=np.int64)
    index[rows, cols] = np.arange(len(rows))
    h, w = cost_grid.shape
    c = cost_grid[rows, cols]
    src, dst, wts = [], [], []
    for dr, dc in _OFFSETS:
        nr, nc = rows + dr, cols + dc
        ok = (nr >= 0) & (nr < h) & (nc >= 0) & (nc < w)
        nbr = np.full(len(rows), -1, dtype=np.int64)
        nbr[ok] = index[nr[ok], nc[ok]]
        ok = nbr >= 0
        src.append(np.nonzero(ok)[0])
        dst.append(nbr[ok])
        wts.append(0.5 * (c[ok] + c[nbr[ok]]) * math.hypot(dr, dc))
    n = len(rows)
    graph = csr_matrix((np.concatenate(wts), (np.concatenate(src), np.concatenate(dst))), shape=(n, n))
    g, s = int(index[goal]), int(index[start])
    dist, pred = dijkstra(graph, directed=True, indices=g, return_predecessors=True, min_only=False)
    if not np.isfinite(dist[s]):
        return None
    order = [s]
    while order[-1] != g:
        order.append(int(pred[order[-1]]))
    k = np.asarray(order)
    return np.column_stack((rows[k], cols[k]))


def segment_costs(cost_grid: np.ndarray, a: np.ndarray, b: np.ndarray, compiled: Optional[bool] = None) -> np.ndarray:
    """Straight-line cost of each segment ``a[k] -> b[k]`` ((K, 2) cells): mean sampled cost x length.

    Every segment is sampled at least twice per cell along its longer axis; ``inf`` when a sample
    is impassable. The compiled kernel (where :func:`nimblenav.compiled.enabled`, or ``compiled``)
    walks each segment's samples; the numpy path takes all segments in one batch (ragged sample
    counts, one gather, ``np.add.reduceat`` per segment). Both do each sample's float operations
    in the same order, so they pick the same cells; their sums may differ in the last bit where
    the costs are not whole numbers (navfn's are).
    """
    a = np.ascontiguousarray(a, dtype=np.int64).reshape(-1, 2)
    d = np.ascontiguousarray(b, dtype=np.int64).reshape(-1, 2) - a
    if len(d) == 0:
        return np.zeros(0)
    grid = np.ascontiguousarray(cost_grid, dtype=np.float64)
    h, w = grid.shape
    ends = np.concatenate((a, a + d))
    if ends.min() < 0 or ends[:, 0].max() >= h or ends[:, 1].max() >= w:
        raise ValueError(f"segment ends must be cells of the {h}x{w} grid")
    if enabled() if compiled is None else compiled:
        out = np.empty(len(d))
        _segment_costs_kernel(grid.reshape(-1), w, a, d, out)
        return out
    m = 2 * np.abs(d).max(axis=1) + 1  # samples per segment (>= 1)
    starts = np.concatenate(([0], np.cumsum(m)[:-1]))
    seg = np.repeat(np.arange(len(d)), m)
    t = (np.arange(int(m.sum())) - starts[seg]) / np.maximum(m - 1, 1)[seg]
    # rows and columns apart and one flat gather: about 2.5x faster than (K, 2) points
    rows = np.rint(a[seg, 0] + t * d[seg, 0])
    cols = np.rint(a[seg, 1] + t * d[seg, 1])
    flat = (rows * w + cols).astype(np.intp)
    c: np.ndarray = np.take(grid.reshape(-1), flat)
    # samples are uniform along each line, so their mean is the line's mean cost
    return np.add.reduceat(c, starts) / m * np.hypot(d[:, 0], d[:, 1])


@jit
def _segment_cost(flat: np.ndarray, w: int, r0: Scalar, c0: Scalar, r1: Scalar,
                  c1: Scalar) -> float:  # pragma: no cover - compiled (the numpy path is its twin)
    """One segment's :func:`segment_costs` on a flat grid ``w`` columns wide: the samples' mean x length.

    The one copy of the compiled line check, shared by :func:`_segment_costs_kernel` and the
    smoothing's kernel, so both sum the same samples in the same order.
    """
    d0, d1 = r1 - r0, c1 - c0
    m = 2 * max(abs(d0), abs(d1)) + 1
    denom = max(m - 1, 1)
    total = 0.0
    for j in range(m):
        t = j / denom
        r = np.rint(r0 + t * d0)
        c = np.rint(c0 + t * d1)
        total += flat[int(r * w + c)]
    return total / m * math.hypot(d0, d1)


@jit
def _segment_costs_kernel(flat: np.ndarray, w: int, a: np.ndarray, d: np.ndarray,
                          out: np.ndarray) -> None:  # pragma: no cover - compiled (the numpy path is its twin)
    """``segment_costs``' compiled path: ``out[k]`` for the segment ``a[k] -> a[k] + d[k]`` of a flat grid."""
    for k in range(a.shape[0]):
        r0, c0 = int(a[k, 0]), int(a[k, 1])
        out[k] = _segment_cost(flat, w, r0, c0, r0 + int(d[k, 0]), c0 + int(d[k, 1]))


def _warm_up() -> None:
    """Compile (or load) ``segment_costs``' kernel on the argument types it passes."""
    segment_costs(np.full((2, 3), 50.0), np.array([[0, 0]]), np.array([[1, 2]]), compiled=True)


register_warm_up("planner.segment_costs", _warm_up)


def smooth_cells(cost_grid: np.ndarray, cells: np.ndarray, epsilon: float = 5.0, reach: int = 4,
                 max_rounds: int = 1, compiled: Optional[bool] = None) -> np.ndarray:
    """Pull the 8-connected path taut with straight segments that never cost more than the path.

    OpenCV's Douglas-Peucker (``approxPolyDP``, ``epsilon`` cells) proposes the vertices; each
    segment whose straight line costs more than the path it replaces (e.g. a corner cut into the
    inflation) is split at its middle path cell, all segments checked in one batch per round,
    until every segment passes (a one-cell step is the path itself, so this ends). Up to
    ``max_rounds`` rounds then skip vertices: from each kept vertex to the farthest of the next
    ``reach`` whose straight line costs no more than the path between them.

    ``compiled`` (None: :func:`nimblenav.compiled.enabled`) picks the compiled kernel
    (:func:`_smooth_kernel`: everything after ``approxPolyDP``, which numba cannot call, in one
    call) or the numpy path (:func:`_smooth_cells_numpy`, its line checks on :func:`segment_costs`'
    numpy path). Both return the same vertices: the kernel sums each line's samples and the
    path's cumulative cost in the numpy path's order (:func:`_segment_cost` is the compiled
    ``segment_costs``), and its split and pull rounds keep the same set (each segment's test is
    independent of the batch it is in).
    """
    use_kernel = enabled() if compiled is None else compiled
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(cells) <= 2:
        return cells.astype(float)
    if use_kernel and reach >= 0:  # a negative reach: the numpy path's error
        grid = np.ascontiguousarray(cost_grid, dtype=np.float64)
        cells = np.ascontiguousarray(cells)
        approx = cv2.approxPolyDP(cells[:, ::-1].astype(np.int32).reshape(-1, 1, 2), epsilon, False).reshape(-1, 2)
        out: np.ndarray = _smooth_kernel(grid.reshape(-1), grid.shape[0], grid.shape[1], cells, approx,
                                         int(reach), int(max_rounds))
        if len(out):
            return out
        # a cell off the grid: the numpy path fails (or wraps a negative index) as it always did
    return _smooth_cells_numpy(cost_grid, cells, epsilon, reach, max_rounds, use_kernel)


def _smooth_cells_numpy(cost_grid: np.ndarray, cells: np.ndarray, epsilon: float, reach: int,
                        max_rounds: int, compiled: Optional[bool]) -> np.ndarray:
    """:func:`smooth_cells`' numpy path: numpy glue, each round's line checks in one :func:`segment_costs` batch.

    ``compiled`` picks :func:`segment_costs`' path (the kernel's twin when True, which is how
    the tests compare the kernel with this code on costs that are not whole numbers).
    """
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    n = len(cells)
    if n <= 2:
        return cells.astype(float)
    c = cost_grid[cells[:, 0], cells[:, 1]]
    step = np.hypot(*np.diff(cells, axis=0).T)
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (c[:-1] + c[1:]) * step)))
    approx = cv2.approxPolyDP(cells[:, ::-1].astype(np.int32).reshape(-1, 1, 2), epsilon, False).reshape(-1, 2)
    # back from the kept points to their path indices (a least-cost path visits each cell once)
    w = int(cells[:, 1].max()) + 1
    lin = cells[:, 0] * w + cells[:, 1]
    order = np.argsort(lin, kind="stable")
    keep_lin = approx[:, 1].astype(np.int64) * w + approx[:, 0]
    idx = np.unique(np.concatenate(([0, n - 1], order[np.searchsorted(lin[order], keep_lin)])))
    # only the halves of the segments that failed are checked again: a segment that passed stays
    i, j = idx[:-1], idx[1:]
    added = []
    while len(i):
        passes = segment_costs(cost_grid, cells[i], cells[j], compiled) <= (cum[j] - cum[i]) * (1 + 1e-9)
        bad = ((j - i) > 1) & ~passes
        i, j = i[bad], j[bad]
        mid = (i + j) // 2
        added.append(mid)
        i, j = np.concatenate((i, mid)), np.concatenate((mid, j))
    idx = np.union1d(idx, np.concatenate(added))
    # then pull taut: from each kept vertex jump to the farthest of the next ``reach`` vertices
    # whose straight line costs no more than the path between them (all chords in one batch)
    for _ in range(max_rounds):
        nv = len(idx)
        if nv <= 2:
            break
        ii, mm = np.meshgrid(np.arange(nv), np.arange(2, reach + 1), indexing="ij")
        sel = ii + mm < nv
        ii, jj = ii[sel], ii[sel] + mm[sel]
        i, j = idx[ii], idx[jj]
        ok = np.zeros((nv, reach + 1), dtype=bool)
        ok[ii, jj - ii] = segment_costs(cost_grid, cells[i], cells[j], compiled) <= (cum[j] - cum[i]) * (1 + 1e-9)
        far = np.where(ok.any(axis=1), reach - np.argmax(ok[:, ::-1], axis=1), 1).tolist()
        kept, v = [0], 0
        while v < nv - 1:
            v = min(v + far[v], nv - 1)
            kept.append(v)
        if len(kept) == nv:
            break
        idx = idx[kept]
    return cells[idx].astype(float)


@jit
def _smooth_kernel(flat: np.ndarray, h: int, w: int, cells: np.ndarray, approx: np.ndarray, reach: int,
                   max_rounds: int) -> np.ndarray:  # pragma: no cover - compiled (the numpy path is its twin)
    """:func:`smooth_cells`' compiled path on a flat ``h`` x ``w`` grid: the vertices, (K, 2) float.

    ``approx`` is ``approxPolyDP``'s (x, y) points (int32). Returns an empty array when a cell
    is off the grid (the caller takes the numpy path, which says so). Every float operation is
    the numpy path's, in its order: the cumulative cost is a sequential ``cumsum``, a line's cost
    is :func:`_segment_cost`; the rounds test each segment once, as the batches do.
    """
    n = cells.shape[0]
    for k in range(n):
        if not (0 <= cells[k, 0] < h and 0 <= cells[k, 1] < w):
            return np.empty((0, 2))
    cum = _path_cumulative_costs(flat, w, cells)
    keep = _approx_indices(cells, approx)
    idx = np.empty(n, dtype=np.int64)
    _split_failing(flat, w, cells, cum, keep, idx)
    nv = _pull_taut(flat, w, cells, cum, idx, _kept(keep, idx), reach, max_rounds)
    out = np.empty((nv, 2))
    for k in range(nv):
        out[k, 0] = cells[idx[k], 0]
        out[k, 1] = cells[idx[k], 1]
    return out


@jit
def _kept(keep: np.ndarray, idx: np.ndarray) -> int:  # pragma: no cover - compiled (numpy twin: np.nonzero)
    """Write the indices where ``keep`` is set into ``idx``, ascending (``np.unique``'s order); returns how many."""
    nv = 0
    for k in range(keep.shape[0]):
        if keep[k]:
            idx[nv] = k
            nv += 1
    return nv


@jit
def _split_failing(flat: np.ndarray, w: int, cells: np.ndarray, cum: np.ndarray, keep: np.ndarray,
                   idx: np.ndarray) -> None:  # pragma: no cover - compiled (numpy twin: _smooth_cells_numpy)
    """Split every segment between kept vertices whose line fails at its middle path cell, until all pass.

    Marks the middles in ``keep``; ``idx`` is scratch. A stack instead of the numpy path's
    batches: the same segments are tested, each once (pending segments are disjoint, so at most
    ``n - 1`` of them).
    """
    n = cells.shape[0]
    nv = _kept(keep, idx)
    lo = np.empty(n, dtype=np.int64)
    hi = np.empty(n, dtype=np.int64)
    top = 0
    for k in range(nv - 1):
        lo[top], hi[top] = idx[k], idx[k + 1]
        top += 1
    while top > 0:
        top -= 1
        i, j = lo[top], hi[top]
        if j - i > 1 and not _line_passes(flat, w, cells, cum, i, j):
            mid = (i + j) // 2
            keep[mid] = True
            lo[top], hi[top] = i, mid
            lo[top + 1], hi[top + 1] = mid, j
            top += 2


@jit
def _pull_taut(flat: np.ndarray, w: int, cells: np.ndarray, cum: np.ndarray, idx: np.ndarray, nv: int,
               reach: int, max_rounds: int) -> int:  # pragma: no cover - compiled (numpy twin: _smooth_cells_numpy)
    """Up to ``max_rounds`` rounds from each kept vertex to the farthest of the next ``reach`` whose line passes.

    ``idx[:nv]`` are the vertices (path indices), rewritten in place; returns how many remain.
    Only the chords from the vertices kept are tested (the numpy path tests all of them and
    uses these), the farthest first.
    """
    nxt = np.empty(nv, dtype=np.int64)
    for _ in range(max_rounds):
        if nv <= 2:
            break
        nxt[0] = idx[0]
        nk, v = 1, 0
        while v < nv - 1:
            far = 1
            for m in range(min(reach, nv - 1 - v), 1, -1):
                if _line_passes(flat, w, cells, cum, idx[v], idx[v + m]):
                    far = m
                    break
            v = min(v + far, nv - 1)
            nxt[nk] = idx[v]
            nk += 1
        if nk == nv:
            break
        idx[:nk] = nxt[:nk]
        nv = nk
    return nv


@jit
def _path_cumulative_costs(flat: np.ndarray, w: int,
                           cells: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled (numpy twin: np.cumsum)
    """The cost of the path up to each cell (mean cost x step length per step), summed as ``np.cumsum`` does."""
    n = cells.shape[0]
    cum = np.empty(n)
    cum[0] = 0.0
    prev = flat[cells[0, 0] * w + cells[0, 1]]
    for k in range(1, n):
        cur = flat[cells[k, 0] * w + cells[k, 1]]
        step = 0.5 * (prev + cur) * _step_length(cells[k, 0] - cells[k - 1, 0], cells[k, 1] - cells[k - 1, 1])
        # cumsum's first term is the step itself (not 0.0 + step, which would turn -0.0 into 0.0)
        cum[k] = step if k == 1 else cum[k - 1] + step
        prev = cur
    return cum


_DIAGONAL = float(np.hypot(1.0, 1.0))  # the numpy path's diagonal step length (libm's hypot)


@jit
def _step_length(dr: int, dc: int) -> float:  # pragma: no cover - compiled (numpy twin: np.hypot)
    """``hypot(dr, dc)``, an 8-connected step's length without the libm call (a path is mostly such steps)."""
    if abs(dr) <= 1 and abs(dc) <= 1:
        return _DIAGONAL if dr != 0 and dc != 0 else float(abs(dr) + abs(dc))
    return math.hypot(dr, dc)


@jit
def _approx_indices(cells: np.ndarray,
                    approx: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled (numpy twin: _smooth_cells_numpy)
    """Mask of the path indices that ``approxPolyDP`` kept, and both ends.

    A kept point maps to the first path index at that cell, as the numpy path's stable sort
    and left ``searchsorted`` do (a least-cost path visits each cell once; other paths may not):
    the kept cells are bits of a bitmap over the path's bounding box, and one pass along the path
    takes each bit at its first index and clears it (a sort of the whole path, as numpy does,
    took most of this kernel's time on long paths).
    """
    n = cells.shape[0]
    r0, r1, c0, c1 = cells[0, 0], cells[0, 0], cells[0, 1], cells[0, 1]
    for k in range(1, n):
        r0, r1 = min(r0, cells[k, 0]), max(r1, cells[k, 0])
        c0, c1 = min(c0, cells[k, 1]), max(c1, cells[k, 1])
    bw = c1 - c0 + 1
    bits = np.zeros(((r1 - r0 + 1) * bw + 63) // 64, dtype=np.int64)
    for p in range(approx.shape[0]):
        r, c = np.int64(approx[p, 1]), np.int64(approx[p, 0])
        if r0 <= r <= r1 and c0 <= c <= c1:  # approxPolyDP keeps input points: always inside
            b = (r - r0) * bw + (c - c0)
            bits[b >> 6] |= np.int64(1) << (b & 63)
    keep = np.zeros(n, dtype=np.bool_)
    keep[0] = True
    keep[n - 1] = True
    for k in range(n):
        b = (cells[k, 0] - r0) * bw + (cells[k, 1] - c0)
        bit = np.int64(1) << (b & 63)
        if bits[b >> 6] & bit:
            keep[k] = True
            bits[b >> 6] &= ~bit  # later visits of the cell are not its first
    return keep


@jit
def _line_passes(flat: np.ndarray, w: int, cells: np.ndarray, cum: np.ndarray, i: Scalar,
                 j: Scalar) -> bool:  # pragma: no cover - compiled (numpy twin: _smooth_cells_numpy)
    """Whether the straight line from path cell ``i`` to ``j`` costs no more than the path between them.

    The numpy path's test, ``<=`` with its slack: a NaN bound (the path through ``inf`` cells)
    fails, so callers negate this rather than test ``>``.
    """
    line = _segment_cost(flat, w, cells[i, 0], cells[i, 1], cells[j, 0], cells[j, 1])
    return line <= (cum[j] - cum[i]) * (1 + 1e-9)


def _warm_up_smoothing() -> None:
    """Compile (or load) :func:`smooth_cells`' kernel on the argument types the planner passes."""
    grid = np.full((3, 4), 50.0)
    grid[1, 1:3] = 200.0
    smooth_cells(grid, np.array([[0, 0], [1, 0], [2, 1], [2, 2], [1, 3]]), compiled=True)


register_warm_up("planner.smooth_cells", _warm_up_smoothing)


def resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` along a polyline, end points kept."""
    pts = np.asarray(points, dtype=float)
    if len(pts) < 2:
        return pts
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s = np.concatenate(([0.0], np.cumsum(seg)))
    if s[-1] == 0:
        return pts[:1]
    n = max(2, int(math.ceil(s[-1] / spacing)) + 1)
    t = np.linspace(0.0, s[-1], n)
    return np.column_stack((np.interp(t, s, pts[:, 0]), np.interp(t, s, pts[:, 1])))


@dataclass
class PlanResult:
    """A plan as (N, 3) world poses ``x, y, yaw`` (start first, goal last), or why there is none."""

    poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    reason: str = ""

    @property
    def ok(self) -> bool:
        return len(self.poses) > 0


class NavfnPlanner:
    """``navfn/NavfnROS`` stand-in: ``make_plan(costmap, start, goal)`` with navfn's checks and texts."""

    def __init__(self, params: Optional[NavfnParams] = None, coarse_factor: int = 0, smooth: bool = True,
                 compiled: Optional[bool] = None) -> None:
        self.params = params or NavfnParams()
        self.coarse_factor = coarse_factor
        self.smooth = smooth
        self.compiled = compiled  # the search's and the smoothing's kernels: None = nimblenav.compiled decides
        self._lock = threading.Lock()  # the action thread and the plan services share the cache
        self._cached_costs: Optional[np.ndarray] = None
        self._cached_allow_unknown = self.params.allow_unknown
        self._search: Optional[GoalSearch] = None

    def _search_for(self, grid: np.ndarray) -> GoalSearch:
        """The search for this costmap: reused as is while its values (and allow_unknown) are unchanged.

        Comparing the values (about 0.1 ms at 384x384) rather than trusting a version number keeps
        callers free to pass any array, such as the node's copy with the robot's window cleared.
        A changed costmap of the same shape is written into the kept search (no MCP set-up); a
        new shape builds a new one. With the kernels (``compiled``), one pass compares the values
        and rewrites only the cells that changed (:func:`_update_costs_kernel`; a few hundred of
        a replanning robot's 24 k): the kept buffer always holds ``navfn_cost_grid`` of the kept
        copy (clearRobotCell's write is undone before the lock is released).
        """
        grid = np.asarray(grid, dtype=np.uint8)
        search = self._search
        cached = self._cached_costs
        kept = (search is not None and cached is not None and cached.shape == grid.shape
                and self._cached_allow_unknown == self.params.allow_unknown)
        if kept and (enabled() if self.compiled is None else self.compiled):
            assert search is not None and cached is not None
            lut = _LUTS[bool(self.params.allow_unknown)].reshape(-1)
            if _update_costs_kernel(cached.reshape(-1), np.ascontiguousarray(grid).reshape(-1), lut,
                                    search.cost_grid.reshape(-1)):
                search.set_costs()
            return search
        if kept and np.array_equal(cached, grid):
            assert search is not None
            return search
        self._cached_costs = None  # until the search holds these costs (an exception leaves no stale cache)
        if search is not None and search.cost_grid.shape == grid.shape:
            navfn_cost_grid(grid, self.params.allow_unknown, out=search.cost_grid)
            search.set_costs()
        else:
            search = self._search = GoalSearch(navfn_cost_grid(grid, self.params.allow_unknown), self.compiled)
        self._cached_costs = grid.copy()
        self._cached_allow_unknown = self.params.allow_unknown
        return search

    def make_plan(self, costmap: Costmap, start: Tuple[float, float, float], goal: Tuple[float, float, float],
                  costs: Optional[np.ndarray] = None) -> PlanResult:
        """Plan from ``start`` to ``goal`` (world poses in the costmap frame) on ``costs`` (default: the master)."""
        grid = costmap.costs if costs is None else costs
        ends = _endpoint_cells(costmap, grid, start, goal)
        if isinstance(ends, str):
            return PlanResult(reason=ends)
        s, g = ends
        with self._lock:
            if self.coarse_factor > 1:
                cost_grid = navfn_cost_grid(grid, self.params.allow_unknown)
                # clearRobotCell: the robot's own cell is free whatever the sensors say.
                cost_grid[s[1], s[0]] = COST_NEUTRAL + COST_FACTOR * FREE_SPACE
                cells = plan_cells(cost_grid, (s[1], s[0]), (g[1], g[0]), self.coarse_factor)
            else:
                search = self._search_for(grid)
                # clearRobotCell (the robot's own cell is free) is the search's start cost; the
                # smoothing sees it too, on a cost grid restored afterwards for the next plan
                cells = search.plan((s[1], s[0]), (g[1], g[0]))
                cost_grid = search.cost_grid
                saved = cost_grid[s[1], s[0]]
                cost_grid[s[1], s[0]] = COST_NEUTRAL + COST_FACTOR * FREE_SPACE
            try:
                if cells is not None:
                    pts = smooth_cells(cost_grid, cells, compiled=self.compiled) if self.smooth else cells.astype(float)
            finally:
                if self.coarse_factor <= 1:
                    cost_grid[s[1], s[0]] = saved
        if cells is None:
            return PlanResult(reason=f"No path found from ({start[0]:.2f}, {start[1]:.2f}) to "
                                     f"({goal[0]:.2f}, {goal[1]:.2f}).")
        return PlanResult(poses=plan_poses(costmap, pts, start, goal, self.compiled))


def plan_poses(costmap: Costmap, pts: np.ndarray, start: Tuple[float, float, float],
               goal: Tuple[float, float, float], compiled: Optional[bool] = None) -> np.ndarray:
    """The plan's (N, 3) world poses from its (K, 2) [row, col] vertices: one point per cell, like navfn's path.

    The polyline is resampled every cell (:func:`resample`), taken to cell centres in the
    costmap's frame with the exact ``start`` and ``goal`` positions at its ends, and each pose
    faces the next (:func:`poses_along`). ``compiled`` (None: :func:`nimblenav.compiled.enabled`)
    takes :func:`_resampled_poses` for all but the headings, which stay numpy's ``arctan2`` (a
    SIMD build may round it unlike libm's), called on the same arrays, so both paths return
    the same poses.
    """
    res = costmap.resolution
    if enabled() if compiled is None else compiled:
        out, d = _resampled_poses(np.ascontiguousarray(pts, dtype=np.float64), 1.0, float(costmap.origin[0]),
                                  float(costmap.origin[1]), float(res), float(start[0]), float(start[1]),
                                  float(goal[0]), float(goal[1]))
        if len(out):
            out[:-1, 2] = np.arctan2(d[:, 1], d[:, 0])
            out[-1, 2] = goal[2]
            return out
        # fewer than two distinct points, or a non-finite one: the numpy path's answer
    pts = resample(pts, 1.0)
    xy = np.column_stack((costmap.origin[0] + (pts[:, 1] + 0.5) * res, costmap.origin[1] + (pts[:, 0] + 0.5) * res))
    xy[0] = start[:2]
    xy[-1] = goal[:2]
    return poses_along(xy, goal[2])


@jit
def _resampled_poses(pts: np.ndarray, spacing: float, ox: float, oy: float, res: float, sx: float, sy: float,
                     gx: float, gy: float) -> Tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """:func:`plan_poses`' compiled path: ``(poses, steps)``, the headings (``poses[:, 2]``) left to the caller.

    ``steps`` are the (N - 1, 2) differences of the positions (``np.diff``'s, for ``arctan2``).
    Both empty when the numpy path must answer (fewer than two points, all at one place, or a
    non-finite one). The float operations are :func:`resample`'s: the arc length is a
    sequential ``cumsum``, the samples ``np.linspace``'s (``k * step``, the end exact), and each
    coordinate ``np.interp``'s (:func:`_interp_at`).
    """
    n_in = pts.shape[0]
    if n_in < 2 or not np.all(np.isfinite(pts)):
        return np.empty((0, 3)), np.empty((0, 2))
    s = np.empty(n_in)  # arc length at each point
    s[0] = 0.0
    for k in range(1, n_in):
        seg = math.hypot(pts[k, 0] - pts[k - 1, 0], pts[k, 1] - pts[k - 1, 1])
        s[k] = seg if k == 1 else s[k - 1] + seg  # cumsum's first term is the step itself
    end = s[n_in - 1]
    if end == 0:
        return np.empty((0, 3)), np.empty((0, 2))
    n = max(2, int(math.ceil(end / spacing)) + 1)
    step = end / (n - 1)
    out = np.empty((n, 3))
    j = 0
    for k in range(n):
        if k == n - 1:
            t = end
        elif step == 0:  # linspace's branch for a step that underflows
            t = k / (n - 1) * end + 0.0
        else:
            t = k * step + 0.0
        while j + 1 < n_in and s[j + 1] <= t:  # the last knot at or before t (t never decreases)
            j += 1
        out[k, 0] = ox + (_interp_at(t, s, pts, 1, j) + 0.5) * res
        out[k, 1] = oy + (_interp_at(t, s, pts, 0, j) + 0.5) * res
    out[0, 0], out[0, 1] = sx, sy
    out[n - 1, 0], out[n - 1, 1] = gx, gy
    d = np.empty((n - 1, 2))
    for k in range(n - 1):
        d[k, 0] = out[k + 1, 0] - out[k, 0]
        d[k, 1] = out[k + 1, 1] - out[k, 1]
    return out, d


@jit
def _interp_at(t: float, xp: np.ndarray, pts: np.ndarray, col: int,
               j: int) -> Scalar:  # pragma: no cover - compiled (numpy twin: np.interp)
    """``np.interp(t, xp, pts[:, col])`` given ``j``, the last index with ``xp[j] <= t``: numpy's C code, line by line.

    ``t`` lies in ``[xp[0], xp[-1]]`` here; the NaN retries are numpy's, for infinite slopes.
    """
    last = xp.shape[0] - 1
    if t > xp[last]:
        return pts[last, col]
    if t < xp[0]:
        return pts[0, col]
    if j == last or xp[j] == t:
        return pts[j, col]
    slope = (pts[j + 1, col] - pts[j, col]) / (xp[j + 1] - xp[j])
    v = slope * (t - xp[j]) + pts[j, col]
    if math.isnan(v):
        v = slope * (t - xp[j + 1]) + pts[j + 1, col]
        if math.isnan(v) and pts[j, col] == pts[j + 1, col]:
            v = pts[j, col]
    return v


def _warm_up_poses() -> None:
    """Compile (or load) :func:`plan_poses`' kernel on the argument types the planner passes."""
    cm = Costmap(CostmapParams(name="warm_up", width=0.2, height=0.2, resolution=0.05))
    plan_poses(cm, np.array([[0.0, 0.0], [2.0, 3.0]]), (0.02, 0.02, 0.0), (0.17, 0.12, 0.0), compiled=True)


register_warm_up("planner.plan_poses", _warm_up_poses)


@jit
def _update_costs_kernel(cached: np.ndarray, grid: np.ndarray, lut: np.ndarray,
                         costs: np.ndarray) -> int:  # pragma: no cover - compiled (numpy twin: _search_for)
    """Copy the cells of ``grid`` that differ from ``cached`` into it, their navfn costs into ``costs``; how many.

    All flat: ``cached`` and ``grid`` costmap values (uint8), ``lut`` :func:`navfn_lut`'s table,
    ``costs`` the search's buffer, which holds ``lut[cached]`` before and after. Eight cells are
    compared at a time (as one 64-bit word; a byte loop ran at half ``np.array_equal``'s speed),
    and only the words that differ are taken cell by cell.
    """
    n = grid.shape[0]
    words = n // 8
    old = cached[:words * 8].view(np.uint64)
    new = grid[:words * 8].view(np.uint64)
    changed = 0
    for k in range(words):
        if old[k] != new[k]:
            changed += _update_cells(cached, grid, lut, costs, 8 * k, 8 * k + 8)
    return changed + _update_cells(cached, grid, lut, costs, 8 * words, n)


@jit
def _update_cells(cached: np.ndarray, grid: np.ndarray, lut: np.ndarray, costs: np.ndarray, lo: int,
                  hi: int) -> int:  # pragma: no cover - compiled (numpy twin: _search_for)
    """:func:`_update_costs_kernel` for the cells ``lo`` to ``hi`` (excluded), one by one; how many changed."""
    changed = 0
    for i in range(lo, hi):
        v = grid[i]
        if cached[i] != v:
            cached[i] = v
            costs[i] = lut[v]
            changed += 1
    return changed


def _warm_up_update_costs() -> None:
    """Compile (or load) :func:`_update_costs_kernel` on the argument types :meth:`NavfnPlanner._search_for` passes."""
    cached, grid = np.zeros(4, dtype=np.uint8), np.arange(4, dtype=np.uint8)
    _update_costs_kernel(cached, grid, _LUTS[True].reshape(-1), np.empty(4))


register_warm_up("planner.update_costs", _warm_up_update_costs)


def _endpoint_cells(costmap: Costmap, grid: np.ndarray, start: Tuple[float, float, float],
                    goal: Tuple[float, float, float]) -> Union[str, Tuple[Tuple[int, int], Tuple[int, int]]]:
    """The ``(mx, my)`` cells of ``start`` and ``goal`` on ``grid``, or why no plan can join them."""
    if not all(math.isfinite(v) for v in (*start[:2], *goal[:2])):
        return f"The start {start[:2]} or goal {goal[:2]} position is not finite."
    s = costmap.world_to_map(start[0], start[1])
    if s is None:
        return ("The robot's start position is off the global costmap. Planning will always "
                "fail, are you sure the robot has been properly localized?")
    g = costmap.world_to_map(goal[0], goal[1])
    if g is None:
        return ("The goal sent to the navfn planner is off the global costmap. Planning will "
                "always fail to this goal.")
    goal_cost = int(grid[g[1], g[0]])
    if goal_cost == NO_INFORMATION:
        # Deliberate: real navfn with allow_unknown would plan into unknown space; a goal there
        # is almost always a mistake on an overhead map, so it fails (and move_base aborts).
        return f"The goal ({goal[0]:.2f}, {goal[1]:.2f}) is in unknown space."
    if goal_cost >= INSCRIBED_INFLATED_OBSTACLE:
        return f"The goal ({goal[0]:.2f}, {goal[1]:.2f}) is in an occupied cell (cost {goal_cost})."
    return s, g


def poses_along(xy: np.ndarray, goal_yaw: float) -> np.ndarray:
    """(N, 3) poses along a polyline, each facing the next point, the last one with the goal's yaw."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    yaw = np.empty(len(xy))
    if len(xy) > 1:
        d = np.diff(xy, axis=0)
        yaw[:-1] = np.arctan2(d[:, 1], d[:, 0])
    yaw[-1] = goal_yaw
    return np.column_stack((xy, yaw))


def tolerance_candidates(goal_x: float, goal_y: float, tolerance: float,
                         resolution: float) -> List[Tuple[float, float]]:
    """The goal positions move_base's ``make_plan`` service tries, in its order (exact goal first).

    Square rings of step ``3 * resolution`` (or ``tolerance`` if smaller) out to ``tolerance``, as
    in MoveBase::planService.
    """
    out = [(goal_x, goal_y)]
    inc = resolution * 3.0
    if 0.0 < tolerance < inc:
        inc = tolerance
    max_offset = inc
    while max_offset <= tolerance + 1e-9 and inc > 0:
        y_off = 0.0
        while y_off <= max_offset + 1e-9:
            x_off = 0.0
            while x_off <= max_offset + 1e-9:
                if not (x_off < max_offset - 1e-9 and y_off < max_offset - 1e-9):
                    for y_mult in (-1.0, 1.0):
                        if y_off < 1e-9 and y_mult < 0:
                            continue
                        for x_mult in (-1.0, 1.0):
                            if x_off < 1e-9 and x_mult < 0:
                                continue
                            out.append((goal_x + x_off * x_mult, goal_y + y_off * y_mult))
                x_off += inc
            y_off += inc
        max_offset += inc
    return out


def make_plan_with_tolerance(planner: NavfnPlanner, costmap: Costmap, start: Tuple[float, float, float],
                             goal: Tuple[float, float, float], tolerance: float,
                             add_unreachable_goal: bool = True, costs: Optional[np.ndarray] = None) -> PlanResult:
    """MoveBase::planService's search: the exact goal, then nearby goals within ``tolerance``.

    When a nearby goal is used and ``add_unreachable_goal`` is set, the original goal is appended
    to the plan, as move_base does, in case the local planner can get there.
    """
    first: Optional[PlanResult] = None
    for i, (x, y) in enumerate(tolerance_candidates(goal[0], goal[1], tolerance, costmap.resolution)):
        result = planner.make_plan(costmap, start, (x, y, goal[2]), costs)
        if first is None:
            first = result
        if result.ok:
            if i > 0 and add_unreachable_goal:
                result.poses = np.vstack((result.poses, np.asarray(goal, dtype=float)[None, :]))
            return result
    return first if first is not None else PlanResult(reason="no candidate goal")
