"""NimbleNav: one overhead UAV picture becomes a shared map for a fleet of TurtleBot3s.

Everything outside :mod:`nimblenav.ros` imports without ROS, so the algorithms can be tested
with plain pytest and reused outside ROS.
"""

__version__ = "0.1.0"
