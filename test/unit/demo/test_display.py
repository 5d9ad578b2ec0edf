"""The display: Xvfb's XWD framebuffer read as RGB."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from nimblenav.demo.display import read_xwd


def _xwd(width: int, height: int, rgb: np.ndarray, byte_order: int = 0, pad: int = 8) -> bytes:
    """An XWD v7 file as Xvfb writes it: 100-byte header, window name, colour map, 32-bpp rows."""

    name = b"Xvfb main window\0"
    header_size = 100 + len(name)
    bytes_per_line = width * 4 + pad
    ncolors = 2
    fields = [header_size, 7, 2, 24, width, height, 0, byte_order, 32, byte_order, 32, 32, bytes_per_line,
              4, 0xFF0000, 0xFF00, 0xFF, 8, 256, ncolors, width, height, 0, 0, 0]
    rows = bytearray()
    for y in range(height):
        for x in range(width):
            r, g, b = (int(v) for v in rgb[y, x])
            rows += bytes((b, g, r, 0)) if byte_order == 0 else bytes((0, r, g, b))
        rows += b"\0" * pad
    return struct.pack(">25I", *fields) + name + b"\0" * (12 * ncolors) + bytes(rows)


@pytest.mark.parametrize("byte_order", [0, 1])
def test_xvfb_framebuffer_is_read_as_rgb(tmp_path, byte_order):
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    path = tmp_path / "Xvfb_screen0"
    path.write_bytes(_xwd(7, 5, rgb, byte_order))
    np.testing.assert_array_equal(read_xwd(str(path)), rgb)
    path.write_bytes(_xwd(7, 5, rgb)[:300])
    with pytest.raises(ValueError, match="fewer than"):
        read_xwd(str(path))
