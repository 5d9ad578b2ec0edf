"""nimblenav.sim.lidar: the compiled cast returns exactly the numpy path's ranges (issue 18).

Exactly: ``np.array_equal`` on the float32 scans, +inf and -inf included, on random worlds that
reach the corner cases: scanners on grid lines, against walls, inside walls and off the map;
beams along the axes; discs grazed, containing the scanner, or the scanner's own.
"""
from __future__ import annotations

import math
from typing import Optional, Tuple

import numpy as np
import pytest

from nimblenav import compiled
from nimblenav.sim import lidar
from nimblenav.sim.grid import GridMap
from nimblenav.sim.lidar import LidarConfig

# callees first: a kernel compiled here binds the module's (already compiled) functions it calls
KERNELS = ("_crossing_t", "_entered_cell", "_first_wall", "_beam_cells", "_disc_t", "_cast_kernel")

Discs = Tuple[Optional[np.ndarray], Optional[np.ndarray], Optional[np.ndarray]]


def use_numpy_path(monkeypatch: pytest.MonkeyPatch, numpy_path: bool) -> None:
    """The numpy path, or the compiled kernel (compiled here if ``NIMBLENAV_NUMBA=0``; skipped without numba)."""
    if not numpy_path and not hasattr(lidar._cast_kernel, "py_func"):  # not compiled
        numba = pytest.importorskip("numba")
        for name in KERNELS:
            monkeypatch.setattr(lidar, name, numba.njit(getattr(lidar, name)))
    monkeypatch.setattr(lidar, "enabled", lambda: not numpy_path)


def both_paths(monkeypatch: pytest.MonkeyPatch, grid: GridMap, poses: np.ndarray, config: LidarConfig,
               discs: Discs = (None, None, None), chunk: int = 2) -> Tuple[np.ndarray, np.ndarray]:
    """(compiled, numpy) scans of the same call; the numpy path in batches of ``chunk`` robots."""
    use_numpy_path(monkeypatch, False)
    got = lidar.cast(grid, poses, config, *discs)
    use_numpy_path(monkeypatch, True)
    want = lidar.cast(grid, poses, config, *discs, chunk=chunk)
    return got, want


def assert_same(got: np.ndarray, want: np.ndarray) -> None:
    assert got.dtype == want.dtype == np.float32 and got.shape == want.shape
    bad = np.flatnonzero(got != want)
    assert np.array_equal(got, want), f"{len(bad)} differ, e.g. {got.ravel()[bad[:5]]} vs {want.ravel()[bad[:5]]}"


def random_grid(rng: np.random.Generator) -> GridMap:
    """Scattered wall cells, some wall blocks and unknown cells, at a random resolution and origin."""
    h, w = (int(v) for v in rng.integers(2, 120, 2))
    res = float(rng.choice([0.05, 0.1, 0.025, 0.04]))
    occ = np.where(rng.random((h, w)) < rng.choice([0.0, 0.01, 0.05, 0.2]), 100, 0).astype(np.int8)
    for _ in range(int(rng.integers(0, 4))):
        r, c = rng.integers(0, h), rng.integers(0, w)
        occ[r:r + rng.integers(1, 8), c:c + rng.integers(1, 8)] = 100
    occ[rng.random((h, w)) < 0.01] = -1
    origin = rng.uniform(-5.0, 5.0, 2)
    if rng.random() < 0.5:  # cell boundaries on round coordinates, so scanners land exactly on grid lines
        origin = np.round(origin / res) * res
    return GridMap(occ, res, tuple(origin))


def random_poses(rng: np.random.Generator, grid: GridMap, n: int) -> np.ndarray:
    """Scanner poses anywhere in and around the map, on wall boundaries and inside walls, some
    headed along the axes."""
    (x0, y0), res = grid.origin, grid.resolution
    w, h = grid.size_m
    poses = np.column_stack((rng.uniform(x0 - 0.1, x0 + w + 0.1, n), rng.uniform(y0 - 0.1, y0 + h + 0.1, n),
                             rng.uniform(-4.0, 4.0, n)))
    rows, cols = np.nonzero(grid.walls)
    for i in range(n):
        kind = rng.integers(0, 8)  # 3 and up: anywhere
        if kind == 0 and len(rows):  # on a wall cell's side (a column or a row boundary), or just off it
            j = rng.integers(0, len(rows))
            poses[i, :2] = x0 + (cols[j] + rng.random()) * res, y0 + (rows[j] + rng.random()) * res
            axis = int(rng.integers(0, 2))
            eps = float(rng.choice([0.0, 1e-9, -1e-9, 1e-6, -1e-6])) * res
            poses[i, axis] = (x0, y0)[axis] + ((cols[j], rows[j])[axis] + rng.integers(0, 2)) * res + eps
        elif kind == 1 and len(rows):  # inside a wall (the range is 0 on every beam)
            j = rng.integers(0, len(rows))
            poses[i, :2] = x0 + (cols[j] + rng.random()) * res, y0 + (rows[j] + rng.random()) * res
        elif kind == 2:  # on a grid corner
            poses[i, :2] = x0 + rng.integers(0, grid.width + 1) * res, y0 + rng.integers(0, grid.height + 1) * res
        if rng.random() < 0.4:  # along the axes (yaw 0: beam 0's sine is exactly 0)
            poses[i, 2] = rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2])
    return poses


def random_config(rng: np.random.Generator) -> LidarConfig:
    n_beams = int(rng.choice([360, 1, 4, 17]))
    return LidarConfig(n_beams=n_beams, angle_min=float(rng.choice([0.0, -math.pi])),
                       angle_increment=2.0 * math.pi / n_beams, range_min=float(rng.choice([0.0, 0.12])),
                       range_max=float(rng.choice([3.5, 1.0, 0.2])), offset_x=float(rng.choice([0.0, -0.032])))


def random_discs(rng: np.random.Generator, grid: GridMap, poses: np.ndarray, config: LidarConfig) -> Discs:
    """Robots' discs: anywhere, around the scanners (some containing one), grazed by a beam; own ones."""
    n = len(poses)
    m = int(rng.integers(0, 7))
    if m == 0:
        return (None, None, None) if rng.random() < 0.5 else (np.zeros((0, 2)), np.zeros(0), None)
    (x0, y0), (w, h) = grid.origin, grid.size_m
    centres = np.column_stack((rng.uniform(x0, x0 + w, m), rng.uniform(y0, y0 + h, m)))
    radii = rng.uniform(0.01, 0.3, m)
    scan = lidar.scanner_poses(poses, config)
    for j in range(m):
        if n and rng.random() < 0.6:
            i = rng.integers(0, n)
            a = scan[i, 2] + config.angles[rng.integers(0, config.n_beams)]
            d = rng.uniform(0.0, 1.5 * config.range_max)
            side = radii[j] * float(rng.choice([1.0, 1.0 - 1e-12, 1.0 + 1e-12, 0.5, 0.0]))  # grazing: tangent
            centres[j] = scan[i, :2] + d * np.array([math.cos(a), math.sin(a)]) + side * np.array(
                [-math.sin(a), math.cos(a)])
    own = None
    if rng.random() < 0.8:
        own = rng.integers(-1, m, n)
        if m >= n and rng.random() < 0.5:  # the scanners' own discs, centred on their bases
            own = np.arange(n)
            centres[:n] = poses[:, :2]
    return centres, radii, own


@pytest.mark.parametrize("seed", range(12))
def test_compiled_cast_equals_numpy_on_random_worlds(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(12):
        grid = random_grid(rng)
        config = random_config(rng)
        poses = random_poses(rng, grid, int(rng.integers(0, 6)))
        discs = random_discs(rng, grid, poses, config)
        assert_same(*both_paths(monkeypatch, grid, poses, config, discs, chunk=int(rng.choice([1, 2, 3, 7]))))


def room() -> GridMap:
    """bench/fleet.py's 10 x 6 m room: outer walls and five 0.4 m pillars, at 0.05 m."""
    occ = np.zeros((120, 200), np.int8)
    occ[:4, :] = occ[-4:, :] = occ[:, :4] = occ[:, -4:] = 100
    for cx, cy in ((70, 40), (70, 80), (130, 40), (130, 80), (100, 60)):
        occ[cy - 4:cy + 4, cx - 4:cx + 4] = 100
    return GridMap(occ, 0.05, (0.0, 0.0))


def test_compiled_cast_equals_numpy_for_a_fleet(monkeypatch: pytest.MonkeyPatch) -> None:
    """The simulator's call: 16 Burgers in the room, each seeing the others' discs but not its own."""
    rng = np.random.default_rng(18)
    poses = np.column_stack((rng.uniform(0.1, 9.9, 16), rng.uniform(0.1, 5.9, 16), rng.uniform(-4, 4, 16)))
    discs = (poses[:, :2], np.full(16, 0.105), np.arange(16))
    for chunk in (1, 2, 16):
        assert_same(*both_paths(monkeypatch, room(), poses, LidarConfig(), discs, chunk=chunk))


def test_compiled_cast_on_axis_beams_and_grid_lines(monkeypatch: pytest.MonkeyPatch) -> None:
    """Scanners on every kind of grid point, beams along the axes (and exactly along x)."""
    grid = room()
    xs = np.array([1.0, 1.025, 1.0 + 1e-12, 3.5, 3.45, 0.2, 0.0, -0.5, 10.0, 10.3])
    poses = np.array([(x, y, yaw) for x in xs for y in (1.0, 2.0, 1.975, 6.0) for yaw in (0.0, math.pi / 2, math.pi)])
    config = LidarConfig(n_beams=4, angle_increment=math.pi / 2, offset_x=0.0, range_min=0.0)
    got, want = both_paths(monkeypatch, grid, poses, config)
    assert_same(got, want)
    assert (got == 0).any() and np.isinf(got).any()  # inside walls and off the map; out of range


def test_compiled_cast_limits_compare_in_numpys_dtypes(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without discs the float32 ranges meet the limits in float32, with them (the discs' float64
    ranges) in float64: a limit between a range and its float32 rounding tells the two apart."""
    grid = room()
    poses = np.array([[2.0, 3.0, 0.3], [5.0, 1.0, -1.0]])
    base = LidarConfig(offset_x=0.0, range_min=0.0)
    use_numpy_path(monkeypatch, True)
    ranges = lidar.cast(grid, poses, base)[0]
    k = int(np.flatnonzero(np.isfinite(ranges))[0])
    r = float(ranges[k])  # a float32 range, in float64
    far_disc = (np.array([[50.0, 50.0]]), np.array([0.1]), None)  # changes no range, only the dtype
    for limits in ({"range_min": r + 1e-12}, {"range_max": r - 1e-12}):
        config = LidarConfig(offset_x=0.0, **{"range_min": 0.0, **limits})
        no_discs, want = both_paths(monkeypatch, grid, poses, config)
        assert_same(no_discs, want)
        with_discs, want = both_paths(monkeypatch, grid, poses, config, far_disc)
        assert_same(with_discs, want)
        assert no_discs[0, k] == r and np.isinf(with_discs[0, k])


def reads_inf(cells: np.float32, res: float, range_max: float, in_float64: bool) -> bool:
    """Whether cast reports a wall ``cells`` away as +inf: numpy's float32 range against the limit
    in float64 (with discs) or float32 (without)."""
    metres = np.float32(cells * np.float32(res))
    return bool(float(metres) > range_max if in_float64 else metres > np.float32(range_max))


@pytest.mark.parametrize("in_float64", [False, True])
def test_compiled_beams_stop_exactly_where_walls_read_inf(in_float64: bool) -> None:
    """``_beyond_range`` is the first float32 distance whose range cast maps to +inf: the one before is kept."""
    for res in (0.05, 0.1, 0.025, 0.03, 0.0123):
        for range_max in (3.5, 1.0, 0.2, 0.12345, 2.0 / 3.0):
            t = lidar._beyond_range(res, range_max, in_float64)
            below = np.nextafter(t, np.float32(0.0))
            assert t.dtype == np.float32
            assert reads_inf(t, res, range_max, in_float64) and not reads_inf(below, res, range_max, in_float64)


def test_compiled_cast_checks_the_discs_it_indexes(monkeypatch: pytest.MonkeyPatch) -> None:
    use_numpy_path(monkeypatch, False)
    poses = np.array([[2.0, 3.0, 0.0], [5.0, 1.0, 0.0]])
    with pytest.raises(ValueError, match="one own disc per robot"):
        lidar.cast(room(), poses, LidarConfig(), poses[:, :2], np.full(2, 0.1), np.arange(1))
    with pytest.raises(ValueError, match="as many centres as radii"):
        lidar.cast(room(), poses, LidarConfig(), poses[:1, :2], np.full(2, 0.1), np.arange(2))


@pytest.mark.filterwarnings("ignore:invalid value encountered")  # scanner_poses' cosine of an infinite yaw
@pytest.mark.parametrize("pose", [(np.nan, 1.0, 0.0), (1.0, np.nan, 0.0), (1.0, 1.0, np.nan), (1.0, 1.0, np.inf)])
def test_compiled_cast_refuses_poses_it_cannot_index(pose: Tuple[float, float, float],
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """NaN cell indices would read outside the grid (the numpy path raises IndexError on them)."""
    use_numpy_path(monkeypatch, False)
    with pytest.raises(ValueError, match="finite yaws"):
        lidar.cast(room(), np.array([[2.0, 3.0, 0.0], pose]), LidarConfig())


def test_compiled_cast_takes_far_off_scanners(monkeypatch: pytest.MonkeyPatch) -> None:
    """An infinitely far scanner is held just outside the grid, in the solid border, as numpy holds it."""
    poses = np.array([[np.inf, 3.0, 0.0], [-np.inf, -np.inf, 1.0], [1e30, 2.0, 0.0]])
    got, want = both_paths(monkeypatch, room(), poses, LidarConfig(range_min=0.0))
    assert_same(got, want)
    assert (got == 0).all()


def test_lidar_kernel_is_compiled_by_setup() -> None:
    """``python -m nimblenav.compiled`` (setup.sh) imports the module, whose warm-up compiles the kernel."""
    assert "nimblenav.sim.lidar" in compiled.KERNEL_MODULES
    assert "lidar.cast" in [name for name, _ in compiled._warmers]
