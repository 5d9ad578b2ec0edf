"""ROS-free navigation algorithms behind NimbleNav's move_base stand-in.

``params`` (the real parameter names and defaults), ``costmap`` (costmap_2d layers and
inflation), ``planner`` (navfn-like Dijkstra on scikit-image's MCP), ``controller``
(TrajectoryPlannerROS-like dynamic window), ``recovery`` (clear costmaps, rotate in place),
``geometry`` (planar pose helpers) and ``executive`` (move_base's state machine).
"""
from __future__ import annotations
