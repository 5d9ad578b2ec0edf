"""The plan's files: the robots file the fleet reads, the mission the dispatcher accepts, goal limits."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from nimblenav.demo.plan import RobotPlan, goal_timeouts, mission_document, mission_timeout, robots_document
from nimblenav.demo.prepare import dump_yaml
from nimblenav.fleet import Robot, parse_robots
from nimblenav.fleet.placement import check_poses
from nimblenav.fleet.robot import Pose2D
from nimblenav.mission import grid_check, parse_mission


def test_robots_document_is_what_the_fleet_reads(built):
    doc = robots_document(built["plans"])
    robots = parse_robots(yaml.safe_load(yaml.safe_dump(doc)), "robots.yaml")
    assert [r.name for r in robots] == ["turtle_0", "turtle_1"]
    check_poses(built["occ"], robots)  # raises if a start is off the map or not free
    start = built["plans"][0].start
    assert (robots[0].x, robots[0].y, robots[0].yaw) == pytest.approx((start.x, start.y, start.yaw), abs=1e-3)


def test_mission_document_is_what_the_dispatcher_accepts(built, tmp_path):
    occ, plans = built["occ"], built["plans"]
    doc = mission_document(plans, goal_timeouts(plans, 77.0))
    path = dump_yaml(str(tmp_path / "mission.yaml"), doc, "# header")
    with open(path, encoding="utf-8") as handle:
        text = handle.read()
    assert text.startswith("# header\n")
    mission = parse_mission(yaml.safe_load(text), None, grid_check(occ.data, occ.resolution, occ.origin))
    assert mission.agents == ("turtle_0", "turtle_1") and mission.goal_timeout_s == 77.0
    assert all(mission.timeout_for(g) == 77.0 for g in mission.goals)
    own = [g for g in mission.goals if g.agent == "turtle_1"]
    np.testing.assert_allclose([(g.x, g.y) for g in own], [(g.x, g.y) for g in plans[1].goals], atol=1e-3)
    assert [g.order for g in own] == [0, 1]


def test_goal_limits_grow_with_distance(demo_plans):
    plans = demo_plans
    limits = goal_timeouts(plans)
    assert set(limits) == {"turtle_0_g0", "turtle_0_g1", "turtle_1_g0"}
    # The arena-sized mission: every goal is under 2 m from every pose, so each gets the 60 s floor.
    assert set(limits.values()) == {60.0}
    # A large map: each limit is from the farthest pose (g1 is 1 m from g0 but 21 m from the start).
    far = [RobotPlan(Robot("turtle_0", Pose2D(0.0, 0.0)), (Pose2D(22.0, 0.0), Pose2D(21.0, 0.0)))]
    far_limits = goal_timeouts(far)
    assert far_limits == pytest.approx({"turtle_0_g0": 30 + 3 * 100, "turtle_0_g1": 30 + 3 * 21 / 0.22}, abs=0.1)
    assert mission_timeout(far, far_limits) == pytest.approx(60 + 2 * sum(far_limits.values()), abs=0.1)
    assert mission_timeout(plans, limits) == pytest.approx(60 + 2 * 120.0, abs=0.1)  # turtle_0: 2 goals
    assert mission_timeout(plans, limits, fixed=99.0) == 99.0
    assert set(goal_timeouts(plans, 45.0).values()) == {45.0}
