"""Demo poses are reachable, have clearance, are spread out and far from their starts."""
from __future__ import annotations

import numpy as np
import pytest

from nimblenav.demo.plan import NoRoomError, clearance_m, leg_headings, plan_demo, reachable_region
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


def test_headings_follow_the_route_not_the_straight_line():
    # A U: from the left arm's bottom to the right arm's bottom the route goes up, across, down,
    # while the straight line points right, through the wall between the arms.
    region = np.zeros((40, 30), bool)
    region[2:38, 3:6] = True  # left arm, 3 cells wide (rows are +y, cols +x)
    region[2:38, 23:26] = True  # right arm
    region[35:38, 3:26] = True  # the bend, at the top
    depart, arrive = leg_headings(region, np.array([4.0, 4.0]), np.array([4.0, 24.0]), 0.05, lookahead_m=0.3)
    assert abs(depart - np.pi / 2) < 0.3  # leaves going up (+y)
    assert abs(arrive + np.pi / 2) < 0.3  # arrives going down (-y)
    # a route shorter than the look-ahead falls back to the straight line
    assert leg_headings(region, np.array([4.0, 4.0]), np.array([4.0, 5.0]), 0.05) == (0.0, 0.0)


def test_start_faces_its_first_leg():
    occ = corridor_map()
    region = reachable_region(occ, 0.255)
    for plan in plan_demo(occ, 2, 1, seed=0):
        start = np.array(occ.world_to_cell(plan.start.x, plan.start.y), float)
        goal = np.array(occ.world_to_cell(plan.goals[0].x, plan.goals[0].y), float)
        assert plan.start.yaw == pytest.approx(leg_headings(region, start, goal, occ.resolution)[0])
