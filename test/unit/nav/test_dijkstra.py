"""The compiled Dijkstra (bucket queue and heap) against scikit-image's MCP, the numpy path.

Two exact searches may break ties differently, so what is compared is what is well defined: the
cumulative cost of every cell both settle, the cost of the traced path (and against a brute-force
Dijkstra), the path's validity, and whether there is a path at all. Each implementation is called
directly, so the comparison holds in one process; with ``NIMBLENAV_NUMBA=0`` (or no numba) the
"compiled" cases are skipped.
"""
from __future__ import annotations

import math
from typing import Callable, Dict, List, Sequence, Tuple

import numpy as np
import pytest

from nimblenav.nav.dijkstra import CompiledSearch, MCPSearch, Search, bucket_ring, shortest_path
from nimblenav.nav.planner import COST_NEUTRAL, GoalSearch, navfn_cost_grid, path_cost

from .test_planner import KERNELS_COMPILED, brute_force, random_costs

Cell = Tuple[int, int]

MAKERS: Dict[str, Callable[[np.ndarray], Search]] = {
    "numpy": MCPSearch,
    "bucket": CompiledSearch,  # "auto": the bucket queue where the costs allow it, as navfn's do
    "heap": lambda costs: CompiledSearch(costs, queue="heap"),
}


@pytest.fixture(params=list(MAKERS))
def make(request: pytest.FixtureRequest) -> Callable[[np.ndarray], Search]:
    if request.param != "numpy" and not KERNELS_COMPILED:
        pytest.skip("kernels not compiled here (numba missing or NIMBLENAV_NUMBA=0): numpy path only")
    return MAKERS[str(request.param)]


def maze(cells: int, rng: np.random.Generator, corridor: int = 2) -> np.ndarray:
    """navfn costs of a perfect maze (depth-first carving): corridors of random inflation-like costs, inf walls."""
    pitch = corridor + 1
    size = cells * pitch + 1
    free = np.zeros((size, size), bool)
    seen = np.zeros((cells, cells), bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    free[1:1 + corridor, 1:1 + corridor] = True
    while stack:
        r, c = stack[-1]
        nbrs = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if 0 <= r + dr < cells and 0 <= c + dc < cells and not seen[r + dr, c + dc]]
        if not nbrs:
            stack.pop()
            continue
        nr, nc = nbrs[rng.integers(len(nbrs))]
        seen[nr, nc] = True
        r0, r1, c0, c1 = min(r, nr), max(r, nr), min(c, nc), max(c, nc)
        free[1 + r0 * pitch:1 + r1 * pitch + corridor, 1 + c0 * pitch:1 + c1 * pitch + corridor] = True
        stack.append((nr, nc))
    costs = rng.integers(0, 200, size=free.shape).astype(np.uint8)
    costs[~free] = 254
    return navfn_cost_grid(costs)


def random_float_grid(rng: np.random.Generator, h: int, w: int, low: float) -> np.ndarray:
    """Random float costs in [low, low + 100) with about a quarter of the cells inf walls."""
    grid = low + rng.random((h, w)) * 100.0
    grid[rng.random((h, w)) < 0.25] = math.inf
    return grid


def check_against_mcp(grid: np.ndarray, search: Search, seed: Cell, ends: Sequence[Cell]) -> None:
    """``search`` from ``seed`` to ``ends``: the costs MCP finds, valid paths of those costs, the same unreachables."""
    grid = np.ascontiguousarray(grid, dtype=np.float64)
    ref_cum, _ = MCPSearch(grid.copy()).run(seed, ends)
    ref_cum = ref_cum.copy()
    cum, trace = search.run(seed, ends)
    both = np.isfinite(cum) & np.isfinite(ref_cum)
    assert np.allclose(cum[both], ref_cum[both], rtol=1e-12, atol=0.0)
    for end in ends:
        assert math.isfinite(cum[end]) == math.isfinite(ref_cum[end]), end
        if not math.isfinite(cum[end]):
            with pytest.raises(RuntimeError):
                search.walk(trace, end)
            continue
        path = search.walk(trace, end)
        assert tuple(path[0]) == tuple(end) and tuple(path[-1]) == tuple(seed)
        assert np.all(np.abs(np.diff(path, axis=0)) <= 1) and len(np.unique(path, axis=0)) == len(path)
        assert np.all(np.isfinite(grid[path[:, 0], path[:, 1]]))
        assert path_cost(grid, path) == pytest.approx(ref_cum[end], rel=1e-9)


def endpoints(rng: np.random.Generator, grid: np.ndarray, n_ends: int) -> Tuple[Cell, List[Cell]]:
    free = np.argwhere(np.isfinite(grid))
    pick = [tuple(int(v) for v in free[rng.integers(len(free))]) for _ in range(n_ends + 1)]
    return pick[0], pick[1:]


@pytest.mark.parametrize("seed", range(4))
def test_mazes_match_mcp(seed: int, make) -> None:
    rng = np.random.default_rng(seed)
    grid = maze(12 + 4 * seed, rng)
    corners = [(1, 1), (grid.shape[0] - 2, grid.shape[1] - 2)]
    check_against_mcp(grid, make(grid), corners[1], [corners[0]])  # corner to corner: most of the maze
    start, ends = endpoints(rng, grid, 3)
    check_against_mcp(grid, make(grid), start, ends)


@pytest.mark.parametrize("seed", range(12))
def test_random_float_grids_match_mcp_and_brute_force(seed: int, make) -> None:
    rng = np.random.default_rng(40 + seed)
    h, w = (int(v) for v in rng.integers(2, 30, 2))
    grid = random_float_grid(rng, h, w, low=[0.0, 1.0, 50.0][seed % 3])  # a cost 0 leaves the bucket queue out
    start, ends = endpoints(rng, grid, 1 + seed % 4)
    search = make(grid)
    check_against_mcp(grid, search, start, ends)
    path = shortest_path(grid, ends[0], start, compiled=isinstance(search, CompiledSearch))
    ref = brute_force(grid, ends[0], start)
    assert (path is None) == (not math.isfinite(ref))
    if path is not None:
        assert tuple(path[0]) == ends[0] and tuple(path[-1]) == start
        assert path_cost(grid, path) == pytest.approx(ref, rel=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_full_propagation_settles_the_same_cells_at_the_same_costs(seed: int, make) -> None:
    """No ends: every reachable cell is settled, so the whole fields agree."""
    rng = np.random.default_rng(80 + seed)
    grid = navfn_cost_grid(random_costs(rng, 20, 25), allow_unknown=bool(seed % 2))
    start, _ = endpoints(rng, grid, 0)
    cum, _ = make(grid).run(start, [])
    ref, _ = MCPSearch(grid.copy()).run(start, [])
    assert np.array_equal(np.isfinite(cum), np.isfinite(ref))
    assert np.allclose(cum[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("allow_unknown", [True, False])
def test_unknown_cells_cost_253_or_block(allow_unknown: bool, make) -> None:
    costs = np.zeros((9, 12), np.uint8)
    costs[:, 5:7] = 255  # an unknown band from top to bottom
    grid = navfn_cost_grid(costs, allow_unknown)
    check_against_mcp(grid, make(grid), (4, 0), [(4, 11), (0, 11)])
    cum, _ = make(grid).run((4, 0), [(4, 11)])
    assert math.isfinite(cum[4, 11]) == allow_unknown


def test_start_equal_goal_and_an_end_at_the_seed(make) -> None:
    grid = np.full((5, 6), 50.0)
    search = make(grid)
    cum, trace = search.run((2, 3), [(2, 3)])
    assert cum[2, 3] == 0.0
    assert search.walk(trace, (2, 3)).tolist() == [[2, 3]]
    compiled = isinstance(search, CompiledSearch)
    assert GoalSearch(grid, compiled=compiled).plan((2, 3), (2, 3)).tolist() == [[2, 3]]
    path = shortest_path(grid, (2, 3), (2, 3), compiled=compiled)
    assert path is not None and path.tolist() == [[2, 3]]


def test_unreachable_goal_means_no_path(make) -> None:
    grid = np.full((7, 9), 60.0)
    grid[:, 4] = math.inf  # a wall across the grid
    check_against_mcp(grid, make(grid), (3, 0), [(3, 8), (0, 1)])
    compiled = isinstance(make(grid), CompiledSearch)
    assert shortest_path(grid, (3, 0), (3, 8), compiled=compiled) is None
    assert GoalSearch(grid, compiled=compiled).plan((3, 0), (3, 8)) is None
    grid[3, 8] = math.inf  # an impassable goal
    assert GoalSearch(grid, compiled=compiled).plan((3, 0), (3, 8)) is None


@pytest.mark.parametrize("shape", [(1, 17), (23, 1), (1, 1), (1, 2)])
def test_one_cell_wide_grids(shape: Tuple[int, int], make) -> None:
    rng = np.random.default_rng(sum(shape))
    grid = 50.0 + rng.random(shape) * 200.0
    last = (shape[0] - 1, shape[1] - 1)
    check_against_mcp(grid, make(grid), (0, 0), [last])
    if grid.size > 3:
        blocked = grid.copy()
        blocked.reshape(-1)[grid.size // 2] = math.inf
        check_against_mcp(blocked, make(blocked), (0, 0), [last])


@pytest.mark.parametrize("seed", range(4))
def test_goal_search_plans_cost_the_same_on_both_paths(seed: int) -> None:
    """The planner's own use: the robot cell free, plans from many starts to one goal on mazes."""
    if not KERNELS_COMPILED:
        pytest.skip("kernels not compiled here (numba missing or NIMBLENAV_NUMBA=0): numpy path only")
    rng = np.random.default_rng(120 + seed)
    grid = maze(10, rng)
    goal, starts = endpoints(rng, grid, 6)
    fast, ref = GoalSearch(grid, compiled=True), GoalSearch(grid, compiled=False)
    assert fast.compiled and not ref.compiled
    for start in [*starts, (0, 0)]:  # (0, 0): a wall cell, the robot's own cell counts as free
        cleared = grid.copy()
        cleared[start] = COST_NEUTRAL
        a, b = fast.plan(start, goal), ref.plan(start, goal)
        assert (a is None) == (b is None)
        if a is None or b is None:
            continue
        assert tuple(a[0]) == start and tuple(a[-1]) == goal
        assert np.all(np.abs(np.diff(a, axis=0)) <= 1)
        assert np.all(np.isfinite(cleared[a[:, 0], a[:, 1]]))
        assert path_cost(cleared, a) == pytest.approx(path_cost(cleared, b), rel=1e-9)


def test_the_bucket_queue_serves_navfn_costs_and_the_heap_the_rest() -> None:
    if not KERNELS_COMPILED:
        pytest.skip("kernels not compiled here (numba missing or NIMBLENAV_NUMBA=0): numpy path only")
    grid = navfn_cost_grid(random_costs(np.random.default_rng(3), 10, 10))
    search = CompiledSearch(grid)
    search.run((0, 0), [(9, 9)])
    assert search.used == "bucket"
    zero = np.full((4, 4), 10.0)
    zero[1, 1] = 0.0
    search = CompiledSearch(zero)
    search.run((0, 0), [(3, 3)])
    assert search.used == "heap"  # no positive bucket width
    assert bucket_ring(50.0, 253.0, 10 ** 6) == 32  # navfn's spread: 2 sqrt2 x 253 / 50 + 3 = 17, a power of 2 up
    assert bucket_ring(1e-6, 1.0, 100) == 0 and bucket_ring(0.0, 1.0, 100) == 0


def test_bad_input_is_refused(make) -> None:
    with pytest.raises(ValueError, match="C-contiguous float64"):
        make(np.full((3, 3), 50.0).T[:, :2])
    with pytest.raises(ValueError, match="outside"):
        make(np.full((3, 3), 50.0)).run((3, 0), [(0, 0)])


def test_search_stops_once_the_ends_are_settled() -> None:
    if not KERNELS_COMPILED:
        pytest.skip("kernels not compiled here (numba missing or NIMBLENAV_NUMBA=0): numpy path only")
    grid = np.full((50, 50), 50.0)
    search = CompiledSearch(grid)
    cum, _ = search.run((0, 0), [(0, 3)])
    assert search.settled < 100  # a few rings round the seed, not the grid
    assert np.isfinite(cum).sum() == search.settled  # and only settled cells have a cost


def test_navfn_planner_plans_the_same_on_either_kernel() -> None:
    if not KERNELS_COMPILED:
        pytest.skip("kernels not compiled here (numba missing or NIMBLENAV_NUMBA=0): numpy path only")
    from nimblenav.nav.planner import NavfnPlanner

    from .test_planner import corridor_costmap

    cm = corridor_costmap()
    start, goal = (0.5, 0.5, 0.0), (2.5, 0.5, 1.0)
    fast, ref = NavfnPlanner(compiled=True), NavfnPlanner(compiled=False)
    a, b = fast.make_plan(cm, start, goal), ref.make_plan(cm, start, goal)
    assert a.ok and b.ok
    assert fast._search is not None and fast._search.compiled
    assert ref._search is not None and not ref._search.compiled
    assert a.poses[0].tolist() == b.poses[0].tolist() and a.poses[-1].tolist() == b.poses[-1].tolist()
    length = [float(np.hypot(*np.diff(p.poses[:, :2], axis=0).T).sum()) for p in (a, b)]
    assert length[0] == pytest.approx(length[1], rel=0.02)  # ties may smooth a little differently


def test_warm_up_compiles_the_kernels_it_registered() -> None:
    from nimblenav import compiled
    from nimblenav.nav import dijkstra

    assert any(name == "planner.dijkstra" for name, _ in compiled._warmers)
    dijkstra._warm_up()  # compiles, loads from the cache, or (numba off) runs the Python twins
