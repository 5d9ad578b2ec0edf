"""sensor_msgs/Image and CompressedImage payloads to and from numpy, without ROS."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from nimblenav.mapping.image_codec import (
    RawImage,
    image_from_compressed,
    image_from_raw,
    image_to_compressed,
    image_to_raw,
)

# --- sensor_msgs payloads ---------------------------------------------------------------------

BGR = np.array([[[10, 20, 30], [40, 50, 60], [70, 80, 90]],
                [[1, 2, 3], [4, 5, 6], [7, 8, 9]]], np.uint8)  # (2, 3, 3)


def _payload(pixels: np.ndarray, pad: int = 0) -> bytes:
    rows = pixels.reshape(pixels.shape[0], -1)
    return np.hstack([rows, np.full((rows.shape[0], pad), 77, np.uint8)]).tobytes()


@pytest.mark.parametrize(
    ("encoding", "pixels"),
    [
        ("bgr8", BGR),
        ("rgb8", BGR[:, :, ::-1]),
        ("bgra8", np.dstack([BGR, np.full((2, 3), 255, np.uint8)])),
        ("rgba8", np.dstack([BGR[:, :, ::-1], np.full((2, 3), 9, np.uint8)])),
    ],
)
@pytest.mark.parametrize("pad", [0, 5])
def test_raw_colour_encodings(encoding: str, pixels: np.ndarray, pad: int) -> None:
    step = pixels.shape[1] * pixels.shape[2] + pad
    got = image_from_raw(encoding, 2, 3, step, _payload(pixels, pad))
    np.testing.assert_array_equal(got, BGR)


def test_raw_mono8() -> None:
    grey = np.array([[0, 128, 255]], np.uint8)
    got = image_from_raw("mono8", 1, 3, 3, grey.tobytes())
    np.testing.assert_array_equal(got, np.repeat(grey[:, :, None], 3, axis=2))


@pytest.mark.parametrize(
    ("encoding", "step", "data", "match"),
    [
        ("bayer_rggb8", 3, b"\0" * 6, "unsupported image encoding 'bayer_rggb8'"),
        ("16UC1", 6, b"\0" * 12, "unsupported"),
        ("bgr8", 8, b"\0" * 18, "step 8 is less than"),
        ("bgr8", 9, b"\0" * 10, "expected step x height = 18"),
    ],
)
def test_raw_rejects_bad_frames(encoding: str, step: int, data: bytes, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        image_from_raw(encoding, 2, 3, step, data)


def test_compressed_round_trip_and_garbage() -> None:
    ok, png = cv2.imencode(".png", BGR)
    assert ok
    np.testing.assert_array_equal(image_from_compressed(png.tobytes()), BGR)
    with pytest.raises(ValueError, match="could not be decoded"):
        image_from_compressed(b"not an image")
    with pytest.raises(ValueError, match="could not be decoded"):
        image_from_compressed(b"")


@pytest.mark.parametrize("image", [BGR, BGR[:, :, 0], BGR[:, ::-1]])
def test_raw_round_trip_packs_rows(image: np.ndarray) -> None:
    raw = image_to_raw(image)
    assert raw.encoding == ("bgr8" if image.ndim == 3 else "mono8")
    assert (raw.height, raw.width, raw.step) == (2, 3, 3 * (3 if image.ndim == 3 else 1))
    back = image_from_raw(*raw)
    np.testing.assert_array_equal(back if image.ndim == 3 else back[:, :, 0], image)


def test_raw_encoder_refuses_other_arrays() -> None:
    with pytest.raises(ValueError, match="must be uint8"):
        image_to_raw(np.zeros((2, 2, 4), np.uint8))
    with pytest.raises(ValueError, match="must be uint8"):
        image_to_raw(np.zeros((2, 2), np.float32))
    assert isinstance(image_to_raw(BGR), RawImage)


def test_compressed_encoder() -> None:
    np.testing.assert_array_equal(image_from_compressed(image_to_compressed(BGR, "png")), BGR)
    jpeg = image_from_compressed(image_to_compressed(np.full((16, 16, 3), 128, np.uint8), "jpeg"))
    assert jpeg.shape == (16, 16, 3) and abs(int(jpeg.mean()) - 128) <= 2
    with pytest.raises(ValueError, match="compressed image format must be one of jpeg, png, got 'gif'"):
        image_to_compressed(BGR, "gif")
