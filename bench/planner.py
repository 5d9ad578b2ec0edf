"""Benchmark: the move_base stand-in's global plan (navfn-like, exact Dijkstra) on maze costmaps.

A perfect maze (random depth-first carving) is drawn at 0.05 m/cell with 0.4 m corridors, turned
into an inflated global costmap with the shipped TurtleBot3 parameters (inflation 1.0 m, scaling
3.0, Burger footprint), and planned corner to corner: the worst case, the search settles most of
the free space. Times are the full ``NavfnPlanner.make_plan`` (navfn cost translation, search,
smoothing), median wall (and CPU) time of ``--runs``, for the path the planner uses (the numba
kernels, ``nimblenav/nav/dijkstra.py``'s search and the smoothing's ``segment_costs``, where numba
is installed and not turned off) and, side by side in the same run, for the numpy path
(scikit-image's MCP and the numpy ``segment_costs``: ``NavfnPlanner(compiled=False)``):

* cold (default, exact): the costmap changed since the last plan (every run alternates between
  the maze costmap and a copy with one off-path cell's cost raised), planner kept as move_base
  keeps it: the navfn costs are rewritten into the kept search and the propagation runs from
  scratch; navfn likewise keeps its arrays while the costmap's size is unchanged;
* search alone: ``GoalSearch.plan`` on new costs (the propagation and the traceback), the
  floor under the cold figure: what follows (smoothing, poses) is the rest;
* new planner (exact): a fresh ``NavfnPlanner`` per plan, which also pays for the search's set-up
  (scikit-image's edge tables for the whole grid; the kernel's buffers);
* warm (exact): the same planner again on the unchanged costmap and goal (``make_plan`` service
  retries, replanning between costmap changes): the kept search answers with a traceback;
* coarse-to-fine (opt-in, approximate), cold.

The kernels are compiled (or loaded from numba's cache) before any timing; that time is printed
apart, as a node pays it once before it reports ready. The CPU's model and SIMD flags come first.

Last line: ``planner: ms_384=... ms_2000=... skimage_ms_384=... skimage_ms_2000=... compile_s=...``
(cold, exact search: the honest comparison with navfn, which recomputes its potential on every
call; ``ms_*`` for the path the planner uses, ``skimage_ms_*`` for scikit-image's, the same
figures when that is the path in use).
Target (issue 18): <= 10 ms at 384x384 and <= 200 ms at 2000x2000; the real navfn answered
make_plan on a 384x384 maze in a median 20 ms on these machines.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Callable, Dict, List, Optional, Tuple

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from procs import cpu_description  # noqa: E402 (bench/procs.py)

from nimblenav import compiled  # noqa: E402
from nimblenav.nav.costmap import Costmap  # noqa: E402
from nimblenav.nav.params import CostmapParams  # noqa: E402
from nimblenav.nav.planner import GoalSearch, NavfnPlanner, navfn_cost_grid  # noqa: E402

BURGER = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]


def maze_grid(size: int, corridor: int = 8, wall: int = 2, seed: int = 0) -> np.ndarray:
    """OccupancyGrid values (0 free, 100 wall) of a perfect maze filling ``size`` x ``size`` cells."""
    rng = np.random.default_rng(seed)
    pitch = corridor + wall
    n = (size - wall) // pitch
    occ = np.full((size, size), 100, np.int8)
    seen = np.zeros((n, n), bool)
    stack = [(0, 0)]
    seen[0, 0] = True

    def carve(r: int, c: int) -> None:
        occ[wall + r * pitch: wall + r * pitch + corridor, wall + c * pitch: wall + c * pitch + corridor] = 0

    carve(0, 0)
    while stack:
        r, c = stack[-1]
        nbrs = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
                if 0 <= r + dr < n and 0 <= c + dc < n and not seen[r + dr, c + dc]]
        if not nbrs:
            stack.pop()
            continue
        nr, nc = nbrs[rng.integers(len(nbrs))]
        seen[nr, nc] = True
        carve(nr, nc)
        # open the wall between the two cells
        r0, r1 = sorted((r, nr))
        c0, c1 = sorted((c, nc))
        occ[wall + r0 * pitch: wall + r1 * pitch + corridor, wall + c0 * pitch: wall + c1 * pitch + corridor] = 0
        stack.append((nr, nc))
    return occ


def costmap_for(size: int) -> Tuple[Costmap, Tuple[float, float, float], Tuple[float, float, float]]:
    occ = maze_grid(size)
    p = CostmapParams(name="global_costmap", static_layer=True, footprint=BURGER, inflation_radius=1.0,
                      cost_scaling_factor=3.0)
    cm = Costmap(p)
    cm.set_static_map(occ.ravel(), size, size, 0.05, (0.0, 0.0))
    free = np.argwhere(cm.costs < 253)
    start_cell = free[np.argmin(free.sum(axis=1))]
    goal_cell = free[np.argmax(free.sum(axis=1))]
    start = (*cm.map_to_world(start_cell[1], start_cell[0]), 0.0)
    goal = (*cm.map_to_world(goal_cell[1], goal_cell[0]), 0.0)
    return cm, start, goal


def changed_copy(costs: np.ndarray, path: np.ndarray, cm: Costmap) -> np.ndarray:
    """``costs`` with the free cell farthest from ``path`` one unit dearer: a change that leaves the plan alone."""
    away = np.ones(costs.shape, np.uint8)
    cols = ((path[:, 0] - cm.origin[0]) / cm.resolution).astype(int)
    rows = ((path[:, 1] - cm.origin[1]) / cm.resolution).astype(int)
    away[rows, cols] = 0
    dist = cv2.distanceTransform(away, cv2.DIST_L2, 3)
    dist[costs >= 252] = -1
    r, c = np.unravel_index(int(np.argmax(dist)), costs.shape)
    out = costs.copy()
    out[r, c] += 1
    return out


def median_ms(fn: Callable[[], object], runs: int) -> Tuple[float, float]:
    """Median wall and CPU (this process) milliseconds of ``fn`` over ``runs`` calls, after one warm-up.

    The CPU figure is the steadier one on a shared, loaded machine.
    """
    fn()
    wall: List[float] = []
    cpu: List[float] = []
    for _ in range(runs):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append((time.perf_counter() - t) * 1e3)
        cpu.append((time.process_time() - c) * 1e3)
    return statistics.median(wall), statistics.median(cpu)


Ms = Tuple[float, float]  # median wall and CPU milliseconds


def cold_ms(cm: Costmap, start: Tuple[float, float, float], goal: Tuple[float, float, float],
            versions: List[np.ndarray], runs: int, kernel: Optional[bool]) -> Tuple[Ms, Ms]:
    """Cold plans on a kept planner, and the search alone, for one kernel (None: the planner's choice)."""
    kept = NavfnPlanner(compiled=kernel)
    flip = list(versions)

    def after_change() -> None:
        flip.reverse()  # a different costmap from the last plan's, every call
        res = kept.make_plan(cm, start, goal, flip[0])
        assert res.ok, res.reason

    ms_cold = median_ms(after_change, runs)
    # the exact search alone (the propagation and the traceback walk): the floor under "cold"
    search = GoalSearch(navfn_cost_grid(cm.costs), kernel)
    cells = [cm.world_to_map(*p[:2])[::-1] for p in (start, goal)]
    ms_search = median_ms(lambda: (search.set_costs(), search.plan(cells[0], cells[1])), runs)
    return ms_cold, ms_search


def bench_size(size: int, runs: int, use_kernel: bool) -> Tuple[float, Optional[float]]:
    """Print one map size's figures; returns the cold ms of the planner's path and of scikit-image's (if apart)."""
    cm, start, goal = costmap_for(size)
    warm = NavfnPlanner()
    plan = NavfnPlanner(coarse_factor=4).make_plan(cm, start, goal)
    ref = warm.make_plan(cm, start, goal)
    assert plan.ok and ref.ok, (plan.reason, ref.reason)
    length = float(np.hypot(*np.diff(plan.poses[:, :2], axis=0).T).sum())
    ref_length = float(np.hypot(*np.diff(ref.poses[:, :2], axis=0).T).sum())
    versions = [cm.costs, changed_copy(cm.costs, ref.poses, cm)]
    ms_cold, ms_search = cold_ms(cm, start, goal, versions, runs, None)
    ms_new = median_ms(lambda: NavfnPlanner().make_plan(cm, start, goal), runs)
    ms_warm = median_ms(lambda: warm.make_plan(cm, start, goal), runs)
    ms_fast = median_ms(lambda: NavfnPlanner(coarse_factor=4).make_plan(cm, start, goal), runs)
    name = "numba kernels" if use_kernel else "scikit-image MCP"
    print(f"{size}x{size}: exact ({name}, the planner's path) cold {ms_cold[0]:.1f} ms (cpu {ms_cold[1]:.1f}; "
          f"search alone {ms_search[0]:.1f} ms, cpu {ms_search[1]:.1f}), "
          f"new planner {ms_new[0]:.1f} ms (cpu {ms_new[1]:.1f}), warm {ms_warm[0]:.1f} ms "
          f"(cpu {ms_warm[1]:.1f}), path {ref_length:.2f} m, {len(ref.poses)} poses; "
          f"coarse-to-fine (opt-in) {ms_fast[0]:.1f} ms (cpu {ms_fast[1]:.1f}), path {length:.2f} m")
    if not use_kernel:
        return ms_cold[0], None
    sk_cold, sk_search = cold_ms(cm, start, goal, versions, runs, False)
    sk_plan = NavfnPlanner(compiled=False).make_plan(cm, start, goal)
    sk_length = float(np.hypot(*np.diff(sk_plan.poses[:, :2], axis=0).T).sum())
    print(f"{size}x{size}: exact (scikit-image MCP, the numpy path) cold {sk_cold[0]:.1f} ms "
          f"(cpu {sk_cold[1]:.1f}; search alone {sk_search[0]:.1f} ms, cpu {sk_search[1]:.1f}), path "
          f"{sk_length:.2f} m; numba kernels {sk_cold[1] / ms_cold[1]:.1f}x faster cold (cpu time; wall "
          f"{sk_cold[0] / ms_cold[0]:.1f}x)")
    return ms_cold[0], sk_cold[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=21, help="timed runs per case (median)")
    ap.add_argument("--runs-2000", type=int, default=5, help="timed runs for the 2000x2000 map")
    args = ap.parse_args()
    print(cpu_description())
    use_kernel = compiled.enabled()
    print(f"kernels: {compiled.describe()}")
    compile_s = compiled.warm_up()  # every registered kernel; 0 without numba
    print(f"compile / cache load: {compile_s:.2f} s (not part of any figure)")
    ours: Dict[int, float] = {}
    theirs: Dict[int, float] = {}
    for size, runs in ((384, args.runs), (2000, args.runs_2000)):
        ours[size], sk = bench_size(size, runs, use_kernel)
        theirs[size] = ours[size] if sk is None else sk
    print(f"planner: ms_384={ours[384]:.1f} ms_2000={ours[2000]:.1f} "
          f"skimage_ms_384={theirs[384]:.1f} skimage_ms_2000={theirs[2000]:.1f} compile_s={compile_s:.2f}")


if __name__ == "__main__":
    main()
