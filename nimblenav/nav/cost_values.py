"""costmap_2d's cost values (cost_values.h), shared by the costmap and the footprint kernel (ROS-free)."""
from __future__ import annotations

FREE_SPACE = 0
INSCRIBED_INFLATED_OBSTACLE = 253
LETHAL_OBSTACLE = 254
NO_INFORMATION = 255
