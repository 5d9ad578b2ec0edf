"""The map generator pipeline: segmentation -> scale -> map files."""
from __future__ import annotations

import os
from contextlib import ExitStack as DoesNotRaise

import cv2
import numpy as np
import pytest

from nimblenav.mapping import generator as gen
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
        ({"method": "unet"}, "checkpoint"),
        ({"scale": "metres:2"}, "bad scale"),
        ({"fit": "squash"}, "fit must be"),
        ({"image_format": "jpg"}, "image_format"),
        ({"origin": "top"}, "origin"),
    ],
)
def test_config_is_validated(kwargs, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        GeneratorConfig(**kwargs)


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
