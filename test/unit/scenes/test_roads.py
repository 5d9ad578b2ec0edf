"""Tests of the aerial road scene generator (nimblenav.scenes.roads)."""
from __future__ import annotations

import numpy as np
import pytest

from nimblenav.scenes.roads import MNIH_LABEL_WIDTH_PX, make_road_scene


def test_types_shapes_and_determinism():
    a = make_road_scene(200, 150, seed=3)
    b = make_road_scene(200, 150, seed=3)
    assert a.image.shape == (150, 200, 3) and a.image.dtype == np.uint8
    assert a.road.shape == (150, 200) and a.road.dtype == bool
    assert a.centerline.dtype == bool and a.occluded.dtype == bool
    assert np.array_equal(a.image, b.image) and np.array_equal(a.road, b.road)
    assert a.free is a.road
    c = make_road_scene(200, 150, seed=4)
    assert not np.array_equal(a.road, c.road)


def test_road_fraction_and_labels_plausible():
    fractions = [make_road_scene(256, 256, seed=s).road.mean() for s in range(8)]
    # Massachusetts is ~5 % road with 7 px labels; surfaces here are wider and denser, but
    # every scene has some road and none is mostly road
    assert min(fractions) > 0.02 and max(fractions) < 0.5
    sc = make_road_scene(256, 256, seed=1)
    assert sc.centerline.any()
    # occluded pixels are road pixels under canopy
    assert not (sc.occluded & ~sc.road).any()
    assert MNIH_LABEL_WIDTH_PX == 7


def test_occlusions_and_clean_options():
    occluded = sum(int(make_road_scene(256, 256, seed=s).occluded.sum()) for s in range(6))
    assert occluded > 0, "some roads should be hidden under trees"
    bare = make_road_scene(256, 256, seed=2, trees=0, buildings=0, noise=0)
    assert not bare.occluded.any()


def test_roads_look_different_from_ground():
    sc = make_road_scene(256, 256, seed=5, trees=0, buildings=0)
    grey = sc.image.astype(float)
    sat = grey.max(axis=2) - grey.min(axis=2)
    # asphalt is less saturated than vegetation on average
    assert sat[sc.road].mean() < sat[~sc.road].mean()


@pytest.mark.parametrize("kwargs", [{"width": 8}, {"height": 0}, {"trees": -1}])
def test_bad_arguments(kwargs):
    with pytest.raises(ValueError):
        make_road_scene(**kwargs)
