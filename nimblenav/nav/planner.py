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
costs span 50..253, so buckets of half the cheapest step are exact with O(1) queue operations) and
the smoothing's line checks (:func:`segment_costs`) are compiled too; :class:`GoalSearch` keeps one
search per costmap shape reading the costs from one buffer, as navfn keeps its arrays while the
size is unchanged, and the traceback walks the search's own array. Measured on a 2-core AMD EPYC
(avx2, no avx512) shared with other jobs (load about 5), both paths in the same runs, medians of
three runs: 384x384 16.2 ms wall, 11.4 ms CPU (search alone 8.5 ms CPU) against 61.0 ms wall, 40.3
ms CPU with the numpy path (MCP and numpy smoothing); 2000x2000 281 ms wall, 189 ms CPU (search 155
ms) against 1142 ms wall, 759 ms CPU: 3.5 to 4x faster. Kernels compile or load from numba's cache
in about 1 s, once per process, before the first plan (:func:`nimblenav.compiled.warm_up`). The
issue's targets (10 ms and 200 ms) are met in CPU time at 2000x2000 only, on this loaded machine;
MCP's cold plan took 22 ms at 384x384 on a quiet one, about 3x less than here, where the kernels
would come to about 5 ms, but no quiet run showed it.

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

from nimblenav.compiled import enabled, jit, register_warm_up
from nimblenav.nav.costmap import FREE_SPACE, INSCRIBED_INFLATED_OBSTACLE, NO_INFORMATION, Costmap
from nimblenav.nav.dijkstra import CompiledSearch, make_search, shortest_path
from nimblenav.nav.params import NavfnParams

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

    def _neighbours(self, start: Tuple[int, int]) -> List[Tuple[Tuple[int, int], float]]:
        h, w = self._costs.shape
        out = []
        for dr, dc in _OFFSETS:
            r, c = start[0] + dr, start[1] + dc
            if 0 <= r < h and 0 <= c < w and math.isfinite(self._costs[r, c]):
                out.append(((r, c), math.hypot(dr, dc)))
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
        cells = [n for n, _ in nbrs]
        reusable = (self._goal == goal and self._cum is not None
                    and (self._complete or all(math.isfinite(self._cum[n]) for n in cells)))
        if not reusable:
            fresh, trace = self._search.run(goal, cells)  # valid until the search's next run
            self._goal, self._cum, self._trace = goal, fresh, trace
            self._complete = not all(math.isfinite(fresh[n]) for n in cells)
        cum = self._cum
        assert cum is not None
        totals = [cum[n] + 0.5 * (start_cost + self._costs[n]) * step for n, step in nbrs]
        k = int(np.argmin(totals))
        if not np.isfinite(totals[k]):
            return None
        return np.vstack((np.asarray([start], dtype=np.int64), self._walk(nbrs[k][0])))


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
def _segment_costs_kernel(flat: np.ndarray, w: int, a: np.ndarray, d: np.ndarray,
                          out: np.ndarray) -> None:  # pragma: no cover - compiled (the numpy path is its twin)
    """``segment_costs``' compiled path: ``out[k]`` for the segment ``a[k] -> a[k] + d[k]`` of a flat grid."""
    for k in range(a.shape[0]):
        d0, d1 = int(d[k, 0]), int(d[k, 1])
        m = 2 * max(abs(d0), abs(d1)) + 1
        denom = max(m - 1, 1)
        total = 0.0
        for j in range(m):
            t = j / denom
            r = np.rint(a[k, 0] + t * d0)
            c = np.rint(a[k, 1] + t * d1)
            total += flat[int(r * w + c)]
        out[k] = total / m * math.hypot(d0, d1)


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
    ``reach`` whose straight line costs no more than the path between them. ``compiled`` picks
    :func:`segment_costs`' path (None: :func:`nimblenav.compiled.enabled`).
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
        new shape builds a new one.
        """
        grid = np.asarray(grid, dtype=np.uint8)
        search = self._search
        if (search is not None and self._cached_costs is not None and self._cached_costs.shape == grid.shape
                and self._cached_allow_unknown == self.params.allow_unknown
                and np.array_equal(self._cached_costs, grid)):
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
        pts = resample(pts, 1.0)  # one point per cell, like navfn's path
        res = costmap.resolution
        xy = np.column_stack((costmap.origin[0] + (pts[:, 1] + 0.5) * res, costmap.origin[1] + (pts[:, 0] + 0.5) * res))
        xy[0] = start[:2]
        xy[-1] = goal[:2]
        return PlanResult(poses=poses_along(xy, goal[2]))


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
