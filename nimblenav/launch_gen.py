"""Expand a fleet (a robots YAML, or a number of robots) into roslaunch XML, an rviz config and a
stage world.

Why a generator: roslaunch XML cannot loop, so N robots, each with its own namespace, machine,
rviz tools and simulator entry, cannot come from one static file. ``launch/multi_turtle.launch``
runs this module while roslaunch loads it (a ``<param command=...>`` is executed at load time),
then includes the file it wrote; so one ``roslaunch nimblenav multi_turtle.launch num_robots:=3``
still does everything, and ``rosrun nimblenav expand_fleet ... --out fleet.launch`` writes the
same file for people who want to read or keep it. The generated file only *includes* the
hand-written per-part files in ``launch/include/`` (map, simulator, robot, navigation, rviz).

Robots YAML (``config/robots/*.yaml``)::

    robots:
      - name: turtle_0
        pose: [1.0, 1.0, 0.0]          # x, y (m) and yaw (rad) in the map frame
      - name: turtle_1
        pose: [2.0, 1.0, 1.57]
        machine:                       # optional: run this robot's nodes on its own computer
          address: 192.168.1.21
          user: ubuntu
          env_loader: /home/ubuntu/catkin_ws/src/nimblenav/launch/env_loader.sh

``nav:=auto`` resolves to ``ros`` when Noetic's move_base, map_server and fake_localization are
all found by rospkg, else to ``lite`` (NimbleNav's stand-ins); the choice is printed and stored
in the ``/nimblenav/fleet`` parameter. ROS-free apart from an optional rospkg lookup.
"""
from __future__ import annotations

import argparse
import glob
import math
import os
import re
import shutil
import sys
import time
import xml.dom.minidom
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import cv2
import numpy as np
import yaml
from scipy import ndimage

from nimblenav.io_utils import atomic_write_text
from nimblenav.mapping.map_files import OccupancyMap, read_map
from nimblenav.sim.world import RobotSpec as SimRobotSpec

NAV_STACKS = ("ros", "lite")
SIMULATORS = ("lite", "stage", "none")
#: Packages nav:=ros needs (pkg names of the real nodes the launch files start).
REAL_NAV_PACKAGES = ("move_base", "map_server", "fake_localization")
#: ROS graph base names: a letter, then letters, digits and underscores.
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
#: Robot colours for rviz and stage (RGB 0-255), cycled.
PALETTE = ((230, 60, 50), (40, 120, 230), (40, 180, 80), (240, 170, 30), (160, 70, 200),
           (20, 190, 190), (230, 90, 170), (120, 120, 120))
#: TurtleBot3 Burger half-width (m) and the clearance the auto placement keeps to walls.
BURGER_RADIUS = 0.105
PKG = "$(find nimblenav)"


class FleetError(ValueError):
    """A robots file or option that cannot make a valid fleet; the message says what to fix."""


@dataclass(frozen=True)
class MachineSpec:
    """Where a robot's nodes run: roslaunch ``<machine>`` attributes (name = the robot's name)."""

    address: str
    user: str = ""
    env_loader: str = ""
    ssh_port: int = 22
    timeout: float = 10.0


@dataclass(frozen=True)
class RobotSpec(SimRobotSpec):
    """One robot: namespace (= frame prefix), initial pose in ``map``, optional machine.

    The simulator's robot description plus where the robot's nodes run.
    """

    machine: Optional[MachineSpec] = None


@dataclass
class FleetConfig:
    """Everything the generated launch file bakes in (all choices already resolved)."""

    robots: List[RobotSpec]
    map_yaml: str
    nav: str = "lite"
    sim: str = "lite"
    rviz: bool = False
    stage_gui: bool = False
    config_dir: str = ""  # navigation YAMLs; empty = the package's config/
    xacro: str = "xacro"  # see xacro_command()
    env_loader_default: str = field(default=PKG + "/launch/env_loader.sh")


# --------------------------------------------------------------------------------------------
# Robots: from a YAML file, or placed automatically on the map


def _float(value: Any, what: str) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise FleetError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise FleetError(f"{what} must be finite, got {value!r}")
    return out


def _machine_from(doc: Any, where: str) -> Optional[MachineSpec]:
    if doc is None:
        return None
    if not isinstance(doc, dict):
        raise FleetError(f"{where}: 'machine' must be a mapping with address, user, env_loader")
    unknown = set(doc) - {"address", "user", "env_loader", "ssh_port", "timeout"}
    if unknown:
        raise FleetError(f"{where}: unknown machine field(s) {sorted(unknown)}; "
                         "allowed: address, user, env_loader, ssh_port, timeout")
    address = str(doc.get("address", "")).strip()
    if not address:
        raise FleetError(f"{where}: machine needs an 'address' (host name or IP of the robot)")
    return MachineSpec(address=address, user=str(doc.get("user", "") or ""),
                       env_loader=str(doc.get("env_loader", "") or ""),
                       ssh_port=int(_float(doc.get("ssh_port", 22), f"{where}: ssh_port")),
                       timeout=_float(doc.get("timeout", 10.0), f"{where}: timeout"))


def parse_robots(doc: Any, source: str = "robots") -> List[RobotSpec]:
    """Validate a robots document (``{robots: [...]}`` or a bare list) into :class:`RobotSpec`s."""
    if isinstance(doc, dict):
        if "robots" not in doc:
            raise FleetError(f"{source}: expected a top-level 'robots:' list")
        doc = doc["robots"]
    if not isinstance(doc, list) or not doc:
        raise FleetError(f"{source}: 'robots' must be a non-empty list of robots")
    robots: List[RobotSpec] = []
    for i, entry in enumerate(doc):
        where = f"{source}: robot #{i}"
        if not isinstance(entry, dict):
            raise FleetError(f"{where} must be a mapping with name and pose")
        name = str(entry.get("name", f"turtle_{i}"))
        if not _NAME_RE.match(name):
            raise FleetError(f"{where}: name {name!r} is not a ROS base name "
                             "(letter first, then letters, digits, underscores)")
        pose = entry.get("pose")
        if not isinstance(pose, (list, tuple)) or len(pose) not in (2, 3):
            raise FleetError(f"{where} ({name}): 'pose' must be [x, y] or [x, y, yaw] in metres/radians")
        x, y = _float(pose[0], f"{where} x"), _float(pose[1], f"{where} y")
        yaw = _float(pose[2], f"{where} yaw") if len(pose) == 3 else 0.0
        robots.append(RobotSpec(name, x, y, yaw, _machine_from(entry.get("machine"), where)))
    names = [r.name for r in robots]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise FleetError(f"{source}: robot names must be unique; repeated: {dupes}")
    return robots


def load_robots(path: str) -> List[RobotSpec]:
    """Read a robots YAML file (see the module docstring for its format)."""
    try:
        with open(path, encoding="utf-8") as handle:
            doc = yaml.safe_load(handle)
    except OSError as exc:
        raise FleetError(f"cannot read robots file {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise FleetError(f"robots file {path} is not valid YAML: {exc}") from None
    return parse_robots(doc, path)


def place_robots(occ: OccupancyMap, count: int, clearance: float = BURGER_RADIUS + 0.15,
                 spacing: float = 0.6) -> List[RobotSpec]:
    """``count`` robots ``turtle_0..`` on free cells, at least ``clearance`` from any non-free
    cell and ``spacing`` apart, facing +x; deterministic (most open cells first, then row-major).

    Why: ``num_robots:=N`` must give valid starts on whatever map is loaded.
    """
    if count < 1:
        raise FleetError(f"num_robots must be at least 1, got {count}")
    free = occ.data == 0
    # Distance (m) from each free cell to the nearest occupied or unknown cell.
    dist = ndimage.distance_transform_edt(free) * occ.resolution
    rows, cols = np.nonzero(dist >= clearance)
    if rows.size == 0:
        raise FleetError(f"the map has no free cell {clearance:.2f} m from obstacles: "
                         "give robot poses in a robots YAML")
    # Quantise clearance so that equally open cells keep row-major order (a tidy formation).
    order = np.lexsort((cols, rows, -np.round(dist[rows, cols] / occ.resolution)))
    chosen: List[Tuple[float, float]] = []
    for k in order:
        wx, wy = occ.cell_to_world(int(rows[k]), int(cols[k]))
        if all(math.hypot(wx - cx, wy - cy) >= spacing for cx, cy in chosen):
            chosen.append((wx, wy))
            if len(chosen) == count:
                break
    if len(chosen) < count:
        raise FleetError(f"only {len(chosen)} of {count} robots fit on the map {spacing} m apart: "
                         "use fewer robots or a robots YAML")
    return [RobotSpec(f"turtle_{i}", round(x, 3), round(y, 3), 0.0) for i, (x, y) in enumerate(chosen)]


def check_poses(occ: OccupancyMap, robots: Sequence[RobotSpec]) -> None:
    """Raise if a robot starts off the map or on a cell that is not free."""
    for r in robots:
        if not occ.contains(r.x, r.y):
            raise FleetError(f"{r.name} starts at ({r.x}, {r.y}), outside the map")
        row, col = occ.world_to_cell(r.x, r.y)
        if occ.data[row, col] != 0:
            raise FleetError(f"{r.name} starts at ({r.x}, {r.y}), on a cell that is not free")


# --------------------------------------------------------------------------------------------
# Choices


def _rospkg_finder(pkg: str) -> bool:
    try:
        import rospkg  # optional: only needed to resolve nav:=auto
    except ImportError:
        return False
    try:
        rospkg.RosPack().get_path(pkg)
    except rospkg.ResourceNotFound:
        return False
    return True


def xacro_command(finder: Optional[Callable[[str], bool]] = None) -> str:
    """How robot.launch should call xacro: the one on PATH (PyPI xacro in the venv), else Noetic's
    ROS package (its script lives in lib/xacro, not on PATH), else plain ``xacro``."""
    if shutil.which("xacro"):
        return "xacro"
    if (finder or _rospkg_finder)("xacro"):
        return "$(find xacro)/xacro"
    return "xacro"


#: What to do where the real stack is missing (Debian 12 builds it; Noetic installs it by apt).
UPSTREAM_HINT = ("run ./setup.sh --upstream (Debian 12: builds the upstream sources) or, on Ubuntu "
                 "20.04 + Noetic, apt-get install {apt}; then source env.sh")


def resolve_nav(nav: str, finder: Optional[Callable[[str], bool]] = None, check: bool = True) -> str:
    """``auto`` -> ``ros`` if every real navigation package is installed, else ``lite``.

    An explicit ``ros`` whose packages are missing is an error naming how to get them (with
    ``check=False``, e.g. to write a launch file for another computer, it is taken as asked).
    """
    if nav not in NAV_STACKS + ("auto",):
        raise FleetError(f"nav must be one of ros, lite, auto; got {nav!r}")
    if nav == "lite" or (nav == "ros" and not check):
        return nav
    find = finder or _rospkg_finder
    missing = [p for p in REAL_NAV_PACKAGES if not find(p)]
    if nav == "auto":
        return "lite" if missing else "ros"
    if missing:
        apt = " ".join("ros-noetic-" + p.replace("_", "-") for p in missing)
        raise FleetError(f"nav:=ros needs {', '.join(missing)}, not found: " + UPSTREAM_HINT.format(apt=apt))
    return nav


def check_simulator(sim: str, finder: Optional[Callable[[str], bool]] = None, check: bool = True) -> None:
    """``sim:=stage`` needs stage_ros: an error naming how to get it where it is missing
    (not looked for with ``check=False``, as in :func:`resolve_nav`)."""
    if sim not in SIMULATORS:
        raise FleetError(f"sim must be one of {', '.join(SIMULATORS)}; got {sim!r}")
    if check and sim == "stage" and not (finder or _rospkg_finder)("stage_ros"):
        raise FleetError("sim:=stage needs stage_ros, not found: "
                         + UPSTREAM_HINT.format(apt="ros-noetic-stage-ros"))


def parse_bool(text: Any, what: str) -> bool:
    """roslaunch-style booleans: true/false/1/0 in any case."""
    value = str(text).strip().lower()
    if value in ("true", "1", "yes"):
        return True
    if value in ("false", "0", "no", ""):
        return False
    raise FleetError(f"{what} must be true or false, got {text!r}")


# --------------------------------------------------------------------------------------------
# Rendering


def _pretty(root: ET.Element, comment: str) -> str:
    text = xml.dom.minidom.parseString(ET.tostring(root, encoding="unicode")).toprettyxml(indent="  ")
    body = text.split("\n", 1)[1]  # minidom's own declaration is dropped for ours
    return f'<?xml version="1.0"?>\n<!-- {comment} -->\n{body}'


def _include(parent: ET.Element, file: str, args: Dict[str, str], **attrs: str) -> ET.Element:
    inc = ET.SubElement(parent, "include", {"file": file, **attrs})
    for key, value in args.items():
        ET.SubElement(inc, "arg", {"name": key, "value": value})
    return inc


def simulator_robots_yaml(robots: Sequence[RobotSpec]) -> str:
    """The simulator's ``~robots`` parameter: a flow-style YAML list of {name, x, y, yaw}."""
    items = [{"name": r.name, "x": float(r.x), "y": float(r.y), "yaw": float(r.yaw)} for r in robots]
    return yaml.safe_dump(items, default_flow_style=True, width=10**6).strip()


def render_fleet_launch(cfg: FleetConfig, rviz_config: str = "", stage_world: str = "") -> str:
    """The expanded launch XML: machines, map server, simulator, one robot.launch per robot, rviz."""
    root = ET.Element("launch")
    for r in cfg.robots:
        if r.machine is None:
            continue
        attrs = {"name": r.name, "address": r.machine.address,
                 "env-loader": r.machine.env_loader or cfg.env_loader_default,
                 "ssh-port": str(r.machine.ssh_port), "timeout": f"{r.machine.timeout:g}",
                 # never the default: only nodes that name this machine go there
                 "default": "never"}
        if r.machine.user:
            attrs["user"] = r.machine.user
        ET.SubElement(root, "machine", attrs)
    _include(root, PKG + "/launch/include/map.launch", {"map": cfg.map_yaml, "nav": cfg.nav})
    _include(root, PKG + "/launch/include/simulator.launch",
             {"sim": cfg.sim, "map": cfg.map_yaml, "robots": simulator_robots_yaml(cfg.robots),
              "stage_world": stage_world, "stage_gui": str(cfg.stage_gui).lower()})
    for r in cfg.robots:
        args = {"name": r.name, "nav": cfg.nav, "sim": cfg.sim,
                "machine": r.name if r.machine is not None else "",
                "x": f"{r.x:g}", "y": f"{r.y:g}", "yaw": f"{r.yaw:g}"}
        if cfg.xacro != "xacro":
            args["xacro"] = cfg.xacro
        if cfg.config_dir:
            args["config_dir"] = cfg.config_dir
        _include(root, PKG + "/launch/include/robot.launch", args)
    if cfg.rviz:
        _include(root, PKG + "/launch/include/rviz.launch", {"config": rviz_config})
    names = ", ".join(r.name for r in cfg.robots)
    return _pretty(root, f"Generated by nimblenav.launch_gen for {len(cfg.robots)} robot(s) ({names}); "
                         f"nav={cfg.nav} sim={cfg.sim}. Do not edit: run expand_fleet again.")


@dataclass(frozen=True)
class RvizLayout:
    """Window and view geometry of the generated rviz config (tests click on it)."""

    width: int = 1200
    height: int = 800
    scale: float = 50.0  # pixels per metre in the TopDownOrtho view
    x: float = 0.0  # view centre in map, metres
    y: float = 0.0


def rviz_layout(occ: Optional[OccupancyMap], width: int = 1200, height: int = 800,
                margin: float = 0.5) -> RvizLayout:
    """Centre the top-down view on the map's known cells and fit them into the render area.

    The render area is about 2/3 of the window (the displays panel takes the rest). A generated
    map is a square canvas whose scene may fill a small part of it, the rest unknown (-1), so
    the view fits the bounding box of the known cells plus ``margin`` metres, or the whole map
    when nothing is known.
    """
    if occ is None:
        return RvizLayout(width, height)
    res = occ.resolution
    rows, cols = np.nonzero(np.asarray(occ.data) != -1)
    if len(rows):  # plain floats: the layout goes into YAML
        x0, x1 = int(cols.min()) * res - margin, (int(cols.max()) + 1) * res + margin
        y0, y1 = int(rows.min()) * res - margin, (int(rows.max()) + 1) * res + margin
    else:
        x0, x1, y0, y1 = 0.0, occ.width * res, 0.0, occ.height * res
    w_m, h_m = x1 - x0, y1 - y0
    scale = max(5.0, min((width - 420) / w_m, (height - 140) / h_m) * 0.95)
    return RvizLayout(width, height, round(scale, 2), occ.origin[0] + (x0 + x1) / 2, occ.origin[1] + (y0 + y1) / 2)


def _rgb(i: int) -> str:
    r, g, b = PALETTE[i % len(PALETTE)]
    return f"{r}; {g}; {b}"


def _robot_displays(i: int, r: RobotSpec, sim: str) -> Dict[str, Any]:
    ns = "/" + r.name
    node = ns + "/move_base_node"
    scan = ns + "/scan"  # under stage: scan_frame_fix's relay of base_scan (tf2-valid frame)
    colour = _rgb(i)
    return {
        "Class": "rviz/Group", "Name": r.name, "Enabled": True, "Displays": [
            {"Class": "rviz/RobotModel", "Name": "Robot model", "Enabled": True,
             "Robot Description": r.name + "/robot_description", "TF Prefix": "",
             "Visual Enabled": True, "Collision Enabled": False, "Alpha": 1, "Update Interval": 0,
             "Value": True},
            {"Class": "rviz/LaserScan", "Name": "Scan", "Enabled": True, "Topic": scan,
             "Style": "Points", "Size (Pixels)": 3, "Size (m)": 0.03, "Color Transformer": "FlatColor",
             "Color": colour, "Alpha": 1, "Decay Time": 0, "Queue Size": 10, "Unreliable": False,
             "Value": True},
            {"Class": "rviz/Path", "Name": "Global plan (NavfnROS)", "Enabled": True,
             "Topic": node + "/NavfnROS/plan", "Color": colour, "Line Style": "Lines", "Alpha": 1,
             "Buffer Length": 1, "Value": True},
            {"Class": "rviz/Path", "Name": "Global plan (TrajectoryPlannerROS)", "Enabled": False,
             "Topic": node + "/TrajectoryPlannerROS/global_plan", "Color": colour, "Alpha": 0.6,
             "Line Style": "Lines", "Buffer Length": 1, "Value": False},
            {"Class": "rviz/Path", "Name": "Local plan", "Enabled": True,
             "Topic": node + "/TrajectoryPlannerROS/local_plan", "Color": "255; 255; 255",
             "Line Style": "Lines", "Alpha": 1, "Buffer Length": 1, "Value": True},
            {"Class": "rviz/Polygon", "Name": "Footprint", "Enabled": True,
             "Topic": node + "/local_costmap/footprint", "Color": colour, "Alpha": 1, "Value": True},
            {"Class": "rviz/PoseWithCovariance", "Name": "Pose estimate (amcl_pose)", "Enabled": True,
             "Topic": ns + "/amcl_pose", "Shape": "Arrow", "Color": colour, "Alpha": 1,
             "Shaft Length": 0.3, "Shaft Radius": 0.03, "Head Length": 0.1, "Head Radius": 0.06,
             "Covariance": {"Value": False}, "Value": True},
            {"Class": "rviz/Map", "Name": "Local costmap", "Enabled": False,
             "Topic": node + "/local_costmap/costmap", "Color Scheme": "costmap", "Alpha": 0.5,
             "Draw Behind": False, "Value": False},
        ]}


def render_rviz(robots: Sequence[RobotSpec], layout: RvizLayout, sim: str = "lite") -> str:
    """rviz 1.14 config: the shared map, each robot's model, plans, scan, footprint and pose, and
    one "2D Pose Estimate" and one "2D Nav Goal" tool per robot on that robot's topics, in robot
    order (pose, goal, pose, goal, ...). Fixed Frame ``map``, as fake_localization expects."""
    tools: List[Dict[str, Any]] = [{"Class": "rviz/Interact", "Hide Inactive Objects": True},
                                   {"Class": "rviz/MoveCamera"}, {"Class": "rviz/Select"}]
    for r in robots:
        tools.append({"Class": "rviz/SetInitialPose", "Topic": f"/{r.name}/initialpose",
                      "X std deviation": 0.5, "Y std deviation": 0.5,
                      "Theta std deviation": round(math.pi / 12, 10)})
        tools.append({"Class": "rviz/SetGoal", "Topic": f"/{r.name}/move_base_simple/goal"})
    doc = {
        "Panels": [{"Class": "rviz/Displays", "Name": "Displays", "Help Height": 0,
                    "Property Tree Widget": {"Expanded": None, "Splitter Ratio": 0.5},
                    "Tree Height": layout.height - 200}],
        "Visualization Manager": {
            "Class": "", "Name": "root", "Enabled": True, "Value": True,
            "Displays": [
                {"Class": "rviz/Grid", "Name": "Grid", "Enabled": False, "Cell Size": 1,
                 "Plane Cell Count": 20, "Reference Frame": "<Fixed Frame>", "Value": False},
                {"Class": "rviz/Map", "Name": "Map", "Enabled": True, "Topic": "/map", "Alpha": 1,
                 "Color Scheme": "map", "Draw Behind": True, "Unreliable": False,
                 "Use Timestamp": False, "Value": True},
                *[_robot_displays(i, r, sim) for i, r in enumerate(robots)],
            ],
            "Global Options": {"Background Color": "48; 48; 48", "Default Light": True,
                               "Fixed Frame": "map", "Frame Rate": 10},
            "Tools": tools,
            "Views": {"Current": {"Class": "rviz/TopDownOrtho", "Name": "Current View",
                                  "Target Frame": "<Fixed Frame>", "Value": "TopDownOrtho (rviz)",
                                  "Scale": layout.scale, "X": round(layout.x, 4),
                                  "Y": round(layout.y, 4), "Angle": 0, "Near Clip Distance": 0.01},
                      "Saved": None},
        },
        "Window Geometry": {"Width": layout.width, "Height": layout.height, "X": 0, "Y": 0,
                            "Displays": {"collapsed": False}},
    }
    header = ("# Generated by nimblenav.launch_gen (expand_fleet) for "
              f"{', '.join(r.name for r in robots)}.\n")
    return header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=False, width=10**6)


def stage_floorplan_extent(occ: OccupancyMap) -> Tuple[float, float, float, float]:
    """(centre x, centre y, width, height) in metres that a stage floorplan must be given for its
    bitmap's walls to land where map_server puts them.

    Why not the whole image: Stage turns the bitmap's dark pixels (first channel <= 127) into
    blocks and scales those blocks to fill the model's ``size``, so a map with a free or unknown
    margin (every generated map: the arena inside a grey canvas) would be stretched to the
    image's size. The extent of the dark pixels is therefore the size, and its centre the pose.
    """
    assert occ.spec is not None
    pixels = cv2.imread(occ.spec.image, cv2.IMREAD_COLOR)
    if pixels is None:
        raise FleetError(f"stage: cannot read the map image {occ.spec.image}")
    rows, cols = np.nonzero(pixels[:, :, 2] <= 127)  # BGR: Stage reads the first (red) byte
    res, (ox, oy) = occ.resolution, occ.origin[:2]
    if len(rows) == 0:  # nothing for Stage to draw: any extent will do
        return ox + occ.width * res / 2, oy + occ.height * res / 2, occ.width * res, occ.height * res
    height = pixels.shape[0]
    x0, x1 = ox + cols.min() * res, ox + (cols.max() + 1) * res
    y0, y1 = oy + (height - 1 - rows.max()) * res, oy + (height - rows.min()) * res  # row 0 = top
    return (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0


def render_stage_world(robots: Sequence[RobotSpec], occ: OccupancyMap, gui: bool = True) -> str:
    """A stage world for stageros: the map image as floorplan, one Burger-sized diff-drive
    ``position`` per robot (named after it, for ``stageros -u``) with a 360-beam LDS-01 ranger.

    ``speedup 1``: Stage's GUI holds the world to real time (what nimblenav's ``stage`` node
    relies on without a display). With ``gui=False`` nobody sees the window (it runs on a private
    Xvfb), so it is drawn small, without sensor data: software GL costs CPU per pixel."""
    if occ.spec is None:
        raise FleetError("stage needs the map's image file: load the map with read_map()")
    w_m, h_m = occ.width * occ.resolution, occ.height * occ.resolution
    cx, cy = occ.origin[0] + w_m / 2, occ.origin[1] + h_m / 2
    fx, fy, fw, fh = stage_floorplan_extent(occ)
    lines = [
        "# Generated by nimblenav.launch_gen for stage_ros (stageros -u): do not edit.",
        "define lds01 ranger",
        "(",
        "  sensor( range [ 0.12 3.5 ] fov 360.0 samples 360 )",
        "  color \"black\"",
        "  size [ 0.07 0.07 0.05 ]",
        ")",
        "define burger position",
        "(",
        "  size [ 0.138 0.178 0.192 ]",
        "  origin [ -0.032 0 0 0 ]",
        "  drive \"diff\"",
        "  gui_nose 1",
        "  lds01( pose [ -0.032 0 -0.03 0 ] )",
        ")",
        "define floorplan model",
        "(",
        "  color \"gray30\"",
        "  boundary 0",
        "  gui_nose 0",
        "  gui_grid 0",
        "  gui_outline 0",
        "  gripper_return 0",
        "  fiducial_return 0",
        "  ranger_return 1",
        ")",
        f"resolution {occ.resolution:g}",
        "interval_sim 100",
        "speedup 1.000",
        (f"window( size [ 800 800 ] center [ {cx:.3f} {cy:.3f} ] scale {max(5.0, 700 / max(w_m, h_m)):.1f} )"
         if gui else f"window( size [ 64 64 ] center [ {cx:.3f} {cy:.3f} ] scale 1.0 show_data 0 )"),
        f"floorplan( name \"map\" bitmap \"{occ.spec.image}\" size [ {fw:.3f} {fh:.3f} 0.5 ] "
        f"pose [ {fx:.3f} {fy:.3f} 0 0 ] )",
    ]
    for i, r in enumerate(robots):
        red, green, blue = PALETTE[i % len(PALETTE)]
        lines.append(f"burger( pose [ {r.x:.3f} {r.y:.3f} 0 {math.degrees(r.yaw):.2f} ] name \"{r.name}\" "
                     f"color_rgba [ {red / 255:.2f} {green / 255:.2f} {blue / 255:.2f} 1 ] )")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# Writing


def prune_old(out_dir: str, max_age_s: float = 86400.0) -> None:
    """Remove generated ``fleet_*`` files older than ``max_age_s``: each launch writes its own."""
    now = time.time()
    for path in glob.glob(os.path.join(out_dir, "fleet_*")):
        try:
            if now - os.path.getmtime(path) > max_age_s:
                os.unlink(path)
        except OSError:
            pass  # another launch removed it first


def expand(out: str, robots_file: str = "", num_robots: int = 2, map_yaml: str = "",
           nav: str = "auto", sim: str = "lite", rviz: bool = False, stage_gui: bool = False,
           config_dir: str = "", finder: Optional[Callable[[str], bool]] = None,
           check_installed: bool = True) -> Dict[str, Any]:
    """Write ``out`` (launch XML) plus ``<out stem>.rviz`` and, for stage, ``<out stem>.world``.

    ``check_installed``: refuse ``nav:=ros`` / ``sim:=stage`` where their packages are missing
    here (off to write a launch file for another computer).
    Returns a summary (file names, resolved nav, robots) for the ``/nimblenav/fleet`` parameter.
    """
    check_simulator(sim, finder, check_installed)
    if not map_yaml:
        raise FleetError("a map YAML is needed (map:=...), or an overhead image (image:=...)")
    occ = read_map(map_yaml)
    if robots_file:
        robots = load_robots(robots_file)
        if sim != "none":  # real robots are where they are; simulated ones must start free
            check_poses(occ, robots)
    else:
        robots = place_robots(occ, num_robots)
    cfg = FleetConfig(robots=robots, map_yaml=os.path.abspath(map_yaml), nav=resolve_nav(nav, finder, check_installed),
                      sim=sim, rviz=rviz, stage_gui=stage_gui,
                      config_dir=os.path.abspath(config_dir) if config_dir else "",
                      xacro=xacro_command(finder))
    stem = os.path.splitext(os.path.abspath(out))[0]
    rviz_path = stem + ".rviz"
    world_path = stem + ".world" if sim == "stage" else ""
    os.makedirs(os.path.dirname(stem) or ".", exist_ok=True)
    prune_old(os.path.dirname(stem))
    atomic_write_text(rviz_path, render_rviz(robots, rviz_layout(occ), sim))
    if world_path:
        atomic_write_text(world_path, render_stage_world(robots, occ, gui=stage_gui))
    atomic_write_text(out, render_fleet_launch(cfg, rviz_path, world_path))
    return {"launch": os.path.abspath(out), "rviz": rviz_path, "stage_world": world_path,
            "nav": cfg.nav, "sim": sim, "map": cfg.map_yaml,
            "robots": [{"name": r.name, "pose": [r.x, r.y, r.yaw],
                        "machine": r.machine.address if r.machine else "local"} for r in robots]}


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
    p.add_argument("--check-installed", default="true",
                   help="refuse nav ros / sim stage where they are not installed here (true/false)")
    return p.parse_args(list(argv))


def main(argv: Optional[Sequence[str]] = None) -> None:
    """``expand_fleet``: print the summary as YAML (roslaunch stores it in /nimblenav/fleet)."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        summary = expand(args.out, args.robots, args.num_robots, args.map, args.nav, args.sim,
                         parse_bool(args.rviz, "--rviz"), parse_bool(args.stage_gui, "--stage-gui"), args.config_dir,
                         check_installed=parse_bool(args.check_installed, "--check-installed"))
    except (FleetError, ValueError) as exc:  # MapFileError is a ValueError
        sys.stderr.write(f"expand_fleet: {exc}\n")
        sys.exit(2)
    sys.stdout.write(yaml.safe_dump(summary, sort_keys=False, default_flow_style=None))
