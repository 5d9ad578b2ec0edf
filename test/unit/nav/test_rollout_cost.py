"""nimblenav.nav.rollout_cost: the compiled rollout scoring equals the controller's numpy scoring (issue 18)."""
from __future__ import annotations

import numpy as np
import pytest

from nimblenav.nav import controller, footprint, rollout_cost
from nimblenav.nav.controller import TrajectoryPlanner, _body
from nimblenav.nav.costmap import Costmap
from nimblenav.nav.params import CostmapParams, TrajectoryPlannerParams

BURGER = [(-0.105, -0.105), (-0.105, 0.105), (0.041, 0.105), (0.041, -0.105)]


def use_numpy_path(monkeypatch: pytest.MonkeyPatch, numpy_path: bool) -> None:
    """``_score`` through numpy, or the compiled kernel (compiled here if ``NIMBLENAV_NUMBA=0``)."""
    if not numpy_path and not hasattr(rollout_cost._rollout_terms_kernel, "py_func"):  # not compiled
        numba = pytest.importorskip("numba")
        outline = numba.njit(footprint.pose_outline_cost)  # the callee first
        monkeypatch.setattr(footprint, "pose_outline_cost", outline)
        monkeypatch.setattr(rollout_cost, "pose_outline_cost", outline)
        monkeypatch.setattr(rollout_cost, "_rollout_terms_kernel", numba.njit(rollout_cost._rollout_terms_kernel))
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
