#!/usr/bin/env bash
# roslaunch <machine env-loader="..."> for a robot's computer: set up ROS and NimbleNav, then
# run the command roslaunch gives (its remote roslaunch child). Install the repository at the
# same path on every robot (or point env_loader in the robots YAML at this file's copy there).
# ROS_IP (or ROS_HOSTNAME) must be this robot's address as the ground station reaches it: set it,
# or leave both unset and the address the ground station's ssh came in on is used (SSH_CONNECTION).
set -e
had_hostname="${ROS_HOSTNAME+set}"
if [ -z "$had_hostname" ] && [ -z "${ROS_IP:-}" ] && [ -n "${SSH_CONNECTION:-}" ]; then
  # "client_ip client_port server_ip server_port": the server's is this robot's reachable address
  ROS_IP="$(echo "$SSH_CONNECTION" | cut -d' ' -f3)"
  export ROS_IP
fi
# -P: the catkin workspace links this folder; env.sh must be found in the checkout itself
here="$(cd -P "$(dirname "${BASH_SOURCE[0]}")" && cd .. && pwd)"
[ -f /opt/ros/noetic/setup.bash ] && . /opt/ros/noetic/setup.bash
# env.sh overlays the catkin workspace and puts the venv first on PATH; a plain catkin
# workspace (~/catkin_ws) works too: set NIMBLENAV_SETUP to its devel/setup.bash.
if [ -n "${NIMBLENAV_SETUP:-}" ]; then . "$NIMBLENAV_SETUP"; else . "$here/env.sh"; fi
# env.sh defaults ROS_HOSTNAME to localhost (right for one computer, wrong across machines), and
# ROS_HOSTNAME wins over ROS_IP: if only ROS_IP was given, keep it in charge.
if [ -z "$had_hostname" ] && [ -n "${ROS_IP:-}" ]; then unset ROS_HOSTNAME; fi
exec "$@"
