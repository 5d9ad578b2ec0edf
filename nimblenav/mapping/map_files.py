"""map_server map files: read with map_server's exact pixel rules, write as map_saver does.

One reader serves the map generator, NimbleNav's map server and the tests, so that a map means
the same thing everywhere. The rules follow navigation/map_server (noetic-devel, 1.17.3):

* ``image_loader.cpp``: the mean of the channel bytes (alpha included in trinary mode or when the
  image has no alpha channel), optional ``negate``, ``occ = (255 - avg) / 255``, then
  ``occ > occupied_thresh`` -> 100, ``occ < free_thresh`` -> 0, otherwise -1 (trinary, or scale
  with a zero "alpha" byte) or ``1 + 98 * ratio`` (scale); ``raw`` keeps the byte. Image row ``j``
  goes to grid row ``height - 1 - j``: grid row 0 is the bottom of the image.
* ``map_saver.cpp``: a P5 PGM, 254 for ``0 <= v <= free``, 0 for ``v >= occ``, 205 otherwise,
  and a YAML without a ``mode`` line.

Grids here are ``numpy.int8`` arrays in OccupancyGrid order (row 0 = bottom, ``data[row, col]``),
so ``grid.ravel()`` is ``OccupancyGrid.data``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
import yaml
from PIL import Image, UnidentifiedImageError

from nimblenav.io_utils import atomic_write_bytes, atomic_write_text
from nimblenav.validators import as_choice, as_float

FREE = 0
OCCUPIED = 100
UNKNOWN = -1

#: map_saver's pixel values.
PGM_FREE = 254
PGM_OCCUPIED = 0
PGM_UNKNOWN = 205

MODES = ("trinary", "scale", "raw")

#: map_server's thresholds where none are given (and what map_saver writes).
OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.196


class MapFileError(ValueError):
    """A map YAML or image that map_server would refuse; the message names the file and field."""


@dataclass(frozen=True)
class MapSpec:
    """The fields of a map_server YAML file, validated, with ``image`` resolved to a path."""

    image: str
    resolution: float
    origin: Tuple[float, float, float]
    negate: bool = False
    occupied_thresh: float = OCCUPIED_THRESH
    free_thresh: float = FREE_THRESH
    mode: str = "trinary"


@dataclass
class OccupancyMap:
    """An occupancy grid with its metadata, as map_server would publish it."""

    data: np.ndarray  # int8, shape (height, width), row 0 = bottom of the image
    resolution: float
    origin: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    spec: Optional[MapSpec] = field(default=None, compare=False)

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    def world_to_cell(self, x: float, y: float) -> Tuple[int, int]:
        """(row, col) of the cell containing world point (x, y); may lie outside the grid.

        Like costmap_2d, the origin's yaw is ignored.
        """
        col = int(math.floor((x - self.origin[0]) / self.resolution))
        row = int(math.floor((y - self.origin[1]) / self.resolution))
        return row, col

    def cell_to_world(self, row: int, col: int) -> Tuple[float, float]:
        """World coordinates of the centre of cell (row, col)."""
        return (self.origin[0] + (col + 0.5) * self.resolution,
                self.origin[1] + (row + 0.5) * self.resolution)

    def contains(self, x: float, y: float) -> bool:
        row, col = self.world_to_cell(x, y)
        return 0 <= row < self.height and 0 <= col < self.width


# --------------------------------------------------------------------------------------------
# Reading


def _field(doc: Dict[str, Any], name: str, path: str) -> Any:
    if name not in doc:
        raise MapFileError(f"{path}: the map YAML has no '{name}' field (map_server requires it)")
    return doc[name]


def _number(value: Any, name: str, path: str, **limits: Any) -> float:
    return as_float(value, f"{path}: '{name}'", strict=True, error=MapFileError, **limits)


def _load_yaml(path: str) -> Dict[str, Any]:
    try:
        with open(path, encoding="utf-8") as handle:
            doc = yaml.safe_load(handle)
    except FileNotFoundError:
        raise MapFileError(f"map YAML '{path}' does not exist") from None
    except (OSError, yaml.YAMLError) as exc:
        raise MapFileError(f"map YAML '{path}' could not be read as YAML: {exc}") from None
    if not isinstance(doc, dict):
        raise MapFileError(f"{path}: a map YAML must be a mapping with image, resolution, origin, ...")
    return doc


def parse_map_yaml(path: str) -> MapSpec:
    """Read and validate a map_server YAML file; ``image`` is resolved against its folder.

    Keys map_server does not read (e.g. ``nimblenav:``, see :func:`map_yaml_text`) are ignored, as
    map_server ignores them.
    """
    doc = _load_yaml(path)

    image = _field(doc, "image", path)
    if not isinstance(image, str) or not image.strip():
        raise MapFileError(f"{path}: 'image' must be a non-empty file name, got {image!r}")
    if not os.path.isabs(image):
        image = os.path.join(os.path.dirname(os.path.abspath(path)), image)

    # metres per pixel
    resolution = _number(_field(doc, "resolution", path), "resolution", path, minimum=0, exclusive_minimum=True)

    origin = _field(doc, "origin", path)
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise MapFileError(f"{path}: 'origin' must be [x, y, yaw], got {origin!r}")
    origin_t = tuple(_number(v, "origin", path) for v in origin)

    negate = _field(doc, "negate", path)
    if isinstance(negate, bool):
        negate = int(negate)
    if not isinstance(negate, int):
        raise MapFileError(f"{path}: 'negate' must be 0 or 1, got {negate!r}")

    occ = _number(_field(doc, "occupied_thresh", path), "occupied_thresh", path)
    free = _number(_field(doc, "free_thresh", path), "free_thresh", path)

    mode = as_choice(doc.get("mode", "trinary"), f"{path}: 'mode'", MODES, error=MapFileError)
    return MapSpec(image=image, resolution=resolution, origin=origin_t,  # type: ignore[arg-type]
                   negate=bool(negate), occupied_thresh=occ, free_thresh=free, mode=mode)


def load_image_bytes(path: str) -> Tuple[np.ndarray, bool]:
    """The image's bytes as (H, W, C) uint8 and whether its last channel is an alpha mask.

    Grey, grey+alpha, RGB and RGBA load as SDL_image gives them to map_server. Where SDL_image
    would hand map_server something else, the image is converted first (documented deviation):
    palette images become RGB(A), bilevel images grey, 16/32-bit grey images their top 8 bits.
    """
    try:
        with Image.open(path) as img:
            img.load()
            mode = img.mode
            if mode == "P":
                img = img.convert("RGBA" if "transparency" in img.info else "RGB")
            elif mode == "1":
                img = img.convert("L")
            elif mode in ("I;16", "I;16B", "I;16L", "I"):
                wide = np.asarray(img, dtype=np.uint32 if mode == "I" else np.uint16)
                shift = 24 if mode == "I" else 8
                return (wide >> shift).astype(np.uint8)[:, :, None], False
            elif mode not in ("L", "LA", "RGB", "RGBA"):
                img = img.convert("RGB")
            pixels = np.asarray(img, dtype=np.uint8)
            has_alpha = img.mode in ("LA", "RGBA")
    except FileNotFoundError:
        raise MapFileError(f"map image '{path}' does not exist") from None
    except (UnidentifiedImageError, OSError) as exc:
        raise MapFileError(f"map image '{path}' is not a readable image: {exc}") from None
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    if pixels.shape[0] == 0 or pixels.shape[1] == 0:
        raise MapFileError(f"map image '{path}' is empty")
    return pixels, has_alpha


def pixels_to_grid(pixels: np.ndarray, has_alpha: bool, mode: str = "trinary", negate: bool = False,
                   occupied_thresh: float = OCCUPIED_THRESH, free_thresh: float = FREE_THRESH) -> np.ndarray:
    """map_server's image_loader on an (H, W, C) uint8 array; returns int8 grid, row 0 = bottom."""
    if mode not in MODES:
        raise MapFileError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    channels = pixels.shape[2]
    avg_channels = channels if (mode == "trinary" or not has_alpha) else channels - 1
    avg = pixels[:, :, :avg_channels].astype(np.float64).sum(axis=2) / avg_channels
    # For 3-channel images map_server's "alpha" is really the blue byte (kept on purpose).
    alpha = np.ones(avg.shape) if channels == 1 else pixels[:, :, channels - 1].astype(np.float64)
    if negate:
        avg = 255.0 - avg
    if mode == "raw":
        values = avg.astype(np.uint8).view(np.int8)  # int8 data: 128..255 read back negative
        return np.ascontiguousarray(values[::-1])
    occ = (255.0 - avg) / 255.0
    if mode == "trinary":
        middle = np.full(occ.shape, UNKNOWN, dtype=np.int16)
    else:
        ratio = (occ - free_thresh) / (occupied_thresh - free_thresh)
        middle = np.where(alpha < 1.0, UNKNOWN, (1.0 + 98.0 * ratio).astype(np.int16))
    values = np.where(occ > occupied_thresh, OCCUPIED, np.where(occ < free_thresh, FREE, middle))
    return np.ascontiguousarray(values.astype(np.int8)[::-1])


def read_map(yaml_path: str) -> OccupancyMap:
    """Load a map_server map (YAML + image) into an :class:`OccupancyMap`."""
    spec = parse_map_yaml(yaml_path)
    pixels, has_alpha = load_image_bytes(spec.image)
    grid = pixels_to_grid(pixels, has_alpha, spec.mode, spec.negate, spec.occupied_thresh, spec.free_thresh)
    return OccupancyMap(data=grid, resolution=spec.resolution, origin=spec.origin, spec=spec)


def read_legacy_map(image_path: str, resolution: float, negate: bool = False,
                    occupied_thresh: float = OCCUPIED_THRESH, free_thresh: float = FREE_THRESH) -> OccupancyMap:
    """The deprecated ``map_server <image> <resolution>`` form: origin 0, trinary mode."""
    resolution = as_float(resolution, "resolution (metres per pixel)", minimum=0, exclusive_minimum=True,
                          error=MapFileError)
    pixels, has_alpha = load_image_bytes(image_path)
    grid = pixels_to_grid(pixels, has_alpha, "trinary", negate, occupied_thresh, free_thresh)
    return OccupancyMap(data=grid, resolution=float(resolution))


# --------------------------------------------------------------------------------------------
# Writing


def grid_from_mask(free: np.ndarray, unknown: Optional[np.ndarray] = None) -> np.ndarray:
    """An int8 OccupancyGrid-order grid from a top-down image mask (True = free, False = occupied).

    ``unknown`` (same shape, True = unknown) overrides both. Rows are flipped so that the
    bottom image row becomes grid row 0, as map_server does.
    """
    free = np.asarray(free, dtype=bool)
    if free.ndim != 2 or free.size == 0:
        raise ValueError(f"free-space mask must be a non-empty 2-D array, got shape {free.shape}")
    grid = np.where(free, FREE, OCCUPIED).astype(np.int8)
    if unknown is not None:
        unknown_mask = np.asarray(unknown, dtype=bool)
        if unknown_mask.shape != free.shape:
            raise ValueError(f"unknown mask shape {unknown_mask.shape} differs from free mask {free.shape}")
        grid[unknown_mask] = UNKNOWN
    return np.ascontiguousarray(grid[::-1])


def grid_to_pgm_pixels(data: np.ndarray, occupied: int = 65, free: int = 25) -> np.ndarray:
    """map_saver's pixel values for an int8 grid, as a top-down uint8 image."""
    if not (0 <= free < occupied <= 100):
        raise ValueError(f"need 0 <= free < occupied <= 100 (map_saver's --free/--occ), got {free}, {occupied}")
    values = np.asarray(data).astype(np.int16)
    pixels = np.full(values.shape, PGM_UNKNOWN, dtype=np.uint8)
    pixels[values >= occupied] = PGM_OCCUPIED
    pixels[(values >= 0) & (values <= free)] = PGM_FREE
    return np.ascontiguousarray(pixels[::-1])


def _yaw_from(origin: Sequence[float]) -> Tuple[float, float, float]:
    if len(origin) == 2:
        return float(origin[0]), float(origin[1]), 0.0
    if len(origin) != 3:
        raise ValueError(f"origin must be (x, y) or (x, y, yaw), got {origin!r}")
    return float(origin[0]), float(origin[1]), float(origin[2])


#: The map YAML key under which NimbleNav records how a map was made (:func:`read_provenance`).
PROVENANCE_KEY = "nimblenav"


def map_yaml_text(image_name: str, resolution: float, origin: Sequence[float],
                  mode: Optional[str] = None, provenance: Optional[Mapping[str, Any]] = None) -> str:
    """The YAML map_saver writes (``mode`` appended only when asked for).

    ``provenance`` (plain YAML values) is appended as a ``nimblenav:`` mapping. map_server reads
    only the keys it names (``doc["resolution"]`` ... in navigation's ``map_server/src/main.cpp``,
    noetic-devel) and :func:`parse_map_yaml` likewise, so both load the file as before.
    """
    x, y, yaw = _yaw_from(origin)
    text = (f"image: {image_name}\nresolution: {resolution:f}\norigin: [{x:f}, {y:f}, {yaw:f}]\n"
            f"negate: 0\noccupied_thresh: {OCCUPIED_THRESH:g}\nfree_thresh: {FREE_THRESH:g}\n\n")
    if mode is not None:
        as_choice(mode, "mode", MODES)
        text = text[:-1] + f"mode: {mode}\n\n"
    if provenance:
        text += ("# How NimbleNav made this map (map_server ignores this key).\n"
                 + yaml.safe_dump({PROVENANCE_KEY: dict(provenance)}, sort_keys=False, default_flow_style=False))
    return text


def read_provenance(yaml_path: str) -> Dict[str, Any]:
    """The ``nimblenav:`` record of a map YAML (method, map_rule, ...); {} when it has none."""
    spec_doc = _load_yaml(yaml_path)
    record = spec_doc.get(PROVENANCE_KEY) or {}
    if not isinstance(record, dict):
        raise MapFileError(f"{yaml_path}: '{PROVENANCE_KEY}' must be a mapping, got {record!r}")
    return record


def write_map(stem: str, data: np.ndarray, resolution: float, origin: Sequence[float] = (0.0, 0.0, 0.0),
              image_format: str = "pgm", occupied: int = 65, free: int = 25,
              mode: Optional[str] = None, provenance: Optional[Mapping[str, Any]] = None) -> Tuple[str, str]:
    """Write ``<stem>.pgm`` (or ``.png``) and ``<stem>.yaml`` as map_saver would; returns both paths.

    ``provenance``: how the map was made, recorded under the YAML's ``nimblenav:`` key.

    ``data`` is an int8 grid in OccupancyGrid order (see :func:`grid_from_mask`). The YAML names
    the image by its base name, so the pair can be moved together. The image is written before
    the YAML, each atomically, so a reader of the YAML never finds a missing or partial image.
    """
    data = np.asarray(data)
    if data.ndim != 2 or data.size == 0:
        raise ValueError(f"map data must be a non-empty 2-D grid, got shape {data.shape}")
    as_float(resolution, "resolution (metres per cell)", minimum=0, exclusive_minimum=True)
    as_choice(image_format, "image_format", ("pgm", "png"))
    pixels = grid_to_pgm_pixels(data, occupied, free)
    image_path = f"{stem}.{image_format}"
    yaml_path = f"{stem}.yaml"
    if image_format == "pgm":
        height, width = pixels.shape
        header = f"P5\n# CREATOR: map_saver.cpp {resolution:.3f} m/pix\n{width} {height}\n255\n"
        atomic_write_bytes(image_path, header.encode("ascii") + pixels.tobytes())
    else:
        import io

        buffer = io.BytesIO()
        Image.fromarray(pixels).save(buffer, format="PNG")
        atomic_write_bytes(image_path, buffer.getvalue())
    atomic_write_text(yaml_path, map_yaml_text(os.path.basename(image_path), resolution, origin, mode, provenance))
    return image_path, yaml_path
