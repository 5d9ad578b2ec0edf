"""4-connected weighted distance fields over a grid (the controller's MapGrid fields), two paths.

``distance_fields(weights, *seed_sets)``: for each set of ``(row, col)`` seeds, the cheapest sum of
cell weights along a 4-connected path from a seed to every cell, the seed's own weight counted
(scikit-image ``MCP``'s convention, which the numpy path uses); ``inf`` weights block. The
compiled path is a Dijkstra over a binary heap in plain loops (:mod:`nimblenav.compiled`). Both
find the minimum over the same path sums, each summed seed-first, so their fields are identical
(with the controller's weights, small integers, every sum is exact anyway).

Speed (3 x 3 m local window at 0.05 m, 60 x 60 cells, the cycle's two fields; best of 5 x 100 on
a shared 2-core AMD EPYC, AVX2): MCP about 2.5 ms, the compiled Dijkstra about 0.7 ms (0.3 ms a field).
"""
from __future__ import annotations

from typing import List, Optional

import numpy as np
from skimage.graph import MCP

from nimblenav.compiled import enabled, jit, register_warm_up
from nimblenav.nav.dijkstra import heap_pop, heap_sift_up


def distance_fields(weights: np.ndarray, *seed_sets: np.ndarray) -> List[np.ndarray]:
    """4-connected path costs (float64, ``weights``' shape) from each set of ``(row, col)`` seeds.

    Unreachable or blocked (``inf`` weight) = inf. The field's zero is the cheapest seed's weight
    (subtracted: MapGrid starts its seeds at 0). A set without a finite seed gives all inf.
    """
    weights = np.ascontiguousarray(weights, dtype=float)
    out = []
    mcp: Optional[MCP] = None
    for seeds in seed_sets:
        seeds = np.asarray(seeds, dtype=np.int64).reshape(-1, 2)
        seeds = seeds[np.isfinite(weights[seeds[:, 0], seeds[:, 1]])]
        if len(seeds) == 0:
            out.append(np.full(weights.shape, np.inf))
            continue
        if enabled():
            cum = np.empty(weights.shape)
            _dijkstra4_kernel(weights, seeds, cum)
        else:
            if mcp is None:  # one MCP for every set: its set-up costs as much as a search here
                mcp = MCP(weights, fully_connected=False)
            cum, _ = mcp.find_costs([tuple(s) for s in seeds.tolist()])
        out.append(cum - weights[seeds[:, 0], seeds[:, 1]].min())
    return out


@jit
def _neighbour(u: int, step: int, h: int, w: int) -> int:  # pragma: no cover - compiled
    """Flat index of cell ``u``'s 4-neighbour ``step`` (up, down, left, right), -1 off the grid."""
    r, c = u // w, u % w
    if step == 0:
        return u - w if r > 0 else -1
    if step == 1:
        return u + w if r < h - 1 else -1
    if step == 2:
        return u - 1 if c > 0 else -1
    return u + 1 if c < w - 1 else -1


@jit
def _dijkstra4_kernel(weights: np.ndarray, seeds: np.ndarray,
                      cum: np.ndarray) -> None:  # pragma: no cover - compiled (its numpy twin is MCP)
    """``cum`` = MCP's cumulative costs from ``seeds`` ((K, 2) finite-weight rows, cols) over ``weights``.

    Dijkstra with :mod:`nimblenav.nav.dijkstra`'s binary heap (decrease-key: each cell queued at
    most once). Negative or infinite weights block (MCP's impassable cells).
    """
    h, w = weights.shape
    flat_w = weights.ravel()
    dist = cum.ravel()  # a view: cum is C-contiguous
    dist[:] = np.inf
    done = np.zeros(h * w, dtype=np.bool_)
    keys = np.empty(h * w, dtype=np.float64)
    cells = np.empty(h * w, dtype=np.int64)
    pos = np.empty(h * w, dtype=np.int64)
    size = 0
    for k in range(seeds.shape[0]):
        c = seeds[k, 0] * w + seeds[k, 1]
        if flat_w[c] < dist[c]:
            if dist[c] == np.inf:
                heap_sift_up(keys, cells, pos, size, flat_w[c], c)
                size += 1
            else:  # a repeated seed
                heap_sift_up(keys, cells, pos, int(pos[c]), flat_w[c], c)
            dist[c] = flat_w[c]
    while size > 0:
        d, u = keys[0], int(cells[0])
        size = heap_pop(keys, cells, pos, size)
        done[u] = True
        for step in range(4):
            v = _neighbour(u, step, h, w)
            if v < 0 or done[v] or not (0 <= flat_w[v] < np.inf):
                continue
            nd = d + flat_w[v]
            if nd < dist[v]:
                if dist[v] == np.inf:
                    heap_sift_up(keys, cells, pos, size, nd, v)
                    size += 1
                else:
                    heap_sift_up(keys, cells, pos, int(pos[v]), nd, v)
                dist[v] = nd


def _warm_up() -> None:
    """Compile (or load) the kernel on the argument types ``distance_fields`` passes."""
    distance_fields(np.ones((3, 3)), np.array([[1, 1]]))


register_warm_up("distance_field.dijkstra4", _warm_up)
