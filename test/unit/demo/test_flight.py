"""The --uav demo's ground truth: the arena's true map, obstacle spots that keep goals reachable, parked robots."""
from __future__ import annotations

import numpy as np
import pytest

from nimblenav.demo.flight import DETOUR_MARGIN, FlightPlan, obstacle_spots, parked_in_the_way, true_map, with_obstacle
from nimblenav.demo.options import parse_options
from nimblenav.demo.plan import RobotPlan
from nimblenav.fleet import Robot
from nimblenav.fleet.placement import reachable_region
from nimblenav.fleet.robot import Pose2D
from nimblenav.mapping.map_files import FREE, OccupancyMap


def _hall() -> OccupancyMap:
    """A 4 m x 2 m hall, walled, with a 0.8 m wide corridor on top of it joined at one end."""
    data = np.full((80, 100), 100, np.int8)
    data[2:38, 2:98] = FREE     # the hall
    data[50:66, 2:98] = FREE    # the corridor
    data[38:50, 80:96] = FREE   # their one link
    return OccupancyMap(data, 0.05, (0.0, 0.0, 0.0))


def test_true_map_is_the_scene_floor_at_the_maps_resolution():
    free = np.zeros((200, 300), bool)
    free[50:150, 100:200] = True  # 1 m x 1 m at 1 cm/px, in the frame's middle
    occ = true_map(free, 0.01)
    assert occ.resolution == 0.05
    assert (occ.data == FREE).sum() == pytest.approx(400, abs=45)  # 20 x 20 cells
    rows, cols = np.nonzero(occ.data == FREE)
    x, y = occ.cell_to_world(int(rows.mean()), int(cols.mean()))
    assert abs(x) < 0.06 and abs(y) < 0.06  # the frame's centre is the map origin


def test_obstacle_spots_keep_every_goal_reachable_and_clear_of_robots():
    occ = _hall()
    plans = [RobotPlan(Robot("a", Pose2D(0.5, 1.0, 0.0)), (Pose2D(4.0, 1.0), Pose2D(0.5, 2.9)))]
    spots = obstacle_spots(occ, plans)
    assert spots
    for xy in spots:
        region = reachable_region(with_obstacle(occ, xy), 0.105 + DETOUR_MARGIN)
        assert all(region[occ.world_to_cell(x, y)] for x, y in ((0.5, 1.0), (4.0, 1.0), (0.5, 2.9)))
    plan = FlightPlan(8.5, tuple(spots))
    assert plan.spot_clear_of([spots[0]]) != spots[0]  # never dropped on a robot
    assert FlightPlan(8.5).spot_clear_of([]) is None


def test_a_goal_parked_on_another_robots_route_is_seen():
    occ = _hall()
    crossing = [RobotPlan(Robot("a", Pose2D(0.5, 1.0)), (Pose2D(0.5, 2.9),)),   # drives through the link
                RobotPlan(Robot("b", Pose2D(2.0, 0.5)), (Pose2D(4.4, 2.2),))]   # parks in the link
    assert parked_in_the_way(occ, crossing)
    apart = [RobotPlan(Robot("a", Pose2D(0.5, 1.0)), (Pose2D(1.5, 1.0),)),
             RobotPlan(Robot("b", Pose2D(0.5, 2.9)), (Pose2D(2.0, 2.9),))]
    assert not parked_in_the_way(occ, apart)


@pytest.mark.parametrize(("argv", "needle"), [
    (["--uav", "--image", __file__], "leave out --image"),
    (["--uav", "--scale", "mpp:0.01"], "leave out --scale"),
    (["--uav", "--sim", "stage"], "--sim lite"),
])
def test_uav_options_refuse_what_the_flight_decides(argv, needle, capsys):
    with pytest.raises(SystemExit):
        parse_options(argv)
    assert needle in capsys.readouterr().err
    assert parse_options(["--uav"]).uav
