"""nimblenav.nav.rollout_cost: the compiled rollout scoring equals the controller's numpy scoring (issue 18)."""
from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
import pytest

from nimblenav.nav import controller, footprint, rollout_cost
from nimblenav.nav.controller import TrajectoryPlanner, _body, _trimmed
from nimblenav.nav.costmap import Costmap
from nimblenav.nav.params import CostmapParams, TrajectoryPlannerParams

BURGER = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]


def compile_kernels(monkeypatch: pytest.MonkeyPatch) -> None:
    """The rollout kernels compiled (here with numba itself if ``NIMBLENAV_NUMBA=0``; skipped without numba)."""
    if hasattr(rollout_cost._rollout_terms_kernel, "py_func"):
        return
    numba = pytest.importorskip("numba")
    outline = numba.njit(footprint.pose_outline_cost)  # callees replaced before their callers' first call
    monkeypatch.setattr(footprint, "pose_outline_cost", outline)
    monkeypatch.setattr(rollout_cost, "pose_outline_cost", outline)
    for name in ("_pose_cost", "_rollout_terms_kernel", "_walk", "_cost_of", "_cheapest_next", "_probe",
                 "_arc_layout", "_arc_paths", "_trimmed_poses"):
        monkeypatch.setattr(rollout_cost, name, numba.njit(getattr(rollout_cost, name)))


def use_numpy_path(monkeypatch: pytest.MonkeyPatch, numpy_path: bool) -> None:
    """``_score`` through numpy, or the compiled kernels."""
    if not numpy_path:
        compile_kernels(monkeypatch)
    for module in (controller, footprint):
        monkeypatch.setattr(module, "enabled", lambda: not numpy_path)


@pytest.mark.parametrize("seed", range(3))
def test_compiled_scores_equal_the_numpy_scores(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Random costs and fields (some unreachable cells), many rollouts from random poses, with the
    padded footprint, the body and a circle: every cost (-1, -2 or the weighted sum) bit for bit."""
    rng = np.random.default_rng(seed)
    cm = Costmap(CostmapParams(name="local_costmap", width=3.0, height=3.0, footprint=BURGER,
                               inflation_layer=False, obstacle_layer=False))
    cm.costs[:] = rng.choice([0, 20, 90, 200, 252, 253, 254, 255], size=cm.costs.shape,
                             p=[0.7, 0.1, 0.08, 0.05, 0.03, 0.02, 0.01, 0.01]).astype(np.uint8)
    path_f = rng.uniform(0.0, 80.0, cm.costs.shape)
    goal_f = rng.uniform(0.0, 80.0, cm.costs.shape)
    path_f[rng.random(cm.costs.shape) < 0.02] = np.inf
    tp = TrajectoryPlanner(TrajectoryPlannerParams(sim_time=1.5, vx_samples=6, vtheta_samples=20))
    checked = 0
    for check_fp in (None, _body(cm), np.zeros((0, 2))):
        for _ in range(10):
            robot = (rng.uniform(0.3, 2.7), rng.uniform(0.3, 2.7), rng.uniform(-3.2, 3.2))
            vxs = np.repeat(np.linspace(-0.1, 0.5, 7), 21)
            vths = np.tile(np.linspace(-2.75, 2.75, 21), 7)
            trajs = tp._rollout(robot, vxs, vths)
            tp._check_fp, tp._grid = check_fp, None
            use_numpy_path(monkeypatch, True)
            want = tp._score(cm, trajs, path_f, goal_f)
            use_numpy_path(monkeypatch, False)
            got = tp._score(cm, trajs, path_f, goal_f)
            assert np.array_equal(got, want)
            checked += int((want >= 0).sum())
            assert set(np.unique(want[want < 0]).tolist()) <= {-1.0, -2.0}
    assert checked > 100


# ---------------------------------------------------------------------- Rollouts (the lazy compiled scoring)
def random_case(rng: np.random.Generator) -> Tuple[Costmap, np.ndarray, np.ndarray]:
    """A local costmap of random costs (lethal, inscribed and unknown cells among them) and random
    fields with some unreachable cells."""
    cm = Costmap(CostmapParams(name="local_costmap", width=3.0, height=3.0, footprint=BURGER,
                               inflation_layer=False, obstacle_layer=False))
    cm.costs[:] = rng.choice([0, 20, 90, 200, 252, 253, 254, 255], size=cm.costs.shape,
                             p=[0.75, 0.1, 0.06, 0.04, 0.02, 0.01, 0.01, 0.01]).astype(np.uint8)
    path_f = rng.integers(0, 80, cm.costs.shape).astype(float)
    goal_f = rng.uniform(0.0, 80.0, cm.costs.shape)
    path_f[rng.random(cm.costs.shape) < 0.01] = np.inf
    return cm, path_f, goal_f


def random_samples(rng: np.random.Generator) -> Tuple[np.ndarray, np.ndarray]:
    """The controller's forward grid and in-place rotations (their clamped rates repeat), then random
    samples: backwards, standing still, repeats of earlier ones, negative zeros."""
    vxs = np.repeat(np.linspace(0.05, 0.22, 6), 21)
    vths = np.tile(np.concatenate(([0.0], np.linspace(-0.5, 0.5, 20))), 6)
    rot = np.linspace(-0.3, 0.3, 20)
    rot_lim = np.where(rot > 0, np.maximum(rot, 0.6), np.minimum(rot, -0.6))
    extra_vx = rng.choice([-0.1, 0.0, -0.0, 0.05, 0.3], 12)
    extra_vth = rng.choice([0.0, -0.0, 1.0, -2.75, 0.6], 12)
    return (np.concatenate((vxs, np.zeros(20), extra_vx, vxs[:5])),
            np.concatenate((vths, rot_lim, extra_vth, vths[:5])))


def numpy_scores(monkeypatch: pytest.MonkeyPatch, tp: TrajectoryPlanner, cm: Costmap, robot, vxs, vths, path_f,
                 goal_f) -> Tuple[np.ndarray, np.ndarray]:
    """The numpy path's padded rollouts and their ``_score`` costs."""
    use_numpy_path(monkeypatch, True)
    trajs = tp._rollout(robot, vxs, vths)
    return trajs, tp._score(cm, trajs, path_f, goal_f)


def rollouts_of(monkeypatch: pytest.MonkeyPatch, tp: TrajectoryPlanner, cm: Costmap, robot, vxs, vths, path_f,
                goal_f) -> rollout_cost.Rollouts:
    use_numpy_path(monkeypatch, False)
    return tp._rollouts(cm, robot, vxs, vths, path_f, goal_f)


CHECK_FOOTPRINTS = (None, "body", "circle")


def check_footprint(cm: Costmap, which: Optional[str]) -> Optional[np.ndarray]:
    return None if which is None else (_body(cm) if which == "body" else np.zeros((0, 2)))


@pytest.mark.parametrize("seed", range(4))
def test_compiled_rollouts_equal_rollout_and_score(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every cost (-1, -2 or the weighted sum), every pose of every rollout not surely illegal, its
    trajectory and its end bit for bit as ``_rollout``, ``_score`` and ``_trimmed``; the status and
    lower bound consistent with the cost."""
    rng = np.random.default_rng(100 + seed)
    cm, path_f, goal_f = random_case(rng)
    meter = seed % 2 == 1
    tp = TrajectoryPlanner(TrajectoryPlannerParams(sim_time=1.5, vx_samples=6, vtheta_samples=20,
                                                   meter_scoring=meter, occdist_scale=0.01 * seed))
    checked = 0
    for which in CHECK_FOOTPRINTS:
        for _ in range(6):
            robot = (rng.uniform(0.3, 2.7), rng.uniform(0.3, 2.7), rng.uniform(-3.2, 3.2))
            vxs, vths = random_samples(rng)
            tp._check_fp, tp._grid = check_footprint(cm, which), None
            trajs, want = numpy_scores(monkeypatch, tp, cm, robot, vxs, vths, path_f, goal_f)
            ro = rollouts_of(monkeypatch, tp, cm, robot, vxs, vths, path_f, goal_f)
            got = ro.costs()
            assert got.dtype == want.dtype and np.array_equal(got, want)
            counts = np.maximum(1, (np.maximum(np.abs(vxs) * 1.5 / 0.025, np.abs(vths) * 1.5 / 0.025)
                                    + 0.5).astype(np.int64))
            for k in range(len(vxs)):
                assert ro.counts[k] == counts[k]
                if ro.status[k] == rollout_cost.ILLEGAL:
                    assert want[k] == -1.0
                    continue
                assert want[k] in (-1.0, -2.0) if ro.status[k] == rollout_cost.IMPOSSIBLE else want[k] != -2.0
                assert want[k] < 0 or ro.bound[k] <= want[k]
                poses = ro.poses(k)
                assert poses.tobytes() == trajs[k, :counts[k]].tobytes()
                assert ro.trajectory(k).tobytes() == _trimmed(trajs[k]).tobytes()
                assert ro.trajectory(k).shape == _trimmed(trajs[k]).shape
                assert ro.end(k) == tuple(trajs[k, -1].tolist())
            checked += int((want >= 0).sum())
    assert checked > 200


@pytest.mark.parametrize("seed", range(4))
def test_compiled_cheapest_is_the_stable_order_and_lazy(seed: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """``cheapest`` yields the legal rollouts of a range in ``argsort(costs[legal], kind="stable")``'s
    order, checking few rollouts' footprints to yield the first; ``may_cost_at_most`` never rules
    out a rollout that is legal and no dearer than the bound. A negative worst-cost weight (no
    lower bound from the centres) gives the same order."""
    rng = np.random.default_rng(200 + seed)
    cm, path_f, goal_f = random_case(rng)
    cm.costs[cm.costs == 255] = 0  # fewer illegal rollouts: longer orders
    occdist = (0.01, 0.0, 1.0, -0.5)[seed]
    tp = TrajectoryPlanner(TrajectoryPlannerParams(sim_time=1.5, occdist_scale=occdist))
    walked_first = []
    for which in CHECK_FOOTPRINTS:
        for _ in range(5):
            robot = (rng.uniform(0.3, 2.7), rng.uniform(0.3, 2.7), rng.uniform(-3.2, 3.2))
            vxs, vths = random_samples(rng)
            tp._check_fp, tp._grid = check_footprint(cm, which), None
            _, want = numpy_scores(monkeypatch, tp, cm, robot, vxs, vths, path_f, goal_f)
            for lo, hi in ((0, 126), (126, 146), (0, len(vxs)), (140, 160)):
                ro = rollouts_of(monkeypatch, tp, cm, robot, vxs, vths, path_f, goal_f)
                part = want[lo:hi]
                legal = np.nonzero(part >= 0)[0]
                order = (lo + legal[np.argsort(part[legal], kind="stable")]).tolist()
                got = ro.cheapest(lo, hi)
                first = next(got, None)
                walked_first.append(int(ro._walked.sum()))
                assert [first, *got] == (order or [None])
                for k in range(lo, hi):
                    best = float(rng.uniform(0.0, 100.0))
                    if 0 <= want[k] <= best:
                        assert ro.may_cost_at_most(k, best) and ro.may_cost_at_most(k, None)
                    assert ro.cost(k) == want[k]
    if occdist >= 0:
        assert np.median(walked_first) < 40  # of up to 160 rollouts: most are never checked
