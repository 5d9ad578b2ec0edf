"""Issue 18: the planner's kernels after the search (smoothing, poses, cost refresh) give the numpy path's plans.

``smooth_cells``' kernel must pick *exactly* the numpy path's vertices and ``plan_poses``' kernel
return exactly its poses (``np.array_equal``): both repeat the numpy path's float operations in
its order, so no tolerance is allowed. The paths cover least-cost plans on random grids and
mazes, straight lines, 2 and 3 cell paths, paths along the grid's edge, random walks that revisit
cells, jumps and paths through impassable cells. With ``NIMBLENAV_NUMBA=0`` the kernels are
compiled here with numba itself (as test_controller_compiled does); without numba these tests
are skipped.
"""
from __future__ import annotations

import math
from typing import Iterator, List, Tuple

import numpy as np
import pytest

from nimblenav.nav import planner as planner_mod
from nimblenav.nav.costmap import Costmap
from nimblenav.nav.params import CostmapParams, NavfnParams
from nimblenav.nav.planner import NavfnPlanner, navfn_cost_grid, plan_cells, plan_poses, smooth_cells

#: the planner module's kernels, callees first
KERNELS = ("_segment_cost", "_segment_costs_kernel", "_step_length", "_path_cumulative_costs", "_approx_indices",
           "_kept", "_line_passes", "_split_failing", "_pull_taut", "_smooth_kernel", "_interp_at",
           "_resampled_poses", "_update_cells", "_update_costs_kernel")


@pytest.fixture(scope="module", autouse=True)
def kernels() -> Iterator[None]:
    """The planner's kernels compiled: as imported, or, turned off by ``NIMBLENAV_NUMBA=0``, with numba here."""
    if hasattr(planner_mod._smooth_kernel, "py_func"):
        yield
        return
    numba = pytest.importorskip("numba")
    with pytest.MonkeyPatch.context() as mp:
        for name in KERNELS:
            mp.setattr(planner_mod, name, numba.njit(getattr(planner_mod, name)))
        yield


def use_kernels(monkeypatch: pytest.MonkeyPatch, on: bool) -> None:
    """The planner module's kernels (smoothing, poses, cost refresh) on or off; the search is left as it is."""
    monkeypatch.setattr(planner_mod, "enabled", lambda: on)


def blob_costs(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Costmap values: a random floor, and square blobs of inflation-like costs and walls."""
    costs = rng.integers(0, 120, size=(h, w)).astype(np.uint8) * int(rng.integers(0, 2))
    for _ in range(int(rng.integers(0, 3 + h * w // 60))):
        r, c, k = int(rng.integers(0, h)), int(rng.integers(0, w)), int(rng.integers(1, 6))
        costs[max(0, r - k):r + k, max(0, c - k):c + k] = rng.choice([60, 120, 200, 252, 254, 255])
    return costs


def maze_costs(rng: np.random.Generator, n: int, corridor: int = 3) -> np.ndarray:
    """A perfect maze (depth-first carving) of ``n`` x ``n`` rooms, walls 254, an inflation-like fringe."""
    pitch = corridor + 1
    size = n * pitch + 1
    occ = np.full((size, size), 254, np.uint8)
    seen = np.zeros((n, n), bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    while stack:
        r, c = stack[-1]
        occ[1 + r * pitch:1 + r * pitch + corridor, 1 + c * pitch:1 + c * pitch + corridor] = 0
        nbrs = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if 0 <= r + dr < n and 0 <= c + dc < n and not seen[r + dr, c + dc]]
        if not nbrs:
            stack.pop()
            continue
        nr, nc = nbrs[int(rng.integers(len(nbrs)))]
        seen[nr, nc] = True
        # knock the wall between the two rooms through
        r0, c0 = 1 + min(r, nr) * pitch, 1 + min(c, nc) * pitch
        rows, cols = (pitch + corridor if nr != r else corridor), (pitch + corridor if nc != c else corridor)
        occ[r0:r0 + rows, c0:c0 + cols] = 0
        stack.append((nr, nc))
    near_wall = np.zeros_like(occ, dtype=bool)  # cells beside a wall cost more, as inflation makes them
    wall = occ == 254
    near_wall[1:] |= wall[:-1]
    near_wall[:-1] |= wall[1:]
    near_wall[:, 1:] |= wall[:, :-1]
    near_wall[:, :-1] |= wall[:, 1:]
    occ[near_wall & ~wall] = 180
    return occ


def least_cost_path(rng: np.random.Generator, grid: np.ndarray) -> np.ndarray:
    """The exact search's plan between two random free cells (None when they are not joined)."""
    free = np.argwhere(np.isfinite(grid))
    if len(free) < 2:
        return None
    start, goal = (tuple(int(v) for v in free[i]) for i in rng.choice(len(free), 2, replace=False))
    return plan_cells(grid, start, goal)


def other_paths(rng: np.random.Generator, h: int, w: int) -> List[np.ndarray]:
    """Paths no search makes but the smoothing must take as the numpy path does."""
    r0, c0 = int(rng.integers(h)), int(rng.integers(w))
    paths = [
        np.column_stack((np.full(w, r0), np.arange(w))),  # a straight line across the grid
        np.column_stack((np.arange(h), np.full(h, c0))),
        np.column_stack((np.zeros(w, int), np.arange(w))),  # along the top edge, then down the right one
        np.vstack((np.column_stack((np.zeros(w, int), np.arange(w))),
                   np.column_stack((np.arange(1, h), np.full(h - 1, w - 1))))),
        np.array([[r0, c0], [min(r0 + 1, h - 1), c0]]),  # 2 and 3 cells
        np.array([[r0, c0], [min(r0 + 1, h - 1), min(c0 + 1, w - 1)], [min(r0 + 2, h - 1), c0]]),
        np.array([[r0, c0], [r0, c0], [r0, c0]]),  # one cell three times
    ]
    walk = [(r0, c0)]  # an 8-connected random walk, free to revisit cells
    for _ in range(int(rng.integers(3, 60))):
        dr, dc = (int(v) for v in rng.integers(-1, 2, 2))
        walk.append((min(max(walk[-1][0] + dr, 0), h - 1), min(max(walk[-1][1] + dc, 0), w - 1)))
    paths.append(np.asarray(walk))
    k = int(rng.integers(3, 20))  # jumps between random cells
    paths.append(np.column_stack((rng.integers(0, h, k), rng.integers(0, w, k))))
    return paths


def assert_same(got: np.ndarray, ref: np.ndarray) -> None:
    assert got.dtype == ref.dtype and got.shape == ref.shape
    assert np.array_equal(got, ref), (got, ref)


SETTINGS = [{}, {"epsilon": 1.0}, {"epsilon": 12.0, "reach": 2}, {"reach": 8, "max_rounds": 3}, {"reach": 0},
            {"max_rounds": 0}]


def grids(seed: int) -> Iterator[Tuple[np.random.Generator, np.ndarray]]:
    """Navfn cost grids of every kind the tests use, with the generator that drew them."""
    rng = np.random.default_rng(seed)
    for _ in range(6):
        h, w = (int(v) for v in rng.integers(2, 50, 2))
        yield rng, navfn_cost_grid(blob_costs(rng, h, w), allow_unknown=bool(rng.integers(2)))
    yield rng, navfn_cost_grid(maze_costs(rng, int(rng.integers(2, 9))))


@pytest.mark.parametrize("seed", range(12))
def test_smoothing_kernel_picks_the_numpy_paths_vertices(seed: int) -> None:
    for rng, grid in grids(300 + seed):
        h, w = grid.shape
        paths = [least_cost_path(rng, grid) for _ in range(4)] + other_paths(rng, h, w)
        for cells in paths:
            if cells is None:
                continue
            for kw in SETTINGS:
                ref = smooth_cells(grid, cells, compiled=False, **kw)
                assert_same(smooth_cells(grid, cells, compiled=True, **kw), ref)


@pytest.mark.parametrize("seed", range(4))
def test_smoothing_kernel_matches_on_costs_that_are_not_whole_numbers(seed: int) -> None:
    """Float costs: segment_costs' two paths may round apart, so the kernel is held to the numpy glue on its twin."""
    rng = np.random.default_rng(400 + seed)
    for _ in range(8):
        h, w = (int(v) for v in rng.integers(3, 40, 2))
        grid = 50.0 + rng.random((h, w)) * 200.0
        grid[rng.random((h, w)) < 0.1] = math.inf
        for cells in [least_cost_path(rng, grid)] + other_paths(rng, h, w):
            if cells is None:
                continue
            for kw in SETTINGS:
                ref = planner_mod._smooth_cells_numpy(grid, cells, kw.get("epsilon", 5.0), kw.get("reach", 4),
                                                      kw.get("max_rounds", 1), True)
                assert_same(smooth_cells(grid, cells, compiled=True, **kw), ref)


def test_smoothing_kernel_leaves_cells_off_the_grid_to_the_numpy_path() -> None:
    grid = np.full((5, 6), 50.0)
    off = np.array([[0, 0], [1, 1], [2, 6], [3, 5]])
    with pytest.raises(IndexError):
        smooth_cells(grid, off, compiled=False)
    with pytest.raises(IndexError):
        smooth_cells(grid, off, compiled=True)


def poses_costmap(rng: np.random.Generator) -> Costmap:
    res = float(rng.choice([0.05, 0.025, 0.1, 0.07]))
    return Costmap(CostmapParams(name="global_costmap", width=4.0, height=3.0, resolution=res,
                                 origin_x=float(rng.normal() * 5.0), origin_y=float(rng.normal() * 5.0)))


@pytest.mark.parametrize("seed", range(6))
def test_pose_kernel_returns_the_numpy_paths_poses(seed: int) -> None:
    rng = np.random.default_rng(500 + seed)
    for trial in range(150):
        cm = poses_costmap(rng)
        k = int(rng.integers(1, 14))
        kind = trial % 5
        if kind == 0:  # smoothing vertices: cells, far apart
            pts = rng.integers(0, 60, (k, 2)).astype(float)
        elif kind == 1:  # a walk with zero-length steps
            pts = np.cumsum(rng.integers(-3, 4, (k, 2)), axis=0).astype(float)
        elif kind == 2:  # not on cells
            pts = rng.random((k, 2)) * 40.0
        elif kind == 3:  # repeated points
            pts = np.repeat(rng.integers(0, 60, (k, 2)).astype(float), rng.integers(1, 3, k), axis=0)
        else:  # one place only: the numpy path answers
            pts = np.repeat(rng.integers(0, 60, (1, 2)).astype(float), k, axis=0)
        start = (float(rng.random() * 4.0), float(rng.random() * 3.0), float(rng.normal()))
        goal = (float(rng.random() * 4.0), float(rng.random() * 3.0), float(rng.normal()))
        assert_same(plan_poses(cm, pts, start, goal, compiled=True), plan_poses(cm, pts, start, goal, compiled=False))


def planner_costmap(rng: np.random.Generator, maze: bool) -> Costmap:
    costs = maze_costs(rng, 7) if maze else blob_costs(rng, 50, 70)
    h, w = costs.shape
    cm = Costmap(CostmapParams(name="global_costmap", width=w * 0.05, height=h * 0.05, resolution=0.05))
    cm.costs[...] = costs
    return cm


def free_pose(rng: np.random.Generator, cm: Costmap, costs: np.ndarray) -> Tuple[float, float, float]:
    free = np.argwhere(costs < 200)
    r, c = free[int(rng.integers(len(free)))]
    return (float((c + rng.random()) * cm.resolution), float((r + rng.random()) * cm.resolution), float(rng.normal()))


@pytest.mark.parametrize("maze", [True, False], ids=["maze", "blobs"])
@pytest.mark.parametrize("seed", range(3))
def test_make_plan_is_the_same_with_the_planners_kernels_on_and_off(seed: int, maze: bool,
                                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """A replanning robot's plans (kept planners, the costmap changing between plans) on both paths.

    The search is the same on both sides (the planner module's kernels are what is switched); a
    fresh planner on each costmap checks the kernel's in-place cost refresh too.
    """
    rng = np.random.default_rng(600 + seed)
    cm = planner_costmap(rng, maze)
    params = NavfnParams(allow_unknown=bool(seed % 2))
    planners = {on: NavfnPlanner(params) for on in (True, False)}
    costs = cm.costs.copy()
    goal = free_pose(rng, cm, costs)
    for step in range(12):
        if step % 3:  # blobs appear and go, as the obstacle layer makes them
            costs = costs.copy()
            for _ in range(int(rng.integers(1, 5))):
                r, c = int(rng.integers(costs.shape[0])), int(rng.integers(costs.shape[1]))
                costs[max(0, r - 2):r + 2, max(0, c - 2):c + 2] = rng.choice([0, 90, 200, 254, 255])
        if step == 6:
            goal = free_pose(rng, cm, costs)
        start = free_pose(rng, cm, costs)
        results = {}
        for on, planner in planners.items():
            use_kernels(monkeypatch, on)
            results[on] = planner.make_plan(cm, start, goal, costs)
            if results[on].ok or "No path" in results[on].reason:  # it searched (the ends were fine)
                assert np.array_equal(planner._search.cost_grid, navfn_cost_grid(costs, params.allow_unknown))
        use_kernels(monkeypatch, True)
        fresh = NavfnPlanner(params).make_plan(cm, start, goal, costs)
        for got in (results[True], fresh):
            assert got.reason == results[False].reason
            assert_same(got.poses, results[False].poses)


def test_cost_refresh_follows_allow_unknown_shape_and_unchanged_costs(monkeypatch: pytest.MonkeyPatch) -> None:
    use_kernels(monkeypatch, True)
    rng = np.random.default_rng(700)
    costs = blob_costs(rng, 30, 40)
    planner = NavfnPlanner(NavfnParams(allow_unknown=True))
    search = planner._search_for(costs)
    assert planner._search_for(costs.copy()) is search  # unchanged: the kept search, propagation and all
    changed = costs.copy()
    changed[5:9, 5:9] = 255
    assert planner._search_for(changed) is search
    assert np.array_equal(search.cost_grid, navfn_cost_grid(changed, True))
    planner.params.allow_unknown = False
    planner._search_for(changed)
    assert np.array_equal(planner._search.cost_grid, navfn_cost_grid(changed, False))
    planner._search_for(costs)
    assert np.array_equal(planner._search.cost_grid, navfn_cost_grid(costs, False))
    bigger = blob_costs(rng, 31, 40)
    assert planner._search_for(bigger) is not search
    assert np.array_equal(planner._search.cost_grid, navfn_cost_grid(bigger, False))
