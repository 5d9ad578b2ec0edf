"""The fleet's rviz config: the shared map, and per robot its model, plans, scan, footprint, pose and tools."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Sequence

import numpy as np
import yaml

from nimblenav.fleet.robot import Robot, robot_rgb
from nimblenav.mapping.map_files import OccupancyMap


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
    r, g, b = robot_rgb(i)
    return f"{r}; {g}; {b}"


def _robot_displays(i: int, r: Robot, sim: str) -> Dict[str, Any]:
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


def render_rviz(robots: Sequence[Robot], layout: RvizLayout, sim: str = "lite") -> str:
    """rviz 1.14 config: the shared map, each robot's model, plans, scan, footprint and pose, the
    robot poses read from the overhead picture (``/marker_localizer/markers``), and one "2D Pose
    Estimate" and one "2D Nav Goal" tool per robot on that robot's topics, in robot order (pose,
    goal, pose, goal, ...). Fixed Frame ``map``, as fake_localization expects.

    Which robot a tool drives: rviz 1 names every toolbar button after its tool class
    (``ToolManager::addTool``) and reads no name from the config, so the buttons cannot be
    labelled. The "Tool Properties" panel lists the tools in toolbar order with each one's
    Topic, i.e. its robot; a robot's displays are grouped under its name, in its colour."""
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
                    "Tree Height": layout.height - 200},
                   {"Class": "rviz/Tool Properties", "Name": "Tool Properties", "Expanded": None,
                    "Splitter Ratio": 0.5}],
        "Visualization Manager": {
            "Class": "", "Name": "root", "Enabled": True, "Value": True,
            "Displays": [
                {"Class": "rviz/Grid", "Name": "Grid", "Enabled": False, "Cell Size": 1,
                 "Plane Cell Count": 20, "Reference Frame": "<Fixed Frame>", "Value": False},
                {"Class": "rviz/Map", "Name": "Map", "Enabled": True, "Topic": "/map", "Alpha": 1,
                 "Color Scheme": "map", "Draw Behind": True, "Unreliable": False,
                 "Use Timestamp": False, "Value": True},
                {"Class": "rviz/MarkerArray", "Name": "Robots seen in the picture", "Enabled": True,
                 "Marker Topic": "/marker_localizer/markers", "Queue Size": 10, "Namespaces": {},
                 "Value": True},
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
    header = ("# Generated by nimblenav.fleet (expand_fleet) for "
              f"{', '.join(r.name for r in robots)}.\n")
    return header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=False, width=10**6)
