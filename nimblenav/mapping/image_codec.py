"""Image payloads of ``sensor_msgs/Image`` and ``CompressedImage`` to and from numpy (ROS-free).

The functions take and return the messages' raw fields (encoding, height, width, step, data), so
they are testable without ROS and need no cv_bridge; :mod:`nimblenav.ros.msg_conv` wraps them
into messages. Images inside NimbleNav are BGR uint8 (H, W, 3), or grey uint8 (H, W) where a
single channel is meant.
"""
from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from nimblenav.validators import as_choice

#: ``sensor_msgs/Image`` encodings :func:`image_from_raw` accepts, with their channel counts.
RAW_ENCODINGS = {"bgr8": 3, "rgb8": 3, "bgra8": 4, "rgba8": 4, "mono8": 1}

#: ``CompressedImage.format`` values :func:`image_to_compressed` writes, with OpenCV's extension.
COMPRESSED_FORMATS = {"jpeg": ".jpg", "png": ".png"}

_TO_BGR = {"rgb8": cv2.COLOR_RGB2BGR, "bgra8": cv2.COLOR_BGRA2BGR, "rgba8": cv2.COLOR_RGBA2BGR,
           "mono8": cv2.COLOR_GRAY2BGR}


class RawImage(NamedTuple):
    """The payload fields of a ``sensor_msgs/Image`` (8-bit encodings, so never big-endian)."""

    encoding: str
    height: int
    width: int
    step: int
    data: bytes


def image_from_raw(encoding: str, height: int, width: int, step: int, data: bytes,
                   is_bigendian: bool = False) -> np.ndarray:
    """Decode a ``sensor_msgs/Image`` payload to BGR uint8 (H, W, 3), without cv_bridge.

    Accepted encodings: bgr8, rgb8, bgra8, rgba8 and mono8 (8-bit, so endianness is moot).
    Rows may be padded (``step`` > ``width`` × channels).

    Raises:
        ValueError: an unsupported encoding, or a size, step or data length that do not agree.
    """
    del is_bigendian  # 8-bit encodings only: byte order does not apply
    channels = RAW_ENCODINGS.get(encoding)
    if channels is None:
        raise ValueError(f"unsupported image encoding '{encoding}'; publish one of "
                         f"{', '.join(sorted(RAW_ENCODINGS))}")
    if height <= 0 or width <= 0:
        raise ValueError(f"image is empty ({width}x{height})")
    if step < width * channels:
        raise ValueError(f"image step {step} is less than width x channels = {width * channels} for {encoding}")
    buffer = np.frombuffer(bytes(data), np.uint8)
    if buffer.size < step * height:
        raise ValueError(f"image data has {buffer.size} bytes, expected step x height = {step * height}")
    pixels = buffer[:step * height].reshape(height, step)[:, :width * channels].reshape(height, width, channels)
    if encoding in _TO_BGR:
        return cv2.cvtColor(pixels, _TO_BGR[encoding])
    return np.ascontiguousarray(pixels)


def image_to_raw(image: np.ndarray) -> RawImage:
    """The ``sensor_msgs/Image`` payload of a uint8 image: bgr8 for (H, W, 3), mono8 for (H, W).

    Rows are packed (step = width × channels), whatever the array's own strides.
    """
    image = np.asarray(image)
    if image.dtype != np.uint8 or not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        raise ValueError(f"image must be uint8 (H, W, 3) BGR or (H, W) grey, got {image.dtype} {image.shape}")
    height, width = int(image.shape[0]), int(image.shape[1])
    channels = 3 if image.ndim == 3 else 1
    return RawImage("bgr8" if channels == 3 else "mono8", height, width, width * channels,
                    np.ascontiguousarray(image).tobytes())


def image_from_compressed(data: bytes) -> np.ndarray:
    """Decode a ``sensor_msgs/CompressedImage`` payload (JPEG, PNG, ...) to BGR uint8."""
    buffer = np.frombuffer(bytes(data), np.uint8)
    image = cv2.imdecode(buffer, cv2.IMREAD_COLOR) if buffer.size else None
    if image is None:
        raise ValueError(f"compressed image ({buffer.size} bytes) could not be decoded")
    return image


def image_to_compressed(image: np.ndarray, fmt: str = "png") -> bytes:
    """``image`` (BGR or grey uint8) compressed as ``fmt`` (jpeg or png), a CompressedImage payload."""
    as_choice(fmt, "compressed image format", tuple(COMPRESSED_FORMATS))
    ok, encoded = cv2.imencode(COMPRESSED_FORMATS[fmt], np.asarray(image))
    if not ok:
        raise ValueError(f"image of shape {np.shape(image)} could not be encoded as {fmt}")
    return encoded.tobytes()
