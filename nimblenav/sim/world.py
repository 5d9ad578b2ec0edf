"""Several diff-drive robots in one occupancy-grid world, stepped at a fixed rate (stage_ros's role).

Each robot is a disc (the TurtleBot3 Burger's 0.105 m radius) driven by a commanded (v, w),
clamped to the Burger's limits (0.22 m/s, 2.84 rad/s) and zeroed by a watchdog when commands
stop arriving. Each step integrates the exact arc for (v, w) over ``dt``; a robot whose move
would push it into a wall cell or another robot stays where it is (rotation in place is still
applied, as it cannot collide a disc), and the contact is recorded as an event and counted.

State is held in arrays over robots so a step costs the same few numpy passes for 2 or 32.
Odometry starts at each robot's start pose (its odom frame) and integrates the achieved
velocities, perfect by default or with a constant per-robot scale error (Stage's
``odom_error``); the ground truth is the pose in the world (= map) frame.
"""
from __future__ import annotations

import collections
import math
import threading
from dataclasses import dataclass
from typing import Deque, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from nimblenav.fleet.burger import BURGER
from nimblenav.fleet.robot import Robot
from nimblenav.sim.grid import GridMap
from nimblenav.sim.lidar import LidarConfig, cast


@dataclass(frozen=True)
class DiffDriveLimits:
    """Kinematic limits and geometry of a TurtleBot3 Burger (ros-interfaces.md §5)."""

    max_linear: float = BURGER.max_linear
    max_angular: float = BURGER.max_angular
    radius: float = BURGER.radius
    wheel_radius: float = BURGER.wheel_radius
    wheel_separation: float = BURGER.wheel_separation


@dataclass(frozen=True)
class CollisionEvent:
    """A robot's move was refused because it ran into a wall or another robot."""

    time: float
    robot: str
    kind: str  # "wall" or "robot"
    other: Optional[str]  # the other robot's name for kind == "robot"
    x: float
    y: float

    def describe(self) -> str:
        """One log line for the event."""
        what = "a wall" if self.kind == "wall" else f"robot {self.other}"
        return f"{self.robot} collided with {what} at ({self.x:.3f}, {self.y:.3f}), t={self.time:.2f} s; it stops"


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def _integrate_arc(poses: np.ndarray, vel: np.ndarray, dt: float) -> np.ndarray:
    """Poses (N, 3) after driving the exact arc of body velocities (v, w) (N, 2) for dt."""
    v, w = vel[:, 0], vel[:, 1]
    theta = poses[:, 2]
    dtheta = w * dt
    straight = np.abs(dtheta) < 1e-9
    safe_w = np.where(straight, 1.0, w)
    # Arc: dx = v/w (sin(th + w dt) - sin th); as w -> 0 it tends to v dt cos th.
    ax = np.where(straight, v * dt * np.cos(theta), v / safe_w * (np.sin(theta + dtheta) - np.sin(theta)))
    ay = np.where(straight, v * dt * np.sin(theta), -v / safe_w * (np.cos(theta + dtheta) - np.cos(theta)))
    out = poses.copy()
    out[:, 0] += ax
    out[:, 1] += ay
    out[:, 2] = _wrap(theta + dtheta)
    return out


class World:
    """Robots, a wall grid and a clock; call :meth:`step` at a fixed rate.

    Args:
        grid: the walls.
        robots: names and initial poses; names must be unique.
        dt: seconds per step (e.g. 1/30).
        limits: kinematics and footprint shared by all robots (default: the Burger's).
        watchdog_timeout: a command older than this (simulated seconds) is replaced by a stop,
            as stage_ros's ``base_watchdog_timeout`` (0.2 s) does.
        lidar: the scanner model (default: the LDS-01).
        max_events: how many recent collision events :attr:`events` keeps.
        start_time: the clock's value before the first step (seconds).
        odom_error: (linear, angular) bounds of each robot's odometry scale error, as Stage's
            ``odom_error``: every robot draws constant factors uniformly in [-e, +e] and its
            odometry integrates (v (1 + e_v), w (1 + e_w)), so it drifts from the ground truth
            as real wheel odometry does. (0, 0), the default, gives perfect odometry.
        seed: seed for those draws (None: a fresh one).

    Thread safety: :meth:`set_command` may be called from other threads (ROS callbacks) while
    the owner steps; everything else belongs to the stepping thread.
    """

    def __init__(self, grid: GridMap, robots: Sequence[Robot], dt: float,
                 limits: Optional[DiffDriveLimits] = None, watchdog_timeout: float = 0.2,
                 lidar: Optional[LidarConfig] = None, max_events: int = 1000,
                 start_time: float = 0.0, odom_error: Sequence[float] = (0.0, 0.0),
                 seed: Optional[int] = None) -> None:
        if not robots:
            raise ValueError("a world needs at least one robot")
        names = [r.name for r in robots]
        if len(set(names)) != len(names):
            raise ValueError(f"robot names must be unique, got {names}")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt}")
        self.grid = grid
        self.specs = list(robots)
        self.names = names
        self.index: Dict[str, int] = {name: i for i, name in enumerate(names)}
        self.dt = float(dt)
        limits = limits if limits is not None else DiffDriveLimits()
        self.limits = limits
        self.watchdog_timeout = float(watchdog_timeout)
        self.lidar = lidar if lidar is not None else LidarConfig()
        self.radii = np.full(len(robots), limits.radius)
        self.start = np.array([[r.x, r.y, r.yaw] for r in robots], dtype=np.float64)
        if not np.all(np.isfinite(self.start)):
            raise ValueError(f"initial poses must be finite numbers, got {self.start.tolist()}")
        self.start_time = float(start_time)
        self.time = self.start_time
        self.steps = 0
        self._lock = threading.Lock()
        n = len(robots)
        self._cmd = np.zeros((n, 2))
        self._cmd_time = np.full(n, -np.inf)
        self.events: Deque[CollisionEvent] = collections.deque(maxlen=max_events)
        self.collision_counts = np.zeros(n, dtype=np.int64)
        err = np.asarray(odom_error, dtype=np.float64).reshape(-1)
        if err.shape != (2,) or not np.all(np.isfinite(err)) or np.any(err < 0) or np.any(err >= 1):
            raise ValueError(f"odom_error must be (linear, angular) bounds in [0, 1), got {list(odom_error)}")
        self.odom_scale = 1.0 + np.random.default_rng(seed).uniform(-1.0, 1.0, size=(n, 2)) * err
        self.reset()

    # -- state -------------------------------------------------------------------------------

    def reset(self) -> None:
        """Put every robot back at its initial pose, stopped (stage_ros's ``reset_positions``)."""
        n = len(self.specs)
        self.poses = self.start.copy()  # ground truth, world frame
        self._odom = np.zeros((n, 3))  # odometry, each robot's odom frame (= its start pose)
        self.velocities = np.zeros((n, 2))  # actual (v, w) of the last step
        self.wheel_positions = np.zeros((n, 2))  # left, right joint angles (rad)
        self.wheel_velocities = np.zeros((n, 2))
        self.blocked = np.zeros(n, dtype=bool)
        with self._lock:
            self._cmd[:] = 0.0
            self._cmd_time[:] = -np.inf

    @property
    def odom_poses(self) -> np.ndarray:
        """(N, 3) odometry poses in each robot's odom frame (its start pose).

        With perfect odometry this is the pose relative to the start; with ``odom_error`` it
        is the integral of the scaled velocities and drifts away from that.
        """
        return self._odom.copy()

    def set_map(self, grid: GridMap) -> None:
        """Replace the walls (e.g. after map_server's ``change_map``); robots keep their poses."""
        self.grid = grid

    def robot_index(self, robot: Union[int, str]) -> int:
        """The index of a robot given by index or name; KeyError names the unknown robot."""
        if isinstance(robot, str):
            if robot not in self.index:
                raise KeyError(f"no robot named {robot!r}; robots: {self.names}")
            return self.index[robot]
        if not 0 <= robot < len(self.specs):
            raise KeyError(f"robot index {robot} out of range 0..{len(self.specs) - 1}")
        return int(robot)

    def set_command(self, robot: Union[int, str], linear: float, angular: float,
                    stamp: Optional[float] = None) -> None:
        """Command (v, w) for one robot, clamped to the limits; ``stamp`` defaults to now.

        Raises ValueError for a non-finite command (the caller logs it and keeps the old one).
        """
        if not (math.isfinite(linear) and math.isfinite(angular)):
            raise ValueError(f"velocity command must be finite, got linear={linear}, angular={angular}")
        i = self.robot_index(robot)
        v = min(max(linear, -self.limits.max_linear), self.limits.max_linear)
        w = min(max(angular, -self.limits.max_angular), self.limits.max_angular)
        with self._lock:
            self._cmd[i] = (v, w)
            self._cmd_time[i] = self.time if stamp is None else stamp

    def commands(self) -> np.ndarray:
        """(N, 2) commands in force now: stale ones (older than the watchdog) are zero."""
        with self._lock:
            cmd = self._cmd.copy()
            fresh = (self.time - self._cmd_time) <= self.watchdog_timeout
        cmd[~fresh] = 0.0
        return cmd

    # -- stepping ----------------------------------------------------------------------------

    def _integrate(self, cmd: np.ndarray) -> np.ndarray:
        """Poses after driving the exact arc of (v, w) for dt from the current poses."""
        return _integrate_arc(self.poses, cmd, self.dt)

    def _resolve_collisions(self, cand: np.ndarray) -> Tuple[np.ndarray, List[Tuple[int, str, int]]]:
        """Which moves are refused: returns the final positions and (robot, kind, other) blocks.

        A move is refused if the disc would overlap a wall or another robot *and* the overlap
        gets worse (less wall clearance, or closer to that robot); so a robot that starts in
        contact can still back away. Refusing one robot's move can block another that was
        heading into its place, so this is iterated to a fixed point (at most N rounds).
        """
        n = len(cand)
        cur_xy = self.poses[:, :2]
        cand_xy = cand[:, :2]
        reach = float(self.radii.max())
        cur_clear = self.grid.clearance(cur_xy, reach)
        cand_clear = self.grid.clearance(cand_xy, reach)
        wall_block = (cand_clear < self.radii) & (cand_clear < cur_clear - 1e-12)
        moved = np.any(cand_xy != cur_xy, axis=1)
        wall_block &= moved
        final = np.where(wall_block[:, None], cur_xy, cand_xy)
        robot_block = np.zeros(n, dtype=bool)
        other = np.full(n, -1)
        rsum = self.radii[:, None] + self.radii[None, :]
        for _ in range(n):
            # Distance of each robot's candidate to every other robot's current final spot.
            d_new = np.linalg.norm(cand_xy[:, None, :] - final[None, :, :], axis=-1)
            d_old = np.linalg.norm(cur_xy[:, None, :] - final[None, :, :], axis=-1)
            hits = (d_new < rsum) & (d_new < d_old - 1e-12)
            np.fill_diagonal(hits, False)
            hits[wall_block | robot_block] = False  # already held in place
            new = hits.any(axis=1) & moved
            if not new.any():
                break
            robot_block |= new
            other[new] = hits[new].argmax(axis=1)
            final[new] = cur_xy[new]
        blocks = [(i, "wall", -1) for i in np.flatnonzero(wall_block)]
        blocks += [(i, "robot", int(other[i])) for i in np.flatnonzero(robot_block)]
        return final, blocks

    def step(self) -> List[CollisionEvent]:
        """Advance the world by dt; returns the collisions that *began* in this step.

        A robot pushing against a wall for many steps is one event; it counts again once it
        has been free for a step and hits something again.
        """
        cmd = self.commands()
        cand = self._integrate(cmd)
        final_xy, blocks = self._resolve_collisions(cand)
        self.time = self.start_time + (self.steps + 1) * self.dt  # multiply, not accumulate: no drift over hours
        self.steps += 1
        blocked_now = np.zeros(len(cand), dtype=bool)
        new_events: List[CollisionEvent] = []
        for i, kind, other in blocks:
            blocked_now[i] = True
            if not self.blocked[i]:
                event = CollisionEvent(self.time, self.names[i], kind,
                                       self.names[other] if other >= 0 else None,
                                       float(self.poses[i, 0]), float(self.poses[i, 1]))
                new_events.append(event)
                self.events.append(event)
                self.collision_counts[i] += 1
        self.blocked = blocked_now
        velocities = cmd.copy()
        velocities[blocked_now, 0] = 0.0  # held in place; rotation still happens
        self.poses[:, :2] = final_xy
        self.poses[:, 2] = cand[:, 2]
        self.velocities = velocities
        half_track = self.limits.wheel_separation / 2.0
        left = (velocities[:, 0] - velocities[:, 1] * half_track) / self.limits.wheel_radius
        right = (velocities[:, 0] + velocities[:, 1] * half_track) / self.limits.wheel_radius
        self.wheel_velocities = np.stack([left, right], axis=1)
        self.wheel_positions += self.wheel_velocities * self.dt
        self._odom = _integrate_arc(self._odom, velocities * self.odom_scale, self.dt)
        return new_events

    def scan(self, robots: Optional[Sequence[int]] = None) -> np.ndarray:
        """(len(robots), n_beams) lidar ranges for the given robots (all by default).

        Beams see the walls and every other robot's disc, not the scanning robot's own.
        """
        idx = np.arange(len(self.specs)) if robots is None else np.asarray(robots, dtype=np.int64)
        return cast(self.grid, self.poses[idx], self.lidar, disc_centres=self.poses[:, :2],
                    disc_radii=self.radii, own_disc=idx)
