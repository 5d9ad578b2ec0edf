"""``expand_fleet``: a fleet (a robots YAML, or a number of robots) as launch XML, rviz config and stage world.

``launch/multi_turtle.launch`` runs this while roslaunch loads it (a ``<param command=...>`` is
executed at load time), then includes the file it wrote; so one ``roslaunch nimblenav
multi_turtle.launch num_robots:=3`` still does everything, and ``rosrun nimblenav expand_fleet ...
--out fleet.launch`` writes the same file for people who want to read or keep it. The choices
made (nav resolved, robots placed) are printed as YAML, which roslaunch stores in the
``/nimblenav/fleet`` parameter.
"""
from __future__ import annotations

import argparse
import glob
import os
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import yaml

from nimblenav.fleet.launch_xml import FleetConfig, render_fleet_launch
from nimblenav.fleet.placement import check_poses, place_robots
from nimblenav.fleet.robot import FleetError, Robot
from nimblenav.fleet.robots_file import load_robots
from nimblenav.fleet.rviz import render_rviz, rviz_layout
from nimblenav.fleet.stack import check_simulator, resolve_nav, xacro_command
from nimblenav.fleet.stage_world import render_stage_world
from nimblenav.io_utils import atomic_write_text
from nimblenav.mapping.map_files import OccupancyMap, read_map
from nimblenav.validators import as_bool


def prune_old(out_dir: str, max_age_s: float = 86400.0) -> None:
    """Remove generated ``fleet_*`` files older than ``max_age_s``: each launch writes its own."""
    now = time.time()
    for path in glob.glob(os.path.join(out_dir, "fleet_*")):
        try:
            if now - os.path.getmtime(path) > max_age_s:
                os.unlink(path)
        except OSError:
            pass  # another launch removed it first


@dataclass(frozen=True)
class ExpandedFleet:
    """What :func:`write_fleet` wrote and chose: file paths, the resolved stack, the robots."""

    launch: str
    rviz: str
    stage_world: str
    nav: str
    sim: str
    map_yaml: str
    robots: Tuple[Robot, ...]

    def summary(self) -> Dict[str, Any]:
        """The ``/nimblenav/fleet`` parameter (plain YAML types)."""
        return {"launch": self.launch, "rviz": self.rviz, "stage_world": self.stage_world,
                "nav": self.nav, "sim": self.sim, "map": self.map_yaml,
                "robots": [{"name": r.name, "pose": [r.x, r.y, r.yaw],
                            "machine": r.machine.address if r.machine else "local"} for r in self.robots]}


def write_fleet(out: str, robots: Sequence[Robot], occ: Optional[OccupancyMap], map_yaml: str, nav: str = "auto",
                sim: str = "lite", rviz: bool = False, stage_gui: bool = False, config_dir: str = "",
                finder: Optional[Callable[[str], bool]] = None, check_installed: bool = True) -> ExpandedFleet:
    """Write ``out`` (launch XML) plus ``<out stem>.rviz`` and, for stage, ``<out stem>.world``,
    for ``robots`` on ``occ`` (the map that ``map_yaml`` holds, already in memory).

    ``map_yaml`` empty (and ``occ`` None): the map is live, served on /map by ``map_generator``
    from the UAV's captures, so no map server is started; Stage, whose world is a file, refuses it.

    ``check_installed``: refuse ``nav:=ros`` / ``sim:=stage`` where their packages are missing
    here (off to write a launch file for another computer).
    """
    check_simulator(sim, finder, check_installed)
    if not map_yaml and sim == "stage":
        raise FleetError("sim:=stage builds its world from a map file; with a live map (uav:=) use sim:=lite "
                         "or sim:=none")
    cfg = FleetConfig(robots=list(robots), map_yaml=os.path.abspath(map_yaml) if map_yaml else "",
                      nav=resolve_nav(nav, finder, check_installed), sim=sim, rviz=rviz, stage_gui=stage_gui,
                      config_dir=os.path.abspath(config_dir) if config_dir else "", xacro=xacro_command(finder))
    stem = os.path.splitext(os.path.abspath(out))[0]
    rviz_path = stem + ".rviz"
    world_path = stem + ".world" if sim == "stage" else ""
    os.makedirs(os.path.dirname(stem) or ".", exist_ok=True)
    prune_old(os.path.dirname(stem))
    atomic_write_text(rviz_path, render_rviz(robots, rviz_layout(occ), sim))
    if world_path and occ is not None:
        atomic_write_text(world_path, render_stage_world(robots, occ, gui=stage_gui))
    atomic_write_text(out, render_fleet_launch(cfg, rviz_path, world_path))
    return ExpandedFleet(os.path.abspath(out), rviz_path, world_path, cfg.nav, sim, cfg.map_yaml, tuple(robots))


def expand(out: str, robots_file: str = "", num_robots: int = 2, map_yaml: str = "",
           nav: str = "auto", sim: str = "lite", rviz: bool = False, stage_gui: bool = False,
           config_dir: str = "", finder: Optional[Callable[[str], bool]] = None,
           check_installed: bool = True, live_map: bool = False) -> Dict[str, Any]:
    """:func:`write_fleet` from files: the robots file (or ``num_robots`` placed by
    :func:`~nimblenav.fleet.placement.place_robots`) on the map ``map_yaml``.

    ``live_map``: the map comes from the UAV's captures while the fleet runs (``uav:=``): no map
    file, so the robots file is needed and their poses are not checked against a map.

    Returns the ``/nimblenav/fleet`` summary (file names, resolved nav, robots).
    """
    check_simulator(sim, finder, check_installed)
    if live_map:
        if not robots_file:
            raise FleetError("a live map (uav:=) needs a robots file (robots:=...): there is no map yet to "
                             "place robots on; their rough poses are matched to the markers in the picture")
        return write_fleet(out, load_robots(robots_file), None, "", nav, sim, rviz, stage_gui, config_dir, finder,
                           check_installed).summary()
    if not map_yaml:
        raise FleetError("a map YAML is needed (map:=...), or an overhead image (image:=...)")
    occ = read_map(map_yaml)
    if robots_file:
        robots = load_robots(robots_file)
        if sim != "none":  # real robots are where they are; simulated ones must start free
            check_poses(occ, robots)
    else:
        robots = place_robots(occ, num_robots)
    return write_fleet(out, robots, occ, map_yaml, nav, sim, rviz, stage_gui, config_dir, finder,
                       check_installed).summary()


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    """Command line of ``expand_fleet`` (also run by multi_turtle.launch while it loads)."""
    p = argparse.ArgumentParser(prog="expand_fleet", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="launch file to write (.rviz/.world beside it)")
    p.add_argument("--robots", default="", help="robots YAML; overrides --num-robots")
    p.add_argument("--num-robots", type=int, default=2, help="robots placed on free space (default 2)")
    p.add_argument("--map", required=True, help="map_server YAML shared by every robot")
    p.add_argument("--nav", default="auto", help="ros | lite | auto (default auto)")
    p.add_argument("--sim", default="lite", help="lite | stage | none (default lite)")
    p.add_argument("--rviz", default="false", help="include rviz (true/false)")
    p.add_argument("--stage-gui", default="false", help="show stage's window (true/false)")
    p.add_argument("--config-dir", default="", help="navigation YAMLs (default: the package's config/)")
    p.add_argument("--live-map", default="false",
                   help="the map is served live from UAV captures (true/false): no map server, --map unused")
    p.add_argument("--check-installed", default="true",
                   help="refuse nav ros / sim stage where they are not installed here (true/false)")
    return p.parse_args(list(argv))


def main(argv: Optional[Sequence[str]] = None) -> None:
    """``expand_fleet``: print the summary as YAML (roslaunch stores it in /nimblenav/fleet)."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        summary = expand(args.out, args.robots, args.num_robots, args.map, args.nav, args.sim,
                         as_bool(args.rviz, "--rviz"), as_bool(args.stage_gui, "--stage-gui"), args.config_dir,
                         check_installed=as_bool(args.check_installed, "--check-installed"),
                         live_map=as_bool(args.live_map, "--live-map"))
    except (FleetError, ValueError) as exc:  # MapFileError is a ValueError
        sys.stderr.write(f"expand_fleet: {exc}\n")
        sys.exit(2)
    sys.stdout.write(yaml.safe_dump(summary, sort_keys=False, default_flow_style=None))
