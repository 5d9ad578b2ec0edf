"""Hosts of their own on one machine: network namespaces, a bridge, an sshd per robot host.

What roslaunch's ``<machine>`` needs to start a robot's nodes "on the robot", tested here for real:
:class:`~nimblenav.hosts.cluster.HostCluster` (the multi-host tests, ``run_demo --hosts N``,
``bench/mission.py --hosts``). ``python -m nimblenav.hosts clean`` removes what a killed run left.
"""
from nimblenav.hosts.cluster import STATE_FILE, HostCluster, clean
from nimblenav.hosts.netns import HostError, NetHost, can_make_namespaces

__all__ = ["STATE_FILE", "HostCluster", "HostError", "NetHost", "can_make_namespaces", "clean"]
