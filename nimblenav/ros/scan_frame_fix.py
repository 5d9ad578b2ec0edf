"""``scan_frame_fix``: republish stage_ros's laser scans with a tf2-valid frame id.

stage_ros 1.8.0 (Noetic) stamps ``/robot/base_scan`` with ``frame_id`` ``/robot/base_laser_link``;
tf2 rejects a leading slash ("Invalid argument ... tf2 frame_ids cannot start with a '/'"), so
the real costmap's obstacle layer and rviz drop every scan (stage_ros issues #68/#69, fix PRs
never merged). This relay subscribes ``base_scan`` and publishes ``scan`` (both relative to its
namespace) with the slash stripped; nothing else in the message changes. Used by
``launch/include/robot.launch`` for ``sim:=stage``.
"""
from __future__ import annotations

import rospy
from sensor_msgs.msg import LaserScan


def strip_frame(msg: LaserScan) -> LaserScan:
    """The same scan with leading slashes removed from ``header.frame_id`` (in place)."""
    msg.header.frame_id = msg.header.frame_id.lstrip("/")
    return msg


def main() -> None:
    """Relay ``base_scan`` -> ``scan`` until shutdown."""
    rospy.init_node("scan_frame_fix")
    pub = rospy.Publisher("scan", LaserScan, queue_size=5)

    def relay(msg: LaserScan) -> None:
        pub.publish(strip_frame(msg))

    rospy.Subscriber("base_scan", LaserScan, relay, queue_size=5)
    rospy.spin()
