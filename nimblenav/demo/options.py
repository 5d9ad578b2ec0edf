"""The demo's command line: :class:`DemoOptions`, checked before anything starts, and its exit codes."""
from __future__ import annotations

import argparse
import math
import os
from dataclasses import dataclass
from typing import Optional, Sequence

from nimblenav.mapping.scale import SCALE_SYNTAX, parse_scale
from nimblenav.segmentation.controlled import MAP_RULES, SIGMA_RULES

EXIT_OK, EXIT_FAILED, EXIT_ERROR = 0, 1, 2

#: Exit status after Ctrl-C or SIGTERM (the shell's 128 + SIGINT).
EXIT_INTERRUPTED = 130

#: Files the demo writes into its output folder (besides logs/ and launch/).
OVERHEAD_PNG, MAP_STEM, ROBOTS_YAML, MISSION_YAML = "overhead.png", "map", "robots.yaml", "mission.yaml"
LAUNCH_FILE, FLEET_LAUNCH, SUMMARY_JSON, MISSION_PNG = "demo.launch", "fleet.launch", "summary.json", "mission.png"
RVIZ_PNG, GRAPH_DOT, DISPATCHER_SUMMARY = "rviz.png", "ros_graph.dot", "dispatcher_summary.json"

#: The generated arena: 4 m across with a 5x5 maze, so corridors are 0.8 m wide. Why not the
#: scene generator's 3 m: its 0.6 m corridors, once segmented, leave a Burger (0.21 m) with its
#: costmap inflation too little room to turn, and move_base's local planner gives up in corners.
ARENA_SIZE_M, MAZE_CELLS = 4.0, 5

#: The generated road scene --method unet maps when no --image is given: a Massachusetts-style
#: tile (nimblenav.scenes.roads) of this many pixels, declared at this ground sample distance.
#: Why 0.1 m/px and not the tiles' 1 m/px: at TurtleBot scale (a model town 16 m across) its
#: 6-26 px roads are 0.6-2.6 m wide, room for a Burger, and goals are a minute's drive apart.
ROAD_SCENE_PX, ROAD_SCENE_M_PER_PX = 160, 0.1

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
    map_rule: str = "refined"  # the controlled pipeline's (ControlledParams.map_rule)
    sigma_rule: str = "opencv"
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
    uav: bool = False  # fly the fake vehicle and its simulated camera: the map comes from its captures
    hosts: int = 0  # each robot's nodes on a network-namespace host of its own (nimblenav.hosts)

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
                                     "with a hard shadow and a TurtleBot-sized marker; with --method unet "
                                     f"a generated road scene, {ROAD_SCENE_PX} px at {ROAD_SCENE_M_PER_PX} m/px)")
    src.add_argument("--scene-seed", "--seed", type=int, default=0, dest="scene_seed",
                     help="seed of the generated arena scene (ignored with --image)")
    src.add_argument("--arena-size", type=float, default=ARENA_SIZE_M, dest="arena_size_m", metavar="M",
                     help="side of the generated arena, metres (ignored with --image)")
    src.add_argument("--maze-cells", type=int, default=MAZE_CELLS,
                     help="maze cells per side of the generated arena (corridor = arena size / cells)")
    src.add_argument("--uav", action="store_true",
                     help="the whole loop: the fake drone takes off, its simulated camera photographs the "
                          "generated arena, the map and the robots' poses come from that picture (scale from "
                          "the flight's GSD), and a second capture after a new obstacle updates every robot's map")
    src.add_argument("--method", choices=("controlled", "unet"), default="controlled",
                     help="segmentation: the paper's OpenCV pipeline, or the U-Net (roads = free)")
    src.add_argument("--checkpoint", help="U-Net weights file (from train_unet) for --method unet (default: "
                                          "the one that ships with NimbleNav, trained on generated road scenes)")
    src.add_argument("--scale", default="auto", help=f"map scale, as generate_map takes it: {SCALE_SYNTAX}")
    src.add_argument("--fast", action="store_true", help="the controlled pipeline's fast path")
    src.add_argument("--map-rule", choices=MAP_RULES, default="refined",
                     help="controlled map: refined (shadow-invariant) or paper (the paper's literal Otsu map)")
    src.add_argument("--sigma-rule", choices=SIGMA_RULES, default="opencv",
                     help="controlled blurs' sigma: opencv (8.6, what the paper's code ran) or paper (7.8, "
                          "its printed formula)")
    fleet = p.add_argument_group("robots and mission")
    fleet.add_argument("--robots", type=int, default=None, help="number of TurtleBots (turtle_0 ...; default 2, "
                       "or --hosts' N)")
    fleet.add_argument("--hosts", type=int, default=0, metavar="N",
                       help="run each robot's nodes on a host of its own: N network namespaces with an sshd each, "
                            "joined to a base station (master, map, simulator, dispatcher) and started through "
                            "roslaunch's <machine>, as on real robots; N robots; needs root; 0 = one host")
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
    if args.hosts:
        _check_hosts(args)
    args.robots = args.robots if args.robots is not None else (args.hosts or 2)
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
    _check_sources(args)
    try:
        parse_scale(args.scale)
    except ValueError as exc:
        raise DemoError(f"--scale: {exc}") from None
    if args.uav:
        _check_uav(args)
    return DemoOptions(image=args.image, scene_seed=args.scene_seed, arena_size_m=args.arena_size_m,
                       maze_cells=args.maze_cells, method=args.method,
                       checkpoint=args.checkpoint, scale=args.scale, fast=args.fast, map_rule=args.map_rule,
                       sigma_rule=args.sigma_rule, robots=args.robots,
                       goals_per_robot=args.goals_per_robot, plan_seed=args.plan_seed, rviz=args.rviz,
                       nav=args.nav, sim=args.sim, sim_speed=args.sim_speed,
                       out=os.path.abspath(args.out), timeout=args.timeout,
                       goal_timeout=args.goal_timeout, startup_timeout=args.startup_timeout, uav=args.uav,
                       hosts=args.hosts)

def _check_sources(args: argparse.Namespace) -> None:
    """The picture, the segmentation and its weights exist and go together."""
    if args.image is not None and not os.path.isfile(args.image):
        raise DemoError(f"--image {args.image}: no such file")
    if args.checkpoint and args.method != "unet":
        raise DemoError("--checkpoint is the U-Net's weights: it needs --method unet")
    if args.checkpoint and not os.path.isfile(args.checkpoint):
        raise DemoError(f"--checkpoint {args.checkpoint}: no such file")
    if args.method != "controlled" and (args.map_rule, args.sigma_rule) != ("refined", "opencv"):
        raise DemoError(f"--map-rule and --sigma-rule choose the controlled pipeline's map, not --method {args.method}")


def _check_hosts(args: argparse.Namespace) -> None:
    """``--hosts N``: one host per robot, made here (root), and the stand-ins' or real nodes on them."""
    from nimblenav.hosts import can_make_namespaces

    if args.hosts < 0:
        raise DemoError(f"--hosts must be 0 (one host) or the number of robot hosts, got {args.hosts}")
    if args.robots is not None and args.robots != args.hosts:
        raise DemoError(f"--hosts {args.hosts} puts one robot on each host: leave out --robots or give "
                        f"--robots {args.hosts}")
    if args.uav or args.rviz:
        raise DemoError("--hosts is not tried with --uav or --rviz yet: run those on one host")
    why = can_make_namespaces()
    if why:
        raise DemoError(f"--hosts: {why}")


def _check_uav(args: argparse.Namespace) -> None:
    """``--uav`` photographs the generated arena with the simulated camera and scales by the GSD."""
    if args.image is not None:
        raise DemoError("--uav photographs the generated arena with its simulated camera: leave out --image")
    if args.method != "controlled":
        raise DemoError("--uav maps its capture with the controlled pipeline: leave out --method")
    if args.scale != "auto":
        raise DemoError("--uav scales each capture by its ground sample distance: leave out --scale")
    if args.sim != "lite":
        raise DemoError("--uav needs --sim lite (Stage's world is a map file; the uav map is live)")


def parse_options(argv: Sequence[str]) -> DemoOptions:
    """Parse and validate the command line; argparse's exit 2 on a malformed one."""
    parser = build_parser()
    args = parser.parse_args(list(argv))
    try:
        return options_from_args(args)
    except DemoError as exc:
        parser.error(str(exc))
        raise  # not reached: parser.error exits
