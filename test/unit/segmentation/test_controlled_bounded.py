"""Issue 21: the controlled pipeline's work is bounded whatever the content.

No timings (speed is bench/map_generation.py's): the bound is shown structurally. The ROI
functions label regions in a fixed number of linear passes and trace one contour at most, so a
frame of noise with millions of specks costs what any frame of its size costs.
"""
from __future__ import annotations

from typing import Dict

import numpy as np
import pytest

from nimblenav.scenes.arena import make_arena_scene
from nimblenav.segmentation import controlled
from nimblenav.segmentation.controlled import ControlledParams, agreement, refined_roi, run_pipeline

W, H = 640, 384


def _frames() -> Dict[str, np.ndarray]:
    rng = np.random.default_rng(21)
    scene = make_arena_scene(W, H, seed=0).image
    pepper = scene.copy()
    spots = rng.random((H, W)) < 0.1
    pepper[spots] = np.where(rng.random((int(spots.sum()), 1)) < 0.5, 0, 255).astype(np.uint8)
    yy, xx = np.mgrid[0:H, 0:W]
    checker = np.where(((yy + xx) % 2)[..., None] == 0, 0, 255).astype(np.uint8).repeat(3, axis=2)
    return {"noise": rng.integers(0, 256, (H, W, 3), dtype=np.uint8),
            "checkerboard": checker,
            "salt_and_pepper": pepper,
            "black": np.zeros((H, W, 3), np.uint8),
            "white": np.full((H, W, 3), 255, np.uint8)}


FRAMES = _frames()


@pytest.fixture
def counted(monkeypatch):
    """Counts of labelling passes, contour traces and traced contours during one run."""
    counts = {"labels": 0, "traces": 0, "contours": 0}
    label, trace = controlled._label, controlled._trace

    def counting_label(mask, connectivity):
        counts["labels"] += 1
        return label(mask, connectivity)

    def counting_trace(mask):
        counts["traces"] += 1
        out = trace(mask)
        counts["contours"] += len(out)
        return out

    monkeypatch.setattr(controlled, "_label", counting_label)
    monkeypatch.setattr(controlled, "_trace", counting_trace)
    return counts


@pytest.mark.timeout(120)  # a hang guard only
@pytest.mark.parametrize("name", sorted(FRAMES))
@pytest.mark.parametrize("fast", [False, True])
def test_pathological_frames_do_a_fixed_amount_of_region_work(name: str, fast: bool, counted) -> None:
    result = run_pipeline(FRAMES[name], fast=fast)
    assert result.free.shape == (H, W)
    # refined_roi: at most 4 labellings and one trace (of the chosen region); paper_roi
    # (faithful only): 2 labellings. A contour per speck would be tens of thousands here.
    assert counted["labels"] <= (4 if fast else 6)
    assert counted["traces"] <= 1 and counted["contours"] <= 1


def test_noise_has_many_specks_but_one_contour_is_traced(counted) -> None:
    obstacles = (np.random.default_rng(0).random((H, W)) < 0.5).astype(np.uint8)
    roi, small = refined_roi(obstacles, ControlledParams())
    assert roi.shape == small.shape == (H, W)
    assert counted["contours"] <= 1


@pytest.mark.parametrize("mode", ["largest", "point"])
def test_roi_of_a_walled_square_with_islands_and_small_holes(mode: str) -> None:
    obstacles = np.zeros((200, 200), np.uint8)
    obstacles[20:180, 20:180] = 1
    obstacles[25:175, 25:175] = 0          # the arena: a wall 5 px thick
    obstacles[60:70, 60:70] = 1            # an island (obstacle block) inside
    obstacles[100:130, 100:130] = 1
    obstacles[110:115, 110:115] = 0        # a small hole inside a block: filled
    obstacles[2:8, 2:8] = 1                # clutter outside the arena
    params = ControlledParams(roi_mode=mode, roi_point=(50, 50), fill_holes_px=100)
    roi, small = refined_roi(obstacles, params)
    assert small[112, 112] and small.sum() == 25
    # The arena's hull, one pixel onto its wall (as a hole contour runs on the wall), islands in.
    assert roi[24, 100] and not roi[22, 100] and roi[100, 50] and roi[65, 65]
    assert not roi[10, 10] and not roi[190, 100]
    assert not roi[5, 5]


def test_uniform_frames_map_to_nothing_free_or_everything_consistently() -> None:
    for name in ("black", "white"):
        free = run_pipeline(FRAMES[name]).free
        # No walls anywhere: nothing is enclosed, so no arena and no free floor.
        assert not free.any(), name


def test_faithful_and_fast_still_agree_on_arenas() -> None:
    scene = make_arena_scene(1280, 768, seed=1)
    slow, quick = run_pipeline(scene.image).free, run_pipeline(scene.image, fast=True).free
    assert agreement(slow, scene.free)[1] >= 0.99
    assert agreement(quick, slow)[1] >= 0.99
