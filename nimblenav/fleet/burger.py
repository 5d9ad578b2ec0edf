"""The TurtleBot3 Burger, written once: every module that needs its size, speed or sensor reads it here.

Figures from ROBOTIS' turtlebot3 packages (``turtlebot3_description/urdf/turtlebot3_burger``,
``turtlebot3_bringup``'s limits, the LDS-01 datasheet), as ``../shared/reference`` quotes them.
The costmap's footprint polygon stays in ``config/costmap_common_params.yaml``, where the real
move_base reads it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple


@dataclass(frozen=True)
class TurtleBot3Burger:
    """Geometry, kinematic limits and laser of a TurtleBot3 Burger (metres, seconds, radians)."""

    #: half-width; the simulators model the robot as a disc of this radius
    radius: float = 0.105
    #: body length x width x height, and its longest side (the UAV's scale reference, the paper's ROI)
    size: Tuple[float, float, float] = (0.138, 0.178, 0.192)
    max_linear: float = 0.22
    max_angular: float = 2.84
    wheel_radius: float = 0.033
    wheel_separation: float = 0.160
    #: base_footprint -> base_link height, and base_footprint -> base_scan (x, z)
    base_link_z: float = 0.010
    scan_x: float = -0.032
    scan_z: float = 0.172
    #: LDS-01: range limits and beams per revolution
    range_min: float = 0.12
    range_max: float = 3.5
    beams: int = 360

    @property
    def longest_side(self) -> float:
        """The body's longest horizontal side: what a picture of the robot measures."""
        return max(self.size[0], self.size[1])


#: The one Burger the package knows.
BURGER = TurtleBot3Burger()
