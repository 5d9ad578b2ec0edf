"""scan_frame_fix strips stage_ros's leading slash and nothing else (no master needed)."""
from __future__ import annotations

from sensor_msgs.msg import LaserScan

from nimblenav.ros.scan_frame_fix import strip_frame


def test_strip_frame_only_touches_the_frame() -> None:
    msg = LaserScan()
    msg.header.frame_id = "/turtle_0/base_laser_link"
    msg.header.seq = 7
    msg.ranges = [1.0, 2.0]
    msg.angle_increment = 0.01
    out = strip_frame(msg)
    assert out.header.frame_id == "turtle_0/base_laser_link"
    assert (out.header.seq, list(out.ranges), out.angle_increment) == (7, [1.0, 2.0], 0.01)
    msg.header.frame_id = "turtle_0/base_scan"
    assert strip_frame(msg).header.frame_id == "turtle_0/base_scan"
