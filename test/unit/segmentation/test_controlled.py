"""Tests of the controlled pipeline: σ rules, stages, map quality with a shadow, fast-mode agreement,
and bad input."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from nimblenav.scenes.arena import make_arena_scene
from nimblenav.segmentation.controlled import (
    ControlledParams,
    agreement,
    as_bgr,
    free_space,
    gaussian_sigma,
    run_pipeline,
)

SEEDS = (0, 1, 2, 3)


@pytest.fixture(scope="module")
def scenes():
    """Full-size 1280x768 frames, the benchmark's size, each with the hard shadow across the arena."""
    out = [make_arena_scene(1280, 768, seed=s) for s in SEEDS]
    assert all((s.shadow_mask & s.arena_mask).sum() > 0.1 * s.arena_mask.sum() for s in out)
    return out


@pytest.fixture(scope="module")
def faithful(scenes):
    return [run_pipeline(s.image) for s in scenes]


def test_sigma_rules() -> None:
    assert gaussian_sigma(55, "opencv") == pytest.approx(8.6)
    assert gaussian_sigma(55, "paper") == pytest.approx(7.8)
    # OpenCV's own kernel for sigma=0 is the one of the 'opencv' rule.
    assert np.allclose(cv2.getGaussianKernel(55, 0), cv2.getGaussianKernel(55, gaussian_sigma(55)), atol=1e-6)
    assert ControlledParams().sigmas() == pytest.approx((8.6, 8.6))
    assert ControlledParams(sigma_rule="paper").sigmas() == pytest.approx((7.8, 7.8))
    assert ControlledParams(sigma=3.0).sigmas() == (3.0, 3.0)
    with pytest.raises(ValueError, match="sigma_rule"):
        gaussian_sigma(55, "matlab")


def test_stage_shapes_and_dtypes(scenes, faithful) -> None:
    r = faithful[0]
    h, w = scenes[0].image.shape[:2]
    for name in ("image", "dilated", "background", "difference", "first_step"):
        arr = getattr(r, name)
        assert arr.shape == (h, w, 3) and arr.dtype == np.uint8, name
    assert r.otsu_input.shape == (h, w) and r.otsu_input.dtype == np.uint8
    assert set(np.unique(r.otsu)) <= {0, 255}
    for name in ("otsu_roi", "obstacles", "roi", "free"):
        arr = getattr(r, name)
        assert arr.shape == (h, w) and arr.dtype == np.bool_, name
    assert 0 < r.otsu_threshold < 255
    # Dilation never darkens; the blurred difference is what Otsu splits.
    assert (r.dilated >= r.image).all()
    assert (r.otsu_input[r.otsu > 0] > r.otsu_threshold).all()


def test_stages_match_plain_opencv(scenes, faithful) -> None:
    img, r = scenes[0].image, faithful[0]
    bg = cv2.GaussianBlur(cv2.dilate(img, np.ones((5, 5), np.uint8)), (55, 55), 0)
    assert np.array_equal(r.background, bg)
    assert np.array_equal(r.first_step, cv2.GaussianBlur(cv2.absdiff(img, bg), (55, 55), 0))


def test_paper_sigma_changes_the_blur(scenes) -> None:
    a = run_pipeline(scenes[0].image, ControlledParams(sigma_rule="paper", map_rule="paper"))
    b = run_pipeline(scenes[0].image, ControlledParams(map_rule="paper"))
    assert not np.array_equal(a.background, b.background)


def test_faithful_map_iou_with_shadow(scenes, faithful) -> None:
    ious = [agreement(r.free, s.free)[1] for r, s in zip(faithful, scenes)]
    assert min(ious) >= 0.90, ious


def test_paper_rule_is_worse_and_roi_is_the_arena(scenes) -> None:
    # The literal reading (free = ROI and below Otsu) loses the blur-widened walls and the shadow's
    # edges: clearly below the refined rule, but its ROI does find the arena.
    s = scenes[1]
    r = run_pipeline(s.image, ControlledParams(map_rule="paper"))
    refined = agreement(run_pipeline(s.image).free, s.free)[1]
    paper = agreement(r.free, s.free)[1]
    assert 0.5 < paper < refined - 0.05
    assert (r.otsu_roi & s.arena_mask).sum() > 0.95 * s.arena_mask.sum()


def test_fast_mode_agrees_with_faithful(scenes, faithful) -> None:
    for s, r in zip(scenes, faithful):
        fast = run_pipeline(s.image, fast=True)
        agree, iou = agreement(fast.free, r.free)
        assert agree >= 0.99 and iou >= 0.98, (s.seed, agree, iou)
        assert fast.free.dtype == np.bool_ and fast.free.shape == r.free.shape


def test_fast_paper_rule_agrees(scenes) -> None:
    p = ControlledParams(map_rule="paper")
    s = scenes[0]
    slow, fast = run_pipeline(s.image, p), run_pipeline(s.image, p, fast=True)
    assert abs(slow.otsu_threshold - fast.otsu_threshold) <= 3
    assert agreement(fast.free, slow.free)[0] >= 0.98


def test_roi_point_and_none(scenes, faithful) -> None:
    s = scenes[2]
    ys, xs = np.nonzero(s.free)
    point = (int(xs[len(xs) // 2]), int(ys[len(ys) // 2]))
    by_point = free_space(s.image, ControlledParams(roi_mode="point", roi_point=point))
    assert agreement(by_point, faithful[2].free)[1] > 0.97
    outside = free_space(s.image, ControlledParams(roi_mode="point", roi_point=(1, 1)))
    assert not (outside & s.arena_mask).any()
    everything = free_space(s.image, ControlledParams(roi_mode="none"))
    assert everything.sum() > faithful[2].free.sum() + 0.1 * everything.size


def test_free_space_accepts_paths_and_no_shadow(tmp_path) -> None:
    s = make_arena_scene(640, 384, seed=7, shadow=False)
    path = tmp_path / "frame.png"
    cv2.imwrite(str(path), s.image)
    mask = free_space(str(path))
    assert mask.shape == (384, 640) and agreement(mask, s.free)[1] >= 0.9


@pytest.mark.parametrize(("image", "expected"), [
    (np.full((60, 70), 100, np.uint8), (60, 70, 3)),
    (np.full((60, 70, 1), 100, np.uint8), (60, 70, 3)),
    (np.full((60, 70, 4), 100, np.uint8), (60, 70, 3)),
    (np.full((60, 70, 3), 65535, np.uint16), (60, 70, 3)),
])
def test_documented_conversions(image, expected) -> None:
    out = as_bgr(image)
    assert out.shape == expected and out.dtype == np.uint8
    assert int(out.max()) == (255 if image.dtype == np.uint16 else 100)
    assert run_pipeline(image).free.shape == expected[:2]


@pytest.mark.parametrize(("image", "error", "match"), [
    (np.zeros((0, 0, 3), np.uint8), ValueError, "empty"),
    (np.zeros((40, 40, 3), np.uint8), ValueError, "smaller than the 55x55 kernel"),
    (np.zeros((60, 60, 2), np.uint8), ValueError, "expected an"),
    (np.zeros((60, 60, 3), np.float32), TypeError, "uint8 or uint16"),
    ("/nonexistent/frame.png", FileNotFoundError, "not found"),
])
def test_bad_input(image, error, match) -> None:
    with pytest.raises(error, match=match):
        free_space(image)


def test_not_an_image_file(tmp_path) -> None:
    path = tmp_path / "notes.png"
    path.write_text("this is not a picture")
    with pytest.raises(ValueError, match="not an image"):
        free_space(path)
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    with pytest.raises(ValueError, match="not an image"):
        free_space(empty)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"blur_ksize": 54}, "odd"),
    ({"roi_mode": "point"}, "roi_point"),
    ({"roi_mode": "biggest"}, "roi_mode"),
    ({"map_rule": "magic"}, "map_rule"),
    ({"relative_threshold": 1.0}, "relative_threshold"),
    ({"fast_scale": 0}, "fast_scale"),
])
def test_bad_params(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        ControlledParams(**kwargs)
    with pytest.raises(TypeError, match="ControlledParams"):
        run_pipeline(np.zeros((60, 60, 3), np.uint8), params={"blur_ksize": 5})


def test_cli_writes_every_figure(tmp_path) -> None:
    from nimblenav.segmentation.controlled_cli import main

    s = make_arena_scene(640, 384, seed=4)
    frame = tmp_path / "frame.png"
    cv2.imwrite(str(frame), s.image)
    out = tmp_path / "figs"
    assert main([str(frame), "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["01_input.png", "02_dilation_gaussian.png", "03_abs_difference.png", "04_first_step.png",
                     "05_histogram.png", "06_otsu.png", "07_contour_roi.png", "08_binary_map.png",
                     "summary.json"]
    binary = cv2.imread(str(out / "08_binary_map.png"), cv2.IMREAD_GRAYSCALE)
    assert agreement(binary > 0, s.free)[1] >= 0.9
    assert main([str(tmp_path / "missing.png"), "--out", str(out)]) == 2
