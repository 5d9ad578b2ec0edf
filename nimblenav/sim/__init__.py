"""A small 2-D multi-robot simulator (stage_ros's role), ROS-free.

``grid`` holds the walls, ``lidar`` casts the LDS-01's beams, ``world`` steps diff-drive robots
with collisions; ``nimblenav.ros.simulator`` puts ROS topics around them.
"""
from __future__ import annotations

from nimblenav.sim.grid import GridMap
from nimblenav.sim.lidar import LidarConfig, cast
from nimblenav.sim.world import CollisionEvent, DiffDriveLimits, World

__all__ = ["CollisionEvent", "DiffDriveLimits", "GridMap", "LidarConfig", "World", "cast"]
