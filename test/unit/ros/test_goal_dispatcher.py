"""goal_dispatcher's message helpers (no master needed): goals, plan lengths, the map check."""
from __future__ import annotations

import math
import threading

import pytest

rospy = pytest.importorskip("rospy")
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402

from nimblenav.mission import GoalSpec  # noqa: E402
from nimblenav.ros.goal_dispatcher import (  # noqa: E402
    MasterWatch,
    goal_message,
    map_check_from_msg,
    map_problem,
    path_length,
)


def test_goal_message_frame_position_and_unit_quaternion():
    msg = goal_message(GoalSpec("g", 1.5, -2.0, yaw=2.0), "map", rospy.Time(5))
    pose = msg.target_pose
    assert pose.header.frame_id == "map" and pose.header.stamp == rospy.Time(5)
    assert (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z) == (1.5, -2.0, 0.0)
    q = pose.pose.orientation
    assert q.x == 0.0 and q.y == 0.0
    assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0)
    assert math.isclose(2 * math.atan2(q.z, q.w), 2.0)


def test_path_length_sums_segments():
    poses = []
    for x, y in [(0, 0), (3, 4), (3, 5)]:
        p = PoseStamped()
        p.pose.position.x, p.pose.position.y = x, y
        poses.append(p)
    assert path_length(poses) == pytest.approx(6.0)
    assert path_length(poses[:1]) == 0.0


def test_map_check_from_occupancy_grid_message():
    msg = OccupancyGrid()
    msg.info.resolution, msg.info.width, msg.info.height = 0.5, 4, 2
    msg.info.origin.position.x, msg.info.origin.position.y = -1.0, 0.0
    msg.data = [0, 0, 0, 100,
                0, 0, 0, 0]
    loose = map_check_from_msg(msg, refuse_occupied=False)
    strict = map_check_from_msg(msg, refuse_occupied=True)
    assert loose(0.75, 0.25) is None and "obstacle" in strict(0.75, 0.25)
    assert strict(0.75, 0.75) is None
    assert "off the map" in loose(1.1, 0.5) and "off the map" in loose(-1.1, 0.5)


def _grid(width=4, height=2, resolution=0.5, cells=None):
    msg = OccupancyGrid()
    msg.info.resolution, msg.info.width, msg.info.height = resolution, width, height
    msg.info.origin.orientation.w = 1.0
    msg.data = [0] * (width * height) if cells is None else cells
    return msg


@pytest.mark.parametrize("change, words", [
    ({"cells": [0] * 7}, "7 cells of data for 4 x 2"),
    ({"width": 0, "cells": []}, "empty grid"),
    ({"resolution": 0.0}, "resolution 0.0"),
    ({"resolution": float("nan")}, "resolution nan"),
    ({"resolution": -1.0}, "not a positive"),
])
def test_map_problem_names_what_is_malformed(change, words):
    assert words in map_problem(_grid(**change))


def test_map_problem_catches_a_nan_origin_and_passes_a_good_grid():
    assert map_problem(_grid()) is None
    for field in ("x", "y"):
        bad = _grid()
        setattr(bad.info.origin.position, field, float("nan"))
        assert "origin" in map_problem(bad)
    bad = _grid()
    bad.info.origin.orientation.w = float("inf")
    assert "orientation" in map_problem(bad)


def test_master_watch_answers_and_goes_silent_when_the_master_is_gone():
    from xmlrpc.server import SimpleXMLRPCServer

    server = SimpleXMLRPCServer(("127.0.0.1", 0), logRequests=False)
    server.register_function(lambda caller: [1, "", 4242], "getPid")
    port = server.server_address[1]
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    watch = MasterWatch(f"http://127.0.0.1:{port}/", "/test", timeout_s=1.0)
    watch.last_ok -= 100.0
    assert watch.poll() and watch.silent_s() < 1.0
    server.shutdown()
    server.server_close()
    watch.last_ok -= 100.0
    assert not watch.poll()
    assert watch.silent_s() >= 100.0 and watch.last_error
