"""navfn-like planner: optimal against a brute-force Dijkstra, navfn's costs, checks and tolerance search."""
from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from nimblenav import compiled
from nimblenav.nav import dijkstra
from nimblenav.nav import planner as planner_mod
from nimblenav.nav.costmap import Costmap
from nimblenav.nav.params import CostmapParams, NavfnParams
from nimblenav.nav.planner import (
    COST_NEUTRAL,
    GoalSearch,
    NavfnPlanner,
    make_plan_with_tolerance,
    navfn_cost_grid,
    path_cost,
    plan_cells,
    segment_costs,
    smooth_cells,
    tolerance_candidates,
)

KERNELS_COMPILED = compiled.enabled()  # numba importable and not turned off by NIMBLENAV_NUMBA=0


def use_engine(monkeypatch: pytest.MonkeyPatch, name: str) -> None:
    """Make every search the test builds the compiled kernel (``"compiled"``) or scikit-image's MCP (``"numpy"``),
    and the smoothing's ``segment_costs`` its compiled kernel or its numpy path.

    With ``NIMBLENAV_NUMBA=0`` (or no numba) the "compiled" case is skipped: the numpy path alone.
    """
    if name == "compiled" and not KERNELS_COMPILED:
        pytest.skip("kernels not compiled here (numba missing or NIMBLENAV_NUMBA=0): numpy path only")
    monkeypatch.setattr(dijkstra, "enabled", lambda: name == "compiled")
    monkeypatch.setattr(planner_mod, "enabled", lambda: name == "compiled")  # segment_costs


@pytest.fixture(autouse=True, params=["compiled", "numpy"])
def engine(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Every test of this file runs on both searches."""
    use_engine(monkeypatch, request.param)
    return str(request.param)


def brute_force(cost: np.ndarray, start, goal) -> float:
    """Reference Dijkstra over the 8-connected grid, edge = mean cell cost x step length."""
    h, w = cost.shape
    best = np.full((h, w), math.inf)
    best[start] = 0.0
    heap = [(0.0, start)]
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if d > best[r, c]:
            continue
        if (r, c) == goal:
            return d
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                nr, nc = r + dr, c + dc
                if (dr or dc) and 0 <= nr < h and 0 <= nc < w and math.isfinite(cost[nr, nc]):
                    nd = d + 0.5 * (cost[r, c] + cost[nr, nc]) * math.hypot(dr, dc)
                    if nd < best[nr, nc]:
                        best[nr, nc] = nd
                        heapq.heappush(heap, (nd, (nr, nc)))
    return math.inf


def random_costs(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    costs = rng.integers(0, 200, size=(h, w)).astype(np.uint8)
    costs[rng.random((h, w)) < 0.25] = 254
    costs[rng.random((h, w)) < 0.05] = 255
    return costs


@pytest.mark.parametrize("seed", range(12))
def test_plan_is_optimal_against_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    grid = navfn_cost_grid(random_costs(rng, 14, 17), allow_unknown=bool(seed % 2))
    free = np.argwhere(np.isfinite(grid))
    start, goal = (tuple(free[i]) for i in rng.choice(len(free), 2, replace=False))
    ref = brute_force(grid, start, goal)
    cells = plan_cells(grid, start, goal, coarse_factor=0)
    if not math.isfinite(ref):
        assert cells is None
        return
    assert cells is not None
    assert tuple(cells[0]) == start and tuple(cells[-1]) == goal
    assert np.all(np.abs(np.diff(cells, axis=0)) <= 1)  # 8-connected steps
    assert path_cost(grid, cells) == pytest.approx(ref, rel=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_coarse_to_fine_finds_a_path_whenever_one_exists(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    costs = np.zeros((40, 40), np.uint8)
    for _ in range(12):
        r, c = rng.integers(0, 38, 2)
        costs[r:r + rng.integers(1, 14), c:c + 2] = 254
    grid = navfn_cost_grid(costs)
    free = np.argwhere(np.isfinite(grid))
    start, goal = (tuple(free[i]) for i in rng.choice(len(free), 2, replace=False))
    ref = brute_force(grid, start, goal)
    cells = plan_cells(grid, start, goal, coarse_factor=4)
    assert (cells is None) == (not math.isfinite(ref))
    if cells is not None:
        assert path_cost(grid, cells) >= ref * (1 - 1e-9)


def test_navfn_cost_translation() -> None:
    c = np.array([[0, 100, 252, 253, 254, 255]], np.uint8)
    assert navfn_cost_grid(c, True).tolist() == [[50, 130, 251, math.inf, math.inf, 253]]
    assert navfn_cost_grid(c, False)[0, 5] == math.inf


def corridor_costmap() -> Costmap:
    p = CostmapParams(name="global_costmap", static_layer=True, inflation_radius=0.3, cost_scaling_factor=10.0,
                      footprint=[(-0.1, -0.1), (-0.1, 0.1), (0.1, 0.1), (0.1, -0.1)])
    occ = np.zeros((40, 60), np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    occ[:30, 30] = 100           # a wall with a gap at the top
    occ[35:38, 45:48] = -1       # an unknown patch
    cm = Costmap(p)
    cm.set_static_map(occ.ravel(), 60, 40, 0.05, (0.0, 0.0))
    return cm


def test_make_plan_goes_round_the_wall_and_never_through_it() -> None:
    cm = corridor_costmap()
    res = NavfnPlanner(NavfnParams()).make_plan(cm, (0.5, 0.5, 0.0), (2.5, 0.5, 1.0))
    assert res.ok, res.reason
    assert res.poses[0, :2].tolist() == [0.5, 0.5] and res.poses[-1].tolist() == [2.5, 0.5, 1.0]
    for x, y, _ in res.poses:
        assert cm.cost_at(x, y) < 253
    assert res.poses[:, 1].max() > 1.5  # it went up through the gap
    steps = np.hypot(*np.diff(res.poses[:, :2], axis=0).T)
    assert np.all(steps[1:-1] <= 0.05 * 1.01)  # one point per cell (the ends are the exact poses)


@pytest.mark.parametrize("goal, words", [((9.0, 0.5), "off the global costmap"), ((1.5, 0.5), "occupied"),
                                         ((2.3, 1.8), "unknown"), ((math.nan, 1.0), "not finite")])
def test_make_plan_refuses_bad_goals_with_a_reason(goal, words) -> None:
    res = NavfnPlanner().make_plan(corridor_costmap(), (0.5, 0.5, 0.0), (goal[0], goal[1], 0.0))
    assert not res.ok and words in res.reason


def test_tolerance_search_order_and_unreachable_goal_appended() -> None:
    cands = tolerance_candidates(1.0, 1.0, 0.3, 0.05)
    assert cands[0] == (1.0, 1.0)
    assert all(abs(x - 1.0) <= 0.3 + 1e-9 and abs(y - 1.0) <= 0.3 + 1e-9 for x, y in cands)
    rings = [round(max(abs(x - 1.0), abs(y - 1.0)), 6) for x, y in cands[1:]]
    assert rings == sorted(rings)  # searches outwards, ring by ring
    cm = corridor_costmap()
    res = make_plan_with_tolerance(NavfnPlanner(), cm, (0.5, 0.5, 0.0), (1.5, 0.5, 0.0), 0.5)
    assert res.ok
    assert res.poses[-1].tolist() == [1.5, 0.5, 0.0]  # the original (unreachable) goal comes last
    assert cm.cost_at(*res.poses[-2, :2]) < 253


@pytest.mark.parametrize("seed", range(10))
def test_goal_search_is_optimal_with_the_robot_cell_free_and_reused(seed: int, engine: str) -> None:
    """GoalSearch (robot cell free without editing the grid; one search reused) against brute force."""
    rng = np.random.default_rng(100 + seed)
    grid = navfn_cost_grid(random_costs(rng, 13, 16), allow_unknown=bool(seed % 2))
    search = GoalSearch(grid.copy())
    assert search.compiled == (engine == "compiled")
    free = np.argwhere(np.isfinite(grid))
    for _ in range(4):  # several starts and goals on the same object, starts anywhere (even lethal)
        goal = tuple(free[rng.integers(len(free))])
        start = (int(rng.integers(grid.shape[0])), int(rng.integers(grid.shape[1])))
        cleared = grid.copy()
        cleared[start] = COST_NEUTRAL
        ref = brute_force(cleared, start, goal)
        cells = search.plan(start, goal)
        if not math.isfinite(ref):
            assert cells is None
            continue
        assert cells is not None
        assert tuple(cells[0]) == start and tuple(cells[-1]) == goal
        assert np.all(np.abs(np.diff(cells, axis=0)) <= 1)  # 8-connected
        assert np.all(np.isfinite(cleared[cells[:, 0], cells[:, 1]]))
        assert path_cost(cleared, cells) == pytest.approx(ref, rel=1e-9)
        again = search.plan(start, goal)  # answered from the kept propagation
        assert path_cost(cleared, again) == pytest.approx(ref, rel=1e-9)
    assert np.array_equal(search.cost_grid, grid)  # the grid itself is never edited


def test_planner_cache_follows_costmap_changes() -> None:
    cm = corridor_costmap()
    planner = NavfnPlanner()
    first = planner.make_plan(cm, (0.5, 0.5, 0.0), (2.5, 0.5, 0.0))
    assert first.ok and first.poses[:, 1].max() > 1.5
    costs = cm.costs.copy()
    costs[:, 30:32] = 254  # close the gap: the cached search must not be used
    closed = planner.make_plan(cm, (0.5, 0.5, 0.0), (2.5, 0.5, 0.0), costs)
    assert not closed.ok and "No path" in closed.reason
    again = planner.make_plan(cm, (0.5, 0.5, 0.0), (2.5, 0.5, 0.0))
    assert np.allclose(again.poses, first.poses)


@pytest.mark.parametrize("seed", range(6))
def test_smoothing_never_raises_cost_nor_crosses_obstacles(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    costs = np.zeros((60, 60), np.uint8)
    for _ in range(25):  # blobs of inflation-like costs and walls
        r, c = rng.integers(0, 60, 2)
        costs[max(0, r - 4):r + 4, max(0, c - 4):c + 4] = rng.choice([120, 200, 254])
    grid = navfn_cost_grid(costs)
    free = np.argwhere(np.isfinite(grid))
    start, goal = (tuple(free[i]) for i in rng.choice(len(free), 2, replace=False))
    cells = plan_cells(grid, start, goal)
    if cells is None:
        return
    pts = smooth_cells(grid, cells)
    assert pts[0].tolist() == list(start) and pts[-1].tolist() == list(goal)
    vertices = pts.astype(np.int64)
    # every kept segment costs no more than the path it replaces, and none crosses a lethal cell
    seg = segment_costs(grid, vertices[:-1], vertices[1:])
    assert np.all(np.isfinite(seg))
    where = [int(np.nonzero((cells == v).all(axis=1))[0][0]) for v in vertices]
    assert where == sorted(where)  # vertices are path cells, in path order
    for k, (i, j) in enumerate(zip(where[:-1], where[1:])):
        if j - i > 1:  # a one-cell step is the path itself
            assert seg[k] <= path_cost(grid, cells[i:j + 1]) * (1 + 1e-9)
    assert len(pts) <= len(cells)


def test_segment_costs_match_a_per_line_reference() -> None:
    grid = np.arange(1, 101, dtype=float).reshape(10, 10)
    grid[5, 5] = math.inf
    a = np.array([[0, 0], [0, 0], [9, 0], [2, 3]])
    b = np.array([[0, 9], [9, 9], [0, 9], [2, 4]])
    got = segment_costs(grid, a, b)
    for k in range(len(a)):
        d = b[k] - a[k]
        m = 2 * int(np.abs(d).max()) + 1
        pts = np.rint(a[k] + (np.arange(m) / (m - 1))[:, None] * d).astype(int)  # 2 samples per cell
        ref = grid[pts[:, 0], pts[:, 1]].mean() * math.hypot(*d)
        assert got[k] == pytest.approx(ref) if math.isfinite(ref) else got[k] == math.inf
    assert got[1] == math.inf  # the diagonal passes the impassable cell


@pytest.mark.parametrize("whole", [True, False], ids=["navfn-costs", "float-costs"])
def test_segment_costs_compiled_and_numpy_paths_agree(whole: bool) -> None:
    """The same samples on both paths: equal sums on whole-number costs, to rounding on others."""
    if not KERNELS_COMPILED:
        pytest.skip("kernels not compiled here (numba missing or NIMBLENAV_NUMBA=0): numpy path only")
    rng = np.random.default_rng(11 if whole else 12)
    for _ in range(60):
        h, w = (int(v) for v in rng.integers(1, 40, 2))
        grid = np.floor(50 + rng.random((h, w)) * 200) if whole else rng.random((h, w)) * 100
        grid[rng.random((h, w)) < 0.1] = math.inf
        k = int(rng.integers(0, 30))
        a = np.column_stack((rng.integers(0, h, k), rng.integers(0, w, k)))
        b = np.column_stack((rng.integers(0, h, k), rng.integers(0, w, k)))
        fast = segment_costs(grid, a, b, compiled=True)
        ref = segment_costs(grid, a, b, compiled=False)
        assert fast.shape == ref.shape == (k,)
        finite = np.isfinite(ref)
        assert np.array_equal(np.isfinite(fast), finite)
        if whole:
            assert np.array_equal(fast[finite], ref[finite])
        else:
            assert np.allclose(fast[finite], ref[finite], rtol=1e-13, atol=0.0)


def test_segment_costs_refuse_ends_off_the_grid() -> None:
    with pytest.raises(ValueError, match="cells of the 3x4 grid"):
        segment_costs(np.ones((3, 4)), np.array([[0, 0]]), np.array([[3, 0]]))
