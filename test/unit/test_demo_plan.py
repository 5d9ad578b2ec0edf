"""Demo poses are reachable, have clearance, are spread out and far from their starts."""
from __future__ import annotations

import numpy as np
import pytest

from nimblenav.demo_plan import NoRoomError, clearance_m, plan_demo, reachable_region
from nimblenav.mapping.map_files import OccupancyMap
from nimblenav.scenes import grids


def corridor_map() -> OccupancyMap:
    return OccupancyMap(grids.with_unknown_border(grids.corridor()), 0.05)


@pytest.mark.parametrize("n_robots,goals", [(1, 1), (2, 1), (3, 2)])
def test_poses_have_clearance_and_share_one_region(n_robots, goals):
    occ = corridor_map()
    plans = plan_demo(occ, n_robots, goals, seed=1)
    region = reachable_region(occ, 0.255)
    clear = clearance_m(occ)
    assert [p.name for p in plans] == [f"turtle_{i}" for i in range(n_robots)]
    for plan in plans:
        assert len(plan.goals) == goals
        for pose in (plan.start, *plan.goals):
            row, col = occ.world_to_cell(pose.x, pose.y)
            assert region[row, col] and clear[row, col] >= 0.255


def test_starts_are_apart_and_goals_far_from_starts():
    occ = corridor_map()
    plans = plan_demo(occ, 2, 1, seed=0)
    a, b = plans[0].start, plans[1].start
    assert np.hypot(a.x - b.x, a.y - b.y) > 2.0
    for plan in plans:
        g = plan.goals[0]
        assert np.hypot(g.x - plan.start.x, g.y - plan.start.y) > 2.0


def test_full_map_is_refused_clearly():
    occ = OccupancyMap(np.full((20, 20), 100, np.int8), 0.05)
    with pytest.raises(NoRoomError, match="no room"):
        plan_demo(occ, 2)
