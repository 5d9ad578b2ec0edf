"""Issue 18: the controller's compiled kernels and its numpy path drive the same robot the same way.

A Burger drives the 0.8 m serpentine (the maze of test_controller_corridors) under each path, the
local costmap fed every wall cell within 3 m and the plan renewed by navfn every fifth cycle; every
cycle's command, chosen trajectory and outcome must be *exactly* equal (the kernels repeat the
numpy path's float operations in its order and take its trigonometry, so no tolerance is needed).
With ``NIMBLENAV_NUMBA=0`` the kernels are compiled here with numba itself; without numba the
compiled case is skipped.
"""
from __future__ import annotations

import math
from typing import Any, List, Tuple

import numpy as np
import pytest

from nimblenav.nav import controller, distance_field, footprint, rollout_cost
from nimblenav.nav.controller import TrajectoryPlanner
from nimblenav.nav.costmap import Costmap, Observation
from nimblenav.nav.params import CostmapParams
from nimblenav.nav.planner import NavfnPlanner

from .test_controller_corridors import burger_params

BURGER = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]
RES = 0.05


def use_path(monkeypatch: pytest.MonkeyPatch, path: str) -> None:
    """Run the controller's kernels (``path`` "compiled") or its numpy path ("numpy") in this test."""
    on = path == "compiled"
    if on and not hasattr(rollout_cost._rollout_terms_kernel, "py_func"):  # turned off: compiled here
        numba = pytest.importorskip("numba")
        # every kernel replaced before the first call: a kernel is compiled against the kernels it
        # calls on its first call (the names imported into another module replaced there too)
        for module, names in ((footprint, ("pose_outline_cost", "_outline_cost_kernel")),
                              (distance_field, ("heap_sift_up", "heap_pop", "_neighbour", "_dijkstra4_kernel",
                                                "_framed_weights", "_queue_if_cheaper", "_dial4_search",
                                                "_dial4_kernel")),
                              (rollout_cost, ("_pose_cost", "_rollout_terms_kernel", "_probe", "_arc_layout",
                                              "_arc_paths", "_walk", "_cost_of", "_cheapest_next", "_trimmed_poses",
                                              "arc_positions")),
                              (controller, ("_prune_index", "_plan_field_inputs", "_transform_kernel",
                                            "_sample_rates"))):
            for name in names:
                if hasattr(module, name):
                    monkeypatch.setattr(module, name, numba.njit(getattr(module, name)))
        monkeypatch.setattr(rollout_cost, "pose_outline_cost", footprint.pose_outline_cost)
        monkeypatch.setattr(controller, "arc_positions", rollout_cost.arc_positions)
    for module in (controller, footprint, distance_field):
        monkeypatch.setattr(module, "enabled", lambda: on)


def maze(corridor: float) -> np.ndarray:
    """test_controller_corridors' serpentine: an outer box and 0.1 m walls from alternate sides."""
    gap = int(round(corridor / RES))
    h, w = 4 * (gap + 2) + 1, int(round(2.4 / RES))
    occ = np.zeros((h, w), np.int8)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = 100
    for i in range(3):
        row = (i + 1) * (gap + 2) - 1
        if i % 2 == 0:
            occ[row:row + 2, gap + 1:] = 100
        else:
            occ[row:row + 2, :w - gap - 1] = 100
    return occ




def drive(cycles: int, corridor: float = 0.8) -> List[Tuple[Any, ...]]:
    """Every cycle's (ok, vx, vth, trajectory bytes, goal_reached, reason) of a serpentine drive."""
    occ = maze(corridor)
    h, w = occ.shape
    g = Costmap(CostmapParams(name="global_costmap", static_layer=True, footprint=BURGER, inflation_radius=1.0,
                              cost_scaling_factor=3.0))
    g.set_static_map(occ.ravel(), w, h, RES, (0.0, 0.0))
    local = Costmap(CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0,
                                  footprint=BURGER, inflation_radius=1.0, cost_scaling_factor=3.0))
    tp = TrajectoryPlanner(burger_params())
    walls = np.argwhere(occ == 100)[:, ::-1] * RES + RES / 2
    pose = [2.4 - 0.4, (corridor + RES) / 2, math.pi]
    goal = (2.4 - 0.4, (h - 1) * RES - corridor / 2, 0.0)
    vel = (0.0, 0.0)
    out: List[Tuple[Any, ...]] = []
    for k in range(cycles):
        if k % 5 == 0:
            plan = NavfnPlanner().make_plan(g, tuple(pose), goal)
            assert plan.ok, plan.reason
            tp.set_plan(plan.poses)
        hits = walls[np.hypot(walls[:, 0] - pose[0], walls[:, 1] - pose[1]) < 3.0]
        local.add_observation(Observation((pose[0], pose[1]), hits, 0.0, obstacle_range=3.0, raytrace_range=3.5))
        local.update(tuple(pose))
        res = tp.compute(local, tuple(pose), vel)
        out.append((res.ok, res.vx, res.vth, res.trajectory.tobytes(), res.goal_reached, res.reason))
        if res.goal_reached:
            break
        vel = (res.vx, res.vth) if res.ok else (0.0, 0.0)
        pose[2] += vel[1] * 0.05
        pose[0] += vel[0] * math.cos(pose[2]) * 0.1
        pose[1] += vel[0] * math.sin(pose[2]) * 0.1
        pose[2] += vel[1] * 0.05
    return out


def test_both_paths_drive_the_serpentine_identically(monkeypatch: pytest.MonkeyPatch) -> None:
    """400 cycles (about half the maze, two U-turns): every command and trajectory bit for bit."""
    use_path(monkeypatch, "numpy")
    want = drive(400)
    use_path(monkeypatch, "compiled")
    got = drive(400)
    assert len(got) == len(want)
    for k, (a, b) in enumerate(zip(got, want)):
        assert a == b, f"cycle {k}: compiled {a[:3]} != numpy {b[:3]}"
    assert sum(1 for c in want if c[0] and c[1] > 0) > 100  # it did drive


def planner_state(tp: TrajectoryPlanner) -> Tuple[Any, ...]:
    """What a cycle may change in the planner."""
    return (tp.global_plan.tobytes(), tp.goal_reached, tp.xy_latch, tp.rotating_to_goal, tp.escaping,
            tp.escape_origin, tp.stuck_left, tp.stuck_right, tp.rotating_left, tp.rotating_right, tp.prev_xy)


def cluttered_costmap(rng: np.random.Generator, robot: Tuple[float, float, float]) -> Costmap:
    """A 3 x 3 m local costmap around ``robot``: random wall segments and posts, inflated, maybe some unknown."""
    cm = Costmap(CostmapParams(name="local_costmap", rolling_window=True, width=3.0, height=3.0, footprint=BURGER,
                               inflation_radius=1.0, cost_scaling_factor=3.0))
    pts = []
    for _ in range(int(rng.integers(1, 6))):
        a = np.array(robot[:2]) + rng.uniform(-1.4, 1.4, 2)
        b = a + rng.uniform(-0.8, 0.8, 2)
        pts.append(a + np.linspace(0.0, 1.0, 30)[:, None] * (b - a))
    pts.append(np.array(robot[:2]) + rng.uniform(-1.4, 1.4, (int(rng.integers(0, 8)), 2)))
    hits = np.vstack(pts)
    # keep the robot's own cell free (a start inside a wall is legal nowhere)
    hits = hits[np.hypot(hits[:, 0] - robot[0], hits[:, 1] - robot[1]) > float(rng.uniform(0.05, 0.4))]
    cm.add_observation(Observation(robot[:2], hits, 0.0, obstacle_range=3.0, raytrace_range=3.5))
    cm.update(robot)
    if rng.random() < 0.2:
        cm.costs[rng.random(cm.costs.shape) < 0.01] = 255
    return cm


def random_plan(rng: np.random.Generator, robot: Tuple[float, float, float]) -> np.ndarray:
    """A wandering plan from near the robot, 0.025 m steps, sometimes leaving the window or looping back."""
    n = int(rng.integers(20, 160))
    heading = robot[2] + rng.uniform(-2.0, 2.0) + np.cumsum(rng.normal(0.0, 0.15, n))
    xy = np.array(robot[:2]) + rng.normal(0.0, 0.1, 2) + np.cumsum(0.025 * np.column_stack((np.cos(heading),
                                                                                            np.sin(heading))), axis=0)
    return np.column_stack((xy, heading))


def from_frame(tf: Tuple[float, float, float], poses: np.ndarray) -> np.ndarray:
    """(N, 3) costmap-frame poses in the frame that ``tf`` (plan frame -> costmap frame) maps from."""
    c, s = math.cos(tf[2]), math.sin(tf[2])
    dx, dy = poses[:, 0] - tf[0], poses[:, 1] - tf[1]
    return np.column_stack((c * dx + s * dy, -s * dx + c * dy, poses[:, 2] - tf[2]))


@pytest.mark.parametrize("seed", range(3))
def test_transform_poses_equals_the_numpy_path(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The same poses bit for bit: random transforms, an empty and a one-pose array, a strided view."""
    rng = np.random.default_rng(600 + seed)
    for _ in range(20):
        tf = (float(rng.uniform(-50, 50)), float(rng.uniform(-50, 50)), float(rng.uniform(-7, 7)))
        poses = rng.uniform(-20, 20, (int(rng.integers(0, 300)), 3))
        for arg in (poses, poses[:1], poses[::2], poses[:0], list(map(tuple, poses[:3]))):
            out = []
            for path in ("numpy", "compiled"):
                use_path(monkeypatch, path)
                got = controller.transform_poses(tf, arg)
                out.append((got.shape, got.dtype, got.tobytes()))
            assert out[0] == out[1]


@pytest.mark.parametrize("seed", range(6))
def test_both_paths_choose_the_same_in_random_cycles(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Random clutter, plans (in the costmap's frame or another), velocities and planner states
    (escaping, rotation guards): every cycle's outcome and the planner's state after it are the
    same on both paths (forward picks, dead-end look-aheads, rotations, the escape and its refusals)."""
    rng = np.random.default_rng(300 + seed)
    reasons = set()
    for _ in range(40):
        robot = (float(rng.uniform(-1.0, 1.0)), float(rng.uniform(-1.0, 1.0)), float(rng.uniform(-3.2, 3.2)))
        cm = cluttered_costmap(rng, robot)
        plan = random_plan(rng, robot)
        to_local = (0.0, 0.0, 0.0)
        if rng.random() < 0.5:  # the plan in another frame (move_base's map, the costmap in odom)
            to_local = (float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)), float(rng.uniform(-3.2, 3.2)))
            plan = from_frame(to_local, plan)
        vel = (float(rng.uniform(0.0, 0.22)), float(rng.uniform(-2.0, 2.0))) if rng.random() < 0.8 else (0.0, 0.0)
        flags = rng.random(6) < 0.3
        out = []
        for path in ("numpy", "compiled"):
            use_path(monkeypatch, path)
            tp = TrajectoryPlanner(burger_params())
            tp.set_plan(plan)
            tp.escaping, tp.stuck_left, tp.stuck_right, tp.rotating_left, tp.rotating_right = map(bool, flags[:5])
            tp.escape_origin = (robot[0] + 0.05, robot[1], robot[2]) if tp.escaping else None
            tp.prev_xy = (robot[0] + 0.01 * flags[5], robot[1])
            results = []
            for _ in range(2):  # a second cycle from the first one's state
                res = tp.compute(cm, robot, vel, to_local)
                results.append((res.ok, res.vx, res.vth, res.trajectory.tobytes(), res.goal_reached, res.reason,
                                res.local_plan.tobytes(), planner_state(tp)))
            out.append(results)
        assert out[0] == out[1]
        reasons |= {(r[0], r[1] > 0, r[1] < 0, r[5]) for r in out[0]}
    assert len(reasons) >= 3  # several kinds of outcome: forward, in place, backwards or refused


@pytest.mark.parametrize("seed", range(3))
def test_plan_field_inputs_equal_the_numpy_path(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """``_plan_fields``' step costs and seeds (plan cells, local goal) are the same arrays on both
    paths: with and without a side band, a plan partly or wholly off the window, or wholly in the band."""
    rng = np.random.default_rng(400 + seed)
    seen: List[Tuple[np.ndarray, ...]] = []

    def capture(weights: np.ndarray, *seeds: np.ndarray) -> List[np.ndarray]:
        seen.append((weights.copy(),) + tuple(np.asarray(s).copy() for s in seeds))
        return [np.zeros(weights.shape) for _ in seeds]

    monkeypatch.setattr(TrajectoryPlanner, "_distance_fields", staticmethod(capture))
    for case in range(30):
        robot = (float(rng.uniform(-1.0, 1.0)), float(rng.uniform(-1.0, 1.0)), 0.0)
        cm = cluttered_costmap(rng, robot)
        if case % 5 == 0:
            cm.params.inflation_layer = False  # no side band (the threshold is cached per footprint and flag)
        plan = random_plan(rng, robot)
        if case % 7 == 0:
            plan[:, :2] += 5.0  # off the window
        if case % 6 == 0:
            band = np.argwhere((cm.costs > 200) & (cm.costs < 253))
            if len(band):
                cells = band[rng.integers(0, len(band), 5)]
                plan = np.column_stack(((cells[:, 1] + 0.5) * cm.resolution + cm.origin[0],
                                        (cells[:, 0] + 0.5) * cm.resolution + cm.origin[1], np.zeros(5)))
        results = []
        for path in ("numpy", "compiled"):
            use_path(monkeypatch, path)
            seen.clear()
            fields = TrajectoryPlanner(burger_params())._plan_fields(cm, plan)
            results.append((fields is None, [tuple(a.tobytes() + str(a.dtype).encode() + str(a.shape).encode()
                                                   for a in call) for call in seen]))
        assert results[0] == results[1], case


@pytest.mark.parametrize("seed", range(3))
def test_prune_equals_the_numpy_path(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The same cut of the plan: near and far robots, plans that loop back, equal distances."""
    rng = np.random.default_rng(500 + seed)
    for case in range(60):
        plan = random_plan(rng, (0.0, 0.0, float(rng.uniform(-3.2, 3.2))))
        if case % 4 == 0:
            plan = np.vstack((plan, plan[::-1]))  # back along itself: equal distances, a second run
        robot = (float(rng.uniform(-2.0, 2.0)), float(rng.uniform(-2.0, 2.0)), 0.0)
        if case % 3 == 0:
            robot = (float(plan[-1, 0]) * 0.5, float(plan[-1, 1]) * 0.5, 0.0)
        cut = []
        for path in ("numpy", "compiled"):
            use_path(monkeypatch, path)
            tp = TrajectoryPlanner(burger_params())
            tp.set_plan(plan)
            tp._prune(robot)
            cut.append(tp.global_plan.tobytes())
        assert cut[0] == cut[1], case


@pytest.mark.parametrize("min_in_place", [0.6, 0.0, -0.0, 3.0])
def test_samples_equal_the_numpy_path(min_in_place: float, monkeypatch: pytest.MonkeyPatch) -> None:
    """The cycle's forward and in-place samples (rates sampled and driven, their step) are the same
    arrays on both paths, escaping or not, in windows across zero and at the limits; the speed
    window's kept ``np.linspace`` is ``np.linspace``'s."""
    rng = np.random.default_rng(700)
    params = burger_params()
    params.min_in_place_vel_theta = min_in_place
    for case in range(60):
        vx, vth = float(rng.choice([0.0, 0.05, 0.22, rng.uniform(-0.1, 0.3)])), float(rng.uniform(-3.0, 3.0))
        if case % 4 == 0:
            vth = float(rng.choice([0.0, -0.0, 0.32, -0.32]))  # a window with 0 or -0 among the rates
        dist_goal = float(rng.choice([0.01, 0.1, 5.0]))
        out = []
        for path in ("numpy", "compiled"):
            use_path(monkeypatch, path)
            tp = TrajectoryPlanner(params)
            tp.escaping = case % 3 == 0
            vx_s, vth_s, min_vth, max_vth = tp._velocity_window(vx, vth, dist_goal)
            assert vx_s.tobytes() == np.linspace(vx_s[0], vx_s[-1], len(vx_s)).tobytes()
            forward, rot, rot_lim, dvth, _ = tp._samples(vx_s, vth_s, min_vth, max_vth)
            arrays = ([] if forward is None else list(forward)) + [rot, rot_lim]
            out.append((forward is None, dvth, [(a.dtype, a.shape, a.tobytes()) for a in arrays]))
        assert out[0] == out[1], case
