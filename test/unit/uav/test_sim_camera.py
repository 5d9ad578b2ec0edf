"""The simulated nadir camera: ground sample distance from altitude, position and heading as a drone sees them."""
from __future__ import annotations

import math

import numpy as np
import pytest

from nimblenav.uav.capture import CameraModel
from nimblenav.uav.sim_camera import GroundScene, altitude_to_fill, gsd_at, render


def _scene(mpp: float = 0.01) -> GroundScene:
    """A 4 m x 3 m grey ground with a dark 0.5 m square 1 m east and 0.5 m north of its centre."""
    img = np.full((300, 400, 3), 200, np.uint8)
    col, row = 200 + int(1.0 / mpp), 150 - int(0.5 / mpp)
    half = int(0.25 / mpp)
    img[row - half:row + half, col - half:col + half] = 20
    return GroundScene(img, mpp)


def _dark_box(image: np.ndarray):
    rows, cols = np.nonzero(image[:, :, 0] < 100)
    return rows.min(), rows.max() + 1, cols.min(), cols.max() + 1


def test_facing_north_at_the_scenes_resolution_is_the_scene_itself():
    scene, cam = _scene(), CameraModel(500.0, 400, 300)
    image = render(scene, cam, 0.0, 0.0, altitude_m=0.01 * 500.0, yaw_enu=math.pi / 2)
    np.testing.assert_array_equal(image, scene.image)


def test_the_square_has_its_true_size_at_the_gsd_of_the_altitude():
    scene, cam = _scene(), CameraModel(800.0, 640, 480)
    altitude = 16.0  # gsd 0.02 m/px: the 0.5 m square is 25 px
    assert gsd_at(cam, altitude) == pytest.approx(0.02)
    r0, r1, c0, c1 = _dark_box(render(scene, cam, 0.0, 0.0, altitude, math.pi / 2))
    assert c1 - c0 == pytest.approx(25, abs=1) and r1 - r0 == pytest.approx(25, abs=1)
    # 1 m east and 0.5 m north of the centre: 50 px right and 25 px up of the image centre
    assert (c0 + c1) / 2 == pytest.approx(320 + 50, abs=1) and (r0 + r1) / 2 == pytest.approx(240 - 25, abs=1)


def test_moving_east_shifts_the_ground_left_and_facing_east_turns_the_image():
    scene, cam = _scene(), CameraModel(800.0, 640, 480)
    _, _, c0, c1 = _dark_box(render(scene, cam, 0.5, 0.0, 16.0, math.pi / 2))
    assert (c0 + c1) / 2 == pytest.approx(320 + 25, abs=1)  # 0.5 m at 0.02 m/px
    r0, r1, c0, c1 = _dark_box(render(scene, cam, 0.0, 0.0, 16.0, 0.0))
    # nose east: east is up in the image, north is left
    assert (r0 + r1) / 2 == pytest.approx(240 - 50, abs=1) and (c0 + c1) / 2 == pytest.approx(320 - 25, abs=1)


def test_the_whole_scene_fits_at_the_fill_altitude_and_bad_input_is_named():
    scene, cam = _scene(), CameraModel(800.0, 640, 480)
    image = render(scene, cam, 0.0, 0.0, altitude_to_fill(scene, cam), math.pi / 2)
    border = np.concatenate([image[0], image[-1], image[:, 0], image[:, -1]])
    assert (border == scene.background).all()  # a margin of bare ground all round
    with pytest.raises(ValueError, match="altitude above the ground"):
        render(scene, cam, 0.0, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="BGR uint8"):
        GroundScene(np.zeros((4, 4), np.uint8), 0.01)
