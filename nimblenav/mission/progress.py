"""A mission's progress on disk, so that a dispatcher that stopped (its ROS master died, the ground
station rebooted) resumes the mission instead of sending every robot back to its first goal.

The dispatcher's ``~state_file`` holds one JSON document, rewritten atomically after each change
of a goal's state::

    {"format": "nimblenav.mission_progress", "version": 1,
     "mission": "two_robots", "fingerprint": "sha256:…", "source": "mission.yaml",
     "updated": "2026-12-18T15:40:02Z", "done": false, "rejected_messages": 0,
     "goals": {"a0": {"state": "SUCCEEDED", "outcome": "SUCCEEDED", "attempts": 1,
                      "agent": "turtle_0", "resumed": false}, …}}

The fingerprint hashes the mission's goal ids and poses: a state file written for another mission
(or for an edited one) is refused, never half-applied. On resume a goal SUCCEEDED in the file is
not sent again; a goal that FAILED there is tried again from scratch, because whatever made it fail
(a robot down, a blocked corridor, the master dying mid-goal) may well be gone after the restart,
and a user who wants it skipped can take it out of the mission. A file that cannot be read as such
a document is refused and left as it is, so nothing a later run writes destroys the evidence.
"""
from __future__ import annotations

import datetime
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional

from nimblenav.io_utils import atomic_write_text
from nimblenav.mission.model import Mission
from nimblenav.mission.tracker import GoalState, Outcome

FORMAT = "nimblenav.mission_progress"
VERSION = 1


class ProgressError(ValueError):
    """A state file that must not be used: unreadable, corrupt, or another mission's."""


class ProgressMismatchError(ProgressError):
    """A valid state file, but written for another mission (or an edited version of this one)."""


def mission_fingerprint(mission: Mission) -> str:
    """A hash of the mission's goals (ids and poses), the same for the same goals in any order.

    Why ids and poses only: retry policy, timeouts and agents may change between runs without
    making the goals already reached any less reached; a moved or renamed goal does.
    """
    goals = sorted([g.goal_id, float(g.x), float(g.y), float(g.yaw)] for g in mission.goals)
    digest = hashlib.sha256(json.dumps(goals, separators=(",", ":")).encode("utf-8")).hexdigest()
    return f"sha256:{digest}"


@dataclass(frozen=True)
class GoalProgress:
    """One goal in the state file: its state, how its last attempt ended, attempts in all runs."""

    state: str
    outcome: Optional[str] = None
    attempts: int = 0
    agent: Optional[str] = None
    resumed: bool = False

    @property
    def reached(self) -> bool:
        return self.state == GoalState.SUCCEEDED.value


@dataclass(frozen=True)
class MissionProgress:
    """The whole state file (see the module docstring)."""

    mission: str
    fingerprint: str
    goals: Dict[str, GoalProgress] = field(default_factory=dict)
    source: str = ""
    updated: str = ""
    done: bool = False
    rejected_messages: int = 0

    @property
    def reached(self) -> List[str]:
        """The ids of the goals reached, in the file's order."""
        return [goal_id for goal_id, goal in self.goals.items() if goal.reached]

    def to_dict(self) -> Dict[str, Any]:
        """The JSON form written to the state file."""
        return {"format": FORMAT, "version": VERSION, "mission": self.mission,
                "fingerprint": self.fingerprint, "source": self.source, "updated": self.updated,
                "done": self.done, "rejected_messages": self.rejected_messages,
                "goals": {goal_id: {"state": g.state, "outcome": g.outcome, "attempts": g.attempts,
                                    "agent": g.agent, "resumed": g.resumed}
                          for goal_id, g in self.goals.items()}}

    @classmethod
    def from_dict(cls, doc: Any, where: str) -> MissionProgress:
        """Read :meth:`to_dict`'s form back; :class:`ProgressError` naming what is wrong."""
        if not isinstance(doc, Mapping) or doc.get("format") != FORMAT:
            raise ProgressError(f"{where} is not a NimbleNav mission state file "
                                f"(no \"format\": \"{FORMAT}\")")
        if doc.get("version") != VERSION:
            raise ProgressError(f"{where}: state file version {doc.get('version')!r} is not {VERSION}")
        for key, types in (("mission", str), ("fingerprint", str), ("goals", Mapping)):
            if not isinstance(doc.get(key), types):
                raise ProgressError(f"{where}: {key} is missing or of the wrong type")
        goals = {}
        states = {s.value for s in GoalState}
        for goal_id, entry in doc["goals"].items():
            ok = (isinstance(entry, Mapping) and entry.get("state") in states
                  and isinstance(entry.get("attempts", 0), int) and not isinstance(entry.get("attempts"), bool)
                  and entry.get("attempts", 0) >= 0)
            if not ok:
                raise ProgressError(f"{where}: goal {goal_id!r} has no valid state and attempts: {entry!r}")
            goals[str(goal_id)] = GoalProgress(state=entry["state"], outcome=entry.get("outcome"),
                                               attempts=int(entry.get("attempts", 0)),
                                               agent=entry.get("agent"), resumed=bool(entry.get("resumed")))
        rejected = doc.get("rejected_messages", 0)
        return cls(mission=doc["mission"], fingerprint=doc["fingerprint"], goals=goals,
                   source=str(doc.get("source") or ""), updated=str(doc.get("updated") or ""),
                   done=bool(doc.get("done")), rejected_messages=rejected if isinstance(rejected, int) else 0)


def progress_of(scheduler: Any, rejected_messages: int = 0) -> MissionProgress:
    """The progress of a :class:`~nimblenav.mission.assignment.MissionScheduler` now.

    Attempts count every run: the earlier runs' (from the state file) plus this one's.
    """
    goals = {}
    for goal_id, tracker in scheduler.trackers.items():
        last = tracker.attempts[-1] if tracker.attempts else None
        outcome = tracker.final_outcome.value if isinstance(tracker.final_outcome, Outcome) else None
        goals[goal_id] = GoalProgress(state=tracker.state.value, outcome=outcome,
                                      attempts=tracker.earlier_attempts + len(tracker.attempts),
                                      agent=last.agent if last else tracker.resumed_agent,
                                      resumed=tracker.resumed)
    mission = scheduler.mission
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return MissionProgress(mission=mission.name, fingerprint=mission_fingerprint(mission), goals=goals,
                           source=str(mission.source), updated=now, done=bool(scheduler.done),
                           rejected_messages=int(rejected_messages))


def write_progress(progress: MissionProgress, path: str) -> None:
    """Write the state file atomically (a reader, or a crash mid-write, never sees half a file)."""
    atomic_write_text(path, json.dumps(progress.to_dict(), indent=2) + "\n")


def load_progress(path: str, mission: Mission) -> Optional[MissionProgress]:
    """The state file at ``path`` for ``mission``; None if there is no such file (a fresh start).

    Raises :class:`ProgressMismatchError` for another mission's file and :class:`ProgressError` for
    one that cannot be read; each message names the file and what to do about it.
    """
    try:
        with open(path, encoding="utf-8") as handle:
            text = handle.read()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise ProgressError(f"cannot read the state file {path}: {exc.strerror}") from None
    advice = (f"it was left untouched: delete {path} to start the mission afresh, "
              "or point ~state_file elsewhere")
    try:
        doc = json.loads(text)
    except ValueError as exc:
        raise ProgressError(f"the state file {path} is corrupt (not JSON: {exc}); {advice}") from None
    try:
        progress = MissionProgress.from_dict(doc, path)
    except ProgressError as exc:
        raise ProgressError(f"{exc}; {advice}") from None
    expected = mission_fingerprint(mission)
    if progress.fingerprint != expected:
        raise ProgressMismatchError(
            f"the state file {path} was written for mission {progress.mission!r} "
            f"(from {progress.source or 'unknown'}, fingerprint {progress.fingerprint[:19]}), not for "
            f"mission {mission.name!r} from {mission.source} (fingerprint {expected[:19]}): its goals "
            f"differ. Delete {path} to start this mission afresh, or pass the mission it was written for")
    return progress


def apply_progress(scheduler: Any, progress: MissionProgress) -> List[str]:
    """Carry ``progress`` into a scheduler that has not started; returns the goals already reached."""
    reached = []
    for goal_id, goal in progress.goals.items():
        if goal_id not in scheduler.trackers:
            continue  # not expected: the fingerprint covers every goal id
        scheduler.resume_goal(goal_id, goal.reached, goal.agent, goal.attempts)
        if goal.reached:
            reached.append(goal_id)
    return reached

