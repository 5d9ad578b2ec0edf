"""The mission state file: written atomically, refused when corrupt or another mission's, resumed."""
from __future__ import annotations

import json
import os

import pytest

from nimblenav.mission import (
    GoalState,
    MissionScheduler,
    ProgressError,
    ProgressMismatchError,
    apply_progress,
    load_progress,
    mission_fingerprint,
    parse_mission,
    progress_of,
    write_progress,
)

MISSION = {"name": "m", "waypoints": {"r0": [{"id": "a0", "x": 1, "y": 0}, {"id": "a1", "x": 2, "y": 0}],
                                      "r1": [{"id": "b0", "x": 10, "y": 3}]},
           "pool": [{"id": "p0", "x": 5, "y": 5}]}
STARTS = {"r0": (0.0, 0.0), "r1": (10.0, 0.0)}


def make(fakes, mission=None, behaviour=None):
    clock = fakes.FakeClock()
    world = fakes.FakeAgents(clock, dict(STARTS), behaviour=behaviour)
    sched = MissionScheduler(parse_mission(mission or MISSION, ["r0", "r1"], source="m.yaml"),
                             cost_fn=world.cost, estimate_fn=world.estimate, clock=clock)
    return sched, world, clock


def test_fingerprint_covers_ids_and_poses_not_order_or_policy():
    base = parse_mission(MISSION, ["r0", "r1"])
    reordered = parse_mission(dict(MISSION, pool=MISSION["pool"], max_attempts=5, name="other"), ["r0", "r1"])
    assert mission_fingerprint(base) == mission_fingerprint(reordered)
    moved = dict(MISSION, pool=[{"id": "p0", "x": 5, "y": 5.01}])
    renamed = dict(MISSION, pool=[{"id": "p9", "x": 5, "y": 5}])
    turned = dict(MISSION, pool=[{"id": "p0", "x": 5, "y": 5, "yaw": 1.0}])
    for other in (moved, renamed, turned):
        assert mission_fingerprint(parse_mission(other, ["r0", "r1"])) != mission_fingerprint(base)


def test_progress_round_trips_through_the_file(fakes, tmp_path):
    sched, world, clock = make(fakes, behaviour=lambda a, g, n: "abort" if g.goal_id == "b0" and n == 1 else "succeed")
    fakes.run(sched, world, clock)
    path = str(tmp_path / "state" / "progress.json")
    write_progress(progress_of(sched, rejected_messages=7), path)
    assert not [n for n in os.listdir(tmp_path / "state") if n.endswith(".tmp")]  # the temp file was renamed
    loaded = load_progress(path, sched.mission)
    assert loaded is not None and loaded.mission == "m" and loaded.done and loaded.rejected_messages == 7
    assert sorted(loaded.reached) == ["a0", "a1", "b0", "p0"]
    assert loaded.goals["b0"].attempts == 2 and loaded.goals["b0"].agent == "r1"
    assert loaded.goals["a0"].outcome == "SUCCEEDED" and loaded.goals["a0"].state == "SUCCEEDED"


def test_missing_file_is_a_fresh_start(tmp_path):
    assert load_progress(str(tmp_path / "none.json"), parse_mission(MISSION, ["r0", "r1"])) is None


def test_another_missions_file_is_refused_naming_the_file_and_the_remedy(fakes, tmp_path):
    sched, _, _ = make(fakes)
    path = str(tmp_path / "p.json")
    write_progress(progress_of(sched), path)
    other = parse_mission(dict(MISSION, name="other", pool=[{"id": "p0", "x": 6, "y": 5}]), ["r0", "r1"],
                          source="other.yaml")
    with pytest.raises(ProgressMismatchError) as err:
        load_progress(path, other)
    text = str(err.value)
    assert path in text and "'m'" in text and "other.yaml" in text and "Delete" in text


@pytest.mark.parametrize("content, match", [
    ("{not json", "corrupt"),
    ("", "corrupt"),
    ("[1, 2]", "not a NimbleNav mission state file"),
    (json.dumps({"format": "nimblenav.mission_progress", "version": 9}), "version"),
    (json.dumps({"format": "nimblenav.mission_progress", "version": 1, "mission": "m",
                 "fingerprint": "x", "goals": {"a0": {"state": "DONE"}}}), "a0"),
    (json.dumps({"format": "nimblenav.mission_progress", "version": 1, "mission": "m",
                 "fingerprint": "x", "goals": {"a0": {"state": "SUCCEEDED", "attempts": -1}}}), "a0"),
])
def test_corrupt_file_is_refused_and_left_untouched(tmp_path, content, match):
    path = tmp_path / "p.json"
    path.write_text(content)
    with pytest.raises(ProgressError, match=match) as err:
        load_progress(str(path), parse_mission(MISSION, ["r0", "r1"]))
    assert not isinstance(err.value, ProgressMismatchError)
    assert "untouched" in str(err.value) and str(path) in str(err.value)
    assert path.read_text() == content


def test_resume_skips_reached_goals_and_retries_failed_ones(fakes, tmp_path):
    # First run: r1 aborts b0 every time (it fails); it stops after a0 was reached.
    sched, world, clock = make(fakes, behaviour=lambda a, g, n: "abort" if g.goal_id == "b0" else "succeed")
    path = str(tmp_path / "p.json")

    def stop_after_a0(_elapsed):
        if sched.trackers["a0"].state is GoalState.SUCCEEDED and not sched.done:
            write_progress(progress_of(sched), path)
            sched.stop("master lost")

    fakes.run(sched, world, clock, on_tick=stop_after_a0)
    first = load_progress(path, sched.mission)
    assert "a0" in first.reached and "b0" not in first.reached

    # Second run: nothing aborts any more.
    again, world2, clock2 = make(fakes)
    reached = apply_progress(again, first)
    assert "a0" in reached
    fakes.run(again, world2, clock2)
    assert again.succeeded
    assert ("r0", "a0") not in world2.sent, "a goal reached before the restart was sent again"
    assert ("r1", "b0") in world2.sent  # failed before: tried again
    records = {g.goal: g for g in again.summary().goals}
    assert records["a0"].resumed and records["a0"].attempts == 0 and records["a0"].earlier_attempts == 1
    assert records["a0"].agent == "r0" and records["a0"].result == "SUCCEEDED"
    assert not records["b0"].resumed and records["b0"].earlier_attempts == first.goals["b0"].attempts
    assert [e for e in again.drain_events() if e["event"] == "goal_resumed"][0]["goal"] == "a0"
    assert progress_of(again).goals["a0"].resumed


def test_everything_reached_already_ends_at_once_without_sending(fakes):
    sched, world, clock = make(fakes)
    fakes.run(sched, world, clock)
    again, world2, clock2 = make(fakes)
    apply_progress(again, progress_of(sched))
    world2.handle(again.step())
    assert again.done and again.succeeded and world2.sent == []


def test_resume_after_start_is_refused(fakes):
    sched, world, _ = make(fakes)
    world.handle(sched.step())
    with pytest.raises(ValueError, match="started"):
        sched.resume_goal("a0", True)
