"""nimblenav.nav.distance_field: the compiled bucket queue and heap equal scikit-image's MCP, field for
field (issue 18)."""
from __future__ import annotations

from typing import Any, Callable, Dict, List, Sequence

import numpy as np
import pytest

from nimblenav.nav import distance_field

# the compiled kernels, callees first: a kernel is compiled against the kernels it calls
KERNELS = ("heap_sift_up", "heap_pop", "_neighbour", "_dijkstra4_kernel",
           "_framed_weights", "_queue_if_cheaper", "_dial4_search", "_dial4_kernel")


_njitted: Dict[str, Any] = {}  # with NIMBLENAV_NUMBA=0: compiled once for all the tests, not per test


def use_numpy_path(monkeypatch: pytest.MonkeyPatch, numpy_path: bool) -> None:
    """MCP, or the compiled kernels (compiled here if ``NIMBLENAV_NUMBA=0``; skipped without numba)."""
    if not numpy_path and not hasattr(distance_field._dijkstra4_kernel, "py_func"):  # not compiled
        numba = pytest.importorskip("numba")
        for name in KERNELS:
            if name not in _njitted:
                _njitted[name] = numba.njit(getattr(distance_field, name))
            monkeypatch.setattr(distance_field, name, _njitted[name])
    monkeypatch.setattr(distance_field, "enabled", lambda: not numpy_path)


def spy(monkeypatch: pytest.MonkeyPatch, name: str) -> List[Any]:
    """What each call of ``distance_field.<name>`` returns, recorded as ``distance_fields`` calls it."""
    kernel: Callable[..., Any] = getattr(distance_field, name)
    results: List[Any] = []

    def recorded(*args: Any) -> Any:
        results.append(kernel(*args))
        return results[-1]

    monkeypatch.setattr(distance_field, name, recorded)
    return results


def fields_by_each_path(monkeypatch: pytest.MonkeyPatch, weights: np.ndarray,
                        sets: Sequence[np.ndarray]) -> List[List[np.ndarray]]:
    """The fields of ``sets`` by the bucket queue, the heap and MCP, in that order (the bucket queue
    checked to have run)."""
    use_numpy_path(monkeypatch, False)
    with monkeypatch.context() as m:
        taken = spy(m, "_dial4_kernel")
        buckets = distance_field.distance_fields(weights, *sets)
        assert taken == [True]
    with monkeypatch.context() as m:
        m.setattr(distance_field, "_bucket_fields", lambda weights, sets: None)
        heap = distance_field.distance_fields(weights, *sets)
    use_numpy_path(monkeypatch, True)
    return [buckets, heap, distance_field.distance_fields(weights, *sets)]


def assert_same_bits(got: List[np.ndarray], want: List[np.ndarray]) -> None:
    """Field for field the same float64 bits (``-0.0`` is not ``0.0`` here), shape included."""
    assert len(got) == len(want)
    for a, b in zip(got, want):
        assert a.dtype == b.dtype == np.float64 and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("integer", [True, False])
def test_compiled_fields_equal_mcp(integer: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """Exactly equal: the controller's weights (1, 4, inf) and arbitrary positive floats, where the
    two searches add the same path sums seed first; walls leave unreachable pockets (inf)."""
    rng = np.random.default_rng(0 if integer else 1)
    for _ in range(30):
        h, w = (int(v) for v in rng.integers(1, 70, 2))
        weights = rng.choice([1.0, 4.0, np.inf], size=(h, w), p=[0.6, 0.2, 0.2])
        if not integer:
            weights = np.where(np.isinf(weights), np.inf, rng.uniform(0.1, 3.0, (h, w)))
        path = np.column_stack((rng.integers(0, h, 6), rng.integers(0, w, 6)))
        sets = (path, path[-1:], np.zeros((0, 2), np.int64))
        use_numpy_path(monkeypatch, True)
        want = distance_field.distance_fields(weights, *sets)
        use_numpy_path(monkeypatch, False)
        got = distance_field.distance_fields(weights, *sets)
        for a, b in zip(got, want):
            assert a.shape == (h, w) and np.array_equal(a, b)
        assert np.isinf(got[2]).all()


def test_a_blocked_seed_is_no_seed() -> None:
    """Seeds on blocked cells are dropped; the zero is the cheapest remaining seed's weight."""
    weights = np.array([[1.0, 4.0, np.inf], [1.0, 1.0, 1.0]])
    got = distance_field.distance_fields(weights, np.array([[0, 1], [0, 2]]))[0]
    assert got.tolist() == [[1.0, 0.0, np.inf], [2.0, 1.0, 2.0]]
    assert np.isinf(distance_field.distance_fields(weights, np.array([[0, 2]]))[0]).all()


@pytest.mark.parametrize("values", [(1.0, 4.0, np.inf), (1.0, 2.0, 3.0, 7.0, 16.0, np.inf)],
                         ids=["controller", "small-integers"])
def test_compiled_buckets_equal_the_heap_and_mcp(values: Sequence[float], monkeypatch: pytest.MonkeyPatch) -> None:
    """Bit for bit, on grids from one row or column to 70 x 70, with repeated seeds and seeds on
    blocked cells among them, several sets in one call, and all-blocked grids."""
    rng = np.random.default_rng(2)
    shapes = [(1, 1), (1, 37), (41, 1), (2, 2)] + [tuple(int(v) for v in rng.integers(1, 70, 2)) for _ in range(26)]
    for k, (h, w) in enumerate(shapes):
        weights = rng.choice(values, size=(h, w))
        if k % 10 == 9:
            weights[:] = np.inf
        seeds = np.column_stack((rng.integers(0, h, 8), rng.integers(0, w, 8)))
        sets = (seeds, np.repeat(seeds[:1], 3, axis=0), seeds[-1:], np.zeros((0, 2), np.int64))
        buckets, heap, mcp = fields_by_each_path(monkeypatch, weights, sets)
        assert_same_bits(buckets, heap)
        assert_same_bits(buckets, mcp)
        if np.isinf(weights).all():
            assert all(np.isinf(f).all() for f in buckets)


def test_compiled_buckets_treat_nan_as_blocked_as_the_heap_does(monkeypatch: pytest.MonkeyPatch) -> None:
    """NaN weights block and a NaN seed is dropped, in the bucket queue as in the heap."""
    weights = np.array([[1.0, np.nan, 1.0], [4.0, 1.0, np.nan], [1.0, np.inf, 1.0]])
    sets = (np.array([[0, 1], [0, 0]]), np.array([[1, 2]]))
    buckets, heap, _ = fields_by_each_path(monkeypatch, weights, sets)
    assert_same_bits(buckets, heap)
    inf = np.inf
    assert buckets[0].tolist() == [[0.0, inf, inf], [4.0, 5.0, inf], [5.0, inf, inf]]
    assert np.isinf(buckets[1]).all()


@pytest.mark.parametrize("other", [2.5, 17.0, 0.0, -1.0], ids=["fraction", "above-16", "zero", "negative"])
def test_compiled_other_weights_take_the_heap(other: float, monkeypatch: pytest.MonkeyPatch) -> None:
    """A weight that is not an integer from 1 to 16 sends the whole call to the heap (zero and
    negative weights as MCP takes them: zero passable, negative blocked), which still equals MCP."""
    rng = np.random.default_rng(3)
    weights = rng.choice([1.0, 4.0, np.inf], size=(30, 40))
    weights[rng.integers(0, 30, 40), rng.integers(0, 40, 40)] = other
    sets = (np.array([[3, 4], [20, 30]]), np.array([[29, 0]]))
    use_numpy_path(monkeypatch, True)
    want = distance_field.distance_fields(weights, *sets)
    use_numpy_path(monkeypatch, False)
    buckets, heap = spy(monkeypatch, "_dial4_kernel"), spy(monkeypatch, "_dijkstra4_kernel")
    got = distance_field.distance_fields(weights, *sets)
    assert buckets == [False] and len(heap) == 2
    assert_same_bits(got, want)


def test_compiled_a_seed_off_the_grid_is_answered_as_before(monkeypatch: pytest.MonkeyPatch) -> None:
    """Off-grid seeds leave the bucket queue to the heap path, whose numpy indexing raises."""
    use_numpy_path(monkeypatch, False)
    with pytest.raises(IndexError):
        distance_field.distance_fields(np.ones((3, 3)), np.array([[1, 1]]), np.array([[3, 0]]))


def test_the_bucket_kernel_registers_its_warm_up() -> None:
    from nimblenav import compiled

    names = [name for name, _ in compiled._warmers]
    assert "distance_field.dial4" in names and "distance_field.dijkstra4" in names
    distance_field._warm_up_buckets()  # compiles, loads from the cache, or (numba off) runs MCP
