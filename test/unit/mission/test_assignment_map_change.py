"""The scheduler on a new map (issue 17): goals the new map refuses fail with its reason, not hang."""
from __future__ import annotations

import numpy as np

from nimblenav.mission import GoalState, MissionScheduler, Outcome, grid_check, parse_mission

RES = 0.5


def free_map(width_m: float = 10.0, height_m: float = 4.0) -> np.ndarray:
    """An all-free OccupancyGrid-ordered grid with its origin at (-1, -2)."""
    return np.zeros((int(height_m / RES), int(width_m / RES)), np.int8)


def wall_at(grid: np.ndarray, x: float, y: float) -> np.ndarray:
    out = grid.copy()
    out[int((y + 2.0) / RES), int((x + 1.0) / RES)] = 100
    return out


def make(mission, fakes, behaviour=None):
    clock = fakes.FakeClock()
    world = fakes.FakeAgents(clock, {"r0": (0.0, 0.0), "r1": (0.0, 1.0)}, behaviour=behaviour)
    sched = MissionScheduler(parse_mission(mission, ["r0", "r1"]), cost_fn=world.cost,
                             estimate_fn=world.estimate, clock=clock)
    return sched, world, clock


def check_of(grid: np.ndarray):
    return grid_check(grid, RES, (-1.0, -2.0), refuse_occupied=True)


def test_a_waiting_goal_in_the_new_maps_obstacle_fails_at_once_with_the_maps_reason(fakes):
    mission = {"waypoints": {"r0": [{"id": "a", "x": 2, "y": 0}, {"id": "b", "x": 4, "y": 0},
                                    {"id": "c", "x": 6, "y": 0}]}}
    sched, world, clock = make(mission, fakes)
    changed = []

    def on_tick(t: float) -> None:
        if t >= 0.5 and not changed:  # while r0 drives to a
            changed.extend(sched.on_map_change(check_of(wall_at(free_map(), 4.0, 0.0)), "/map"))

    fakes.run(sched, world, clock, on_tick=on_tick)
    assert changed == ["b"]
    goals = {g.goal: g for g in sched.summary().goals}
    assert goals["a"].result == "SUCCEEDED" and goals["c"].result == "SUCCEEDED"
    b = goals["b"]
    assert (b.result, b.state, b.attempts) == ("MAP_CHANGED", "FAILED", 0)
    assert b.text.startswith("the new map (from /map, received at t=0.5 s of the mission) puts this goal out of reach")
    assert "(4, 0) lies in an obstacle" in b.text
    assert ("r0", "b") not in world.sent
    assert not sched.succeeded


def test_a_goal_off_the_new_smaller_map_fails_and_the_event_names_it(fakes):
    mission = {"pool": [{"id": "near", "x": 1, "y": 0}, {"id": "far", "x": 7, "y": 1},
                        {"id": "later", "x": 8, "y": 0}]}
    sched, world, _ = make(mission, fakes)
    world.handle(sched.step())  # two goals running on the two agents, "later" waiting
    failed = sched.on_map_change(check_of(free_map(width_m=6.0)), "/map")  # x -1..5 only
    assert failed == ["later"]
    events = [e for e in sched.drain_events() if e["event"] in ("map_changed", "goal_failed")]
    assert events[0]["event"] == "goal_failed" and "is off the map" in events[0]["text"]
    assert events[1]["event"] == "map_changed" and events[1]["goals_failed"] == ["later"]
    assert sorted(events[1]["running"]) == ["far", "near"]
    assert sched.trackers["far"].state is GoalState.ACTIVE  # running goals are move_base's to end


def test_a_running_goal_move_base_aborts_after_the_change_is_not_retried(fakes):
    # max_attempts 2 would retry an aborted goal; after the map change put it in an obstacle,
    # the abort ends it with the map's reason (move_base's text stays in the attempt).
    mission = {"max_attempts": 2, "waypoints": {"r0": [{"id": "a", "x": 3, "y": 0}]}}
    sched, world, clock = make(mission, fakes, behaviour=lambda agent, goal, n: "abort")
    world.handle(sched.step())
    assert sched.on_map_change(check_of(wall_at(free_map(), 3.0, 0.0)), "/map") == []
    fakes.run(sched, world, clock)
    a = {g.goal: g for g in sched.summary().goals}["a"]
    assert world.sent == [("r0", "a")]
    assert (a.result, a.attempts) == ("MAP_CHANGED", 1)
    assert "lies in an obstacle" in a.text
    assert a.history[0].outcome == Outcome.ABORTED.value
    assert a.history[0].text.startswith("Failed to find a valid plan")


def test_without_a_map_change_an_aborted_goal_is_retried_as_before(fakes):
    mission = {"max_attempts": 2, "waypoints": {"r0": [{"id": "a", "x": 3, "y": 0}]}}
    sched, world, clock = make(mission, fakes, behaviour=lambda agent, goal, n: "abort")
    fakes.run(sched, world, clock)
    assert world.sent.count(("r0", "a")) == 2
