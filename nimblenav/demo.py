"""The demo's ROS-free half: options, the map, the robots and mission files, and the summary.

``run_demo`` (:mod:`nimblenav.ros.demo`) is NimbleNav's main job in one command: an overhead
image becomes map files, two (or N) namespaced TurtleBots start on them, the goal dispatcher
drives each to its goals, and the run ends with ``summary.json`` and ``mission.png`` in the
output folder. Everything here runs without a ROS master, so that it is tested with plain
pytest and the ROS module stays a thin orchestrator:

1. :func:`parse_options` - the command line (bad values fail before anything starts);
2. :func:`overhead_image` - the user's picture, or a generated arena with a hard shadow;
3. :func:`make_map` - the picture through :mod:`nimblenav.mapping.generator` to ``map.pgm/.yaml``;
4. :func:`plan_robots`, :func:`robots_document`, :func:`mission_document` - starts and goals
   (:func:`nimblenav.demo_plan.plan_demo`) in the formats ``nimblenav.fleet`` and the dispatcher read;
5. :func:`demo_launch_xml` - the one launch file the run starts (``multi_turtle.launch`` with
   the generated map and robots), kept in the output folder so the run can be repeated by hand;
6. :func:`summarise`, :func:`failures`, :func:`write_outputs` - what happened, in words and files.

Exit codes of the whole demo: :data:`EXIT_OK` (every goal reached), :data:`EXIT_FAILED` (the
mission ran and some goal failed, or the stack misbehaved), :data:`EXIT_ERROR` (bad input, or
the stack could not start).
"""
from __future__ import annotations

import argparse
import math
import os
import socket
import struct
import xml.dom.minidom
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import cv2
import numpy as np
import yaml

from nimblenav.demo_plan import NoRoomError, RobotPlan, plan_demo
from nimblenav.fleet.burger import BURGER
from nimblenav.fleet.robots_file import robots_document as fleet_robots_document
from nimblenav.io_utils import atomic_write_bytes, atomic_write_text
from nimblenav.mapping.generator import GeneratedMap, GeneratorConfig, generate_map, load_image
from nimblenav.mapping.map_files import OccupancyMap
from nimblenav.mapping.scale import SCALE_SYNTAX, parse_scale
from nimblenav.mission_figure import RobotTrace, path_length, render_mission

EXIT_OK, EXIT_FAILED, EXIT_ERROR = 0, 1, 2
#: Files the demo writes into its output folder (besides logs/ and launch/).
OVERHEAD_PNG, MAP_STEM, ROBOTS_YAML, MISSION_YAML = "overhead.png", "map", "robots.yaml", "mission.yaml"
LAUNCH_FILE, SUMMARY_JSON, MISSION_PNG = "demo.launch", "summary.json", "mission.png"
RVIZ_PNG, GRAPH_DOT = "rviz.png", "ros_graph.dot"
#: Topics and nodes the graph leaves out, as rqt_graph's "hide debug" does; the demo's own
#: observer node is not part of the stack.
GRAPH_HIDDEN_TOPICS = ("/rosout", "/rosout_agg", "/clock")
GRAPH_HIDDEN_NODES = ("/rosout", "/run_demo")
DISPATCHER_SUMMARY = "dispatcher_summary.json"
XY = Tuple[float, float]
#: The generated arena: 4 m across with a 5x5 maze, so corridors are 0.8 m wide. Why not the
#: scene generator's 3 m: its 0.6 m corridors, once segmented, leave a Burger (0.21 m) with its
#: costmap inflation too little room to turn, and move_base's local planner gives up in corners.
ARENA_SIZE_M, MAZE_CELLS = 4.0, 5


class DemoError(ValueError):
    """Input the demo cannot run with; the message says what to change."""


@dataclass(frozen=True)
class DemoOptions:
    """The parsed command line (see :func:`build_parser` for each option's meaning)."""

    image: Optional[str] = None
    scene_seed: int = 0
    arena_size_m: float = ARENA_SIZE_M
    maze_cells: int = MAZE_CELLS
    method: str = "controlled"
    checkpoint: Optional[str] = None
    scale: str = "auto"
    fast: bool = False
    robots: int = 2
    goals_per_robot: int = 2
    plan_seed: int = 0
    rviz: bool = False
    nav: str = "auto"
    sim: str = "lite"
    sim_speed: float = 1.0
    out: str = "out/demo"
    timeout: float = 0.0  # 0: from the goals' distances (mission_timeout)
    goal_timeout: float = 0.0  # 0: per goal, from its distance (goal_timeouts)
    startup_timeout: float = 90.0


def build_parser() -> argparse.ArgumentParser:
    """The ``run_demo`` argument parser (exposed for tests and ``--help``)."""
    p = argparse.ArgumentParser(
        prog="run_demo",
        description="NimbleNav end to end: overhead image -> map files -> map server -> namespaced "
                    "TurtleBots localised with initial poses -> the goal dispatcher drives each to its "
                    "goals. Writes summary.json and mission.png to --out; exit 0 only if every goal "
                    "was reached (1: the mission failed, 2: bad input or the stack did not start).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    src = p.add_argument_group("image and map")
    src.add_argument("--image", help="your own overhead picture (default: a generated arena scene "
                                     "with a hard shadow and a TurtleBot-sized marker)")
    src.add_argument("--scene-seed", "--seed", type=int, default=0, dest="scene_seed",
                     help="seed of the generated arena scene (ignored with --image)")
    src.add_argument("--arena-size", type=float, default=ARENA_SIZE_M, dest="arena_size_m", metavar="M",
                     help="side of the generated arena, metres (ignored with --image)")
    src.add_argument("--maze-cells", type=int, default=MAZE_CELLS,
                     help="maze cells per side of the generated arena (corridor = arena size / cells)")
    src.add_argument("--method", choices=("controlled", "unet"), default="controlled",
                     help="segmentation: the paper's OpenCV pipeline, or the U-Net (needs --checkpoint)")
    src.add_argument("--checkpoint", help="U-Net weights file (from train_unet) for --method unet")
    src.add_argument("--scale", default="auto", help=f"map scale, as generate_map takes it: {SCALE_SYNTAX}")
    src.add_argument("--fast", action="store_true", help="the controlled pipeline's fast path")
    fleet = p.add_argument_group("robots and mission")
    fleet.add_argument("--robots", type=int, default=2, help="number of TurtleBots (turtle_0 ...)")
    fleet.add_argument("--goals-per-robot", type=int, default=2, help="goals each robot is sent")
    fleet.add_argument("--plan-seed", type=int, default=0, help="seed of the start/goal placement")
    fleet.add_argument("--nav", choices=("auto", "ros", "lite"), default="auto",
                       help="navigation stack: Noetic's move_base etc. (ros), NimbleNav's stand-ins "
                            "(lite), or ros where installed (auto)")
    fleet.add_argument("--sim", choices=("lite", "stage"), default="lite",
                       help="NimbleNav's simulator, or stage_ros where installed")
    fleet.add_argument("--sim-speed", type=float, default=1.0,
                       help="simulated time per wall second (lite simulator only)")
    fleet.add_argument("--rviz", action="store_true",
                       help="also start rviz (needs a display; under Xvfb set LIBGL_ALWAYS_SOFTWARE=1)")
    run = p.add_argument_group("run")
    run.add_argument("--out", default="out/demo", help="output folder (map, YAMLs, logs, summary, PNG)")
    run.add_argument("--timeout", type=float, default=0.0,
                     help="whole mission limit, seconds (0: from the goals' distances)")
    run.add_argument("--goal-timeout", type=float, default=0.0,
                     help="the dispatcher's limit per goal, seconds (0: per goal, from its distance)")
    run.add_argument("--startup-timeout", type=float, default=90.0,
                     help="limit for the stack to come up and localise, wall seconds")
    return p


def options_from_args(args: argparse.Namespace) -> DemoOptions:
    """Validate parsed arguments into :class:`DemoOptions`; raise :class:`DemoError` naming the problem."""
    if args.robots < 1:
        raise DemoError(f"--robots must be at least 1, got {args.robots}")
    if args.goals_per_robot < 1:
        raise DemoError(f"--goals-per-robot must be at least 1, got {args.goals_per_robot}")
    for name in ("timeout", "goal_timeout", "startup_timeout", "sim_speed"):
        value = getattr(args, name)
        auto = name in ("timeout", "goal_timeout") and value == 0  # 0 = work it out
        if not (math.isfinite(value) and (value > 0 or auto)):
            raise DemoError(f"--{name.replace('_', '-')} must be a positive number, got {value}")
    if not (math.isfinite(args.arena_size_m) and 1.0 <= args.arena_size_m <= 15.0):
        raise DemoError(f"--arena-size must be between 1 and 15 m, got {args.arena_size_m}")
    if args.maze_cells < 1:
        raise DemoError(f"--maze-cells must be at least 1, got {args.maze_cells}")
    if args.image is not None and not os.path.isfile(args.image):
        raise DemoError(f"--image {args.image}: no such file")
    if args.method == "unet":
        if not args.checkpoint:
            raise DemoError("--method unet needs --checkpoint (the weights train_unet wrote)")
        if not os.path.isfile(args.checkpoint):
            raise DemoError(f"--checkpoint {args.checkpoint}: no such file")
    try:
        parse_scale(args.scale)
    except ValueError as exc:
        raise DemoError(f"--scale: {exc}") from None
    return DemoOptions(image=args.image, scene_seed=args.scene_seed, arena_size_m=args.arena_size_m,
                       maze_cells=args.maze_cells, method=args.method,
                       checkpoint=args.checkpoint, scale=args.scale, fast=args.fast, robots=args.robots,
                       goals_per_robot=args.goals_per_robot, plan_seed=args.plan_seed, rviz=args.rviz,
                       nav=args.nav, sim=args.sim, sim_speed=args.sim_speed,
                       out=os.path.abspath(args.out), timeout=args.timeout,
                       goal_timeout=args.goal_timeout, startup_timeout=args.startup_timeout)


def parse_options(argv: Sequence[str]) -> DemoOptions:
    """Parse and validate the command line; argparse's exit 2 on a malformed one."""
    parser = build_parser()
    args = parser.parse_args(list(argv))
    try:
        return options_from_args(args)
    except DemoError as exc:
        parser.error(str(exc))
        raise  # not reached: parser.error exits


# ------------------------------------------------------------------------------------------
# Image, map, robots, mission


def overhead_image(opts: DemoOptions) -> Tuple[np.ndarray, Dict[str, Any]]:
    """The overhead BGR picture and a description of where it came from (for the summary)."""
    if opts.image:
        try:
            return load_image(opts.image), {"source": "file", "path": os.path.abspath(opts.image)}
        except (OSError, ValueError) as exc:
            raise DemoError(f"--image: {exc}") from None
    from nimblenav.scenes.arena import make_arena_scene

    scene = make_arena_scene(seed=opts.scene_seed, shadow=True, marker=True, arena_size_m=opts.arena_size_m,
                             maze_cells=opts.maze_cells)
    return scene.image, {"source": "generated arena scene (hard shadow, TurtleBot marker)",
                         "seed": opts.scene_seed, "arena_size_m": opts.arena_size_m,
                         "maze_cells": opts.maze_cells, "true_m_per_px": scene.metres_per_pixel,
                         "marker_box": list(scene.marker_box) if scene.marker_box else None,
                         "true_free": scene.free}


def make_map(image: np.ndarray, opts: DemoOptions, out_dir: str) -> GeneratedMap:
    """Segment, scale and write ``<out_dir>/map.pgm`` + ``map.yaml``; DemoError if it cannot."""
    config = GeneratorConfig(method=opts.method, checkpoint=opts.checkpoint, scale=opts.scale,
                             fast=opts.fast, fit="grow")
    try:
        return generate_map(image, config, os.path.join(out_dir, MAP_STEM))
    except (OSError, ValueError, ImportError) as exc:
        hint = ""
        if opts.scale == "auto":
            hint = (" (--scale auto looks for the TurtleBot in the picture; give the scale another way, "
                    "e.g. --scale mpp:0.005 or --scale roi:X,Y,W,H)")
        raise DemoError(f"the map could not be made from the image: {exc}{hint}") from None


def plan_robots(occ: OccupancyMap, opts: DemoOptions) -> List[RobotPlan]:
    """Reachable starts and goals for ``opts.robots`` robots (DemoError if the map has no room)."""
    try:
        return plan_demo(occ, n_robots=opts.robots, goals_per_robot=opts.goals_per_robot, seed=opts.plan_seed)
    except NoRoomError as exc:
        raise DemoError(f"{exc}; try fewer --robots or --goals-per-robot, or another image") from None


def _r(value: float) -> float:
    return round(float(value), 3)


def robots_document(plans: Sequence[RobotPlan]) -> Dict[str, Any]:
    """The robots YAML ``multi_turtle.launch robots:=`` reads (:mod:`nimblenav.fleet.robots_file`)."""
    return fleet_robots_document([p.robot for p in plans])


def goal_timeouts(plans: Sequence[RobotPlan], fixed: float = 0.0) -> Dict[str, float]:
    """The dispatcher's limit for each goal (by id): ``fixed`` if given, else from its distance.

    Why from the distance: a goal 25 m away on a user's large map needs two minutes at a
    Burger's 0.22 m/s, a goal in the arena twenty seconds. The limit is 30 s plus three times
    the straight-line time from the farthest start or goal of the mission (paths wind,
    recoveries take time, goals get reassigned), at least 60 s.
    """
    poses = [(p.start.x, p.start.y) for p in plans] + [(g.x, g.y) for p in plans for g in p.goals]
    out: Dict[str, float] = {}
    for plan in plans:
        for i, goal in enumerate(plan.goals):
            # From the farthest pose any robot may come from: the dispatcher may hand the goal
            # to another robot when its own fails.
            travel = max(_distance(q, (goal.x, goal.y)) for q in poses) / BURGER.max_linear
            out[f"{plan.name}_g{i}"] = float(fixed) if fixed > 0 else round(max(60.0, 30.0 + 3.0 * travel), 1)
    return out


def mission_timeout(plans: Sequence[RobotPlan], timeouts: Mapping[str, float], fixed: float = 0.0) -> float:
    """The whole mission's limit: ``fixed`` if given, else twice the busiest robot's goal limits
    plus a minute (room for a failed goal to be retried and handed to another robot)."""
    if fixed > 0:
        return float(fixed)
    busiest = max(sum(timeouts[f"{p.name}_g{i}"] for i in range(len(p.goals))) for p in plans)
    return round(60.0 + 2.0 * busiest, 1)


def mission_document(plans: Sequence[RobotPlan], timeouts: Mapping[str, float], name: str = "demo") -> Dict[str, Any]:
    """The goal dispatcher's mission: each robot's own goals in order (nimblenav.mission's format),
    each with its own ``timeout_s``.

    ``reassign_waypoints`` lets another robot finish a goal its robot could not reach: the
    dispatcher's cooperative behaviour, which the summary then shows.
    """
    return {"name": name, "frame_id": "map", "goal_timeout_s": float(max(timeouts.values())), "max_attempts": 2,
            "reassign_waypoints": True, "agents": [p.name for p in plans],
            "waypoints": {p.name: [{"id": f"{p.name}_g{i}", "x": _r(g.x), "y": _r(g.y), "yaw": _r(g.yaw),
                                    "timeout_s": timeouts[f"{p.name}_g{i}"]}
                                   for i, g in enumerate(p.goals)] for p in plans}}


def dump_yaml(path: str, doc: Mapping[str, Any], header: str = "") -> str:
    """Write ``doc`` as block YAML (with an optional comment header) atomically; return the path."""
    text = yaml.safe_dump(dict(doc), sort_keys=False, default_flow_style=None, width=120)
    atomic_write_text(path, (header.rstrip() + "\n" if header else "") + text)
    return path


def write_png(path: str, image: np.ndarray) -> str:
    """Encode ``image`` (BGR or grey) as PNG and write it atomically."""
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise ValueError(f"could not encode {path} as PNG")
    atomic_write_bytes(path, buf.tobytes())
    return path


def free_port() -> int:
    """A TCP port free on this computer now, for the demo's own ROS master.

    Why: a ``roscore`` already running (on 11311, or rostest's) must not see the demo's nodes,
    nor the demo its. The OS picks the port; the small window before roslaunch binds it is
    covered by the caller retrying on a failed start.
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def demo_launch_xml(map_yaml: str, robots_yaml: str, launch_dir: str, opts: DemoOptions) -> str:
    """The demo's launch file: ``multi_turtle.launch`` with the generated map and robots.

    Kept in the output folder so that ``roslaunch <out>/demo.launch`` brings the same stack up
    again by hand. ``--sim-speed`` becomes the lite simulator's ``real_time_factor``.
    """
    root = ET.Element("launch")
    root.append(ET.Comment(" Generated by nimblenav.demo (run_demo); the mission is mission.yaml "))
    if opts.sim == "lite" and opts.sim_speed != 1.0:
        ET.SubElement(root, "param", {"name": "/simulator/real_time_factor", "value": f"{opts.sim_speed:g}"})
    inc = ET.SubElement(root, "include", {"file": "$(find nimblenav)/launch/multi_turtle.launch"})
    for key, value in (("map", map_yaml), ("robots", robots_yaml), ("nav", opts.nav), ("sim", opts.sim),
                       ("rviz", "true" if opts.rviz else "false"), ("out_dir", launch_dir)):
        ET.SubElement(inc, "arg", {"name": key, "value": value})
    pretty = xml.dom.minidom.parseString(ET.tostring(root, encoding="unicode")).toprettyxml(indent="  ")
    return '<?xml version="1.0"?>\n' + pretty.split("\n", 1)[1]


def free_display(first: int = 90, last: int = 200) -> int:
    """An X display number with no lock file and no socket: where the demo's own Xvfb can run."""
    for n in range(first, last):
        if not (os.path.exists(f"/tmp/.X{n}-lock") or os.path.exists(f"/tmp/.X11-unix/X{n}")):
            return n
    raise DemoError(f"no free X display between :{first} and :{last - 1} for Xvfb")


def read_xwd(path: str) -> np.ndarray:
    """An XWD image (Xvfb's ``-fbdir`` framebuffer, 24/32 bpp TrueColor) as RGB uint8 (H, W, 3).

    Why: headless rviz has no screenshot command, but Xvfb keeps its screen in this file, so the
    demo's rviz view is saved without ImageMagick or xwd.
    """
    with open(path, "rb") as handle:
        data = handle.read()
    if len(data) < 100:
        raise ValueError(f"{path}: too short for an XWD header")
    header = struct.unpack(">25I", data[:100])
    header_size, version, width, height = header[0], header[1], header[4], header[5]
    byte_order, bits_per_pixel, bytes_per_line, ncolors = header[7], header[11], header[12], header[19]
    if version != 7 or bits_per_pixel != 32:
        raise ValueError(f"{path}: only XWD version 7 with 32 bits per pixel is read "
                         f"(got version {version}, {bits_per_pixel} bpp)")
    offset = header_size + ncolors * 12
    if len(data) < offset + bytes_per_line * height:
        raise ValueError(f"{path}: {len(data)} bytes, fewer than its {width}x{height} header says")
    pixels = np.frombuffer(data, np.uint8, count=bytes_per_line * height, offset=offset)
    quads = pixels.reshape(height, bytes_per_line)[:, :width * 4].reshape(height, width, 4)
    # LSBFirst (0): bytes are B, G, R, X; MSBFirst (1): X, R, G, B.
    order = [2, 1, 0] if byte_order == 0 else [1, 2, 3]
    return quads[:, :, order].copy()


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


# ------------------------------------------------------------------------------------------
# What happened


@dataclass
class Recording:
    """What the ROS side saw of one robot: its ground-truth path, first plan per goal, collisions."""

    driven: List[XY]
    plans: List[List[XY]]
    collisions: Optional[int] = None


def build_traces(plans: Sequence[RobotPlan], recordings: Mapping[str, Recording],
                 mission_summary: Optional[Mapping[str, Any]]) -> Dict[str, RobotTrace]:
    """The figure's traces: start, goals, plans and driven path per robot, with its result."""
    per_agent: Dict[str, List[Mapping[str, Any]]] = {}
    for goal in (mission_summary or {}).get("goals", []):
        per_agent.setdefault(str(goal.get("agent")), []).append(goal)
    traces = {}
    for plan in plans:
        rec = recordings.get(plan.name, Recording([], []))
        own = per_agent.get(plan.name, [])
        ok = sum(1 for g in own if g.get("result") == "SUCCEEDED")
        result = f"{ok}/{len(own)} goals" if own else ("0 goals" if mission_summary else "no result")
        traces[plan.name] = RobotTrace(start=(plan.start.x, plan.start.y),
                                       goals=[(g.x, g.y) for g in plan.goals],
                                       planned=[list(p) for p in rec.plans], driven=list(rec.driven),
                                       result=result)
    return traces


def _distance(a: XY, b: XY) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def last_attempts(mission_summary: Optional[Mapping[str, Any]]) -> Dict[str, Tuple[str, float, float, str]]:
    """Per agent, the goal of its latest attempt: (goal id, x, y, outcome), from the attempt history."""
    latest: Dict[str, Tuple[float, Tuple[str, float, float, str]]] = {}
    for goal in (mission_summary or {}).get("goals", []):
        for attempt in goal.get("history") or []:
            agent, end = attempt.get("agent"), attempt.get("end")
            when = float(end if end is not None else attempt.get("start") or 0.0)
            if agent is not None and (agent not in latest or when >= latest[agent][0]):
                latest[agent] = (when, (str(goal.get("goal")), float(goal.get("x")), float(goal.get("y")),
                                        str(attempt.get("outcome"))))
    return {agent: info for agent, (_when, info) in latest.items()}


def summarise(opts: DemoOptions, image_info: Mapping[str, Any], generated: GeneratedMap,
              occ: OccupancyMap, plans: Sequence[RobotPlan], recordings: Mapping[str, Recording],
              mission_summary: Optional[Mapping[str, Any]], dispatcher_code: Optional[int],
              problems: Sequence[str], timings: Mapping[str, float], nav: str = "") -> Dict[str, Any]:
    """The run's ``summary.json``: inputs, map, per-robot paths, the dispatcher's summary, verdict.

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
        "map": {"yaml": generated.yaml_path, "image": generated.image_path,
                "width": occ.width, "height": occ.height, "resolution": occ.resolution,
                "origin": [_r(v) for v in occ.origin],
                "free_cells": int((occ.data == 0).sum()), "occupied_cells": int((occ.data == 100).sum()),
                "m_per_px": generated.scale.m_per_px, "scale_source": generated.scale.source,
                "summary": generated.summary()},
        "nav": nav,
        "sim": opts.sim,
        "stack": stack_label(nav, opts.sim),
        "robots": robots,
        "dispatcher_exit_code": dispatcher_code,
        "mission": dict(mission_summary) if mission_summary is not None else None,
        "timings_s": {k: round(float(v), 2) for k, v in timings.items()},
    }
    if "true_m_per_px" in image_info:  # a generated scene: the exact truth is known
        summary["map"]["scale_error_pct"] = round(
            100.0 * (generated.scale.m_per_px / image_info["true_m_per_px"] - 1.0), 2)
    truth = image_info.get("true_free")
    if truth is not None and np.shape(truth) == generated.mask.shape:
        union = np.logical_or(truth, generated.mask).sum()
        summary["map"]["free_space_iou"] = round(float(np.logical_and(truth, generated.mask).sum() / union), 4) \
            if union else None
    found = failures(summary, problems)
    summary["failures"] = found
    summary["succeeded"] = not found
    summary["exit_code"] = EXIT_OK if not found else EXIT_FAILED
    return summary


def failures(summary: Mapping[str, Any], problems: Sequence[str] = ()) -> List[str]:
    """Every reason the run did not succeed, one plain sentence each (empty when it did)."""
    out = list(problems)
    mission = summary.get("mission")
    if mission is None:
        if not out:
            out.append("the goal dispatcher wrote no mission summary")
        return out
    if mission.get("refused"):
        out.append("the dispatcher refused the mission: " + "; ".join(mission.get("problems") or []))
        return out
    for goal in mission.get("goals", []):
        if goal.get("result") != "SUCCEEDED":
            text = f": {goal['text']}" if goal.get("text") else ""
            who = (f"for {goal['agent']} after {goal.get('attempts')} attempt(s)" if goal.get("agent")
                   else "before any robot tried it")
            out.append(f"goal {goal.get('goal')} ({goal.get('x')}, {goal.get('y')}) {goal.get('result')} {who}{text}")
    for name in mission.get("dropped_agents") or []:
        reason = (mission.get("agents") or {}).get(name, {}).get("reason") or "lost"
        out.append(f"{name} was dropped from the mission: {reason}")
    if mission.get("stopped_reason"):
        out.append(f"the mission was stopped: {mission['stopped_reason']}")
    if not mission.get("succeeded") and len(out) == len(problems):
        out.append("the dispatcher reports the mission as failed")
    code = summary.get("dispatcher_exit_code")
    if code not in (None, 0) and not out:
        out.append(f"the goal dispatcher exited with code {code}")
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
                  traces: Mapping[str, RobotTrace], image: np.ndarray) -> Tuple[str, str]:
    """``summary.json`` and ``mission.png`` into ``out_dir`` (each atomically); returns both paths."""
    import json

    png = render_mission(os.path.join(out_dir, MISSION_PNG), crop_to_known(occ), dict(traces), image,
                         title=headline(summary))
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
            + (f" - {summary['stack']}" if summary.get("stack") else ""))
