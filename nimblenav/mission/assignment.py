"""Cooperative goal assignment and the mission scheduler that drives agents through a mission.

:func:`hungarian_assign` pairs idle agents with open goals at the least total cost (the planned
path length from each agent's ``make_plan``) with scipy's Hungarian solver. :class:`MissionScheduler`
is the dispatcher's ROS-free core: it owns the goal trackers and the agents' states, and on each
:meth:`~MissionScheduler.step` returns the commands to carry out (send a goal, cancel one). Results,
feedback, lost agents and agents that came back are fed back in through ``on_*`` calls. Pool goals are assigned only to
agents that are idle at that moment, so the assignment is redone each time agents finish: a goal
is never promised to a busy agent that may be slow or die. Time comes from an injected clock and
costs from an injected function, so unit tests run it with a fake clock and fake agents.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from enum import Enum
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
from scipy.optimize import linear_sum_assignment

from nimblenav.mission.model import GoalSpec, MapCheck, Mission
from nimblenav.mission.summary import AgentRecord, MissionSummary
from nimblenav.mission.tracker import GoalState, GoalTracker, Outcome

_LOG = logging.getLogger(__name__)

#: ``cost(agent, goal)``: the planned path length in metres, or None when no plan was found.
CostFn = Callable[[str, GoalSpec], Optional[float]]

#: ``batch(pairs)``: the costs of many (agent, goal) pairs at once, keyed (agent, goal_id); pairs
#: left out are planned one by one with the cost function. Lets a node plan agents in parallel.
BatchCostFn = Callable[[Sequence[Tuple[str, GoalSpec]]], Dict[Tuple[str, str], Optional[float]]]

#: Cost of a pair with no plan: such a goal waits while an agent that might plan it is busy, and is
#: taken only when nothing plannable is left; move_base then reports why it cannot be reached.
UNPLANNABLE_COST = 1.0e6
#: Added to the estimate of pairs not planned because they ranked below ``plan_candidates``.
UNRANKED_COST = 1.0e3


def hungarian_assign(agents: Sequence[str], goals: Sequence[str],
                     cost: np.ndarray) -> List[Tuple[str, str, float]]:
    """Pair agents with goals, at most one goal each, minimising the total cost.

    Args:
        agents: A agent names (the rows of ``cost``).
        goals: G goal ids (the columns).
        cost: (A, G) costs; ``inf`` (or NaN) marks a pair that may not be made.

    Returns:
        (agent, goal, cost) triples. As many pairs as possible are made (min(A, G) when nothing is
        forbidden), and among those the total cost is least.

    Examples:
        >>> hungarian_assign(["a", "b"], ["g0", "g1"], np.array([[1.0, 5.0], [2.0, 1.0]]))
        [('a', 'g0', 1.0), ('b', 'g1', 1.0)]
    """
    cost = np.asarray(cost, dtype=float)
    if cost.shape != (len(agents), len(goals)):
        raise ValueError(f"hungarian_assign: cost must be shaped ({len(agents)}, {len(goals)}), "
                         f"got {cost.shape}")
    allowed = np.isfinite(cost)
    if not allowed.any():
        return []
    # A forbidden pair costs more than every allowed pair together, so the solver makes as many
    # allowed pairs as it can before it minimises their cost; forbidden pairs are dropped after.
    forbidden = float(np.abs(cost[allowed]).sum()) * 2.0 + 1.0
    rows, cols = linear_sum_assignment(np.where(allowed, cost, forbidden))
    return [(agents[r], goals[c], float(cost[r, c])) for r, c in zip(rows, cols) if allowed[r, c]]


class AgentStatus(str, Enum):
    """An agent as the scheduler sees it."""

    IDLE = "IDLE"
    BUSY = "BUSY"
    CANCELLING = "CANCELLING"   # its goal was cancelled; waiting for move_base to let go
    HELD = "HELD"               # someone else's goal preempted ours: wait until move_base is idle
    DEAD = "DEAD"               # its move_base is gone; dropped until it comes back (on_agent_back)


@dataclass
class AgentInfo:
    """The scheduler's view of one agent."""

    name: str
    status: AgentStatus = AgentStatus.IDLE
    goal_id: Optional[str] = None
    token: Optional[int] = None
    since: float = 0.0
    epoch: int = 0          # bumped each time it is sent a goal: cached plan costs are stale then
    succeeded: int = 0
    reason: str = ""


@dataclass(frozen=True)
class SendGoal:
    """Send ``goal`` to ``agent``'s move_base; report its end with ``token``."""

    agent: str
    goal: GoalSpec
    token: int
    frame_id: str = "map"


@dataclass(frozen=True)
class CancelGoal:
    """Cancel the goal ``token`` that ``agent`` is running."""

    agent: str
    goal_id: str
    token: int
    reason: str = ""


Command = Union[SendGoal, CancelGoal]


@dataclass
class SchedulerConfig:
    """Knobs of the scheduler that are not part of the mission file."""

    #: Plan only this many nearest goals (by ``estimate_fn``) per idle agent, but never fewer than
    #: the number of idle agents; 0 plans every pair.
    plan_candidates: int = 0
    #: How long a cancelled goal may take to end before its agent is used again anyway.
    cancel_wait_s: float = 2.0
    #: Stop the whole mission after this long (0 = no limit).
    mission_timeout_s: float = 0.0


class MissionScheduler:
    """Drives a validated mission over agents; see the module docstring.

    Not thread-safe: the node calls it from one thread (or under one lock).
    """

    def __init__(self, mission: Mission, cost_fn: Optional[CostFn] = None,
                 estimate_fn: Optional[CostFn] = None, clock: Callable[[], float] = time.monotonic,
                 config: Optional[SchedulerConfig] = None, agents: Optional[Sequence[str]] = None,
                 batch_cost_fn: Optional[BatchCostFn] = None) -> None:
        self.mission = mission
        self.cost_fn = cost_fn
        self.batch_cost_fn = batch_cost_fn
        self.estimate_fn = estimate_fn
        self.clock = clock
        self.config = config or SchedulerConfig()
        names = list(agents) if agents is not None else list(mission.agents)
        if not names:
            raise ValueError("MissionScheduler: no agents")
        self.agents: Dict[str, AgentInfo] = {n: AgentInfo(n) for n in names}
        self.trackers: Dict[str, GoalTracker] = {
            g.goal_id: GoalTracker(spec=g, timeout_s=mission.timeout_for(g),
                                   max_attempts=mission.max_attempts,
                                   max_agents=mission.max_agents_per_goal)
            for g in mission.goals}
        self.started_at: Optional[float] = None
        self.finished_at: Optional[float] = None
        self.stopped_reason: str = ""
        self._events: List[Dict[str, Any]] = []
        self._costs: Dict[str, Tuple[int, Dict[str, Optional[float]]]] = {}
        self.plan_calls = 0
        #: The latest map's check and its description, set by :meth:`on_map_change`.
        self.map_check: Optional[MapCheck] = None
        self.map_label = ""

    # ----------------------------------------------------------------------------- queries
    @property
    def done(self) -> bool:
        """True once every goal has ended (succeeded or failed) or the mission was stopped."""
        return self.finished_at is not None

    @property
    def succeeded(self) -> bool:
        """True when the mission ended and every goal succeeded."""
        return self.done and all(t.state is GoalState.SUCCEEDED for t in self.trackers.values())

    def live_agents(self) -> List[str]:
        return [n for n, a in self.agents.items() if a.status is not AgentStatus.DEAD]

    def drain_events(self) -> List[Dict[str, Any]]:
        """The progress events since the last call (dicts ready for JSON), oldest first."""
        events, self._events = self._events, []
        return events

    def progress(self) -> Dict[str, Any]:
        """A snapshot: goal counts by state and what each agent is doing."""
        counts = {s.value: 0 for s in GoalState}
        for tracker in self.trackers.values():
            counts[tracker.state.value] += 1
        return {"mission": self.mission.name, "elapsed_s": self._elapsed(), "goals": counts,
                "total": len(self.trackers), "done": self.done, "succeeded": self.succeeded,
                "agents": {n: {"status": a.status.value, "goal": a.goal_id, "succeeded": a.succeeded}
                           for n, a in self.agents.items()}}

    def summary(self) -> MissionSummary:
        """The mission summary: one record per goal (agent, result, attempts, time, path length)."""
        return MissionSummary(
            mission=self.mission.name, source=self.mission.source, succeeded=self.succeeded,
            stopped_reason=self.stopped_reason, wall_s=self._elapsed(), plan_calls=self.plan_calls,
            goals=tuple(t.record() for t in self.trackers.values()),
            agents={n: AgentRecord(a.status.value, a.succeeded, a.reason) for n, a in self.agents.items()},
            dropped_agents=tuple(n for n, a in self.agents.items() if a.status is AgentStatus.DEAD))

    # ----------------------------------------------------------------------------- inputs
    def on_result(self, agent: str, token: int, outcome: Outcome, text: str = "") -> bool:
        """A goal sent with ``token`` ended on ``agent``; False if it was stale and ignored."""
        info = self.agents.get(agent)
        if info is None or info.token != token or info.status not in (AgentStatus.BUSY,
                                                                      AgentStatus.CANCELLING):
            return False
        now = self.clock()
        if info.status is AgentStatus.CANCELLING:
            # The goal already ended on our side (timeout); move_base has now let go of it.
            self._set_idle(info, now)
            return True
        assert info.goal_id is not None  # a busy agent always carries its goal
        tracker = self.trackers[info.goal_id]
        self._finish(tracker, info, outcome, text, now)
        return True

    def on_feedback(self, agent: str, token: int, x: float, y: float) -> None:
        """move_base's feedback pose for the goal ``token`` (adds to the travelled length)."""
        info = self.agents.get(agent)
        if (info is not None and info.token == token and info.status is AgentStatus.BUSY
                and info.goal_id is not None):
            self.trackers[info.goal_id].feedback(x, y)

    def on_agent_lost(self, agent: str, reason: str) -> None:
        """Drop ``agent`` (until :meth:`on_agent_back`); its goals go to the others."""
        info = self.agents.get(agent)
        if info is None or info.status is AgentStatus.DEAD:
            return
        now = self.clock()
        was_busy = info.status is AgentStatus.BUSY
        goal_id = info.goal_id
        info.status, info.reason, info.goal_id, info.token, info.since = (AgentStatus.DEAD, reason,
                                                                           None, None, now)
        self._event("agent_lost", agent=agent, reason=reason)
        if was_busy and goal_id is not None:
            tracker = self.trackers[goal_id]
            tracker.finish(Outcome.AGENT_LOST, reason, now, self.live_agents(),
                           self.mission.reassign_waypoints)
            self._event("attempt_end", goal=goal_id, agent=agent, outcome=Outcome.AGENT_LOST.value,
                        text=reason, state=tracker.state.value)
        for tracker in self.trackers.values():
            if tracker.pinned == agent and not tracker.terminal:
                if self.mission.reassign_waypoints:
                    tracker.pinned = None
                    self._event("reassigned", goal=tracker.goal_id, from_agent=agent)
                else:
                    tracker.fail(now, Outcome.NO_AGENT, f"its agent {agent} was lost: {reason}")
        self._settle(now)

    def on_agent_back(self, agent: str) -> bool:
        """A lost (DEAD) agent's move_base is back: the agent is IDLE and takes goals again.

        Its own waypoints still pending that were released to the others when it was lost are
        its own again (so it visits them in order), and goals it was left out of only because it
        was lost are open to it again; goals it used up its tries on stay closed. What it was
        running when lost was already ended (AGENT_LOST) and retried or reassigned. Returns
        False (and does nothing) if the agent was not lost.
        """
        info = self.agents.get(agent)
        if info is None or info.status is not AgentStatus.DEAD or self.done:
            return False
        now = self.clock()
        self._set_idle(info, now)
        info.reason = ""
        info.epoch += 1  # it may have moved while lost: its cached plan costs are stale
        reclaimed = []
        for tracker in self.trackers.values():
            if tracker.readmit(agent) and tracker.state is GoalState.PENDING \
                    and tracker.spec.agent == agent and tracker.pinned is None:
                tracker.pinned = agent
                reclaimed.append(tracker.goal_id)
        self._event("agent_back", agent=agent, reclaimed=reclaimed)
        return True

    def resume_goal(self, goal_id: str, reached: bool, agent: Optional[str] = None,
                    earlier_attempts: int = 0) -> None:
        """Before the mission starts: carry over one goal from an earlier run (a state file).

        A goal ``reached`` there is SUCCEEDED and never sent; any other goal keeps only its count
        of earlier attempts and is tried again from scratch (a resumed mission gives it a new go).
        """
        if self.started_at is not None:
            raise ValueError("resume_goal: the mission has already started")
        tracker = self.trackers[goal_id]
        if reached:
            tracker.mark_reached(self.clock(), agent, earlier_attempts)
            self._event("goal_resumed", goal=goal_id, agent=agent, earlier_attempts=tracker.earlier_attempts)
        else:
            tracker.earlier_attempts = max(0, int(earlier_attempts))

    def on_agent_free(self, agent: str) -> None:
        """A HELD agent's move_base has no goal running any more: it may be given work again."""
        info = self.agents.get(agent)
        if info is not None and info.status is AgentStatus.HELD:
            self._set_idle(info, self.clock())
            self._event("agent_free", agent=agent)

    def on_map_change(self, check: MapCheck, source: str = "map") -> List[str]:
        """A new map replaced the old one: fail the pending goals it refuses; returns their ids.

        ``check`` refuses goals in the new map's obstacles or off it (see ``model.grid_check``).
        A goal waiting for an agent that the new map refuses fails at once with a text naming the
        map change, instead of being sent where move_base can only abort it after its patience
        and recoveries. Running goals are left to move_base: each replans on the new map, and one
        it cannot reach ends ABORTED as usual; from then on the check is also applied to a goal
        that goes back to waiting (:meth:`_finish`), so it fails with the map's reason rather
        than being retried. Cached plan costs are dropped: they were planned on the old map.
        """
        now = self.clock()
        self.map_check = check
        self.map_label = f"the new map (from {source}, received at t={self._elapsed():.1f} s of the mission)"
        self._costs.clear()
        failed = [t.goal_id for t in self.trackers.values()
                  if t.state is GoalState.PENDING and self._map_refuses(t, now)]
        running = [a.goal_id for a in self.agents.values() if a.status is AgentStatus.BUSY and a.goal_id]
        self._event("map_changed", source=source, goals_failed=failed, running=running)
        if self.started_at is not None and all(t.terminal for t in self.trackers.values()):
            self._finish_mission(now)
        return failed

    def _map_refuses(self, tracker: GoalTracker, now: float) -> bool:
        """Fail a waiting goal the latest map refuses (event and reason); True if it failed."""
        if self.map_check is None:
            return False
        reason = self.map_check(tracker.spec.x, tracker.spec.y)
        if not reason:
            return False
        text = f"{self.map_label} puts this goal out of reach: {reason}"
        tracker.fail(now, Outcome.MAP_CHANGED, text)
        self._event("goal_failed", goal=tracker.goal_id, outcome=Outcome.MAP_CHANGED.value, text=text)
        return True

    def stop(self, reason: str) -> List[CancelGoal]:
        """End the mission now: every unfinished goal is cancelled; returns the cancels to send."""
        now = self.clock()
        commands: List[CancelGoal] = []
        for info in self.agents.values():
            if info.status in (AgentStatus.BUSY, AgentStatus.CANCELLING) and info.token is not None:
                commands.append(CancelGoal(info.name, info.goal_id or "", info.token, reason))
                if info.status is AgentStatus.BUSY and info.goal_id is not None:
                    self.trackers[info.goal_id].cancel(now)
                self._set_idle(info, now)
        for tracker in self.trackers.values():
            if not tracker.terminal:
                tracker.cancel(now)
        if not self.done:
            self.stopped_reason = reason
            self._finish_mission(now)
        return commands

    # ----------------------------------------------------------------------------- the loop
    def step(self) -> List[Command]:
        """Advance the mission: time out goals, then give idle agents work. Returns the commands."""
        now = self.clock()
        if self.started_at is None:
            self.started_at = now
            self._event("mission_start", goals=len(self.trackers), agents=list(self.agents))
        if self.done:
            return []
        if self.config.mission_timeout_s > 0 and now - self.started_at > self.config.mission_timeout_s:
            return list(self.stop(f"mission timeout of {self.config.mission_timeout_s:g} s"))
        commands: List[Command] = []
        for info in self.agents.values():
            if info.status is AgentStatus.BUSY and info.goal_id is not None:
                tracker = self.trackers[info.goal_id]
                deadline = tracker.deadline()
                if deadline is not None and now >= deadline:
                    text = f"no result within the dispatcher's timeout of {tracker.timeout_s:g} s"
                    commands.append(CancelGoal(info.name, info.goal_id, info.token or 0, text))
                    self._finish(tracker, info, Outcome.TIMEOUT, text, now, cancelling=True)
            elif (info.status is AgentStatus.CANCELLING
                  and now - info.since >= self.config.cancel_wait_s):
                self._set_idle(info, now)
        self._settle(now)
        commands.extend(self._assign(now))
        if all(t.terminal for t in self.trackers.values()):
            self._finish_mission(now)
        return commands

    # ----------------------------------------------------------------------------- internals
    def _elapsed(self) -> float:
        if self.started_at is None:
            return 0.0
        end = self.finished_at if self.finished_at is not None else self.clock()
        return round(end - self.started_at, 3)

    def _event(self, kind: str, **fields: Any) -> None:
        event = {"t": self._elapsed(), "event": kind}
        event.update(fields)
        self._events.append(event)
        _LOG.debug("mission event %s", event)

    def _set_idle(self, info: AgentInfo, now: float) -> None:
        info.status, info.goal_id, info.token, info.since = AgentStatus.IDLE, None, None, now

    def _finish(self, tracker: GoalTracker, info: AgentInfo, outcome: Outcome, text: str,
                now: float, cancelling: bool = False) -> None:
        if cancelling:
            info.status, info.since = AgentStatus.CANCELLING, now
        else:
            self._set_idle(info, now)
            if outcome is Outcome.PREEMPTED:
                # Not ours: an operator (rviz's 2D Nav Goal, move_base_simple/goal) or another
                # client took the robot. Leave it alone until its move_base is idle again.
                info.status = AgentStatus.HELD
                self._event("agent_held", agent=info.name, goal=tracker.goal_id, text=text)
        if outcome is Outcome.SUCCEEDED:
            info.succeeded += 1
        state = tracker.finish(outcome, text, now, self.live_agents(), self.mission.reassign_waypoints)
        self._event("attempt_end", goal=tracker.goal_id, agent=info.name, outcome=outcome.value,
                    text=text, state=state.value, attempt=tracker.attempts[-1].number)
        if state is GoalState.PENDING and self._map_refuses(tracker, now):
            return  # no retry: the map that made the try fail still stands
        if state is GoalState.FAILED:
            self._event("goal_failed", goal=tracker.goal_id, outcome=outcome.value, text=text)
        elif state is GoalState.PENDING and tracker.pinned is None and tracker.spec.agent == info.name:
            self._event("reassigned", goal=tracker.goal_id, from_agent=info.name)

    def _settle(self, now: float) -> None:
        live = self.live_agents()
        for tracker in self.trackers.values():
            if tracker.settle(now, live):
                self._event("goal_failed", goal=tracker.goal_id,
                            outcome=(tracker.final_outcome or Outcome.NO_AGENT).value,
                            text=tracker.final_text or "no live agent may take it")

    def _finish_mission(self, now: float) -> None:
        self.finished_at = now
        self._event("mission_done", succeeded=self.succeeded,
                    goals_succeeded=sum(1 for t in self.trackers.values()
                                        if t.state is GoalState.SUCCEEDED),
                    goals_total=len(self.trackers), stopped_reason=self.stopped_reason)

    def _cost(self, agent: str, tracker: GoalTracker) -> Optional[float]:
        """The planned path length for agent -> goal, cached until the agent moves again."""
        if self.cost_fn is None:
            return self._estimate(agent, tracker)
        epoch = self.agents[agent].epoch
        cached_epoch, table = self._costs.get(agent, (-1, {}))
        if cached_epoch != epoch:
            table = {}
            self._costs[agent] = (epoch, table)
        if tracker.goal_id not in table:
            self.plan_calls += 1
            try:
                table[tracker.goal_id] = self.cost_fn(agent, tracker.spec)
            except Exception as exc:  # a planner failure must not stop the mission
                _LOG.warning("cost of %s -> %s failed: %s", agent, tracker.goal_id, exc)
                table[tracker.goal_id] = None
        return table[tracker.goal_id]

    def _prefetch(self, pairs: Sequence[Tuple[str, GoalTracker]]) -> None:
        """Plan every uncached pair in one batch call, so the caller may plan them in parallel."""
        if self.batch_cost_fn is None or self.cost_fn is None:
            return
        missing = []
        for agent, tracker in pairs:
            epoch = self.agents[agent].epoch
            cached_epoch, table = self._costs.get(agent, (-1, {}))
            if cached_epoch != epoch:
                table = {}
                self._costs[agent] = (epoch, table)
            if tracker.goal_id not in table:
                missing.append((agent, tracker))
        if not missing:
            return
        try:
            results = self.batch_cost_fn([(a, t.spec) for a, t in missing])
        except Exception as exc:  # fall back to one call per pair in _cost
            _LOG.warning("batch planning of %d pairs failed: %s", len(missing), exc)
            return
        for agent, tracker in missing:
            key = (agent, tracker.goal_id)
            if key in results:
                self.plan_calls += 1
                self._costs[agent][1][tracker.goal_id] = results[key]

    def _estimate(self, agent: str, tracker: GoalTracker) -> Optional[float]:
        if self.estimate_fn is None:
            return 0.0
        try:
            return self.estimate_fn(agent, tracker.spec)
        except Exception as exc:
            _LOG.warning("estimate of %s -> %s failed: %s", agent, tracker.goal_id, exc)
            return None

    def _send(self, info: AgentInfo, tracker: GoalTracker, now: float,
              planned: Optional[float]) -> SendGoal:
        attempt = tracker.start(info.name, now, planned)
        info.status, info.goal_id, info.token, info.since = (AgentStatus.BUSY, tracker.goal_id,
                                                             self._token(tracker, attempt.number), now)
        info.epoch += 1
        self._event("sent", goal=tracker.goal_id, agent=info.name, attempt=attempt.number,
                    planned_m=None if planned is None else round(planned, 3),
                    x=tracker.spec.x, y=tracker.spec.y, yaw=tracker.spec.yaw)
        return SendGoal(info.name, tracker.spec, info.token, self.mission.frame_id)

    def _token(self, tracker: GoalTracker, attempt: int) -> int:
        # Unique over the mission: goal index * 1000 + attempt number.
        return list(self.trackers).index(tracker.goal_id) * 1000 + attempt

    def _assign(self, now: float) -> List[Command]:
        idle = [a for a in self.agents.values() if a.status is AgentStatus.IDLE]
        commands: List[Command] = []
        free: List[AgentInfo] = []
        for info in idle:
            own = self._own_next(info.name)
            if own is None:
                free.append(info)
            else:
                planned = self._cost(info.name, own)
                commands.append(self._send(info, own, now, planned))
        pool = [t for t in self.trackers.values()
                if t.state is GoalState.PENDING and t.pinned is None]
        if not free or not pool:
            return commands
        # Goals a free agent must retry on itself go first, without the solver.
        for info in list(free):
            retry = next((t for t in pool if t.retry_agent == info.name and t.eligible(info.name)), None)
            if retry is not None:
                commands.append(self._send(info, retry, now, self._cost(info.name, retry)))
                free.remove(info)
                pool.remove(retry)
        if not free or not pool:
            return commands
        cost, lengths = self._cost_matrix(free, pool)
        pairs = hungarian_assign([a.name for a in free], [t.goal_id for t in pool], cost)
        by_agent = {a.name: a for a in free}
        by_goal = {t.goal_id: t for t in pool}
        for agent, goal_id, _ in pairs:
            length = lengths.get((agent, goal_id))
            if (agent, goal_id) not in lengths:
                length = self._cost(agent, by_goal[goal_id])  # ranked out, but chosen: plan it now
            commands.append(self._send(by_agent[agent], by_goal[goal_id], now, length))
        if pairs:
            self._event("assigned", pairs=[[a, g, round(c, 3)] for a, g, c in pairs])
        return commands

    def _others_may_plan(self, agent: str, tracker: GoalTracker) -> bool:
        """Is another agent that may take this goal busy now, so it could plan it when it is idle?

        A goal ``agent`` cannot plan waits for such an agent instead of being sent where move_base
        would only abort it after its patience and recoveries.
        """
        return any(other.name != agent
                   and other.status in (AgentStatus.BUSY, AgentStatus.CANCELLING, AgentStatus.HELD)
                   and tracker.eligible(other.name) for other in self.agents.values())

    def _own_next(self, agent: str) -> Optional[GoalTracker]:
        """The agent's own next waypoint (lowest index still pending), if it may take it."""
        own = [t for t in self.trackers.values()
               if t.pinned == agent and t.state is GoalState.PENDING and t.eligible(agent)]
        return min(own, key=lambda t: t.spec.order) if own else None

    def _cost_matrix(self, free: Sequence[AgentInfo],
                     pool: Sequence[GoalTracker]) -> Tuple[np.ndarray, Dict[Tuple[str, str], Optional[float]]]:
        cost = np.full((len(free), len(pool)), np.inf)
        planned: Dict[Tuple[str, str], Optional[float]] = {}
        # With at least as many candidates per agent as there are free agents, the candidates alone
        # always admit a full assignment (Hall's condition), so limiting them never leaves one idle.
        k = max(self.config.plan_candidates, len(free)) if self.config.plan_candidates > 0 else 0
        choices = []
        for info in free:
            eligible = [j for j, t in enumerate(pool) if t.eligible(info.name)]
            chosen = set(eligible)
            estimates: Dict[int, Optional[float]] = {}
            if 0 < k < len(eligible):
                estimates = {j: self._estimate(info.name, pool[j]) for j in eligible}
                ranked = sorted(eligible, key=lambda j: (estimates[j] is None, estimates[j] or 0.0))
                chosen = set(ranked[:k])
            choices.append((eligible, chosen, estimates))
        self._prefetch([(info.name, pool[j]) for info, (_, chosen, _) in zip(free, choices)
                        for j in sorted(chosen)])
        for i, (info, (eligible, chosen, estimates)) in enumerate(zip(free, choices)):
            for j in eligible:
                if j in chosen:
                    length = self._cost(info.name, pool[j])
                    planned[(info.name, pool[j].goal_id)] = length
                    if length is not None:
                        cost[i, j] = length
                    elif not self._others_may_plan(info.name, pool[j]):
                        cost[i, j] = UNPLANNABLE_COST
                else:
                    est = estimates.get(j)
                    cost[i, j] = UNRANKED_COST + (est if est is not None else UNPLANNABLE_COST)
        return cost, planned
