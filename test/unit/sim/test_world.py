"""World stepping: diff-drive kinematics, limits, watchdog, collisions with walls and robots."""
from __future__ import annotations

import math

import numpy as np
import pytest

from nimblenav.fleet import Robot
from nimblenav.sim.grid import GridMap
from nimblenav.sim.world import DiffDriveLimits, World

RES = 0.05
DT = 1.0 / 30


def open_room(width: int = 200, height: int = 200) -> GridMap:
    """10 x 10 m, walls one cell thick all round: free x, y in [0.05, 9.95]."""
    g = np.full((height, width), 100, dtype=np.int8)
    g[1:-1, 1:-1] = 0
    return GridMap(g, RES, (0.0, 0.0))


def run(world: World, seconds: float, commands: dict) -> None:
    for _ in range(int(round(seconds / world.dt))):
        for name, (v, w) in commands.items():
            world.set_command(name, v, w)
        world.step()


def test_straight_line_and_in_place_rotation():
    world = World(open_room(), [Robot.at("a", 2.0, 5.0, 0.0)], DT)
    run(world, 3.0, {"a": (0.2, 0.0)})
    assert world.poses[0] == pytest.approx([2.6, 5.0, 0.0], abs=1e-9)
    run(world, 1.0, {"a": (0.0, 1.0)})
    assert world.poses[0] == pytest.approx([2.6, 5.0, 1.0], abs=1e-9)


def test_constant_arc_lands_on_the_circle():
    # v = 0.2, w = 0.5: a circle of radius 0.4 m; after t the heading is w t and the
    # position is centre + R (sin(w t), -cos(w t)) with the centre R to the left of the start.
    world = World(open_room(), [Robot.at("a", 5.0, 5.0, 0.0)], DT)
    run(world, 4.0, {"a": (0.2, 0.5)})
    R, th = 0.4, 0.5 * 4.0
    assert world.poses[0] == pytest.approx([5.0 + R * math.sin(th), 5.0 + R - R * math.cos(th), th], abs=1e-9)


def test_limits_are_the_burgers():
    world = World(open_room(), [Robot.at("a", 2.0, 5.0, 0.0)], DT)
    run(world, 1.0, {"a": (1.0, 10.0)})
    assert world.velocities[0] == pytest.approx([0.22, 2.84])
    run(world, 1.0, {"a": (-1.0, -10.0)})
    assert world.velocities[0] == pytest.approx([-0.22, -2.84])


def test_watchdog_stops_a_robot_whose_commands_stop():
    world = World(open_room(), [Robot.at("a", 2.0, 5.0, 0.0)], DT, watchdog_timeout=0.25)
    world.set_command("a", 0.2, 0.0)
    for _ in range(30):
        world.step()
    # It drove the steps that began while the command was fresh (t = 0 .. 7/30 <= 0.25 s).
    assert world.poses[0, 0] == pytest.approx(2.0 + 0.2 * 8 * DT, abs=1e-9)
    assert world.velocities[0] == pytest.approx([0.0, 0.0])


def test_bad_commands_are_refused_with_a_clear_error():
    world = World(open_room(), [Robot.at("a", 2.0, 5.0, 0.0)], DT)
    with pytest.raises(ValueError, match="finite"):
        world.set_command("a", float("nan"), 0.0)
    with pytest.raises(KeyError, match="no robot named 'b'"):
        world.set_command("b", 0.1, 0.0)
    with pytest.raises(ValueError, match="unique"):
        World(open_room(), [Robot.at("a", 1, 1), Robot.at("a", 2, 2)], DT)


def test_odometry_is_relative_to_the_start_and_wheels_turn():
    world = World(open_room(), [Robot.at("a", 3.0, 4.0, math.pi / 2)], DT)
    run(world, 2.0, {"a": (0.1, 0.0)})
    assert world.poses[0] == pytest.approx([3.0, 4.2, math.pi / 2], abs=1e-9)
    assert world.odom_poses[0] == pytest.approx([0.2, 0.0, 0.0], abs=1e-9)
    # Both wheels rolled 0.2 m: 0.2 / 0.033 rad.
    assert world.wheel_positions[0] == pytest.approx([0.2 / 0.033] * 2, rel=1e-9)
    run(world, 1.0, {"a": (0.0, 1.0)})  # spin left: the left wheel goes back, the right forward
    lim = DiffDriveLimits()
    spin = 1.0 * lim.wheel_separation / 2 / lim.wheel_radius
    assert world.wheel_positions[0] == pytest.approx([0.2 / 0.033 - spin, 0.2 / 0.033 + spin], rel=1e-9)


def test_robot_stops_at_a_wall_and_the_collision_is_counted_once():
    world = World(open_room(), [Robot.at("a", 9.0, 5.0, 0.0)], DT)
    events = []
    for _ in range(300):  # 10 s at 0.22 m/s would be 2.2 m; the wall is 0.95 m ahead
        world.set_command("a", 0.22, 0.0)
        events += world.step()
    x = world.poses[0, 0]
    assert 9.95 - 0.105 - 0.22 * DT <= x < 9.95 - 0.105
    assert len(events) == 1 and events[0].kind == "wall" and events[0].robot == "a"
    assert world.collision_counts.tolist() == [1]
    assert world.velocities[0, 0] == 0.0
    # It may still turn in place and back away, and a second push is a second event.
    run(world, 1.0, {"a": (-0.1, 0.0)})
    assert not world.blocked[0]
    run(world, 3.0, {"a": (0.2, 0.0)})
    assert world.collision_counts.tolist() == [2]


def test_wall_contact_uses_the_disc_against_cell_squares():
    # A robot sliding parallel to a wall 0.104 m away (< radius) from its side would overlap:
    # starting there, moving along the wall keeps the clearance, so it is allowed; moving
    # towards it is refused.
    world = World(open_room(), [Robot.at("a", 5.0, 0.05 + 0.104, 0.0)], DT)
    run(world, 1.0, {"a": (0.2, 0.0)})
    assert world.poses[0, 0] == pytest.approx(5.2)
    world2 = World(open_room(), [Robot.at("a", 5.0, 0.05 + 0.104, -math.pi / 2)], DT)
    run(world2, 1.0, {"a": (0.2, 0.0)})
    assert world2.poses[0, 1] == pytest.approx(0.154)
    assert world2.collision_counts.tolist() == [1]


def test_robots_cannot_pass_through_each_other():
    world = World(open_room(), [Robot.at("a", 4.0, 5.0, 0.0), Robot.at("b", 6.0, 5.0, math.pi)], DT)
    events = []
    for _ in range(300):
        world.set_command("a", 0.2, 0.0)
        world.set_command("b", 0.2, 0.0)
        events += world.step()
    gap = world.poses[1, 0] - world.poses[0, 0]
    assert 0.21 <= gap < 0.21 + 2 * 0.2 * DT + 1e-9
    assert {(e.robot, e.kind, e.other) for e in events} == {("a", "robot", "b"), ("b", "robot", "a")}
    assert world.collision_counts.tolist() == [1, 1]


def test_a_robot_cannot_drive_into_a_stopped_one_and_the_stopped_one_is_not_blamed():
    world = World(open_room(), [Robot.at("a", 4.0, 5.0, 0.0), Robot.at("b", 4.5, 5.0, 0.0)], DT)
    run(world, 5.0, {"a": (0.2, 0.0)})
    assert world.poses[1, :2] == pytest.approx([4.5, 5.0])
    assert 0.21 <= world.poses[1, 0] - world.poses[0, 0] < 0.22
    assert world.collision_counts.tolist() == [1, 0]


def test_following_robot_in_a_chain_is_held_when_the_leader_is_held():
    # c pushes into the wall; b follows c, a follows b: all end up stopped, none overlapping.
    world = World(open_room(), [Robot.at("a", 8.9, 5.0, 0.0), Robot.at("b", 9.12, 5.0, 0.0),
                                Robot.at("c", 9.34, 5.0, 0.0)], DT)
    run(world, 5.0, dict.fromkeys("abc", (0.2, 0.0)))
    xs = world.poses[:, 0]
    assert xs[2] < 9.95 - 0.105
    assert np.all(np.diff(xs) >= 0.21 - 1e-9)


def test_scan_from_the_world_sees_walls_and_the_other_robot():
    world = World(open_room(), [Robot.at("a", 2.0, 5.0, 0.0), Robot.at("b", 3.0, 5.0, 0.0)], DT)
    ranges = world.scan()
    assert ranges.shape == (2, 360)
    # a's scanner is at x = 1.968: b's disc starts at 2.895.
    assert ranges[0, 0] == pytest.approx(3.0 - 0.105 - 1.968, abs=1e-5)
    assert ranges[1, 180] == pytest.approx(2.968 - (2.0 + 0.105), abs=1e-5)
    assert ranges[1, 0] > 3.5 or ranges[1, 0] == np.inf


def test_reset_puts_robots_back():
    world = World(open_room(), [Robot.at("a", 2.0, 5.0, 0.3)], DT)
    run(world, 1.0, {"a": (0.2, 0.5)})
    world.reset()
    assert world.poses[0] == pytest.approx([2.0, 5.0, 0.3])
    assert world.odom_poses[0] == pytest.approx([0.0, 0.0, 0.0])


def test_odometry_drifts_with_odom_error_and_not_without():
    world = World(open_room(), [Robot.at("a", 2.0, 5.0, 0.0), Robot.at("b", 2.0, 7.0, 0.0)], DT,
                  odom_error=(0.1, 0.2), seed=4)
    scale = world.odom_scale
    assert np.all(np.abs(scale - 1.0) <= [0.1, 0.2]) and np.all(scale != 1.0)
    run(world, 2.0, {"a": (0.2, 0.0), "b": (0.0, 0.5)})
    assert world.poses[0, 0] == pytest.approx(2.4)
    assert world.odom_poses[0] == pytest.approx([0.4 * scale[0, 0], 0.0, 0.0], abs=1e-9)
    assert world.odom_poses[1, 2] == pytest.approx(1.0 * scale[1, 1], abs=1e-9)
    assert world.poses[1, 2] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="odom_error"):
        World(open_room(), [Robot.at("a", 2.0, 5.0)], DT, odom_error=(1.5, 0.0))
