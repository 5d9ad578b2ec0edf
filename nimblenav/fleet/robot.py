"""A robot of the fleet: its name (= ROS namespace and frame prefix), start pose and machine.

One model for every user (launch generation, simulator, demo): the frames and topics a robot
has follow from its name, so nothing else needs to store them.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Optional, Tuple

from nimblenav.nav.geometry import Pose2D

__all__ = ["PALETTE", "FleetError", "Machine", "Pose2D", "Robot", "RobotFrames", "check_name", "robot_rgb"]

#: ROS graph base names: a letter, then letters, digits and underscores.
NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
#: Robot colours for rviz, stage and figures (RGB 0-255), cycled in robot order.
PALETTE = ((230, 60, 50), (40, 120, 230), (40, 180, 80), (240, 170, 30), (160, 70, 200),
           (20, 190, 190), (230, 90, 170), (120, 120, 120))


class FleetError(ValueError):
    """A robots file or option that cannot make a valid fleet; the message says what to fix."""


def check_name(name: str, where: str) -> str:
    """``name`` if it is a ROS base name, else a :class:`FleetError` saying what one is."""
    if not NAME_RE.match(name):
        raise FleetError(f"{where}: name {name!r} is not a ROS base name "
                         "(letter first, then letters, digits, underscores)")
    return name


def robot_rgb(index: int) -> Tuple[int, int, int]:
    """The colour of the ``index``-th robot (RGB 0-255)."""
    return PALETTE[index % len(PALETTE)]


@dataclass(frozen=True)
class Machine:
    """Where a robot's nodes run: roslaunch ``<machine>`` attributes (name = the robot's name)."""

    address: str
    user: str = ""
    env_loader: str = ""
    ssh_port: int = 22
    timeout: float = 10.0


@dataclass(frozen=True)
class RobotFrames:
    """The tf frames of one robot (turtlebot3 names under the robot's prefix)."""

    odom: str
    base_footprint: str
    base_link: str
    base_scan: str


@dataclass(frozen=True)
class Robot:
    """One robot: ``name`` (its namespace and tf prefix), start ``pose`` in ``map``, optional ``machine``."""

    name: str
    pose: Pose2D = Pose2D(0.0, 0.0, 0.0)
    machine: Optional[Machine] = None

    @classmethod
    def at(cls, name: str, x: float, y: float, yaw: float = 0.0, machine: Optional[Machine] = None) -> Robot:
        """A robot named ``name`` starting at (x, y, yaw)."""
        return cls(name, Pose2D(float(x), float(y), float(yaw)), machine)

    @property
    def x(self) -> float:
        return self.pose.x

    @property
    def y(self) -> float:
        return self.pose.y

    @property
    def yaw(self) -> float:
        return self.pose.yaw

    @property
    def frames(self) -> RobotFrames:
        """``<name>/odom``, ``<name>/base_footprint``, ``<name>/base_link``, ``<name>/base_scan``."""
        n = self.name
        return RobotFrames(f"{n}/odom", f"{n}/base_footprint", f"{n}/base_link", f"{n}/base_scan")
