"""What a demo run did, in words, files and a picture: ``summary.json``, ``mission.png``, the ROS graph.

:func:`summarise` gathers the inputs, the map, each robot's recorded path and the dispatcher's
mission summary into the run's summary; :func:`failures` says in plain sentences why a run did
not succeed; :func:`write_outputs` writes the summary and the figure atomically.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from nimblenav.demo.figure import RobotTrace, path_length, render_mission
from nimblenav.demo.options import EXIT_FAILED, EXIT_OK, MISSION_PNG, SUMMARY_JSON, DemoOptions
from nimblenav.demo.plan import XY, RobotPlan, _distance, _r
from nimblenav.io_utils import atomic_write_text
from nimblenav.mapping.generator import GeneratedMap
from nimblenav.mapping.map_files import OccupancyMap
from nimblenav.mission.summary import GoalRecord, MissionSummary

#: Topics and nodes the graph leaves out, as rqt_graph's "hide debug" does; the demo's own
#: observer node is not part of the stack.
GRAPH_HIDDEN_TOPICS = ("/rosout", "/rosout_agg", "/clock")

GRAPH_HIDDEN_NODES = ("/rosout", "/run_demo")

def graph_dot(publishers: Sequence[Sequence[Any]], subscribers: Sequence[Sequence[Any]],
              hidden_topics: Sequence[str] = GRAPH_HIDDEN_TOPICS,
              hidden_nodes: Sequence[str] = GRAPH_HIDDEN_NODES) -> str:
    """The running ROS graph as Graphviz DOT, drawn as rqt_graph's "Nodes/Topics" view (the
    paper's Fig. 13): nodes as ellipses, topics as boxes, publish and subscribe edges, one
    cluster per robot namespace.

    ``publishers`` and ``subscribers`` are the master's ``getSystemState()`` lists:
    ``[[topic, [node, ...]], ...]``.
    """
    edges: List[Tuple[str, str]] = []
    topics: set = set()
    nodes: set = set()
    for entries, outgoing in ((publishers, True), (subscribers, False)):
        for topic, names in entries:
            if topic in hidden_topics:
                continue
            for node in names:
                if node in hidden_nodes:
                    continue
                topics.add(topic)
                nodes.add(node)
                edges.append((node, topic) if outgoing else (topic, node))

    def ns_of(name: str) -> str:
        parts = name.strip("/").split("/")
        return parts[0] if len(parts) > 1 else ""

    def quoted(name: str) -> str:
        return '"' + name.replace('"', '\\"') + '"'

    groups: Dict[str, List[str]] = {}
    for name in sorted(nodes | topics):
        groups.setdefault(ns_of(name), []).append(name)
    lines = ["digraph ros_graph {", "  rankdir=LR;", "  node [fontsize=10];"]
    for ns, members in sorted(groups.items()):
        indent = "  "
        if ns:
            lines += [f"  subgraph {quoted('cluster_' + ns)} {{", f"    label={quoted('/' + ns)};"]
            indent = "    "
        for name in members:
            shape = "ellipse" if name in nodes else "box"
            lines.append(f"{indent}{quoted(name)} [shape={shape}];")
        if ns:
            lines.append("  }")
    for a, b in sorted(set(edges)):
        lines.append(f"  {quoted(a)} -> {quoted(b)};")
    lines.append("}")
    return "\n".join(lines) + "\n"

@dataclass
class Recording:
    """What the ROS side saw of one robot: its ground-truth path, first plan per goal, collisions."""

    driven: List[XY]
    plans: List[List[XY]]
    collisions: Optional[int] = None

def build_traces(plans: Sequence[RobotPlan], recordings: Mapping[str, Recording],
                 mission_summary: Optional[MissionSummary]) -> Dict[str, RobotTrace]:
    """The figure's traces: start, goals, plans and driven path per robot, with its result."""
    per_agent: Dict[str, List[GoalRecord]] = {}
    for goal in mission_summary.goals if mission_summary is not None else ():
        per_agent.setdefault(str(goal.agent), []).append(goal)
    traces = {}
    for plan in plans:
        rec = recordings.get(plan.name, Recording([], []))
        own = per_agent.get(plan.name, [])
        ok = sum(1 for g in own if g.succeeded)
        result = f"{ok}/{len(own)} goals" if own else ("0 goals" if mission_summary else "no result")
        traces[plan.name] = RobotTrace(start=(plan.start.x, plan.start.y),
                                       goals=[(g.x, g.y) for g in plan.goals],
                                       planned=[list(p) for p in rec.plans], driven=list(rec.driven),
                                       result=result)
    return traces

def last_attempts(mission_summary: Optional[MissionSummary]) -> Dict[str, Tuple[str, float, float, str]]:
    """Per agent, the goal of its latest attempt: (goal id, x, y, outcome), from the attempt history."""
    latest: Dict[str, Tuple[float, Tuple[str, float, float, str]]] = {}
    for goal in mission_summary.goals if mission_summary is not None else ():
        for attempt in goal.history:
            when = attempt.end if attempt.end is not None else attempt.start
            if attempt.agent not in latest or when >= latest[attempt.agent][0]:
                latest[attempt.agent] = (when, (goal.goal, goal.x, goal.y, str(attempt.outcome)))
    return {agent: info for agent, (_when, info) in latest.items()}

def map_section(generated: GeneratedMap, occ: OccupancyMap, image_info: Mapping[str, Any]) -> Dict[str, Any]:
    """The summary's ``map``: files, size, scale and how it was made; against the truth where known."""
    section: Dict[str, Any] = {
        "yaml": generated.yaml_path, "image": generated.image_path, **_grid_counts(occ),
        "m_per_px": generated.scale.m_per_px, "scale_source": generated.scale.source,
        "summary": generated.summary(), "made_by": dict(generated.provenance)}  # as the YAML's nimblenav: says
    if "true_m_per_px" in image_info:  # a generated scene: the exact truth is known
        section["scale_error_pct"] = round(100.0 * (generated.scale.m_per_px / image_info["true_m_per_px"] - 1.0), 2)
    truth = image_info.get("true_free")
    if truth is not None:
        truth = truth_at_work_scale(np.asarray(truth, bool), generated.mask.shape, generated.work_scale)
    if truth is not None:
        section["free_space_iou"] = _iou(truth, generated.mask)
    return section


def served_map_section(occ: OccupancyMap, truth: OccupancyMap, made_by: str) -> Dict[str, Any]:
    """The summary's ``map`` for a map served live (``--uav``): compared cell by cell with the true map."""
    section: Dict[str, Any] = {**_grid_counts(occ), "made_by": made_by}
    if occ.data.shape == truth.data.shape and abs(occ.resolution - truth.resolution) < 1e-6:  # float32 on the wire
        section["free_space_iou"] = _iou(occ.data == 0, truth.data == 0)
    return section


def _grid_counts(occ: OccupancyMap) -> Dict[str, Any]:
    return {"width": occ.width, "height": occ.height, "resolution": occ.resolution,
            "origin": [_r(v) for v in occ.origin], "free_cells": int((occ.data == 0).sum()),
            "occupied_cells": int((occ.data == 100).sum())}


def _iou(a: np.ndarray, b: np.ndarray) -> Optional[float]:
    union = np.logical_or(a, b).sum()
    return round(float(np.logical_and(a, b).sum() / union), 4) if union else None


def summarise(opts: DemoOptions, image_info: Mapping[str, Any], map_info: Mapping[str, Any],
              plans: Sequence[RobotPlan], recordings: Mapping[str, Recording],
              mission_summary: Optional[MissionSummary], dispatcher_code: Optional[int],
              problems: Sequence[str], timings: Mapping[str, float], nav: str = "") -> Dict[str, Any]:
    """The run's ``summary.json``: inputs, map (``map_info``: :func:`map_section`), per-robot paths,
    the dispatcher's summary, verdict.

    ``problems`` are failures the orchestrator saw itself (stack did not start, localisation not
    confirmed, dispatcher timed out); :func:`failures` adds the mission's own.
    """
    robots: Dict[str, Any] = {}
    last = last_attempts(mission_summary)
    for plan in plans:
        rec = recordings.get(plan.name, Recording([], []))
        final = rec.driven[-1] if rec.driven else None
        # The goal this robot worked on last (another robot's, if the dispatcher reassigned one).
        goal_id, gx, gy, outcome = last.get(plan.name, (f"{plan.name}_g{len(plan.goals) - 1}", plan.goals[-1].x,
                                                        plan.goals[-1].y, None))
        last_goal = (gx, gy)
        robots[plan.name] = {
            "start": [_r(plan.start.x), _r(plan.start.y), _r(plan.start.yaw)],
            "goals": [[_r(g.x), _r(g.y), _r(g.yaw)] for g in plan.goals],
            "driven_m": _r(path_length(rec.driven)),
            "planned_m": [_r(path_length(p)) for p in rec.plans],
            "pose_samples": len(rec.driven),
            "final_xy": [_r(final[0]), _r(final[1])] if final else None,
            "last_goal": goal_id,
            "last_goal_outcome": outcome,
            "final_distance_to_last_goal_m": _r(_distance(final, last_goal)) if final else None,
            "collisions": rec.collisions,
        }
    info = {k: v for k, v in image_info.items() if k != "true_free"}
    summary: Dict[str, Any] = {
        "succeeded": False,
        "exit_code": EXIT_FAILED,
        "failures": [],
        "options": asdict(opts),
        "image": info,
        "map": dict(map_info),
        "nav": nav,
        "sim": opts.sim,
        "stack": stack_label(nav, opts.sim) + (f", each robot on its own host ({opts.hosts} namespace hosts "
                                               "+ base station)" if opts.hosts else ""),
        "robots": robots,
        "dispatcher_exit_code": dispatcher_code,
        "mission": mission_summary.to_dict() if mission_summary is not None else None,
        "timings_s": {k: round(float(v), 2) for k, v in timings.items()},
    }
    found = failures(mission_summary, problems, dispatcher_code)
    summary["failures"] = found
    summary["succeeded"] = not found
    summary["exit_code"] = EXIT_OK if not found else EXIT_FAILED
    return summary

def truth_at_work_scale(truth: np.ndarray, shape: Tuple[int, ...], factor: int) -> Optional[np.ndarray]:
    """The ground-truth free mask at the resolution the generator segmented at (``factor``: its
    ``work_scale``; the frame was reduced by an f x f box mean, dropping the last rows and columns
    that do not fill a block): each block free where most of it is. None if the shapes cannot match."""
    if factor > 1:
        h, w = truth.shape[0] // factor, truth.shape[1] // factor
        truth = truth[:h * factor, :w * factor].reshape(h, factor, w, factor).mean(axis=(1, 3)) > 0.5
    return truth if truth.shape == tuple(shape) else None


def failures(mission: Optional[MissionSummary], problems: Sequence[str] = (),
             dispatcher_code: Optional[int] = None) -> List[str]:
    """Every reason the run did not succeed, one plain sentence each (empty when it did).

    ``problems`` are what the demo saw itself; ``mission`` the dispatcher's summary, if it wrote one.
    """
    out = list(problems)
    if mission is None:
        if not out:
            out.append("the goal dispatcher wrote no mission summary")
        return out
    if mission.refused:
        out.append("the dispatcher refused the mission: " + "; ".join(mission.problems))
        return out
    for goal in mission.goals:
        if not goal.succeeded:
            text = f": {goal.text}" if goal.text else ""
            who = f"for {goal.agent} after {goal.attempts} attempt(s)" if goal.agent else "before any robot tried it"
            out.append(f"goal {goal.goal} ({goal.x}, {goal.y}) {goal.result} {who}{text}")
    for name in mission.dropped_agents:
        agent = mission.agents.get(name)
        out.append(f"{name} was dropped from the mission: {(agent.reason if agent else None) or 'lost'}")
    if mission.stopped_reason:
        out.append(f"the mission was stopped: {mission.stopped_reason}")
    if not mission.succeeded and len(out) == len(problems):
        out.append("the dispatcher reports the mission as failed")
    if dispatcher_code not in (None, 0) and not out:
        out.append(f"the goal dispatcher exited with code {dispatcher_code}")
    return out


def crop_to_known(occ: OccupancyMap, margin_m: float = 0.5) -> OccupancyMap:
    """The part of the map that is not unknown, plus ``margin_m``, with its origin moved to match.

    Why: the generated map is an arena of a few metres inside a 19.2 m canvas of unknown; the
    figure must show the arena, not the canvas. Returns ``occ`` itself when all of it is unknown.
    """
    rows, cols = np.nonzero(occ.data >= 0)
    if rows.size == 0:
        return occ
    pad = int(math.ceil(margin_m / occ.resolution))
    r0, r1 = max(0, rows.min() - pad), min(occ.height, rows.max() + 1 + pad)
    c0, c1 = max(0, cols.min() - pad), min(occ.width, cols.max() + 1 + pad)
    origin = (occ.origin[0] + c0 * occ.resolution, occ.origin[1] + r0 * occ.resolution, occ.origin[2])
    return OccupancyMap(occ.data[r0:r1, c0:c1].copy(), occ.resolution, origin, occ.spec)

def write_outputs(out_dir: str, summary: Mapping[str, Any], occ: OccupancyMap,
                  traces: Mapping[str, RobotTrace], image: np.ndarray,
                  first_map: Optional[OccupancyMap] = None) -> Tuple[str, str]:
    """``summary.json`` and ``mission.png`` into ``out_dir`` (each atomically); returns both paths.
    ``first_map``: the map a later capture replaced (shown beside the final one)."""
    png = render_mission(os.path.join(out_dir, MISSION_PNG), crop_to_known(occ), dict(traces), image,
                         title=headline(summary),
                         first_map=crop_to_known(first_map) if first_map is not None else None)
    path = os.path.join(out_dir, SUMMARY_JSON)
    atomic_write_text(path, json.dumps(summary, indent=2, default=_json_default) + "\n")
    return path, png

def _json_default(value: Any) -> Any:
    if isinstance(value, (np.integer, np.floating)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)

def stack_label(nav: str, sim: str) -> str:
    """Which navigation stack and simulator ran, in words (summary, log and picture say it)."""
    navs = {"ros": "real move_base (navfn + TrajectoryPlannerROS)", "lite": "NimbleNav's move_base stand-in"}
    sims = {"stage": "Stage", "lite": "NimbleNav's simulator", "none": "real robots"}
    return f"{navs.get(nav, nav or '?')} on {sims.get(sim, sim)}"

def headline(summary: Mapping[str, Any]) -> str:
    """One line: how many goals were reached by how many robots, on which stack, and the verdict."""
    mission = summary.get("mission") or {}
    total, ok = mission.get("goals_total", 0), mission.get("goals_succeeded", 0)
    verdict = "SUCCEEDED" if summary.get("succeeded") else "FAILED"
    return (f"NimbleNav demo {verdict}: {ok}/{total} goals, {len(summary.get('robots', {}))} robots"
            + (f", {mission.get('wall_s')} s" if mission.get("wall_s") is not None else "")
            + (f" - {summary['stack']}" if summary.get("stack") else "")
            + _made_by(summary))


def _made_by(summary: Mapping[str, Any]) -> str:
    """`` - map by <method> (<checkpoint>)``: which segmentation made the map the robots drove on."""
    made = (summary.get("map") or {}).get("made_by")
    if not isinstance(made, Mapping) or not made.get("method"):
        return ""
    weights = f" ({made['checkpoint']})" if made.get("checkpoint") else ""
    return f" - map by {made['method']}{weights}"
