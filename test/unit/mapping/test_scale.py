"""The paper's map scaling (§IV-B), GSD, resampling, rotation and canvas placement."""
from __future__ import annotations

import math
from contextlib import ExitStack as DoesNotRaise

import numpy as np
import pytest

from nimblenav.mapping import scale as sc
from nimblenav.mapping.map_files import read_map, write_map
from nimblenav.mapping.scale import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    AutoRoiScale,
    ExplicitScale,
    GsdScale,
    MapDoesNotFitError,
    PixelRect,
    RoiScale,
    detect_robot_roi,
    parse_scale,
    scale_mask,
)
from nimblenav.scenes.arena import make_arena_scene


def test_paper_worked_example_1280x768_with_a_36px_robot() -> None:
    # The robot's box is 36 x 28 px; the paper: image size = longest image side / longest ROI
    # side x 0.178 m = 1280 / 36 x 0.178 = 6.3289 m, so 0.178 / 36 = 4.944 mm/px.
    roi = PixelRect(600, 300, 36, 28)
    assert sc.image_size_m_from_roi((768, 1280), roi) == pytest.approx(6.328889, abs=1e-6)
    mpp = sc.mpp_from_roi(roi)
    assert mpp == pytest.approx(0.178 / 36)
    assert 1280 * mpp == pytest.approx(sc.image_size_m_from_roi((768, 1280), roi))
    # At 0.05 m/cell: 1280 x 768 px -> 126.58 x 75.95 cells -> 127 x 76, centred in 384 x 384.
    m = scale_mask(np.ones((768, 1280), bool), mpp)
    assert m.grid.shape == (384, 384)
    assert m.origin == (-9.6, -9.6, 0.0)
    free_rows, free_cols = np.nonzero(m.image() == FREE)
    assert (free_cols.min(), free_cols.max()) == (128, 128 + 127 - 1)
    assert (free_rows.min(), free_rows.max()) == (154, 154 + 76 - 1)
    assert int((m.grid == UNKNOWN).sum()) == 384 * 384 - 127 * 76
    assert not (m.grid == OCCUPIED).any()


def test_gsd_forms_agree() -> None:
    # Pi Camera v2 figures: 3.04 mm lens, 3.68 mm sensor, 3280 px; at 20 m about 7.38 mm/px.
    mpp = sc.mpp_from_sensor(20.0, 3.04, 3.68, 3280)
    assert mpp == pytest.approx(0.007381, abs=1e-6)
    f_px = 3.04 * 3280 / 3.68
    assert sc.mpp_from_gsd(20.0, f_px) == pytest.approx(mpp)
    image = np.zeros((10, 3280, 3), np.uint8)
    assert GsdScale(20.0, focal_mm=3.04, sensor_width_mm=3.68).resolve(image).m_per_px == pytest.approx(mpp)
    assert GsdScale(30.0, focal_px=1000.0).resolve(image).m_per_px == pytest.approx(0.03)


@pytest.mark.parametrize(
    ("spec", "expected", "exception"),
    [
        ("roi:10,20,36,28", RoiScale(PixelRect(10, 20, 36, 28)), DoesNotRaise()),
        ("ROI: 10 20 36 28", RoiScale(PixelRect(10, 20, 36, 28)), DoesNotRaise()),
        ("auto", AutoRoiScale(), DoesNotRaise()),
        ("gsd:30,1000", GsdScale(30.0, focal_px=1000.0), DoesNotRaise()),
        ("gsd:20,3.04,3.68", GsdScale(20.0, focal_mm=3.04, sensor_width_mm=3.68), DoesNotRaise()),
        ("mpp:0.005", ExplicitScale(0.005), DoesNotRaise()),
        ("mpp:0", None, pytest.raises(ValueError, match="positive")),
        ("mpp:-1", None, pytest.raises(ValueError, match="positive")),
        ("roi:1,2,3", None, pytest.raises(ValueError, match="roi:X,Y,W,H")),
        ("roi:1,2,0,5", None, pytest.raises(ValueError, match="size must be positive")),
        ("roi:a,b,c,d", None, pytest.raises(ValueError, match="bad scale")),
        ("gsd:-5,1000", None, pytest.raises(ValueError, match="altitude_m")),
        ("metres:3", None, pytest.raises(ValueError, match="expected")),
    ],
)
def test_parse_scale(spec: str, expected: object, exception) -> None:
    with exception:
        got = parse_scale(spec)
        if isinstance(got, GsdScale) and got.altitude_m < 0:  # checked when resolved
            got.resolve(np.zeros((4, 4, 3), np.uint8))
        assert got == expected


def test_roi_outside_image_is_refused() -> None:
    with pytest.raises(ValueError, match="outside"):
        RoiScale(PixelRect(90, 0, 20, 10)).resolve(np.zeros((50, 100, 3), np.uint8))


def test_area_resampling_fractions_against_thresholds() -> None:
    # 0.01 m/px -> 0.05 m/cell: each cell is a 5 x 5 pixel block.
    free = np.ones((20, 20), bool)
    free[0:5, 0:5] = False          # a whole cell occupied
    free[5:8, 5:10] = False         # 15 of 25 pixels occupied
    free[10:12, 10:15] = False      # 10 of 25 occupied
    free[15, 15] = False            # 1 of 25 occupied: a stray pixel
    majority = scale_mask(free, 0.01, canvas_cells=(4, 4), free_fraction=0.5).image()
    expected = np.full((4, 4), FREE)
    expected[0, 0] = OCCUPIED
    expected[1, 1] = OCCUPIED
    np.testing.assert_array_equal(majority, expected)
    # The default (0.9) also keeps the 40 % cell; the stray pixel (4 %) stays free.
    default = scale_mask(free, 0.01, canvas_cells=(4, 4)).image()
    expected[2, 2] = OCCUPIED
    np.testing.assert_array_equal(default, expected)
    strict = scale_mask(free, 0.01, canvas_cells=(4, 4), free_fraction=1.0).image()
    assert strict[3, 3] == OCCUPIED


def test_default_keeps_a_wall_thinner_than_a_cell_wherever_it_falls() -> None:
    # A 2 cm wall at 5 mm/px (4 px) in 5 cm cells (10 px), at every sub-cell offset.
    for offset in range(10):
        free = np.ones((40, 40), bool)
        free[:, 10 + offset:14 + offset] = False
        tile = scale_mask(free, 0.005, canvas_cells=(4, 4)).image()
        assert (tile == OCCUPIED).all(axis=0).any(), offset
        majority = scale_mask(free, 0.005, canvas_cells=(4, 4), free_fraction=0.5).image()
        assert not (majority == OCCUPIED).any(), offset


def test_thin_wall_survives_upsampling_from_coarse_pixels() -> None:
    # 0.2 m/px (e.g. an aerial tile) -> 0.05 m/cell: a one-pixel wall becomes ~4 cells thick.
    free = np.ones((10, 10), bool)
    free[:, 5] = False
    tile = scale_mask(free, 0.2, canvas_cells=(40, 40)).image()
    occupied_cols = np.nonzero((tile == OCCUPIED).all(axis=0))[0]
    assert 3 <= len(occupied_cols) <= 5
    assert occupied_cols.min() >= 19 and occupied_cols.max() <= 24


def test_known_mask_gives_unknown_cells() -> None:
    free = np.ones((20, 20), bool)
    known = np.ones((20, 20), bool)
    known[:, :10] = False
    tile = scale_mask(free, 0.01, known=known, canvas_cells=(4, 4)).image()
    assert (tile[:, :2] == UNKNOWN).all()
    assert (tile[:, 2:] == FREE).all()


@pytest.mark.parametrize(
    ("fit", "exception", "shape", "cropped"),
    [
        ("error", pytest.raises(MapDoesNotFitError, match="fit='crop'"), None, None),
        ("crop", DoesNotRaise(), (10, 10), True),
        ("grow", DoesNotRaise(), (10, 16), False),
    ],
)
def test_fit_modes(fit: str, exception, shape, cropped) -> None:
    free = np.ones((8, 16), bool)  # 16 x 8 cells at 0.05 m/px into a 10 x 10 canvas
    free[:, :8] = False
    with exception:
        m = scale_mask(free, 0.05, canvas_cells=(10, 10), fit=fit)
        assert m.grid.shape == shape
        assert m.cropped is cropped
        if fit == "crop":
            # The middle of the image is kept: 3 columns cut each side.
            np.testing.assert_array_equal(m.image()[1:9], np.where(free[:, 3:13], FREE, OCCUPIED))


def test_yaw_quarter_turn_is_rot90_and_image_to_map_follows() -> None:
    free = np.zeros((40, 60), bool)
    free[5:15, 10:50] = True   # an L shape, so any flip or wrong turn shows
    free[5:35, 40:50] = True
    flat = scale_mask(free, 0.05, canvas_cells=(80, 80))
    turned = scale_mask(free, 0.05, canvas_cells=(80, 80), yaw=math.pi / 2)
    # Counter-clockwise as seen from above = np.rot90 (counter-clockwise on screen).
    np.testing.assert_array_equal(turned.image(), np.rot90(flat.image()))
    # A point 1 m right of the image centre lies 1 m along +y after a +90 degree yaw.
    cx, cy = turned.image_to_map(30.0, 20.0)
    rx, ry = turned.image_to_map(30.0 + 20.0, 20.0)
    assert (rx - cx, ry - cy) == (pytest.approx(0.0, abs=1e-9), pytest.approx(1.0))


def test_yaw_oblique_keeps_area_and_geometry() -> None:
    free = np.ones((40, 80), bool)
    m = scale_mask(free, 0.05, canvas_cells=(120, 120), yaw=math.radians(30))
    assert int((m.grid == FREE).sum()) == pytest.approx(40 * 80, rel=0.03)
    x0, y0 = m.image_to_map(40.0, 20.0)
    x1, y1 = m.image_to_map(80.0, 20.0)
    assert math.atan2(y1 - y0, x1 - x0) == pytest.approx(math.radians(30))
    assert math.hypot(x1 - x0, y1 - y0) == pytest.approx(2.0)


@pytest.mark.parametrize(
    ("origin", "expected"),
    [("centre", (-9.6, -9.6, 0.0)), ("lower-left", (0.0, 0.0, 0.0)), ((1.5, -2.0), (1.5, -2.0, 0.0))],
)
def test_origin_and_image_to_map(origin, expected) -> None:
    free = np.zeros((100, 200), bool)
    free[40:60, 150:170] = True  # one free block right of centre
    m = scale_mask(free, 0.01, origin=origin)
    assert m.origin == expected
    # The block's centre in metres and the cell it falls in is free in the grid.
    x, y = m.image_to_map(160.0, 50.0)
    row, col = m.map_to_cell(x, y)
    assert m.grid[row, col] == FREE
    # The image centre is the canvas centre, to within half a cell.
    xc, yc = m.image_to_map(100.0, 50.0)
    assert (xc - expected[0], yc - expected[1]) == (pytest.approx(9.6, abs=0.025), pytest.approx(9.6, abs=0.025))
    assert (x - xc, y - yc) == (pytest.approx(0.6), pytest.approx(0.0))


def test_round_trip_through_map_files(tmp_path) -> None:
    rng = np.random.default_rng(0)
    free = rng.random((300, 500)) > 0.3
    m = scale_mask(free, 0.013, yaw=0.4)
    image_path, yaml_path = write_map(str(tmp_path / "arena"), m.grid, m.resolution, m.origin)
    back = read_map(yaml_path)
    np.testing.assert_array_equal(back.data, m.grid)
    assert back.resolution == pytest.approx(m.resolution)
    assert back.origin == pytest.approx(m.origin)


@pytest.mark.parametrize(
    ("mask", "exception"),
    [
        (np.zeros((4, 4, 3), bool), pytest.raises(ValueError, match="2-D")),
        (np.zeros((0, 4), bool), pytest.raises(ValueError, match="non-empty")),
        (np.zeros((4, 4), np.float32), pytest.raises(TypeError, match="bool")),
        (np.array([[0, 255], [255, 0]], np.uint8), DoesNotRaise()),
    ],
)
def test_mask_validation(mask, exception) -> None:
    with exception:
        scale_mask(mask, 0.05, canvas_cells=(4, 4))


def test_too_small_and_bad_arguments() -> None:
    with pytest.raises(ValueError, match="smaller than one cell"):
        scale_mask(np.ones((4, 4), bool), 0.001)
    with pytest.raises(ValueError, match="fit must be"):
        scale_mask(np.ones((4, 4), bool), 0.05, fit="shrink")
    with pytest.raises(ValueError, match="origin"):
        scale_mask(np.ones((4, 4), bool), 0.05, origin="middle")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_auto_roi_finds_the_scene_robot_exactly(seed: int) -> None:
    scene = make_arena_scene(640, 384, seed=seed)
    roi = detect_robot_roi(scene.image)
    assert (roi.x, roi.y, roi.width, roi.height) == scene.marker_box
    est = AutoRoiScale().resolve(scene.image)
    # The box's longest side is rounded to whole pixels: the scale is within 1 px of truth.
    assert est.m_per_px == pytest.approx(scene.metres_per_pixel, rel=1.0 / roi.longest_side)


def test_auto_roi_refuses_a_scene_without_robot() -> None:
    scene = make_arena_scene(640, 384, seed=0, marker=False)
    with pytest.raises(ValueError, match="roi:X,Y,W,H"):
        detect_robot_roi(scene.image)
    with pytest.raises(ValueError, match="BGR"):
        detect_robot_roi(scene.image[:, :, 0])
