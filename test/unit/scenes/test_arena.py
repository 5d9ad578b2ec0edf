"""Tests of the controlled-scene generator: determinism, ground-truth consistency, scale, options."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from nimblenav.scenes.arena import TURTLEBOT_LENGTH_M, make_arena_scene


@pytest.fixture(scope="module")
def scene():
    return make_arena_scene(640, 384, seed=5)


def test_shapes_and_dtypes(scene) -> None:
    assert scene.image.shape == (384, 640, 3) and scene.image.dtype == np.uint8
    for mask in (scene.free, scene.arena_mask, scene.wall_mask, scene.shadow_mask, scene.marker_mask):
        assert mask.shape == (384, 640) and mask.dtype == np.bool_


def test_seeded_and_seed_sensitive() -> None:
    a, b = make_arena_scene(320, 192, seed=2), make_arena_scene(320, 192, seed=2)
    c = make_arena_scene(320, 192, seed=3)
    assert np.array_equal(a.image, b.image) and np.array_equal(a.free, b.free)
    assert not np.array_equal(a.free, c.free)


def test_ground_truth_consistent(scene) -> None:
    free = scene.free
    assert free.any()
    assert not (free & ~scene.arena_mask).any(), "free space must lie inside the arena"
    assert not (free & scene.wall_mask).any() and not (free & scene.marker_mask).any()
    # Free floor is the bright board: far brighter on average than the walls.
    grey = scene.image.mean(axis=2)
    assert grey[free & ~scene.shadow_mask].mean() > grey[scene.wall_mask].mean() + 80
    # The arena's open floor is one connected region apart from cut-off pockets (perfect maze).
    n, labels = cv2.connectedComponents(free.astype(np.uint8), connectivity=4)
    sizes = np.bincount(labels[free])
    assert sizes.max() > 0.8 * free.sum()


def test_marker_box_has_turtlebot_scale(scene) -> None:
    x, y, w, h = scene.marker_box
    assert scene.marker_mask[y:y + h, x:x + w].all()
    assert max(w, h) * scene.metres_per_pixel == pytest.approx(TURTLEBOT_LENGTH_M, abs=scene.metres_per_pixel)
    assert scene.marker_mask.sum() == w * h


def test_default_scale_fits_map_canvas() -> None:
    s = make_arena_scene(seed=0, clutter=0)
    assert s.image.shape == (768, 1280, 3)
    assert 0.003 < s.metres_per_pixel < 0.01
    cells = np.array(s.image.shape[:2]) * s.metres_per_pixel / 0.05
    assert (cells <= 384).all() and (cells > 20).all()
    side = np.linalg.norm(s.arena_corners[1] - s.arena_corners[0]) * s.metres_per_pixel
    assert side == pytest.approx(s.arena_size_m, rel=1e-6)


def test_options_shadow_and_marker_off() -> None:
    s = make_arena_scene(320, 192, seed=1, shadow=False, marker=False)
    assert s.marker_box is None and not s.marker_mask.any() and not s.shadow_mask.any()
    shaded = make_arena_scene(320, 192, seed=1)
    assert (shaded.shadow_mask & shaded.arena_mask).any(), "the shadow must cross the arena"


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"width": 32}, "at least 64"),
    ({"shadow_strength": 0.0}, "shadow_strength"),
    ({"arena_fraction": 1.5}, "arena_fraction"),
    ({"maze_cells": 0}, "maze_cells"),
])
def test_bad_arguments(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        make_arena_scene(**kwargs)
