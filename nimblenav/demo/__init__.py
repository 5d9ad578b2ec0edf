"""The demo: NimbleNav's main job in one command, from an overhead image to every robot at its goals.

``options`` (the command line), ``prepare`` (picture, map, plan and mission, made once and held in
memory), ``plan`` (starts, goals, limits), ``run`` (the stack, the mission and the results),
``processes`` (the ROS master, roslaunch and the dispatcher as children), ``display`` (a virtual
screen for rviz and its screenshot), ``report`` (summary, failures, the ROS graph) and ``figure``
(the mission picture). Only ``run`` talks to ROS, through :mod:`nimblenav.ros.demo_observer`.
"""
