"""Issue 18: the controller's compiled kernels and its numpy path drive the same robot the same way.

A Burger drives the 0.8 m serpentine (the maze of test_controller_corridors) under each path, the
local costmap fed every wall cell within 3 m and the plan renewed by navfn every fifth cycle; every
cycle's command, chosen trajectory and outcome must be *exactly* equal (the kernels repeat the
numpy path's float operations in its order and take its trigonometry, so no tolerance is needed).
With ``NIMBLENAV_NUMBA=0`` the kernels are compiled here with numba itself; without numba the
compiled case is skipped.
"""
from __future__ import annotations

import math
from typing import Any, List, Tuple

import numpy as np
import pytest

from nimblenav.nav import controller, distance_field, footprint, rollout_cost
from nimblenav.nav.controller import TrajectoryPlanner
from nimblenav.nav.costmap import Costmap, Observation
from nimblenav.nav.params import CostmapParams
from nimblenav.nav.planner import NavfnPlanner

from .test_controller_corridors import burger_params

BURGER = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]
RES = 0.05


def use_path(monkeypatch: pytest.MonkeyPatch, path: str) -> None:
    """Run the controller's kernels (``path`` "compiled") or its numpy path ("numpy") in this test."""
    on = path == "compiled"
    if on and not hasattr(rollout_cost._rollout_terms_kernel, "py_func"):  # turned off: compiled here
        numba = pytest.importorskip("numba")
        # callees first: a kernel is compiled against the kernels it calls
        for module, name in ((footprint, "pose_outline_cost"), (footprint, "_outline_cost_kernel"),
                             (distance_field, "heap_sift_up"), (distance_field, "heap_pop"),
                             (distance_field, "_neighbour"), (distance_field, "_dijkstra4_kernel"),
                             (rollout_cost, "_rollout_terms_kernel")):
            monkeypatch.setattr(module, name, numba.njit(getattr(module, name)))
        monkeypatch.setattr(rollout_cost, "pose_outline_cost", footprint.pose_outline_cost)
        monkeypatch.setattr(controller, "arc_positions", numba.njit(rollout_cost.arc_positions))
    for module in (controller, footprint, distance_field):
        monkeypatch.setattr(module, "enabled", lambda: on)


def maze(corridor: float) -> np.ndarray:
    """test_controller_corridors' serpentine: an outer box and 0.1 m walls from alternate sides."""
    gap = int(round(corridor / RES))
    h, w = 4 * (gap + 2) + 1, int(round(2.4 / RES))
    occ = np.zeros((h, w), np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    for i in range(3):
        row = (i + 1) * (gap + 2) - 1
        if i % 2 == 0:
            occ[row:row + 2, gap + 1:] = 100
        else:
            occ[row:row + 2, :w - gap - 1] = 100
    return occ




def drive(cycles: int, corridor: float = 0.8) -> List[Tuple[Any, ...]]:
    """Every cycle's (ok, vx, vth, trajectory bytes, goal_reached, reason) of a serpentine drive."""
    occ = maze(corridor)
    h, w = occ.shape
    g = Costmap(CostmapParams(name="global_costmap", static_layer=True, footprint=BURGER, inflation_radius=1.0,
                              cost_scaling_factor=3.0))
    g.set_static_map(occ.ravel(), w, h, RES, (0.0, 0.0))
    local = Costmap(CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0,
                                  footprint=BURGER, inflation_radius=1.0, cost_scaling_factor=3.0))
    tp = TrajectoryPlanner(burger_params())
    walls = np.argwhere(occ == 100)[:, ::-1] * RES + RES / 2
    pose = [2.4 - 0.4, (corridor + RES) / 2, math.pi]
    goal = (2.4 - 0.4, (h - 1) * RES - corridor / 2, 0.0)
    vel = (0.0, 0.0)
    out: List[Tuple[Any, ...]] = []
    for k in range(cycles):
        if k % 5 == 0:
            plan = NavfnPlanner().make_plan(g, tuple(pose), goal)
            assert plan.ok, plan.reason
            tp.set_plan(plan.poses)
        hits = walls[np.hypot(walls[:, 0] - pose[0], walls[:, 1] - pose[1]) < 3.0]
        local.add_observation(Observation((pose[0], pose[1]), hits, 0.0, obstacle_range=3.0, raytrace_range=3.5))
        local.update(tuple(pose))
        res = tp.compute(local, tuple(pose), vel)
        out.append((res.ok, res.vx, res.vth, res.trajectory.tobytes(), res.goal_reached, res.reason))
        if res.goal_reached:
            break
        vel = (res.vx, res.vth) if res.ok else (0.0, 0.0)
        pose[2] += vel[1] * 0.05
        pose[0] += vel[0] * math.cos(pose[2]) * 0.1
        pose[1] += vel[0] * math.sin(pose[2]) * 0.1
        pose[2] += vel[1] * 0.05
    return out


def test_both_paths_drive_the_serpentine_identically(monkeypatch: pytest.MonkeyPatch) -> None:
    """400 cycles (about half the maze, two U-turns): every command and trajectory bit for bit."""
    use_path(monkeypatch, "numpy")
    want = drive(400)
    use_path(monkeypatch, "compiled")
    got = drive(400)
    assert len(got) == len(want)
    for k, (a, b) in enumerate(zip(got, want)):
        assert a == b, f"cycle {k}: compiled {a[:3]} != numpy {b[:3]}"
    assert sum(1 for c in want if c[0] and c[1] > 0) > 100  # it did drive
