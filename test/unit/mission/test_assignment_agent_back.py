"""An agent whose move_base came back after it was dropped rejoins the mission (on_agent_back)."""
from __future__ import annotations

from nimblenav.mission import AgentStatus, GoalSpec, GoalState, GoalTracker, MissionScheduler, Outcome, parse_mission

STARTS = {"r0": (0.0, 0.0), "r1": (10.0, 0.0)}


def make(mission, fakes, behaviour=None):
    clock = fakes.FakeClock()
    world = fakes.FakeAgents(clock, dict(STARTS), behaviour=behaviour)
    sched = MissionScheduler(parse_mission(mission, ["r0", "r1"]), cost_fn=world.cost,
                             estimate_fn=world.estimate, clock=clock)
    return sched, world, clock


def back(world, sched, agent):
    world.dead.discard(agent)
    return sched.on_agent_back(agent)


def test_lost_agent_comes_back_and_takes_its_own_waypoints_again_in_order(fakes):
    mission = {"waypoints": {"r0": [{"id": "a0", "x": 0, "y": 8}, {"id": "a1", "x": 0, "y": 9},
                                    {"id": "a2", "x": 0, "y": 10}],
                             "r1": [{"id": "b0", "x": 10, "y": 30}]}}
    sched, world, clock = make(mission, fakes)
    marks = {}

    def script(elapsed):
        if elapsed >= 2.0 and "lost" not in marks:
            marks["lost"] = len(world.sent)
            world.kill(sched, "r0")
        elif elapsed >= 4.0 and "back" not in marks:
            marks["back"] = len(world.sent)
            assert back(world, sched, "r0")

    fakes.run(sched, world, clock, on_tick=script)
    assert sched.succeeded
    assert world.sent[marks["lost"]:marks["back"]] == []  # r1 is busy far away: nothing else was sent
    assert [g for a, g in world.sent[marks["back"]:] if a == "r0"] == ["a0", "a1", "a2"]
    assert [(a.agent, a.outcome) for a in sched.trackers["a0"].attempts] == [
        ("r0", Outcome.AGENT_LOST), ("r0", Outcome.SUCCEEDED)]
    summary = sched.summary()
    assert summary.dropped_agents == () and summary.agents["r0"].status == "IDLE"
    events = sched.drain_events()
    kinds = [e["event"] for e in events]
    assert kinds.index("agent_lost") < kinds.index("agent_back")
    assert next(e for e in events if e["event"] == "agent_back")["reclaimed"] == ["a0", "a1", "a2"]


def test_waypoints_another_agent_already_took_stay_with_it(fakes):
    mission = {"waypoints": {"r0": [{"id": "a0", "x": 0, "y": 8}, {"id": "a1", "x": 0, "y": 9}],
                             "r1": [{"id": "b0", "x": 10, "y": 1}]}}
    sched, world, clock = make(mission, fakes)
    world.handle(sched.step())
    world.kill(sched, "r0")
    for _ in range(12):  # r1 finishes b0 (1 m) and takes one of r0's released waypoints
        clock.t += 0.25
        world.tick(sched)
        world.handle(sched.step())
    taken = sched.agents["r1"].goal_id
    assert taken in ("a0", "a1")
    assert back(world, sched, "r0")
    fakes.run(sched, world, clock)
    assert sched.succeeded
    assert sched.trackers[taken].attempts[-1].agent == "r1"
    other = "a1" if taken == "a0" else "a0"
    assert sched.trackers[other].attempts[-1].agent == "r0"


def test_agent_dropped_at_start_joins_when_its_server_comes_up(fakes):
    sched, world, clock = make({"pool": [{"id": "p0", "x": 1, "y": 0}, {"id": "p1", "x": 10, "y": 1}]}, fakes)
    world.dead.add("r0")
    sched.on_agent_lost("r0", "no move_base action server at start")
    world.handle(sched.step())
    assert sched.agents["r1"].status is AgentStatus.BUSY and sched.agents["r0"].status is AgentStatus.DEAD
    assert back(world, sched, "r0")
    fakes.run(sched, world, clock)
    assert sched.succeeded
    assert {g.goal: g.agent for g in sched.summary().goals}["p0"] == "r0"


def test_back_is_ignored_for_a_live_agent_and_after_the_mission(fakes):
    sched, world, clock = make({"pool": [{"id": "p0", "x": 1, "y": 0}]}, fakes)
    world.handle(sched.step())
    assert not sched.on_agent_back("r0") and not sched.on_agent_back("nobody")
    assert "agent_back" not in [e["event"] for e in sched.drain_events()]
    fakes.run(sched, world, clock)
    world.kill(sched, "r1")
    assert not back(world, sched, "r1")


def test_readmit_reopens_a_goal_only_to_an_agent_that_did_not_use_up_its_tries():
    lost = GoalTracker(spec=GoalSpec("g", 1.0, 0.0), timeout_s=10.0, max_attempts=2)
    lost.start("r0", 0.0)
    lost.finish(Outcome.AGENT_LOST, "gone", 1.0, ["r1"])
    assert not lost.eligible("r0") and lost.readmit("r0") and lost.eligible("r0")
    tried = GoalTracker(spec=GoalSpec("g", 1.0, 0.0), timeout_s=10.0, max_attempts=2)
    for t in (0.0, 2.0):
        tried.start("r0", t)
        tried.finish(Outcome.ABORTED, "no plan", t + 1.0, ["r0", "r1"])
    assert tried.state is GoalState.PENDING and not tried.readmit("r0") and not tried.eligible("r0")
