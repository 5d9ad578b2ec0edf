"""Benchmark: one control cycle of the local controller (``TrajectoryPlanner.compute``) and its footprint check.

A Burger (shipped TurtleBot3 parameters: 3 x 3 m rolling local costmap at 0.05 m/cell, inflation
1.0 m, scaling 3.0, padded footprint) stands in a 0.5 m corridor with a wall tip ahead, seen
through its obstacle layer; the global plan runs down the corridor. Times (median wall of
``--runs``, process CPU beside it):

* cycle: ``TrajectoryPlanner.compute`` from rest and moving (distance fields, rollouts, scoring,
  dead-end look-ahead);
* footprint: ``footprint_cost`` on 20 000 poses around the robot (the rollouts' order of size,
  the cycle's hot loop), and ``Costmap.footprint_cells_cost`` on the same poses.

    python bench/controller.py [--runs 50]

Ends with ``controller: cycle_ms=... moving_ms=... footprint_ms=... cells_ms=...``.
"""
from __future__ import annotations

import argparse
import statistics
import time
from typing import Callable, Tuple

import numpy as np

from nimblenav.nav.controller import TrajectoryPlanner, footprint_cost
from nimblenav.nav.costmap import Costmap, Observation
from nimblenav.nav.params import CostmapParams, TrajectoryPlannerParams

BURGER = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]


def setup() -> Tuple[Costmap, TrajectoryPlanner, Tuple[float, float, float]]:
    """The local costmap around the robot (corridor walls and a wall tip) and the planner with its plan."""
    cm = Costmap(CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0,
                               footprint=BURGER, inflation_radius=1.0, cost_scaling_factor=3.0))
    xs = np.arange(-1.5, 1.5, 0.025)
    walls = [np.column_stack((xs, np.full_like(xs, 0.25))), np.column_stack((xs, np.full_like(xs, -0.25))),
             np.column_stack((np.full(12, 0.8), np.linspace(-0.25, 0.05, 12)))]  # a wall tip ahead
    cm.add_observation(Observation((0.0, 0.0), np.vstack(walls), 0.0, obstacle_range=3.0, raytrace_range=3.5))
    robot = (0.0, 0.0, 0.0)
    cm.update(robot)
    tp = TrajectoryPlanner(TrajectoryPlannerParams(
        max_vel_x=0.22, min_vel_x=0.05, max_vel_theta=2.75, min_vel_theta=-2.75, min_in_place_vel_theta=0.6,
        escape_vel=-0.1, acc_lim_x=2.5, acc_lim_theta=3.2, holonomic_robot=False, xy_goal_tolerance=0.10,
        yaw_goal_tolerance=0.17, sim_time=1.5, vx_samples=6, vtheta_samples=20, sim_period=0.1,
        path_distance_bias=0.6, goal_distance_bias=0.8, occdist_scale=0.01, heading_lookahead=0.325))
    plan = np.column_stack((np.linspace(0.0, 1.4, 57), 0.12 * np.sin(np.linspace(0.0, 3.0, 57)), np.zeros(57)))
    tp.set_plan(plan)
    return cm, tp, robot


def timed(fn: Callable[[], object], runs: int) -> Tuple[float, float]:
    """Median wall and CPU milliseconds of ``runs`` calls (after one warm-up)."""
    fn()
    wall, cpu = [], []
    for _ in range(runs):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    return 1e3 * statistics.median(wall), 1e3 * statistics.median(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    args = ap.parse_args()
    cm, tp, robot = setup()
    plan = tp.global_plan.copy()

    def cycle(vel: Tuple[float, float]) -> Callable[[], object]:
        def run() -> object:
            tp.set_plan(plan)
            return tp.compute(cm, robot, vel)
        return run

    rng = np.random.default_rng(0)
    poses = np.column_stack((rng.uniform(-0.6, 0.6, 20000), rng.uniform(-0.2, 0.2, 20000),
                             rng.uniform(-np.pi, np.pi, 20000)))
    rest = timed(cycle((0.0, 0.0)), args.runs)
    moving = timed(cycle((0.18, 0.3)), args.runs)
    fp = timed(lambda: footprint_cost(cm, poses), args.runs)
    cells = timed(lambda: cm.footprint_cells_cost(poses), args.runs)
    for name, (w, c) in [("cycle from rest", rest), ("cycle moving", moving),
                         ("footprint_cost 20k poses", fp), ("footprint_cells_cost 20k poses", cells)]:
        print(f"{name:32s} {w:8.2f} ms wall {c:8.2f} ms cpu")
    print(f"controller: cycle_ms={rest[0]:.2f} moving_ms={moving[0]:.2f} footprint_ms={fp[0]:.2f} "
          f"cells_ms={cells[0]:.2f}")


if __name__ == "__main__":
    main()
