"""The map generator pipeline: segmentation -> scale -> map files."""
from __future__ import annotations

import os
from contextlib import ExitStack as DoesNotRaise

import cv2
import numpy as np
import pytest

from nimblenav.mapping import generator as gen
from nimblenav.mapping import map_files as mf
from nimblenav.mapping.generator import GeneratorConfig, generate_map
from nimblenav.mapping.map_files import read_map
from nimblenav.mapping.scale import FREE, OCCUPIED, MapDoesNotFitError, scale_mask
from nimblenav.scenes.arena import make_arena_scene


@pytest.fixture(scope="module")
def scene():
    return make_arena_scene(640, 384, seed=4)


def _truth(scene):
    return lambda image: scene.free


def test_files_round_trip_and_scale_from_the_robot(scene, tmp_path) -> None:
    stem = str(tmp_path / "maps" / "arena")
    result = generate_map(scene.image, GeneratorConfig(scale="auto"), stem, segmenter=_truth(scene))
    assert result.yaml_path == stem + ".yaml" and result.image_path == stem + ".pgm"
    assert result.scale.roi is not None
    assert (result.scale.roi.x, result.scale.roi.y, result.scale.roi.width, result.scale.roi.height) == scene.marker_box
    back = read_map(result.yaml_path)
    np.testing.assert_array_equal(back.data, result.scaled.grid)
    assert back.resolution == pytest.approx(0.05)
    assert back.origin == pytest.approx((-9.6, -9.6, 0.0))
    assert back.data.shape == (384, 384)
    # The same grid as scaling the ground truth directly at the scene's true scale (to 1 px of ROI).
    direct = scale_mask(np.where(scene.marker_mask, True, scene.free), result.scale.m_per_px)
    np.testing.assert_array_equal(result.scaled.grid, direct.grid)
    assert "384x384 cells" in result.summary()


@pytest.mark.parametrize(("clear_robot", "expected"), [(True, FREE), (False, OCCUPIED)])
def test_robot_cell_is_cleared_when_asked(scene, clear_robot: bool, expected: int) -> None:
    result = generate_map(scene.image, GeneratorConfig(clear_robot=clear_robot), segmenter=_truth(scene))
    x, y, w, h = scene.marker_box
    row, col = result.scaled.map_to_cell(*result.scaled.image_to_map(x + w / 2.0, y + h / 2.0))
    assert result.scaled.grid[row, col] == expected


def test_controlled_method_matches_ground_truth_map(scene) -> None:
    result = generate_map(scene.image, GeneratorConfig(method="controlled"))
    truth = generate_map(scene.image, GeneratorConfig(), segmenter=_truth(scene)).scaled.grid
    got = result.scaled.grid
    iou = np.count_nonzero((got == FREE) & (truth == FREE)) / np.count_nonzero((got == FREE) | (truth == FREE))
    assert iou > 0.9


def test_mask_method_reads_a_binary_picture(tmp_path) -> None:
    picture = np.zeros((100, 200), np.uint8)
    picture[20:80, 20:180] = 255
    result = generate_map(picture, GeneratorConfig(method="mask", scale="mpp:0.01"), str(tmp_path / "m"))
    assert int((result.scaled.grid == FREE).sum()) == 32 * 12
    np.testing.assert_array_equal(read_map(result.yaml_path).data, result.scaled.grid)


def _read(stem: str):
    with open(stem + ".pgm", "rb") as pgm, open(stem + ".yaml", "rb") as yml:
        return pgm.read(), yml.read()


def test_failed_run_leaves_previous_map_intact(tmp_path) -> None:
    stem = str(tmp_path / "arena")
    picture = np.full((100, 100), 255, np.uint8)
    generate_map(picture, GeneratorConfig(method="mask", scale="mpp:0.01"), stem)
    before = _read(stem)
    with pytest.raises(MapDoesNotFitError):
        generate_map(picture, GeneratorConfig(method="mask", scale="mpp:1.0"), stem)
    assert _read(stem) == before
    assert sorted(os.listdir(tmp_path)) == ["arena.pgm", "arena.yaml"]  # no temp files left


def test_debug_images(scene, tmp_path) -> None:
    result = generate_map(scene.image, GeneratorConfig(), str(tmp_path / "a"), segmenter=_truth(scene),
                          debug_dir=str(tmp_path / "debug"))
    names = sorted(os.path.basename(p) for p in result.debug_paths)
    assert names == ["a_map.png", "a_mask.png", "a_overlay.png"]
    mask = cv2.imread(str(tmp_path / "debug" / "a_mask.png"), cv2.IMREAD_GRAYSCALE)
    np.testing.assert_array_equal(mask > 127, result.mask)
    overlay = cv2.imread(str(tmp_path / "debug" / "a_overlay.png"))
    x, y, _w, _h = scene.marker_box
    assert tuple(overlay[y, x]) == (0, 0, 255)  # the robot's box drawn in red


@pytest.mark.parametrize(
    ("segmenter", "exception"),
    [
        (lambda image: np.ones(image.shape[:2], bool), DoesNotRaise()),
        (lambda image: np.ones((5, 5), bool), pytest.raises(ValueError, match="returned a")),
        (lambda image: np.ones(image.shape[:2], np.float32), pytest.raises(TypeError, match="bool")),
    ],
)
def test_segmenter_output_is_checked(segmenter, exception) -> None:
    with exception:
        generate_map(np.zeros((50, 50, 3), np.uint8), GeneratorConfig(scale="mpp:0.01"), segmenter=segmenter)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"method": "sam"}, "method must be"),
        ({"scale": "metres:2"}, "bad scale"),
        ({"fit": "squash"}, "fit must be"),
        ({"image_format": "jpg"}, "image_format"),
        ({"origin": "top"}, "origin"),
    ],
)
def test_config_is_validated(kwargs, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        GeneratorConfig(**kwargs)


def test_unet_without_checkpoint_uses_the_shipped_one() -> None:
    from nimblenav.segmentation.unet import SHIPPED_CHECKPOINT

    assert GeneratorConfig(method="unet").checkpoint == SHIPPED_CHECKPOINT


def test_unet_checkpoint_must_exist(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match="checkpoint"):
        gen.make_segmenter("unet", str(tmp_path / "missing.pt"))


def test_bad_images() -> None:
    with pytest.raises(ValueError, match="uint8"):
        generate_map(np.zeros((10, 10, 3), np.float32), GeneratorConfig(scale="mpp:0.01"))
    with pytest.raises(ValueError, match="BGR"):
        generate_map(np.zeros((10, 10, 4), np.uint8), GeneratorConfig(scale="mpp:0.01"))
    with pytest.raises(FileNotFoundError):
        gen.load_image("/nonexistent/overhead.png")


# ---------------------------------------------------------------------------------------------
# The controlled pipeline's choices (issue 17): selectable, validated once, recorded in the YAML
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"map_rule": "otsu"}, r"map_rule must be one of \('refined', 'paper'\), got 'otsu'"),
        ({"sigma_rule": "matlab"}, r"sigma_rule must be one of \('opencv', 'paper'\), got 'matlab'"),
        ({"roi_mode": "middle"}, "roi_mode must be one of"),
        ({"relative_threshold": 1.5}, r"relative_threshold must be in \(0, 1\)"),
        ({"relative_threshold": "a lot"}, "relative_threshold must be a number"),
        ({"blur_ksize": 54}, "blur_ksize must be a positive odd integer"),
        ({"dilate_ksize": True}, "dilate_ksize must be an integer"),
        ({"fill_holes_px": -1}, "fill_holes_px must be >= 0"),
        ({"roi_point": "12"}, "roi_point must be two integer pixel coordinates"),
        ({"roi_hull": "maybe"}, "roi_hull must be true or false"),
        ({"fast_scale": 2}, "unknown controlled option 'fast_scale'; the options are map_rule, sigma_rule"),
    ],
)
def test_bad_controlled_options_name_the_problem(options, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gen.controlled_params(options)
    if "fast_scale" not in options:  # the same check through the config's mapping form
        with pytest.raises(ValueError, match=match):
            GeneratorConfig(controlled=options)


def test_controlled_options_convert_strings_and_keep_defaults() -> None:
    # Strings are what a launch arg or a ROS param given as text arrive as.
    p = gen.controlled_params({"map_rule": "paper", "sigma_rule": "paper", "roi_point": "40, 30",
                               "roi_hull": "false", "blur_ksize": "31", "fill_holes_px": 0, "sigma": None})
    assert (p.map_rule, p.sigma_rule, p.roi_point, p.roi_hull, p.blur_ksize, p.fill_holes_px) == \
        ("paper", "paper", (40, 30), False, 31, 0)
    assert p.roi_mode == "point"  # a point given means the contour containing it
    assert p.sigma is None and p.second_blur_ksize == 55  # untouched fields keep their defaults
    assert gen.controlled_params({}) == gen.ControlledParams() == GeneratorConfig().controlled
    assert GeneratorConfig(controlled={"map_rule": "paper"}).controlled.map_rule == "paper"


def test_controlled_options_are_refused_for_other_methods() -> None:
    with pytest.raises(ValueError, match=r"controlled options \(map_rule\) apply to method 'controlled' only"):
        GeneratorConfig(method="mask", controlled=gen.controlled_params({"map_rule": "paper"}))
    GeneratorConfig(method="mask", controlled=gen.controlled_params({"map_rule": "refined"}))  # the default


@pytest.fixture(scope="module")
def shadowed():
    """A full-size frame (~10 px per cell: no work reduction) with the hard shadow across it."""
    return make_arena_scene(1280, 768, seed=1)


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.count_nonzero(a & b) / np.count_nonzero(a | b))


def test_paper_and_refined_rules_make_different_maps_both_recorded(shadowed, tmp_path) -> None:
    x, y, w, h = shadowed.marker_box
    truth = generate_map(shadowed.image, GeneratorConfig(scale=f"roi:{x},{y},{w},{h}"),
                         segmenter=_truth(shadowed)).scaled.grid == FREE
    maps, ious = {}, {}
    for rule in ("refined", "paper"):
        config = GeneratorConfig(scale=f"roi:{x},{y},{w},{h}", controlled=gen.controlled_params({"map_rule": rule}))
        result = generate_map(shadowed.image, config, str(tmp_path / rule))
        assert result.work_scale == 1  # the mask is the frame's own pixels
        ious[rule] = _iou(result.mask, shadowed.free)
        maps[rule] = read_map(result.yaml_path)  # still loads with the nimblenav: record in it
        np.testing.assert_array_equal(maps[rule].data, result.scaled.grid)
        record = mf.read_provenance(result.yaml_path)
        assert (record["method"], record["map_rule"], record["sigma_rule"]) == ("controlled", rule, "opencv")
        assert record["sigma"] == pytest.approx([8.6, 8.6]) and record["scale"].startswith("roi 36x28px")
        assert record == result.provenance
    # Measured here: refined 0.997, paper 0.81 (blur-widened walls, the shadow's edges as walls).
    assert ious["refined"] >= 0.95, ious
    assert 0.7 <= ious["paper"] <= ious["refined"] - 0.1, ious
    free = {rule: m.data == FREE for rule, m in maps.items()}
    assert _iou(free["refined"], truth) >= 0.95 and _iou(free["paper"], truth) < _iou(free["refined"], truth) - 0.1
    assert np.count_nonzero(free["paper"] != free["refined"]) > 0.1 * np.count_nonzero(truth)
    assert "relative_threshold" in mf.read_provenance(str(tmp_path / "refined.yaml"))
    assert "relative_threshold" not in mf.read_provenance(str(tmp_path / "paper.yaml"))  # not the paper's


def test_paper_sigma_rule_reaches_the_pipeline(scene) -> None:
    config = GeneratorConfig(scale="mpp:0.0075", controlled=gen.controlled_params({"sigma_rule": "paper"}))
    result = generate_map(scene.image, config)
    assert result.provenance["sigma"] == pytest.approx([7.8, 7.8])
    from nimblenav.segmentation.controlled import ControlledParams, free_space

    np.testing.assert_array_equal(result.mask, free_space(scene.image, ControlledParams(sigma_rule="paper")))


def test_roi_point_is_in_frame_pixels_when_the_frame_is_reduced(shadowed, monkeypatch) -> None:
    seen = []
    real = gen.make_segmenter

    def spy(method, checkpoint=None, fast=False, params=None):
        seen.append(params)
        return real(method, checkpoint, fast, params)

    monkeypatch.setattr(gen, "make_segmenter", spy)
    x, y, w, h = shadowed.marker_box
    config = GeneratorConfig(scale=f"roi:{x},{y},{w},{h}", work_px_per_cell=4,
                             controlled=gen.controlled_params({"roi_point": (x + w // 2, y + h // 2)}))
    result = generate_map(shadowed.image, config)
    assert result.work_scale == 2
    assert seen[-1].roi_point == ((x + w // 2) // 2, (y + h // 2) // 2)
    assert result.provenance["roi_point"] == [x + w // 2, y + h // 2]  # recorded as the user gave it


def test_injected_segmenter_records_no_controlled_choices(scene) -> None:
    result = generate_map(scene.image, GeneratorConfig(scale="mpp:0.0075"), segmenter=_truth(scene))
    assert result.provenance["method"] == "injected" and "map_rule" not in result.provenance


def test_clear_markers_puts_every_robot_of_the_picture_on_free_cells():
    # three robots, turned every which way: the scale is given (a capture's GSD), not found
    scene = make_arena_scene(seed=3, robots=3)
    config = GeneratorConfig(scale=f"mpp:{scene.metres_per_pixel}", fit="grow", clear_markers=True)
    cleared = generate_map(scene.image, config).occupancy()
    plain = generate_map(scene.image, GeneratorConfig(scale=f"mpp:{scene.metres_per_pixel}", fit="grow"))
    kept = plain.occupancy()
    to_map = plain.scaled.image_to_canvas
    blocked = 0
    for robot in scene.robots:
        col, row = (to_map @ np.array([robot.u, robot.v, 1.0]))[:2]
        cell = cleared.data[cleared.height - 1 - int(row), int(col)]  # canvas rows run top-down
        assert cell == 0, (robot.u, robot.v)
        blocked += int(kept.data[kept.height - 1 - int(row), int(col)] != 0)
    assert blocked >= 1  # without clearing, robot bodies are obstacles in the map
