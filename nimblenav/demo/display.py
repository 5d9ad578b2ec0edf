"""A virtual screen for the demo's rviz, and its view saved as a PNG (the paper's rviz figures, headless)."""
from __future__ import annotations

import logging
import os
import struct
import time
from typing import Dict, Optional

import cv2
import numpy as np

from nimblenav.io_utils import atomic_write_bytes
from nimblenav.mapping.image_codec import image_to_compressed
from nimblenav.sim.virtual_display import VirtualDisplay

LOG = logging.getLogger("nimblenav.demo")
#: Screen size, and the part of it rviz's window covers (its config puts it at the top left).
SCREEN, RVIZ_AREA = "1280x900x24", (820, 1220)


def write_png(path: str, image: np.ndarray) -> str:
    """Encode ``image`` (BGR or grey) as PNG and write it atomically."""
    atomic_write_bytes(path, image_to_compressed(image, "png"))
    return path

def read_xwd(path: str) -> np.ndarray:
    """An XWD image (Xvfb's ``-fbdir`` framebuffer, 24/32 bpp TrueColor) as RGB uint8 (H, W, 3).

    Why: headless rviz has no screenshot command, but Xvfb keeps its screen in this file, so the
    demo's rviz view is saved without ImageMagick or xwd.
    """
    with open(path, "rb") as handle:
        data = handle.read()
    if len(data) < 100:
        raise ValueError(f"{path}: too short for an XWD header")
    header = struct.unpack(">25I", data[:100])
    header_size, version, width, height = header[0], header[1], header[4], header[5]
    byte_order, bits_per_pixel, bytes_per_line, ncolors = header[7], header[11], header[12], header[19]
    if version != 7 or bits_per_pixel != 32:
        raise ValueError(f"{path}: only XWD version 7 with 32 bits per pixel is read "
                         f"(got version {version}, {bits_per_pixel} bpp)")
    offset = header_size + ncolors * 12
    if len(data) < offset + bytes_per_line * height:
        raise ValueError(f"{path}: {len(data)} bytes, fewer than its {width}x{height} header says")
    pixels = np.frombuffer(data, np.uint8, count=bytes_per_line * height, offset=offset)
    quads = pixels.reshape(height, bytes_per_line)[:, :width * 4].reshape(height, width, 4)
    # LSBFirst (0): bytes are B, G, R, X; MSBFirst (1): X, R, G, B.
    order = [2, 1, 0] if byte_order == 0 else [1, 2, 3]
    return quads[:, :, order].copy()

class RvizScreen:
    """Xvfb for ``--rviz`` without a display (:class:`~nimblenav.sim.virtual_display.VirtualDisplay`),
    keeping its screen in ``<logs>/xvfb/Xvfb_screen0`` (``-fbdir``) for :meth:`save`."""

    def __init__(self, logs: str) -> None:
        self.fbdir = os.path.join(logs, "xvfb")
        self.display: Optional[VirtualDisplay] = None

    def start(self, env: Dict[str, str]) -> None:
        """Start Xvfb; DISPLAY and software GL go into ``env``."""
        os.makedirs(self.fbdir, exist_ok=True)
        self.display = VirtualDisplay(size=SCREEN, fbdir=self.fbdir)
        screen_env = self.display.start()
        env.update(DISPLAY=screen_env["DISPLAY"], LIBGL_ALWAYS_SOFTWARE="1")
        LOG.info("   rviz on a virtual screen (Xvfb %s); its view is saved at the end", self.display.display)

    def save(self, path: str) -> None:
        """Save rviz's part of the screen as a PNG; a warning if it cannot."""
        time.sleep(2.0)  # let rviz draw the final poses and plans
        try:
            rgb = read_xwd(os.path.join(self.fbdir, "Xvfb_screen0"))
            write_png(path, cv2.cvtColor(rgb[:RVIZ_AREA[0], :RVIZ_AREA[1]], cv2.COLOR_RGB2BGR))
            LOG.info("   rviz view saved to %s", path)
        except (OSError, ValueError) as exc:
            LOG.warning("   no rviz screenshot: %s", exc)

    def stop(self) -> None:
        if self.display is not None:
            self.display.stop()
