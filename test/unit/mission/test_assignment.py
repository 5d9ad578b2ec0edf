"""Hungarian assignment and the mission scheduler, driven by a fake clock and fake agents."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from nimblenav.mission import (
    AgentStatus,
    CancelGoal,
    GoalState,
    MissionScheduler,
    Outcome,
    SchedulerConfig,
    SendGoal,
    hungarian_assign,
    parse_mission,
)

STARTS = {"r0": (0.0, 0.0), "r1": (10.0, 0.0), "r2": (0.0, 10.0)}


def brute_force(cost: np.ndarray) -> float:
    a, g = cost.shape
    best = np.inf
    if a <= g:
        for cols in itertools.permutations(range(g), a):
            best = min(best, sum(cost[i, c] for i, c in enumerate(cols)))
    else:
        for rows in itertools.permutations(range(a), g):
            best = min(best, sum(cost[r, j] for j, r in enumerate(rows)))
    return best


@pytest.mark.parametrize("shape", [(3, 3), (2, 5), (5, 2), (4, 4)])
def test_hungarian_matches_brute_force(shape):
    rng = np.random.default_rng(sum(shape))
    for _ in range(5):
        cost = rng.uniform(0.1, 20.0, size=shape)
        pairs = hungarian_assign([f"a{i}" for i in range(shape[0])], [f"g{j}" for j in range(shape[1])], cost)
        assert len(pairs) == min(shape)
        assert len({p[0] for p in pairs}) == len(pairs) == len({p[1] for p in pairs})
        assert sum(p[2] for p in pairs) == pytest.approx(brute_force(cost))


def test_hungarian_never_makes_forbidden_pairs_but_as_many_allowed_as_possible():
    cost = np.array([[1.0, np.inf], [2.0, np.inf]])
    assert hungarian_assign(["a", "b"], ["g0", "g1"], cost) == [("a", "g0", 1.0)]
    # b can only do g0, so a must take g1 although a -> g0 is the single cheapest pair.
    cost = np.array([[1.0, 50.0], [3.0, np.inf]])
    assert sorted(hungarian_assign(["a", "b"], ["g0", "g1"], cost)) == [("a", "g1", 50.0), ("b", "g0", 3.0)]
    assert hungarian_assign(["a"], ["g"], np.array([[np.inf]])) == []
    with pytest.raises(ValueError, match="shaped"):
        hungarian_assign(["a"], ["g"], np.zeros((2, 1)))


def make(mission_dict, fakes, agents=("r0", "r1", "r2"), behaviour=None, blocked=(), config=None):
    clock = fakes.FakeClock()
    world = fakes.FakeAgents(clock, {a: STARTS[a] for a in agents}, behaviour=behaviour, blocked=blocked)
    mission = parse_mission(mission_dict, list(agents))
    sched = MissionScheduler(mission, cost_fn=world.cost, estimate_fn=world.estimate, clock=clock,
                             config=config)
    return sched, world, clock


def test_per_agent_waypoints_are_visited_in_order(fakes):
    mission = {"waypoints": {"r0": [{"id": "a", "x": 1, "y": 0}, {"id": "b", "x": 2, "y": 0}],
                             "r1": [{"id": "c", "x": 10, "y": 3}]}}
    sched, world, clock = make(mission, fakes, agents=("r0", "r1"))
    fakes.run(sched, world, clock)
    assert sched.succeeded
    assert [g for a, g in world.sent if a == "r0"] == ["a", "b"]
    assert world.sent.count(("r1", "c")) == 1
    summary = sched.summary()
    rec = {g.goal: g for g in summary.goals}
    assert rec["b"].agent == "r0" and rec["b"].result == "SUCCEEDED" and rec["b"].attempts == 1
    assert rec["c"].planned_path_m == pytest.approx(3.0)
    assert rec["c"].traveled_m == pytest.approx(3.0, abs=0.3)  # measured from the first feedback
    assert rec["c"].time_s == pytest.approx(3.0, abs=0.3)


def test_pool_is_shared_each_goal_once_and_first_assignment_is_optimal(fakes):
    pool = [{"id": f"g{i}", "x": x, "y": y} for i, (x, y) in
            enumerate([(9, 1), (1, 9), (1, 1), (11, 2), (2, 12), (3, 3)])]
    sched, world, clock = make({"pool": pool}, fakes)
    first = sched.step()
    assert {(c.agent, c.goal.goal_id) for c in first} == {("r0", "g2"), ("r1", "g0"), ("r2", "g1")}
    world.handle(first)
    fakes.run(sched, world, clock)
    assert sched.succeeded
    assert sorted(g for _, g in world.sent) == sorted(p["id"] for p in pool)  # each goal once
    assert {a for a, _ in world.sent} == {"r0", "r1", "r2"}


def test_abort_is_retried_on_the_same_agent_then_another_agent_takes_it(fakes):
    def behaviour(agent, goal, n):
        return "abort" if (agent == "r0" and goal.goal_id == "hard") else "succeed"

    mission = {"max_attempts": 2, "waypoints": {"r0": [{"id": "hard", "x": 1, "y": 1}]},
               "pool": [{"id": "easy", "x": 10, "y": 1}]}
    sched, world, clock = make(mission, fakes, agents=("r0", "r1"), behaviour=behaviour)
    fakes.run(sched, world, clock)
    assert sched.succeeded
    hard = sched.trackers["hard"]
    assert [a.agent for a in hard.attempts] == ["r0", "r0", "r1"]
    assert [a.outcome for a in hard.attempts] == [Outcome.ABORTED, Outcome.ABORTED, Outcome.SUCCEEDED]
    events = [e["event"] for e in sched.drain_events()]
    assert "reassigned" in events and events[-1] == "mission_done"


def test_goal_aborted_everywhere_fails_with_reason_and_the_rest_completes(fakes):
    pool = [{"id": "wall", "x": 5, "y": 5}] + [{"id": f"g{i}", "x": i, "y": 1} for i in range(4)]
    mission = {"max_attempts": 1, "max_agents_per_goal": 1, "pool": pool}
    sched, world, clock = make(mission, fakes, behaviour=lambda a, g, n: "abort" if g.goal_id == "wall"
                               else "succeed", blocked=("wall",))
    fakes.run(sched, world, clock)
    assert sched.done and not sched.succeeded
    rec = {g.goal: g for g in sched.summary().goals}
    assert rec["wall"].result == "ABORTED" and "valid plan" in rec["wall"].text
    assert rec["wall"].attempts == 1
    assert all(rec[f"g{i}"].result == "SUCCEEDED" for i in range(4))
    # The unplannable goal is taken only when no plannable one is left for that agent.
    wall_send = world.sent.index(next(s for s in world.sent if s[1] == "wall"))
    assert wall_send >= 3


def test_goal_one_agent_cannot_plan_waits_for_an_agent_that_can(fakes):
    # r0 cannot plan "behind" (e.g. its side of a closed door); r1 is busy on a long goal first.
    mission = {"waypoints": {"r1": [{"id": "long", "x": 10, "y": 12}]},
               "pool": [{"id": "behind", "x": 1, "y": 1}, {"id": "near", "x": 0, "y": 2}]}
    sched, world, clock = make(mission, fakes, agents=("r0", "r1"), blocked=(("r0", "behind"),))
    fakes.run(sched, world, clock)
    assert sched.succeeded
    assert [a.agent for a in sched.trackers["behind"].attempts] == ["r1"]
    assert sched.trackers["near"].attempts[0].agent == "r0"


def test_timeout_cancels_and_retries(fakes):
    def behaviour(agent, goal, n):
        return "hang" if n == 1 else "succeed"  # the endless-ACTIVE case, then a good try

    mission = {"goal_timeout_s": 5.0, "max_attempts": 2, "waypoints": {"r0": [{"id": "a", "x": 1, "y": 0}]}}
    sched, world, clock = make(mission, fakes, agents=("r0",), behaviour=behaviour)
    fakes.run(sched, world, clock)
    assert sched.succeeded
    attempts = sched.trackers["a"].attempts
    assert [a.outcome for a in attempts] == [Outcome.TIMEOUT, Outcome.SUCCEEDED]
    assert attempts[0].end - attempts[0].start == pytest.approx(5.0, abs=0.3)
    assert world.cancelled == [("r0", "a")]


def test_cancel_wait_frees_an_agent_whose_move_base_never_acknowledges(fakes):
    mission = {"goal_timeout_s": 2.0, "max_attempts": 1,
               "waypoints": {"r0": [{"id": "a", "x": 1, "y": 0}, {"id": "b", "x": 2, "y": 0}]}}
    clock = fakes.FakeClock()
    sched = MissionScheduler(parse_mission(mission, ["r0"]), clock=clock,
                             config=SchedulerConfig(cancel_wait_s=3.0))
    (send,) = sched.step()
    clock.t += 2.5
    (cancel,) = sched.step()
    assert isinstance(cancel, CancelGoal) and cancel.goal_id == "a"
    assert sched.agents["r0"].status is AgentStatus.CANCELLING
    clock.t += 1.0
    assert sched.step() == []
    clock.t += 2.5
    (send_b,) = sched.step()
    assert isinstance(send_b, SendGoal) and send_b.goal.goal_id == "b"
    assert not sched.on_result("r0", send.token, Outcome.PREEMPTED)  # late, stale: ignored


def test_agent_lost_mid_goal_is_dropped_and_its_goals_reassigned(fakes):
    mission = {"waypoints": {"r0": [{"id": "a0", "x": 0, "y": 8}, {"id": "a1", "x": 0, "y": 9}],
                             "r1": [{"id": "b0", "x": 10, "y": 2}]}}
    sched, world, clock = make(mission, fakes, agents=("r0", "r1"))
    killed = []

    def kill(elapsed):
        if elapsed >= 2.0 and not killed:
            killed.append(True)
            world.kill(sched, "r0")

    fakes.run(sched, world, clock, on_tick=kill)
    assert sched.succeeded
    summary = sched.summary()
    assert summary.dropped_agents == ("r0",)
    rec = {g.goal: g for g in summary.goals}
    assert rec["a0"].agent == "r1" and rec["a1"].agent == "r1"
    assert sched.trackers["a0"].attempts[0].outcome is Outcome.AGENT_LOST


def test_lost_agent_without_reassignment_fails_its_waypoints(fakes):
    mission = {"reassign_waypoints": False,
               "waypoints": {"r0": [{"id": "a0", "x": 0, "y": 8}], "r1": [{"id": "b0", "x": 10, "y": 2}]}}
    sched, world, clock = make(mission, fakes, agents=("r0", "r1"))
    world.handle(sched.step())
    world.kill(sched, "r0")
    fakes.run(sched, world, clock)
    rec = {g.goal: g for g in sched.summary().goals}
    assert rec["a0"].state == "FAILED" and rec["a0"].result == "AGENT_LOST"
    assert rec["b0"].result == "SUCCEEDED"


def test_all_agents_lost_ends_the_mission_failed(fakes):
    sched, world, clock = make({"pool": [{"x": 3, "y": 3}, {"x": 4, "y": 4}]}, fakes, agents=("r0",))
    world.handle(sched.step())
    world.kill(sched, "r0")
    sched.step()
    assert sched.done and not sched.succeeded
    assert all(t.state is GoalState.FAILED for t in sched.trackers.values())


def test_external_preempt_holds_the_agent_until_released_then_retries(fakes):
    sched, world, clock = make({"waypoints": {"r0": [{"id": "a", "x": 2, "y": 0}]}}, fakes, agents=("r0",),
                               behaviour=lambda a, g, n: "preempt" if n == 1 else "succeed")
    for _ in range(4):  # the preempt arrives after 0.5 s
        world.handle(sched.step())
        clock.t += 0.25
        world.tick(sched)
    assert sched.agents["r0"].status is AgentStatus.HELD
    for _ in range(8):  # held: nothing is sent while someone else drives the robot
        assert sched.step() == []
        clock.t += 0.25
    sched.on_agent_free("r0")
    fakes.run(sched, world, clock)
    assert sched.succeeded
    attempts = sched.trackers["a"].attempts
    assert [a.outcome for a in attempts] == [Outcome.PREEMPTED, Outcome.SUCCEEDED]
    assert attempts[1].start - attempts[0].end >= 2.0
    kinds = [e["event"] for e in sched.drain_events()]
    assert kinds.index("agent_held") < kinds.index("agent_free")


def test_pool_goal_preempted_on_one_agent_goes_to_another(fakes):
    sched, world, clock = make({"pool": [{"id": "p", "x": 1, "y": 0}]}, fakes, agents=("r0", "r1"),
                               behaviour=lambda a, g, n: "preempt" if a == "r0" else "succeed")
    fakes.run(sched, world, clock)  # r0 stays HELD (never released), r1 takes the goal
    assert sched.succeeded
    assert [a.agent for a in sched.trackers["p"].attempts] == ["r0", "r1"]


def test_stop_cancels_every_active_goal(fakes):
    sched, world, clock = make({"pool": [{"x": 30, "y": 3}, {"x": 40, "y": 4}]}, fakes, agents=("r0", "r1"))
    world.handle(sched.step())
    cancels = sched.stop("shutdown")
    assert sorted(c.agent for c in cancels) == ["r0", "r1"]
    assert sched.done and not sched.succeeded and sched.summary().stopped_reason == "shutdown"
    assert all(t.final_outcome is Outcome.CANCELLED for t in sched.trackers.values())
    assert sched.step() == []


def test_mission_timeout_stops_the_mission(fakes):
    sched, world, clock = make({"pool": [{"x": 300, "y": 3}]}, fakes, agents=("r0",),
                               config=SchedulerConfig(mission_timeout_s=20.0))
    fakes.run(sched, world, clock)
    assert sched.done and not sched.succeeded and "mission timeout" in sched.stopped_reason
    assert world.cancelled


def test_plan_candidates_limit_planner_calls_and_costs_are_cached(fakes):
    pool = [{"id": f"g{i}", "x": float(i), "y": 0.5} for i in range(12)]
    sched, world, clock = make({"pool": pool}, fakes, agents=("r0", "r1"),
                               config=SchedulerConfig(plan_candidates=3))
    world.handle(sched.step())
    assert len(world.cost_calls) <= 2 * 3
    fakes.run(sched, world, clock)
    assert sched.succeeded
    assert len(world.cost_calls) == len(set(world.cost_calls)) or sched.plan_calls == len(world.cost_calls)
    assert sched.plan_calls < 12 * 2 * 6


def test_stale_results_and_feedback_are_ignored(fakes):
    sched, world, clock = make({"waypoints": {"r0": [{"id": "a", "x": 2, "y": 0}]}}, fakes, agents=("r0",))
    (send,) = sched.step()
    assert not sched.on_result("r0", send.token + 1, Outcome.SUCCEEDED)
    assert not sched.on_result("nobody", send.token, Outcome.SUCCEEDED)
    sched.on_feedback("r0", send.token + 1, 50.0, 50.0)
    assert sched.trackers["a"].state is GoalState.ACTIVE
    assert sched.on_result("r0", send.token, Outcome.SUCCEEDED, "Goal reached.")
    sched.step()
    assert sched.succeeded


def test_progress_snapshot_counts_states(fakes):
    sched, world, clock = make({"pool": [{"x": 3, "y": 3}, {"x": 4, "y": 4}, {"x": 5, "y": 5}]}, fakes,
                               agents=("r0", "r1"))
    sched.step()
    snap = sched.progress()
    assert snap["goals"] == {"PENDING": 1, "ACTIVE": 2, "SUCCEEDED": 0, "FAILED": 0}
    assert snap["agents"]["r0"]["status"] == "BUSY"


def test_batch_planning_is_used_and_gives_the_same_assignment(fakes):
    pool = [{"id": f"g{i}", "x": x, "y": y} for i, (x, y) in
            enumerate([(9, 1), (1, 9), (1, 1), (11, 2), (2, 12), (3, 3)])]
    batches = []

    def batch(pairs):
        batches.append(len(pairs))
        return {(a, g.goal_id): world.cost(a, g) for a, g in pairs}

    sched, world, clock = make({"pool": pool}, fakes)
    sched.batch_cost_fn = batch
    first = sched.step()
    assert batches == [18]  # 3 agents x 6 goals in one call
    assert {(c.agent, c.goal.goal_id) for c in first} == {("r0", "g2"), ("r1", "g0"), ("r2", "g1")}
    world.handle(first)
    fakes.run(sched, world, clock)
    assert sched.succeeded and sched.plan_calls == len(world.cost_calls)


def test_few_candidates_still_assign_every_idle_agent(fakes):
    # Every goal is nearest to r0, yet with plan_candidates=1 all three agents get a goal.
    pool = [{"id": f"g{i}", "x": 0.5 * i, "y": 0.2} for i in range(5)]
    sched, world, clock = make({"pool": pool}, fakes, config=SchedulerConfig(plan_candidates=1))
    first = sched.step()
    assert sorted(c.agent for c in first) == ["r0", "r1", "r2"]
    assert len(world.cost_calls) <= 3 * 3
