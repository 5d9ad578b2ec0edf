"""Start and goal poses for a demo mission, picked from a generated map's free space.

The demo has no human to click in rviz, so it chooses, for each robot, a start and a goal that a
TurtleBot can really reach: cells with clearance for the robot's footprint, in one connected
free region, spread apart so the robots do not start on top of each other, with goals far from
their starts so the run shows real navigation. Each start faces along the robot's first leg
through the free space (the way it will drive, not the straight line through walls), and each
goal's yaw is the heading the robot arrives with, so no robot has to turn on the spot next to a
wall: the real TrajectoryPlannerROS often cannot (it drives arcs, and gives up "oscillating").
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np
from scipy import ndimage
from scipy.optimize import linear_sum_assignment
from skimage.graph import route_through_array

from nimblenav.mapping.map_files import FREE, OccupancyMap


class NoRoomError(ValueError):
    """The map has too little free space with clearance for the requested robots."""


@dataclass(frozen=True)
class Pose2D:
    x: float
    y: float
    yaw: float = 0.0


@dataclass(frozen=True)
class RobotPlan:
    """One robot's start pose and its goals, in the map frame."""

    name: str
    start: Pose2D
    goals: Tuple[Pose2D, ...]


def clearance_m(occ: OccupancyMap) -> np.ndarray:
    """Distance in metres from every free cell to the nearest non-free (occupied or unknown) cell."""
    return ndimage.distance_transform_edt(occ.data == FREE) * occ.resolution


def reachable_region(occ: OccupancyMap, min_clearance: float) -> np.ndarray:
    """The largest 8-connected region of cells with at least ``min_clearance`` metres of room."""
    ok = clearance_m(occ) >= min_clearance
    labels, count = ndimage.label(ok, structure=np.ones((3, 3)))
    if count == 0:
        raise NoRoomError(f"no free cell has {min_clearance:.2f} m of clearance: the map has no room for a robot")
    sizes = ndimage.sum(ok, labels, index=np.arange(1, count + 1))
    return labels == (1 + int(np.argmax(sizes)))


def leg_headings(region: np.ndarray, a: np.ndarray, b: np.ndarray, resolution: float,
                 lookahead_m: float = 0.4) -> Tuple[float, float]:
    """(departure, arrival) headings in the map frame of the shortest 8-connected route from cell
    ``a`` to cell ``b`` through ``region``, each measured over ``lookahead_m`` of the route.

    Falls back to the straight line's heading where the route is shorter than that or missing.
    """
    straight = math.atan2(b[0] - a[0], b[1] - a[1])
    cost = np.where(region, 1.0, np.inf)
    try:
        route, _ = route_through_array(cost, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])),
                                       fully_connected=True, geometric=True)
    except ValueError:
        return straight, straight
    steps = max(1, int(round(lookahead_m / resolution)))
    if len(route) <= steps:
        return straight, straight
    (r0, c0), (r1, c1) = route[0], route[steps]
    (r2, c2), (r3, c3) = route[-1 - steps], route[-1]
    return math.atan2(r1 - r0, c1 - c0), math.atan2(r3 - r2, c3 - c2)  # rows are +y, cols +x


def _farthest_point_sampling(cells: np.ndarray, k: int, rng: np.random.Generator,
                             avoid: Optional[np.ndarray] = None) -> List[int]:
    """Indices of ``k`` cells spread out greedily (each the farthest from those already chosen)."""
    if avoid is not None and len(avoid):
        dist = np.min(np.linalg.norm(cells[:, None, :] - avoid[None, :, :], axis=2), axis=1)
        chosen: List[int] = []
    else:
        first = int(rng.integers(len(cells)))
        chosen = [first]
        dist = np.linalg.norm(cells - cells[first], axis=1)
    while len(chosen) < k:
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(cells - cells[nxt], axis=1))
    return chosen


def plan_demo(occ: OccupancyMap, n_robots: int = 2, goals_per_robot: int = 1, robot_radius: float = 0.105,
              margin: float = 0.15, seed: int = 0, prefix: str = "turtle_") -> List[RobotPlan]:
    """Starts spread over the reachable free space, each robot's goals as far as possible from the starts.

    ``margin`` is extra clearance beyond the robot's radius, so that the inflated costmap still
    leaves the start and goal cells free. Goals are in the same connected region as the starts.
    """
    if n_robots < 1 or goals_per_robot < 1:
        raise ValueError("need at least one robot and one goal per robot")
    region = reachable_region(occ, robot_radius + margin)
    rows, cols = np.nonzero(region)
    cells = np.stack([rows, cols], axis=1).astype(float)
    need = n_robots * (1 + goals_per_robot)
    if len(cells) < need * 4:
        raise NoRoomError(f"only {len(cells)} cells have room for a robot; {need} poses requested")
    rng = np.random.default_rng(seed)
    starts = _farthest_point_sampling(cells, n_robots, rng)
    goals = _farthest_point_sampling(cells, n_robots * goals_per_robot, rng, avoid=cells[starts])
    # Each round of goals goes to the robots by minimum total distance (Hungarian): a
    # minimum-length matching has no crossing segments, so robots do not cut across each other.
    own_goals: List[List[np.ndarray]] = [[] for _ in range(n_robots)]
    last = [cells[s] for s in starts]
    for round_start in range(0, len(goals), n_robots):
        batch = [cells[g] for g in goals[round_start:round_start + n_robots]]
        cost = np.array([[np.linalg.norm(a - b) for b in batch] for a in last])
        for robot, goal in zip(*linear_sum_assignment(cost)):
            own_goals[robot].append(batch[goal])
            last[robot] = batch[goal]
    plans = []
    for i in range(n_robots):
        start = cells[starts[i]]
        own = own_goals[i]
        poses = []
        previous = start
        start_yaw = 0.0
        for k, goal in enumerate(own):
            depart, arrive = leg_headings(region, previous, goal, occ.resolution)
            if k == 0:
                start_yaw = depart
            poses.append(Pose2D(*occ.cell_to_world(int(goal[0]), int(goal[1])), yaw=arrive))
            previous = goal
        plans.append(RobotPlan(f"{prefix}{i}", Pose2D(*occ.cell_to_world(int(start[0]), int(start[1])),
                                                       yaw=start_yaw), tuple(poses)))
    return plans
