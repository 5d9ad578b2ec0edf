"""Benchmark: one control cycle of the local controller (``TrajectoryPlanner.compute``) and its footprint check.

A Burger (shipped TurtleBot3 parameters: 3 x 3 m rolling local costmap at 0.05 m/cell, inflation
1.0 m, scaling 3.0, padded footprint) stands in a 0.5 m corridor with a wall tip ahead, seen
through its obstacle layer; the global plan runs down the corridor. Times (median wall of
``--runs``, process CPU beside it), for the compiled kernels and the numpy path side by side
(issue 18; ``nimblenav.compiled``, the kernels compiled or loaded from the cache before timing):

* cycle: ``TrajectoryPlanner.compute`` from rest and moving (distance fields, rollouts, scoring,
  dead-end look-ahead);
* footprint: ``footprint_cost`` on 20 000 poses around the robot (the rollouts' order of size,
  the cycle's hot loop), and ``Costmap.footprint_cells_cost`` on the same poses.

    python bench/controller.py [--runs 50]

Prints the CPU it ran on and the kernels' compile (or cache-load) time first. Ends with
``controller: cycle_ms=... moving_ms=... footprint_ms=... cells_ms=...`` for the path in use
(compiled unless numba is missing or ``NIMBLENAV_NUMBA=0``), then ``numpy_cycle_ms=...`` and the
rest for the numpy path, ``compile_s=...``.

Measured (2-core AMD EPYC, AVX2, shared and loaded: load average about 4; medians of 50 runs):
compiled 2.25 ms a cycle from rest and 2.75 ms moving, numpy 7.36 and 8.29 ms; footprint_cost on
20k poses 6.7 ms against 19.6 ms; compile / cache load 0.5 s. (The numpy cycle reads about 4.4 ms
on a quiet machine; the compiled one about a third of it.)
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Callable, Dict, Tuple

import numpy as np

from nimblenav import compiled
from nimblenav.nav import controller, distance_field, footprint
from nimblenav.nav.controller import TrajectoryPlanner, footprint_cost
from nimblenav.nav.costmap import Costmap, Observation
from nimblenav.nav.params import CostmapParams, TrajectoryPlannerParams

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from procs import cpu_description  # noqa: E402 (bench/procs.py)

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


def use_path(on: bool) -> None:
    """The compiled kernels (``on``) or the numpy path, for the timings that follow."""
    for module in (controller, footprint, distance_field):
        module.enabled = (lambda: on) if not on else compiled.enabled  # type: ignore[attr-defined]


def measure(runs: int) -> Dict[str, Tuple[float, float]]:
    """The four timings on a fresh set-up: name -> (median wall ms, median CPU ms)."""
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
    return {"cycle": timed(cycle((0.0, 0.0)), runs), "moving": timed(cycle((0.18, 0.3)), runs),
            "footprint": timed(lambda: footprint_cost(cm, poses), runs),
            "cells": timed(lambda: cm.footprint_cells_cost(poses), runs)}


LABELS = {"cycle": "cycle from rest", "moving": "cycle moving", "footprint": "footprint_cost 20k poses",
          "cells": "footprint_cells_cost 20k poses"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    args = ap.parse_args()
    print(cpu_description())
    print(f"kernels: {compiled.describe()}")
    t0 = time.perf_counter()
    compile_s = compiled.warm_up()  # 0 without numba
    print(f"compile / cache load: {compile_s:.2f} s ({time.perf_counter() - t0:.2f} s wall)")
    paths = [("compiled", True)] if compiled.enabled() else []
    results = {}
    for name, on in paths + [("numpy", False)]:
        use_path(on)
        results[name] = measure(args.runs)
    use_path(True)
    print(f"{'':32s} " + " ".join(f"{name + ' wall':>14s} {name + ' cpu':>14s}" for name in results))
    for key, label in LABELS.items():
        print(f"{label:32s} " + " ".join(f"{r[key][0]:11.2f} ms {r[key][1]:11.2f} ms" for r in results.values()))
    main_path = results.get("compiled", results["numpy"])
    numpy_path = results["numpy"]
    print("controller: " + " ".join(f"{k}_ms={main_path[k][0]:.2f}" for k in LABELS) + " "
          + " ".join(f"numpy_{k}_ms={numpy_path[k][0]:.2f}" for k in LABELS) + f" compile_s={compile_s:.2f}")


if __name__ == "__main__":
    main()
