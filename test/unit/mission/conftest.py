"""A fake clock and fake agents that carry out the scheduler's commands, for the unit tests."""
from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Callable, Dict, List, Optional, Tuple

import pytest

from nimblenav.mission import CancelGoal, MissionScheduler, Outcome, SendGoal
from nimblenav.mission.model import GoalSpec


class FakeClock:
    """A clock the test advances by hand."""

    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


class FakeAgents:
    """Agents that drive straight to their goal at ``speed`` m/s unless ``behaviour`` says otherwise.

    ``behaviour(agent, goal, attempt_on_agent)`` returns "succeed", "abort" (after 1 s, with a
    move_base-like text), "hang" (ACTIVE for ever) or "preempt" (someone else's goal supersedes it).
    """

    def __init__(self, clock: FakeClock, starts: Dict[str, Tuple[float, float]], speed: float = 1.0,
                 behaviour: Optional[Callable[[str, GoalSpec, int], str]] = None,
                 blocked: Tuple = ()) -> None:
        self.clock = clock
        self.pos = dict(starts)
        self.speed = speed
        self.behaviour = behaviour or (lambda agent, goal, n: "succeed")
        self.blocked = set(blocked)
        self.active: Dict[str, Tuple[GoalSpec, int, Optional[float], str]] = {}
        self.sent: List[Tuple[str, str]] = []
        self.cancelled: List[Tuple[str, str]] = []
        self.cost_calls: List[Tuple[str, str]] = []
        self.dead: set = set()

    def cost(self, agent: str, goal: GoalSpec) -> Optional[float]:
        self.cost_calls.append((agent, goal.goal_id))
        if goal.goal_id in self.blocked or (agent, goal.goal_id) in self.blocked:
            return None
        x, y = self.pos[agent]
        return math.hypot(goal.x - x, goal.y - y)

    def estimate(self, agent: str, goal: GoalSpec) -> float:
        x, y = self.pos[agent]
        return math.hypot(goal.x - x, goal.y - y)

    def handle(self, commands) -> None:
        for cmd in commands:
            if isinstance(cmd, SendGoal):
                assert cmd.agent not in self.dead, "a goal was sent to a dead agent"
                n = sum(1 for a, g in self.sent if a == cmd.agent and g == cmd.goal.goal_id) + 1
                self.sent.append((cmd.agent, cmd.goal.goal_id))
                mode = self.behaviour(cmd.agent, cmd.goal, n)
                dist = self.estimate(cmd.agent, cmd.goal)
                end = {"succeed": self.clock.t + dist / self.speed, "abort": self.clock.t + 1.0,
                       "preempt": self.clock.t + 0.5}.get(mode)
                self.active[cmd.agent] = (cmd.goal, cmd.token, end, mode)
            elif isinstance(cmd, CancelGoal):
                self.cancelled.append((cmd.agent, cmd.goal_id))
                if cmd.agent in self.active:
                    goal, token, _, _ = self.active[cmd.agent]
                    self.active[cmd.agent] = (goal, token, self.clock.t, "cancelled")

    def tick(self, sched: MissionScheduler) -> None:
        for agent, (goal, token, end, mode) in list(self.active.items()):
            if mode == "hang" or end is None:
                continue
            if mode == "succeed":  # feedback: where it is now on its straight line
                x, y = self.pos[agent]
                dist = math.hypot(goal.x - x, goal.y - y)
                left = max(0.0, end - self.clock.t) * self.speed
                f = 1.0 - (left / dist if dist > 0 else 0.0)
                sched.on_feedback(agent, token, x + f * (goal.x - x), y + f * (goal.y - y))
            if self.clock.t < end:
                continue
            del self.active[agent]
            if mode == "succeed":
                self.pos[agent] = (goal.x, goal.y)
                sched.on_feedback(agent, token, goal.x, goal.y)
                sched.on_result(agent, token, Outcome.SUCCEEDED, "Goal reached.")
            elif mode == "abort":
                sched.on_result(agent, token, Outcome.ABORTED,
                                "Failed to find a valid plan. Even after executing recovery behaviors.")
            elif mode == "preempt":
                sched.on_result(agent, token, Outcome.PREEMPTED,
                                "This goal was canceled because another goal was received")
            elif mode == "cancelled":
                sched.on_result(agent, token, Outcome.PREEMPTED, "")

    def kill(self, sched: MissionScheduler, agent: str) -> None:
        self.dead.add(agent)
        self.active.pop(agent, None)
        sched.on_agent_lost(agent, "move_base server went away")


def run(sched: MissionScheduler, agents: FakeAgents, clock: FakeClock, dt: float = 0.25,
        max_s: float = 2000.0, on_tick: Optional[Callable[[float], None]] = None) -> None:
    """Step the scheduler and the fake agents until the mission is done (or ``max_s`` passes)."""
    start = clock.t
    while not sched.done:
        agents.handle(sched.step())
        clock.t += dt
        agents.tick(sched)
        if on_tick is not None:
            on_tick(clock.t - start)
        assert clock.t - start < max_s, f"mission did not end: {sched.progress()}"


@pytest.fixture
def fakes() -> SimpleNamespace:
    """The fake clock, fake agents and run loop (conftest modules cannot be imported by tests)."""
    return SimpleNamespace(FakeClock=FakeClock, FakeAgents=FakeAgents, run=run)
