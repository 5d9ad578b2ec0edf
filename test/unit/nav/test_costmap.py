"""costmap_2d semantics: static layer, inflation formula, marking/clearing, rolling window, footprint."""
from __future__ import annotations

import math
from typing import List, Sequence

import numpy as np
import pytest

from nimblenav.nav.costmap import (
    INSCRIBED_INFLATED_OBSTACLE,
    LETHAL_OBSTACLE,
    NO_INFORMATION,
    Costmap,
    Observation,
    inflate,
    scan_to_points,
    static_layer_costs,
    to_occupancy,
)
from nimblenav.nav.params import CostmapParams


def test_static_layer_values() -> None:
    data = np.array([0, 50, 99, 100, -1], np.int8)
    assert static_layer_costs(data).tolist() == [0, 0, 0, 254, 255]
    assert static_layer_costs(data, track_unknown_space=False).tolist() == [0, 0, 0, 254, 0]
    assert static_layer_costs(data, trinary_costmap=False).tolist() == [0, 127, 251, 254, 255]


@pytest.mark.parametrize("radius, k, inscribed", [(0.55, 10.0, 0.325), (1.0, 3.0, 0.051), (0.3, 5.0, 0.0)])
def test_inflation_matches_the_formula(radius: float, k: float, inscribed: float) -> None:
    res = 0.05
    base = np.zeros((61, 61), np.uint8)
    base[30, 30] = LETHAL_OBSTACLE
    out = inflate(base, res, inscribed, radius, k)
    cell_radius = math.ceil(radius / res)
    for r in range(61):
        for c in range(61):
            d_cells = math.hypot(r - 30, c - 30)
            d = d_cells * res
            if d_cells == 0:
                want = 254
            elif d_cells > cell_radius:
                want = 0
            elif d <= inscribed:
                want = 253
            else:
                want = int(math.floor(252 * math.exp(-k * (d - inscribed))))
            assert out[r, c] == want, (r, c, d)


def test_inflation_keeps_unknown_unless_inscribed() -> None:
    base = np.full((5, 9), NO_INFORMATION, np.uint8)
    base[2, 0] = LETHAL_OBSTACLE
    out = inflate(base, 0.05, 0.06, 0.5, 3.0)
    assert out[2, 1] == INSCRIBED_INFLATED_OBSTACLE  # within the inscribed radius
    assert out[2, 5] == NO_INFORMATION  # a lower cost leaves unknown unknown
    assert inflate(base, 0.05, 0.06, 0.5, 3.0, inflate_unknown=True)[2, 5] < NO_INFORMATION


def test_occupancy_translation() -> None:
    # Costmap2DPublisher: 1 + 97 (i - 1) / 251 for 1..252, 99 inscribed, 100 lethal, -1 unknown
    assert to_occupancy(np.array([0, 1, 252, 253, 254, 255], np.uint8)).tolist() == [0, 1, 98, 99, 100, -1]


def local_params(**kw) -> CostmapParams:
    p = CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0, resolution=0.05,
                      inflation_radius=0.2, cost_scaling_factor=10.0, robot_radius=0.1)
    for k, v in kw.items():
        setattr(p, k, v)
    return p


def test_scan_marks_hits_and_clears_the_ray() -> None:
    cm = Costmap(local_params())
    cm.update((0.0, 0.0, 0.0))
    pts, _ = scan_to_points([1.0, math.inf, 0.05], -0.1, 0.1, 0.12, 3.5, (0.0, 0.0, 0.0))
    assert len(pts) == 1  # inf and below range_min are dropped, like laser_geometry
    cm.obstacles[cm.world_to_map(0.5, -0.1)[1], cm.world_to_map(0.5, -0.1)[0]] = LETHAL_OBSTACLE  # stale mark
    cm.add_observation(Observation((0.0, 0.0), pts, 0.0, obstacle_range=3.0, raytrace_range=3.5))
    cm.update((0.0, 0.0, 0.0))
    hit = pts[0]
    assert cm.cost_at(hit[0], hit[1]) == LETHAL_OBSTACLE
    assert cm.cost_at(0.5, -0.1 * 0.5) != LETHAL_OBSTACLE  # the stale mark on the ray was cleared


def test_obstacle_beyond_obstacle_range_is_not_marked() -> None:
    cm = Costmap(local_params())
    cm.add_observation(Observation((0.0, 0.0), np.array([[1.2, 0.0]]), 0.0, obstacle_range=1.0, raytrace_range=3.0))
    cm.update((0.0, 0.0, 0.0))
    assert cm.cost_at(1.2, 0.0) != LETHAL_OBSTACLE


def test_rolling_window_keeps_marks_in_world_coordinates() -> None:
    cm = Costmap(local_params())
    cm.add_observation(Observation((0.0, 0.0), np.array([[1.0, 0.5]]), 0.0, obstacle_range=3.0, raytrace_range=3.0))
    cm.update((0.0, 0.0, 0.0))
    cm.observations = []
    cm.update((0.7, 0.2, 0.0))
    assert cm.origin[0] == pytest.approx(0.7 - 1.5, abs=0.05)
    assert cm.cost_at(1.0, 0.5) == LETHAL_OBSTACLE
    cm.update((-1.0, 0.0, 0.0))  # the mark leaves the window and is forgotten
    cm.update((0.0, 0.0, 0.0))
    assert cm.cost_at(1.0, 0.5) != LETHAL_OBSTACLE


def test_region_update_equals_full_update() -> None:
    rng = np.random.default_rng(3)
    p = CostmapParams(name="global_costmap", static_layer=True, inflation_radius=0.4, cost_scaling_factor=3.0,
                      robot_radius=0.1)
    occ = np.where(rng.random((80, 90)) < 0.02, 100, 0).astype(np.int8)
    occ[rng.random((80, 90)) < 0.02] = -1
    a, b = Costmap(p), Costmap(p)
    a.set_static_map(occ.ravel(), 90, 80, 0.05, (-1.0, -2.0))
    b.set_static_map(occ.ravel(), 90, 80, 0.05, (-1.0, -2.0))
    pts = rng.uniform([-1.0, -2.0], [3.5, 2.0], size=(40, 2))
    obs = Observation((1.0, 0.0), pts, 0.0, obstacle_range=2.0, raytrace_range=2.5)
    a.add_observation(obs)
    a.update((1.0, 0.0, 0.0))  # region update
    b.add_observation(obs)
    b._raytrace(obs)
    b._mark(obs)
    b._clear_footprint((1.0, 0.0, 0.0))
    b.touched[:] = a.touched
    b.update_full()
    assert np.array_equal(a.costs, b.costs)


def test_footprint_cost_flags_a_lethal_outline() -> None:
    p = local_params(footprint=[(-0.1, -0.1), (-0.1, 0.1), (0.1, 0.1), (0.1, -0.1)], inflation_radius=0.0)
    cm = Costmap(p)
    cm.update((0.0, 0.0, 0.0))
    cm.obstacles[cm.world_to_map(0.3, 0.0)[1], cm.world_to_map(0.3, 0.0)[0]] = LETHAL_OBSTACLE
    cm.update_full()
    costs = cm.footprint_cells_cost(np.array([[0.0, 0.0, 0.0], [0.22, 0.0, 0.0], [0.0, 0.0, 0.7]]))
    assert costs[0] >= 0 and costs[1] == -1 and costs[2] >= 0
    assert cm.footprint_cells_cost(np.array([[5.0, 5.0, 0.0]]))[0] == -1  # off the map


@pytest.mark.parametrize("circle", [False, True])
def test_footprint_cost_matches_a_per_pose_reference(circle: bool, segment_meets_cell) -> None:
    """The vectorised footprintCost against a plain loop: outline cells, centre, off-map = unknown.

    ``circle``: no footprint, so the robot_radius circle (a polygon, as costmap_2d makes it). The
    outline's cells are every cell an edge meets (exact, issue 16: no longer the half-cell samples).
    """
    rng = np.random.default_rng(3)
    fp = [] if circle else [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]
    cm = Costmap(CostmapParams(name="local_costmap", width=1.0, height=0.8, resolution=0.05, origin_x=-0.5,
                               origin_y=-0.4, footprint=fp, robot_radius=0.1))
    cm.costs[:] = rng.choice([0, 50, 128, 252, 253, 254, 255], size=cm.costs.shape,
                             p=[0.5, 0.2, 0.1, 0.08, 0.05, 0.04, 0.03]).astype(np.uint8)
    cm.update_full = None  # the costs are set by hand; nothing may recompute them
    poses = np.column_stack((rng.uniform(-0.7, 0.7, 300), rng.uniform(-0.6, 0.6, 300), rng.uniform(-4, 4, 300)))
    got = cm.footprint_cells_cost(poses)

    def cell_cost(x: float, y: float) -> int:
        mx, my = math.floor((x - cm.origin[0]) / cm.resolution), math.floor((y - cm.origin[1]) / cm.resolution)
        return int(cm.costs[my, mx]) if 0 <= mx < cm.width and 0 <= my < cm.height else 255

    for (x, y, th), g in zip(poses, got):
        centre = cell_cost(x, y)
        on_map = cm.world_to_map(x, y) is not None
        if len(cm.footprint) < 3:  # a point footprint: the centre cell only
            ref = -1 if centre >= 253 else centre
        else:
            c, s = math.cos(th), math.sin(th)
            poly = np.array([((x + c * ox - s * oy - cm.origin[0]) / cm.resolution,
                              (y + s * ox + c * oy - cm.origin[1]) / cm.resolution) for ox, oy in cm.footprint])
            cells = [cell_cost(cm.origin[0] + (mx + 0.5) * cm.resolution, cm.origin[1] + (my + 0.5) * cm.resolution)
                     for a, b in zip(poly, np.roll(poly, -1, axis=0))
                     for mx in range(math.floor(min(a[0], b[0])) - 1, math.floor(max(a[0], b[0])) + 2)
                     for my in range(math.floor(min(a[1], b[1])) - 1, math.floor(max(a[1], b[1])) + 2)
                     if segment_meets_cell(a, b, mx, my)]
            ref = -1 if (max(cells) >= 254 or not on_map) else max(*cells, centre)
        assert g == ref, (x, y, th)


def _dense_raytrace_reference(cm: Costmap, obs: Observation) -> np.ndarray:
    """The clearing rule sampled on a beams x longest-beam grid (every half cell, stop half a cell short)."""
    out = cm.obstacles.copy()
    pts = np.asarray(obs.points, float).reshape(-1, 2)
    for px, py in pts:
        vx, vy = px - obs.origin[0], py - obs.origin[1]
        length = math.hypot(vx, vy)
        stop = min(length, obs.raytrace_range) - cm.resolution * 0.5
        ux, uy = (vx / length, vy / length) if length > 0 else (0.0, 0.0)
        j = 0
        while j * cm.resolution * 0.5 < stop:
            t = j * cm.resolution * 0.5
            mx = math.floor((obs.origin[0] + ux * t - cm.origin[0]) / cm.resolution)
            my = math.floor((obs.origin[1] + uy * t - cm.origin[1]) / cm.resolution)
            if 0 <= mx < cm.width and 0 <= my < cm.height:
                out[my, mx] = 0
            j += 1
    return out


@pytest.mark.parametrize("seed", range(6))
def test_raytrace_clears_exactly_the_sampled_cells(seed: int) -> None:
    rng = np.random.default_rng(seed)
    p = CostmapParams(name="global_costmap", width=4.0, height=3.0, resolution=0.05, inflation_radius=0.2,
                      robot_radius=0.1)
    cm = Costmap(p)
    cm.obstacles[:] = LETHAL_OBSTACLE
    origin = tuple(rng.uniform([-0.5, -0.5], [4.5, 3.5]))
    pts = np.asarray(origin) + rng.normal(size=(40, 2)) * rng.uniform(0.02, 2.5)
    if seed % 2:
        pts = np.round(pts * 20) / 20  # end points on cell corners: boundary cases of the stop rule
    obs = Observation(origin, pts, 0.0, raytrace_range=float(rng.choice([0.6, 3.5])))
    want = _dense_raytrace_reference(cm, obs)
    cm._raytrace(obs)
    assert np.array_equal(cm.obstacles, want)
    assert (want == 0).any()


def test_reapplied_observation_equals_a_fresh_copy_while_the_window_rolls() -> None:
    """The cell cache for a re-applied Observation never leaks across window moves."""
    rng = np.random.default_rng(7)
    pts = rng.uniform([-1.4, -1.4], [1.4, 1.4], size=(60, 2))
    obs = Observation((0.0, 0.0), pts, 0.0, obstacle_range=3.0, raytrace_range=3.5)
    reused, fresh = Costmap(local_params()), Costmap(local_params())
    for robot in [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.31, -0.12, 0.4), (0.31, -0.12, 0.4), (-0.5, 0.6, 1.0)]:
        reused.observations = [obs]  # the same object every cycle, as move_base re-applies the last scan
        fresh.observations = [Observation(obs.origin, pts.copy(), 0.0, obstacle_range=3.0, raytrace_range=3.5)]
        reused.update(robot)
        fresh.update(robot)
        assert np.array_equal(reused.obstacles, fresh.obstacles), robot
        assert np.array_equal(reused.costs, fresh.costs), robot


def _touches(poly: np.ndarray, mx: int, my: int) -> bool:
    """Whether the closed polygon (cell units) has its centre-in test or an edge inside cell (mx, my)."""
    from matplotlib.path import Path

    if Path(poly).contains_point((mx + 0.5, my + 0.5)):
        return True
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):  # dense sampling of the edge inside the cell
        t = np.linspace(0.0, 1.0, 4001)[:, None]
        p = a + t * (b - a)
        if ((p[:, 0] >= mx) & (p[:, 0] < mx + 1) & (p[:, 1] >= my) & (p[:, 1] < my + 1)).any():
            return True
    return False


@pytest.mark.parametrize("seed", range(4))
def test_footprint_clearing_frees_the_footprint_and_nothing_beside_it(seed: int) -> None:
    from nimblenav.nav.controller import footprint_cost
    from nimblenav.nav.geometry import transform_points

    rng = np.random.default_rng(seed)
    burger = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]
    p = CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0, resolution=0.05,
                      footprint=burger, inflation_layer=False)
    for _ in range(25):
        cm = Costmap(p)
        pose = (float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-math.pi, math.pi)))
        cm.update(pose)
        cm.obstacles[:] = LETHAL_OBSTACLE
        cm.touched[:] = True
        cm.update(pose)  # clears the footprint, then recomputes the master grid
        assert footprint_cost(cm, np.array([pose]))[0] >= 0  # the robot's own pose is legal
        poly = transform_points(pose, np.asarray(cm.footprint))
        cells = (poly - np.asarray(cm.origin)) / cm.resolution
        for my, mx in zip(*np.nonzero(cm.obstacles == 0)):
            assert _touches(cells, int(mx), int(my)), (pose, mx, my)


def _global_params() -> CostmapParams:
    return CostmapParams(name="global_costmap", static_layer=True, inflation_radius=0.3, cost_scaling_factor=3.0,
                         robot_radius=0.1)


def test_a_new_map_of_another_size_replaces_the_static_layer() -> None:
    # issue 17: a second capture's map (other size and origin) replaces the first one, as
    # StaticLayer::incomingMap does: the master grid takes the new geometry, the old walls go.
    cm = Costmap(_global_params())
    first = np.zeros((40, 60), np.int8)
    first[20, 30] = 100
    assert cm.set_static_map(first.ravel(), 60, 40, 0.05, (0.0, 0.0))
    assert cm.cost_at(1.525, 1.025) == LETHAL_OBSTACLE
    second = np.zeros((50, 80), np.int8)
    second[10, 70] = 100
    assert cm.set_static_map(second.ravel(), 80, 50, 0.05, (-1.0, -0.5))
    assert (cm.width, cm.height, cm.origin) == (80, 50, (-1.0, -0.5))
    assert cm.costs.shape == cm.obstacles.shape == (50, 80)
    assert cm.cost_at(1.525, 1.025) == 0  # the first map's wall is gone
    assert cm.cost_at(-1.0 + 70.5 * 0.05, -0.5 + 10.5 * 0.05) == LETHAL_OBSTACLE
    assert cm.world_to_map(-0.5, -0.25) is not None  # on the new map only


def test_a_new_map_of_the_same_geometry_keeps_the_obstacle_marks() -> None:
    # Same size, resolution and origin: only the static layer is overwritten (no resizeMap), so
    # what the laser marked stays.
    cm = Costmap(_global_params())
    empty = np.zeros((40, 60), np.int8)
    cm.set_static_map(empty.ravel(), 60, 40, 0.05, (0.0, 0.0))
    cm.add_observation(Observation((0.5, 1.0), np.array([[1.0, 1.0]]), 0.0, obstacle_range=3.0,
                                   raytrace_range=3.0))
    cm.update((0.5, 1.0, 0.0))
    assert cm.cost_at(1.0, 1.0) == LETHAL_OBSTACLE
    walled = empty.copy()
    walled[30, 50] = 100
    assert not cm.set_static_map(walled.ravel(), 60, 40, 0.05, (0.0, 0.0))
    assert cm.cost_at(50.5 * 0.05, 30.5 * 0.05) == LETHAL_OBSTACLE
    assert cm.cost_at(1.0, 1.0) == LETHAL_OBSTACLE


# ---------------------------------------------------------------------- skipping unchanged cells (issue 18)
def _random_static_map(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Border walls, a few blocks (lethal, unknown or mid-cost), and scattered lethal and unknown cells."""
    occ = np.zeros((h, w), np.int8)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = 100
    for _ in range(int(rng.integers(2, 8))):
        r, c = int(rng.integers(0, h)), int(rng.integers(0, w))
        occ[r:r + int(rng.integers(1, 6)), c:c + int(rng.integers(1, 6))] = rng.choice([100, -1, 50])
    occ[rng.random((h, w)) < 0.01] = 100
    occ[rng.random((h, w)) < 0.01] = -1
    return occ


def _random_params(rng: np.random.Generator, rolling: bool) -> CostmapParams:
    """Either costmap kind with random layers and options (no inflation, zero radius, unknown handling)."""
    p = CostmapParams(name="local_costmap" if rolling else "global_costmap", rolling_window=rolling,
                      width=float(rng.choice([1.5, 2.0, 2.5])), height=float(rng.choice([1.5, 2.0])), resolution=0.05,
                      static_layer=bool(not rolling or rng.random() < 0.5),
                      inflation_radius=float(rng.choice([0.0, 0.12, 0.3, 0.55])),
                      cost_scaling_factor=float(rng.choice([3.0, 10.0])), robot_radius=0.1)
    p.inflation_layer = bool(rng.random() < 0.85)
    p.inflate_unknown = bool(rng.random() < 0.3)
    p.track_unknown_space = bool(rng.random() < 0.7)
    p.obstacle_track_unknown_space = bool(rng.random() < 0.3)
    p.trinary_costmap = bool(rng.random() < 0.7)
    if rng.random() < 0.5:
        p.footprint = [(-0.1, -0.08), (-0.1, 0.08), (0.06, 0.08), (0.06, -0.08)]
    return p


def _random_scan(rng: np.random.Generator, pose: Sequence[float]) -> Observation:
    """Up to 120 beams: short and long (past raytrace_range), some of zero length, some on cell corners."""
    n = int(rng.integers(0, 120))
    ang = rng.uniform(-math.pi, math.pi, n)
    r = np.where(rng.random(n) < 0.2, rng.uniform(2.0, 5.0, n), rng.uniform(0.0, 1.6, n))
    r[rng.random(n) < 0.05] = 0.0
    pts = np.column_stack((pose[0] + r * np.cos(ang), pose[1] + r * np.sin(ang)))
    if rng.random() < 0.3:
        pts = np.round(pts * 20) / 20
    return Observation((pose[0], pose[1]), pts, 0.0, marking=bool(rng.random() < 0.9),
                       clearing=bool(rng.random() < 0.9), obstacle_range=float(rng.choice([1.0, 2.5])),
                       raytrace_range=float(rng.choice([1.2, 3.0])))


class _Twins:
    """The costmap under test (``skip_unchanged``) and its reference, driven through the same calls."""

    def __init__(self, rng: np.random.Generator, rolling: bool) -> None:
        self.rng = rng
        self.p = _random_params(rng, rolling)
        self.maps = (Costmap(self.p), Costmap(self.p, skip_unchanged=False))
        big = not rolling and rng.random() < 0.5  # larger than the sensor's reach: regions inside the grid
        self.sizes = (30, 130 if big else 60)
        self.new_map(geometry=True)

    def new_map(self, geometry: bool) -> None:
        if geometry:
            h, w = (int(self.rng.integers(*self.sizes)) for _ in range(2))
            self.geometry = (w, h, 0.05, (float(self.rng.uniform(-1, 0)), float(self.rng.uniform(-1, 0))))
        w, h = self.geometry[:2]
        if self.p.static_layer:
            occ = _random_static_map(self.rng, h, w).ravel()
            for m in self.maps:
                m.set_static_map(occ, *self.geometry)

    def both(self, method: str, *args: object) -> None:
        for m in self.maps:
            getattr(m, method)(*args)

    def mark_by_hand(self) -> None:
        """Obstacle cells written directly (as some tests and tools do), then left to the next update."""
        m = self.maps[0]
        r, c = int(self.rng.integers(0, m.height)), int(self.rng.integers(0, m.width))
        value = int(self.rng.choice([LETHAL_OBSTACLE, 0, 120]))
        for m in self.maps:
            m.obstacles[r:r + 3, c:c + 3] = value
            m.touched[r:r + 3, c:c + 3] = True

    def event(self, pose: Sequence[float]) -> str:
        """Now and then something besides an update: a new map, reset, clear_outside, hand marks, update_full."""
        u = self.rng.random()
        if u < 0.05 and self.p.static_layer:
            self.new_map(geometry=u < 0.02)
            return "new map"
        if u < 0.07:
            self.both("reset_layers")
            return "reset_layers"
        if u < 0.10:
            self.both("clear_outside", pose[0], pose[1], float(self.rng.uniform(0.2, 3.0)))
            return "clear_outside"
        if u < 0.17:
            self.mark_by_hand()
            return "marks by hand"
        if u < 0.18:
            self.both("update_full")
            return "update_full"
        return "update"


def _walk(rng: np.random.Generator, pose: List[float]) -> None:
    """Still (30 %), a small step (60 %), or a jump (which may leave the rolling window behind)."""
    u = rng.random()
    if u < 0.3:
        return
    scale = 0.03 if u < 0.9 else 1.0
    pose[0] += float(rng.normal(0, scale))
    pose[1] += float(rng.normal(0, scale))
    pose[2] += float(rng.normal(0, 0.2))


@pytest.mark.parametrize("rolling", [False, True])
@pytest.mark.parametrize("seed", range(12))
def test_skipping_unchanged_cells_gives_the_same_costs(seed: int, rolling: bool,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """Long random sequences (moving robot, new scans or the last one re-applied, maps replaced, with
    and without a new size, reset_layers, clear_outside, marks by hand): every cost and obstacle the
    same as the reference's, which recomputes its whole region each update. And cells were skipped."""
    from nimblenav.nav import costmap as cmod

    inflated = {True: 0, False: 0}  # cells inflated by update(), by skip_unchanged
    updating: List[bool] = []
    real_inflate = cmod.inflate

    def counting_inflate(base: np.ndarray, *args: object, **kw: object) -> np.ndarray:
        if updating:
            inflated[updating[0]] += base.size
        return real_inflate(base, *args, **kw)

    monkeypatch.setattr(cmod, "inflate", counting_inflate)
    rng = np.random.default_rng(1000 + seed)
    twins = _Twins(rng, rolling)
    pose = [twins.maps[0].origin[0] + 0.6, twins.maps[0].origin[1] + 0.6, 0.0]
    observations: List[Observation] = []
    for step in range(100):
        _walk(rng, pose)
        if rng.random() < 0.5:  # else the last scan again, the same objects, as move_base re-applies it
            observations = [_random_scan(rng, pose) for _ in range(int(rng.integers(0, 3)))]
        what = twins.event(pose)
        for m in twins.maps:
            updating[:] = [m.skip_unchanged]
            m.observations = list(observations)
            m.update(tuple(pose))
        updating.clear()
        got, want = twins.maps
        assert np.array_equal(got.obstacles, want.obstacles), (step, what)
        assert np.array_equal(got.costs, want.costs), (step, what, np.argwhere(got.costs != want.costs)[:5])
    if twins.p.inflation_layer:
        assert inflated[True] < 0.8 * inflated[False], inflated  # the skipping did skip


@pytest.mark.parametrize("inflation_radius", [0.0, 0.3, 0.52])
def test_changes_beside_the_updated_region_are_caught_up_when_the_region_gets_there(inflation_radius: float) -> None:
    """A robot without a scan updates only around itself, going right and coming back; obstacle cells
    marked by hand beside it, just outside that region, change costs the region leaves alone (costs
    computed on the way there among them) until it gets there: then every cost must be the
    reference's, those farther away than the padding around the region reaches included."""
    rng = np.random.default_rng(5)
    p = CostmapParams(name="global_costmap", width=6.0, height=1.5, resolution=0.05, inflation_radius=inflation_radius,
                      cost_scaling_factor=3.0, robot_radius=0.1)
    got, want = Costmap(p), Costmap(p, skip_unchanged=False)
    for step, col in enumerate(list(range(10, 100)) + list(range(100, 10, -1))):
        row, beside = int(rng.integers(0, 30)), col + int(rng.choice([-1, 1])) * int(rng.integers(8, 30))
        for m in (got, want):
            if step % 5 == 0 and 0 <= beside < m.width:
                m.obstacles[row, beside] = LETHAL_OBSTACLE
            m.update((col * 0.05, 0.75, 0.0))
        assert np.array_equal(got.costs, want.costs), step
