"""move_base's recovery behaviours: clear_costmap_recovery and rotate_recovery (ROS-free).

``ClearCostmapRecovery`` forgets obstacle-layer marks outside a square of side ``reset_distance``
around the robot (``conservative_reset`` 3.0 m, ``aggressive_reset`` 4 x circumscribed radius).
``RotateRecovery`` turns the robot a full circle in place: speed ``sqrt(2 acc_lim_theta
dist_left)`` clamped to [min_in_place_vel_theta, max_vel_theta], first past the half turn and then
back to the start yaw, aborting when the remaining arc would put the footprint on a lethal cell
("Rotate recovery can't rotate in place because there is a potential collision."), checked with
the controller's exact outline test (``controller.footprint_cost``).
"""
from __future__ import annotations

import math
from typing import Iterable, Tuple

import numpy as np

from nimblenav.nav.controller import footprint_cost
from nimblenav.nav.costmap import Costmap
from nimblenav.nav.geometry import Pose2D, normalize_angle, shortest_angular_distance
from nimblenav.nav.params import RecoveryParams, TrajectoryPlannerParams


def clear_costmaps(recovery: RecoveryParams, targets: Iterable[Tuple[str, Costmap, Pose2D]]) -> None:
    """Run a ClearCostmapRecovery on ``(name, costmap, robot pose in its frame)`` triples.

    ``affected_maps`` (global, local or both) picks which costmaps are cleared, as the plugin does;
    only obstacle layers are cleared (the default ``layer_names``).
    """
    for name, costmap, robot in targets:
        kind = "global" if name.startswith("global") else "local"
        if recovery.affected_maps not in ("both", kind):
            continue
        costmap.clear_outside(robot[0], robot[1], recovery.reset_distance)


class RotateRecovery:
    """A full in-place turn, stepped one control period at a time by the node."""

    def __init__(self, recovery: RecoveryParams, planner: TrajectoryPlannerParams) -> None:
        self.sim_granularity = recovery.sim_granularity
        self.frequency = recovery.frequency
        self.acc_lim_th = planner.acc_lim_theta
        self.max_vel = planner.max_vel_theta
        self.min_vel = planner.min_in_place_vel_theta
        # rotate_recovery reads ~TrajectoryPlannerROS/yaw_goal_tolerance with its own default 0.10
        self.tolerance = planner.yaw_goal_tolerance
        self.start_yaw = 0.0
        self.got_180 = False
        self.started = False

    def start(self, yaw: float) -> None:
        self.start_yaw = yaw
        self.got_180 = False
        self.started = True

    def step(self, costmap: Costmap, robot: Pose2D) -> Tuple[float, bool, str]:
        """Angular velocity for this period, whether the turn is over, and why it stopped early."""
        if not self.started:
            self.start(robot[2])
        yaw = robot[2]
        if self.got_180 and abs(shortest_angular_distance(yaw, self.start_yaw)) <= self.tolerance:
            return 0.0, True, ""
        if not self.got_180:
            to_180 = abs(shortest_angular_distance(yaw, self.start_yaw + math.pi))
            dist_left = math.pi + to_180
            if to_180 < self.tolerance:
                self.got_180 = True
        else:
            dist_left = abs(shortest_angular_distance(yaw, self.start_yaw))
        # check the footprint along the arc still to turn
        n = max(1, int(dist_left / self.sim_granularity))
        angles = yaw + np.linspace(0.0, dist_left, n + 1)
        poses = np.column_stack((np.full(n + 1, robot[0]), np.full(n + 1, robot[1]),
                                 [normalize_angle(a) for a in angles]))
        if (footprint_cost(costmap, poses) < 0).any():
            return 0.0, True, "Rotate recovery can't rotate in place because there is a potential collision."
        vel = math.sqrt(2 * self.acc_lim_th * dist_left)
        vel = min(max(vel, self.min_vel), self.max_vel)
        return vel, False, ""
