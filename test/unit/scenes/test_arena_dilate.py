"""The arena's clutter margin: the run-based disc dilation equals cv2.dilate pixel for pixel."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from nimblenav.scenes.arena import _dilate_disc


@pytest.mark.parametrize("radius", [0, 1, 7, 30])
def test_convex_and_non_convex_masks_match_cv2(radius: int) -> None:
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1,) * 2)
    convex = np.zeros((120, 160), np.uint8)
    cv2.fillPoly(convex, [np.array([[30, 20], [140, 35], [120, 110], [10, 90]], np.int32)], 1)
    ring = convex.copy()
    ring[50:70, 50:90] = 0  # two runs on some rows: the fallback
    edge = np.zeros((50, 60), np.uint8)
    edge[0:10, 50:60] = 1   # touching the border
    for mask in (convex, ring, edge, np.zeros((20, 20), np.uint8)):
        expected = cv2.dilate(mask, kernel).astype(bool)
        np.testing.assert_array_equal(_dilate_disc(mask.astype(bool), radius), expected)
