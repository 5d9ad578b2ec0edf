"""Lidar ranges against hand geometry: walls, corners, other robots, limits."""
from __future__ import annotations

import math

import numpy as np
import pytest

from nimblenav.sim.grid import GridMap
from nimblenav.sim.lidar import LidarConfig, cast, scanner_poses

RES = 0.05
CENTRED = LidarConfig(offset_x=0.0)  # scanner at the base, so hand geometry is simpler


def box(width: int = 100, height: int = 80, wall: int = 1) -> GridMap:
    """Free interior [wall*RES, (width-wall)*RES] x [...]; walls all round."""
    g = np.full((height, width), 100, dtype=np.int8)
    g[wall:height - wall, wall:width - wall] = 0
    return GridMap(g, RES, (0.0, 0.0))


def beam(cfg: LidarConfig, degrees: float) -> int:
    return int(round(math.radians(degrees) / cfg.angle_increment))


def test_ldso1_beam_pattern():
    cfg = LidarConfig()
    assert cfg.n_beams == 360 and cfg.angle_min == 0.0
    assert cfg.angle_max == pytest.approx(2 * math.pi * 359 / 360)
    assert (cfg.range_min, cfg.range_max, cfg.rate) == (0.12, 3.5, 5.0)


def test_axis_ranges_to_the_walls_are_exact():
    grid = box()  # interior x in [0.05, 4.95], y in [0.05, 3.95]
    r = cast(grid, np.array([[2.0, 1.5, 0.0]]), CENTRED)[0]
    assert r[beam(CENTRED, 0)] == pytest.approx(2.95, abs=1e-4)
    assert r[beam(CENTRED, 90)] == pytest.approx(2.45, abs=1e-4)
    assert r[beam(CENTRED, 180)] == pytest.approx(1.95, abs=1e-4)
    assert r[beam(CENTRED, 270)] == pytest.approx(1.45, abs=1e-4)


def test_oblique_beams_follow_the_wall_geometry():
    # A beam at angle a towards the +x wall at distance d hits at d / cos(a) (if within range).
    grid = box(width=60, height=200)  # +x wall at x = 2.95
    x0, y0 = 1.0, 5.0
    r = cast(grid, np.array([[x0, y0, 0.0]]), CENTRED)[0]
    for deg in (0, 10, 25, 40, 55):
        expected = (2.95 - x0) / math.cos(math.radians(deg))
        assert r[beam(CENTRED, deg)] == pytest.approx(expected, abs=2e-3), deg


def test_heading_rotates_the_scan_and_offset_moves_the_scanner():
    grid = box()
    cfg = LidarConfig()  # scanner 0.032 m behind the base
    r = cast(grid, np.array([[2.0, 1.5, math.pi / 2]]), cfg)[0]
    # Facing +y, beam 0 looks at the +y wall (y = 3.95) from the scanner at y = 1.5 - 0.032.
    assert r[0] == pytest.approx(3.95 - (1.5 - 0.032), abs=1e-4)
    assert r[beam(cfg, 90)] == pytest.approx(2.0 - 0.05, abs=1e-4)  # left of +y is -x
    np.testing.assert_allclose(scanner_poses(np.array([[2.0, 1.5, math.pi / 2]]), cfg)[0],
                               [2.0, 1.5 - 0.032, math.pi / 2], atol=1e-12)


def test_no_return_is_inf_and_too_close_is_minus_inf():
    g = np.zeros((400, 400), dtype=np.int8)
    g[200, 300] = 100  # one wall cell, 2.5 m east of the robot at (10, 10.025)
    grid = GridMap(g, RES, (0.0, 0.0))
    r = cast(grid, np.array([[10.0, 10.025, 0.0]]), CENTRED)[0]
    # The wall is 5 m away, beyond range_max (3.5 m): every beam reports no return.
    assert np.all(np.isposinf(r))
    r_near = cast(grid, np.array([[14.95 - 0.05, 10.025, 0.0]]), CENTRED)[0]
    assert r_near[0] == -np.inf  # 0.05 m < range_min
    r_mid = cast(grid, np.array([[13.0, 10.025, 0.0]]), CENTRED)[0]
    assert r_mid[0] == pytest.approx(2.0, abs=1e-4)


def test_outside_the_grid_is_solid():
    g = np.zeros((40, 40), dtype=np.int8)  # all free, 2 x 2 m
    grid = GridMap(g, RES, (-1.0, -1.0))
    r = cast(grid, np.array([[0.0, 0.0, 0.0]]), CENTRED)[0]
    assert r[0] == pytest.approx(1.0, abs=1e-4)
    assert r[beam(CENTRED, 45)] == pytest.approx(math.sqrt(2.0), abs=2e-3)


def test_other_robots_are_seen_but_not_oneself():
    grid = box()
    poses = np.array([[1.0, 2.0, 0.0], [2.0, 2.0, 0.0]])
    radii = np.array([0.105, 0.105])
    r = cast(grid, poses, CENTRED, disc_centres=poses[:, :2], disc_radii=radii, own_disc=np.array([0, 1]))
    assert r[0, 0] == pytest.approx(1.0 - 0.105, abs=1e-6)  # sees robot 1's near side
    assert r[1, beam(CENTRED, 180)] == pytest.approx(1.0 - 0.105, abs=1e-6)
    assert r[1, 0] == pytest.approx(4.95 - 2.0, abs=1e-4)  # its own disc is not in the way
    # A beam tangent-ish off-centre: offset 0.05 m sideways hits at sqrt(r^2 - 0.05^2) short.
    r2 = cast(grid, np.array([[1.0, 2.05, 0.0]]), CENTRED, disc_centres=poses[1:, :2], disc_radii=radii[1:])
    assert r2[0, 0] == pytest.approx(1.0 - math.sqrt(0.105 ** 2 - 0.05 ** 2), abs=1e-6)


def test_many_robots_in_one_call_match_one_by_one():
    grid = box()
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(0.5, 4.5, 20), rng.uniform(0.5, 3.5, 20), rng.uniform(-3, 3, 20)])
    together = cast(grid, poses, LidarConfig(), chunk=7)
    for i in range(len(poses)):
        np.testing.assert_array_equal(together[i], cast(grid, poses[i:i + 1], LidarConfig())[0])


def slab_reference(walls: np.ndarray, x0: float, y0: float, angle: float) -> float:
    """Exact range to the nearest wall square, by a slab test against every wall cell."""
    rows, cols = np.nonzero(walls)
    lo_x, hi_x, lo_y, hi_y = cols * RES, (cols + 1) * RES, rows * RES, (rows + 1) * RES
    # The grid's outside is solid too: four big blocks around the 4 x 4 m grid.
    lo_x = np.r_[lo_x, -10, 4.0, -10, -10]
    hi_x = np.r_[hi_x, 0.0, 14, 14, 14]
    lo_y = np.r_[lo_y, -10, -10, -10, 4.0]
    hi_y = np.r_[hi_y, 14, 14, 0.0, 14]
    dx, dy = math.cos(angle), math.sin(angle)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1x, t2x = (lo_x - x0) / dx, (hi_x - x0) / dx
        t1y, t2y = (lo_y - y0) / dy, (hi_y - y0) / dy
    enter = np.maximum(np.minimum(t1x, t2x), np.minimum(t1y, t2y))
    leave = np.minimum(np.maximum(t1x, t2x), np.maximum(t1y, t2y))
    ok = (enter <= leave) & (leave >= 0)
    return float(np.maximum(enter[ok], 0).min()) if ok.any() else math.inf


def test_scan_is_exact_on_a_cluttered_grid_corners_included():
    rng = np.random.default_rng(0)
    g = np.where(rng.random((80, 80)) < 0.04, 100, 0).astype(np.int8)
    g[38:42, 38:42] = 0
    grid = GridMap(g, RES, (0.0, 0.0))
    cfg = LidarConfig(offset_x=0.0, range_min=0.0)
    r = cast(grid, np.array([[2.0, 2.0, 0.3]]), cfg)[0]
    for k, a in enumerate(cfg.angles + 0.3):
        ref = slab_reference(g >= 65, 2.0, 2.0, a)
        if ref > cfg.range_max:
            assert np.isposinf(r[k]), k
        else:
            assert r[k] == pytest.approx(ref, abs=1e-4), k


def test_near_first_pass_changes_nothing(monkeypatch):
    # The first pass over the nearest crossings is only a shortcut: with it or without it
    # (all crossings in one pass) every range is the same.
    from nimblenav.sim import lidar

    rng = np.random.default_rng(11)
    g = np.where(rng.random((120, 120)) < 0.01, 100, 0).astype(np.int8)
    grid = GridMap(g, RES, (0.0, 0.0))
    poses = np.column_stack([rng.uniform(0.5, 5.5, 12), rng.uniform(0.5, 5.5, 12), rng.uniform(-3, 3, 12)])
    with_pass = cast(grid, poses)
    monkeypatch.setattr(lidar, "NEAR_CROSSINGS", 10_000)
    np.testing.assert_array_equal(cast(grid, poses), with_pass)
