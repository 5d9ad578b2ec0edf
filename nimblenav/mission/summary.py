"""The mission summary: one typed record that the dispatcher writes and every reader (the demo, tests,
a spreadsheet) reads back, as JSON, CSV or log lines.

:class:`MissionSummary` is what :meth:`nimblenav.mission.assignment.MissionScheduler.summary`
returns; :meth:`MissionSummary.to_dict` is its JSON form (the dispatcher's ``~summary`` topic and
``~summary_file``) and :meth:`MissionSummary.from_dict` reads that form back, naming a field that
is missing or of the wrong type. JSON keeps it whole; CSV has one row per goal (agent, result,
attempts, time, path length, text). The format follows the file's extension.
"""
from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Tuple

from nimblenav.io_utils import atomic_write_text


class SummaryError(ValueError):
    """A summary document that is not a mission summary; the message names the field."""


_SCALARS = {"str": (str,), "float": (int, float), "int": (int,), "bool": (bool,)}


def _build(cls: Any, doc: Any, where: str, **converted: Any) -> Any:
    """``cls`` from the JSON object ``doc``: each scalar field type-checked, missing ones defaulted;
    ``converted`` gives the fields that hold records (already built by the caller)."""
    if not isinstance(doc, Mapping):
        raise SummaryError(f"{where} must be a JSON object, got {type(doc).__name__}")
    kwargs: Dict[str, Any] = dict(converted)
    for f in dataclasses.fields(cls):
        if f.name in converted:
            continue
        if f.name not in doc:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise SummaryError(f"{where}: {f.name} is missing")
            continue
        value, hint = doc[f.name], str(f.type)
        optional = hint.startswith("Optional[")
        types = _SCALARS.get(hint[9:-1] if optional else hint)
        wrong = types is not None and (not isinstance(value, types) or (isinstance(value, bool) and bool not in types))
        if wrong and not (value is None and optional):
            raise SummaryError(f"{where}: {f.name} must be {hint}, got {value!r}")
        kwargs[f.name] = value
    return cls(**kwargs)


@dataclass(frozen=True)
class AttemptRecord:
    """One try of a goal on one agent: when, how it ended, how far it planned and drove."""

    number: int
    agent: str
    start: float
    end: Optional[float] = None
    outcome: Optional[str] = None
    text: str = ""
    planned_m: Optional[float] = None
    traveled_m: Optional[float] = None

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], where: str) -> AttemptRecord:
        return _build(cls, doc, where)


@dataclass(frozen=True)
class GoalRecord:
    """One goal's line of the summary: who ended it, how, after how many attempts, time and path length."""

    goal: str
    x: float
    y: float
    yaw: float = 0.0
    agent: Optional[str] = None
    result: str = ""
    state: str = ""
    attempts: int = 0
    time_s: Optional[float] = None
    planned_path_m: Optional[float] = None
    traveled_m: Optional[float] = None
    text: str = ""
    history: Tuple[AttemptRecord, ...] = ()
    #: Reached in an earlier run and taken from the dispatcher's state file (not sent in this one).
    resumed: bool = False
    #: Attempts made in earlier runs of the mission (``attempts`` counts this run's only).
    earlier_attempts: int = 0

    @property
    def succeeded(self) -> bool:
        return self.result == "SUCCEEDED"

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], where: str) -> GoalRecord:
        where = f"{where} goal {doc.get('goal')!r}" if isinstance(doc, Mapping) else where
        history = doc.get("history") or [] if isinstance(doc, Mapping) else []
        return _build(cls, doc, where, history=tuple(AttemptRecord.from_dict(a, f"{where} attempt #{i}")
                                                     for i, a in enumerate(history)))


@dataclass(frozen=True)
class AgentRecord:
    """One agent at the mission's end: its status, goals reached, and why it was dropped (if it was)."""

    status: str
    goals_succeeded: int = 0
    reason: Optional[str] = None


@dataclass(frozen=True)
class MissionSummary:
    """The whole mission's outcome. ``refused`` summaries (a mission that never ran) carry ``problems``."""

    mission: Optional[str]
    succeeded: bool
    goals: Tuple[GoalRecord, ...] = ()
    source: Optional[str] = None
    stopped_reason: Optional[str] = None
    wall_s: Optional[float] = None
    plan_calls: int = 0
    agents: Dict[str, AgentRecord] = field(default_factory=dict)
    dropped_agents: Tuple[str, ...] = ()
    refused: bool = False
    problems: Tuple[str, ...] = ()
    #: Malformed input messages (maps) the dispatcher rejected during the mission.
    rejected_messages: int = 0

    @property
    def goals_total(self) -> int:
        return len(self.goals)

    @property
    def goals_succeeded(self) -> int:
        return sum(1 for g in self.goals if g.succeeded)

    @property
    def goals_failed(self) -> int:
        return sum(1 for g in self.goals if g.state == "FAILED")

    @classmethod
    def refusal(cls, source: Optional[str], problems: List[str]) -> MissionSummary:
        """The summary of a mission the dispatcher refused: nothing ran, ``problems`` say why."""
        return cls(mission=None, succeeded=False, source=source, refused=True, problems=tuple(problems))

    def to_dict(self) -> Dict[str, Any]:
        """The JSON form (goal counts included, for readers that want them without counting)."""
        out: Dict[str, Any] = {"mission": self.mission, "source": self.source, "succeeded": self.succeeded,
                               "stopped_reason": self.stopped_reason, "goals_total": self.goals_total,
                               "goals_succeeded": self.goals_succeeded, "goals_failed": self.goals_failed,
                               "wall_s": self.wall_s, "plan_calls": self.plan_calls,
                               "rejected_messages": self.rejected_messages,
                               "agents": {n: dataclasses.asdict(a) for n, a in self.agents.items()},
                               "dropped_agents": list(self.dropped_agents),
                               "goals": [dataclasses.asdict(g) for g in self.goals]}
        for goal in out["goals"]:
            goal["history"] = list(goal["history"])
        if self.refused:
            out.update(refused=True, problems=list(self.problems))
        return out

    @classmethod
    def from_dict(cls, doc: Any, where: str = "mission summary") -> MissionSummary:
        """Read :meth:`to_dict`'s form back; :class:`SummaryError` naming a bad field."""
        if not isinstance(doc, Mapping):
            raise SummaryError(f"{where} must be a JSON object, got {type(doc).__name__}")
        agents = doc.get("agents") or {}
        return _build(cls, doc, where,
                      goals=tuple(GoalRecord.from_dict(g, where) for g in doc.get("goals") or []),
                      agents={str(n): _build(AgentRecord, a, f"{where} agent {n!r}") for n, a in agents.items()},
                      dropped_agents=tuple(doc.get("dropped_agents") or ()),
                      problems=tuple(doc.get("problems") or ()))


def load_summary(path: str) -> MissionSummary:
    """A summary JSON file as written by the dispatcher; OSError or :class:`SummaryError`."""
    with open(path, encoding="utf-8") as handle:
        try:
            doc = json.load(handle)
        except ValueError as exc:
            raise SummaryError(f"{path} is not JSON: {exc}") from None
    return MissionSummary.from_dict(doc, path)


#: The CSV columns, in order.
CSV_FIELDS = ("goal", "agent", "result", "attempts", "time_s", "planned_path_m", "traveled_m",
              "x", "y", "yaw", "text")


def summary_csv(summary: MissionSummary) -> str:
    """The per-goal rows of ``summary`` as CSV text with a header line."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=CSV_FIELDS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for goal in summary.goals:
        row = dataclasses.asdict(goal)
        writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in CSV_FIELDS})
    return out.getvalue()


def write_summary(summary: MissionSummary, path: str) -> str:
    """Write ``summary`` to ``path`` atomically: CSV for ``.csv``, JSON otherwise. Returns the format."""
    ext = os.path.splitext(path)[1].lower()
    if ext == ".csv":
        atomic_write_text(path, summary_csv(summary))
        return "csv"
    if ext not in (".json", ""):
        raise ValueError(f"summary file {path!r}: unknown extension {ext!r}; use .json or .csv")
    atomic_write_text(path, json.dumps(summary.to_dict(), indent=2, sort_keys=False, default=str) + "\n")
    return "json"


def summary_lines(summary: MissionSummary) -> List[str]:
    """Human-readable lines for the log: one headline, then one line per goal."""
    head = (f"mission {summary.mission!s}: {'SUCCEEDED' if summary.succeeded else 'FAILED'} "
            f"{summary.goals_succeeded}/{summary.goals_total} goals in {summary.wall_s} s")
    if summary.dropped_agents:
        head += f"; dropped agents: {', '.join(summary.dropped_agents)}"
    if summary.stopped_reason:
        head += f"; stopped: {summary.stopped_reason}"
    if summary.rejected_messages:
        head += f"; {summary.rejected_messages} malformed message(s) rejected"
    return [head] + [_goal_line(goal) for goal in summary.goals]


def _goal_line(goal: GoalRecord) -> str:
    line = (f"  {goal.goal}: {goal.result} by {goal.agent} after {goal.attempts} attempt(s), "
            f"time {'-' if goal.time_s is None else f'{goal.time_s:.1f} s'}, "
            f"planned {'-' if goal.planned_path_m is None else f'{goal.planned_path_m:.2f} m'}, "
            f"travelled {goal.traveled_m or 0.0:.2f} m")
    if goal.resumed:
        line += f" (resumed: reached in an earlier run, {goal.earlier_attempts} attempt(s))"
    elif not goal.succeeded and goal.text:
        line += f" ({goal.text})"
    return line
