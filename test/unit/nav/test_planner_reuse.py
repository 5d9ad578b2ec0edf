"""The planner's kept search after costmap changes: a plan on new costs equals a fresh planner's plan."""
from __future__ import annotations

import math

import numpy as np
import pytest

from nimblenav.nav import dijkstra
from nimblenav.nav.costmap import Costmap
from nimblenav.nav.params import CostmapParams, NavfnParams
from nimblenav.nav.planner import COST_NEUTRAL, GoalSearch, NavfnPlanner, navfn_cost_grid, path_cost

from .test_planner import brute_force, random_costs, use_engine


@pytest.fixture(params=["compiled", "numpy-in-place", "numpy-rebuild"])
def in_place(request, monkeypatch) -> str:
    """Every way of taking new costs: the compiled kernel (it reads the kept buffer at every run),
    MCP reading the kept buffer, and a new MCP per change."""
    use_engine(monkeypatch, request.param.split("-")[0])
    if request.param == "numpy-in-place" and not dijkstra.mcp_reads_costs_in_place():
        pytest.skip("this scikit-image copies the costs: only the rebuild path applies")
    monkeypatch.setattr(dijkstra, "_IN_PLACE", request.param != "numpy-rebuild")
    return str(request.param)


def test_probe_agrees_with_what_mcp_does_on_a_real_grid() -> None:
    """The once-per-process probe says what MCP really does with a kept buffer written later."""
    from skimage.graph import MCP_Geometric

    dijkstra._IN_PLACE = None  # probe afresh
    probed = dijkstra.mcp_reads_costs_in_place()
    buf = np.full((30, 40), 60.0)
    mcp = MCP_Geometric(buf.T, fully_connected=True)
    buf[:, 20] = np.inf  # a wall across the whole grid, written after construction
    cum, _ = mcp.find_costs([(0, 0)])  # (col, row) on the transposed view
    assert probed == (not np.isfinite(cum[39, 0]))


@pytest.mark.parametrize("seed", range(8))
def test_goal_search_after_set_costs_matches_brute_force_and_a_fresh_search(seed: int, in_place: str) -> None:
    rng = np.random.default_rng(500 + seed)
    h, w = 12, 15
    first = navfn_cost_grid(random_costs(rng, h, w))
    search = GoalSearch(first)
    free = np.argwhere(np.isfinite(first))
    goal = tuple(int(v) for v in free[rng.integers(len(free))])
    start = tuple(int(v) for v in free[rng.integers(len(free))])
    search.plan(start, goal)  # a kept propagation for this goal, which the change must discard
    for _ in range(3):
        grid = navfn_cost_grid(random_costs(rng, h, w))
        grid[goal] = COST_NEUTRAL  # same goal as the kept propagation: stale reuse would show
        search.set_costs(grid)
        assert np.array_equal(search.cost_grid, grid)
        cleared = grid.copy()
        cleared[start] = COST_NEUTRAL  # clearRobotCell
        ref = brute_force(cleared, start, goal)
        cells = search.plan(start, goal)
        fresh = GoalSearch(grid).plan(start, goal)
        if not math.isfinite(ref):
            assert cells is None and fresh is None
            continue
        assert cells is not None and fresh is not None
        assert np.all(np.isfinite(cleared[cells[:, 0], cells[:, 1]]))
        assert path_cost(cleared, cells) == pytest.approx(ref, rel=1e-9)
        assert path_cost(cleared, cells) == pytest.approx(path_cost(cleared, fresh), rel=1e-12)


def test_set_costs_refuses_another_shape() -> None:
    search = GoalSearch(np.full((4, 5), 50.0))
    with pytest.raises(ValueError, match="shape"):
        search.set_costs(np.full((5, 4), 50.0))


def maze_costmap(shape=(40, 60)) -> Costmap:
    p = CostmapParams(name="global_costmap", static_layer=True, inflation_radius=0.3, cost_scaling_factor=10.0,
                      footprint=[(-0.1, -0.1), (-0.1, 0.1), (0.1, 0.1), (0.1, -0.1)])
    h, w = shape
    occ = np.zeros((h, w), np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    occ[:h - 10, w // 2] = 100  # a wall with a gap at the top
    cm = Costmap(p)
    cm.set_static_map(occ.ravel(), w, h, 0.05, (0.0, 0.0))
    return cm


def test_plans_after_costmap_changes_equal_a_fresh_planners(in_place: str) -> None:
    cm = maze_costmap()
    start, goal = (0.5, 0.5, 0.0), (2.5, 0.5, 0.3)
    kept = NavfnPlanner()
    rng = np.random.default_rng(7)
    versions = [cm.costs]
    for _ in range(5):  # blobs of cost and walls appear and go, as the obstacle layer would make them
        costs = cm.costs.copy()
        for _ in range(4):
            r, c = rng.integers(2, 38), rng.integers(2, 58)
            costs[r - 2:r + 2, c - 2:c + 2] = rng.choice([80, 200, 254])
        costs[10, 10] = costs[10, 50] = 0  # start and goal cells stay free
        versions.append(costs)
    versions.append(cm.costs)  # and back to the first costmap
    for costs in versions:
        got = kept.make_plan(cm, start, goal, costs)
        ref = NavfnPlanner().make_plan(cm, start, goal, costs)
        assert got.ok == ref.ok
        assert got.reason == ref.reason
        assert got.poses.shape == ref.poses.shape and np.allclose(got.poses, ref.poses)
        # the robot cell's temporary edit for the smoothing is undone
        assert np.array_equal(kept._search.cost_grid, navfn_cost_grid(costs))


def test_planner_follows_allow_unknown_and_a_resized_costmap() -> None:
    cm = maze_costmap()
    costs = cm.costs.copy()
    costs[:, 20:22] = 255  # an unknown band across the map
    planner = NavfnPlanner(NavfnParams(allow_unknown=True))
    start, goal = (0.3, 1.0, 0.0), (1.4, 1.0, 0.0)
    assert planner.make_plan(cm, start, goal, costs).ok
    planner.params.allow_unknown = False
    blocked = planner.make_plan(cm, start, goal, costs)
    assert not blocked.ok and "No path" in blocked.reason
    big = maze_costmap((50, 70))
    res = planner.make_plan(big, start, (3.0, 0.5, 0.0))
    ref = NavfnPlanner(NavfnParams(allow_unknown=False)).make_plan(big, start, (3.0, 0.5, 0.0))
    assert res.ok and np.allclose(res.poses, ref.poses)
