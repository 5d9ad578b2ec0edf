"""nimblenav.nav.distance_field: the compiled Dijkstra equals scikit-image's MCP, field for field (issue 18)."""
from __future__ import annotations

import numpy as np
import pytest

from nimblenav.nav import distance_field


def use_numpy_path(monkeypatch: pytest.MonkeyPatch, numpy_path: bool) -> None:
    """MCP, or the compiled kernel (compiled here if ``NIMBLENAV_NUMBA=0``; skipped without numba)."""
    if not numpy_path and not hasattr(distance_field._dijkstra4_kernel, "py_func"):  # not compiled
        numba = pytest.importorskip("numba")
        for name in ("heap_sift_up", "heap_pop", "_neighbour", "_dijkstra4_kernel"):  # callees first
            monkeypatch.setattr(distance_field, name, numba.njit(getattr(distance_field, name)))
    monkeypatch.setattr(distance_field, "enabled", lambda: not numpy_path)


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
