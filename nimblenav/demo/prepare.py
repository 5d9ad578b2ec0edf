"""Everything the demo makes before any ROS process starts: the picture, the map, the plan, the mission.

Each piece is made once and handed on in memory (:class:`Prepared`); the files written beside it
(``overhead.png``, ``map.pgm/.yaml``, ``robots.yaml``, ``mission.yaml``) are for map_server, the
dispatcher and the user, never read back by the demo.
"""
from __future__ import annotations

import dataclasses
import logging
import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np
import yaml

from nimblenav.demo.display import write_png
from nimblenav.demo.options import (
    MAP_STEM,
    MISSION_YAML,
    OVERHEAD_PNG,
    ROAD_SCENE_M_PER_PX,
    ROAD_SCENE_PX,
    ROBOTS_YAML,
    DemoError,
    DemoOptions,
)
from nimblenav.demo.plan import (
    NoRoomError,
    RobotPlan,
    goal_timeouts,
    mission_document,
    mission_timeout,
    plan_demo,
    robots_document,
)
from nimblenav.io_utils import atomic_write_text
from nimblenav.mapping.generator import GeneratedMap, GeneratorConfig, controlled_params, generate_map, load_image
from nimblenav.mapping.map_files import OccupancyMap
from nimblenav.mission import Mission, MissionError, grid_check, parse_mission

LOG = logging.getLogger("nimblenav.demo")


def overhead_image(opts: DemoOptions) -> Tuple[np.ndarray, Dict[str, Any]]:
    """The overhead BGR picture and a description of where it came from (for the summary)."""
    if opts.image:
        try:
            return load_image(opts.image), {"source": "file", "path": os.path.abspath(opts.image)}
        except (OSError, ValueError) as exc:
            raise DemoError(f"--image: {exc}") from None
    if opts.method == "unet":
        return road_scene(opts.scene_seed)
    from nimblenav.scenes.arena import make_arena_scene

    scene = make_arena_scene(seed=opts.scene_seed, shadow=True, marker=True, arena_size_m=opts.arena_size_m,
                             maze_cells=opts.maze_cells)
    return scene.image, {"source": "generated arena scene (hard shadow, TurtleBot marker)",
                         "seed": opts.scene_seed, "arena_size_m": opts.arena_size_m,
                         "maze_cells": opts.maze_cells, "true_m_per_px": scene.metres_per_pixel,
                         "marker_box": list(scene.marker_box) if scene.marker_box else None,
                         "true_free": scene.free}

def road_scene(seed: int) -> Tuple[np.ndarray, Dict[str, Any]]:
    """The generated road scene ``--method unet`` maps without ``--image``; its GSD gives the scale."""
    from nimblenav.scenes.roads import make_road_scene

    scene = make_road_scene(ROAD_SCENE_PX, ROAD_SCENE_PX, seed=seed, resolution_m=ROAD_SCENE_M_PER_PX)
    return scene.image, {"source": "generated road scene (Massachusetts-style, at TurtleBot scale)",
                         "seed": seed, "size_px": ROAD_SCENE_PX, "true_m_per_px": scene.resolution_m,
                         "scale": f"mpp:{scene.resolution_m}", "true_free": scene.road}


def map_scale(opts: DemoOptions, image_info: Dict[str, Any]) -> str:
    """``--scale``, or where it is ``auto`` the generated scene's own scale (its GSD) when it has one."""
    known = image_info.get("scale")
    return str(known) if known and opts.scale == "auto" else opts.scale


def make_map(image: np.ndarray, opts: DemoOptions, out_dir: str, scale: Optional[str] = None) -> GeneratedMap:
    """Segment, scale and write ``<out_dir>/map.pgm`` + ``map.yaml``; DemoError if it cannot.

    ``scale``: the scale to use (:func:`map_scale`); None: ``--scale``.
    """
    # The rules only mean something to the controlled pipeline (options_from_args refuses others).
    rules = {"map_rule": opts.map_rule, "sigma_rule": opts.sigma_rule} if opts.method == "controlled" else {}
    scale = scale or opts.scale
    config = GeneratorConfig(method=opts.method, checkpoint=opts.checkpoint, scale=scale,
                             fast=opts.fast, fit="grow", controlled=controlled_params(rules))
    try:
        return generate_map(image, config, os.path.join(out_dir, MAP_STEM))
    except (OSError, ValueError, ImportError) as exc:
        hint = ""
        if scale == "auto":
            hint = (" (--scale auto looks for the TurtleBot in the picture; give the scale another way, "
                    "e.g. --scale mpp:0.005 or --scale roi:X,Y,W,H)")
        raise DemoError(f"the map could not be made from the image: {exc}{hint}") from None

def plan_robots(occ: OccupancyMap, opts: DemoOptions) -> List[RobotPlan]:
    """Reachable starts and goals for ``opts.robots`` robots (DemoError if the map has no room)."""
    try:
        return plan_demo(occ, n_robots=opts.robots, goals_per_robot=opts.goals_per_robot, seed=opts.plan_seed)
    except NoRoomError as exc:
        raise DemoError(f"{exc}; try fewer --robots or --goals-per-robot, or another image") from None

def dump_yaml(path: str, doc: Mapping[str, Any], header: str = "") -> str:
    """Write ``doc`` as block YAML (with an optional comment header) atomically; return the path."""
    text = yaml.safe_dump(dict(doc), sort_keys=False, default_flow_style=None, width=120)
    atomic_write_text(path, (header.rstrip() + "\n" if header else "") + text)
    return path


@dataclass(frozen=True)
class Prepared:
    """The demo's inputs, made once: the picture, the map (in memory and as files), the plan, the mission."""

    image: np.ndarray
    image_info: Dict[str, Any]
    generated: Optional[GeneratedMap]  # None with --uav: the map is made live, from the drone's capture
    occ: OccupancyMap  # the generated grid as map_server serves it (--uav: the arena's true map)
    plans: Tuple[RobotPlan, ...]
    timeouts: Dict[str, float]
    mission: Mission
    robots_yaml: str
    mission_yaml: str
    map_seconds: float


def prepare(opts: DemoOptions, step: Callable[[int, str], None]) -> Tuple[Prepared, DemoOptions]:
    """Steps 1-3 of the demo; returns what they made and ``opts`` with the mission limit resolved.

    ``step(n, text)`` reports progress. Raises :class:`DemoError` naming what to change.
    """
    scene = "road" if opts.method == "unet" else "arena"
    step(1, "overhead image: " + (opts.image or f"generated {scene} scene (seed {opts.scene_seed}"
                                  + (", hard shadow)" if scene == "arena" else ")")))
    image, image_info = overhead_image(opts)
    write_png(os.path.join(opts.out, OVERHEAD_PNG), image)
    scale = map_scale(opts, image_info)
    rules = f" (map_rule {opts.map_rule}, sigma_rule {opts.sigma_rule})" if opts.method == "controlled" else ""
    weights = f" ({os.path.basename(opts.checkpoint) if opts.checkpoint else 'shipped checkpoint'})"
    step(2, f"map: {opts.method} segmentation{rules if opts.method == 'controlled' else weights}, scale {scale}")
    t0 = time.monotonic()
    generated = make_map(image, opts, opts.out, scale)
    map_seconds = time.monotonic() - t0
    LOG.info("   %s", generated.summary())
    occ = generated.occupancy()
    step(3, "plan: starts and goals on the reachable free space")
    plans = plan_robots(occ, opts)
    for plan in plans:
        goals = ", ".join(f"({g.x:.2f}, {g.y:.2f})" for g in plan.goals)
        LOG.info("   %s starts at (%.2f, %.2f); goals %s", plan.name, plan.start.x, plan.start.y, goals)
    robots_yaml = dump_yaml(os.path.join(opts.out, ROBOTS_YAML), robots_document(plans),
                            "# Generated by run_demo: the robots multi_turtle.launch starts.")
    timeouts = goal_timeouts(plans, opts.goal_timeout)
    limit = mission_timeout(plans, timeouts, opts.timeout)
    LOG.info("   limits: %s s per goal, %.0f s for the mission",
             ", ".join(f"{v:.0f}" for v in timeouts.values()), limit)
    opts = dataclasses.replace(opts, timeout=limit)  # resolved: the summary shows what was used
    mission_doc = mission_document(plans, timeouts)
    mission_yaml = dump_yaml(os.path.join(opts.out, MISSION_YAML), mission_doc,
                             "# Generated by run_demo: the goal dispatcher's mission.")
    try:  # the dispatcher would refuse it later; say so now, before anything starts
        mission = parse_mission(mission_doc, None, grid_check(occ.data, occ.resolution, occ.origin), mission_yaml)
    except MissionError as exc:
        raise DemoError(str(exc)) from None
    return Prepared(image, image_info, generated, occ, tuple(plans), timeouts, mission, robots_yaml,
                    mission_yaml, map_seconds), opts
