"""The per-goal state machine and its retry policy."""
from __future__ import annotations

import pytest

from nimblenav.mission import GoalState, GoalTracker, Outcome, outcome_from_status
from nimblenav.mission.model import GoalSpec


@pytest.mark.parametrize(("status", "outcome"), [(2, Outcome.PREEMPTED), (3, Outcome.SUCCEEDED),
                                                 (4, Outcome.ABORTED), (5, Outcome.REJECTED),
                                                 (8, Outcome.RECALLED), (9, Outcome.LOST)])
def test_terminal_status_mapping(status, outcome):
    assert outcome_from_status(status) is outcome


@pytest.mark.parametrize("status", [0, 1, 6, 7, 42])
def test_non_terminal_status_is_refused(status):
    with pytest.raises(ValueError, match="not a terminal"):
        outcome_from_status(status)


def tracker(**kw) -> GoalTracker:
    return GoalTracker(spec=GoalSpec("g", 1.0, 2.0), timeout_s=10.0, **kw)


def test_retry_policy_same_agent_then_others_then_fail():
    t = tracker(max_attempts=2, max_agents=2)
    live = ["a", "b", "c"]
    t.start("a", 0.0)
    assert t.deadline() == 10.0
    assert t.finish(Outcome.ABORTED, "x", 1.0, live) is GoalState.PENDING and t.retry_agent == "a"
    t.start("a", 1.0)
    t.finish(Outcome.TIMEOUT, "t", 11.0, live)
    assert not t.eligible("a") and t.eligible("b") and t.retry_agent is None
    t.start("b", 11.0)
    t.finish(Outcome.ABORTED, "y", 12.0, live)
    t.start("b", 12.0)
    assert t.finish(Outcome.ABORTED, "z", 13.0, live) is GoalState.FAILED  # c is beyond max_agents
    rec = t.record()
    assert rec.result == "ABORTED" and rec.text == "z" and rec.attempts == 4 and rec.time_s == 13.0


def test_agent_lost_does_not_count_as_a_try():
    t = tracker(max_attempts=1)
    t.start("a", 0.0)
    t.finish(Outcome.AGENT_LOST, "gone", 1.0, ["b"])
    assert t.tries_on("a") == 0 and "a" in t.excluded and t.eligible("b")


def test_feedback_accumulates_travelled_distance_and_ignores_nan():
    t = tracker()
    t.start("a", 0.0)
    for x, y in [(0, 0), (3, 4), (float("nan"), 1), (3, 5)]:
        t.feedback(x, y)
    assert t.current.traveled_m == pytest.approx(6.0)
    t.finish(Outcome.SUCCEEDED, "Goal reached.", 4.0, ["a"])
    assert t.state is GoalState.SUCCEEDED and t.record().traveled_m == 6.0
    with pytest.raises(ValueError):
        t.start("a", 5.0)


def test_pinned_goal_is_released_or_failed():
    spec = GoalSpec("w", 0, 0, agent="a")
    t = GoalTracker(spec=spec, timeout_s=5.0, max_attempts=1)
    assert t.pinned == "a" and not t.eligible("b")
    t.start("a", 0.0)
    t.finish(Outcome.ABORTED, "no", 1.0, ["a", "b"], reassign_pinned=True)
    assert t.pinned is None and t.eligible("b")
    t2 = GoalTracker(spec=spec, timeout_s=5.0, max_attempts=1)
    t2.start("a", 0.0)
    assert t2.finish(Outcome.ABORTED, "no", 1.0, ["a", "b"], reassign_pinned=False) is GoalState.FAILED
