"""move_base's state machine: every result state with its real text, recoveries in order, patience."""
from __future__ import annotations

from typing import List, Optional, Tuple

import pytest

from nimblenav.nav import executive as ex
from nimblenav.nav.params import MoveBaseParams


class FakeBackend(ex.Backend):
    def __init__(self) -> None:
        self.t = 0.0
        self.plan_ok = True
        self.control_ok = True
        self.reached_after: Optional[float] = None
        self.moving = True
        self.pose = (0.0, 0.0, 0.0)
        self.recoveries: List[Tuple[float, str]] = []
        self.cmds: List[Tuple[float, float]] = []
        self.accept_plan = True

    def now(self) -> float:
        return self.t

    def robot_pose(self):
        return self.pose

    def make_plan(self):
        return [1] if self.plan_ok else None

    def set_plan(self, plan) -> bool:
        return self.accept_plan

    def goal_reached(self) -> bool:
        return self.reached_after is not None and self.t >= self.reached_after

    def compute_velocity(self):
        return (0.2, 0.0) if self.control_ok else None

    def publish_velocity(self, vx: float, vth: float) -> None:
        self.cmds.append((vx, vth))
        if self.moving and vx:
            self.pose = (self.pose[0] + vx * 0.1, self.pose[1], 0.0)

    def run_recovery(self, index: int, name: str) -> None:
        self.recoveries.append((self.t, name))
        self.t += 1.0  # a recovery takes time


def run(params: MoveBaseParams, backend: FakeBackend, limit: float = 200.0):
    e = ex.Executive(params, backend, [r.name for r in params.recovery_behaviors])
    e.new_goal(backend.t)
    while backend.t < limit:
        out = e.cycle(backend.t)
        if out is not None:
            return out, backend.t
        backend.t += 1.0 / params.controller_frequency
    raise AssertionError("the goal never ended")


def defaults(**tree) -> MoveBaseParams:
    return MoveBaseParams.from_tree(tree)


def test_succeeds_with_goal_reached_text() -> None:
    b = FakeBackend()
    b.reached_after = 3.0
    (state, text), t = run(defaults(), b)
    assert (state, text) == ("SUCCEEDED", "Goal reached.")
    assert b.cmds[-1] == (0.0, 0.0)  # resetState stops the base


def test_no_plan_runs_every_default_recovery_then_aborts() -> None:
    b = FakeBackend()
    b.plan_ok = False
    p = defaults(planner_patience=2.0)
    (state, text), t = run(p, b)
    assert state == "ABORTED"
    assert text == "Failed to find a valid plan. Even after executing recovery behaviors."
    assert [n for _, n in b.recoveries] == ["conservative_reset", "rotate_recovery", "aggressive_reset",
                                            "rotate_recovery"]
    # patience before the first recovery and again after each one
    assert b.recoveries[0][0] == pytest.approx(2.0 + 0.05, abs=0.06)
    assert t == pytest.approx(5 * 2.0 + 4 * 1.0, abs=0.5)


def test_max_planning_retries_cuts_patience_short() -> None:
    b = FakeBackend()
    b.plan_ok = False
    clear = [{"name": "c", "type": "clear_costmap_recovery/ClearCostmapRecovery"}]
    (state, _), t = run(defaults(planner_patience=100.0, max_planning_retries=2, recovery_behaviors=clear), b)
    assert state == "ABORTED" and t < 5.0


def test_no_control_after_controller_patience() -> None:
    b = FakeBackend()
    b.control_ok = False
    (state, text), t = run(defaults(controller_patience=3.0, recovery_behaviors=[
        {"name": "reset", "type": "clear_costmap_recovery/ClearCostmapRecovery"}]), b)
    assert state == "ABORTED"
    assert text == "Failed to find a valid control. Even after executing recovery behaviors."
    assert [n for _, n in b.recoveries] == ["reset"]
    # move_base does not reset last_valid_control_ after a recovery: the next failure clears at once
    assert t == pytest.approx(3.0 + 1.0 + 0.2, abs=0.2)


def test_oscillation_aborts_with_its_text() -> None:
    b = FakeBackend()
    b.moving = False
    (state, text), t = run(defaults(oscillation_timeout=2.0, oscillation_distance=0.5,
                                    recovery_behaviors=[{"name": "r", "type": "rotate_recovery/RotateRecovery"}]), b)
    assert state == "ABORTED" and text == "Robot is oscillating. Even after executing recovery behaviors."
    assert len(b.recoveries) == 1


def test_moving_robot_never_trips_oscillation() -> None:
    b = FakeBackend()
    b.reached_after = 30.0
    (state, _), _ = run(defaults(oscillation_timeout=2.0, oscillation_distance=0.2), b)
    assert state == "SUCCEEDED" and not b.recoveries


def test_refused_plan_aborts_at_once() -> None:
    b = FakeBackend()
    b.accept_plan = False
    (state, text), t = run(defaults(), b)
    assert (state, text) == ("ABORTED", "Failed to pass global plan to the controller.") and t < 0.2


def test_recovery_disabled_aborts_after_patience_only() -> None:
    b = FakeBackend()
    b.plan_ok = False
    (state, text), t = run(defaults(planner_patience=1.0, recovery_behavior_enabled=False), b)
    assert state == "ABORTED" and not b.recoveries and t == pytest.approx(1.1, abs=0.2)


def test_stale_sensors_keep_the_goal_active_with_zero_velocity() -> None:
    b = FakeBackend()
    b.costmap_current = lambda: False  # type: ignore[method-assign]
    e = ex.Executive(defaults(), b, [])
    e.new_goal(0.0)
    for i in range(100):
        assert e.cycle(i * 0.05) is None
    assert set(b.cmds) == {(0.0, 0.0)}


class CountingBackend(FakeBackend):
    """Counts the plans asked for."""

    def __init__(self) -> None:
        super().__init__()
        self.plans = 0

    def make_plan(self):
        self.plans += 1
        return super().make_plan()


def test_a_new_map_is_planned_on_at_the_next_cycle() -> None:
    # issue 17: with planner_frequency 1 Hz the plan is next due a second later; a new map
    # moves that replanning to the very next cycle.
    b = CountingBackend()
    e = ex.Executive(defaults(planner_frequency=1.0), b, [])
    e.new_goal(0.0)
    e.cycle(0.0)
    assert e.state == ex.CONTROLLING and b.plans == 1
    e.cycle(0.1)
    assert b.plans == 1  # not due yet
    e.map_changed()
    e.cycle(0.2)
    assert b.plans == 2


def test_a_goal_the_new_map_blocks_aborts_with_the_usual_failure() -> None:
    # After the map change no plan comes and the controller cannot follow the old one either
    # (the obstacle is real): the usual patience, recoveries, then "Failed to find a valid plan".
    b = CountingBackend()
    b.reached_after = None
    e = ex.Executive(defaults(planner_frequency=5.0), b, [r.name for r in defaults().recovery_behaviors])
    e.new_goal(0.0)
    assert e.cycle(0.0) is None and e.state == ex.CONTROLLING
    b.plan_ok = b.control_ok = False
    e.map_changed()
    out = None
    while out is None and b.t < 200.0:
        b.t += 0.1
        out = e.cycle(b.t)
    assert out == ("ABORTED", ex.TEXT_NO_PLAN)
    assert [name for _, name in b.recoveries] == [r.name for r in defaults().recovery_behaviors]
