"""Per-goal state machine: attempts on agents, their outcomes and the retry policy.

A goal is PENDING until an agent takes it (ACTIVE), and ends SUCCEEDED or FAILED. Each try is
an :class:`Attempt` with its agent, times, outcome and move_base's status text. After a failed
try the goal is retried on the same agent up to ``max_attempts`` times, then that agent is left
out and the goal may go to another one (at most ``max_agents_per_goal`` agents, 0 = any); when no
live agent may take it, it fails with its last outcome. Times come from the caller's clock, so a
fake clock drives the tests.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Iterable, List, Optional, Set

from nimblenav.mission.model import GoalSpec
from nimblenav.mission.summary import AttemptRecord, GoalRecord


class GoalState(str, Enum):
    """Where a goal stands in the mission."""

    PENDING = "PENDING"
    ACTIVE = "ACTIVE"
    SUCCEEDED = "SUCCEEDED"
    FAILED = "FAILED"


class Outcome(str, Enum):
    """How one attempt ended: actionlib's terminal states plus the dispatcher's own."""

    SUCCEEDED = "SUCCEEDED"
    ABORTED = "ABORTED"
    PREEMPTED = "PREEMPTED"
    REJECTED = "REJECTED"
    RECALLED = "RECALLED"
    LOST = "LOST"
    TIMEOUT = "TIMEOUT"          # the dispatcher's own deadline passed (move_base may stay ACTIVE)
    AGENT_LOST = "AGENT_LOST"    # the agent's move_base disappeared
    CANCELLED = "CANCELLED"      # the mission was stopped
    NO_AGENT = "NO_AGENT"        # never tried: no live agent could take it
    MAP_CHANGED = "MAP_CHANGED"  # a new map put it in an obstacle or off the map


# actionlib_msgs/GoalStatus values -> outcome; PENDING/ACTIVE/... are not terminal.
_STATUS_OUTCOME = {2: Outcome.PREEMPTED, 3: Outcome.SUCCEEDED, 4: Outcome.ABORTED, 5: Outcome.REJECTED,
                   8: Outcome.RECALLED, 9: Outcome.LOST}

#: Outcomes that are the agent's fault, not the goal's: they do not count as a try of the goal.
AGENT_FAULTS = frozenset({Outcome.AGENT_LOST})


def outcome_from_status(status: int) -> Outcome:
    """The outcome for a terminal actionlib GoalStatus value (ValueError for a non-terminal one)."""
    try:
        return _STATUS_OUTCOME[int(status)]
    except KeyError:
        raise ValueError(f"GoalStatus {status!r} is not a terminal state "
                         f"(expected one of {sorted(_STATUS_OUTCOME)})") from None


@dataclass
class Attempt:
    """One try of a goal on one agent."""

    number: int
    agent: str
    start: float
    planned_m: Optional[float] = None
    end: Optional[float] = None
    outcome: Optional[Outcome] = None
    text: str = ""
    traveled_m: float = 0.0
    last_xy: Optional[tuple] = None

    def record(self) -> AttemptRecord:
        """This attempt's record in the mission summary."""
        return AttemptRecord(number=self.number, agent=self.agent, start=self.start, end=self.end,
                             outcome=self.outcome.value if self.outcome else None, text=self.text,
                             planned_m=_round(self.planned_m), traveled_m=_round(self.traveled_m))


def _round(value: Optional[float]) -> Optional[float]:
    return None if value is None or not math.isfinite(value) else round(float(value), 3)


@dataclass
class GoalTracker:
    """The state, attempts and retry bookkeeping of one goal."""

    spec: GoalSpec
    timeout_s: float
    max_attempts: int = 2
    max_agents: int = 0
    pinned: Optional[str] = None
    state: GoalState = GoalState.PENDING
    attempts: List[Attempt] = field(default_factory=list)
    excluded: Set[str] = field(default_factory=set)
    retry_agent: Optional[str] = None
    final_text: str = ""
    final_outcome: Optional[Outcome] = None
    finished_at: Optional[float] = None
    #: Attempts made in an earlier run of the mission (read from its state file on resume).
    earlier_attempts: int = 0
    #: Reached in an earlier run: taken from the state file, never sent in this one.
    resumed: bool = False
    resumed_agent: Optional[str] = None

    def __post_init__(self) -> None:
        if self.pinned is None:
            self.pinned = self.spec.agent

    @property
    def goal_id(self) -> str:
        return self.spec.goal_id

    @property
    def current(self) -> Optional[Attempt]:
        """The attempt in progress, if the goal is ACTIVE."""
        return self.attempts[-1] if self.state is GoalState.ACTIVE else None

    @property
    def terminal(self) -> bool:
        return self.state in (GoalState.SUCCEEDED, GoalState.FAILED)

    def tries_on(self, agent: str) -> int:
        """Attempts on ``agent`` that count against the goal (agent faults do not)."""
        return sum(1 for a in self.attempts if a.agent == agent and a.outcome not in AGENT_FAULTS)

    def agents_tried(self) -> Set[str]:
        return {a.agent for a in self.attempts if a.outcome not in AGENT_FAULTS}

    def eligible(self, agent: str) -> bool:
        """May ``agent`` take this goal now (ignoring whether the agent is alive or idle)?"""
        if self.terminal or self.state is GoalState.ACTIVE or agent in self.excluded:
            return False
        if self.pinned is not None and self.pinned != agent:
            return False
        if self.tries_on(agent) >= self.max_attempts:
            return False
        tried = self.agents_tried()
        return not (self.max_agents > 0 and agent not in tried and len(tried) >= self.max_agents)

    def start(self, agent: str, now: float, planned_m: Optional[float] = None) -> Attempt:
        """Record that ``agent`` was sent this goal; returns the new attempt (its number is the token)."""
        if not self.eligible(agent):
            raise ValueError(f"goal {self.goal_id!r} may not be started on {agent!r} "
                             f"(state {self.state.value}, tries {self.tries_on(agent)})")
        attempt = Attempt(number=len(self.attempts) + 1, agent=agent, start=now, planned_m=planned_m)
        self.attempts.append(attempt)
        self.state = GoalState.ACTIVE
        self.retry_agent = None
        return attempt

    def feedback(self, x: float, y: float) -> None:
        """Add the distance from the last feedback pose to the attempt's travelled length."""
        attempt = self.current
        if attempt is None or not (math.isfinite(x) and math.isfinite(y)):
            return
        if attempt.last_xy is not None:
            attempt.traveled_m += math.hypot(x - attempt.last_xy[0], y - attempt.last_xy[1])
        attempt.last_xy = (x, y)

    def deadline(self) -> Optional[float]:
        """When the attempt in progress times out (None if there is none)."""
        attempt = self.current
        return None if attempt is None else attempt.start + self.timeout_s

    def finish(self, outcome: Outcome, text: str, now: float, live_agents: Iterable[str],
               reassign_pinned: bool = True) -> GoalState:
        """End the attempt in progress and apply the retry policy; returns the new state.

        On success the goal is done. Otherwise the same agent retries while it has tries left;
        then that agent is left out, a pinned waypoint is released to the others when
        ``reassign_pinned``, and the goal fails if no live agent may take it.
        """
        attempt = self.current
        if attempt is None:
            raise ValueError(f"goal {self.goal_id!r} has no attempt in progress")
        attempt.end, attempt.outcome, attempt.text = now, outcome, text
        self.final_outcome, self.final_text = outcome, text
        if outcome is Outcome.SUCCEEDED:
            self.state, self.finished_at = GoalState.SUCCEEDED, now
            return self.state
        self.state = GoalState.PENDING
        agent = attempt.agent
        if outcome in AGENT_FAULTS:
            self.excluded.add(agent)
        elif self.tries_on(agent) < self.max_attempts:
            self.retry_agent = agent
        else:
            self.excluded.add(agent)
        if self.pinned is not None and self.pinned in self.excluded:
            if reassign_pinned:
                self.pinned = None
            else:
                self.fail(now)
                return self.state
        self.settle(now, live_agents)
        return self.state

    def settle(self, now: float, live_agents: Iterable[str]) -> bool:
        """Fail a pending goal that no live agent may take any more; True if it failed now."""
        if self.state is not GoalState.PENDING:
            return False
        if any(self.eligible(a) for a in live_agents):
            return False
        self.fail(now)
        return True

    def fail(self, now: float, outcome: Optional[Outcome] = None, text: str = "") -> None:
        """Mark the goal FAILED, keeping the last attempt's outcome unless one is given."""
        if outcome is not None:
            self.final_outcome, self.final_text = outcome, text
        elif self.final_outcome is None:
            self.final_outcome = Outcome.NO_AGENT
            self.final_text = "no live agent could take this goal"
        self.state, self.finished_at, self.retry_agent = GoalState.FAILED, now, None

    def mark_reached(self, now: float, agent: Optional[str], earlier_attempts: int) -> None:
        """Mark a goal SUCCEEDED in an earlier run of the mission (resume): it is not sent again."""
        if self.state is not GoalState.PENDING or self.attempts:
            raise ValueError(f"goal {self.goal_id!r} already ran in this mission: it cannot be resumed")
        self.state, self.finished_at, self.resumed = GoalState.SUCCEEDED, now, True
        self.earlier_attempts = max(0, int(earlier_attempts))
        self.final_outcome = Outcome.SUCCEEDED
        self.final_text = "reached in an earlier run (taken from the state file)"
        self.resumed_agent = agent

    def readmit(self, agent: str) -> bool:
        """Let ``agent`` take this goal again after it was lost and came back; True if it may.

        An agent is left out for good only when it used up its tries; one left out because its
        move_base disappeared (an agent fault, which is no try) is admitted again.
        """
        if agent in self.excluded and self.tries_on(agent) < self.max_attempts:
            self.excluded.discard(agent)
        return not self.terminal and agent not in self.excluded

    def cancel(self, now: float) -> Optional[Attempt]:
        """Stop the goal because the mission stops: the attempt in progress ends CANCELLED."""
        attempt = self.current
        if attempt is not None:
            attempt.end, attempt.outcome, attempt.text = now, Outcome.CANCELLED, "mission stopped"
        if not self.terminal:
            self.fail(now, Outcome.CANCELLED, "mission stopped")
        return attempt

    def record(self) -> GoalRecord:
        """The goal's line of the mission summary: agent, result, attempts, time, path length."""
        last = self.attempts[-1] if self.attempts else None
        agent = last.agent if last else self.resumed_agent
        first_start = self.attempts[0].start if self.attempts else None
        time_s = None
        if first_start is not None and self.finished_at is not None:
            time_s = round(self.finished_at - first_start, 3)
        result = (self.state.value if self.state is GoalState.SUCCEEDED
                  else (self.final_outcome.value if self.final_outcome else self.state.value))
        return GoalRecord(goal=self.goal_id, x=self.spec.x, y=self.spec.y, yaw=self.spec.yaw,
                          agent=agent, result=result, state=self.state.value,
                          attempts=len(self.attempts), time_s=time_s,
                          planned_path_m=_round(last.planned_m) if last else None,
                          traveled_m=_round(sum(a.traveled_m for a in self.attempts)),
                          text=self.final_text, history=tuple(a.record() for a in self.attempts),
                          resumed=self.resumed, earlier_attempts=self.earlier_attempts)
