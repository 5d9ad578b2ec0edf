"""Issue 21: the per-frame budget (pixel limit, killable child process) and the working resolution.

No timed assertions: a timeout is provoked with a limit no real generation can meet, and the
working resolution is checked as the factor chosen, not as speed.
"""
from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from nimblenav.mapping.budget import (
    FrameBudget,
    FrameRefusedError,
    GenerationTimeoutError,
    encoded_size,
    run_bounded,
)
from nimblenav.mapping.generator import GeneratorConfig, generate_map, work_reduction
from nimblenav.mapping.scale import FREE, OCCUPIED, MapDoesNotFitError
from nimblenav.scenes.arena import make_arena_scene


@pytest.fixture(scope="module")
def scene():
    return make_arena_scene(1280, 768, seed=2)


def _files(stem: str) -> bytes:
    return open(stem + ".pgm", "rb").read() + open(stem + ".yaml", "rb").read()


def test_encoded_size_reads_png_and_jpeg_headers() -> None:
    image = np.zeros((123, 456, 3), np.uint8)
    for ext in (".png", ".jpg"):
        assert encoded_size(cv2.imencode(ext, image)[1].tobytes()) == (456, 123), ext
    assert encoded_size(b"GIF89a....") is None and encoded_size(b"") is None
    assert encoded_size(b"\xff\xd8\xff\xe0\x00") is None  # truncated JPEG


def test_budget_validates_and_refuses_clearly() -> None:
    with pytest.raises(ValueError, match="max_pixels"):
        FrameBudget(max_pixels=-1)
    with pytest.raises(ValueError, match="timeout_s"):
        FrameBudget(timeout_s=float("nan"))
    FrameBudget(max_pixels=0).check_size(10 ** 6, 10 ** 6)  # 0 = no limit
    with pytest.raises(FrameRefusedError, match=r"9000x6000 \(54000000 px\) is over max_pixels = 50000000"):
        FrameBudget(max_pixels=50_000_000).check_size(9000, 6000)


@pytest.mark.timeout(120)  # a hang guard only
def test_refused_and_timed_out_frames_leave_the_previous_map(scene, tmp_path) -> None:
    stem = os.path.join(str(tmp_path), "arena")
    first = run_bounded(scene.image, GeneratorConfig(), stem, budget=FrameBudget(timeout_s=60))
    assert (first.scaled.grid == generate_map(scene.image, GeneratorConfig()).scaled.grid).all()
    before = _files(stem)
    # A 50 MP frame over the limit is refused before any work (a view: no 150 MB allocated).
    huge = np.broadcast_to(np.uint8(255), (5774, 8660, 3))
    with pytest.raises(FrameRefusedError, match="8660x5774"):
        run_bounded(huge, GeneratorConfig(), stem, budget=FrameBudget(max_pixels=50_000_000))
    # No generation of a 1 MP frame (child start, imports, segmentation) fits in a millisecond.
    with pytest.raises(GenerationTimeoutError, match="timeout = 0.001 s"):
        run_bounded(make_arena_scene(1280, 768, seed=3).image, GeneratorConfig(), stem,
                    budget=FrameBudget(timeout_s=0.001))
    # Errors inside the child come back as themselves.
    with pytest.raises(MapDoesNotFitError):
        run_bounded(scene.image, GeneratorConfig(scale="mpp:0.05"), stem, budget=FrameBudget(timeout_s=60))
    assert _files(stem) == before


def test_work_reduction_follows_the_cell_size() -> None:
    assert work_reduction(0.0049, 0.05) == 1        # the paper's frames: ~10 px per cell
    assert work_reduction(0.001, 0.05) == 5         # 1 mm/px: 50 px per cell -> 10
    assert work_reduction(0.00065, 0.05) == 7       # a 50 MP arena frame
    assert work_reduction(0.001, 0.05, 0) == 1      # off
    assert work_reduction(0.001, 0.10) == 10        # coarser map, coarser work


def test_oversized_map_is_refused_before_segmenting() -> None:
    calls = []
    image = np.zeros((600, 900, 3), np.uint8)
    with pytest.raises(MapDoesNotFitError, match="900x600 cells"):
        generate_map(image, GeneratorConfig(scale="mpp:0.05"), segmenter=lambda im: calls.append(1))
    assert not calls


@pytest.mark.timeout(120)
@pytest.mark.parametrize("value", [0, 255])
def test_uniform_50_mp_frame_is_segmented_at_the_working_resolution(value: int) -> None:
    # All black / all white at 1 mm/px: 8.7 m x 5.8 m, reduced 5x before segmentation.
    image = np.full((5774, 8660), value, np.uint8)
    seen = []
    result = generate_map(image, GeneratorConfig(scale="mpp:0.001"),
                          segmenter=lambda im: (seen.append(im.shape), np.ones(im.shape[:2], bool))[1])
    assert result.work_scale == 5 and seen == [(1154, 1732, 3)]
    assert result.mask.shape == (1154, 1732)
    assert result.scaled.m_per_px == 0.001 and result.scaled.size_cells == (384, 384)
    # The image-to-map transform stays in the frame's own pixels: its centre is the map centre.
    col, row = result.scaled.image_to_canvas @ np.array([4330.0, 2887.0, 1.0])
    assert abs(col - 192) < 1 and abs(row - 192) < 1
    controlled = generate_map(image, GeneratorConfig(scale="mpp:0.001", fast=True))
    assert controlled.work_scale == 5 and not (controlled.scaled.grid == FREE).any()


@pytest.mark.timeout(300)
def test_arena_at_4_times_the_pixels_keeps_its_map(scene) -> None:
    # A 2560x1536 arena (20 px per cell) is segmented at 1/2: thin walls stay, IoU stays.
    big = make_arena_scene(2560, 1536, seed=2)
    truth = generate_map(big.image, GeneratorConfig(work_px_per_cell=0), segmenter=lambda im: big.free).scaled.grid
    for fast in (False, True):
        result = generate_map(big.image, GeneratorConfig(fast=fast))
        assert result.work_scale == 2
        got = result.scaled.grid
        iou = np.count_nonzero((got == FREE) & (truth == FREE)) / np.count_nonzero((got == FREE) | (truth == FREE))
        walls_kept = np.count_nonzero((got == OCCUPIED) & (truth == OCCUPIED)) / np.count_nonzero(truth == OCCUPIED)
        assert iou >= 0.97 and walls_kept >= 0.98, (fast, iou, walls_kept)
        # The robot's own rectangle is cleared at the working resolution too.
        roi = result.scale.roi
        row, col = result.scaled.map_to_cell(*result.scaled.image_to_map(roi.x + roi.width / 2, roi.y + roi.height / 2))
        assert got[row, col] == FREE
