"""TrajectoryPlanner-like controller in a kinematic loop: reaches poses, never collides, keeps limits."""
from __future__ import annotations

import math

import numpy as np
import pytest

from nimblenav.nav.controller import TrajectoryPlanner
from nimblenav.nav.costmap import Costmap, Observation
from nimblenav.nav.geometry import shortest_angular_distance
from nimblenav.nav.params import CostmapParams, TrajectoryPlannerParams
from nimblenav.nav.planner import NavfnPlanner

BURGER = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]
RES = 0.05


def world() -> np.ndarray:
    """A 6 x 4 m box with two staggered walls: the robot must slalom."""
    occ = np.zeros((80, 120), np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    occ[:50, 40] = 100
    occ[30:, 80] = 100
    return occ


def burger_params() -> TrajectoryPlannerParams:
    return TrajectoryPlannerParams(max_vel_x=0.22, min_vel_x=0.05, max_vel_theta=2.75, min_vel_theta=-2.75,
                                   min_in_place_vel_theta=0.6, acc_lim_x=2.5, acc_lim_theta=3.2,
                                   holonomic_robot=False, xy_goal_tolerance=0.10, yaw_goal_tolerance=0.17,
                                   sim_time=1.5, vx_samples=6, vtheta_samples=20, sim_period=0.1)


def drive(start, goal, steps: int = 900):
    occ = world()
    gp = CostmapParams(name="global_costmap", static_layer=True, footprint=BURGER, inflation_radius=1.0,
                       cost_scaling_factor=3.0)
    g = Costmap(gp)
    g.set_static_map(occ.ravel(), 120, 80, RES, (0.0, 0.0))
    lp = CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0, footprint=BURGER,
                       inflation_radius=1.0, cost_scaling_factor=3.0)
    local = Costmap(lp)
    plan = NavfnPlanner().make_plan(g, start, goal)
    assert plan.ok, plan.reason
    params = burger_params()
    tp = TrajectoryPlanner(params)
    tp.set_plan(plan.poses)
    walls = np.argwhere(occ == 100)[:, ::-1] * RES + RES / 2
    pose = list(start)
    vel = (0.0, 0.0)
    dt = params.sim_period
    poses = []
    for _ in range(steps):
        near = walls[np.hypot(walls[:, 0] - pose[0], walls[:, 1] - pose[1]) < 3.0]
        local.add_observation(Observation((pose[0], pose[1]), near, 0.0, obstacle_range=3.0, raytrace_range=3.5))
        local.update(tuple(pose))
        res = tp.compute(local, tuple(pose), vel)
        if res.goal_reached:
            return pose, poses, True, g
        cmd = (res.vx, res.vth) if res.ok else (0.0, 0.0)
        # limits: Burger velocities and the acceleration window
        assert abs(cmd[0]) <= 0.22 + 1e-9 and abs(cmd[1]) <= 2.84
        if res.ok and cmd[0] > 0:
            assert cmd[0] - vel[0] <= params.acc_lim_x * dt + 1e-9
        vel = cmd
        pose[2] += vel[1] * dt / 2
        pose[0] += vel[0] * math.cos(pose[2]) * dt
        pose[1] += vel[0] * math.sin(pose[2]) * dt
        pose[2] += vel[1] * dt / 2
        poses.append(tuple(pose))
    return pose, poses, False, g


@pytest.mark.parametrize("start, goal", [((0.5, 0.5, 0.0), (5.5, 3.5, 0.0)),
                                         ((5.5, 0.5, math.pi), (0.6, 3.4, -math.pi / 2)),
                                         ((1.0, 3.0, 0.0), (1.5, 0.6, math.pi))])
def test_controller_reaches_the_goal_without_collision(start, goal, assert_no_collision) -> None:
    pose, poses, reached, g = drive(start, goal)
    assert reached, f"stopped at {pose}"
    assert math.hypot(pose[0] - goal[0], pose[1] - goal[1]) <= 0.10 + 1e-6
    assert abs(shortest_angular_distance(pose[2], goal[2])) <= 0.17 + 1e-6
    assert_no_collision(poses, g)


def test_no_valid_control_when_a_wall_cuts_the_local_window() -> None:
    lp = CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0, footprint=BURGER,
                       inflation_radius=0.3, cost_scaling_factor=3.0)
    local = Costmap(lp)
    wall = np.column_stack((np.full(80, 0.6), np.linspace(-2.0, 2.0, 80)))
    local.add_observation(Observation((0.0, 0.0), wall, 0.0, obstacle_range=3.0, raytrace_range=3.5))
    local.update((0.0, 0.0, 0.0))
    tp = TrajectoryPlanner(burger_params())
    tp.set_plan(np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    res = tp.compute(local, (0.0, 0.0, 0.0), (0.0, 0.0))
    assert not res.ok and "unreachable" in res.reason


def test_empty_plan_is_no_control() -> None:
    local = Costmap(CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0))
    assert not TrajectoryPlanner().compute(local, (0.0, 0.0, 0.0), (0.0, 0.0)).ok
