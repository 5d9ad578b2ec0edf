"""The footprint kernel (nimblenav.nav.footprint) against brute-force references.

References: an exact segment/cell test (Liang-Barsky against each cell's box: the *open* box gives
the cells an edge passes through, the *closed* box also those it only touches), dense sampling of
the edges at 1/50 cell, skimage's polygon raster for the inside cells, and a per-pose loop for
footprintCost. Random polygons and poses make touching-only cells (measure zero) absent, so the
kernel must equal the open-box reference; it must always lie between the two.
"""
from __future__ import annotations

import math
from typing import Sequence, Set, Tuple

import numpy as np
import pytest
from skimage.draw import polygon as draw_polygon

from nimblenav.nav import footprint as fpk
from nimblenav.nav.controller import _body, footprint_cost
from nimblenav.nav.costmap import Costmap
from nimblenav.nav.params import CostmapParams, footprint_from_radius, pad_footprint

RES = 0.05
ORIGIN = (-0.6, -0.5)
BURGER = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]
Cell = Tuple[int, int]


def sampled_cells(verts: np.ndarray, per_cell: int = 50) -> Set[Cell]:
    """Cells holding points of the edges sampled every 1/``per_cell`` cell (a subset of the supercover)."""
    out: Set[Cell] = set()
    for a, b in zip(verts, np.roll(verts, -1, axis=0)):
        n = max(2, int(math.ceil(np.hypot(*(b - a)) * per_cell)) + 1)
        pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        out |= set(map(tuple, np.floor(pts).astype(int).tolist()))
    return out


def in_cells(pose: Sequence[float], fp: np.ndarray, origin: Sequence[float] = ORIGIN) -> np.ndarray:
    """The polygon at ``pose`` in cell units of a grid at ``origin``."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.array([((pose[0] + c * x - s * y - origin[0]) / RES, (pose[1] + s * x + c * y - origin[1]) / RES)
                     for x, y in fp])


def random_polygon(rng: np.random.Generator) -> np.ndarray:
    """3-7 vertices around the origin, 0.02-0.25 m out (possibly self-crossing: edges are edges)."""
    k = int(rng.integers(3, 8))
    ang = np.sort(rng.uniform(-math.pi, math.pi, k)) if rng.random() < 0.7 else rng.uniform(-math.pi, math.pi, k)
    r = rng.uniform(0.02, 0.25, k)
    return np.column_stack((r * np.cos(ang), r * np.sin(ang)))


def random_costs(rng: np.random.Generator, shape: Tuple[int, int] = (20, 24)) -> np.ndarray:
    return rng.choice([0, 50, 128, 252, 253, 254, 255], size=shape,
                      p=[0.55, 0.2, 0.1, 0.06, 0.04, 0.03, 0.02]).astype(np.uint8)


def reference_cost(costs: np.ndarray, pose: Sequence[float], fp: np.ndarray, cells: Set[Cell]) -> int:
    """CostmapModel::footprintCost in a plain loop over the given outline cells (off the map = unknown)."""
    h, w = costs.shape

    def cost(mx: int, my: int) -> int:
        return int(costs[my, mx]) if 0 <= mx < w and 0 <= my < h else 255

    cx, cy = math.floor((pose[0] - ORIGIN[0]) / RES), math.floor((pose[1] - ORIGIN[1]) / RES)
    centre = cost(cx, cy)
    if len(fp) < 3:
        return -1 if centre >= 253 else centre
    worst = max(cost(mx, my) for mx, my in cells)
    on_map = 0 <= cx < w and 0 <= cy < h
    return -1 if worst >= 254 or not on_map else max(worst, centre)


def kernel_cells(fp: np.ndarray, pose: Sequence[float]) -> Set[Cell]:
    mx, my = fpk.outline_cells(fp, np.array([pose], dtype=float), ORIGIN, RES)
    return set(zip(mx.ravel().tolist(), my.ravel().tolist()))


# ---------------------------------------------------------------------- outline cells
@pytest.mark.parametrize("seed", range(4))
def test_outline_cells_are_the_exact_supercover(seed: int, exact_cells) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(40):
        fp = random_polygon(rng)
        pose = (rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-4, 4))
        verts = in_cells(pose, fp)
        got = kernel_cells(fp, pose)
        assert sampled_cells(verts) <= got
        assert exact_cells(verts, strict=True) == got
        assert got <= exact_cells(verts, strict=False)


@pytest.mark.parametrize("seed", range(3))
def test_polygon_outline_cells_in_cell_units(seed: int, exact_cells) -> None:
    rng = np.random.default_rng(10 + seed)
    for _ in range(20):
        v = rng.uniform(0.0, 9.0, size=(int(rng.integers(3, 7)), 2))
        mx, my = fpk.polygon_outline_cells(v)
        assert set(zip(mx.tolist(), my.tolist())) == exact_cells(v, strict=True)


def test_a_corner_clip_is_an_outline_cell() -> None:
    """An edge clipping 1 mm off a lethal cell's corner: illegal (issue 16's fix of footprint_cells_cost).

    The triangle's long edge x + y = 1.001 m cuts a 1 x 1 mm corner off cell (10, 10) (0.50-0.55 m):
    the outline sampled every half cell, as ``Costmap.footprint_cells_cost`` did, has no point there.
    """
    fp = np.array([(-0.1, 0.301), (0.301, -0.1), (-0.1, -0.1)])
    pose = (0.4, 0.4, 0.0)
    samples = []
    for a, b in zip(fp, np.roll(fp, -1, axis=0)):  # the old sampling
        n = max(1, int(math.ceil(np.hypot(*(b - a)) / (0.5 * RES))))
        samples.append(a + (np.arange(n)[:, None] / n) * (b - a))
    old = set(map(tuple, np.floor((np.vstack(samples) + pose[:2]) / RES).astype(int).tolist()))
    assert (10, 10) not in old
    cells = set(zip(*(c.ravel().tolist() for c in fpk.outline_cells(fp, np.array([pose]), (0.0, 0.0), RES))))
    assert (10, 10) in cells
    costs = np.zeros((20, 20), np.uint8)
    costs[10, 10] = 254
    assert fpk.footprint_cost(fpk.padded_grid(costs), (0.0, 0.0), RES, np.array([pose]), fp)[0] == -1
    # and through the costmap's own method
    cm = Costmap(CostmapParams(name="local_costmap", width=1.0, height=1.0, footprint=[tuple(p) for p in fp],
                               footprint_padding=0.0, inflation_layer=False, obstacle_layer=False))
    cm.costs[:] = costs
    assert cm.footprint_cells_cost(np.array([pose]))[0] == -1
    costs[10, 10] = 0
    assert fpk.footprint_cost(fpk.padded_grid(costs), (0.0, 0.0), RES, np.array([pose]), fp)[0] == 0


# ---------------------------------------------------------------------- inside cells
@pytest.mark.parametrize("seed", range(3))
def test_inside_cells_match_a_polygon_raster(seed: int, exact_cells) -> None:
    """Centre-inside cells equal skimage's raster (which the obstacle layer used before)."""
    rng = np.random.default_rng(20 + seed)
    shape = (20, 24)
    for _ in range(40):
        fp = random_polygon(rng) * 2.0
        pose = (rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-4, 4))
        verts = in_cells(pose, fp)
        rr, cc = draw_polygon(verts[:, 1] - 0.5, verts[:, 0] - 0.5, shape=shape)
        mx, my = fpk.inside_cells(verts, shape)
        assert set(zip(mx.tolist(), my.tolist())) == set(zip(cc.tolist(), rr.tolist()))
        fx, fy = fpk.footprint_cells(fp, pose, ORIGIN, RES, shape)
        on = {(x, y) for x, y in exact_cells(verts, strict=True) if 0 <= x < shape[1] and 0 <= y < shape[0]}
        assert set(zip(fx.tolist(), fy.tolist())) == on | set(zip(cc.tolist(), rr.tolist()))


# ---------------------------------------------------------------------- cost
@pytest.mark.parametrize("seed", range(4))
def test_footprint_cost_matches_a_per_pose_reference(seed: int, exact_cells) -> None:
    rng = np.random.default_rng(30 + seed)
    costs = random_costs(rng)
    grid = fpk.padded_grid(costs)
    fp = np.asarray(BURGER) if seed == 0 else random_polygon(rng)
    # about a tenth of the centres off the map, more with part of the outline off it
    poses = np.column_stack((rng.uniform(-0.7, 0.7, 150), rng.uniform(-0.6, 0.6, 150), rng.uniform(-4, 4, 150)))
    got = fpk.footprint_cost(grid, ORIGIN, RES, poses, fp)
    assert got.dtype == np.int32 and got.shape == (150,)
    want = [reference_cost(costs, p, fp, exact_cells(in_cells(p, fp), strict=True)) for p in poses]
    assert got.tolist() == want
    assert (got == -1).any() and (got >= 0).any()


def test_footprint_cost_in_blocks_equals_one_pose_at_a_time() -> None:
    """More poses than one block: the blocked loop changes nothing."""
    rng = np.random.default_rng(5)
    grid = fpk.padded_grid(random_costs(rng))
    fp = fpk.circle(0.2)  # 16-gon: more outline points, smaller blocks
    n = 3 * max(64, fpk.BLOCK_ELEMENTS // len(fpk.outline_points(fp, fpk.OUTLINE_SPACING * RES))) + 7
    poses = np.column_stack((rng.uniform(-0.7, 0.7, n), rng.uniform(-0.6, 0.6, n), rng.uniform(-4, 4, n)))
    got = fpk.footprint_cost(grid, ORIGIN, RES, poses, fp)
    one = np.concatenate([fpk.footprint_cost(grid, ORIGIN, RES, p[None], fp) for p in poses[::97]])
    assert np.array_equal(got[::97], one)
    assert len(fpk.footprint_cost(grid, ORIGIN, RES, np.zeros((0, 3)), fp)) == 0


def test_off_map_centre_is_illegal() -> None:
    """The centre off the map is illegal even where the outline's cells on the map are free."""
    costs = np.zeros((20, 24), np.uint8)
    grid = fpk.padded_grid(costs)
    x0 = ORIGIN[0]
    poses = np.array([[x0 + 0.2, 0.0, 0.0],      # inside: free
                      [x0 - 0.001, 0.0, 0.0],    # centre just off the left edge
                      [x0 + 24 * RES, 0.0, 0.0],  # centre on the right boundary: off (half-open cells)
                      [x0 + 0.05, 0.0, 0.0]])    # centre on, outline off: unknown
    assert fpk.footprint_cost(grid, ORIGIN, RES, poses, np.asarray(BURGER)).tolist() == [0, -1, -1, -1]
    assert fpk.footprint_cost(grid, ORIGIN, RES, poses, np.zeros((0, 2))).tolist() == [0, -1, -1, 0]


def test_circle_reads_the_centre_cell() -> None:
    """A footprint of fewer than 3 points is a circle: inscribed, lethal or unknown centre is illegal."""
    costs = np.zeros((20, 24), np.uint8)
    costs[10, 12], costs[10, 13], costs[10, 14], costs[10, 15] = 252, 253, 254, 255
    grid = fpk.padded_grid(costs)
    poses = np.array([[ORIGIN[0] + (mx + 0.5) * RES, ORIGIN[1] + 10.5 * RES, 0.3] for mx in (11, 12, 13, 14, 15)])
    for fp in (np.zeros((0, 2)), np.array([[0.1, 0.0]]), np.array([[0.1, 0.0], [0.0, 0.1]])):
        assert fpk.footprint_cost(grid, ORIGIN, RES, poses, fp).tolist() == [0, 252, -1, -1, -1]
    # its cells are those of costmap_2d's 16-gon of the robot radius
    poly = fpk.polygon([], 0.2)
    assert poly.shape == (16, 2) and np.allclose(np.hypot(poly[:, 0], poly[:, 1]), 0.2)
    assert poly.tolist() == [list(p) for p in footprint_from_radius(0.2)]
    assert fpk.polygon(BURGER, 0.2).tolist() == [list(p) for p in BURGER]


# ---------------------------------------------------------------------- padding
@pytest.mark.parametrize("padding", [0.0, 0.01, 0.05])
def test_pad_and_unpad_round_trip(padding: float) -> None:
    rng = np.random.default_rng(1)
    fp = np.vstack((random_polygon(rng), [[0.0, 0.1], [0.1, 0.0]]))  # points on an axis stay on it
    padded = fpk.pad(fp, padding)
    assert np.allclose(padded, fp + np.sign(fp) * padding)
    assert padded.tolist() == [list(p) for p in pad_footprint([tuple(p) for p in fp], padding)]
    assert np.allclose(fpk.unpad(padded, padding), fp, rtol=0, atol=1e-15)
    assert padded[-2, 0] == 0.0 and padded[-1, 1] == 0.0


def test_the_controller_and_the_costmap_use_the_kernel() -> None:
    """controller.footprint_cost, Costmap.footprint_cells_cost and the kernel agree; _body is unpad."""
    rng = np.random.default_rng(2)
    cm = Costmap(CostmapParams(name="local_costmap", width=1.2, height=1.0, origin_x=ORIGIN[0], origin_y=ORIGIN[1],
                               footprint=BURGER, inflation_layer=False, obstacle_layer=False))
    cm.costs[:] = random_costs(rng)
    poses = np.column_stack((rng.uniform(-0.7, 0.7, 400), rng.uniform(-0.6, 0.6, 400), rng.uniform(-4, 4, 400)))
    want = fpk.footprint_cost(fpk.padded_grid(cm.costs), cm.origin, RES, poses, cm.footprint)
    assert np.array_equal(footprint_cost(cm, poses), want)
    assert np.array_equal(cm.footprint_cells_cost(poses), want)
    body = _body(cm)
    assert np.array_equal(body, fpk.unpad(cm.footprint, 0.01)) and np.allclose(body, BURGER)
    want = fpk.footprint_cost(fpk.padded_grid(cm.costs), cm.origin, RES, poses, body)
    assert np.array_equal(footprint_cost(cm, poses, body), want)


# ---------------------------------------------------------------------- compiled kernel (issue 18)
def use_numpy_path(monkeypatch: pytest.MonkeyPatch, numpy_path: bool) -> None:
    """``footprint_cost`` and ``footprint_cells`` through their numpy paths, or through the compiled
    kernels (compiled here with numba if ``NIMBLENAV_NUMBA=0`` turned them off; skipped without numba)."""
    if not numpy_path and not hasattr(fpk._outline_cost_kernel, "py_func"):  # not compiled
        numba = pytest.importorskip("numba")
        for name in ("pose_outline_cost", "_outline_cost_kernel",  # the callees first
                     "_inside_cells_into", "_outline_cells_into", "_footprint_cells_kernel"):
            monkeypatch.setattr(fpk, name, numba.njit(getattr(fpk, name)))
    monkeypatch.setattr(fpk, "enabled", lambda: not numpy_path)


@pytest.mark.parametrize("seed", range(3))
def test_compiled_footprint_cost_equals_the_numpy_path(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The same int32 cost at every pose: polygons, the padded Burger, a circle, off-map centres."""
    rng = np.random.default_rng(40 + seed)
    grid = fpk.padded_grid(random_costs(rng, (40, 44)))
    n = 5000
    poses = np.column_stack((rng.uniform(-0.8, 1.7, n), rng.uniform(-0.7, 1.6, n), rng.uniform(-4, 4, n)))
    for fp in (np.asarray(BURGER), fpk.pad(BURGER, 0.01), random_polygon(rng), fpk.circle(0.2), np.zeros((0, 2))):
        use_numpy_path(monkeypatch, True)
        want = fpk.footprint_cost(grid, ORIGIN, RES, poses, fp)
        use_numpy_path(monkeypatch, False)
        got = fpk.footprint_cost(grid, ORIGIN, RES, poses, fp)
        assert got.dtype == np.int32 and np.array_equal(got, want)
        assert (want == -1).any() and (want >= 0).any()


def cells_footprints(rng: np.random.Generator) -> Tuple[np.ndarray, ...]:
    """The padded Burger, a 16-gon circle, a concave L, a long thin bar, and a random polygon."""
    concave = np.array([(-0.2, -0.2), (0.25, -0.2), (0.25, -0.05), (-0.05, -0.05), (-0.05, 0.3), (-0.2, 0.3)])
    bar = np.array([(-0.9, -0.04), (0.9, -0.04), (0.9, 0.04), (-0.9, 0.04)])
    return fpk.pad(BURGER, 0.01), fpk.circle(0.17), concave, bar, random_polygon(rng)


@pytest.mark.parametrize("seed", range(3))
def test_compiled_footprint_cells_equal_the_numpy_path(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The same (mx, my) arrays, order and duplicates included: random and grid-aligned poses,
    several resolutions, the polygon partly or wholly off a small grid."""
    rng = np.random.default_rng(60 + seed)
    shape = (int(rng.integers(6, 30)), int(rng.integers(6, 30)))
    fps = cells_footprints(rng)
    checked = 0
    for res in (0.02, 0.05, 0.1):
        origin = (float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.5, 0.5)))
        w, h = shape[1] * res, shape[0] * res
        for fp in fps:
            for i in range(150):
                if i % 3 == 0:  # grid-aligned: vertices and outline points on cell boundaries, right angles
                    pose = (origin[0] + res * int(rng.integers(-3, shape[1] + 3)),
                            origin[1] + res * int(rng.integers(-3, shape[0] + 3)),
                            float(rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2, math.pi / 4])))
                else:  # anywhere from beyond the grid's left/bottom edge to beyond its right/top
                    pose = (origin[0] + float(rng.uniform(-0.4, w + 0.4)),
                            origin[1] + float(rng.uniform(-0.4, h + 0.4)), float(rng.uniform(-4, 4)))
                use_numpy_path(monkeypatch, True)
                want = fpk.footprint_cells(fp, pose, origin, res, shape)
                use_numpy_path(monkeypatch, False)
                got = fpk.footprint_cells(fp, pose, origin, res, shape)
                for g, e in zip(got, want):
                    assert g.dtype == np.int64 and np.array_equal(g, e), (res, pose, fp.tolist())
                checked += len(want[0]) > 0
    assert checked > 100  # most poses cover some cells (others lie off the grid)


@pytest.mark.parametrize("footprint", [BURGER, []])
def test_costmap_update_is_the_same_on_both_paths(footprint, monkeypatch: pytest.MonkeyPatch) -> None:
    """A rolling local costmap after updates along a path (with a scan, and with every cell
    marked lethal before): the same obstacle and cost grids through both footprint_cells paths."""
    from nimblenav.nav.cost_values import LETHAL_OBSTACLE
    from nimblenav.nav.costmap import Observation

    p = CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0, resolution=0.05,
                      inflation_radius=0.2, cost_scaling_factor=10.0, footprint=footprint, robot_radius=0.11)
    rng = np.random.default_rng(7)
    maps = {True: Costmap(p), False: Costmap(p)}
    ang = np.linspace(-math.pi, math.pi, 180, endpoint=False)
    for step in range(60):
        pose = (0.02 * step + float(rng.uniform(-0.01, 0.01)), 0.01 * step, float(rng.uniform(-4, 4)))
        pts = np.column_stack((pose[0] + 0.9 * np.cos(ang), pose[1] + 0.6 * np.sin(ang)))
        obs = Observation((pose[0], pose[1]), pts, 0.0, obstacle_range=2.5, raytrace_range=3.0)
        for numpy_path, cm in maps.items():
            use_numpy_path(monkeypatch, numpy_path)
            cm.observations = [obs]
            if step % 5 == 4:
                cm.obstacles[:] = LETHAL_OBSTACLE
            cm.update(pose)
        assert np.array_equal(maps[True].obstacles, maps[False].obstacles), step
        assert np.array_equal(maps[True].costs, maps[False].costs), step
        assert (maps[True].obstacles == 0).any()


def test_the_cells_kernel_registers_its_warm_up() -> None:
    from nimblenav import compiled

    assert "nimblenav.nav.footprint" in compiled.KERNEL_MODULES
    assert any(name == "footprint.cells" for name, _ in compiled._warmers)
    fpk._warm_up_cells()  # compiles, loads from the cache, or (numba off) runs the numpy path


def test_padded_grid_is_np_pad_and_reuses_its_buffer() -> None:
    """``padded_grid`` is ``np.pad`` with an unknown border; written into ``out`` when it fits."""
    rng = np.random.default_rng(8)
    costs = random_costs(rng, (7, 9))
    want = np.pad(costs, 1, constant_values=255)
    got = fpk.padded_grid(costs)
    assert got.dtype == np.uint8 and np.array_equal(got, want)
    buf = np.zeros((9, 11), np.uint8)
    assert fpk.padded_grid(costs, out=buf) is buf and np.array_equal(buf, want)
    other = random_costs(rng, (7, 9))
    assert np.array_equal(fpk.padded_grid(other, out=buf), np.pad(other, 1, constant_values=255))
    for wrong in (np.zeros((9, 12), np.uint8), np.zeros((9, 11), np.int32)):
        got = fpk.padded_grid(costs, out=wrong)
        assert got is not wrong and np.array_equal(got, want)


def test_outline_in_cells_is_the_outline_over_the_resolution() -> None:
    """The cached (writable) outline in cells; empty for a circle."""
    fp = fpk.pad(BURGER, 0.01)
    ux, uy = fpk.outline_in_cells(fp, RES)
    outline = fpk.outline_points(fp, fpk.OUTLINE_SPACING * RES)
    assert np.array_equal(ux, outline[:, 0] * (1.0 / RES)) and np.array_equal(uy, outline[:, 1] * (1.0 / RES))
    assert ux.flags.writeable and ux.flags.c_contiguous and fpk.outline_in_cells(fp, RES)[0] is ux
    assert [len(a) for a in fpk.outline_in_cells(np.zeros((0, 2)), RES)] == [0, 0]


@pytest.mark.parametrize("seed", range(2))
def test_compiled_footprint_cost_on_grid_aligned_poses(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Poses on cell boundaries at right angles: outline steps that are exactly vertical or
    horizontal (the compiled corner pick divides by a zero step there in the numpy path)."""
    rng = np.random.default_rng(70 + seed)
    grid = fpk.padded_grid(random_costs(rng, (40, 44)))
    n = 3000
    poses = np.column_stack((ORIGIN[0] + RES * rng.integers(-2, 46, n), ORIGIN[1] + RES * rng.integers(-2, 42, n),
                             rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2, math.pi / 4], n)))
    for fp in (np.asarray(BURGER), fpk.pad(BURGER, 0.01), np.array([(-0.1, -0.1), (-0.1, 0.1), (0.1, 0.1),
                                                                      (0.1, -0.1)])):
        use_numpy_path(monkeypatch, True)
        want = fpk.footprint_cost(grid, ORIGIN, RES, poses, fp)
        use_numpy_path(monkeypatch, False)
        got = fpk.footprint_cost(grid, ORIGIN, RES, poses, fp)
        assert np.array_equal(got, want)
        assert (want == -1).any() and (want >= 0).any()
