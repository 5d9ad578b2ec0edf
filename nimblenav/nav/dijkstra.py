"""Exact 8-connected Dijkstra on a cost grid, MCP_Geometric's metric: a numba kernel and its numpy twin.

The metric is scikit-image's ``MCP_Geometric`` with ``fully_connected=True``: a step between
neighbouring cells costs ``length * 0.5 * (cost_a + cost_b)`` with ``length`` 1 or sqrt 2, and a
cell whose cost is negative or ``inf`` is never entered (NaN is impassable here too). Both
searches run from one seed (the planner's goal), stop once every requested end cell is
*settled* (its cost final) and return the same two arrays:

* ``cum`` (rows, cols) float64: the cumulative cost of every settled cell, ``inf`` elsewhere
  (cells reached but still on the queue included, as MCP leaves them);
* ``trace`` flat (row-major) int: per cell, the index ``k`` of the step that reached it, so its
  predecessor is ``i - steps[k]``; ``-1`` marks the seed and ``-2`` a cell never reached.

:class:`CompiledSearch` is compiled with numba (:mod:`nimblenav.compiled`): a bucket queue
(Dinitz: buckets half the cheapest step wide, so a bucket's cells are all final and each queue
operation is O(1)) where the passable costs are positive and of a modest spread, as navfn's
50..253 are, else a binary heap with decrease-key. :class:`MCPSearch` is scikit-image's MCP, the
path used when numba is missing or turned off (``NIMBLENAV_NUMBA=0``). All are exact, so their
cumulative costs agree (to rounding; bit for bit where the same predecessor wins) on every cell
they both settle; where two paths tie, each may trace a different one, and which cells besides
the ends a stopped search has settled differs at the edge (a bucket settles in any order). In
all, a finite ``cum`` is final. :func:`make_search` picks one. A search object is built once per
grid shape and reads the costs from the caller's buffer at every :meth:`run`, so a changed
costmap written into that buffer is searched without any set-up. On the planner's benchmark
mazes the compiled search is about 4x faster than MCP's ``find_costs`` (``bench/planner.py``).
"""
from __future__ import annotations

import math
from typing import Optional, Sequence, Tuple, Union

import numpy as np
from skimage.graph import MCP_Geometric

from nimblenav.compiled import enabled, jit, register_warm_up

Cell = Tuple[int, int]

# (row, col) steps of the 8 neighbours; the compiled search's ``trace`` indexes this table
OFFSETS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)], dtype=np.int64)
# contiguous columns: numba indexes a strided view more slowly
_DRS = np.ascontiguousarray(OFFSETS[:, 0])
_DCS = np.ascontiguousarray(OFFSETS[:, 1])
# MCP_Geometric's ``offset_length * 0.5``, bit for bit (0.5 x is exact), so equal paths cost the same
_HALF_LENGTHS = np.sqrt((OFFSETS ** 2).sum(axis=1).astype(np.float64)) * 0.5

_SEED = -1
_UNREACHED = -2


# ---------------------------------------------------------------------------------------------
# The compiled kernels: plain loops over flat arrays (numba 0.58 and 0.61 alike, nothing typed).
# While a search runs, ``cum`` holds each queued cell's tentative cost (no separate array to
# touch); the cells still queued when it stops are reset to inf, so only settled cells keep one.
# ---------------------------------------------------------------------------------------------


@jit
def _reset(costs: np.ndarray, cum: np.ndarray, trace: np.ndarray) -> Tuple[float, float]:  # pragma: no cover
    """Clear ``cum`` and ``trace``; returns the least and greatest passable cost (one pass over all three)."""
    lo = np.inf
    hi = 0.0
    for i in range(costs.shape[0]):
        cum[i] = np.inf
        trace[i] = _UNREACHED
        c = float(costs[i])
        if 0.0 <= c < np.inf:
            lo = min(lo, c)
            hi = max(hi, c)
    return lo, hi


@jit
def _is_end(ends: np.ndarray, idx: int) -> bool:  # pragma: no cover - compiled
    e, n = 0, ends.shape[0]
    while e < n and ends[e] != idx:
        e += 1
    return e < n


@jit
def _neighbour(w: int, h: int, idx: int, k: int, inner: bool, drs: np.ndarray, dcs: np.ndarray,
               steps: np.ndarray) -> int:  # pragma: no cover - compiled
    """Flat index of ``idx``'s neighbour ``k``, or -1 off the grid (no bounds checks when ``inner``)."""
    if not inner:
        r = int(idx // w + drs[k])
        c = int(idx % w + dcs[k])
        if r < 0 or r >= h or c < 0 or c >= w:
            return -1
    return int(idx + steps[k])


# Bucket queue (Dinitz): bucket ``b`` holds the queued cells of tentative cost in
# [b * width, (b + 1) * width) with ``width`` half the cheapest step. A step from a cell of bucket
# ``b`` lands two buckets on at least, so every cell of the lowest non-empty bucket is already
# final (exact, in any order) and each queue operation is O(1). The buckets are doubly linked
# lists threaded through ``nxt`` / ``prv`` (valid only while a cell is queued: no initialisation),
# on a ring of ``mask + 1`` heads, more than a step spans.


@jit
def _link(cell: int, b: int, head: np.ndarray, mask: int, nxt: np.ndarray,
          prv: np.ndarray) -> None:  # pragma: no cover - compiled
    first = head[b & mask]
    nxt[cell] = first
    prv[cell] = -1
    if first >= 0:
        prv[first] = cell
    head[b & mask] = cell


@jit
def _unlink(cell: int, b: int, head: np.ndarray, mask: int, nxt: np.ndarray,
            prv: np.ndarray) -> None:  # pragma: no cover - compiled
    p, q = prv[cell], nxt[cell]
    if p >= 0:
        nxt[p] = q
    else:
        head[b & mask] = q
    if q >= 0:
        prv[q] = p


@jit
def _bucket_expand(costs: np.ndarray, w: int, h: int, u: int, d: float, steps: np.ndarray, drs: np.ndarray,
                   dcs: np.ndarray, half: np.ndarray, cum: np.ndarray, trace: np.ndarray, head: np.ndarray,
                   mask: int, inv: float, nxt: np.ndarray, prv: np.ndarray) -> int:  # pragma: no cover
    """Relax the 8 neighbours of the settled cell ``u`` (cost ``d``); returns how many were newly queued."""
    r = u // w
    c = u - r * w
    inner = 0 < r < h - 1 and 0 < c < w - 1
    cu = costs[u]
    added = 0
    for k in range(8):
        n = _neighbour(w, h, u, k, inner, drs, dcs, steps)
        if n < 0:
            continue
        cn = costs[n]
        new = d + half[k] * (cu + cn)
        # impassable (negative, inf, NaN) or an infinite sum (from an impassable seed): never queued
        if not (0.0 <= cn < np.inf and new < np.inf):
            continue
        if trace[n] == _UNREACHED:
            added += 1
        elif new < cum[n]:  # a settled cell never passes: it is cheaper than any step from here
            _unlink(n, int(cum[n] * inv), head, mask, nxt, prv)
        else:
            continue
        trace[n] = k
        cum[n] = new
        _link(n, int(new * inv), head, mask, nxt, prv)
    return added


@jit
def _bucket_search(costs: np.ndarray, w: int, seed: int, ends: np.ndarray, steps: np.ndarray, drs: np.ndarray,
                   dcs: np.ndarray, half: np.ndarray, cum: np.ndarray, trace: np.ndarray, nxt: np.ndarray,
                   prv: np.ndarray, inv: float, mask: int) -> int:  # pragma: no cover - compiled
    """The bucket-queue search (``inv`` = 1 / bucket width); ``cum`` and ``trace`` already reset."""
    h = costs.shape[0] // w
    head = np.full(mask + 1, -1, dtype=np.int32)
    remaining = ends.shape[0]
    cum[seed] = 0.0
    trace[seed] = _SEED
    _link(seed, 0, head, mask, nxt, prv)
    queued = 1
    b = 0
    settled = 0
    while queued > 0:
        u = head[b & mask]
        if u < 0:
            b += 1
            continue
        _unlink(u, b, head, mask, nxt, prv)
        queued -= 1
        settled += 1
        if _is_end(ends, u):
            remaining -= 1
            if remaining == 0:
                break  # as MCP: the last end is settled, not expanded
        queued += _bucket_expand(costs, w, h, u, cum[u], steps, drs, dcs, half, cum, trace, head, mask, inv,
                                 nxt, prv)
    for slot in range(mask + 1):  # cells left queued: only settled cells keep a cost
        u = head[slot]
        while u >= 0:
            cum[u] = np.inf
            u = nxt[u]
    return settled


# Binary heap with decrease-key, for grids whose costs suit no bucket width (a zero cost, or a
# huge spread), and for distance_field's 4-connected fields: ``keys`` / ``cells`` the heap,
# ``pos[cell]`` its slot while queued.


@jit
def heap_sift_up(keys: np.ndarray, cells: np.ndarray, pos: np.ndarray, i: int,
             key: float, cell: int) -> None:  # pragma: no cover - compiled
    """Place ``(key, cell)`` at slot ``i`` or above, moving larger parents down."""
    while i > 0:
        parent = (i - 1) >> 1
        if keys[parent] <= key:
            break
        keys[i] = keys[parent]
        cells[i] = cells[parent]
        pos[cells[i]] = i
        i = parent
    keys[i] = key
    cells[i] = cell
    pos[cell] = i


@jit
def heap_pop(keys: np.ndarray, cells: np.ndarray, pos: np.ndarray, n: int) -> int:  # pragma: no cover - compiled
    """Remove the root of the ``n``-entry heap (the caller has read it): the last entry sifts down."""
    n -= 1
    if n == 0:
        return 0
    key, cell = keys[n], cells[n]
    i = 0
    while True:
        child = 2 * i + 1
        if child >= n:
            break
        if child + 1 < n and keys[child + 1] < keys[child]:
            child += 1
        if keys[child] >= key:
            break
        keys[i] = keys[child]
        cells[i] = cells[child]
        pos[cells[i]] = i
        i = child
    keys[i] = key
    cells[i] = cell
    pos[cell] = i
    return n


@jit
def _heap_expand(costs: np.ndarray, w: int, h: int, u: int, d: float, steps: np.ndarray, drs: np.ndarray,
                 dcs: np.ndarray, half: np.ndarray, cum: np.ndarray, trace: np.ndarray, keys: np.ndarray,
                 cells: np.ndarray, pos: np.ndarray, n: int) -> int:  # pragma: no cover - compiled
    """Relax the 8 neighbours of the settled cell ``u`` (cost ``d``); returns the heap's new size."""
    r = u // w
    c = u - r * w
    inner = 0 < r < h - 1 and 0 < c < w - 1
    cu = costs[u]
    for k in range(8):
        nb = _neighbour(w, h, u, k, inner, drs, dcs, steps)
        if nb < 0:
            continue
        cn = costs[nb]
        new = d + half[k] * (cu + cn)
        if not (0.0 <= cn < np.inf and new < np.inf):
            continue
        if trace[nb] == _UNREACHED:
            trace[nb] = k
            cum[nb] = new
            heap_sift_up(keys, cells, pos, n, new, nb)
            n += 1
        elif new < cum[nb]:  # a settled cell never passes: it costs no more than ``d``
            trace[nb] = k
            cum[nb] = new
            heap_sift_up(keys, cells, pos, int(pos[nb]), new, nb)
    return n


@jit
def _heap_search(costs: np.ndarray, w: int, seed: int, ends: np.ndarray, steps: np.ndarray, drs: np.ndarray,
                 dcs: np.ndarray, half: np.ndarray, cum: np.ndarray, trace: np.ndarray, keys: np.ndarray,
                 cells: np.ndarray, pos: np.ndarray) -> int:  # pragma: no cover - compiled
    """The heap search; ``cum`` and ``trace`` already reset."""
    h = costs.shape[0] // w
    remaining = ends.shape[0]
    cum[seed] = 0.0
    trace[seed] = _SEED
    keys[0] = 0.0
    cells[0] = seed
    pos[seed] = 0
    n = 1
    settled = 0
    while n > 0:
        d = float(keys[0])
        u = int(cells[0])
        n = heap_pop(keys, cells, pos, n)
        settled += 1
        if _is_end(ends, u):
            remaining -= 1
            if remaining == 0:
                break
        n = _heap_expand(costs, w, h, u, d, steps, drs, dcs, half, cum, trace, keys, cells, pos, n)
    for i in range(n):
        cum[cells[i]] = np.inf
    return settled


@jit
def _walk_kernel(trace: np.ndarray, steps: np.ndarray, w: int, start: int) -> np.ndarray:  # pragma: no cover
    """(N, 2) [row, col] cells from ``start`` back to the seed; (0, 2) if the walk leaves the tree."""
    n = 1
    idx = start
    k = trace[idx]
    while k >= 0:
        idx -= steps[k]
        n += 1
        k = trace[idx]
    if k != _SEED:
        return np.empty((0, 2), dtype=np.int64)
    out = np.empty((n, 2), dtype=np.int64)
    idx = start
    for i in range(n):
        out[i, 0] = idx // w
        out[i, 1] = idx - out[i, 0] * w
        if i + 1 < n:
            idx -= steps[trace[idx]]
    return out


def _flat_cell(cell: Sequence[int], shape: Tuple[int, int]) -> int:
    r, c = int(cell[0]), int(cell[1])
    if not (0 <= r < shape[0] and 0 <= c < shape[1]):
        raise ValueError(f"the cell {(r, c)} is outside the {shape[0]}x{shape[1]} grid")
    return r * shape[1] + c


def _checked_costs(costs: np.ndarray) -> np.ndarray:
    if not (isinstance(costs, np.ndarray) and costs.ndim == 2 and costs.size and costs.dtype == np.float64
            and costs.flags.c_contiguous):
        raise ValueError("costs must be a non-empty C-contiguous float64 2-D array, got "
                         f"{getattr(costs, 'dtype', type(costs))} {getattr(costs, 'shape', '')}")
    return costs


_MAX_BUCKETS = 1 << 16  # a wider cost spread takes the heap (the ring would outgrow the caches)


def bucket_ring(lo: float, hi: float, size: int) -> int:
    """Heads on the bucket ring for passable costs in [``lo``, ``hi``] on ``size`` cells; 0: use the heap.

    The width is ``lo / 2``; a step spans at most ``sqrt 2 * hi`` (``2 sqrt 2 hi / lo`` buckets),
    plus slack for rounding, rounded up to a power of two (the ring index is a mask).
    """
    if not (lo > 0.0 and math.isfinite(hi)) or hi * size * 4.0 / lo > 2.0 ** 52:  # bucket numbers stay exact ints
        return 0
    span = int(2.0 * math.sqrt(2.0) * hi / lo) + 3
    if span > _MAX_BUCKETS:
        return 0
    return 1 << (span - 1).bit_length()


class CompiledSearch:
    """The compiled Dijkstra on ``costs`` (kept by reference: written costs are searched in place).

    The queue is a bucket queue (Dinitz) when the passable costs are all positive and within a
    modest ratio of one another, as navfn's are (50..253), else a binary heap; ``queue="heap"``
    forces the heap. Both are exact. The result buffers (``cum``, ``trace``) and the queues'
    scratch are allocated once and reused: what :meth:`run` returns is valid until its next call.
    """

    def __init__(self, costs: np.ndarray, queue: str = "auto") -> None:
        if queue not in ("auto", "heap"):
            raise ValueError(f"queue must be 'auto' or 'heap', got {queue!r}")
        self._costs = _checked_costs(costs)
        self._queue = queue
        h, w = costs.shape
        size = h * w
        if size >= 2 ** 31:
            raise ValueError(f"a {h}x{w} grid has more cells than the kernel's int32 links hold: use MCPSearch")
        self.steps = OFFSETS[:, 0] * w + OFFSETS[:, 1]
        self._cum = np.empty(size, dtype=np.float64)
        self._trace = np.empty(size, dtype=np.int8)
        # scratch (the heap's cells and slots, or the buckets' links): np.empty, so pages are only
        # touched as far as a search spreads
        self._keys = np.empty(size, dtype=np.float64)
        self._a = np.empty(size, dtype=np.int32)
        self._b = np.empty(size, dtype=np.int32)
        self.settled = 0  # cells the last run settled
        self.used = ""  # the queue the last run used: "bucket" or "heap"

    def costs_changed(self) -> None:
        """Nothing to rebuild: every run reads the costs buffer afresh."""

    def run(self, seed: Sequence[int], ends: Sequence[Sequence[int]]) -> Tuple[np.ndarray, np.ndarray]:
        """``(cum, trace)`` of a search from ``seed`` stopped once all ``ends`` are settled (module docstring)."""
        shape = self._costs.shape
        w = int(shape[1])
        start = _flat_cell(seed, shape)
        flat_ends = np.unique(np.asarray([_flat_cell(e, shape) for e in ends], dtype=np.int64))
        flat = self._costs.reshape(-1)
        lo, hi = _reset(flat, self._cum, self._trace)
        ring = bucket_ring(lo, hi, flat.size) if self._queue == "auto" and not flat[start] < 0.0 else 0
        if ring:
            self.used = "bucket"
            self.settled = int(_bucket_search(flat, w, start, flat_ends, self.steps, _DRS, _DCS,
                                              _HALF_LENGTHS, self._cum, self._trace, self._a, self._b,
                                              2.0 / lo, ring - 1))
        else:
            self.used = "heap"
            self.settled = int(_heap_search(flat, w, start, flat_ends, self.steps, _DRS, _DCS,
                                            _HALF_LENGTHS, self._cum, self._trace, self._keys, self._a, self._b))
        return self._cum.reshape(shape), self._trace

    def walk(self, trace: np.ndarray, cell: Sequence[int]) -> np.ndarray:
        """(N, 2) [row, col] cells from ``cell`` back to the seed along ``trace``'s tree."""
        out: np.ndarray = _walk_kernel(trace, self.steps, int(self._costs.shape[1]),
                                       _flat_cell(cell, self._costs.shape))
        if len(out) == 0:
            raise RuntimeError(f"traceback from {tuple(cell)} left the search tree")
        return out


_IN_PLACE: Optional[bool] = None


def mcp_reads_costs_in_place() -> bool:
    """Whether ``MCP_Geometric`` reads a Fortran-ordered float64 cost array in place, not a copy.

    scikit-image's ``MCP.__init__`` keeps ``costs.astype(float64, copy=False).ravel('F')``, a view
    when the array is already Fortran-contiguous float64; writing new costs into that array then
    re-points the search without rebuilding its shape-only tables (the edge maps), which take
    about a third of a cold plan. This is probed once per process on a tiny grid (a wall written
    after construction must block the search) so that a scikit-image that copies makes
    :class:`MCPSearch` rebuild its MCP on every cost change instead of planning on stale costs.
    """
    global _IN_PLACE
    if _IN_PLACE is None:
        buf = np.ones((3, 4))  # C order (rows, cols); MCP sees buf.T, Fortran order (cols, rows)
        mcp = MCP_Geometric(buf.T, fully_connected=True)
        buf[:, 1] = np.inf  # a wall across every row, written after construction
        cum, _ = mcp.find_costs([(0, 0)])
        _IN_PLACE = bool(not np.isfinite(cum[3, 0]) and np.isfinite(cum[0, 2]))
    return _IN_PLACE


class MCPSearch:
    """The numpy path: scikit-image's ``MCP_Geometric`` on ``costs`` (C order, handed over transposed).

    MCP's set-up (its offset and edge tables for the whole array) depends on the shape only; the
    transposed view is MCP's Fortran-ordered array without a copy, which MCP reads in place where
    :func:`mcp_reads_costs_in_place` says so, else :meth:`costs_changed` builds a new MCP.
    """

    def __init__(self, costs: np.ndarray) -> None:
        self._costs = _checked_costs(costs)
        self._mcp = MCP_Geometric(self._costs.T, fully_connected=True)
        self._in_place = mcp_reads_costs_in_place()
        # MCP's offsets are (col, row) steps here; as steps of a flat (row, col) C-order index they
        # walk its traceback array (see walk)
        w = self._costs.shape[1]
        self.steps = np.asarray([int(dc) + int(dr) * w for dc, dr in np.asarray(self._mcp.offsets).tolist()],
                                dtype=np.int64)
        self._step_list = self.steps.tolist()

    def costs_changed(self) -> None:
        """The costs buffer was written: rebuild the MCP if it reads a copy."""
        if not self._in_place:
            self._mcp = MCP_Geometric(self._costs.T, fully_connected=True)

    def run(self, seed: Sequence[int], ends: Sequence[Sequence[int]]) -> Tuple[np.ndarray, np.ndarray]:
        """``(cum, trace)`` of ``find_costs`` from ``seed`` until all ``ends`` are settled (views of MCP's arrays)."""
        shape = self._costs.shape
        _flat_cell(seed, shape)
        for e in ends:
            _flat_cell(e, shape)
        # MCP works on the transposed view: its indices are (col, row)
        cum_t, trace_t = self._mcp.find_costs([(int(seed[1]), int(seed[0]))], [(int(e[1]), int(e[0])) for e in ends]
                                              or None, find_all_ends=True)
        return cum_t.T, trace_t.T.reshape(-1)

    def walk(self, trace: np.ndarray, cell: Sequence[int]) -> np.ndarray:
        """(N, 2) [row, col] cells from ``cell`` back to the seed along ``trace``'s tree.

        ``MCP.traceback`` does the same walk but builds a tuple per step, about 5x slower on a
        2000-cell path; a memoryview gives plain int indexing, no numpy scalar per step.
        """
        w = self._costs.shape[1]
        view = trace.data
        steps = self._step_list
        idx = _flat_cell(cell, self._costs.shape)
        out = [idx]
        k = view[idx]
        while k >= 0:
            idx -= steps[k]
            out.append(idx)
            k = view[idx]
        if k != _SEED:
            raise RuntimeError(f"traceback from {tuple(cell)} left the search tree at flat index {idx}")
        rows, cols = np.divmod(np.asarray(out, dtype=np.int64), w)
        return np.column_stack((rows, cols))


Search = Union[CompiledSearch, MCPSearch]


def make_search(costs: np.ndarray, compiled: Optional[bool] = None) -> Search:
    """The search on ``costs``: compiled where :func:`nimblenav.compiled.enabled` (or ``compiled``) says so."""
    return CompiledSearch(costs) if (enabled() if compiled is None else compiled) else MCPSearch(costs)


def shortest_path(costs: np.ndarray, start: Cell, goal: Cell, compiled: Optional[bool] = None) -> Optional[np.ndarray]:
    """Least-cost 8-connected path ``start -> goal`` as (N, 2) [row, col] cells, or None.

    Propagates from the goal, as navfn does, stopping once the start is settled.
    """
    grid = np.ascontiguousarray(costs, dtype=np.float64)
    if not (math.isfinite(grid[start]) and math.isfinite(grid[goal])):
        return None
    search = make_search(grid, compiled)
    cum, trace = search.run(goal, [start])
    if not math.isfinite(cum[start]):
        return None
    return search.walk(trace, start)  # start -> goal: the walk runs back to the seed


def _warm_up() -> None:
    """Compile (or load) the kernels on the argument types :class:`CompiledSearch` passes."""
    for queue in ("auto", "heap"):  # the bucket queue (navfn's costs) and the heap
        search = CompiledSearch(np.full((3, 4), 50.0), queue)
        _, trace = search.run((0, 0), [(2, 3)])
        search.walk(trace, (2, 3))


register_warm_up("planner.dijkstra", _warm_up)
