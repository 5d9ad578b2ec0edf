"""The ``--uav`` demo's ground truth and plan, made before anything flies (ROS-free).

The fake vehicle's simulated camera (:mod:`nimblenav.ros.sim_camera`) photographs a generated
arena laid with its centre at the map origin, north up; the robots stand where this module
places them, and the camera paints their markers there. So the true map is the arena's own
ground truth at the map's resolution, the robots' true poses are their planned starts, and the
demo can measure how far the map and poses the system derives from the picture are from them.
The mission's goals are planned on the true map: the map the system makes of the capture is
checked against it (free-space IoU), not used to choose what it is tested on.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import os
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np

from nimblenav.demo.display import write_png
from nimblenav.demo.options import MISSION_YAML, OVERHEAD_PNG, ROBOTS_YAML, DemoOptions
from nimblenav.demo.plan import (
    RobotPlan,
    goal_timeouts,
    mission_document,
    mission_timeout,
    plan_goals,
    robots_document,
)
from nimblenav.demo.prepare import Prepared, dump_yaml, plan_robots
from nimblenav.fleet.burger import BURGER
from nimblenav.fleet.placement import DEFAULT_MARGIN, reachable_region
from nimblenav.mapping.map_files import OCCUPIED, OccupancyMap
from nimblenav.mapping.scale import DEFAULT_RESOLUTION_M, scale_mask
from nimblenav.mission import parse_mission

LOG = logging.getLogger("nimblenav.demo")
#: The simulated camera and flight of ``multi_turtle.launch uav_simulate:=true``: 1280 x 960 px,
#: f = 1100 px, hovering at 8.5 m (the 4 m arena and its surroundings in view at 7.7 mm/px).
CAMERA_FOCAL_PX, CAMERA_WIDTH, CAMERA_HEIGHT, ALTITUDE_M = 1100.0, 1280, 960, 8.5
#: Side of the obstacle dropped on the ground before the second capture (m).
OBSTACLE_M = 0.3
#: Goal draws tried before settling for one where a parked robot is in another's way.
PLAN_DRAWS = 8


@dataclass(frozen=True)
class FlightPlan:
    """What the flight does: where the obstacle for the second capture may go, best first (none:
    nowhere leaves every goal reachable); the first clear of every robot when it drops is taken."""

    altitude_m: float
    obstacle_spots: Tuple[Tuple[float, float], ...] = ()

    def spot_clear_of(self, robots_xy: Sequence[Tuple[float, float]], clear_m: float = 0.6
                      ) -> Optional[Tuple[float, float]]:
        """The first spot at least ``clear_m`` from every robot (an obstacle must not land on one)."""
        for xy in self.obstacle_spots:
            if all(math.hypot(xy[0] - x, xy[1] - y) >= clear_m for x, y in robots_xy):
                return xy
        return None


def true_map(free: np.ndarray, m_per_px: float) -> OccupancyMap:
    """The arena's ground truth (``free``, image rows top-first) as the map a perfect capture gives:
    the map generator's own resampling (90 % free-cell rule), its centre at the map origin."""
    scaled = scale_mask(free, m_per_px, resolution=DEFAULT_RESOLUTION_M, fit="grow", origin="centre")
    return OccupancyMap(np.asarray(scaled.grid, dtype=np.int8), float(scaled.resolution),
                        (float(scaled.origin[0]), float(scaled.origin[1]), 0.0))


def with_obstacle(occ: OccupancyMap, xy: Tuple[float, float], side_m: float = OBSTACLE_M) -> OccupancyMap:
    """``occ`` with a ``side_m`` square occupied at ``xy``."""
    data = occ.data.copy()
    half = side_m / 2
    (r0, c0), (r1, c1) = occ.world_to_cell(xy[0] - half, xy[1] - half), occ.world_to_cell(xy[0] + half, xy[1] + half)
    data[max(0, r0):r1 + 1, max(0, c0):c1 + 1] = OCCUPIED
    return dataclasses.replace(occ, data=data)


def leg_routes(occ: OccupancyMap, plans: Sequence[RobotPlan], region: np.ndarray
               ) -> List[Tuple[str, List[Tuple[int, int]]]]:
    """Each robot's legs as shortest 8-connected cell routes through ``region``, later legs first
    per robot (what it drives after its first goal); a leg with no route is left out."""
    from skimage.graph import route_through_array

    cost = np.where(region, 1.0, np.inf)
    out: List[Tuple[str, List[Tuple[int, int]]]] = []
    for p in plans:
        stops = [occ.world_to_cell(q.x, q.y) for q in (p.start, *p.goals)]
        for a, b in list(zip(stops[:-1], stops[1:]))[::-1]:
            try:
                route, _ = route_through_array(cost, a, b, fully_connected=True, geometric=True)
            except ValueError:
                continue
            out.append((p.name, [(int(r), int(c)) for r, c in route]))
    return out


#: Room beyond the robot's radius a way round the obstacle must keep: the planner's own limit is
#: the inscribed radius plus footprint padding (0.115 m), so 0.155 m leaves a few centimetres.
DETOUR_MARGIN = 0.05


def obstacle_spots(occ: OccupancyMap, plans: Sequence[RobotPlan], keep_clear_m: float = 0.6,
                   robot_radius: float = BURGER.radius, margin: float = DETOUR_MARGIN,
                   step_m: float = 0.25) -> List[Tuple[float, float]]:
    """Where a new obstacle makes robots replan without making any goal unreachable.

    Candidates lie on the robots' routes every ``step_m``, later legs first (the obstacle appears
    once a goal is reached), at least ``keep_clear_m`` from every start and goal; those whose
    obstacle leaves every start and goal in one region with ``margin`` of room are kept, in that
    order (an obstacle across a one-robot corridor without a way round is not).
    """
    poses = [(p.start.x, p.start.y) for p in plans] + [(g.x, g.y) for p in plans for g in p.goals]
    region = reachable_region(occ, robot_radius + margin)
    spots: List[Tuple[float, float]] = []
    every = max(1, int(round(step_m / occ.resolution)))
    for _name, route in leg_routes(occ, plans, region):
        for row, col in route[every::every]:
            xy = occ.cell_to_world(row, col)
            if min(math.hypot(xy[0] - x, xy[1] - y) for x, y in poses) < keep_clear_m:
                continue
            after = reachable_region(with_obstacle(occ, xy), robot_radius + margin)
            if all(after[occ.world_to_cell(x, y)] for x, y in poses):
                spots.append((round(float(xy[0]), 3), round(float(xy[1]), 3)))
    return spots


def prepare_flight(opts: DemoOptions, step: Callable[[int, str], None]) -> Tuple[Prepared, DemoOptions, FlightPlan]:
    """The ``--uav`` demo's steps 1-3: the arena on the ground, its true map, the plan and mission."""
    from nimblenav.scenes.arena import make_arena_scene

    step(1, f"the ground: generated arena (seed {opts.scene_seed}) under the fake drone's simulated camera")
    scene = make_arena_scene(seed=opts.scene_seed, shadow=True, marker=False, arena_size_m=opts.arena_size_m,
                             maze_cells=opts.maze_cells)
    write_png(os.path.join(opts.out, OVERHEAD_PNG), scene.image)
    occ = true_map(scene.free, scene.metres_per_pixel)
    step(2, "the map will come from the drone's capture; planning on the arena's true map")
    step(3, "plan: starts and goals on the reachable free space")
    plans = plan_robots(occ, opts)
    for plan in plans:
        LOG.info("   %s starts at (%.2f, %.2f); goals %s", plan.name, plan.start.x, plan.start.y,
                 ", ".join(f"({g.x:.2f}, {g.y:.2f})" for g in plan.goals))
    robots_yaml = dump_yaml(os.path.join(opts.out, ROBOTS_YAML), robots_document(plans),
                            "# Generated by run_demo --uav: the robots, where the simulated camera paints them.")
    timeouts = goal_timeouts(plans, opts.goal_timeout)
    info = {"source": "simulated camera over a generated arena (fake drone)", "seed": opts.scene_seed,
            "arena_size_m": opts.arena_size_m, "maze_cells": opts.maze_cells,
            "true_m_per_px": scene.metres_per_pixel}
    # the goals are planned again on the map made of the capture (plan_on_capture): the mission
    # file is written then, for the map the robots really use
    prepared = Prepared(scene.image, info, None, occ, tuple(plans), timeouts,
                        parse_mission(mission_document(plans, timeouts)), robots_yaml, "", 0.0)
    return prepared, opts, FlightPlan(ALTITUDE_M)


def parked_in_the_way(occ: OccupancyMap, plans: Sequence[RobotPlan], clear_m: float = 0.6,
                      robot_radius: float = BURGER.radius, margin: float = DEFAULT_MARGIN) -> bool:
    """Whether a robot's goal (where it stays once there) lies within ``clear_m`` of another robot's
    route: in a maze of one-robot corridors that robot would find the way blocked for good."""
    region = reachable_region(occ, robot_radius + margin)
    routes = leg_routes(occ, plans, region)
    if len(routes) < sum(len(p.goals) for p in plans):
        return True  # a leg with no route at all
    for name, route in routes:
        pts = np.array(route, float) * occ.resolution
        for other in plans:
            if other.name != name and other.goals:
                r, c = occ.world_to_cell(other.goals[-1].x, other.goals[-1].y)
                if np.min(np.hypot(pts[:, 0] - r * occ.resolution, pts[:, 1] - c * occ.resolution)) < clear_m:
                    return True
    return False


def plan_on_capture(served: OccupancyMap, prepared: Prepared, opts: DemoOptions
                    ) -> Tuple[Prepared, DemoOptions, List[Tuple[float, float]]]:
    """After the first capture: the goals planned on the map the robots got (the robots stay where
    they stand), the mission file written, and the spot for the second capture's obstacle."""
    robots = [p.robot for p in prepared.plans]
    # goals where a robot parks across another's route deadlock a maze; a few draws avoid that
    for attempt in range(PLAN_DRAWS):
        plans = plan_goals(served, robots, opts.goals_per_robot, np.random.default_rng(opts.plan_seed + attempt),
                           face_first_leg=False)
        if not parked_in_the_way(served, plans):
            break
        LOG.info("   goals of draw %d park a robot on another's route: drawing again", attempt)
    timeouts = goal_timeouts(plans, opts.goal_timeout)
    opts = dataclasses.replace(opts, timeout=mission_timeout(plans, timeouts, opts.timeout))
    mission_doc = mission_document(plans, timeouts)
    mission_yaml = dump_yaml(os.path.join(opts.out, MISSION_YAML), mission_doc,
                             "# Generated by run_demo --uav on the map made of the first capture.")
    for plan in plans:
        LOG.info("   %s: goals %s", plan.name, ", ".join(f"({g.x:.2f}, {g.y:.2f})" for g in plan.goals))
    spots = obstacle_spots(served, plans)
    LOG.info("   second capture: %s", f"an obstacle dropped once a goal is reached ({len(spots)} possible spots)"
             if spots else "no spot where an obstacle leaves every goal reachable; the map is only re-captured")
    prepared = dataclasses.replace(prepared, plans=tuple(plans), timeouts=timeouts,
                                   mission=parse_mission(mission_doc), mission_yaml=mission_yaml)
    return prepared, opts, spots
