"""Real-time factor of the simulator's world (physics + collisions + LDS-01 scans) for N robots.

The world is a 19.2 x 19.2 m map at 0.05 m/cell (a 384 x 384 canvas, the paper's map size)
with walls, rooms and scattered obstacles; N robots wander (full speed ahead, turning away
when the scan shows something within 0.5 m ahead), stepped at 30 Hz with 5 Hz scans
staggered over robots exactly as ``nimblenav.ros.simulator`` does. The real-time factor is
simulated seconds per CPU second of this process (``time.process_time``): the cost of the
simulation on one core, which a shared, loaded machine does not distort; the wall-clock figure
is printed beside it. With ``--messages`` it also builds and serialises the ROS
messages the node would publish (odom, ground truth, tf, joint states, scans), which is the
rest of the node's per-tick cost.

    python bench/world.py [--seconds 60] [--messages]

Ends with ``world: rtf_2=... rtf_8=... rtf_32=...``.
"""
from __future__ import annotations

import argparse
import io
import math
import time
from typing import Callable, List, Optional

import numpy as np

from nimblenav.fleet import Robot
from nimblenav.sim.grid import GridMap
from nimblenav.sim.world import World

RES = 0.05
SIZE = 384
STEP_RATE = 30.0
SCAN_EVERY = 6  # 5 Hz at 30 Hz


def make_map(seed: int = 0) -> np.ndarray:
    """Outer walls, a 3 x 3 grid of rooms with doorways, and some pillars (OccupancyGrid order)."""
    rng = np.random.default_rng(seed)
    g = np.zeros((SIZE, SIZE), dtype=np.int8)
    g[:4, :] = g[-4:, :] = g[:, :4] = g[:, -4:] = 100
    for k in (128, 256):
        g[k - 2:k + 2, :] = 100
        g[:, k - 2:k + 2] = 100
    for a in (64, 192, 320):  # doorways, 1 m wide, in every dividing wall
        for k in (128, 256):
            g[k - 2:k + 2, a - 10:a + 10] = 0
            g[a - 10:a + 10, k - 2:k + 2] = 0
    for _ in range(40):  # pillars 0.2-0.5 m
        r, c = rng.integers(10, SIZE - 20, size=2)
        h, w = rng.integers(4, 10, size=2)
        g[r:r + h, c:c + w] = 100
    return g


def place_robots(grid: GridMap, n: int, seed: int = 1) -> List[Robot]:
    """N robots on free spots at least 0.5 m apart with 0.3 m wall clearance."""
    rng = np.random.default_rng(seed)
    robots: List[Robot] = []
    while len(robots) < n:
        x, y = rng.uniform(0.5, SIZE * RES - 0.5, size=2)
        if grid.clearance(np.array([[x, y]]), 0.3)[0] < 0.3:
            continue
        if any(math.hypot(x - r.x, y - r.y) < 0.5 for r in robots):
            continue
        robots.append(Robot.at(f"turtle_{len(robots)}", x, y, rng.uniform(-np.pi, np.pi)))
    return robots


def message_builder(n: int) -> Optional[Callable[[World, List[int], np.ndarray], int]]:
    """A function that builds and serialises one tick's messages (None without rospy)."""
    try:
        import rospy  # noqa: F401  (only to build messages; no master needed)
        from geometry_msgs.msg import TransformStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState, LaserScan
        from tf2_msgs.msg import TFMessage

        from nimblenav.ros.msg_conv import set_pose2d, yaw_to_quaternion
    except ImportError:
        return None
    odom = [Odometry() for _ in range(n)]
    gt = [Odometry() for _ in range(n)]
    js = [JointState(name=["l", "r"]) for _ in range(n)]
    scans = [LaserScan() for _ in range(n)]
    tfs = [TransformStamped() for _ in range(n)]

    def build(world: World, due: List[int], ranges: np.ndarray) -> int:
        buf = io.BytesIO()
        op, gp, vel = world.odom_poses, world.poses, world.velocities
        for i in range(n):
            for msg, pose in ((odom[i], op[i]), (gt[i], gp[i])):
                set_pose2d(msg.pose.pose, float(pose[0]), float(pose[1]), float(pose[2]))
                msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(vel[i, 0]), float(vel[i, 1])
                msg.serialize(buf)
            t = tfs[i].transform
            t.translation.x, t.translation.y = float(op[i, 0]), float(op[i, 1])
            t.rotation = yaw_to_quaternion(float(op[i, 2]))
            js[i].position = [float(world.wheel_positions[i, 0]), float(world.wheel_positions[i, 1])]
            js[i].serialize(buf)
        TFMessage(transforms=tfs).serialize(buf)
        for row, i in enumerate(due):
            scans[i].ranges = ranges[row].tolist()
            scans[i].serialize(buf)
        return buf.tell()

    return build


def run(n: int, seconds: float, with_messages: bool) -> dict:
    """Simulate ``seconds`` with ``n`` wandering robots; returns timings."""
    grid = GridMap(make_map(), RES, (0.0, 0.0))
    world = World(grid, place_robots(grid, n), 1.0 / STEP_RATE)
    build = message_builder(n) if with_messages else None
    front = np.r_[np.arange(0, 30), np.arange(330, 360)]  # beams within +-30 deg of ahead
    turn = np.zeros(n)
    steps = int(round(seconds * STEP_RATE))
    scan_time = 0.0
    start, cpu_start = time.perf_counter(), time.process_time()
    for _ in range(steps):
        cmd_v = np.where(turn != 0, 0.0, 0.22)
        for i in range(n):
            world.set_command(i, float(cmd_v[i]), float(turn[i]) * 1.5)
        world.step()
        due = [i for i in range(n) if (world.steps - i) % SCAN_EVERY == 0]
        ranges = np.empty((0, world.lidar.n_beams), dtype=np.float32)
        if due:
            t0 = time.process_time()
            ranges = world.scan(due)
            scan_time += time.process_time() - t0
            near = np.where(np.isfinite(ranges[:, front]), ranges[:, front], 10.0).min(axis=1) < 0.5
            for row, i in enumerate(due):
                turn[i] = (1.0 if i % 2 else -1.0) if near[row] else 0.0
        if build is not None:
            build(world, due, ranges)
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu_start
    return {"rtf": seconds / cpu, "rtf_wall": seconds / wall, "step_ms": 1000 * (cpu - scan_time) / steps,
            "scan_ms": 1000 * scan_time / max(1, steps * n // SCAN_EVERY),
            "collisions": int(world.collision_counts.sum())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per fleet size")
    parser.add_argument("--messages", action="store_true", help="also build + serialise the node's messages")
    args = parser.parse_args()
    results = {}
    for n in (2, 8, 32):
        r = run(n, args.seconds, args.messages)
        results[n] = r
        what = "physics + messages" if args.messages else "physics"
        print(f"N={n:2d}: rtf {r['rtf']:7.1f}x (wall clock {r['rtf_wall']:.1f}x)  step ({what}) "
              f"{r['step_ms']:.3f} ms  scan {r['scan_ms']:.3f} ms/robot  collisions {r['collisions']}")
    print("world: " + " ".join(f"rtf_{n}={results[n]['rtf']:.1f}" for n in (2, 8, 32)))


if __name__ == "__main__":
    main()
