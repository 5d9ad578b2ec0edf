"""Mission summaries: written atomically as JSON or CSV, and as log lines.

The summary is :meth:`nimblenav.mission.assignment.MissionScheduler.summary`'s dict. JSON keeps it
whole; CSV has one row per goal (agent, result, attempts, time, path length, text), which is what
a spreadsheet wants. The format follows the file's extension.
"""
from __future__ import annotations

import csv
import io
import json
import os
from typing import Any, Dict, List, Mapping

from nimblenav.io_utils import atomic_write_text

#: The CSV columns, in order.
CSV_FIELDS = ("goal", "agent", "result", "attempts", "time_s", "planned_path_m", "traveled_m",
              "x", "y", "yaw", "text")


def summary_csv(summary: Mapping[str, Any]) -> str:
    """The per-goal rows of ``summary`` as CSV text with a header line."""
    out = io.StringIO()
    writer = csv.DictWriter(out, fieldnames=CSV_FIELDS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for goal in summary.get("goals", []):
        writer.writerow({k: ("" if goal.get(k) is None else goal.get(k)) for k in CSV_FIELDS})
    return out.getvalue()


def write_summary(summary: Mapping[str, Any], path: str) -> str:
    """Write ``summary`` to ``path`` atomically: CSV for ``.csv``, JSON otherwise. Returns the format."""
    ext = os.path.splitext(path)[1].lower()
    if ext == ".csv":
        atomic_write_text(path, summary_csv(summary))
        return "csv"
    if ext not in (".json", ""):
        raise ValueError(f"summary file {path!r}: unknown extension {ext!r}; use .json or .csv")
    atomic_write_text(path, json.dumps(summary, indent=2, sort_keys=False, default=str) + "\n")
    return "json"


def summary_lines(summary: Mapping[str, Any]) -> List[str]:
    """Human-readable lines for the log: one headline, then one line per goal."""
    head = (f"mission {summary.get('mission')!s}: {'SUCCEEDED' if summary.get('succeeded') else 'FAILED'} "
            f"{summary.get('goals_succeeded')}/{summary.get('goals_total')} goals in "
            f"{summary.get('wall_s')} s")
    dropped = summary.get("dropped_agents") or []
    if dropped:
        head += f"; dropped agents: {', '.join(dropped)}"
    if summary.get("stopped_reason"):
        head += f"; stopped: {summary['stopped_reason']}"
    lines = [head]
    for goal in summary.get("goals", []):
        lines.append(_goal_line(goal))
    return lines


def _goal_line(goal: Dict[str, Any]) -> str:
    planned = goal.get("planned_path_m")
    time_s = goal.get("time_s")
    line = (f"  {goal.get('goal')}: {goal.get('result')} by {goal.get('agent')} after "
            f"{goal.get('attempts')} attempt(s), "
            f"time {'-' if time_s is None else f'{time_s:.1f} s'}, "
            f"planned {'-' if planned is None else f'{planned:.2f} m'}, "
            f"travelled {goal.get('traveled_m') or 0.0:.2f} m")
    if goal.get("result") != "SUCCEEDED" and goal.get("text"):
        line += f" ({goal['text']})"
    return line
