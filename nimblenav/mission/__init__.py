"""Missions for several agents: file model and validation, cooperative assignment, tracking, summary.

ROS-free: :mod:`nimblenav.ros.goal_dispatcher` adapts it to move_base over actionlib.
"""
from __future__ import annotations

from nimblenav.mission.assignment import (
    AgentStatus,
    CancelGoal,
    MissionScheduler,
    SchedulerConfig,
    SendGoal,
    hungarian_assign,
)
from nimblenav.mission.model import (
    GoalSpec,
    MapCheck,
    Mission,
    MissionError,
    bounds_check,
    grid_check,
    load_mission,
    loads_mission,
    parse_mission,
)
from nimblenav.mission.progress import (
    MissionProgress,
    ProgressError,
    ProgressMismatchError,
    apply_progress,
    load_progress,
    mission_fingerprint,
    progress_of,
    write_progress,
)
from nimblenav.mission.summary import (
    AgentRecord,
    AttemptRecord,
    GoalRecord,
    MissionSummary,
    SummaryError,
    load_summary,
    summary_lines,
    write_summary,
)
from nimblenav.mission.tracker import GoalState, GoalTracker, Outcome, outcome_from_status

__all__ = [
    "AgentStatus", "CancelGoal", "GoalSpec", "GoalState", "GoalTracker", "MapCheck", "Mission",
    "MissionError", "MissionScheduler", "Outcome", "SchedulerConfig", "SendGoal", "bounds_check",
    "grid_check", "hungarian_assign", "load_mission", "loads_mission", "outcome_from_status",
    "parse_mission", "summary_lines", "write_summary", "AgentRecord", "AttemptRecord", "GoalRecord",
    "MissionSummary", "SummaryError", "load_summary", "MissionProgress", "ProgressError",
    "ProgressMismatchError", "apply_progress", "load_progress", "mission_fingerprint", "progress_of",
    "write_progress",
]
