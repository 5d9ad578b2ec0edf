"""Summaries written atomically as JSON or CSV, and their log lines."""
from __future__ import annotations

import csv
import json

import pytest

from nimblenav.mission import (
    MissionScheduler,
    MissionSummary,
    Outcome,
    SummaryError,
    load_summary,
    parse_mission,
    summary_lines,
    write_summary,
)


@pytest.fixture
def summary(fakes):
    clock = fakes.FakeClock()
    mission = parse_mission({"name": "s", "max_attempts": 1,
                             "pool": [{"id": "ok", "x": 1, "y": 0}, {"id": "bad", "x": 0, "y": 2}]}, ["r"])
    sched = MissionScheduler(mission, clock=clock)
    for _ in range(2):
        (send,) = sched.step()
        clock.t += 2.0
        outcome = Outcome.SUCCEEDED if send.goal.goal_id == "ok" else Outcome.ABORTED
        sched.on_result("r", send.token, outcome, "Goal reached." if outcome is Outcome.SUCCEEDED else "no plan")
    sched.step()
    assert sched.done
    return sched.summary()


def test_json_summary(tmp_path, summary):
    path = tmp_path / "out" / "summary.json"
    assert write_summary(summary, str(path)) == "json"
    data = json.loads(path.read_text())
    assert data["goals_total"] == 2 and data["goals_succeeded"] == 1 and data["succeeded"] is False
    assert {g["goal"]: g["result"] for g in data["goals"]} == {"ok": "SUCCEEDED", "bad": "ABORTED"}
    assert not [p for p in path.parent.iterdir() if p.name.endswith(".tmp")]


def test_csv_summary(tmp_path, summary):
    path = tmp_path / "summary.csv"
    assert write_summary(summary, str(path)) == "csv"
    rows = list(csv.DictReader(path.open()))
    assert [r["goal"] for r in rows] == ["ok", "bad"]
    assert rows[0]["agent"] == "r" and rows[0]["attempts"] == "1" and float(rows[0]["time_s"]) == 2.0
    assert rows[1]["text"] == "no plan"


def test_bad_extension_and_log_lines(tmp_path, summary):
    with pytest.raises(ValueError, match="extension"):
        write_summary(summary, str(tmp_path / "s.txt"))
    lines = summary_lines(summary)
    assert lines[0].startswith("mission s: FAILED 1/2 goals")
    assert "bad: ABORTED by r" in lines[2] and "(no plan)" in lines[2]


def test_typed_summary_round_trips_through_its_json_form(summary, tmp_path):
    assert isinstance(summary, MissionSummary)
    path = tmp_path / "s.json"
    write_summary(summary, str(path))
    back = load_summary(str(path))
    assert back == summary
    assert back.goals_total == 2 and back.goals_succeeded == 1 and back.goals[0].history[0].agent == "r"
    refusal = MissionSummary.refusal("m.yaml", ["pool[0]: x is missing"])
    assert MissionSummary.from_dict(json.loads(json.dumps(refusal.to_dict()))) == refusal


@pytest.mark.parametrize(("doc", "message"), [
    ([], "must be a JSON object"),
    ({"mission": "m"}, "succeeded is missing"),
    ({"mission": "m", "succeeded": "yes"}, "succeeded must be bool, got 'yes'"),
    ({"mission": "m", "succeeded": True, "goals": [{"goal": "g", "x": "1", "y": 0}]}, "goal 'g': x must be float"),
    ({"mission": "m", "succeeded": True, "goals": [{"goal": "g", "x": 1, "y": 0, "history": [{"agent": "a"}]}]},
     "attempt #0: number is missing"),
])
def test_a_bad_summary_names_the_field(doc, message):
    with pytest.raises(SummaryError, match=message):
        MissionSummary.from_dict(doc)
