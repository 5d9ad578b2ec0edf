"""navfn-like global planner on scikit-image's MCP_Geometric (ROS-free).

Costs follow navfn (navfn.h / navfn.cpp ``setCostmap``): a costmap value ``v < 253`` becomes
``COST_NEUTRAL + COST_FACTOR * v`` = ``50 + 0.8 v`` (truncated), 253 and 254 are impassable, and
255 (unknown) costs 253 when ``allow_unknown`` else is impassable. ``MCP_Geometric`` runs Dijkstra
on the 8-connected grid with edge cost = mean of the two cell costs x step length (1 or sqrt 2),
so the plan is the least-cost 8-connected path; it is then shortened by line-of-sight pulls that
never raise the path's cost (navfn's gradient descent gives the same kind of smooth path), and
resampled every cell like navfn's output.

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
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

import cv2
import numpy as np
from skimage.graph import MCP_Geometric

from nimblenav.nav.costmap import FREE_SPACE, INSCRIBED_INFLATED_OBSTACLE, NO_INFORMATION, Costmap
from nimblenav.nav.params import NavfnParams

COST_NEUTRAL = 50
COST_FACTOR = 0.8
COST_UNKNOWN_NAVFN = 253  # navfn's COST_OBS - 1


def navfn_cost_grid(costs: np.ndarray, allow_unknown: bool = True) -> np.ndarray:
    """navfn's per-cell traversal cost (float, ``inf`` = impassable) from costmap values."""
    c = np.asarray(costs, dtype=np.uint8)
    out = np.floor(COST_NEUTRAL + COST_FACTOR * c.astype(np.float64))
    out[c >= INSCRIBED_INFLATED_OBSTACLE] = np.inf
    if allow_unknown:
        out[c == NO_INFORMATION] = COST_UNKNOWN_NAVFN
    return out


def path_cost(cost_grid: np.ndarray, cells: np.ndarray) -> float:
    """Cost of an 8-connected cell path under MCP_Geometric's metric (mean cost x step length)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    if len(cells) < 2:
        return 0.0
    c = cost_grid[cells[:, 0], cells[:, 1]]
    step = np.hypot(*np.diff(cells, axis=0).T)
    return float(np.sum(0.5 * (c[:-1] + c[1:]) * step))


def _mcp(cost_grid: np.ndarray, start: Tuple[int, int], goal: Tuple[int, int]) -> Optional[np.ndarray]:
    """Least-cost 8-connected path start -> goal as (N, 2) [row, col] cells, or None."""
    if not (np.isfinite(cost_grid[start]) and np.isfinite(cost_grid[goal])):
        return None
    mcp = MCP_Geometric(cost_grid, fully_connected=True)
    # Propagate from the goal as navfn does, stopping as soon as the start is settled.
    cum, _ = mcp.find_costs([goal], [start], find_all_ends=False)
    if not np.isfinite(cum[start]):
        return None
    # traceback runs from the seed (the goal) to the start: flip it to start -> goal
    return np.asarray(mcp.traceback(start), dtype=np.int64)[::-1].copy()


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
    cpath = _mcp(coarse, cs, cg)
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
    return _mcp(cost_grid, start, goal)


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


def _line_costs(cost_grid: np.ndarray, a: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Straight-line cost from cell ``a`` to each of ``ends`` (K, 2): mean sampled cost x length."""
    d = ends - a
    length = np.hypot(d[:, 0], d[:, 1])
    n = int(math.ceil(2 * np.abs(d).max())) + 1 if len(d) else 1
    t = np.linspace(0.0, 1.0, n)
    pts = np.rint(a[None, None, :] + t[None, :, None] * d[:, None, :]).astype(np.int64)
    c = cost_grid[pts[..., 0], pts[..., 1]]
    # samples are uniform along each line, so their mean is the line's mean cost
    return np.where(np.isfinite(c).all(axis=1), c.mean(axis=1) * length, np.inf)


def smooth_cells(cost_grid: np.ndarray, cells: np.ndarray, window: int = 24) -> np.ndarray:
    """Pull the 8-connected path taut: replace stretches by straight lines that cost no more.

    From each kept vertex, every one of the next ``window`` path cells is tried at once (one
    vectorised line-cost evaluation); the farthest whose straight line costs no more than the
    path between them becomes the next vertex.
    """
    cells = np.asarray(cells, dtype=np.int64)
    n = len(cells)
    if n <= 2:
        return cells.astype(float)
    c = cost_grid[cells[:, 0], cells[:, 1]]
    step = np.hypot(*np.diff(cells, axis=0).T)
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (c[:-1] + c[1:]) * step)))
    out = [cells[0]]
    i = 0
    while i < n - 1:
        j = np.arange(i + 1, min(n, i + 1 + window))
        ok = _line_costs(cost_grid, cells[i], cells[j]) <= (cum[j] - cum[i]) * (1 + 1e-9)
        # the next path cell is always acceptable (a one-step line is that step)
        nxt = int(j[np.nonzero(ok)[0][-1]]) if ok.any() else i + 1
        out.append(cells[nxt])
        i = nxt
    return np.asarray(out, dtype=float)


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

    def __init__(self, params: Optional[NavfnParams] = None, coarse_factor: int = 0, smooth: bool = True) -> None:
        self.params = params or NavfnParams()
        self.coarse_factor = coarse_factor
        self.smooth = smooth

    def make_plan(self, costmap: Costmap, start: Tuple[float, float, float], goal: Tuple[float, float, float],
                  costs: Optional[np.ndarray] = None) -> PlanResult:
        """Plan from ``start`` to ``goal`` (world poses in the costmap frame) on ``costs`` (default: the master)."""
        grid = costmap.costs if costs is None else costs
        if not all(math.isfinite(v) for v in (*start[:2], *goal[:2])):
            return PlanResult(reason=f"The start {start[:2]} or goal {goal[:2]} position is not finite.")
        s = costmap.world_to_map(start[0], start[1])
        if s is None:
            return PlanResult(reason="The robot's start position is off the global costmap. Planning will always "
                                     "fail, are you sure the robot has been properly localized?")
        g = costmap.world_to_map(goal[0], goal[1])
        if g is None:
            return PlanResult(reason="The goal sent to the navfn planner is off the global costmap. Planning will "
                                     "always fail to this goal.")
        goal_cost = int(grid[g[1], g[0]])
        if goal_cost == NO_INFORMATION:
            # Deliberate: real navfn with allow_unknown would plan into unknown space; a goal there
            # is almost always a mistake on an overhead map, so it fails (and move_base aborts).
            return PlanResult(reason=f"The goal ({goal[0]:.2f}, {goal[1]:.2f}) is in unknown space.")
        if goal_cost >= INSCRIBED_INFLATED_OBSTACLE:
            return PlanResult(reason=f"The goal ({goal[0]:.2f}, {goal[1]:.2f}) is in an occupied cell "
                                     f"(cost {goal_cost}).")
        cost_grid = navfn_cost_grid(grid, self.params.allow_unknown)
        # clearRobotCell: the robot's own cell is free whatever the sensors say.
        cost_grid[s[1], s[0]] = COST_NEUTRAL + COST_FACTOR * FREE_SPACE
        cells = plan_cells(cost_grid, (s[1], s[0]), (g[1], g[0]), self.coarse_factor)
        if cells is None:
            return PlanResult(reason=f"No path found from ({start[0]:.2f}, {start[1]:.2f}) to "
                                     f"({goal[0]:.2f}, {goal[1]:.2f}).")
        pts = smooth_cells(cost_grid, cells) if self.smooth else cells.astype(float)
        pts = resample(pts, 1.0)  # one point per cell, like navfn's path
        res = costmap.resolution
        xy = np.column_stack((costmap.origin[0] + (pts[:, 1] + 0.5) * res, costmap.origin[1] + (pts[:, 0] + 0.5) * res))
        xy[0] = start[:2]
        xy[-1] = goal[:2]
        return PlanResult(poses=poses_along(xy, goal[2]))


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
