# Source this (after ./setup.sh) to put NimbleNav's venv first on PATH for every ROS process
# and overlay its catkin workspace:   source env.sh
_nimblenav_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
[ -f /opt/ros/noetic/setup.bash ] && . /opt/ros/noetic/setup.bash
# The upstream navigation stack and stage_ros built by ./setup.sh --upstream (Debian 12), if any:
# sourced first, so NimbleNav's workspace extends it.
[ -f "${NIMBLENAV_WS:-$_nimblenav_root/.ws}/upstream.bash" ] && . "${NIMBLENAV_WS:-$_nimblenav_root/.ws}/upstream.bash"
. "${NIMBLENAV_WS:-$_nimblenav_root/.ws}/devel/setup.bash" --extend
export PATH="${NIMBLENAV_VENV:-$_nimblenav_root/.venv}/bin:$PATH"
# Node URIs on localhost: the machine's hostname may not resolve.
export ROS_HOSTNAME="${ROS_HOSTNAME:-localhost}"
export PYTHONDONTWRITEBYTECODE=1
unset _nimblenav_root
