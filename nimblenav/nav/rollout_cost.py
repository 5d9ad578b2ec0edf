"""The controller's rollouts, compiled: the arcs, their footprint checks and field look-ups, their costs.

``Rollouts`` (the control cycle's): ``TrajectoryPlanner._rollout`` and ``_score`` of the forward
and in-place samples, bit for bit, worked out only as far as the controller's choices need them.
One pass generates every arc (no padding; a sample repeating an earlier one, as the in-place
rates clamped to ``min_in_place_vel_theta`` do, once; the headings of equal turn rates and step
counts once, so their cosines and sines too) and reads the cells under its centres: a rollout
with a pose off the window is illegal, one over an unreachable cell cannot be chosen, and every
other has its end's fields and a lower bound of its cost (the worst cost it is known to meet
for its worst footprint cost, which is at least that). The footprints, nine tenths of the work, are
checked (``_walk``: each pose up to the first illegal one) only for a rollout whose cost a
choice needs: ``cheapest`` yields the legal rollouts cheapest first, checking a rollout only
while its bound could put it ahead of the cheapest one known (the bound counts the robot's own
footprint, whose cost every rollout starts with: about 4 rollouts checked a cycle of 146, in
bench/fleet.py's room); the rotations ask for the costs of those that pass the cheaper tests first.

``rollout_terms``: the numpy path's terms (flags, worst cost, end-cell fields) of padded (K, N, 3)
rollouts, each walked pose by pose up to its first illegal pose (the escape's check uses it).
``arc_positions``: the padded rollouts' positions, numpy's cumulative sums in a loop.

Speed (four robots of bench/fleet.py's room, move_base's work offline; shared 2-core AMD EPYC,
AVX2): the cycle's rollouts and their choice about 0.15 ms, against about 1.4 ms for the padded
rollouts and ``rollout_terms`` over every one of them.
"""
from __future__ import annotations

from typing import Iterator, Optional, Tuple

import numpy as np

from nimblenav.compiled import Scalar, jit, register_warm_up
from nimblenav.nav.cost_values import INSCRIBED_INFLATED_OBSTACLE
from nimblenav.nav.footprint import outline_in_cells, padded_grid, pose_outline_cost


def rollout_terms(grid: np.ndarray, costs: np.ndarray, origin: Tuple[float, float], resolution: float,
                  trajs: np.ndarray, footprint: np.ndarray, path_f: np.ndarray,
                  goal_f: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per rollout of (K, N, 3) ``trajs``: ``(illegal, impossible, occ, end_path, end_goal)``.

    ``grid``: ``costs`` padded (``footprint.padded_grid``); ``footprint``: the polygon checked (fewer
    than 3 points: a circle, its centre cell). ``occ`` is the worst of the footprint costs and the
    centre cells' costs; ``end_*`` the fields at the last pose's cell. Where ``illegal`` the rest is
    unspecified (the rollout costs -1 whatever they are).
    """
    trajs = np.ascontiguousarray(trajs, dtype=float)
    inv = 1.0 / resolution
    ux, uy = outline_in_cells(footprint, resolution)
    k = trajs.shape[0]
    illegal, impossible = np.zeros(k, dtype=np.bool_), np.zeros(k, dtype=np.bool_)
    occ = np.zeros(k, dtype=np.int32)
    end_path, end_goal = np.zeros(k), np.zeros(k)
    # numpy's trigonometry in both paths (a SIMD build may differ from libm's in the last bit)
    _rollout_terms_kernel(grid.ravel(), grid.shape[1], grid.shape[0], np.ascontiguousarray(costs), trajs,
                          np.cos(trajs[:, :, 2]), np.sin(trajs[:, :, 2]), ux, uy, float(origin[0]), float(origin[1]),
                          float(resolution), inv, np.ascontiguousarray(path_f), np.ascontiguousarray(goal_f),
                          illegal, impossible, occ, end_path, end_goal)
    return illegal, impossible, occ, end_path, end_goal



# a rollout's state after the compiled pass over its centres (``Rollouts.status``)
CANDIDATE = 0  # every pose on the window and every field finite: legal unless a footprint is not
ILLEGAL = 1  # a pose off the window, or the robot's own footprint illegal: -1 whatever the rest
IMPOSSIBLE = 2  # an unreachable cell under a pose: -2 where legal, else -1


class Rollouts:
    """The rollouts of (vx, vth) samples from one pose, generated and scored by compiled kernels, lazily.

    ``TrajectoryPlanner._rollout`` and ``_score`` of the samples, bit for bit, computed as far as
    a decision needs them. The constructor generates every arc (``_arc_layout``, numpy's cosines
    and sines of the headings, ``_arc_paths``) and looks up its centre cells, stopping at a pose
    off the window: that gives each rollout's ``status``, the fields at its end and a lower bound
    of its cost (``bound``: the cost with the worst cost known without checking footprints, that
    of the centre cells and of the robot's own footprint, where it starts). The
    footprint checks, nine tenths of the work, run only for a rollout whose exact ``cost`` is asked
    for, or which ``cheapest`` needs to tell the order. Samples equal to an earlier one (bit for
    bit) are rolled out once, and rollouts with the same turn rate and step count (most of the
    forward ones turning faster than they drive) share their headings and so their cosines and
    sines, the constructor's largest cost.

    ``timing``: (sim_time, sim_granularity, angular_sim_granularity); ``weights``: the cost's
    coefficients of the end path distance, the end goal distance and the worst cost (``_score``'s,
    the scale included). ``grid``: ``costs`` padded (``footprint.padded_grid``).
    """

    def __init__(self, grid: np.ndarray, costs: np.ndarray, origin: Tuple[float, float], resolution: float,
                 robot: Tuple[float, float, float], vxs: np.ndarray, vths: np.ndarray,
                 timing: Tuple[float, float, float], footprint: np.ndarray, path_f: np.ndarray, goal_f: np.ndarray,
                 weights: Tuple[float, float, float]) -> None:
        vxs = np.ascontiguousarray(vxs, dtype=float)
        vths = np.ascontiguousarray(vths, dtype=float)
        k = len(vxs)
        self.src, self.offsets, self.counts = np.empty(k, np.int64), np.empty(k, np.int64), np.empty(k, np.int64)
        self.th_offsets, dt = np.empty(k, np.int64), np.empty(k)
        self.th, positions = _arc_layout(vxs.view(np.int64), vths.view(np.int64), vths, vxs, float(robot[2]),
                                         float(timing[0]), float(timing[1]), float(timing[2]), self.src,
                                         self.offsets, self.th_offsets, self.counts, dt)
        # numpy's trigonometry, as the numpy path's (a SIMD build may differ from libm's in the last bit)
        cos_t, sin_t = np.cos(self.th), np.sin(self.th)
        self.xs, self.ys = np.empty(positions), np.empty(positions)
        self.status = np.empty(k, np.int8)
        self.bound, self._end_path, self._end_goal = np.empty(k), np.empty(k), np.empty(k)
        self._known_worst = np.empty(k, np.int64)
        ux, uy = outline_in_cells(footprint, resolution)
        flat = grid.ravel()
        inv = 1.0 / resolution
        ox, oy = float(origin[0]), float(origin[1])
        wp, wg, wo = (float(w) for w in weights)
        # the robot's own pose starts every rollout: its footprint cost once, for rollout 0's heading
        # (every heading starts there: the same cosine and sine)
        c0, s0 = (float(cos_t[0]), float(sin_t[0])) if k else (1.0, 0.0)
        fp0 = _pose_cost(flat, grid.shape[1], grid.shape[0], float(robot[0]), float(robot[1]), c0, s0, ux, uy, ox,
                         oy, inv)
        _arc_paths(np.ascontiguousarray(costs), ox, oy, float(resolution), np.ascontiguousarray(path_f),
                   np.ascontiguousarray(goal_f), float(robot[0]), float(robot[1]), vxs, dt, self.src, self.offsets,
                   self.th_offsets, self.counts, cos_t, sin_t, (c0, s0, fp0), (wp, wg, wo), self.xs, self.ys,
                   self.status, self.bound, self._end_path, self._end_goal, self._known_worst)
        if not wo >= 0.0:
            # a negative (or NaN) weight of the worst cost: no lower bound from the worst costs known
            self.bound[:] = -np.inf
        # what the footprint checks and the costs need (_walk, _cost_of, _cheapest_next)
        self._walk_args = ((flat, grid.shape[1], grid.shape[0], ux, uy, ox, oy, inv),
                           (self.offsets, self.th_offsets, self.counts, self.xs, self.ys, self.th, cos_t, sin_t),
                           (c0, s0, fp0), (wp, wg, wo), self._end_path, self._end_goal, self._known_worst)
        self._exact = np.zeros(k)
        self._walked = np.zeros(k, np.bool_)
        self._emitted = np.zeros(k, np.bool_)

    def __len__(self) -> int:
        return len(self.status)

    def cost(self, k: int) -> float:
        """Rollout k's cost, ``_score``'s: -1 illegal, -2 impossible, else the weighted sum."""
        return float(_cost_of(k, self.status, self.src, self._exact, self._walked, *self._walk_args))

    def costs(self) -> np.ndarray:
        """(K,) every rollout's cost (each one's footprints checked)."""
        return np.array([self.cost(k) for k in range(len(self))])

    def cheapest(self, lo: int, hi: int) -> Iterator[int]:
        """The legal rollouts among ``lo`` ... ``hi - 1`` in the order of ``(cost, index)``, as
        ``np.argsort(costs[legal], kind="stable")`` gives them, each found only when asked for."""
        while True:
            k = int(_cheapest_next(lo, hi, self.status, self.bound, self.src, self._exact, self._walked,
                                   self._emitted, *self._walk_args))
            if k < 0:
                return
            yield k

    def may_cost_at_most(self, k: int, best: Optional[float]) -> bool:
        """False where rollout k surely is not legal or costs more than ``best`` (None: no bound);
        without its footprint checks."""
        return bool(self.status[k] == CANDIDATE and (best is None or not self.bound[k] > best))

    def poses(self, k: int) -> np.ndarray:
        """(counts[k], 3) poses of rollout k, ``_rollout``'s without its padding (of a rollout not
        ``ILLEGAL``: an illegal one's are not all computed)."""
        o, t, n = int(self.offsets[k]), int(self.th_offsets[k]), int(self.counts[k])
        return np.column_stack((self.xs[o:o + n], self.ys[o:o + n], self.th[t:t + n]))

    def trajectory(self, k: int) -> np.ndarray:
        """``TrajectoryPlanner._trimmed`` of rollout k's poses (each pose that differs from the one
        before), compiled (``_trimmed_poses``): the chosen rollout's trajectory."""
        return _trimmed_poses(self.xs, self.ys, self.th, int(self.offsets[k]), int(self.th_offsets[k]),
                              int(self.counts[k]))

    def end(self, k: int) -> Tuple[float, float, float]:
        """Rollout k's last pose (on the window: not ``ILLEGAL``)."""
        i, t = int(self.offsets[k] + self.counts[k] - 1), int(self.th_offsets[k] + self.counts[k] - 1)
        return float(self.xs[i]), float(self.ys[i]), float(self.th[t])


@jit
def _trimmed_poses(xs: np.ndarray, ys: np.ndarray, th: np.ndarray, o: int, t: int,
                   n: int) -> np.ndarray:  # pragma: no cover - compiled (tested through Rollouts)
    """The (m, 3) poses (positions from ``o``, headings from ``t``, ``n`` of them) that differ from
    the one before (the first always; ``!=`` as numpy's, a NaN differs)."""
    keep = np.zeros(n, np.bool_)
    m = 0
    for j in range(n):
        if j == 0 or xs[o + j] != xs[o + j - 1] or ys[o + j] != ys[o + j - 1] or th[t + j] != th[t + j - 1]:
            keep[j] = True
            m += 1
    out = np.empty((m, 3))
    m = 0
    for j in range(n):
        if keep[j]:
            out[m, 0], out[m, 1], out[m, 2] = xs[o + j], ys[o + j], th[t + j]
            m += 1
    return out


@jit
def _probe(table: np.ndarray, keys_a: np.ndarray, keys_b: np.ndarray, a: Scalar,
           b: Scalar) -> int:  # pragma: no cover - compiled (tested through Rollouts)
    """The slot of key ``(a, b)`` in the open-addressing ``table`` of indices into ``keys_a``, ``keys_b``
    (-1: empty): the one holding it, else the empty one where it goes. ``table``'s size: a power of 2."""
    mask = table.shape[0] - 1
    # a multiplicative hash of both keys (int64 products wrap: only the low bits matter)
    slot = ((a * 0x9E3779B1) ^ (b * 0x85EBCA77)) & mask
    while table[slot] >= 0 and not (keys_a[table[slot]] == a and keys_b[table[slot]] == b):
        slot = (slot + 1) & mask
    return slot


@jit
def _arc_layout(vx_bits: np.ndarray, vth_bits: np.ndarray, vths: np.ndarray, vxs: np.ndarray, th0: float,
                horizon: float, granularity: float, angular_granularity: float, src: np.ndarray,
                offsets: np.ndarray, th_offsets: np.ndarray, counts: np.ndarray,
                dt: np.ndarray) -> Tuple[np.ndarray, int]:  # pragma: no cover - compiled (tested through Rollouts)
    """The rollouts' step counts, time steps and headings, as ``_rollout``; returns the headings and
    the number of positions.

    ``src[k]``: the first sample with k's bits (``vx_bits``, ``vth_bits``: the samples viewed as
    int64); a repeat shares its slices. ``offsets``: each rollout's slice of the positions;
    ``th_offsets``: of the headings, shared by the rollouts with the same turn rate (bits) and
    step count, whose time steps and so headings are the same. Headings ``th0 + (vth dt) j`` for
    j < count: numpy's ``robot[2] + vths[:, None] * dt * j`` without the padding.
    """
    k_all = vx_bits.shape[0]
    size = 16
    while size < 2 * k_all:
        size *= 2
    samples, headings = np.full(size, -1, np.int64), np.full(size, -1, np.int64)
    owns = np.zeros(k_all, np.bool_)
    total: Scalar = 0
    total_th: Scalar = 0
    for k in range(k_all):
        slot = _probe(samples, vx_bits, vth_bits, vx_bits[k], vth_bits[k])
        q = samples[slot]
        if q >= 0:
            src[k], offsets[k], th_offsets[k], counts[k], dt[k] = q, offsets[q], th_offsets[q], counts[q], dt[q]
            continue
        samples[slot] = src[k] = k
        steps = max(abs(vxs[k]) * horizon / granularity, abs(vths[k]) * horizon / angular_granularity)
        counts[k] = max(1, int(steps + 0.5))  # (astype(int64) of a positive number: its floor)
        dt[k] = horizon / counts[k]
        offsets[k] = total
        total += counts[k]
        slot = _probe(headings, vth_bits, counts, vth_bits[k], counts[k])
        if headings[slot] >= 0:
            th_offsets[k] = th_offsets[headings[slot]]
        else:
            headings[slot], th_offsets[k], owns[k] = k, total_th, True
            total_th += counts[k]
    th = np.empty(total_th)
    for k in range(k_all):
        if owns[k]:
            turn = vths[k] * dt[k]
            for j in range(counts[k]):
                th[th_offsets[k] + j] = th0 + turn * float(j)
    return th, total


@jit
def _arc_paths(costs: np.ndarray, ox: float, oy: float, res: float, path_f: np.ndarray, goal_f: np.ndarray,
               x0: float, y0: float, vxs: np.ndarray, dt: np.ndarray, src: np.ndarray, offsets: np.ndarray,
               th_offsets: np.ndarray, counts: np.ndarray, cos_t: np.ndarray, sin_t: np.ndarray, pose0: Tuple,
               weights: Tuple, xs: np.ndarray, ys: np.ndarray, status: np.ndarray, bound: np.ndarray,
               end_path: np.ndarray, end_goal: np.ndarray,
               known_worst: np.ndarray) -> None:  # pragma: no cover - compiled (tested through Rollouts)
    """Each rollout's positions (``arc_positions``' sums) and centre cells, up to its first pose off the window.

    Writes ``xs``, ``ys`` and per rollout its ``status``, the fields at its end, its worst centre
    cost and the lower bound of its cost: ``_score``'s sum with, for the worst cost (``occ`` in
    ``_rollout_terms_kernel``: of the footprints and the centres), the worst known without
    checking footprints: the centres' and the robot's own footprint's (``pose0``: its heading's
    cosine and sine and its cost; illegal there, the rollout is). A repeated sample copies its first's.
    """
    c0, s0, fp0 = pose0
    wp, wg, wo = weights
    height, width = costs.shape
    for k in range(vxs.shape[0]):
        q = src[k]
        if q != k:
            status[k], bound[k], end_path[k], end_goal[k], known_worst[k] = (
                status[q], bound[q], end_path[q], end_goal[q], known_worst[q])
            continue
        o: Scalar = offsets[k]
        t: Scalar = th_offsets[k]
        step: Scalar = vxs[k] * dt[k]
        state, worst = CANDIDATE, 0
        if cos_t[t] == c0 and sin_t[t] == s0:  # (a zero's sign changes no cell, see _walk)
            if fp0 < 0:
                status[k] = ILLEGAL
                continue
            worst = fp0
        pd: Scalar = 0.0
        gd: Scalar = 0.0
        ax = ay = 0.0
        x, y = x0, y0
        for j in range(counts[k]):
            i = o + j
            if j > 0:
                # numpy's cumsum of step * cos(th): its first term as it is, then added in order
                tx, ty = step * cos_t[t + j - 1], step * sin_t[t + j - 1]
                ax, ay = (tx, ty) if j == 1 else (ax + tx, ay + ty)
                x, y = x0 + ax, y0 + ay
            xs[i], ys[i] = x, y
            # Costmap.world_to_cells: a division by the resolution, not a product with its inverse
            mx, my = int(np.floor((x - ox) / res)), int(np.floor((y - oy) / res))
            if not (0 <= mx < width and 0 <= my < height):
                state = ILLEGAL
                break
            pd, gd = path_f[my, mx], goal_f[my, mx]
            if not (np.isfinite(pd) and np.isfinite(gd)):
                state = IMPOSSIBLE
            worst = max(worst, int(costs[my, mx]))
        status[k], end_path[k], end_goal[k], known_worst[k] = state, pd, gd, worst
        bound[k] = wp * pd + wg * gd + wo * float(worst)


@jit
def _walk(fpc: Tuple, arcs: Tuple, pose0: Tuple, k: Scalar) -> int:  # pragma: no cover - compiled
    """The worst footprint cost over rollout k's poses, -1 at its first illegal one (``_rollout_terms_kernel``'s
    checks; ``fpc``, ``arcs``, ``pose0``: ``Rollouts._walk_args``' first three).

    A pose repeating its predecessor keeps its cost; the robot's own pose takes ``pose0``'s cost
    where its heading has the same cosine and sine (a zero's sign changes no cell: the outline is
    shifted by at least one cell before any rounding).
    """
    flat, w2, h2, ux, uy, ox, oy, inv = fpc
    offsets, th_offsets, counts, xs, ys, th, cos_t, sin_t = arcs
    c0, s0, fp0 = pose0
    o, t = offsets[k], th_offsets[k]
    worst = 0
    for j in range(counts[k]):
        i, a = o + j, t + j  # the pose's position and heading
        if j == 0 and cos_t[a] == c0 and sin_t[a] == s0:
            fp = fp0
        elif j == 0 or xs[i] != xs[i - 1] or ys[i] != ys[i - 1] or th[a] != th[a - 1]:
            fp = _pose_cost(flat, w2, h2, xs[i], ys[i], cos_t[a], sin_t[a], ux, uy, ox, oy, inv)
        else:
            continue
        if fp < 0:
            return -1
        worst = max(worst, fp)
    return worst


@jit
def _cost_of(k: int, status: np.ndarray, src: np.ndarray, exact: np.ndarray, walked: np.ndarray, fpc: Tuple,
             arcs: Tuple, pose0: Tuple, weights: Tuple, end_path: np.ndarray, end_goal: np.ndarray,
             known_worst: np.ndarray) -> float:  # pragma: no cover - compiled (tested through Rollouts)
    """Rollout k's ``_score`` cost, its footprints walked once (``exact``, ``walked``: the memo)."""
    if status[k] == ILLEGAL:
        return -1.0
    q = src[k]
    if not walked[q]:
        worst = _walk(fpc, arcs, pose0, q)
        if worst < 0:
            exact[q] = -1.0
        elif status[q] == IMPOSSIBLE:
            exact[q] = -2.0
        else:
            wp, wg, wo = weights
            # _score's sum in its order; ``occ``: the worst of the footprints' and the centres' costs
            # (``known_worst``: the centres' and the robot's footprint's, which the walk includes)
            exact[q] = wp * end_path[q] + wg * end_goal[q] + wo * float(max(worst, known_worst[q]))
        walked[q] = True
    return exact[q]


@jit
def _cheapest_next(lo: int, hi: int, status: np.ndarray, bound: np.ndarray, src: np.ndarray, exact: np.ndarray,
                   walked: np.ndarray, emitted: np.ndarray, fpc: Tuple, arcs: Tuple, pose0: Tuple, weights: Tuple,
                   end_path: np.ndarray, end_goal: np.ndarray,
                   known_worst: np.ndarray) -> int:  # pragma: no cover - compiled (tested through Rollouts)
    """The next legal rollout of ``lo`` ... ``hi - 1`` in ``(cost, index)`` order (-1: no more), marked ``emitted``.

    The cheapest walked legal rollout not yet emitted comes next once it precedes, in that order,
    every unwalked candidate's ``(bound, index)`` (a bound is at most the cost); until then the
    unwalked candidate first in that order is walked.
    """
    while True:
        e, u = -1, -1
        for k in range(lo, hi):
            if status[k] != CANDIDATE or emitted[k]:
                continue
            if walked[src[k]]:
                c = exact[src[k]]
                if c >= 0 and (e < 0 or c < exact[src[e]]):
                    e = k
            elif u < 0 or bound[k] < bound[u]:
                u = k
        if e >= 0 and (u < 0 or exact[src[e]] < bound[u] or (exact[src[e]] == bound[u] and e < u)):
            emitted[e] = True
            return e
        if u < 0:
            return -1
        _cost_of(u, status, src, exact, walked, fpc, arcs, pose0, weights, end_path, end_goal, known_worst)


@jit
def _pose_cost(flat: np.ndarray, w2: int, h2: int, x: float, y: float, c: float, s: float, ux: np.ndarray,
               uy: np.ndarray, ox: float, oy: float, inv: float) -> int:  # pragma: no cover - compiled
    """``footprint_cost`` at one pose: the polygon's (``pose_outline_cost``), or a circle's centre cell.

    A circle (no outline points): its centre cell, clipped as ``_padded_index`` (the rollout
    kernels have checked that the centre is on the map), -1 where inscribed, lethal or unknown.
    """
    if ux.shape[0] == 0:
        cmx = min(max(int(np.floor((x - ox) * inv)) + 1, 0), w2 - 1)
        cmy = min(max(int(np.floor((y - oy) * inv)) + 1, 0), h2 - 1)
        cost = int(flat[cmy * w2 + cmx])
        return -1 if cost >= INSCRIBED_INFLATED_OBSTACLE else cost
    return pose_outline_cost(flat, w2, h2, x, y, c, s, ux, uy, ox, oy, inv)


@jit
def _rollout_terms_kernel(flat: np.ndarray, w2: int, h2: int, costs: np.ndarray, trajs: np.ndarray,
                          cos_t: np.ndarray, sin_t: np.ndarray, ux: np.ndarray, uy: np.ndarray, ox: float,
                          oy: float, res: float, inv: float, path_f: np.ndarray, goal_f: np.ndarray,
                          illegal: np.ndarray, impossible: np.ndarray, occ: np.ndarray, end_path: np.ndarray,
                          end_goal: np.ndarray) -> None:  # pragma: no cover - compiled (tested against _score)
    """The loop behind :func:`rollout_terms`, writing its five (K,) outputs."""
    height, width = costs.shape
    for k in range(trajs.shape[0]):
        worst = 0
        for j in range(trajs.shape[1]):
            x, y = float(trajs[k, j, 0]), float(trajs[k, j, 1])
            # Costmap.world_to_cells: a division by the resolution, not a product with its inverse
            mx, my = int(np.floor((x - ox) / res)), int(np.floor((y - oy) / res))
            if not (0 <= mx < width and 0 <= my < height):
                illegal[k] = True
                break
            fp = 0  # a pose repeating its predecessor (an arc's padding): its predecessor's cost
            if j == 0 or x != trajs[k, j - 1, 0] or y != trajs[k, j - 1, 1] or trajs[k, j, 2] != trajs[k, j - 1, 2]:
                fp = _pose_cost(flat, w2, h2, x, y, float(cos_t[k, j]), float(sin_t[k, j]), ux, uy, ox, oy, inv)
                if fp < 0:
                    illegal[k] = True
                    break
            pd, gd = path_f[my, mx], goal_f[my, mx]
            if not (np.isfinite(pd) and np.isfinite(gd)):
                impossible[k] = True
            worst = max(worst, fp, int(costs[my, mx]))
            end_path[k], end_goal[k] = pd, gd
        occ[k] = worst


@jit
def arc_positions(x0: float, y0: float, j: np.ndarray, step: np.ndarray, cos_t: np.ndarray, sin_t: np.ndarray,
                  x: np.ndarray, y: np.ndarray) -> None:  # pragma: no cover - compiled (tested through _rollout)
    """``TrajectoryPlanner._rollout``'s positions: ``x[k, i] = x0 + sum(moving * step[k] * cos_t[k, :i])``.

    (K, N) ``j`` (the step index, repeated where an arc has ended), ``cos_t``/``sin_t`` of the
    headings; column 0 of ``x``, ``y`` is left as it is. numpy's ``cumsum`` order, its first
    term taken as it is (not added to 0.0), so the sums are bit for bit the same.
    """
    for k in range(j.shape[0]):
        ax = ay = 0.0
        for i in range(1, j.shape[1]):
            move = (1.0 if j[k, i] > j[k, i - 1] else 0.0) * step[k]  # numpy's bool * float (-0.0 kept)
            tx, ty = move * cos_t[k, i - 1], move * sin_t[k, i - 1]
            ax, ay = (tx, ty) if i == 1 else (ax + tx, ay + ty)
            x[k, i], y[k, i] = x0 + ax, y0 + ay


def _warm_up() -> None:
    """Compile (or load) the kernel on the argument types ``rollout_terms`` passes (polygon and circle)."""
    costs = np.zeros((4, 4), np.uint8)
    trajs = np.array([[[0.1, 0.1, 0.0], [0.1, 0.1, 0.0]]])
    for fp in (np.array([[-0.02, -0.02], [-0.02, 0.02], [0.02, 0.02]]), np.zeros((0, 2))):
        rollout_terms(padded_grid(costs), costs, (0.0, 0.0), 0.05, trajs, fp, np.zeros((4, 4)), np.zeros((4, 4)))
    j, xy = np.zeros((1, 2)), np.zeros((1, 2))
    arc_positions(0.0, 0.0, j, np.zeros(1), j, j, xy, xy.copy())


register_warm_up("rollout_cost.rollout_terms", _warm_up)


def _warm_up_rollouts() -> None:
    """Compile (or load) ``Rollouts``' kernels on the argument types the controller passes."""
    costs = np.zeros((4, 4), np.uint8)
    ro = Rollouts(padded_grid(costs), costs, (0.0, 0.0), 0.05, (0.1, 0.1, 0.0), np.array([0.0, 0.01]),
                  np.array([0.1, 0.0]), (1.5, 0.025, 0.025), np.array([[-0.02, -0.02], [-0.02, 0.02], [0.02, 0.02]]),
                  np.zeros((4, 4)), np.zeros((4, 4)), (0.6, 0.8, 0.01))
    list(ro.cheapest(0, len(ro)))
    ro.cost(0)
    ro.trajectory(0)


register_warm_up("rollout_cost.rollouts", _warm_up_rollouts)
