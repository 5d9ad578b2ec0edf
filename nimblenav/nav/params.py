"""move_base parameters by their real names, with the real Noetic defaults (ROS-free).

The node hands in its private parameter tree (``rospy.get_param('~')``, a nested dict); every
value is read from the same key the C++ move_base, costmap_2d, NavfnROS, TrajectoryPlannerROS and
the recovery behaviours read, so one set of YAML files drives both stacks. Defaults are the ones
in the C++ ``param()`` calls (move_base.cpp, costmap_2d_ros.cpp, the layer plugins,
navfn_ros.cpp, trajectory_planner_ros.cpp, rotate_recovery.cpp, clear_costmap_recovery.cpp).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from nimblenav.nav import footprint as fpk
from nimblenav.validators import as_bool, as_choice, as_float

Tree = Mapping[str, Any]
_MISSING = object()


def get_path(tree: Tree, path: str, default: Any = None) -> Any:
    """Value at ``a/b/c`` inside a nested dict, or ``default`` when any part is absent."""
    node: Any = tree
    for part in [p for p in path.split("/") if p]:
        if not isinstance(node, Mapping) or part not in node:
            return default
        node = node[part]
    return node


def search(scopes: Sequence[Tree], key: str, default: Any = None) -> Any:
    """ros::NodeHandle::searchParam: the first scope (innermost first) holding ``key`` wins."""
    for scope in scopes:
        if isinstance(scope, Mapping) and key in scope:
            return scope[key]
    return default


def parse_footprint(value: Any) -> List[Tuple[float, float]]:
    """Footprint from a list of [x, y] pairs or costmap_2d's string form "[[x, y], ...]"."""
    if isinstance(value, str):
        import ast

        text = value.strip()
        if not text or text == "[]":
            return []
        try:
            value = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            raise ValueError(f"footprint string {value!r} is not of the form [[x1, y1], [x2, y2], ...]") from None
    points = []
    for point in value or []:
        if len(point) != 2:
            raise ValueError(f"footprint point {point!r} must be [x, y]")
        points.append((float(point[0]), float(point[1])))
    if points and len(points) < 3:
        raise ValueError(f"footprint needs at least 3 points, got {len(points)}")
    return points


def footprint_from_radius(radius: float) -> List[Tuple[float, float]]:
    """costmap_2d::makeFootprintFromRadius: a 16-gon of the given radius (``footprint.circle``)."""
    return [(x, y) for x, y in fpk.circle(radius).tolist()]


def pad_footprint(points: Sequence[Tuple[float, float]], padding: float) -> List[Tuple[float, float]]:
    """costmap_2d::padFootprint (``footprint.pad``): every point moved outwards by ``padding`` along its signs."""
    return [(x, y) for x, y in fpk.pad(points, padding).tolist()]


def footprint_radii(points: Sequence[Tuple[float, float]]) -> Tuple[float, float]:
    """(inscribed, circumscribed) radius of a polygon about the origin, as calculateMinAndMaxDistances."""
    if not points:
        return 0.0, 0.0
    inscribed, circumscribed = math.inf, 0.0
    n = len(points)
    for i in range(n):
        x1, y1 = points[i]
        x2, y2 = points[(i + 1) % n]
        circumscribed = max(circumscribed, math.hypot(x1, y1))
        dx, dy = x2 - x1, y2 - y1
        seg2 = dx * dx + dy * dy
        t = 0.0 if seg2 == 0 else max(0.0, min(1.0, -(x1 * dx + y1 * dy) / seg2))
        inscribed = min(inscribed, math.hypot(x1 + t * dx, y1 + t * dy))
    return inscribed, circumscribed


@dataclass
class ObservationSourceParams:
    """One obstacle-layer observation source (costmap_2d ObstacleLayer::onInitialize)."""

    name: str
    topic: str
    sensor_frame: str = ""
    data_type: str = "PointCloud"
    marking: bool = True
    clearing: bool = False
    expected_update_rate: float = 0.0
    observation_persistence: float = 0.0
    min_obstacle_height: float = 0.0
    max_obstacle_height: float = 2.0
    obstacle_range: float = 2.5
    raytrace_range: float = 3.0
    inf_is_valid: bool = False


@dataclass
class CostmapParams:
    """One Costmap2DROS (``global_costmap`` or ``local_costmap``) and its layers."""

    name: str
    global_frame: str = "map"
    robot_base_frame: str = "base_link"
    transform_tolerance: float = 0.3
    update_frequency: float = 5.0
    publish_frequency: float = 0.0
    rolling_window: bool = False
    width: float = 10.0
    height: float = 10.0
    resolution: float = 0.05
    origin_x: float = 0.0
    origin_y: float = 0.0
    footprint: List[Tuple[float, float]] = field(default_factory=list)
    robot_radius: float = 0.46
    footprint_padding: float = 0.01
    # layers
    static_layer: bool = False
    map_topic: str = "map"
    first_map_only: bool = False
    track_unknown_space: bool = True  # static layer
    unknown_cost_value: int = -1
    lethal_cost_threshold: int = 100
    trinary_costmap: bool = True
    obstacle_layer: bool = True
    obstacle_track_unknown_space: bool = False
    observation_sources: List[ObservationSourceParams] = field(default_factory=list)
    inflation_layer: bool = True
    inflation_radius: float = 0.55
    cost_scaling_factor: float = 10.0
    inflate_unknown: bool = False

    @property
    def padded_footprint(self) -> List[Tuple[float, float]]:
        """The footprint the costmap uses: the polygon (or a 16-gon of robot_radius), padded."""
        base = self.footprint if self.footprint else footprint_from_radius(self.robot_radius)
        return pad_footprint(base, self.footprint_padding)

    @property
    def inscribed_radius(self) -> float:
        return footprint_radii(self.padded_footprint)[0]

    @property
    def circumscribed_radius(self) -> float:
        return footprint_radii(self.padded_footprint)[1]

    @classmethod
    def from_tree(cls, name: str, node_tree: Tree) -> CostmapParams:
        """Read ``~<name>/...`` the way Costmap2DROS and its layer plugins read it."""
        tree: Tree = get_path(node_tree, name, {}) or {}
        p = cls(name=name)

        def val(key: str, default: Any) -> Any:
            return tree.get(key, default)

        p.global_frame = str(val("global_frame", p.global_frame))
        p.robot_base_frame = str(val("robot_base_frame", p.robot_base_frame))
        for key in ("transform_tolerance", "update_frequency", "publish_frequency", "width", "height",
                    "resolution", "origin_x", "origin_y", "footprint_padding"):
            setattr(p, key, as_float(val(key, getattr(p, key)), f"~{name}/{key}"))
        p.rolling_window = as_bool(val("rolling_window", p.rolling_window), f"~{name}/rolling_window")
        as_float(p.resolution, f"~{name}/resolution", minimum=0, exclusive_minimum=True)
        # footprint and robot_radius are found with searchParam: the costmap's namespace, then move_base's.
        scopes = [tree, node_tree]
        footprint = search(scopes, "footprint", None)
        if footprint is not None:
            p.footprint = parse_footprint(footprint)
        p.robot_radius = as_float(search(scopes, "robot_radius", p.robot_radius), f"~{name}/robot_radius")

        plugins = tree.get("plugins")
        if isinstance(plugins, list) and plugins:
            p.static_layer = p.obstacle_layer = p.inflation_layer = False
            for plugin in plugins:
                if not isinstance(plugin, Mapping) or "name" not in plugin or "type" not in plugin:
                    raise ValueError(f"~{name}/plugins entries need a name and a type, got {plugin!r}")
                kind = str(plugin["type"])
                sub: Tree = tree.get(str(plugin["name"]), {}) or {}
                if kind.endswith("StaticLayer"):
                    p.static_layer = True
                    p._read_static(sub, name)
                elif kind.endswith(("ObstacleLayer", "VoxelLayer")):
                    p.obstacle_layer = True
                    p._read_obstacles(sub, [sub, tree, node_tree], name)
                elif kind.endswith("InflationLayer"):
                    p.inflation_layer = True
                    p._read_inflation(sub, name)
        else:
            # Pre-Hydro parameters (what TurtleBot3 and navigation_stage use): loadOldParameters.
            p.static_layer = as_bool(tree.get("static_map", False), f"~{name}/static_map")
            if p.static_layer:
                p._read_static(tree, name)
            p.obstacle_layer = True
            p._read_obstacles(tree, [tree, node_tree], name)
            p.inflation_layer = True
            p._read_inflation(tree, name)
        return p

    def _read_static(self, sub: Tree, name: str) -> None:
        self.map_topic = str(sub.get("map_topic", self.map_topic))
        self.first_map_only = as_bool(sub.get("first_map_only", self.first_map_only), f"~{name}/first_map_only")
        self.track_unknown_space = as_bool(sub.get("track_unknown_space", self.track_unknown_space),
                                         f"~{name}/track_unknown_space")
        self.unknown_cost_value = int(sub.get("unknown_cost_value", self.unknown_cost_value))
        self.lethal_cost_threshold = int(sub.get("lethal_cost_threshold", self.lethal_cost_threshold))
        self.trinary_costmap = as_bool(sub.get("trinary_costmap", self.trinary_costmap), f"~{name}/trinary_costmap")

    def _read_obstacles(self, sub: Tree, scopes: List[Tree], name: str) -> None:
        self.obstacle_track_unknown_space = as_bool(
            sub.get("track_unknown_space", self.obstacle_track_unknown_space), f"~{name}/track_unknown_space")
        names = str(sub.get("observation_sources", "") or "").split()
        self.observation_sources = []
        for source in names:
            s: Tree = sub.get(source, {}) or {}
            if not isinstance(s, Mapping):
                raise ValueError(f"~{name}/{source} must be a dict of observation-source parameters")
            src_scopes = [s] + scopes
            o = ObservationSourceParams(name=source, topic=str(s.get("topic", source)))
            o.sensor_frame = str(s.get("sensor_frame", o.sensor_frame))
            o.data_type = as_choice(str(s.get("data_type", o.data_type)), f"~{name}/{source}/data_type",
                                    ("LaserScan", "PointCloud", "PointCloud2"))
            o.marking = as_bool(s.get("marking", o.marking), f"~{name}/{source}/marking")
            o.clearing = as_bool(s.get("clearing", o.clearing), f"~{name}/{source}/clearing")
            for key in ("expected_update_rate", "observation_persistence", "min_obstacle_height",
                        "max_obstacle_height"):
                setattr(o, key, as_float(s.get(key, getattr(o, key)), f"~{name}/{source}/{key}"))
            o.inf_is_valid = as_bool(s.get("inf_is_valid", o.inf_is_valid), f"~{name}/{source}/inf_is_valid")
            o.obstacle_range = as_float(search(src_scopes, "obstacle_range", o.obstacle_range),
                                        f"~{name}/obstacle_range")
            o.raytrace_range = as_float(search(src_scopes, "raytrace_range", o.raytrace_range),
                                        f"~{name}/raytrace_range")
            self.observation_sources.append(o)

    def _read_inflation(self, sub: Tree, name: str) -> None:
        self.inflation_radius = as_float(sub.get("inflation_radius", self.inflation_radius),
                                         f"~{name}/inflation_radius")
        self.cost_scaling_factor = as_float(sub.get("cost_scaling_factor", self.cost_scaling_factor),
                                          f"~{name}/cost_scaling_factor")
        self.inflate_unknown = as_bool(sub.get("inflate_unknown", self.inflate_unknown), f"~{name}/inflate_unknown")


@dataclass
class NavfnParams:
    """``~NavfnROS/...`` (navfn_ros.cpp)."""

    allow_unknown: bool = True
    default_tolerance: float = 0.0
    visualize_potential: bool = False
    planner_window_x: float = 0.0
    planner_window_y: float = 0.0

    @classmethod
    def from_tree(cls, node_tree: Tree, name: str = "NavfnROS") -> NavfnParams:
        t: Tree = get_path(node_tree, name, {}) or {}
        p = cls()
        for key in ("allow_unknown", "visualize_potential"):
            setattr(p, key, as_bool(t.get(key, getattr(p, key)), f"~{name}/{key}"))
        for key in ("default_tolerance", "planner_window_x", "planner_window_y"):
            setattr(p, key, as_float(t.get(key, getattr(p, key)), f"~{name}/{key}"))
        return p


def _deprecated(t: Tree, new: str, old: str, default: Any) -> Any:
    """nav_core::loadParameterWithDeprecation: the new name wins, the old one is still honoured."""
    if new in t:
        return t[new]
    return t.get(old, default)


@dataclass
class TrajectoryPlannerParams:
    """``~TrajectoryPlannerROS/...`` (trajectory_planner_ros.cpp, Noetic)."""

    acc_lim_x: float = 2.5
    acc_lim_y: float = 2.5
    acc_lim_theta: float = 3.2
    max_vel_x: float = 0.5
    min_vel_x: float = 0.1
    max_vel_theta: float = 1.0
    min_vel_theta: float = -1.0
    min_in_place_vel_theta: float = 0.4
    escape_vel: float = -0.1
    holonomic_robot: bool = True
    sim_time: float = 1.0
    sim_granularity: float = 0.025
    angular_sim_granularity: float = 0.025
    vx_samples: int = 3
    vtheta_samples: int = 20
    path_distance_bias: float = 0.6
    goal_distance_bias: float = 0.8
    occdist_scale: float = 0.01
    heading_lookahead: float = 0.325
    oscillation_reset_dist: float = 0.05
    escape_reset_dist: float = 0.10
    escape_reset_theta: float = math.pi / 4
    meter_scoring: bool = False
    dwa: bool = True
    prune_plan: bool = True
    xy_goal_tolerance: float = 0.10
    yaw_goal_tolerance: float = 0.05
    latch_xy_goal_tolerance: bool = False
    sim_period: float = 0.05

    @classmethod
    def from_tree(cls, node_tree: Tree, name: str = "TrajectoryPlannerROS") -> TrajectoryPlannerParams:
        t: Tree = get_path(node_tree, name, {}) or {}
        p = cls()
        for key in ("acc_lim_x", "acc_lim_y", "max_vel_x", "min_vel_x", "escape_vel", "sim_time", "sim_granularity",
                    "path_distance_bias", "goal_distance_bias", "occdist_scale", "heading_lookahead",
                    "oscillation_reset_dist", "escape_reset_dist", "escape_reset_theta", "xy_goal_tolerance",
                    "yaw_goal_tolerance"):
            setattr(p, key, as_float(t.get(key, getattr(p, key)), f"~{name}/{key}"))
        p.acc_lim_theta = as_float(_deprecated(t, "acc_lim_theta", "acc_lim_th", p.acc_lim_theta),
                                   f"~{name}/acc_lim_theta")
        p.max_vel_theta = as_float(_deprecated(t, "max_vel_theta", "max_rotational_vel", p.max_vel_theta),
                                   f"~{name}/max_vel_theta")
        p.min_vel_theta = as_float(t.get("min_vel_theta", -p.max_vel_theta), f"~{name}/min_vel_theta")
        p.min_in_place_vel_theta = as_float(
            _deprecated(t, "min_in_place_vel_theta", "min_in_place_rotational_vel", p.min_in_place_vel_theta),
            f"~{name}/min_in_place_vel_theta")
        p.escape_vel = as_float(_deprecated(t, "escape_vel", "backup_vel", p.escape_vel), f"~{name}/escape_vel")
        p.angular_sim_granularity = as_float(t.get("angular_sim_granularity", p.sim_granularity),
                                           f"~{name}/angular_sim_granularity")
        p.vx_samples = max(1, int(t.get("vx_samples", p.vx_samples)))
        p.vtheta_samples = max(1, int(t.get("vtheta_samples", p.vtheta_samples)))
        for key in ("holonomic_robot", "meter_scoring", "dwa", "prune_plan", "latch_xy_goal_tolerance"):
            setattr(p, key, as_bool(t.get(key, getattr(p, key)), f"~{name}/{key}"))
        # searchParam("controller_frequency") upwards from ~TrajectoryPlannerROS.
        freq = as_float(search([t, node_tree], "controller_frequency", MoveBaseParams.controller_frequency),
                        "~controller_frequency")
        p.sim_period = 1.0 / freq if freq > 0 else 0.05
        if p.max_vel_x < p.min_vel_x:
            raise ValueError(f"~{name}/max_vel_x ({p.max_vel_x}) is below min_vel_x ({p.min_vel_x})")
        return p


@dataclass
class RecoveryParams:
    """One entry of ``recovery_behaviors`` with the parameters its plugin reads from ``~<name>/``."""

    name: str
    type: str
    reset_distance: float = 3.0
    layer_names: List[str] = field(default_factory=lambda: ["obstacle_layer"])
    affected_maps: str = "both"
    force_updating: bool = False
    sim_granularity: float = 0.017
    frequency: float = 20.0

    @property
    def kind(self) -> str:
        """``clear`` or ``rotate`` (the two behaviours the stand-in implements)."""
        if self.type.endswith("ClearCostmapRecovery"):
            return "clear"
        if self.type.endswith("RotateRecovery"):
            return "rotate"
        return "unsupported"


@dataclass
class MoveBaseParams:
    """Every parameter the stand-in move_base reads from its private namespace."""

    base_global_planner: str = "navfn/NavfnROS"
    base_local_planner: str = "base_local_planner/TrajectoryPlannerROS"
    controller_frequency: float = 20.0
    planner_frequency: float = 0.0
    planner_patience: float = 5.0
    controller_patience: float = 15.0
    max_planning_retries: int = -1
    oscillation_timeout: float = 0.0
    oscillation_distance: float = 0.5
    make_plan_clear_costmap: bool = True
    make_plan_add_unreachable_goal: bool = True
    inscribed_radius: float = 0.325
    circumscribed_radius: float = 0.46
    clearing_radius: float = 0.46
    conservative_reset_dist: float = 3.0
    shutdown_costmaps: bool = False
    clearing_rotation_allowed: bool = True
    recovery_behavior_enabled: bool = True
    global_frame: str = "map"
    robot_base_frame: str = "base_link"
    recovery_behaviors: List[RecoveryParams] = field(default_factory=list)
    recovery_list_problem: str = ""
    global_costmap: CostmapParams = field(default_factory=lambda: CostmapParams("global_costmap"))
    local_costmap: CostmapParams = field(default_factory=lambda: CostmapParams("local_costmap"))
    navfn: NavfnParams = field(default_factory=NavfnParams)
    planner: TrajectoryPlannerParams = field(default_factory=TrajectoryPlannerParams)

    @classmethod
    def from_tree(cls, tree: Optional[Tree]) -> MoveBaseParams:
        """Read the private tree of a move_base node; raises ValueError naming a malformed parameter."""
        tree = tree or {}
        p = cls()
        p.base_global_planner = str(tree.get("base_global_planner", p.base_global_planner))
        p.base_local_planner = str(tree.get("base_local_planner", p.base_local_planner))
        for key in ("controller_frequency", "planner_frequency", "planner_patience", "controller_patience",
                    "oscillation_timeout", "oscillation_distance", "conservative_reset_dist"):
            setattr(p, key, as_float(tree.get(key, getattr(p, key)), f"~{key}"))
        as_float(p.controller_frequency, "~controller_frequency", minimum=0, exclusive_minimum=True)
        p.max_planning_retries = int(tree.get("max_planning_retries", p.max_planning_retries))
        for key in ("make_plan_clear_costmap", "make_plan_add_unreachable_goal", "shutdown_costmaps",
                    "clearing_rotation_allowed", "recovery_behavior_enabled"):
            setattr(p, key, as_bool(tree.get(key, getattr(p, key)), f"~{key}"))
        p.global_frame = str(get_path(tree, "global_costmap/global_frame", p.global_frame))
        p.robot_base_frame = str(get_path(tree, "global_costmap/robot_base_frame", p.robot_base_frame))
        p.inscribed_radius = as_float(get_path(tree, "local_costmap/inscribed_radius", p.inscribed_radius),
                                      "~local_costmap/inscribed_radius")
        p.circumscribed_radius = as_float(get_path(tree, "local_costmap/circumscribed_radius", p.circumscribed_radius),
                                          "~local_costmap/circumscribed_radius")
        p.clearing_radius = as_float(tree.get("clearing_radius", p.circumscribed_radius), "~clearing_radius")
        p.global_costmap = CostmapParams.from_tree("global_costmap", tree)
        p.local_costmap = CostmapParams.from_tree("local_costmap", tree)
        p.navfn = NavfnParams.from_tree(tree)
        p.planner = TrajectoryPlannerParams.from_tree(tree)
        p.recovery_behaviors, p.recovery_list_problem = _read_recoveries(tree, p)
        return p


def _recovery(tree: Tree, name: str, kind: str, default_reset: Optional[float] = None) -> RecoveryParams:
    sub: Tree = tree.get(name, {}) or {}
    r = RecoveryParams(name=name, type=kind)
    if default_reset is not None:
        r.reset_distance = default_reset
    r.reset_distance = as_float(sub.get("reset_distance", r.reset_distance), f"~{name}/reset_distance")
    layers = sub.get("layer_names", r.layer_names)
    r.layer_names = [str(x) for x in layers] if isinstance(layers, list) else r.layer_names
    r.affected_maps = str(sub.get("affected_maps", r.affected_maps))
    r.force_updating = as_bool(sub.get("force_updating", r.force_updating), f"~{name}/force_updating")
    r.sim_granularity = as_float(sub.get("sim_granularity", r.sim_granularity), f"~{name}/sim_granularity")
    r.frequency = as_float(sub.get("frequency", r.frequency), f"~{name}/frequency")
    return r


def _read_recoveries(tree: Tree, p: MoveBaseParams) -> Tuple[List[RecoveryParams], str]:
    """loadRecoveryBehaviors, falling back to loadDefaultRecoveryBehaviors on a malformed list.

    Returns the list and, when the user's list was rejected, the reason (the node logs it as the
    real one does before using the defaults).
    """
    problem = ""
    raw = tree.get("recovery_behaviors", _MISSING)
    if raw is not _MISSING:
        if not isinstance(raw, list):
            problem = ("The recovery behavior specification must be a list. "
                       "We'll use the default recovery behaviors instead.")
        else:
            names: List[str] = []
            out: List[RecoveryParams] = []
            for entry in raw:
                if not isinstance(entry, Mapping):
                    problem = ("Recovery behaviors must be specified as maps. "
                               "We'll use the default recovery behaviors instead.")
                    break
                if "name" not in entry or "type" not in entry:
                    problem = ("Recovery behaviors must have a name and a type and this does not. "
                               "Using the default recovery behaviors instead.")
                    break
                if entry["name"] in names:
                    problem = (f"A recovery behavior with the name {entry['name']} already exists, this is not "
                               "allowed. Using the default recovery behaviors instead.")
                    break
                names.append(str(entry["name"]))
                out.append(_recovery(tree, str(entry["name"]), str(entry["type"])))
            if not problem:
                return out, ""
    defaults = [_recovery(tree, "conservative_reset", "clear_costmap_recovery/ClearCostmapRecovery",
                          p.conservative_reset_dist)]
    # loadDefaultRecoveryBehaviors overwrites these two reset distances on the parameter server.
    defaults[0].reset_distance = p.conservative_reset_dist
    if p.clearing_rotation_allowed:
        defaults.append(_recovery(tree, "rotate_recovery", "rotate_recovery/RotateRecovery"))
    aggressive = _recovery(tree, "aggressive_reset", "clear_costmap_recovery/ClearCostmapRecovery")
    aggressive.reset_distance = p.circumscribed_radius * 4
    defaults.append(aggressive)
    if p.clearing_rotation_allowed:
        defaults.append(_recovery(tree, "rotate_recovery", "rotate_recovery/RotateRecovery"))
    return defaults, problem


def as_dict(params: Any) -> Dict[str, Any]:
    """Dataclass to plain dict, for logging the effective configuration."""
    from dataclasses import asdict

    return asdict(params)
