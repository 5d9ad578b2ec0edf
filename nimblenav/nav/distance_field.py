"""4-connected weighted distance fields over a grid (the controller's MapGrid fields), two paths.

``distance_fields(weights, *seed_sets)``: for each set of ``(row, col)`` seeds, the cheapest sum of
cell weights along a 4-connected path from a seed to every cell, the seed's own weight counted
(scikit-image ``MCP``'s convention, which the numpy path uses); ``inf`` weights block. The
compiled path (:mod:`nimblenav.compiled`, plain loops) is Dial's bucket queue, every set in one
call, where every finite weight is an integer from 1 to 16, as the controller's are (1,
``SIDE_BAND_WEIGHT`` 4 and inf); else a Dijkstra over a binary heap. All find the minimum over
the same path sums, each summed seed-first, so their fields are identical (with integer weights
every sum is exact anyway, so the order the cells are settled in does not matter).

Speed (3 x 3 m local window at 0.05 m, 60 x 60 cells of weights 1, 4 and inf, the cycle's two
fields: a path's seeds and the goal; best of 7 x 200 on five such grids, on a shared 2-core AMD
EPYC, AVX2, all three in one run): MCP about 2.7 ms, the heap Dijkstra about 0.76 ms, the bucket
queue about 0.13 ms (some 45 us a search, 15 us converting the weights, 15 us in Python; one call
a set instead would convert them twice, about 15 us more).
"""
from __future__ import annotations

from itertools import accumulate
from typing import List, Optional

import numpy as np
from skimage.graph import MCP

from nimblenav.compiled import Scalar, enabled, jit, register_warm_up
from nimblenav.nav.dijkstra import heap_pop, heap_sift_up


def distance_fields(weights: np.ndarray, *seed_sets: np.ndarray) -> List[np.ndarray]:
    """4-connected path costs (float64, ``weights``' shape) from each set of ``(row, col)`` seeds.

    Unreachable or blocked (``inf`` weight) = inf. The field's zero is the cheapest seed's weight
    (subtracted: MapGrid starts its seeds at 0). A set without a finite seed gives all inf.
    """
    weights = np.ascontiguousarray(weights, dtype=float)
    sets = [np.asarray(seeds, dtype=np.int64).reshape(-1, 2) for seeds in seed_sets]
    if enabled() and sets:
        fields = _bucket_fields(weights, sets)
        if fields is not None:
            return fields
    out = []
    mcp: Optional[MCP] = None
    for seeds in sets:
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


def _bucket_fields(weights: np.ndarray, sets: List[np.ndarray]) -> Optional[List[np.ndarray]]:
    """``distance_fields`` by the bucket queue, every set in one kernel call; None: the heap's case."""
    ends = np.array(list(accumulate(len(seeds) for seeds in sets)), dtype=np.int64)
    fields = np.empty((len(sets),) + weights.shape)
    if not _dial4_kernel(weights, np.concatenate(sets), ends, fields):
        return None
    return list(fields)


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


# Dial's bucket queue, for the controller's weights (1, SIDE_BAND_WEIGHT and inf): with integer
# weights every path sum is an exact integer, so one bucket per cost settles each cell at the
# cost the heap does, in O(cells). The search runs on the weights as integers inside a blocked
# border (no bounds checks, no divisions); a blocked cell weighs _BLOCKED, so a step onto it never
# beats a cell's initial _UNREACHED. Queued costs span at most the largest weight, so a ring of
# ``mask + 1`` buckets (a power of two above it) holds them all. A cell is queued again whenever
# its cost drops, its older entry left behind (no decrease-key): at most one entry per neighbour
# and per seed. Each bucket is a FIFO list of entries (``head``, ``tail``, ``entry_next``): taken
# in the order they were queued, the cells are visited wave by wave, about 20 % faster than a
# stack per bucket here.
_MAX_BUCKET_WEIGHT = 16.0  # larger weights take the heap: a wide ring scans many empty buckets
_UNREACHED = 1 << 40  # above any path sum (16 x cells) of a grid that fits in memory
_BLOCKED = _UNREACHED


@jit
def _framed_weights(flat_w: np.ndarray, h: int, w: int, framed: np.ndarray) -> int:  # pragma: no cover
    """``framed`` = the weights as integers inside a blocked border; the ring's index mask, 0 if the
    finite weights are not all integers in [1, ``_MAX_BUCKET_WEIGHT``] (the heap's case then).

    Checked here, in the pass that converts them: numpy's masks and reductions for the same test
    take twice as long as this whole pass.
    """
    fw = w + 2
    framed[:fw] = _BLOCKED
    framed[(h + 1) * fw:] = _BLOCKED
    hi: Scalar = 1.0
    for r in range(h):
        row = (r + 1) * fw + 1
        framed[row - 1] = _BLOCKED
        framed[row + w] = _BLOCKED
        for c in range(w):
            x = flat_w[r * w + c]
            if x < np.inf:  # +inf and NaN block, as in the heap; -inf fails the bound
                if not (1.0 <= x <= _MAX_BUCKET_WEIGHT and x == np.floor(x)):
                    return 0
                hi = max(hi, x)
                framed[row + c] = int(x)
            else:
                framed[row + c] = _BLOCKED
    ring = 2
    while ring <= hi:
        ring *= 2
    return ring - 1


@jit
def _queue_if_cheaper(v: int, d: int, framed: np.ndarray, dist: np.ndarray, head: np.ndarray,
                      tail: np.ndarray, mask: int, entry_cell: np.ndarray, entry_next: np.ndarray,
                      used: int) -> int:  # pragma: no cover - compiled
    """Queue cell ``v`` at ``d`` + its weight if that beats its cost; returns the entries used."""
    nd: Scalar = d + framed[v]
    if nd < dist[v]:  # never true of a settled cell (it costs at most d) nor of a blocked one
        dist[v] = nd
        b = nd & mask
        entry_cell[used] = v
        entry_next[used] = -1
        if tail[b] >= 0:
            entry_next[tail[b]] = used
        else:
            head[b] = used
        tail[b] = used
        used += 1
    return used


@jit
def _dial4_search(framed: np.ndarray, fw: int, seeds: np.ndarray, begin: Scalar, end: Scalar, dist: np.ndarray,
                  head: np.ndarray, tail: np.ndarray, mask: int, entry_cell: np.ndarray,
                  entry_next: np.ndarray) -> None:  # pragma: no cover - compiled
    """``dist`` (framed) = MCP's cumulative costs from ``seeds[begin:end]``, each at its own weight."""
    dist[:] = _UNREACHED
    head[:] = -1
    tail[:] = -1
    used = 0
    for k in range(begin, end):  # a seed is a step from cost 0; a repeated one is queued once
        c = (seeds[k, 0] + 1) * fw + seeds[k, 1] + 1
        used = _queue_if_cheaper(c, 0, framed, dist, head, tail, mask, entry_cell, entry_next, used)
    taken = 0
    d = 0
    while taken < used:
        b = d & mask
        e = head[b]
        # nothing joins bucket d now: every step costs 1 or more, less than the ring
        head[b] = -1
        tail[b] = -1
        while e >= 0:
            u = entry_cell[e]
            e = entry_next[e]
            taken += 1
            if dist[u] != d:  # left behind: the cell was queued again, cheaper, and is settled
                continue
            used = _queue_if_cheaper(u - fw, d, framed, dist, head, tail, mask, entry_cell, entry_next, used)
            used = _queue_if_cheaper(u + fw, d, framed, dist, head, tail, mask, entry_cell, entry_next, used)
            used = _queue_if_cheaper(u - 1, d, framed, dist, head, tail, mask, entry_cell, entry_next, used)
            used = _queue_if_cheaper(u + 1, d, framed, dist, head, tail, mask, entry_cell, entry_next, used)
        d += 1


@jit
def _dial4_kernel(weights: np.ndarray, seeds: np.ndarray, ends: np.ndarray,
                  fields: np.ndarray) -> bool:  # pragma: no cover - compiled (its twins: the heap kernel, MCP)
    """``fields[s]`` = ``distance_fields``' field of the seeds ``ends[s - 1]:ends[s]`` (from 0).

    ``seeds``: every set's (rows, cols), one set after another. False, ``fields`` unwritten, where
    the weights are not small integers or a seed is off the grid: the heap path's cases. The
    scratch is allocated once for all the sets.
    """
    h, w = weights.shape
    flat_w = weights.ravel()
    for k in range(seeds.shape[0]):  # off the grid: the heap path's numpy indexing answers for it
        if not (0 <= seeds[k, 0] < h and 0 <= seeds[k, 1] < w):
            return False
    fw = w + 2
    framed = np.empty((h + 2) * fw, dtype=np.int64)
    mask = _framed_weights(flat_w, h, w, framed)
    if mask == 0:
        return False
    longest: Scalar = 0
    begin: Scalar = 0
    for s in range(ends.shape[0]):
        longest = max(longest, ends[s] - begin)
        begin = ends[s]
    dist = np.empty(framed.shape[0], dtype=np.int64)
    head = np.empty(mask + 1, dtype=np.int64)
    tail = np.empty(mask + 1, dtype=np.int64)
    entry_cell = np.empty(4 * h * w + longest, dtype=np.int64)
    entry_next = np.empty(entry_cell.shape[0], dtype=np.int64)
    begin = 0
    for s in range(ends.shape[0]):
        _dial4_search(framed, fw, seeds, begin, ends[s], dist, head, tail, mask, entry_cell, entry_next)
        lowest = np.inf
        for k in range(begin, ends[s]):
            x = flat_w[seeds[k, 0] * w + seeds[k, 1]]
            if x < np.inf:
                lowest = min(lowest, x)
        for r in range(h):  # exact integers as floats, less the cheapest seed: the heap path's floats
            row = (r + 1) * fw + 1
            for c in range(w):
                x = dist[row + c]
                fields[s, r, c] = float(x) - lowest if x < _UNREACHED else np.inf
        begin = ends[s]
    return True


def _warm_up() -> None:
    """Compile (or load) the heap kernel on the argument types ``distance_fields`` passes."""
    distance_fields(np.full((3, 3), 0.5), np.array([[1, 1]]))  # no integers: the heap


def _warm_up_buckets() -> None:
    """Compile (or load) the bucket kernel on the argument types ``distance_fields`` passes."""
    distance_fields(np.ones((3, 3)), np.array([[1, 1]]), np.array([[0, 0]]))


register_warm_up("distance_field.dijkstra4", _warm_up)
register_warm_up("distance_field.dial4", _warm_up_buckets)
