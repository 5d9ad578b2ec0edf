"""The controller's rollout scoring loop, compiled: footprint checks and field look-ups per rollout.

``TrajectoryPlanner._score`` in numpy checks every distinct pose of every rollout (the footprint
kernel over all of them at once), then reduces per rollout. :func:`rollout_terms` walks each
rollout pose by pose instead and stops at its first illegal pose (off the window, or a footprint
on a lethal or unknown cell): the rollout is illegal whatever follows, and in a corridor most of
the turning rollouts meet a wall early. What it returns is what the numpy path reduces to (the
same flags, worst cost and end-cell field values), so ``_score`` forms the same costs from it.

``arc_positions``: the rollouts' positions, numpy's cumulative sums in a loop.

Speed (profiled in bench/controller.py's cycle, the Burger's 126 forward and 20 in-place
rollouts; shared 2-core AMD EPYC, AVX2): about 0.35 ms a scoring against about 2 ms for the numpy
scoring with its footprint checks.
"""
from __future__ import annotations

from typing import Tuple

import numpy as np

from nimblenav.compiled import jit, register_warm_up
from nimblenav.nav.cost_values import INSCRIBED_INFLATED_OBSTACLE
from nimblenav.nav.footprint import OUTLINE_SPACING, outline_points, padded_grid, pose_outline_cost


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
    fp = np.asarray(footprint, dtype=float).reshape(-1, 2)
    inv = 1.0 / resolution
    if len(fp) >= 3:
        outline = outline_points(fp, OUTLINE_SPACING * resolution)
        ux, uy = np.ascontiguousarray(outline[:, 0]) * inv, np.ascontiguousarray(outline[:, 1]) * inv
    else:
        ux = uy = np.zeros(0)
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


@jit
def _rollout_terms_kernel(flat: np.ndarray, w2: int, h2: int, costs: np.ndarray, trajs: np.ndarray,
                          cos_t: np.ndarray, sin_t: np.ndarray, ux: np.ndarray, uy: np.ndarray, ox: float,
                          oy: float, res: float, inv: float, path_f: np.ndarray, goal_f: np.ndarray,
                          illegal: np.ndarray, impossible: np.ndarray, occ: np.ndarray, end_path: np.ndarray,
                          end_goal: np.ndarray) -> None:  # pragma: no cover - compiled (tested against _score)
    """The loop behind :func:`rollout_terms`, writing its five (K,) outputs."""
    height, width = costs.shape
    circle = ux.shape[0] == 0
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
                if circle:
                    # footprint_cost's centre cell (clipped as _padded_index, though it is on the map)
                    cmx = min(max(int(np.floor((x - ox) * inv)) + 1, 0), w2 - 1)
                    cmy = min(max(int(np.floor((y - oy) * inv)) + 1, 0), h2 - 1)
                    fp = int(flat[cmy * w2 + cmx])
                    if fp >= INSCRIBED_INFLATED_OBSTACLE:
                        fp = -1
                else:
                    fp = pose_outline_cost(flat, w2, h2, x, y, float(cos_t[k, j]), float(sin_t[k, j]), ux, uy, ox, oy,
                                           inv)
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
