"""Regression (issue 7): the controller drives a Burger through demo-like narrow corridors and around
thin wall tips, in a ROS-free kinematic loop with move_base's replanning and oscillation watch."""
from __future__ import annotations

import math
from typing import List, Tuple

import numpy as np
import pytest

from nimblenav.nav.controller import TrajectoryPlanner, footprint_cost
from nimblenav.nav.costmap import LETHAL_OBSTACLE, Costmap, Observation
from nimblenav.nav.params import CostmapParams, TrajectoryPlannerParams
from nimblenav.nav.planner import NavfnPlanner

BURGER = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]
RES = 0.05


def maze(corridor: float) -> np.ndarray:
    """A serpentine: outer box and 0.1 m walls from alternate sides, ``corridor`` m apart (demo-like)."""
    gap = int(round(corridor / RES))
    n_walls = 3
    h = (n_walls + 1) * (gap + 2) + 1
    w = int(round(2.4 / RES))
    occ = np.zeros((h, w), np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    for i in range(n_walls):
        row = (i + 1) * (gap + 2) - 1
        if i % 2 == 0:
            occ[row:row + 2, gap + 1:] = 100   # opening on the left, one corridor wide
        else:
            occ[row:row + 2, :w - gap - 1] = 100
    return occ


def scan(occ: np.ndarray, pose, beams: int = 360, max_range: float = 3.5,
         origin: Tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """A laser's hit points: the first wall cell along each beam (walls hide what is behind them)."""
    h, w = occ.shape
    ang = np.linspace(-math.pi, math.pi, beams, endpoint=False)
    r = np.arange(0.0, max_range, RES / 2)
    xs = pose[0] + np.outer(np.cos(ang), r)
    ys = pose[1] + np.outer(np.sin(ang), r)
    mx = np.clip(((xs - origin[0]) / RES).astype(int), 0, w - 1)
    my = np.clip(((ys - origin[1]) / RES).astype(int), 0, h - 1)
    hit = occ[my, mx] == 100
    first = np.argmax(hit, axis=1)
    ok = hit[np.arange(beams), first]
    return np.column_stack((xs[ok, first[ok]], ys[ok, first[ok]]))


def burger_params() -> TrajectoryPlannerParams:
    """config/base_local_planner_params.yaml (TurtleBot3 Burger)."""
    return TrajectoryPlannerParams(max_vel_x=0.22, min_vel_x=0.05, max_vel_theta=2.75, min_vel_theta=-2.75,
                                   min_in_place_vel_theta=0.6, escape_vel=-0.1, acc_lim_x=2.5, acc_lim_theta=3.2,
                                   holonomic_robot=False, xy_goal_tolerance=0.10, yaw_goal_tolerance=0.17,
                                   sim_time=1.5, vx_samples=6, vtheta_samples=20, sim_period=0.1,
                                   path_distance_bias=0.6, goal_distance_bias=0.8, occdist_scale=0.01,
                                   heading_lookahead=0.325)


def drive(occ: np.ndarray, start, goal, steps: int = 2500,
          see_all: bool = False,
          origin: Tuple[float, float] = (0.0, 0.0)) -> Tuple[str, List[Tuple[float, float, float]], Costmap]:
    """Replan at 2 Hz, control at 10 Hz; 'oscillating' as move_base (0.2 m within 10 s).

    The local costmap sees a laser's first hits, or with ``see_all`` every wall cell within 3 m.
    """
    h, w = occ.shape
    g = Costmap(CostmapParams(name="global_costmap", static_layer=True, footprint=BURGER, inflation_radius=1.0,
                              cost_scaling_factor=3.0))
    g.set_static_map(occ.ravel(), w, h, RES, origin)
    local = Costmap(CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0,
                                  footprint=BURGER, inflation_radius=1.0, cost_scaling_factor=3.0))
    tp = TrajectoryPlanner(burger_params())
    walls = np.argwhere(occ == 100)[:, ::-1] * RES + RES / 2 + np.asarray(origin)
    pose = list(start)
    vel = (0.0, 0.0)
    ref, t_ref = tuple(pose), 0
    poses = []
    for k in range(steps):
        if k % 5 == 0:
            plan = NavfnPlanner().make_plan(g, tuple(pose), goal)
            assert plan.ok, plan.reason
            tp.set_plan(plan.poses)
        if see_all:
            hits = walls[np.hypot(walls[:, 0] - pose[0], walls[:, 1] - pose[1]) < 3.0]
        else:
            hits = scan(occ, pose, origin=origin)
        local.add_observation(Observation((pose[0], pose[1]), hits, 0.0, obstacle_range=3.0, raytrace_range=3.5))
        local.update(tuple(pose))
        res = tp.compute(local, tuple(pose), vel)
        if res.goal_reached:
            return "reached", poses, g
        vel = (res.vx, res.vth) if res.ok else (0.0, 0.0)
        if math.hypot(pose[0] - ref[0], pose[1] - ref[1]) >= 0.2:
            ref, t_ref = tuple(pose), k
        if k - t_ref > 100:
            return "oscillating", poses, g
        pose[2] += vel[1] * 0.05
        pose[0] += vel[0] * math.cos(pose[2]) * 0.1
        pose[1] += vel[0] * math.sin(pose[2]) * 0.1
        pose[2] += vel[1] * 0.05
        poses.append(tuple(pose))
    return "timeout", poses, g


def heading_reversals(poses, min_step: float = 0.03) -> int:
    """Sign changes of the turn rate over the run, counting only steps that turn > ``min_step`` rad.

    0.03 rad a 0.1 s step is 0.3 rad/s: steering corrections of a few hundredths do not count,
    weaving from wall to wall does.
    """
    yaw = np.unwrap(np.array(poses)[:, 2])
    turns = np.diff(yaw)
    signs = np.sign(turns[np.abs(turns) > min_step])
    return int((np.diff(signs) != 0).sum())


@pytest.mark.parametrize("corridor", [0.6, 0.7, 0.8])
def test_burger_threads_a_serpentine_maze(corridor: float, assert_no_collision) -> None:
    """Issue 7 (b): at 0.6 m the robot used to cut the wall tips at the U-turns with its side, wedge
    itself and back out and in until move_base's oscillation watch gave up."""
    occ = maze(corridor)
    h, w = occ.shape
    start = (2.4 - 0.4, (corridor + RES) / 2, math.pi)
    goal = (2.4 - 0.4, (h - 1) * RES - corridor / 2, 0.0)
    outcome, poses, g = drive(occ, start, goal)
    assert outcome == "reached", f"{outcome} at {poses[-1] if poses else start}"
    assert_no_collision(poses, g)
    # three U-turns need two changes of turning direction; weaving or backing and filling makes many
    assert heading_reversals(poses) <= 4


@pytest.mark.parametrize("start", [(0.4, 0.35, 0.3), (0.4, 0.45, -0.3)])
def test_burger_keeps_straight_in_a_0_6_m_corridor(start, assert_no_collision) -> None:
    """A 4 m straight corridor 0.6 m wide, started off the centre line and askew: the robot settles
    on the plan (navfn's centre line) without weaving from side to side."""
    occ = np.zeros((16, 90), np.int8)
    occ[0:2, :] = occ[14:16, :] = occ[:, 0] = occ[:, -1] = 100  # free rows 2..13: 0.6 m
    outcome, poses, g = drive(occ, start, (4.0, 0.4, 0.0))
    assert outcome == "reached", f"{outcome} at {poses[-1] if poses else start}"
    assert_no_collision(poses, g)
    assert heading_reversals(poses) <= 2
    p = np.array(poses)
    assert np.abs(p[p[:, 0] > 1.5, 1] - 0.4).max() < 0.06


def test_burger_rounds_the_wall_tip_of_the_seed_1_demo_maze(tmp_path) -> None:
    """The demo's scene seed 1, turtle_1's second goal: the plan hugs a wall tip in a 0.75 m corridor.

    Before the fix the controller crept at min_vel_x into the pocket beside the tip, backed out
    (escape), crept in again and move_base aborted "Robot is oscillating".
    """
    from nimblenav.demo.options import parse_options
    from nimblenav.demo.prepare import make_map, overhead_image, plan_robots
    from nimblenav.mapping.map_files import read_map

    opts = parse_options(["--scene-seed", "1"])
    image, _ = overhead_image(opts)
    occ_map = read_map(make_map(image, opts, str(tmp_path)).yaml_path)
    assert occ_map.resolution == pytest.approx(RES)
    start, goal = plan_robots(occ_map, opts)[1].goals[:2]
    # the poses as the demo's mission.yaml sends them (rounded), the goal it lost
    start = (round(start.x, 3), round(start.y, 3), round(start.yaw, 3))
    goal = (round(goal.x, 3), round(goal.y, 3), round(goal.yaw, 3))
    outcome, poses, _ = drive(occ_map.data, start, goal, steps=1500, see_all=True,
                              origin=(occ_map.origin[0], occ_map.origin[1]))
    assert outcome == "reached", f"{outcome} at {poses[-1] if poses else start}"


@pytest.mark.parametrize("seed", [2, 3])
def test_burger_leaves_its_start_in_the_seed_2_and_3_demo_mazes(seed: int, tmp_path, assert_no_collision) -> None:
    """Issue 7 (a): the demo's turtle_1, start to first goal, scene seeds 2 and 3.

    Seed 2: navfn's plan squeezes through a 0.2 m gap (costmap_2d's inscribed radius is the
    Burger's 0.051 m front, so the gap's cells cost only 217) that the 0.23 m padded footprint
    cannot pass; seed 3: the plan rounds a wall tip at 0.08 m. The robot used to wedge itself
    (every rollout illegal, including the first pose after a millimetre's graze) and move_base
    aborted "Failed to find a valid control" or reported oscillation.
    """
    from nimblenav.demo.options import parse_options
    from nimblenav.demo.prepare import make_map, overhead_image, plan_robots
    from nimblenav.mapping.map_files import read_map

    opts = parse_options(["--scene-seed", str(seed)])
    image, _ = overhead_image(opts)
    occ_map = read_map(make_map(image, opts, str(tmp_path)).yaml_path)
    robot = plan_robots(occ_map, opts)[1]
    start, goal = robot.start, robot.goals[0]
    # the poses as the demo's robots.yaml and mission.yaml give them (rounded)
    start = (round(start.x, 3), round(start.y, 3), round(start.yaw, 3))
    goal = (round(goal.x, 3), round(goal.y, 3), round(goal.yaw, 3))
    outcome, poses, g = drive(occ_map.data, start, goal, steps=1500,
                              origin=(occ_map.origin[0], occ_map.origin[1]))
    assert outcome == "reached", f"{outcome} at {poses[-1] if poses else start}"
    assert_no_collision(poses, g)


def test_footprint_clearing_keeps_a_wall_tip_beside_a_legal_footprint() -> None:
    """Issue 7 (c): the tip of a one-cell-thick wall beside the padded footprint's corner, which it
    does not touch, stays lethal in the local costmap. Footprint clearing used to fill the polygon
    through its vertices' cells (as costmap_2d's setConvexPolygonCost), freeing cells up to a cell
    outside it: the tip vanished and the robot drove its padded footprint, then its body, over it."""
    params = CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0, footprint=BURGER,
                           inflation_radius=1.0, cost_scaling_factor=3.0)
    # a wall one cell thick (y 2.05-2.10) from x = 0.65 rightwards, its tip cell centred at (0.675, 2.075)
    wall = np.column_stack((0.675 + RES * np.arange(20), np.full(20, 2.075)))
    # where the wall really is, to tell which footprints touch it
    occ = np.zeros((60, 60), np.int8)
    occ[41, 13:33] = 100
    ref = Costmap(CostmapParams(name="global_costmap", static_layer=True, footprint=BURGER, inflation_layer=False))
    ref.set_static_map(occ.ravel(), 60, 60, RES, (0.0, 0.0))
    rng = np.random.default_rng(3)
    lost = 0
    for _ in range(400):
        # about the pose of the 0.6 m serpentine where it happened: the padded corner near the tip
        pose = (0.60 + rng.uniform(-0.03, 0.03), 1.96 + rng.uniform(-0.03, 0.03), 2.55 + rng.uniform(-0.3, 0.3))
        cm = Costmap(params)
        cm.update(pose)
        cm.add_observation(Observation(pose[:2], wall, 0.0, obstacle_range=3.0, raytrace_range=3.5))
        cm.update(pose)
        if footprint_cost(ref, np.array([pose]))[0] < 0:
            continue  # the footprint does touch the wall: clearing it is costmap_2d's rule
        lost += int(cm.cost_at(0.675, 2.075) != LETHAL_OBSTACLE)
    assert lost == 0, f"the tip cell was cleared beside {lost} legal footprints"
