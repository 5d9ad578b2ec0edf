"""A per-frame budget for the map generator: a pixel limit and a wall-clock limit (ROS-free).

A node that takes pictures from a topic must not stall on one bad frame (issue 21): a camera
fault, a frame of gravel, or a picture much larger than planned. Two limits bound each frame:

- ``max_pixels``: a frame with more pixels is refused before it is decoded where its size is
  known up front (``sensor_msgs/Image`` fields, the PNG / JPEG header: :func:`encoded_size`),
  else right after decoding. Refusing is cheaper and clearer than reducing: the generator
  already reduces frames finer than the map needs (``GeneratorConfig.work_px_per_cell``), so
  a frame over the limit is one the camera or the configuration got wrong.
- ``timeout_s``: :func:`run_bounded` runs :func:`~nimblenav.mapping.generator.generate_map` in
  a child process and kills it at the deadline. A thread cannot be stopped in Python, so only a
  process really bounds the time (and gives back the memory a large frame took). The child is
  a fresh interpreter (``python -c``), not a fork: forking a node with ROS's and OpenCV's
  threads running is unsafe, and multiprocessing's spawn/forkserver re-import the main
  script, which for ``scripts/map_generator`` would start a second node. The fresh start costs
  a few hundred milliseconds of imports per frame, small next to segmentation.

Map files are written atomically, so a child killed mid-write leaves the previous files intact.
"""
from __future__ import annotations

import os
import pickle
import struct
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import Any, Optional, Tuple

import numpy as np

from nimblenav.mapping.generator import GeneratedMap, GeneratorConfig, generate_map

#: Default pixel limit: a 54 MP (9000 x 6000) camera frame still passes.
DEFAULT_MAX_PIXELS = 60_000_000
#: Default wall-clock limit per frame, s. The bench measures well under 10 s at 50 MP on 2 cores.
DEFAULT_TIMEOUT_S = 60.0

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: JPEG start-of-frame markers (they carry the size); C4, C8 and CC are other segments.
_JPEG_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


class FrameRefusedError(ValueError):
    """A frame over the budget's pixel limit."""


class GenerationTimeoutError(TimeoutError):
    """Map generation ran past the budget's wall-clock limit and was stopped."""


@dataclass(frozen=True)
class FrameBudget:
    """The limits for one frame; 0 turns a limit off (see the module docstring).

    Attributes:
        max_pixels: most pixels (width x height) a frame may have.
        timeout_s: most seconds one frame's generation may take (0: run in the caller, unbounded).
    """

    max_pixels: int = DEFAULT_MAX_PIXELS
    timeout_s: float = DEFAULT_TIMEOUT_S

    def __post_init__(self) -> None:
        if not self.max_pixels >= 0:
            raise ValueError(f"max_pixels must be >= 0 (0 = no limit), got {self.max_pixels}")
        if not self.timeout_s >= 0:  # also refuses NaN
            raise ValueError(f"timeout_s must be >= 0 (0 = no limit), got {self.timeout_s}")

    def check_size(self, width: int, height: int) -> None:
        """Raise :class:`FrameRefusedError` when a ``width`` x ``height`` frame is over the pixel limit."""
        pixels = int(width) * int(height)
        if self.max_pixels and pixels > self.max_pixels:
            raise FrameRefusedError(
                f"frame {width}x{height} ({pixels} px) is over max_pixels = {self.max_pixels}; "
                "refused without processing it (send a smaller frame "
                "or raise ~max_pixels)")


def encoded_size(data: bytes) -> Optional[Tuple[int, int]]:
    """(width, height) from a PNG or JPEG header without decoding, or None (other formats, damage).

    Examples:
        >>> header = b"\\x89PNG\\r\\n\\x1a\\n\\0\\0\\0\\rIHDR"
        >>> encoded_size(header + (640).to_bytes(4, "big") + (480).to_bytes(4, "big"))
        (640, 480)
    """
    head = bytes(data[:24])
    if head.startswith(_PNG_SIGNATURE) and head[12:16] == b"IHDR" and len(head) >= 24:
        width, height = struct.unpack(">II", head[16:24])
        return int(width), int(height)
    if bytes(data[:2]) != b"\xff\xd8":
        return None
    # Walk the JPEG segments to the first start-of-frame; a header is small, so bound the walk.
    view = memoryview(data)
    i, end = 2, min(len(data), 1 << 20)
    while i + 9 <= end:
        if view[i] != 0xFF:
            return None
        marker = view[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in _JPEG_SOF:
            height, width = struct.unpack(">HH", bytes(view[i + 5:i + 9]))
            return int(width), int(height)
        if marker in (0x01, *range(0xD0, 0xD8)):  # markers without a length
            i += 2
            continue
        i += 2 + struct.unpack(">H", bytes(view[i + 2:i + 4]))[0]
    return None


_WORKER = "from nimblenav.mapping.budget import _worker_main; _worker_main()"


def _worker_main() -> None:
    """The child process: a pickled job on stdin, ``(True, result)`` or ``(False, exception)`` on stdout."""
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything else printed goes to stderr, not into the reply
    image, config, out_stem, debug_dir = pickle.load(sys.stdin.buffer)
    try:
        reply: Tuple[bool, Any] = (True, generate_map(image, config, out_stem, debug_dir=debug_dir))
    except Exception as exc:  # noqa: BLE001 - every failure goes back to the parent to report
        reply = (False, exc)
    try:
        data = pickle.dumps(reply, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:  # noqa: BLE001 - e.g. an exception that does not pickle
        data = pickle.dumps((False, RuntimeError(f"{type(reply[1]).__name__}: {reply[1]} ({exc})")))
    out.write(data)
    out.close()


def run_bounded(image: np.ndarray, config: GeneratorConfig, out_stem: Optional[str] = None, *,
                debug_dir: Optional[str] = None, budget: Optional[FrameBudget] = None) -> GeneratedMap:
    """:func:`generate_map` within ``budget``: the pixel check first, then a killable child process.

    Raises:
        FrameRefusedError: the image is over ``budget.max_pixels``.
        GenerationTimeoutError: the work took longer than ``budget.timeout_s``; the child was killed.
        Whatever :func:`generate_map` raises (re-raised from the child).
    """
    budget = budget or FrameBudget()
    image = np.asarray(image)
    if image.ndim < 2:
        raise ValueError(f"image must be (H, W) or (H, W, 3), got shape {image.shape}")
    budget.check_size(image.shape[1], image.shape[0])
    if not budget.timeout_s:
        return generate_map(image, config, out_stem, debug_dir=debug_dir)
    job = pickle.dumps((image, config, out_stem, debug_dir), protocol=pickle.HIGHEST_PROTOCOL)
    # The parent's sys.path, so the child imports the same nimblenav (catkin overlays add paths).
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    start = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-c", _WORKER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            env=env)
    try:
        reply, _ = proc.communicate(job, timeout=budget.timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise GenerationTimeoutError(
            f"map generation stopped after {time.monotonic() - start:.1f} s (timeout = "
            f"{budget.timeout_s:g} s) on a {image.shape[1]}x{image.shape[0]} frame; the previous "
            "map stays; raise ~timeout, send a smaller frame or use the fast path") from None
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if not reply:
        raise RuntimeError(f"map generation process died (exit code {proc.returncode}) before replying; "
                           "out of memory?")
    ok, payload = pickle.loads(reply)
    if not ok:
        raise payload
    return payload
