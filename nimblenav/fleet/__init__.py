"""The fleet: robots (name, start pose, machine), the TurtleBot3 Burger, robots files, placement,
and the launch files, rviz config and Stage world a fleet is expanded into.

Modules: ``robot`` (the Robot model), ``burger`` (the Burger's spec), ``robots_file`` (the robots
YAML and the simulator's ``~robots``), ``placement`` (where robots can start), ``stack`` (real
nodes or stand-ins), ``launch_xml``, ``rviz``, ``stage_world`` (what a fleet is written as) and
``expand`` (``expand_fleet``, which multi_turtle.launch runs).
"""
from __future__ import annotations

from nimblenav.fleet.burger import BURGER, TurtleBot3Burger
from nimblenav.fleet.robot import FleetError, Machine, Pose2D, Robot, RobotFrames
from nimblenav.fleet.robots_file import load_robots, parse_robots

__all__ = ["BURGER", "FleetError", "Machine", "Pose2D", "Robot", "RobotFrames", "TurtleBot3Burger",
           "load_robots", "parse_robots"]
