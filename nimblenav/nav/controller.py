"""TrajectoryPlannerROS-like local controller (base_local_planner, dwa: true) in numpy (ROS-free).

Its hot loops are compiled with numba where it is installed (issue 18, :mod:`nimblenav.compiled`;
``NIMBLENAV_NUMBA=0`` for the numpy path): the distance fields (``distance_field``) and their step
costs and seeds (``_plan_field_inputs``, one pass), the plan's pruning and transform, the
samples (``_sample_rates``), and the rollouts (``rollout_cost.Rollouts``: the forward and the
in-place samples in one pass that generates every arc and reads its centre cells, each repeated
sample once; the footprints, nine tenths of the work, checked only for the rollouts a choice
needs, cheapest first, as bounded by what the pass saw). Both paths choose bit for bit the same
commands (tested over a serpentine drive and random cycles). A cycle (bench/controller.py,
medians of 50 on a shared 2-core AMD EPYC, AVX2, the bucket-queue distance fields in both): about
0.4 ms compiled from rest and moving, against 1.6-1.9 and 2.3 ms when every rollout's footprints
were checked; the numpy path about 5.5 and 6.3 ms. One robot of bench/fleet.py's room
(move_base's work offline, 300 cycles, back to back): about 0.6 ms a control cycle against 2.5-2.9 ms.

Each cycle, as base_local_planner's TrajectoryPlanner does:

1. The global plan is brought into the local costmap's frame, pruned behind the robot and cut at
   the edge of the local window; its last point inside the window is the local goal.
2. Two distance fields are built over the local costmap (MapGrid): cells to the nearest plan cell
   and cells to the local goal, 4-connected through non-obstacle cells (scikit-image MCP);
   unreachable cells are impossible. Deliberate difference: steps through the footprint's *side
   band* (closer to an obstacle than the robot's half-width) cost ``SIDE_BAND_WEIGHT`` and plan
   cells there are no targets, so rollouts do not end with the robot's side on a wall tip that
   navfn's plan rounds at 0.08 m (see ``_step_costs``).
3. Velocity samples inside the dynamic window (current velocity +- acceleration x sim_period,
   inside [min_vel, max_vel], the forward speed also capped at distance-to-goal / sim_time) are
   rolled out for ``sim_time``; a rollout whose footprint outline crosses a lethal or unknown cell
   is illegal (``footprint_cost``: the outline's cells exactly, not sampled), one crossing an
   unreachable cell is impossible; the rest cost
   ``path_distance_bias * path_dist + goal_distance_bias * goal_dist + occdist_scale * max_cost``.
   Slow forward rollouts are also checked out to ``heading_lookahead`` metres along their arc (a
   deliberate addition, see ``_pick_avoiding_dead_ends``), so the robot does not creep into a dead
   end beside a wall tip in a narrow corridor.
4. In-place rotations are tried next (preferring the one that faces the goal; a second turn the
   same way forbids the other way until the robot has moved ``oscillation_reset_dist``), also
   while escaping, then a slow escape backwards, as TrajectoryPlanner does. Unlike it, the escape
   must be legal for the next two control periods; and where the padded footprint already grazes
   a lethal cell, rollouts are checked with the unpadded body, so the robot can leave the graze.
5. Within ``xy_goal_tolerance`` the robot stops with its acceleration limits (until its odometry
   reads below 0.01), then turns in place to the goal yaw; the goal is reached as soon as the yaw
   is within ``yaw_goal_tolerance`` (TrajectoryPlannerROS's ``reached_goal_``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, Iterable, List, Optional, Tuple

import numpy as np

from nimblenav.compiled import enabled, jit, register_warm_up
from nimblenav.nav import footprint as fpk
from nimblenav.nav.costmap import INSCRIBED_INFLATED_OBSTACLE, Costmap, inflation_cost
from nimblenav.nav.distance_field import distance_fields
from nimblenav.nav.geometry import Pose2D, shortest_angular_distance
from nimblenav.nav.params import TrajectoryPlannerParams
from nimblenav.nav.rollout_cost import Rollouts, arc_positions, rollout_terms

STOPPED_VEL = 1e-2  # base_local_planner's rot/trans stopped velocity
# step cost (cells) of the distance fields where the footprint's sides would not clear (see _step_costs)
SIDE_BAND_WEIGHT = 4.0


@dataclass
class ControlResult:
    """One computeVelocityCommands outcome: the command, the rollout chosen, and the goal flag."""

    ok: bool
    vx: float = 0.0
    vth: float = 0.0
    trajectory: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    goal_reached: bool = False
    reason: str = ""
    local_plan: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))


def footprint_cost(costmap: Costmap, poses: np.ndarray, footprint: Optional[np.ndarray] = None,
                   grid: Optional[np.ndarray] = None) -> np.ndarray:
    """CostmapModel::footprintCost at each of (N, 3) poses: -1 where illegal, else the worst cost.

    The footprint kernel's ``footprint.footprint_cost`` on ``costmap``: a polygon is illegal when
    its outline (its cells exactly, a corner clip included) crosses a lethal or unknown cell, or its
    centre is off the map; a legal one scores the worst cell under its outline or centre; fewer
    than 3 points is a circle (the centre cell). ``footprint`` replaces the costmap's (padded)
    polygon, e.g. by the unpadded body; ``grid`` is ``costmap.costs`` already padded
    (``footprint.padded_grid``), else they are padded here. Sampling the outline instead once let the padded footprint
    over a lethal wall tip it only clipped and, a centimetre later, made the same motion illegal,
    wedging the robot (issue 7).
    """
    fp = costmap.footprint if footprint is None else footprint
    # padded afresh: the costs may have been changed in place since the costmap's last update
    grid = fpk.padded_grid(costmap.costs) if grid is None else grid
    return fpk.footprint_cost(grid, costmap.origin, costmap.resolution, poses, fp)


def _body(costmap: Costmap) -> np.ndarray:
    """The footprint without ``footprint_padding`` (costmap_2d's padFootprint undone)."""
    return fpk.unpad(costmap.footprint, float(getattr(costmap.params, "footprint_padding", 0.0)))


_thresholds: Dict[Tuple[bytes, float, float, float, bool], Optional[int]] = {}


def _side_band_threshold(costmap: Costmap) -> Optional[int]:
    """Inflation cost at the footprint's half-width (its largest ``|y|``), or None if no wider than inscribed.

    A cell at least this costly is closer to an obstacle than the robot's sides reach. Kept per
    footprint and inflation parameters (a cycle's numpy calls on one value cost more than the fields' glue).
    """
    fp = np.ascontiguousarray(costmap.footprint, dtype=float)
    key = (fp.tobytes(), float(costmap.resolution), float(costmap.inscribed_radius),
           float(costmap.params.cost_scaling_factor), bool(costmap.params.inflation_layer))
    if key not in _thresholds:
        if len(_thresholds) >= 64:  # a bound, in case footprints keep changing
            _thresholds.clear()
        _thresholds[key] = _side_band_threshold_of(costmap)
    return _thresholds[key]


def _side_band_threshold_of(costmap: Costmap) -> Optional[int]:
    """``_side_band_threshold`` computed."""
    fp = costmap.footprint
    if len(fp) < 3 or not costmap.params.inflation_layer:
        return None
    # a cell's edge is half a cell nearer than its centre, from which costmap_2d measures
    half_width = float(np.max(np.abs(fp[:, 1]))) + 0.5 * costmap.resolution
    if half_width <= costmap.inscribed_radius:
        return None
    cost = int(inflation_cost(np.array([half_width]), costmap.inscribed_radius,
                              costmap.params.cost_scaling_factor)[0])
    return cost if 0 < cost < INSCRIBED_INFLATED_OBSTACLE else None


def _distinct(trajs: np.ndarray) -> np.ndarray:
    """(K, N) mask of the poses of (K, N, 3) rollouts that differ from the one before (pose 0 always)."""
    out = np.ones(trajs.shape[:2], dtype=bool)
    out[:, 1:] = np.any(trajs[:, 1:] != trajs[:, :-1], axis=2)
    return out


_IDENTITY = Pose2D(0.0, 0.0, 0.0)

# a chosen command: (vx, vth, its trimmed trajectory)
_Choice = Tuple[float, float, np.ndarray]


def _trimmed(traj: np.ndarray) -> np.ndarray:
    """One rollout without its padding (the repeats of its last pose): ``traj[_distinct(traj[None])[0]]``.

    The three columns' differences or-ed in place: ``np.any`` over a length-3 axis costs twice as much.
    """
    if len(traj) <= 1:
        return traj
    differs = traj[1:] != traj[:-1]
    keep = np.empty(len(traj), dtype=bool)
    keep[0] = True
    np.logical_or(differs[:, 0], differs[:, 1], out=keep[1:])
    keep[1:] |= differs[:, 2]
    return traj[keep]


class _Scored:
    """One set of samples' rollouts, scored: the numpy path's padded (K, N, 3) ``trajs`` and their
    ``_score`` costs, or the compiled ``Rollouts`` (samples ``first`` ... ``first + size - 1`` of
    its), whose costs are worked out only as far as a choice needs them."""

    def __init__(self, costs: Optional[np.ndarray] = None, trajs: Optional[np.ndarray] = None,
                 rollouts: Optional[Rollouts] = None, first: int = 0, size: int = 0) -> None:
        self._costs, self._trajs = costs, trajs
        self._rollouts, self._first, self._size = rollouts, first, size

    def order(self) -> Iterable[int]:
        """The legal rollouts, cheapest first (ties: the lower index first, as a stable argsort)."""
        if self._rollouts is not None:
            return (k - self._first for k in self._rollouts.cheapest(self._first, self._first + self._size))
        assert self._costs is not None
        legal = np.nonzero(self._costs >= 0)[0]
        return (int(i) for i in legal[np.argsort(self._costs[legal], kind="stable")])

    def cost(self, i: int) -> float:
        """Rollout i's cost: -1 illegal, -2 impossible, else the weighted sum."""
        if self._rollouts is not None:
            return self._rollouts.cost(self._first + i)
        assert self._costs is not None
        return float(self._costs[i])

    def may_cost_at_most(self, i: int, best: Optional[float]) -> bool:
        """False where rollout i surely is not legal or costs more than ``best`` (None: no bound).

        The compiled rollouts tell it without checking the footprints; then ``cost`` decides.
        """
        if self._rollouts is not None:
            return self._rollouts.may_cost_at_most(self._first + i, best)
        c = self.cost(i)
        return c >= 0 and (best is None or c <= best)

    def trajectory(self, i: int) -> np.ndarray:
        """Rollout i's trajectory: its poses without the padding's repeats (``_trimmed``)."""
        if self._rollouts is not None:
            return self._rollouts.trajectory(self._first + i)
        assert self._trajs is not None
        return _trimmed(self._trajs[i])

    def end(self, i: int) -> Tuple[float, float, float]:
        """Rollout i's last pose (of a legal rollout)."""
        if self._rollouts is not None:
            return self._rollouts.end(self._first + i)
        assert self._trajs is not None
        ex, ey, eth = self._trajs[i, -1]
        return float(ex), float(ey), float(eth)


_linspaces: Dict[Tuple[float, float, float, float, int], np.ndarray] = {}


def _linspace(start: float, stop: float, num: int) -> np.ndarray:
    """``np.linspace(start, stop, num)``, kept per arguments (their signs too: a zero's sign can
    carry into the samples): the forward speed window sits at its limits cycle after cycle, and
    ``np.linspace`` costs as much as the rest of the window. The array is shared: never written."""
    key = (start, stop, math.copysign(1.0, start), math.copysign(1.0, stop), num)
    found = _linspaces.get(key)
    if found is None:
        if len(_linspaces) >= 256:  # a bound: speeds between the limits rarely repeat
            _linspaces.clear()
        found = _linspaces[key] = np.linspace(start, stop, num)
    return found


def _sign(v: float) -> float:
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


def transform_poses(tf: Pose2D, poses: np.ndarray) -> np.ndarray:
    """Apply planar transform ``tf`` (child->parent) to (N, 3) poses (compiled: ``_transform_kernel``)."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    c, s = math.cos(tf[2]), math.sin(tf[2])
    if enabled():
        out = np.empty(poses.shape)
        _transform_kernel(float(tf[0]), float(tf[1]), float(tf[2]), c, s, np.ascontiguousarray(poses), out)
        return out
    return np.column_stack((tf[0] + c * poses[:, 0] - s * poses[:, 1], tf[1] + s * poses[:, 0] + c * poses[:, 1],
                            poses[:, 2] + tf[2]))


@jit
def _transform_kernel(x: float, y: float, th: float, c: float, s: float, poses: np.ndarray,
                      out: np.ndarray) -> None:  # pragma: no cover - compiled (its twin is tested)
    """``transform_poses``' numpy lines pose by pose, each sum in their order (``c``, ``s``: of ``th``)."""
    for i in range(poses.shape[0]):
        px, py = poses[i, 0], poses[i, 1]
        out[i, 0] = x + c * px - s * py
        out[i, 1] = y + s * px + c * py
        out[i, 2] = poses[i, 2] + th


@jit
def _sample_rates(vx_s: np.ndarray, vth_s: np.ndarray, forward: bool, min_vth: float, dvth: float, n_rot: int,
                  min_in_place: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
    """Every (vx, vth) sample of a cycle, compiled: ``_forward_samples`` (if ``forward``), then the
    in-place ones (vx 0, the driven rates of ``_rotation_samples``); and the sampled and driven rates.

    The same values as the numpy lines: ``min_vth + i * dvth``; numpy's maximum and minimum (the
    second operand where they are equal, a NaN rate kept) for the driven rates.
    """
    n_fwd = vx_s.shape[0] * (vth_s.shape[0] + 1) if forward else 0
    vxs, vths = np.zeros(n_fwd + n_rot), np.zeros(n_fwd + n_rot)
    rot, rot_lim = np.empty(n_rot), np.empty(n_rot)
    if forward:
        i = 0
        for vx in vx_s:
            vxs[i], vths[i] = vx, 0.0  # the straight one first, then the turning ones
            for j in range(vth_s.shape[0]):
                vxs[i + 1 + j], vths[i + 1 + j] = vx, vth_s[j]
            i += vth_s.shape[0] + 1
    for i in range(n_rot):
        r = min_vth + i * dvth
        if r > 0:
            lim = r if r > min_in_place else min_in_place
        else:
            lim = r if (r < -min_in_place or math.isnan(r)) else -min_in_place
        rot[i], rot_lim[i], vths[n_fwd + i] = r, lim, lim
    return vxs, vths, rot, rot_lim


@jit
def _prune_index(plan: np.ndarray, rx: float, ry: float) -> int:  # pragma: no cover - compiled (twin tested)
    """``TrajectoryPlanner._prune``'s cut: the nearest point to ``(rx, ry)`` within the first run of
    points inside 1 m (the first of equals, as ``argmin``), -1 if no point is inside 1 m."""
    n = plan.shape[0]
    k, best = -1, 0.0
    for i in range(n):
        dx, dy = plan[i, 0] - rx, plan[i, 1] - ry
        d2 = dx * dx + dy * dy  # numpy's ``** 2`` of a float array is its square, x * x
        if d2 < 1.0:
            if k < 0 or d2 < best:
                k, best = i, d2
        elif k >= 0:
            break  # the end of the first run
    return k


@jit
def _plan_field_inputs(plan: np.ndarray, ox: float, oy: float, res: float, costs: np.ndarray, threshold: int,
                       weights: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """``_plan_fields``' inputs to the distance fields, compiled: ``weights`` written, the seeds returned.

    ``weights`` as ``_step_costs`` (inf blocked, ``SIDE_BAND_WEIGHT`` in the side band of costs >=
    ``threshold``, -1 for none, else 1); returns the plan's cells ``(row, col)`` in the window,
    each once, in ``np.unique``'s order (row-major), those in the side band left out unless every
    one is in it, and the local goal's cell (that of the last point inside) as a (1, 2) array:
    both (0, 2) where no point is inside. ``plan`` (N, >= 2) in the costmap frame; cells by
    ``Costmap.world_to_cells`` (a division by the resolution).
    """
    h, w = costs.shape
    band = np.zeros(h * w, np.bool_)
    for r in range(h):
        for c in range(w):
            v = costs[r, c]
            if v >= INSCRIBED_INFLATED_OBSTACLE:
                weights[r, c] = np.inf
            elif 0 <= threshold <= v:
                weights[r, c] = SIDE_BAND_WEIGHT
                band[r * w + c] = True
            else:
                weights[r, c] = 1.0
    on_plan = np.zeros(h * w, np.bool_)
    last = -1
    for i in range(plan.shape[0]):
        mx, my = int(np.floor((plan[i, 0] - ox) / res)), int(np.floor((plan[i, 1] - oy) / res))
        if 0 <= mx < w and 0 <= my < h:
            on_plan[my * w + mx] = True
            last = my * w + mx
    if last < 0:
        return np.zeros((0, 2), np.int64), np.zeros((0, 2), np.int64)
    count = roomy = 0
    for u in range(h * w):
        if on_plan[u]:
            count += 1
            roomy += 0 if band[u] else 1
    cells = np.empty((roomy if roomy > 0 else count, 2), np.int64)
    n = 0
    for u in range(h * w):
        if on_plan[u] and (roomy == 0 or not band[u]):
            cells[n, 0], cells[n, 1] = u // w, u % w
            n += 1
    goal = np.empty((1, 2), np.int64)
    goal[0, 0], goal[0, 1] = last // w, last % w
    return cells, goal


class TrajectoryPlanner:
    """The local planner: ``set_plan`` once per global plan, ``compute`` once per control cycle."""

    def __init__(self, params: Optional[TrajectoryPlannerParams] = None) -> None:
        self.params = params or TrajectoryPlannerParams()
        self.global_plan = np.zeros((0, 3))
        self.goal_reached = False
        self.xy_latch = False
        self.rotating_to_goal = False
        self.escaping = False
        self.escape_origin: Optional[Pose2D] = None
        self.stuck_left = self.stuck_right = False
        self.rotating_left = self.rotating_right = False
        self.prev_xy = (0.0, 0.0)
        self._check_fp: Optional[np.ndarray] = None  # footprint the rollouts are checked with (None: padded)
        self._grid: Optional[np.ndarray] = None  # this cycle's padded costs (padded once a cycle)
        self._grid_buffer: Optional[np.ndarray] = None  # where they are padded into, cycle after cycle

    def set_plan(self, plan: np.ndarray) -> bool:
        """Take a new global plan (N, 3) in the global frame; clears the goal latch (setPlan)."""
        plan = np.asarray(plan, dtype=float).reshape(-1, 3)
        self.global_plan = plan.copy()
        self.xy_latch = False
        self.goal_reached = False
        return True

    def is_goal_reached(self) -> bool:
        return self.goal_reached

    # ------------------------------------------------------------------ plan handling
    def _prune(self, robot_global: Pose2D) -> None:
        """Drop the plan up to the point nearest the robot among the leading points (prunePlan)."""
        plan = self.global_plan
        if len(plan) < 2:
            return
        if enabled():
            k = _prune_index(np.ascontiguousarray(plan), float(robot_global[0]), float(robot_global[1]))
            if k >= 0:
                self.global_plan = plan[k:]
            return
        d2 = (plan[:, 0] - robot_global[0]) ** 2 + (plan[:, 1] - robot_global[1]) ** 2
        near = np.nonzero(d2 < 1.0)[0]
        if len(near) == 0:
            return
        # nearest point within the first run of points inside 1 m, so a path that loops back is kept
        first = near[0]
        run_end = first
        while run_end + 1 < len(plan) and d2[run_end + 1] < 1.0:
            run_end += 1
        k = first + int(np.argmin(d2[first:run_end + 1]))
        self.global_plan = plan[k:]

    def _local_plan(self, costmap: Costmap, robot: Pose2D, to_local: Pose2D) -> np.ndarray:
        """The pruned plan in the costmap frame, cut where it leaves the local window (transformGlobalPlan)."""
        local = transform_poses(to_local, self.global_plan)
        w_m, h_m = costmap.size_m
        threshold = max(w_m, h_m) / 2.0
        d = np.hypot(local[:, 0] - robot[0], local[:, 1] - robot[1])
        outside = np.nonzero(d > threshold)[0]
        end = outside[0] if len(outside) else len(local)
        return local[:max(end, 1)]

    def _reset_oscillation_flags(self, robot: Pose2D) -> None:
        """Forget the rotation guards once the robot is ``oscillation_reset_dist`` from its last turn."""
        if math.hypot(robot[0] - self.prev_xy[0], robot[1] - self.prev_xy[1]) > self.params.oscillation_reset_dist:
            self.rotating_left = self.rotating_right = False
            self.stuck_left = self.stuck_right = False

    # ------------------------------------------------------------------ distance fields
    @staticmethod
    def _step_costs(costmap: Costmap) -> Tuple[np.ndarray, np.ndarray]:
        """MCP step costs for the distance fields, and the side band (see below).

        MapGrid steps one per cell through cells below INSCRIBED (253, 254 and 255 block). Deliberate
        difference: costmap_2d's inscribed radius is the *smallest* centre-to-edge distance of the
        footprint, 0.051 m for the Burger's front, while its sides are 0.115 m out, and navfn's plan
        runs through cells between the two (it rounds wall tips and corners at about 0.08 m). Such a
        cell is legal only facing the obstacle; with uniform steps the cheapest rollout ends there, so
        the robot cuts the tip with its side, gets wedged (no legal forward arc, no legal turn) and
        backs out and in again until move_base reports oscillation. In this *side band* (cells at
        least as costly as the inflation cost at the footprint's half-width) a step costs
        ``SIDE_BAND_WEIGHT``; the fields are unchanged wherever the robot has room.
        """
        c = costmap.costs
        blocked = c >= INSCRIBED_INFLATED_OBSTACLE
        weights = np.where(blocked, np.inf, 1.0)
        threshold = _side_band_threshold(costmap)
        if threshold is None:
            return weights, np.zeros(c.shape, dtype=bool)
        band = (c >= threshold) & ~blocked
        weights[band] = SIDE_BAND_WEIGHT
        return weights, band

    @staticmethod
    def _distance_fields(weights: np.ndarray, *seed_sets: np.ndarray) -> List[np.ndarray]:
        """4-connected distances (cells, weighted by ``weights``) from each set of ``(row, col)`` seeds.

        Unreachable or blocked (``inf`` weight) = inf; MapGrid starts seeds at 0 (seeds share one
        weight but for the fallback of _best_trajectory, where the cheapest stands for all). The
        compiled Dijkstra or scikit-image's MCP: ``distance_field.distance_fields``.
        """
        return distance_fields(weights, *seed_sets)

    # ------------------------------------------------------------------ main entry
    def compute(self, costmap: Costmap, robot: Pose2D, velocity: Tuple[float, float],
                to_local: Pose2D = _IDENTITY, robot_global: Optional[Pose2D] = None) -> ControlResult:
        """One control cycle.

        Args:
            costmap: the local costmap (robot pose and rollouts are in its frame).
            robot: robot pose ``(x, y, yaw)`` in the costmap frame.
            velocity: current ``(vx, vth)`` from odometry.
            to_local: transform from the plan's frame into the costmap frame.
            robot_global: robot pose in the plan's frame (for pruning); derived from ``to_local`` if None.
        """
        p = self.params
        if len(self.global_plan) == 0:
            return ControlResult(ok=False, reason="The global plan is empty.")
        if robot_global is None:
            c, s = math.cos(-to_local[2]), math.sin(-to_local[2])
            dx, dy = robot[0] - to_local[0], robot[1] - to_local[1]
            robot_global = Pose2D(c * dx - s * dy, s * dx + c * dy, robot[2] - to_local[2])
        if p.prune_plan:
            self._prune(robot_global)
        plan = self._local_plan(costmap, robot, to_local)
        goal = transform_poses(to_local, self.global_plan[-1:])[0]
        goal_yaw = float(goal[2])
        vx, vth = velocity
        dist_goal = math.hypot(goal[0] - robot[0], goal[1] - robot[1])

        if self.xy_latch or dist_goal <= p.xy_goal_tolerance:
            if p.latch_xy_goal_tolerance:
                self.xy_latch = True
            if abs(shortest_angular_distance(robot[2], goal_yaw)) <= p.yaw_goal_tolerance:
                # reached_goal_ is set on the yaw alone, the command is zero
                self.rotating_to_goal = False
                self.xy_latch = False
                self.goal_reached = True
                return ControlResult(ok=True, goal_reached=True, local_plan=plan)
            stopped = abs(vx) <= STOPPED_VEL and abs(vth) <= STOPPED_VEL
            if not self.rotating_to_goal and not stopped:
                return self._stop_with_acc_limits(costmap, robot, vx, vth, plan)
            self.rotating_to_goal = True
            return self._rotate_to_goal(costmap, robot, vth, goal_yaw, plan)

        return self._best_trajectory(costmap, robot, vx, vth, plan, dist_goal)

    # ------------------------------------------------------------------ behaviours
    def _stop_with_acc_limits(self, costmap: Costmap, robot: Pose2D, vx: float, vth: float,
                              plan: np.ndarray) -> ControlResult:
        p = self.params
        nvx = _sign(vx) * max(0.0, abs(vx) - p.acc_lim_x * p.sim_period)
        nvth = _sign(vth) * max(0.0, abs(vth) - p.acc_lim_theta * p.sim_period)
        traj = self._rollout(robot, np.array([nvx]), np.array([nvth]))[0]
        if (footprint_cost(costmap, traj) < 0).any():
            return ControlResult(ok=False, reason="Cannot stop safely.", local_plan=plan)
        return ControlResult(ok=True, vx=nvx, vth=nvth, trajectory=traj, local_plan=plan)

    def _rotate_to_goal(self, costmap: Costmap, robot: Pose2D, vth: float, goal_yaw: float,
                        plan: np.ndarray) -> ControlResult:
        p = self.params
        ang = shortest_angular_distance(robot[2], goal_yaw)
        if ang > 0:
            v = min(p.max_vel_theta, max(p.min_in_place_vel_theta, ang))
        else:
            v = max(p.min_vel_theta, min(-p.min_in_place_vel_theta, ang))
        max_acc = abs(vth) + p.acc_lim_theta * p.sim_period
        min_acc = abs(vth) - p.acc_lim_theta * p.sim_period
        v = _sign(v) * min(max(abs(v), min_acc), max_acc)
        v = _sign(v) * min(math.sqrt(2 * p.acc_lim_theta * abs(ang)), abs(v))
        traj = self._rollout(robot, np.array([0.0]), np.array([v]))[0]
        if (footprint_cost(costmap, traj) < 0).any():
            return ControlResult(ok=False, reason="Cannot rotate to the goal orientation in place.", local_plan=plan)
        return ControlResult(ok=True, vx=0.0, vth=v, trajectory=traj, local_plan=plan)

    def _rollout(self, robot: Pose2D, vxs: np.ndarray, vths: np.ndarray,
                 sim_time: Optional[float] = None) -> np.ndarray:
        """(K, N, 3) poses of constant-velocity arcs over ``sim_time`` (default: the parameter), from the robot.

        Each arc has its own step count, as in TrajectoryPlanner: ``max(|v| sim_time /
        sim_granularity, |vtheta| sim_time / angular_sim_granularity)`` rounded (at least 1); the
        shorter ones are padded to N by repeating their last pose, which changes no footprint
        check or score (see :func:`_distinct`), so ``trajs[k, -1]`` is each arc's end. Deliberate
        difference: TrajectoryPlanner's angular term is ``|vtheta| / angular_sim_granularity``,
        without ``sim_time``, which samples turns 1.5x sparser at the shipped 1.5 s.
        """
        p = self.params
        horizon = p.sim_time if sim_time is None else sim_time
        vxs, vths = np.asarray(vxs, dtype=float), np.asarray(vths, dtype=float)
        steps = np.maximum(np.abs(vxs) * horizon / p.sim_granularity,
                           np.abs(vths) * horizon / p.angular_sim_granularity)
        counts = np.maximum(1, (steps + 0.5).astype(np.int64))
        n = int(counts.max())
        dt = (horizon / counts)[:, None]
        j = np.minimum(np.arange(n)[None, :], (counts - 1)[:, None]).astype(float)  # padded: last pose again
        th = robot[2] + vths[:, None] * dt * j
        x = np.empty_like(th)
        y = np.empty_like(th)
        x[:, 0], y[:, 0] = robot[0], robot[1]
        if n > 1 and enabled():
            # the same sums in a loop (numpy's trigonometry: its SIMD build may differ from libm's)
            arc_positions(float(robot[0]), float(robot[1]), j, vxs * dt[:, 0], np.cos(th), np.sin(th), x, y)
        elif n > 1:
            moving = (j[:, 1:] > j[:, :-1]) * (vxs[:, None] * dt)  # no step once an arc has ended
            x[:, 1:] = robot[0] + np.cumsum(moving * np.cos(th[:, :-1]), axis=1)
            y[:, 1:] = robot[1] + np.cumsum(moving * np.sin(th[:, :-1]), axis=1)
        return np.stack((x, y, th), axis=2)

    def _score(self, costmap: Costmap, trajs: np.ndarray, path_f: np.ndarray, goal_f: np.ndarray) -> np.ndarray:
        """Costs of (K, N, 3) rollouts: -1 illegal, -2 impossible, else the weighted sum.

        Compiled: ``rollout_cost.rollout_terms`` (each rollout up to its first illegal pose); else
        numpy over every pose at once. Both give the same terms, combined here by the same lines.
        """
        p = self.params
        grid = self._grid if self._grid is not None else fpk.padded_grid(costmap.costs)
        if enabled():
            fp = costmap.footprint if self._check_fp is None else self._check_fp
            illegal, impossible, occ, end_pd, end_gd = rollout_terms(
                grid, costmap.costs, costmap.origin, costmap.resolution, trajs, fp, path_f, goal_f)
        else:
            illegal, impossible, occ, end_pd, end_gd = self._score_terms(costmap, grid, trajs, path_f, goal_f)
        scale = costmap.resolution if p.meter_scoring else 1.0
        with np.errstate(invalid="ignore"):
            cost = (p.path_distance_bias * scale * end_pd + p.goal_distance_bias * scale * end_gd
                    + p.occdist_scale * occ)
        cost = np.where(impossible, -2.0, cost)
        return np.where(illegal, -1.0, cost)

    def _score_terms(self, costmap: Costmap, grid: np.ndarray, trajs: np.ndarray, path_f: np.ndarray,
                     goal_f: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The numpy path of ``rollout_cost.rollout_terms``: (illegal, impossible, occ, end path, end goal)."""
        k, n, _ = trajs.shape
        flat = trajs.reshape(-1, 3)
        # a pose repeating its predecessor (an arc's padding) has its predecessor's footprint cost;
        # 0 there leaves every row's max and its "any illegal" unchanged (pose 0 is always distinct)
        distinct = _distinct(trajs)
        fp = np.zeros((k, n), dtype=np.int32)
        fp[distinct] = footprint_cost(costmap, trajs[distinct], self._check_fp, grid)
        mx, my, inside = costmap.world_to_cells(flat[:, :2])
        inside = inside.reshape(k, n)
        mxc = np.clip(mx, 0, costmap.width - 1).reshape(k, n)
        myc = np.clip(my, 0, costmap.height - 1).reshape(k, n)
        illegal = (~inside | (fp < 0)).any(axis=1)
        pd = path_f[myc, mxc]
        gd = goal_f[myc, mxc]
        impossible = (~np.isfinite(pd) | ~np.isfinite(gd)).any(axis=1)
        occ = np.maximum(fp, costmap.costs[myc, mxc].astype(np.int32)).max(axis=1)
        return illegal, impossible, occ, pd[:, -1], gd[:, -1]

    def _pick_avoiding_dead_ends(self, costmap: Costmap, robot: Pose2D, vxs: np.ndarray, vths: np.ndarray,
                                 order: Iterable[int]) -> Optional[int]:
        """Index of the cheapest legal rollout (``order``: the legal ones, cheapest first), skipping
        slow ones whose arc, continued to ``heading_lookahead`` metres, collides (None if none is legal).

        Deliberate difference from TrajectoryPlanner: at ``min_vel_x`` a 1.5 s rollout covers a few
        centimetres, so beside a wall tip in a narrow corridor the cheapest one creeps into a pose
        from which every forward motion is illegal, the escape backs it out, and it creeps in again
        until move_base reports oscillation. Checking the same arc out to the lookahead distance
        keeps it out of such pockets. If every legal rollout fails that check, the cheapest stands.
        Candidates are checked cheapest first and only until one passes (the same pick as checking
        them all, at a fraction of the cost: usually the cheapest is fast and needs no check).
        """
        p = self.params
        cheapest = None
        for i in order:
            if cheapest is None:
                cheapest = i
            if not (vxs[i] > 0 and vxs[i] * p.sim_time < p.heading_lookahead):
                return int(i)
            t = round(p.heading_lookahead / float(vxs[i]), 3)
            traj = self._rollout(robot, vxs[i:i + 1], vths[i:i + 1], sim_time=t)[0]
            # the first sim_time of the arc is the rollout already found legal
            traj = traj[int(len(traj) * p.sim_time / t):]
            if not (footprint_cost(costmap, traj, self._check_fp, self._grid) < 0).any():
                return int(i)
        return cheapest

    def _best_trajectory(self, costmap: Costmap, robot: Pose2D, vx: float, vth: float, plan: np.ndarray,
                         dist_goal: float) -> ControlResult:
        fields = self._plan_fields(costmap, plan)
        if fields is None:
            return ControlResult(ok=False, reason="The plan does not cross the local costmap.", local_plan=plan)
        path_f, goal_f = fields
        self._update_escaping(robot)

        # Deliberate difference: where the padded footprint already touches a lethal cell (a graze
        # of a millimetre between two rollout samples, or an obstacle that just appeared) every
        # rollout starting here is illegal, and TrajectoryPlanner backs up blindly. Here the
        # rollouts are then checked with the unpadded body (the padding is the margin being used
        # up): a motion that keeps the body clear is legal. If the body itself touches, nothing is.
        self._check_fp = None
        self._grid = self._grid_buffer = fpk.padded_grid(costmap.costs, out=self._grid_buffer)
        if footprint_cost(costmap, np.array([robot]), grid=self._grid)[0] < 0:
            self._check_fp = _body(costmap)
        vx_s, vth_s, min_vth, max_vth = self._velocity_window(vx, vth, dist_goal)
        forward, rot, rot_lim, dvth, every = self._samples(vx_s, vth_s, min_vth, max_vth)
        scored_forward, scored_rot = self._score_samples(costmap, robot, forward, rot_lim, every, path_f, goal_f)
        best_cost, best = -1.0, None
        if forward is not None and scored_forward is not None:
            best_cost, best = self._best_forward(costmap, robot, forward, scored_forward)
        best_cost, best = self._best_rotation(costmap, rot, rot_lim, dvth, scored_rot, goal_f, best_cost, best)
        if best is not None:
            self._guard_rotation(robot, best[0], best[1])
            self._reset_oscillation_flags(robot)
            return ControlResult(ok=True, vx=best[0], vth=best[1], trajectory=best[2], local_plan=plan)
        return self._back_up(costmap, robot, plan, path_f, goal_f)

    def _plan_fields(self, costmap: Costmap, plan: np.ndarray) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        """MapGrid's distance fields from the plan cells and from the local goal (None: no plan cell inside).

        Compiled: the step costs and the seeds in one pass (``_plan_field_inputs``), the same arrays.
        """
        if enabled():
            threshold = _side_band_threshold(costmap)
            weights = np.empty(costmap.costs.shape)
            cells, goal = _plan_field_inputs(np.ascontiguousarray(plan, dtype=float), float(costmap.origin[0]),
                                             float(costmap.origin[1]), float(costmap.resolution),
                                             np.ascontiguousarray(costmap.costs),
                                             -1 if threshold is None else int(threshold), weights)
            if len(goal) == 0:
                return None
            path_f, goal_f = self._distance_fields(weights, cells, goal)
            return path_f, goal_f
        mx, my, inside = costmap.world_to_cells(plan[:, :2])
        if not inside.any():
            return None
        cells = np.unique(np.column_stack((my[inside], mx[inside])), axis=0)
        last = np.nonzero(inside)[0][-1]
        weights, band = self._step_costs(costmap)
        # plan cells in the side band are no targets (the robot's sides cannot be there), unless
        # the whole local plan is in it
        roomy = ~band[cells[:, 0], cells[:, 1]]
        if roomy.any():
            cells = cells[roomy]
        path_f, goal_f = self._distance_fields(weights, cells, np.array([[my[last], mx[last]]]))
        return path_f, goal_f

    def _update_escaping(self, robot: Pose2D) -> None:
        """Leaves escape mode once the robot has moved or turned far enough from where it began."""
        p = self.params
        if self.escaping and self.escape_origin is not None:
            moved = math.hypot(robot[0] - self.escape_origin[0], robot[1] - self.escape_origin[1])
            turned = abs(shortest_angular_distance(self.escape_origin[2], robot[2]))
            if moved > p.escape_reset_dist or turned > p.escape_reset_theta:
                self.escaping = False

    def _velocity_window(self, vx: float, vth: float,
                         dist_goal: float) -> Tuple[np.ndarray, np.ndarray, float, float]:
        """The dynamic window: what the acceleration limits reach in one control period (dwa) or sim_time.

        Returns the forward speed samples, the turn rate samples and the turn rate bounds.
        """
        p = self.params
        window = p.sim_period if p.dwa else p.sim_time
        max_vx = max(min(p.max_vel_x, dist_goal / p.sim_time, vx + p.acc_lim_x * window), p.min_vel_x)
        min_vx = min(max(p.min_vel_x, vx - p.acc_lim_x * window), max_vx)
        max_vth = min(p.max_vel_theta, vth + p.acc_lim_theta * window)
        min_vth = max(p.min_vel_theta, vth - p.acc_lim_theta * window)
        vx_s = _linspace(min_vx, max_vx, p.vx_samples) if p.vx_samples > 1 else np.array([min_vx])
        vth_s = np.linspace(min_vth, max_vth, p.vtheta_samples) if p.vtheta_samples > 1 else np.array([min_vth])
        return vx_s, vth_s, min_vth, max_vth

    def _samples(self, vx_s: np.ndarray, vth_s: np.ndarray, min_vth: float,
                 max_vth: float) -> Tuple[Optional[Tuple[np.ndarray, np.ndarray]], np.ndarray, np.ndarray, float,
                                          Optional[Tuple[np.ndarray, np.ndarray]]]:
        """The cycle's samples: the forward ones (None while escaping: TrajectoryPlanner tries only
        the rotations then), the in-place rates sampled and driven, their step, and (compiled)
        every sample in one pair of arrays, the forward ones first (else None).

        Compiled: ``_sample_rates``, the same values in one call (the numpy lines cost more here).
        """
        p = self.params
        if not enabled():
            forward = None if self.escaping else self._forward_samples(vx_s, vth_s)
            rot, rot_lim, dvth = self._rotation_samples(min_vth, max_vth)
            return forward, rot, rot_lim, dvth, None
        dvth = (max_vth - min_vth) / max(1, p.vtheta_samples - 1)
        vxs, vths, rot, rot_lim = _sample_rates(vx_s, vth_s, not self.escaping, float(min_vth), float(dvth),
                                                int(p.vtheta_samples), float(p.min_in_place_vel_theta))
        k = len(vxs) - len(rot)
        return (None if self.escaping else (vxs[:k], vths[:k])), rot, rot_lim, dvth, (vxs, vths)

    def _forward_samples(self, vx_s: np.ndarray, vth_s: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """The forward (vx, vth) samples: the straight one first, then the turning ones, for every
        speed (createTrajectories' order)."""
        vxs = np.repeat(vx_s, len(vth_s) + 1)
        vths = np.tile(np.concatenate(([0.0], vth_s)), len(vx_s))
        return vxs, vths

    def _rotation_samples(self, min_vth: float, max_vth: float) -> Tuple[np.ndarray, np.ndarray, float]:
        """The in-place rotations: the sampled rates, the rates driven (at least min_in_place_vel_theta)
        and the sampling step."""
        p = self.params
        dvth = (max_vth - min_vth) / max(1, p.vtheta_samples - 1)
        rot = np.array([min_vth + i * dvth for i in range(p.vtheta_samples)])
        rot_lim = np.where(rot > 0, np.maximum(rot, p.min_in_place_vel_theta),
                           np.minimum(rot, -p.min_in_place_vel_theta))
        return rot, rot_lim, dvth

    def _score_samples(self, costmap: Costmap, robot: Pose2D, forward: Optional[Tuple[np.ndarray, np.ndarray]],
                       rot_lim: np.ndarray, every: Optional[Tuple[np.ndarray, np.ndarray]], path_f: np.ndarray,
                       goal_f: np.ndarray) -> Tuple[Optional[_Scored], _Scored]:
        """The forward samples' rollouts (None: none) and the in-place rotations' (rates ``rot_lim``), scored.

        Compiled (``every``: both sets, as ``_samples`` gives them): one ``Rollouts`` (no padding,
        repeated samples rolled out once, a rollout's footprints checked only where a choice needs
        its cost); else ``_rollout`` and ``_score`` per set. The same costs and poses either way.
        """
        if every is None:
            scored_forward = None
            if forward is not None:
                trajs = self._rollout(robot, forward[0], forward[1])
                scored_forward = _Scored(self._score(costmap, trajs, path_f, goal_f), trajs)
            rtrajs = self._rollout(robot, np.zeros(len(rot_lim)), rot_lim)
            return scored_forward, _Scored(self._score(costmap, rtrajs, path_f, goal_f), rtrajs)
        rollouts = self._rollouts(costmap, robot, every[0], every[1], path_f, goal_f)
        k = len(every[0]) - len(rot_lim)
        return (None if forward is None else _Scored(rollouts=rollouts, size=k),
                _Scored(rollouts=rollouts, first=k, size=len(rot_lim)))

    def _rollouts(self, costmap: Costmap, robot: Pose2D, vxs: np.ndarray, vths: np.ndarray, path_f: np.ndarray,
                  goal_f: np.ndarray) -> Rollouts:
        """``rollout_cost.Rollouts`` with this cycle's footprint, padded costs and the cost's weights."""
        p = self.params
        scale = costmap.resolution if p.meter_scoring else 1.0
        fp = costmap.footprint if self._check_fp is None else self._check_fp
        grid = self._grid if self._grid is not None else fpk.padded_grid(costmap.costs)
        return Rollouts(grid, costmap.costs, costmap.origin, costmap.resolution, robot, vxs, vths,
                        (p.sim_time, p.sim_granularity, p.angular_sim_granularity), fp, path_f, goal_f,
                        (p.path_distance_bias * scale, p.goal_distance_bias * scale, p.occdist_scale))

    def _best_forward(self, costmap: Costmap, robot: Pose2D, forward: Tuple[np.ndarray, np.ndarray],
                      scored: _Scored) -> Tuple[float, Optional[_Choice]]:
        """The best forward rollout (cost -1 and None where none is legal)."""
        vxs, vths = forward
        i = self._pick_avoiding_dead_ends(costmap, robot, vxs, vths, scored.order())
        if i is None:
            return -1.0, None
        return scored.cost(i), (float(vxs[i]), float(vths[i]), scored.trajectory(i))

    def _best_rotation(self, costmap: Costmap, rot: np.ndarray, rot_lim: np.ndarray, dvth: float,
                       scored: _Scored, goal_f: np.ndarray, best_cost: float,
                       best: Optional[_Choice]) -> Tuple[float, Optional[_Choice]]:
        """In-place rotations, preferring the one that ends facing the goal (heading_lookahead).

        A rotation replaces ``best`` only where it costs no more; returns the (cost, choice) kept.
        """
        p = self.params
        heading_dist = math.inf
        # TrajectoryPlanner's conditions, the cheap ones first (all must hold, and only the choice
        # changes the state), so the compiled rollouts check few rotations' footprints
        for i in range(len(rot)):
            if not (rot[i] > dvth or rot[i] < -dvth):
                continue
            if not scored.may_cost_at_most(i, None if best is None else best_cost):
                continue
            ex, ey, eth = scored.end(i)
            cell = costmap.world_to_map(ex + p.heading_lookahead * math.cos(eth),
                                        ey + p.heading_lookahead * math.sin(eth))
            if cell is None:
                continue
            ahead = float(goal_f[cell[1], cell[0]])
            allowed = (rot[i] < 0 and not self.stuck_left) or (rot[i] > 0 and not self.stuck_right)
            if not (ahead < heading_dist and allowed):
                continue
            cost = scored.cost(i)
            if cost < 0 or not (best is None or cost <= best_cost):
                continue
            heading_dist = ahead
            best_cost, best = cost, (0.0, float(rot_lim[i]), scored.trajectory(i))
        return best_cost, best

    def _guard_rotation(self, robot: Pose2D, vx: float, vth: float) -> None:
        """TrajectoryPlanner's guard against rotating back and forth in place.

        A second rotation the same way in a row forbids the other way until the robot has moved away.
        """
        if not vx > 0:
            if vth < 0:
                self.stuck_right = self.stuck_right or self.rotating_right
                self.rotating_right = True
            elif vth > 0:
                self.stuck_left = self.stuck_left or self.rotating_left
                self.rotating_left = True
            self.prev_xy = (robot[0], robot[1])

    def _back_up(self, costmap: Costmap, robot: Pose2D, plan: np.ndarray, path_f: np.ndarray,
                 goal_f: np.ndarray) -> ControlResult:
        """Nothing legal: back up slowly, as TrajectoryPlanner does.

        Deliberate difference: it backs up even when the footprint would hit something (it turns
        cost -1 into 1); here the backward rollout must be legal for the next two control periods
        (each cycle checks again, and the Burger stops from escape_vel well within one), so the
        robot never drives into an obstacle and, when even that is illegal, move_base's
        controller_patience / recovery path takes over.
        """
        p = self.params
        btraj = self._rollout(robot, np.array([p.escape_vel]), np.array([0.0]))
        bcost = self._score(costmap, btraj, path_f, goal_f)[0]
        self._reset_oscillation_flags(robot)
        if bcost == -2.0:
            # no escape mode without a reachable goal (TrajectoryPlanner), and no valid control
            return ControlResult(ok=False, reason="No valid trajectory: the local goal is unreachable.",
                                 local_plan=plan)
        if bcost < 0:
            n = btraj.shape[1]
            k = min(n, int(math.ceil(2.0 * p.sim_period / (p.sim_time / n))) + 1)
            if (footprint_cost(costmap, btraj[0, :k], self._check_fp, self._grid) < 0).any():
                return ControlResult(ok=False, reason="No valid trajectory: every motion would collide.",
                                     local_plan=plan)
        if not self.escaping:
            self.escaping = True
            self.escape_origin = robot
        return ControlResult(ok=True, vx=p.escape_vel, vth=0.0, trajectory=btraj[0], local_plan=plan)


def _warm_up() -> None:
    """Compile (or load) the controller's own kernels on the argument types its cycle passes."""
    plan = np.zeros((2, 3))
    _transform_kernel(0.0, 0.0, 0.0, 1.0, 0.0, plan, np.empty((2, 3)))
    _prune_index(plan, 0.0, 0.0)
    _sample_rates(np.zeros(2), np.zeros(2), True, 0.0, 0.1, 2, 0.5)
    _plan_field_inputs(plan, 0.0, 0.0, 0.05, np.zeros((2, 2), np.uint8), -1, np.empty((2, 2)))


register_warm_up("controller.plan_glue", _warm_up)
