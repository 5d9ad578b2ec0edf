"""Mission files: the goals a set of agents must reach, validated before anything moves.

A mission is YAML (or the same structure as a dict, e.g. from a ROS parameter)::

    name: two_robots             # optional, for logs and the summary
    frame_id: map                # goals are sent in this frame (default map)
    goal_timeout_s: 120.0        # the dispatcher's own per-goal timeout (move_base has none)
    max_attempts: 2              # tries of one goal on one agent before another agent takes it
    max_agents_per_goal: 0       # how many different agents may try a goal (0 = all of them)
    reassign_waypoints: true     # may an agent's own waypoint go to another agent if it fails?
    agents: [turtle_0, turtle_1] # optional when the dispatcher is given its agents
    waypoints:                   # per-agent ordered lists ...
      turtle_0:
        - {id: a0, x: 1.0, y: 2.0, yaw: 0.0}
    pool:                        # ... and/or a shared pool, assigned cooperatively
      - {id: p0, x: 3.0, y: 1.5, timeout_s: 60}

A goal entry has ``x`` and ``y`` (metres, required), ``yaw`` (radians, default 0), ``id``
(default ``<agent>/<index>`` or ``pool/<index>``) and ``timeout_s`` (overrides the mission's).

Validation collects every problem and raises one :class:`MissionError` that names each bad entry
(``waypoints.turtle_0[1] (id 'a1'): x is missing``), so a user fixes the file in one pass.
Whether a goal lies on the map is asked through a :data:`MapCheck` callback, so this module needs
no map library: :func:`bounds_check` and :func:`grid_check` build the usual ones.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
import yaml

from nimblenav.validators import as_bool, as_float, as_int

#: ``check(x, y)`` returns None when a goal may be sent there, else the reason it may not.
MapCheck = Callable[[float, float], Optional[str]]

_GOAL_KEYS = {"id", "x", "y", "yaw", "timeout_s"}
_TOP_KEYS = {"name", "frame_id", "goal_timeout_s", "max_attempts", "max_agents_per_goal",
             "reassign_waypoints", "agents", "waypoints", "pool"}
# A ROS graph resource name without a leading slash: turtle_0, robots/turtle_1.
_AGENT_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*$")


class MissionError(ValueError):
    """A mission that must not be run; ``problems`` lists every bad entry, each named."""

    def __init__(self, problems: Sequence[str], source: str = "mission") -> None:
        self.problems = list(problems)
        self.source = source
        lines = "\n  - ".join(self.problems)
        super().__init__(f"{source} refused ({len(self.problems)} problem(s)):\n  - {lines}")


@dataclass(frozen=True)
class GoalSpec:
    """One goal of a mission.

    ``agent`` is the agent whose own waypoint list it came from (None for a pool goal) and
    ``order`` its index there; ``entry`` names the entry in the file, for messages.
    """

    goal_id: str
    x: float
    y: float
    yaw: float = 0.0
    agent: Optional[str] = None
    order: int = 0
    timeout_s: Optional[float] = None
    entry: str = ""

    def quaternion(self) -> Tuple[float, float, float, float]:
        """The yaw as a unit quaternion (x, y, z, w) about the vertical axis.

        move_base aborts goals whose quaternion is not normalised or not vertical, so it is
        always built from the yaw, never taken from the file.
        """
        half = 0.5 * self.yaw
        qz, qw = math.sin(half), math.cos(half)
        norm = math.hypot(qz, qw)  # 1 up to rounding; normalise anyway, it is what move_base checks
        return (0.0, 0.0, qz / norm, qw / norm)


@dataclass(frozen=True)
class Mission:
    """A validated mission: the goals and the retry policy the dispatcher applies to them."""

    goals: Tuple[GoalSpec, ...]
    agents: Tuple[str, ...]
    name: str = "mission"
    frame_id: str = "map"
    goal_timeout_s: float = 120.0
    max_attempts: int = 2
    max_agents_per_goal: int = 0
    reassign_waypoints: bool = True
    source: str = field(default="mission", compare=False)

    def goal(self, goal_id: str) -> GoalSpec:
        """The goal with that id (KeyError if there is none)."""
        for goal in self.goals:
            if goal.goal_id == goal_id:
                return goal
        raise KeyError(goal_id)

    def timeout_for(self, goal: GoalSpec) -> float:
        """The dispatcher's timeout for one goal: its own, else the mission's."""
        return goal.timeout_s if goal.timeout_s is not None else self.goal_timeout_s


def bounds_check(x_min: float, y_min: float, x_max: float, y_max: float) -> MapCheck:
    """A check that refuses goals outside the rectangle [x_min, x_max] x [y_min, y_max]."""

    def check(x: float, y: float) -> Optional[str]:
        if x_min <= x <= x_max and y_min <= y <= y_max:
            return None
        return (f"({x:g}, {y:g}) is off the map, which spans x {x_min:g}..{x_max:g}, "
                f"y {y_min:g}..{y_max:g}")

    return check


def grid_check(grid: np.ndarray, resolution: float, origin: Sequence[float] = (0.0, 0.0),
               refuse_occupied: bool = False, occupied_threshold: int = 65,
               refuse_unknown: bool = False) -> MapCheck:
    """A check against an occupancy grid in OccupancyGrid order (row 0 at the bottom).

    A goal outside the grid is always refused. A goal in an occupied or unknown cell is refused
    only when asked: by default move_base is left to judge it, and it reports ABORTED with its
    reason, which is what a user of the real stack sees. As in costmap_2d the origin's yaw is
    ignored.
    """
    grid = np.asarray(grid)
    if grid.ndim != 2 or grid.size == 0:
        raise ValueError(f"grid_check: expected a non-empty (H, W) grid, got shape {grid.shape}")
    if not (math.isfinite(resolution) and resolution > 0):
        raise ValueError(f"grid_check: resolution must be a positive number, got {resolution!r}")
    height, width = grid.shape
    ox, oy = float(origin[0]), float(origin[1])
    outer = bounds_check(ox, oy, ox + width * resolution, oy + height * resolution)

    def check(x: float, y: float) -> Optional[str]:
        col = int(math.floor((x - ox) / resolution))
        row = int(math.floor((y - oy) / resolution))
        if not (0 <= col < width and 0 <= row < height):
            return outer(x, y) or f"({x:g}, {y:g}) is off the map"
        value = int(grid[row, col])
        if refuse_unknown and value < 0:
            return f"({x:g}, {y:g}) lies in unknown space (cell row {row}, col {col})"
        if refuse_occupied and value >= occupied_threshold:
            return f"({x:g}, {y:g}) lies in an obstacle (cell row {row}, col {col} = {value})"
        return None

    return check


def _checked(problems: List[str], convert: Callable[..., Any], value: Any, name: str, **limits: Any) -> Any:
    """``convert(value, name, strict=True, **limits)``, or None after recording why it failed.

    A mission reports every bad entry at once, so the validator's error is collected, not raised;
    ``strict`` because YAML gives numbers and booleans their own types (a quoted "1" is a mistake).
    """
    try:
        return convert(value, name, strict=True, **limits)
    except ValueError as exc:
        problems.append(str(exc))
        return None


def _goal(entry: Any, where: str, agent: Optional[str], order: int, default_id: str,
          problems: List[str]) -> Optional[GoalSpec]:
    if not isinstance(entry, Mapping):
        problems.append(f"{where}: expected a mapping with x and y, got {entry!r}")
        return None
    goal_id = entry.get("id", default_id)
    if not isinstance(goal_id, (str, int)) or isinstance(goal_id, bool) or str(goal_id) == "":
        problems.append(f"{where}: id must be a non-empty string, got {goal_id!r}")
        return None
    goal_id = str(goal_id)
    label = f"{where} (id {goal_id!r})"
    before = len(problems)
    unknown = sorted(str(k) for k in entry if k not in _GOAL_KEYS)
    if unknown:
        problems.append(f"{label}: unknown field(s) {', '.join(unknown)}; "
                        f"allowed: {', '.join(sorted(_GOAL_KEYS))}")
    coords = {}
    for name in ("x", "y"):
        if name not in entry:
            problems.append(f"{label}: {name} is missing")
        else:
            coords[name] = _checked(problems, as_float, entry[name], f"{label}: {name}")
    yaw = _checked(problems, as_float, entry.get("yaw", 0.0), f"{label}: yaw")
    timeout = None
    if "timeout_s" in entry:
        timeout = _checked(problems, as_float, entry["timeout_s"], f"{label}: timeout_s",
                           minimum=0, exclusive_minimum=True)
    if len(problems) > before:
        return None
    return GoalSpec(goal_id=goal_id, x=coords["x"], y=coords["y"], yaw=yaw, agent=agent,
                    order=order, timeout_s=timeout, entry=where)


def _agents(data: Mapping, agents: Optional[Sequence[str]], problems: List[str]) -> List[str]:
    declared = data.get("agents")
    if declared is not None and (not isinstance(declared, (list, tuple))
                                 or not all(isinstance(a, str) for a in declared)):
        problems.append(f"agents: expected a list of namespaces, got {declared!r}")
        declared = None
    chosen = list(agents) if agents is not None else list(declared or [])
    if not chosen:
        problems.append("agents: no agents given (set the dispatcher's ~agents or the mission's agents)")
    for name in chosen:
        if not isinstance(name, str) or not _AGENT_RE.match(name.strip("/")):
            problems.append(f"agents: {name!r} is not a valid namespace (e.g. turtle_0)")
    if len(set(chosen)) != len(chosen):
        problems.append(f"agents: duplicate names in {chosen}")
    if agents is not None and declared:
        for name in declared:
            if name not in chosen:
                problems.append(f"agents: the mission names unknown agent {name!r}; known: {chosen}")
    return [a.strip("/") for a in chosen if isinstance(a, str)]


def _policy(data: Mapping, problems: List[str]) -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    out["goal_timeout_s"] = _checked(problems, as_float, data.get("goal_timeout_s", 120.0), "mission: goal_timeout_s",
                                     minimum=0, exclusive_minimum=True)
    for name, default, low in (("max_attempts", 2, 1), ("max_agents_per_goal", 0, 0)):
        value = data.get(name, default)
        _checked(problems, as_int, value, f"mission: {name}", minimum=low)
        out[name] = value
    reassign = data.get("reassign_waypoints", True)
    _checked(problems, as_bool, reassign, "mission: reassign_waypoints")
    out["reassign_waypoints"] = reassign
    frame = data.get("frame_id", "map")
    if not isinstance(frame, str) or not frame.strip("/"):
        problems.append(f"mission: frame_id must be a frame name, got {frame!r}")
    out["frame_id"] = str(frame).strip("/")
    out["name"] = str(data.get("name", "mission"))
    return out


def _waypoint_goals(data: Mapping, known_agents: List[str], problems: List[str]) -> List[GoalSpec]:
    """The goals of the per-agent ``waypoints`` lists, in file order; bad entries go to ``problems``."""
    goals: List[GoalSpec] = []
    waypoints = data.get("waypoints") or {}
    if not isinstance(waypoints, Mapping):
        problems.append(f"waypoints: expected a mapping agent -> list of goals, got {waypoints!r}")
        waypoints = {}
    for agent, entries in waypoints.items():
        agent_name = str(agent).strip("/")
        if agent_name not in known_agents:
            problems.append(f"waypoints.{agent}: unknown agent {agent!r}; known agents: {known_agents}")
            continue
        if not isinstance(entries, (list, tuple)):
            problems.append(f"waypoints.{agent}: expected a list of goals, got {entries!r}")
            continue
        for i, entry in enumerate(entries):
            goal = _goal(entry, f"waypoints.{agent}[{i}]", agent_name, i, f"{agent_name}/{i}", problems)
            if goal is not None:
                goals.append(goal)
    return goals


def _pool_goals(data: Mapping, problems: List[str]) -> List[GoalSpec]:
    """The goals of the shared ``pool``, in file order; bad entries go to ``problems``."""
    goals: List[GoalSpec] = []
    pool = data.get("pool") or []
    if not isinstance(pool, (list, tuple)):
        problems.append(f"pool: expected a list of goals, got {pool!r}")
        pool = []
    for i, entry in enumerate(pool):
        goal = _goal(entry, f"pool[{i}]", None, i, f"pool/{i}", problems)
        if goal is not None:
            goals.append(goal)
    return goals


def _check_goals(goals: Sequence[GoalSpec], map_check: Optional[MapCheck], problems: List[str]) -> None:
    """Record duplicate ids and goals the map check refuses, goal by goal in order."""
    seen: Dict[str, str] = {}
    for goal in goals:
        if goal.goal_id in seen:
            problems.append(f"{goal.entry}: id {goal.goal_id!r} is already used by {seen[goal.goal_id]}")
        seen.setdefault(goal.goal_id, goal.entry)
        if map_check is not None:
            reason = map_check(goal.x, goal.y)
            if reason:
                problems.append(f"{goal.entry} (id {goal.goal_id!r}): {reason}")


def parse_mission(data: Any, agents: Optional[Sequence[str]] = None,
                  map_check: Optional[MapCheck] = None, source: str = "mission") -> Mission:
    """Validate a mission structure and return it; raise :class:`MissionError` naming every problem.

    Args:
        data: the mission as loaded from YAML.
        agents: the agent namespaces the dispatcher drives; None takes the mission's ``agents``.
        map_check: refuses goals that may not be sent (off the map); None skips that check.
        source: the file or parameter the mission came from, for the message.
    """
    if not isinstance(data, Mapping):
        raise MissionError([f"expected a mapping with waypoints and/or pool, got {type(data).__name__}"],
                           source)
    problems: List[str] = []
    unknown = sorted(str(k) for k in data if k not in _TOP_KEYS)
    if unknown:
        problems.append(f"mission: unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(_TOP_KEYS))}")
    known_agents = _agents(data, agents, problems)
    policy = _policy(data, problems)
    goals = _waypoint_goals(data, known_agents, problems) + _pool_goals(data, problems)
    if not goals and not problems:
        problems.append("mission: no goals (give waypoints and/or pool)")
    _check_goals(goals, map_check, problems)
    if problems:
        raise MissionError(problems, source)
    return Mission(goals=tuple(goals), agents=tuple(known_agents), source=source, **policy)


def loads_mission(text: str, agents: Optional[Sequence[str]] = None,
                  map_check: Optional[MapCheck] = None, source: str = "mission") -> Mission:
    """Parse mission YAML text (see :func:`parse_mission`)."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise MissionError([f"not valid YAML: {exc}"], source) from exc
    return parse_mission(data, agents, map_check, source)


def load_mission(path: str, agents: Optional[Sequence[str]] = None,
                 map_check: Optional[MapCheck] = None) -> Mission:
    """Read and validate a mission YAML file (see :func:`parse_mission`)."""
    try:
        with open(path, encoding="utf-8") as handle:
            text = handle.read()
    except OSError as exc:
        raise MissionError([f"cannot read the mission file: {exc.strerror}"], path) from exc
    return loads_mission(text, agents, map_check, path)
