"""How the controller gets out of tight spots (issue 7 (a)): rotations while escaping, leaving a graze."""
from __future__ import annotations

import math

import numpy as np

from nimblenav.nav.controller import TrajectoryPlanner, _body, footprint_cost
from nimblenav.nav.costmap import Costmap
from nimblenav.nav.params import CostmapParams, TrajectoryPlannerParams

BURGER = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]
RES = 0.05


def burger_params() -> TrajectoryPlannerParams:
    return TrajectoryPlannerParams(max_vel_x=0.22, min_vel_x=0.05, max_vel_theta=2.75, min_vel_theta=-2.75,
                                   min_in_place_vel_theta=0.6, escape_vel=-0.1, acc_lim_x=2.5, acc_lim_theta=3.2,
                                   holonomic_robot=False, xy_goal_tolerance=0.10, yaw_goal_tolerance=0.17,
                                   sim_time=1.5, vx_samples=6, vtheta_samples=20, sim_period=0.1)


def costmap_with(occ: np.ndarray) -> Costmap:
    h, w = occ.shape
    cm = Costmap(CostmapParams(name="local_costmap", static_layer=True, footprint=BURGER, inflation_radius=1.0,
                               cost_scaling_factor=3.0))
    cm.set_static_map(occ.ravel(), w, h, RES, (0.0, 0.0))
    return cm


def straight_plan(a, b, n: int = 40) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)[:, None]
    xy = np.asarray(a)[None, :] + t * (np.asarray(b) - np.asarray(a))[None, :]
    yaw = math.atan2(b[1] - a[1], b[0] - a[0])
    return np.column_stack((xy, np.full(n, yaw)))


def test_escaping_robot_still_turns_in_place() -> None:
    """TrajectoryPlanner forbids forward motion while escaping, not rotations: with the plan behind
    it and room to turn, an escaping robot turns rather than backing on."""
    occ = np.zeros((60, 60), np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    cm = costmap_with(occ)
    tp = TrajectoryPlanner(burger_params())
    robot = (1.5, 1.5, 0.0)
    tp.set_plan(straight_plan((1.5, 1.5), (0.3, 1.5)))
    tp.escaping, tp.escape_origin = True, robot
    res = tp.compute(cm, robot, (0.0, 0.0))
    assert res.ok and res.vx == 0.0 and abs(res.vth) >= 0.6


def test_a_grazing_footprint_can_leave_the_graze() -> None:
    """The padded footprint's side 5 mm over a wall cell (the body clear), driving along the wall:
    every rollout from here touches it (so TrajectoryPlanner would back up blindly), yet a motion
    that keeps the body clear is a valid control."""
    occ = np.zeros((60, 60), np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    occ[:, 30] = 100                                   # wall x 1.50-1.55
    cm = costmap_with(occ)
    side = 0.105 + 0.01                                # padded half-width
    robot = (1.5 - side + 0.005, 1.0, math.pi / 2)     # padding 5 mm into the wall, body 5 mm clear
    assert footprint_cost(cm, np.array([robot]))[0] < 0
    assert footprint_cost(cm, np.array([robot]), _body(cm))[0] >= 0
    tp = TrajectoryPlanner(burger_params())
    tp.set_plan(straight_plan((robot[0], robot[1]), (1.0, 2.5)))
    res = tp.compute(cm, robot, (0.0, 0.0))
    assert res.ok, res.reason
    assert (footprint_cost(cm, res.trajectory, _body(cm)) >= 0).all()


def test_no_motion_when_the_body_itself_touches() -> None:
    occ = np.zeros((60, 60), np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    occ[:, 30] = 100
    cm = costmap_with(occ)
    robot = (1.5 - 0.105 + 0.005, 1.0, math.pi / 2)     # the body's side 5 mm into the wall
    tp = TrajectoryPlanner(burger_params())
    tp.set_plan(straight_plan((robot[0], robot[1]), (1.0, 2.5)))
    res = tp.compute(cm, robot, (0.0, 0.0))
    assert not res.ok and "collide" in res.reason
