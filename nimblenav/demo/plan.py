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
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
from scipy.optimize import linear_sum_assignment
from skimage.graph import route_through_array

from nimblenav.fleet.burger import BURGER
from nimblenav.fleet.placement import (
    DEFAULT_MARGIN,
    NoRoomError,
    clearance_m,
    place_robots,
    reachable_region,
    region_cells,
    spread_cells,
)
from nimblenav.fleet.robot import Pose2D, Robot
from nimblenav.fleet.robots_file import robots_document as fleet_robots_document
from nimblenav.mapping.map_files import OccupancyMap

__all__ = ["NoRoomError", "RobotPlan", "clearance_m", "goal_timeouts", "leg_headings", "mission_document",
           "mission_timeout", "plan_demo", "reachable_region", "robots_document"]

XY = Tuple[float, float]


@dataclass(frozen=True)
class RobotPlan:
    """One robot (its name and start pose in the map frame) and its goals."""

    robot: Robot
    goals: Tuple[Pose2D, ...]

    @property
    def name(self) -> str:
        return self.robot.name

    @property
    def start(self) -> Pose2D:
        return self.robot.pose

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

def plan_demo(occ: OccupancyMap, n_robots: int = 2, goals_per_robot: int = 1, robot_radius: float = BURGER.radius,
              margin: float = DEFAULT_MARGIN, seed: int = 0, prefix: str = "turtle_") -> List[RobotPlan]:
    """Starts spread over the reachable free space (:func:`nimblenav.fleet.placement.place_robots`),
    each robot's goals as far as possible from the starts (:func:`plan_goals`).

    ``margin`` is extra clearance beyond the robot's radius, so that the inflated costmap still
    leaves the start and goal cells free. Goals are in the same connected region as the starts.
    """
    if n_robots < 1 or goals_per_robot < 1:
        raise ValueError("need at least one robot and one goal per robot")
    region = reachable_region(occ, robot_radius + margin)
    need = n_robots * (1 + goals_per_robot)
    if int(region.sum()) < need * 4:
        raise NoRoomError(f"only {int(region.sum())} cells have room for a robot; {need} poses requested")
    rng = np.random.default_rng(seed)
    robots = place_robots(occ, n_robots, robot_radius + margin, spacing=2 * robot_radius, rng=rng, prefix=prefix)
    return plan_goals(occ, robots, goals_per_robot, rng, region=region)


def plan_goals(occ: OccupancyMap, robots: Sequence[Robot], goals_per_robot: int, rng: np.random.Generator,
               robot_radius: float = BURGER.radius, margin: float = DEFAULT_MARGIN,
               region: Optional[np.ndarray] = None, face_first_leg: bool = True) -> List[RobotPlan]:
    """Goals for robots already standing at their starts, as far as possible from them, in the
    starts' reachable region; each start faces its first leg unless ``face_first_leg`` is off (a
    robot already placed keeps its heading). :class:`NoRoomError` if a start is not in the region."""
    region = reachable_region(occ, robot_radius + margin) if region is None else region
    cells = region_cells(region)
    starts = [np.array(occ.world_to_cell(r.x, r.y), float) for r in robots]
    for r, start in zip(robots, starts):
        if not region[int(start[0]), int(start[1])]:
            raise NoRoomError(f"{r.name} at ({r.x:.2f}, {r.y:.2f}) is not in the map's reachable free space "
                              f"({robot_radius + margin:.2f} m of room)")
    n_robots = len(robots)
    goals = spread_cells(cells, n_robots * goals_per_robot, rng, avoid=np.array(starts))
    # Each round of goals goes to the robots by minimum total distance (Hungarian): a
    # minimum-length matching has no crossing segments, so robots do not cut across each other.
    own_goals: List[List[np.ndarray]] = [[] for _ in range(n_robots)]
    last = list(starts)
    for round_start in range(0, len(goals), n_robots):
        batch = [cells[g] for g in goals[round_start:round_start + n_robots]]
        cost = np.array([[np.linalg.norm(a - b) for b in batch] for a in last])
        for robot, goal in zip(*linear_sum_assignment(cost)):
            own_goals[robot].append(batch[goal])
            last[robot] = batch[goal]
    plans = []
    for robot, start, own in zip(robots, starts, own_goals):
        poses = []
        previous = start
        start_yaw = robot.yaw
        for k, goal in enumerate(own):
            depart, arrive = leg_headings(region, previous, goal, occ.resolution)
            if k == 0 and face_first_leg:
                start_yaw = depart
            poses.append(Pose2D(*occ.cell_to_world(int(goal[0]), int(goal[1])), yaw=arrive))
            previous = goal
        plans.append(RobotPlan(Robot(robot.name, robot.pose._replace(yaw=start_yaw)), tuple(poses)))
    return plans


def _r(value: float) -> float:
    return round(float(value), 3)

def _distance(a: XY, b: XY) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])

def robots_document(plans: Sequence[RobotPlan]) -> Dict[str, Any]:
    """The robots YAML ``multi_turtle.launch robots:=`` reads (:mod:`nimblenav.fleet.robots_file`)."""
    return fleet_robots_document([p.robot for p in plans])

def goal_timeouts(plans: Sequence[RobotPlan], fixed: float = 0.0) -> Dict[str, float]:
    """The dispatcher's limit for each goal (by id): ``fixed`` if given, else from its distance.

    Why from the distance: a goal 25 m away on a user's large map needs two minutes at a
    Burger's 0.22 m/s, a goal in the arena twenty seconds. The limit is 30 s plus three times
    the straight-line time from the farthest start or goal of the mission (paths wind,
    recoveries take time, goals get reassigned), at least 60 s.
    """
    poses = [(p.start.x, p.start.y) for p in plans] + [(g.x, g.y) for p in plans for g in p.goals]
    out: Dict[str, float] = {}
    for plan in plans:
        for i, goal in enumerate(plan.goals):
            # From the farthest pose any robot may come from: the dispatcher may hand the goal
            # to another robot when its own fails.
            travel = max(_distance(q, (goal.x, goal.y)) for q in poses) / BURGER.max_linear
            out[f"{plan.name}_g{i}"] = float(fixed) if fixed > 0 else round(max(60.0, 30.0 + 3.0 * travel), 1)
    return out

def mission_timeout(plans: Sequence[RobotPlan], timeouts: Mapping[str, float], fixed: float = 0.0) -> float:
    """The whole mission's limit: ``fixed`` if given, else twice the busiest robot's goal limits
    plus a minute (room for a failed goal to be retried and handed to another robot)."""
    if fixed > 0:
        return float(fixed)
    busiest = max(sum(timeouts[f"{p.name}_g{i}"] for i in range(len(p.goals))) for p in plans)
    return round(60.0 + 2.0 * busiest, 1)

def mission_document(plans: Sequence[RobotPlan], timeouts: Mapping[str, float], name: str = "demo") -> Dict[str, Any]:
    """The goal dispatcher's mission: each robot's own goals in order (nimblenav.mission's format),
    each with its own ``timeout_s``.

    ``reassign_waypoints`` lets another robot finish a goal its robot could not reach: the
    dispatcher's cooperative behaviour, which the summary then shows.
    """
    return {"name": name, "frame_id": "map", "goal_timeout_s": float(max(timeouts.values())), "max_attempts": 2,
            "reassign_waypoints": True, "agents": [p.name for p in plans],
            "waypoints": {p.name: [{"id": f"{p.name}_g{i}", "x": _r(g.x), "y": _r(g.y), "yaw": _r(g.yaw),
                                    "timeout_s": timeouts[f"{p.name}_g{i}"]}
                                   for i, g in enumerate(p.goals)] for p in plans}}
