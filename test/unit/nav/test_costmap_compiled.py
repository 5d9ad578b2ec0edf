"""The costmap's compiled raytracing kernel (issue 18) against its numpy path: the same cells, in order."""
from __future__ import annotations

import math

import numpy as np
import pytest

from nimblenav.nav import costmap as cmod
from nimblenav.nav.costmap import Costmap, Observation
from nimblenav.nav.params import CostmapParams


def use_numpy_path(monkeypatch: pytest.MonkeyPatch, numpy_path: bool) -> None:
    """``ray_cells`` through its numpy path, or through the compiled kernel (compiled here with numba
    if ``NIMBLENAV_NUMBA=0`` turned the kernels off; skipped without numba)."""
    if not numpy_path and not hasattr(cmod._ray_cells_kernel, "py_func"):  # not compiled
        numba = pytest.importorskip("numba")
        for name in ("_beam_samples", "_ray_cells_kernel"):  # the callee first
            monkeypatch.setattr(cmod, name, numba.njit(getattr(cmod, name)))
    monkeypatch.setattr(cmod, "enabled", lambda: not numpy_path)


def random_scan(rng: np.random.Generator, origin: np.ndarray, res: float) -> np.ndarray:
    """End points around ``origin``: near and far (past raytrace_range), zero-length beams, points on
    cell corners and edges (the boundary cases of the stop rule and of the floors), or none."""
    n = int(rng.choice([0, 1, 5, 90, 360]))
    pts = origin + rng.normal(size=(n, 2)) * rng.uniform(0.02, 4.0)
    kind = rng.integers(0, 4)
    if kind == 1:
        pts = np.round(pts / res) * res  # on cell corners
    elif kind == 2:
        pts[:, 0] = np.round(pts[:, 0] / res) * res  # on vertical cell edges
    if n and rng.random() < 0.3:
        pts[rng.random(n) < 0.2] = origin  # zero-length beams
    return pts


@pytest.mark.parametrize("seed", range(6))
def test_compiled_ray_cells_equal_the_numpy_path(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Identical flat indices (order and duplicates included) for random scans: the origin inside the
    grid, outside it, on a cell corner; beams longer than raytrace_range; zero-length beams; ranges of
    0; several resolutions (0.125 exact in binary: the strict comparisons meet exact ties) and grid
    sizes, grids of one cell."""
    rng = np.random.default_rng(100 + seed)
    checked = 0
    for _ in range(150):
        res = float(rng.choice([0.025, 0.05, 0.1, 0.03, 0.125]))
        w, h = int(rng.choice([1, int(rng.integers(2, 150))])), int(rng.integers(1, 150))
        grid_origin = (float(rng.uniform(-3, 3)), float(rng.uniform(-3, 3)))
        if rng.random() < 0.3:
            grid_origin = (res * int(rng.integers(-20, 20)), res * int(rng.integers(-20, 20)))
        where = rng.integers(0, 3)
        if where == 0:  # anywhere, most often off the grid
            origin = np.array([grid_origin[0] + rng.uniform(-3, w * res + 3),
                               grid_origin[1] + rng.uniform(-3, h * res + 3)])
        elif where == 1:  # inside
            origin = np.array([grid_origin[0] + rng.uniform(0, w * res), grid_origin[1] + rng.uniform(0, h * res)])
        else:  # on a cell corner
            origin = np.array([grid_origin[0] + res * int(rng.integers(0, w + 1)),
                               grid_origin[1] + res * int(rng.integers(0, h + 1))])
        pts = random_scan(rng, origin, res)
        rr = float(rng.choice([0.0, 0.3, 1.2, 3.5, 20.0]))
        args = (pts, (float(origin[0]), float(origin[1])), rr, grid_origin, res, w, h)
        use_numpy_path(monkeypatch, True)
        want = cmod.ray_cells(*args)
        use_numpy_path(monkeypatch, False)
        got = cmod.ray_cells(*args)
        assert got.dtype == np.int64 and np.array_equal(got, want), (res, w, h, grid_origin, origin.tolist(), rr)
        checked += len(want) > 0
    assert checked > 40  # most scans clear some cells


def test_compiled_ray_cells_are_the_costmaps_cells(monkeypatch: pytest.MonkeyPatch) -> None:
    """A rolling local costmap along a path with a 360-beam scan re-applied while the window moves:
    the same obstacles and costs through both ray_cells paths."""
    p = CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0, resolution=0.05,
                      inflation_radius=0.5, cost_scaling_factor=3.0, robot_radius=0.11)
    maps = {True: Costmap(p), False: Costmap(p)}
    rng = np.random.default_rng(9)
    ang = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    obs = None
    for step in range(40):
        pose = (0.03 * step, 0.02 * step, 0.1 * step)
        if step % 2 == 0:
            r = rng.uniform(0.3, 4.0, len(ang))
            pts = np.column_stack((pose[0] + r * np.cos(ang), pose[1] + r * np.sin(ang)))
            obs = Observation((pose[0], pose[1]), pts, 0.0, obstacle_range=3.0, raytrace_range=3.5)
        for numpy_path, cm in maps.items():
            use_numpy_path(monkeypatch, numpy_path)
            cm.observations = [obs]
            cm.update(pose)
        assert np.array_equal(maps[True].obstacles, maps[False].obstacles), step
        assert np.array_equal(maps[True].costs, maps[False].costs), step


def test_the_ray_cells_kernel_registers_its_warm_up() -> None:
    from nimblenav import compiled

    assert "nimblenav.nav.costmap" in compiled.KERNEL_MODULES
    assert any(name == "costmap.ray_cells" for name, _ in compiled._warmers)
    cmod._warm_up_ray_cells()  # compiles, loads from the cache, or (numba off) runs the numpy path
