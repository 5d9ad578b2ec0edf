"""The report: verdicts, failures named, traces, the cropped figure, the ROS graph."""
from __future__ import annotations

import dataclasses
import json
import math
import os

import cv2
import numpy as np
import pytest

from nimblenav.demo.options import EXIT_FAILED, EXIT_OK
from nimblenav.demo.report import (
    Recording,
    build_traces,
    crop_to_known,
    failures,
    graph_dot,
    headline,
    last_attempts,
    map_section,
    served_map_section,
    summarise,
    truth_at_work_scale,
    write_outputs,
)
from nimblenav.mapping.map_files import FREE, OccupancyMap
from nimblenav.mission.summary import MissionSummary


def _summarise(built, mission, problems=(), code=0, recordings=None):
    return summarise(built["opts"], built["info"], map_section(built["generated"], built["occ"], built["info"]),
                     built["plans"], recordings or {}, mission, code, list(problems), {"total": 1.0}, "lite")


def test_every_goal_reached_is_success(built, mission_summary):
    plans = built["plans"]
    goal = plans[0].goals[-1]
    recordings = {"turtle_0": Recording([(plans[0].start.x, plans[0].start.y), (goal.x, goal.y + 0.05)],
                                             [[(0.0, 0.0), (3.0, 4.0)]], collisions=0)}
    mission = mission_summary({"turtle_0_g0": "SUCCEEDED", "turtle_1_g0": "SUCCEEDED"})
    summary = _summarise(built, mission, recordings=recordings)
    assert summary["succeeded"] is True and summary["exit_code"] == EXIT_OK and summary["failures"] == []
    robot = summary["robots"]["turtle_0"]
    assert robot["planned_m"] == [5.0]
    assert robot["final_distance_to_last_goal_m"] == pytest.approx(0.05, abs=1e-3)
    assert robot["driven_m"] == pytest.approx(math.hypot(goal.x - plans[0].start.x, goal.y + 0.05 - plans[0].start.y),
                                              abs=1e-3)
    assert summary["robots"]["turtle_1"]["final_xy"] is None  # nothing recorded for it
    assert "true_free" not in summary["image"]  # the ground-truth array stays out of the JSON
    assert 0.5 < summary["map"]["free_space_iou"] <= 1.0
    assert "2/2 goals" in headline(summary) and "SUCCEEDED" in headline(summary)


def test_a_failed_goal_is_named_with_its_reason(built, mission_summary):
    mission = mission_summary({"turtle_0_g0": "SUCCEEDED", "turtle_1_g0": "ABORTED"})
    summary = _summarise(built, mission, code=1)
    assert summary["succeeded"] is False and summary["exit_code"] == EXIT_FAILED
    assert len(summary["failures"]) == 1
    line = summary["failures"][0]
    assert "turtle_1_g0" in line and "ABORTED" in line and "valid plan" in line and "2 attempt" in line
    assert "FAILED" in headline(summary)


def test_orchestrator_problems_and_missing_summary_fail(mission_summary):
    assert failures(None) == ["the goal dispatcher wrote no mission summary"]
    assert failures(None, ["no /map within 90 s"]) == ["no /map within 90 s"]
    refused = MissionSummary.refusal("m.yaml", ["pool[0]: x is missing"])
    assert "pool[0]: x is missing" in failures(refused)[0]
    dropped = mission_summary({"turtle_0_g0": "SUCCEEDED"}, succeeded=False, dropped_agents=["turtle_1"],
                              agents={"turtle_1": {"status": "DEAD", "reason": "move_base silent"}})
    assert failures(dropped) == ["turtle_1 was dropped from the mission: move_base silent"]
    unsent = mission_summary({"turtle_0_g0": "CANCELLED"})
    unsent = dataclasses.replace(unsent, goals=(dataclasses.replace(unsent.goals[0], agent=None, attempts=0,
                                                                     text="mission stopped"),))
    assert failures(unsent) == ["goal turtle_0_g0 (1.0, 2.0) CANCELLED before any robot tried it: mission stopped"]
    vague = mission_summary({"turtle_0_g0": "SUCCEEDED"}, succeeded=False)
    assert failures(vague) == ["the dispatcher reports the mission as failed"]
    assert failures(mission_summary({"turtle_0_g0": "SUCCEEDED"}), dispatcher_code=3) == [
        "the goal dispatcher exited with code 3"]


def test_traces_carry_each_robots_result(demo_plans, mission_summary):
    plans = demo_plans
    mission = mission_summary({"turtle_0_g0": "SUCCEEDED", "turtle_0_g1": "ABORTED", "turtle_1_g0": "SUCCEEDED"})
    traces = build_traces(plans, {"turtle_0": Recording([(0.5, 0.5), (1.0, 0.5)], [])}, mission)
    assert traces["turtle_0"].result == "1/2 goals" and traces["turtle_1"].result == "1/1 goals"
    assert traces["turtle_0"].start == (0.5, 0.5) and traces["turtle_0"].goals == [(2.0, 0.5), (2.0, 1.5)]
    assert traces["turtle_0"].driven == [(0.5, 0.5), (1.0, 0.5)] and traces["turtle_1"].driven == []
    assert build_traces(plans, {}, None)["turtle_1"].result == "no result"


def test_crop_keeps_world_coordinates():
    data = np.full((100, 120), -1, np.int8)
    data[30:50, 40:70] = FREE
    data[30, 40] = 100
    occ = OccupancyMap(data, 0.05, (-3.0, -2.5, 0.0))
    crop = crop_to_known(occ, margin_m=0.25)
    assert crop.data.shape == (20 + 10, 30 + 10)
    x, y = occ.cell_to_world(30, 40)
    assert crop.data[crop.world_to_cell(x, y)] == 100
    assert (crop.data >= 0).sum() == (data >= 0).sum()
    empty = OccupancyMap(np.full((5, 5), -1, np.int8), 0.05)
    assert crop_to_known(empty) is empty


def test_outputs_are_written(built, tmp_path, mission_summary):
    plans = built["plans"]
    mission = mission_summary({f"{p.name}_g{i}": "SUCCEEDED" for p in plans for i in range(len(p.goals))})
    recordings = {p.name: Recording([(p.start.x, p.start.y), (p.goals[0].x, p.goals[0].y)],
                                         [[(p.start.x, p.start.y), (p.goals[0].x, p.goals[0].y)]]) for p in plans}
    summary = _summarise(built, mission, recordings=recordings)
    traces = build_traces(plans, recordings, mission)
    json_path, png_path = write_outputs(str(tmp_path), summary, built["occ"], traces, built["image"])
    with open(json_path, encoding="utf-8") as handle:
        loaded = json.load(handle)
    assert loaded["succeeded"] is True and set(loaded["robots"]) == {"turtle_0", "turtle_1"}
    with open(png_path, "rb") as handle:
        assert handle.read(8) == b"\x89PNG\r\n\x1a\n"
    picture = cv2.imread(png_path)
    assert picture.shape[1] > picture.shape[0] > 300  # three panels side by side
    assert sorted(os.listdir(tmp_path)) == ["mission.png", "summary.json"]  # no temporary files left


def test_graph_dot_is_rqt_graphs_nodes_topics_view():
    publishers = [["/map", ["/map_server"]], ["/turtle_0/cmd_vel", ["/turtle_0/move_base_node"]],
                  ["/rosout", ["/map_server", "/turtle_0/move_base_node"]], ["/clock", ["/simulator"]],
                  ["/turtle_0/odom", ["/simulator"]]]
    subscribers = [["/map", ["/turtle_0/move_base_node", "/run_demo"]], ["/turtle_0/cmd_vel", ["/simulator"]],
                   ["/turtle_0/odom", ["/turtle_0/move_base_node"]]]
    dot = graph_dot(publishers, subscribers)
    assert dot.startswith("digraph ros_graph {") and dot.rstrip().endswith("}")
    assert '"/map_server" -> "/map";' in dot and '"/map" -> "/turtle_0/move_base_node";' in dot
    assert '"/turtle_0/move_base_node" -> "/turtle_0/cmd_vel";' in dot and '"/turtle_0/cmd_vel" -> "/simulator";' in dot
    assert '"/simulator" [shape=ellipse];' in dot and '"/map" [shape=box];' in dot
    assert 'subgraph "cluster_turtle_0"' in dot
    # rqt_graph's "hide debug": no rosout, no clock, and not the demo's own observer node.
    assert "/rosout" not in dot and "/clock" not in dot and "/run_demo" not in dot
    assert dot.count("{") == dot.count("}")


def test_last_attempt_follows_reassigned_goals():
    mission = MissionSummary.from_dict({"mission": "demo", "succeeded": False, "goals": [
        {"goal": "turtle_0_g0", "x": 1.0, "y": 2.0, "history": [
            {"number": 1, "agent": "turtle_0", "start": 0.0, "end": 70.0, "outcome": "ABORTED"},
            {"number": 2, "agent": "turtle_1", "start": 70.0, "end": 90.0, "outcome": "SUCCEEDED"}]},
        {"goal": "turtle_1_g0", "x": 3.0, "y": 0.5, "history": [
            {"number": 1, "agent": "turtle_1", "start": 0.0, "end": 20.0, "outcome": "SUCCEEDED"}]},
        {"goal": "turtle_0_g1", "x": -1.0, "y": 0.0, "history": [
            {"number": 1, "agent": "turtle_0", "start": 70.0, "end": None, "outcome": "LOST"}]}]})
    last = last_attempts(mission)
    assert last["turtle_1"] == ("turtle_0_g0", 1.0, 2.0, "SUCCEEDED")
    assert last["turtle_0"] == ("turtle_0_g1", -1.0, 0.0, "LOST")
    assert last_attempts(None) == {}


def test_ground_truth_is_compared_at_the_generators_working_resolution():
    truth = np.zeros((10, 13), bool)
    truth[:, :6] = True
    reduced = truth_at_work_scale(truth, (5, 6), 2)
    assert reduced.shape == (5, 6) and reduced[:, :3].all() and not reduced[:, 3:].any()
    assert truth_at_work_scale(truth, (10, 13), 1) is truth
    assert truth_at_work_scale(truth, (4, 4), 2) is None


def test_a_served_map_is_compared_cell_by_cell_with_the_true_map(room):
    served = OccupancyMap(room.data.copy(), room.resolution, room.origin)
    served.data[10:20, 10:20] = 100  # 100 of the true free cells lost
    section = served_map_section(served, room, "map_generator")
    free = int((room.data == 0).sum())
    assert section["free_space_iou"] == round((free - 100) / free, 4)
    assert section["made_by"] == "map_generator" and section["free_cells"] == free - 100
