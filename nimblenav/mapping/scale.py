"""From a binary mask in image pixels to an occupancy grid in metres (the paper's §IV-B).

Three sources of scale, all giving metres per image pixel (``m_per_px``):

* **The paper's ROI** (:class:`RoiScale`, :class:`AutoRoiScale`): a rectangle containing the
  TurtleBot is picked in the image; its longest side is the robot's size, 0.178 m (TurtleBot3
  Burger). The paper states it as *image size in metres = longest image side / longest ROI side
  × 0.178*, i.e. ``m_per_px = 0.178 / longest ROI side``.
* **Ground sample distance** (:class:`GsdScale`): from the UAV's altitude above ground ``H`` and
  the camera's focal length in pixels, ``m_per_px = H / f_px``; or from the datasheet,
  ``m_per_px = H · sensor_width / (focal_length · image_width_px)`` (nadir camera assumed).
* **An explicit value** (:class:`ExplicitScale`).

:func:`scale_mask` then resamples the mask to the map resolution (0.05 m/cell by default),
rotates it by a yaw if asked, and centres it in a canvas of unknown cells (384×384 by default,
the paper's map size).

Conventions (shared with :mod:`nimblenav.mapping.map_files` and map_server):

* Cell values are OccupancyGrid's: 0 free, 100 occupied, -1 unknown.
* ``ScaledMap.grid`` rows are **bottom-first**, exactly as ``OccupancyGrid.data``: ``grid[0]`` is
  the bottom row of the map image. ``ScaledMap.image()`` gives the top-first view.
* ``origin`` is map_server's: the pose ``(x, y, yaw)`` of the **lower-left corner of the
  lower-left cell** ``grid[0, 0]``. The yaw written to the YAML is always 0, because costmap_2d
  ignores it; a yaw is applied by rotating the image instead (:func:`rotation_for_yaw`).
* By default (``origin="centre"``) the origin is ``(-W·res/2, -H·res/2, 0)``, so map ``(0, 0)``
  is the centre of the canvas (for 384×384 at 0.05 m: origin ``(-9.6, -9.6, 0)``, and (0, 0) is
  the corner shared by cells (191, 191) … (192, 192)). The image is centred in the canvas, so
  the image centre lies within half a cell of map (0, 0). ``origin="lower-left"`` gives origin
  ``(0, 0, 0)``: map (0, 0) is then the lower-left corner of the canvas. An explicit ``(x, y)``
  pins the lower-left corner anywhere. :meth:`ScaledMap.image_to_map` converts any image pixel
  (e.g. the robot's) to map metres, whatever the choice.

Image pixel coordinates are continuous with pixel ``(col, row)`` covering
``[col, col+1) × [row, row+1)``, so the centre of pixel (0, 0) is (0.5, 0.5).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Optional, Sequence, Tuple, Union

import cv2
import numpy as np

from nimblenav.fleet.burger import BURGER

#: Longest side of a TurtleBot3 Burger's footprint (m): the paper's reference length.
TURTLEBOT3_BURGER_SIZE_M = BURGER.longest_side
#: Map resolution the paper resamples to (m/cell), TurtleBot3's map resolution.
DEFAULT_RESOLUTION_M = 0.05
#: The paper's map image size (cells, height × width).
DEFAULT_CANVAS_CELLS = (384, 384)
#: Share of a cell that must be free for the cell to be free (see :func:`scale_mask`).
DEFAULT_FREE_FRACTION = 0.9

FREE = 0
OCCUPIED = 100
UNKNOWN = -1

FIT_MODES = ("error", "crop", "grow")

OriginSpec = Union[str, Tuple[float, float]]


class MapDoesNotFitError(ValueError):
    """The scaled image is larger than the canvas and neither cropping nor growing was allowed."""


# ---------------------------------------------------------------------------------------------
# Scale sources
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PixelRect:
    """An axis-aligned rectangle in image pixels: top-left corner ``(x, y)``, size ``width × height``."""

    x: int
    y: int
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("x", "y", "width", "height"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool):
                raise TypeError(f"PixelRect.{name} must be an int, got {value!r}")
        if self.x < 0 or self.y < 0:
            raise ValueError(f"PixelRect corner must be non-negative, got ({self.x}, {self.y})")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"PixelRect size must be positive, got {self.width}x{self.height}")

    @property
    def longest_side(self) -> int:
        """The longer of width and height (px): the side the paper equates with the robot's size."""
        return max(self.width, self.height)

    @property
    def centre(self) -> Tuple[float, float]:
        """Centre ``(u, v)`` in continuous image coordinates."""
        return (self.x + self.width / 2.0, self.y + self.height / 2.0)

    def check_inside(self, image_hw: Tuple[int, int]) -> None:
        """Raise ``ValueError`` unless the rectangle lies inside an image of ``image_hw`` pixels."""
        h, w = image_hw
        if self.x + self.width > w or self.y + self.height > h:
            raise ValueError(
                f"ROI x={self.x} y={self.y} w={self.width} h={self.height} reaches outside the "
                f"{w}x{h} image; give a rectangle inside the image")


def mpp_from_roi(roi: PixelRect, robot_size_m: float = TURTLEBOT3_BURGER_SIZE_M) -> float:
    """Metres per pixel when the ROI's longest side is the robot's size (the paper's §IV-B)."""
    _check_positive("robot_size_m", robot_size_m)
    return robot_size_m / roi.longest_side


def image_size_m_from_roi(image_hw: Tuple[int, int], roi: PixelRect,
                          robot_size_m: float = TURTLEBOT3_BURGER_SIZE_M) -> float:
    """The paper's formula verbatim: longest image side / longest ROI side × robot size (m)."""
    return max(image_hw) / roi.longest_side * robot_size_m


def mpp_from_gsd(altitude_m: float, focal_px: float) -> float:
    """Ground sample distance of a nadir camera: ``H / f_px`` (m/px), ``f_px`` = K[0][0]."""
    _check_positive("altitude_m", altitude_m)
    _check_positive("focal_px", focal_px)
    return altitude_m / focal_px


def mpp_from_sensor(altitude_m: float, focal_mm: float, sensor_width_mm: float,
                    image_width_px: int) -> float:
    """Ground sample distance from the datasheet: ``H · sensor_width / (focal · image_width)``."""
    _check_positive("focal_mm", focal_mm)
    _check_positive("sensor_width_mm", sensor_width_mm)
    _check_positive("image_width_px", image_width_px)
    return mpp_from_gsd(altitude_m, focal_mm * image_width_px / sensor_width_mm)


@dataclass(frozen=True)
class ScaleEstimate:
    """A resolved scale: metres per image pixel, where it came from, and the robot's ROI if used."""

    m_per_px: float
    source: str
    roi: Optional[PixelRect] = None


@dataclass(frozen=True)
class RoiScale:
    """The paper's scale from a user-given rectangle containing the robot."""

    roi: PixelRect
    robot_size_m: float = TURTLEBOT3_BURGER_SIZE_M

    def resolve(self, image: np.ndarray) -> ScaleEstimate:
        """Check the ROI against ``image`` and return its scale."""
        self.roi.check_inside(image.shape[:2])
        mpp = mpp_from_roi(self.roi, self.robot_size_m)
        return ScaleEstimate(mpp, f"roi {self.roi.width}x{self.roi.height}px = {self.robot_size_m} m", self.roi)


@dataclass(frozen=True)
class RobotMarker:
    """What the robot looks like from above, for :func:`detect_robot_roi`.

    The default is a TurtleBot3 Burger seen from the UAV: a dark rectangle 0.178 m × 0.138 m
    (aspect 1.29), axis-aligned with the image, with a lighter round top plate in its middle;
    NimbleNav's generated arena scenes (:mod:`nimblenav.scenes.arena`) paint exactly that.
    """

    aspect: float = BURGER.size[1] / BURGER.size[0]
    aspect_tolerance: float = 0.15
    min_extent: float = 0.85
    darkness: float = 0.6
    min_plate_contrast: float = 1.4
    min_side_px: int = 6


@dataclass(frozen=True)
class AutoRoiScale:
    """The paper's scale with the robot's rectangle found automatically (see :func:`detect_robot_roi`)."""

    robot_size_m: float = TURTLEBOT3_BURGER_SIZE_M
    marker: RobotMarker = field(default_factory=RobotMarker)

    def resolve(self, image: np.ndarray) -> ScaleEstimate:
        """Find the robot's marker in ``image`` and return the scale its box gives."""
        roi = detect_robot_roi(image, self.marker)
        mpp = mpp_from_roi(roi, self.robot_size_m)
        return ScaleEstimate(mpp, f"auto roi {roi.width}x{roi.height}px at ({roi.x},{roi.y})", roi)


@dataclass(frozen=True)
class GsdScale:
    """Ground sample distance: ``H / f_px``, or ``H · sensor / (focal · width)`` when the mm are given."""

    altitude_m: float
    focal_px: Optional[float] = None
    focal_mm: Optional[float] = None
    sensor_width_mm: Optional[float] = None

    def __post_init__(self) -> None:
        if self.focal_px is None and (self.focal_mm is None or self.sensor_width_mm is None):
            raise ValueError("GsdScale needs focal_px, or both focal_mm and sensor_width_mm")

    def resolve(self, image: np.ndarray) -> ScaleEstimate:
        """Return the ground sample distance (the sensor form uses ``image``'s width)."""
        if self.focal_px is not None:
            mpp = mpp_from_gsd(self.altitude_m, self.focal_px)
            return ScaleEstimate(mpp, f"gsd H={self.altitude_m} m f={self.focal_px} px")
        assert self.focal_mm is not None and self.sensor_width_mm is not None  # __post_init__
        mpp = mpp_from_sensor(self.altitude_m, self.focal_mm, self.sensor_width_mm, image.shape[1])
        return ScaleEstimate(mpp, f"gsd H={self.altitude_m} m f={self.focal_mm} mm sensor={self.sensor_width_mm} mm")


@dataclass(frozen=True)
class ExplicitScale:
    """A known scale in metres per image pixel."""

    m_per_px: float

    def __post_init__(self) -> None:
        _check_positive("m_per_px", self.m_per_px)

    def resolve(self, image: np.ndarray) -> ScaleEstimate:
        """Return the given scale (``image`` is unused)."""
        return ScaleEstimate(float(self.m_per_px), f"explicit {self.m_per_px} m/px")


ScaleSource = Union[RoiScale, AutoRoiScale, GsdScale, ExplicitScale]

SCALE_SYNTAX = ("roi:X,Y,W,H (robot rectangle, px) | auto (robot marker) | gsd:ALT_M,FOCAL_PX | "
                "gsd:ALT_M,FOCAL_MM,SENSOR_WIDTH_MM | mpp:METRES_PER_PIXEL")


def parse_scale(spec: str, robot_size_m: float = TURTLEBOT3_BURGER_SIZE_M) -> ScaleSource:
    """Parse a scale specification string (the CLI's ``--scale`` and the node's ``~scale``).

    Forms: ``roi:X,Y,W,H``, ``auto``, ``gsd:ALT_M,FOCAL_PX``, ``gsd:ALT_M,FOCAL_MM,SENSOR_WIDTH_MM``
    and ``mpp:VALUE``.

    Examples:
        >>> parse_scale("roi:100,40,32,30").roi.longest_side
        32
        >>> parse_scale("mpp:0.01").m_per_px
        0.01
    """
    text = spec.strip()
    kind, _, rest = text.partition(":")
    kind = kind.strip().lower()
    try:
        if kind == "auto" and not rest:
            return AutoRoiScale(robot_size_m)
        values = [v for v in re.split(r"[,\s]+", rest.strip()) if v]
        if kind == "roi" and len(values) == 4:
            x, y, w, h = (int(v) for v in values)
            return RoiScale(PixelRect(x, y, w, h), robot_size_m)
        if kind == "gsd" and len(values) == 2:
            return GsdScale(float(values[0]), focal_px=float(values[1]))
        if kind == "gsd" and len(values) == 3:
            return GsdScale(float(values[0]), focal_mm=float(values[1]), sensor_width_mm=float(values[2]))
        if kind == "mpp" and len(values) == 1:
            return ExplicitScale(float(values[0]))
    except ValueError as exc:
        raise ValueError(f"bad scale {spec!r}: {exc}; expected {SCALE_SYNTAX}") from exc
    raise ValueError(f"bad scale {spec!r}; expected {SCALE_SYNTAX}")


def dark_blobs(image: np.ndarray, marker: RobotMarker) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 1 of :func:`detect_robot_roi` (and of ``robot_markers.detect_robot_markers``).

    Returns the grey image, the 8-connected labels of its locally dark pixels and their
    ``cv2.connectedComponentsWithStats`` stats (row 0 is the background).

    Raises:
        ValueError: the image is not BGR uint8.
    """
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"robot detection needs a BGR uint8 image, got {image.dtype} {image.shape}")
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    k = max(15, min(grey.shape) // 10) | 1
    background = cv2.morphologyEx(grey, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_RECT, (k, k)))
    dark = (grey.astype(np.float32) < marker.darkness * background.astype(np.float32)).astype(np.uint8)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(dark, connectivity=8)
    return grey, labels, stats


def blob_candidates(stats: np.ndarray, marker: RobotMarker, rotated: bool = False) -> np.ndarray:
    """Bool per blob: may it be the robot, judged from its bounding box alone (step 2)?

    ``rotated=False`` is :func:`detect_robot_roi`'s test (an axis-aligned rectangle: extent and
    aspect of the box). ``rotated=True`` is the loosest box test any rotation of the rectangle
    passes: the box's long/short ratio lies between 1 and the aspect, and a rectangle of aspect
    ``a`` fills at least ``2a / (1 + a)²`` of its box (at 45°); the exact test is then made on
    the blob's rotated rectangle. Either way the test runs on every blob at once: a noisy frame
    has millions of blobs, and a Python loop over them all would cost seconds (issue 21).
    """
    low = marker.aspect * (1.0 - marker.aspect_tolerance)
    high = marker.aspect * (1.0 + marker.aspect_tolerance)
    w_all, h_all = stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]
    ratio = np.maximum(w_all, h_all) / np.maximum(np.minimum(w_all, h_all), 1)
    if rotated:
        low, min_fill = 1.0, marker.min_extent * 2.0 * high / (1.0 + high) ** 2
    else:
        min_fill = marker.min_extent
    passing = ((np.minimum(w_all, h_all) >= marker.min_side_px)
               & (stats[:, cv2.CC_STAT_AREA] >= min_fill * w_all * h_all)
               & (ratio >= low) & (ratio <= high))
    passing[0] = False  # label 0 is the background
    return passing


def detect_robot_roi(image: np.ndarray, marker: Optional[RobotMarker] = None) -> PixelRect:
    """Find the rectangle containing the robot, from its look seen from above (:class:`RobotMarker`).

    How:

    1. Darkness is measured against the local background, so that a hard shadow does not
       matter: the grey image is closed (grey dilation then erosion) with a square kernel a
       tenth of the image's shorter side, which paints over dark objects narrower than that,
       and a pixel is dark where it is below ``marker.darkness`` × that background.
    2. Every 8-connected dark blob is a candidate. Walls are thin and joined, obstacles square,
       clutter in any colour and rotation; the robot is an axis-aligned rectangle: a candidate
       must fill at least ``marker.min_extent`` of its bounding box, and the box's long/short
       ratio must be within ``marker.aspect_tolerance`` (relative) of ``marker.aspect``.
    3. The robot's lighter top plate: the mean grey of the box's middle (a disc of a quarter of
       the short side) must be at least ``marker.min_plate_contrast`` × the mean grey of the
       blob's rim. Uniform boxes and obstacles fail this test.
    4. Of the remaining candidates the one with the strongest plate contrast wins; its bounding
       box (``cv2.connectedComponentsWithStats``) is the robot's rectangle.

    The paper picks this rectangle by hand; :class:`RoiScale` (``roi:X,Y,W,H``) still allows it.

    Raises:
        ValueError: the image is not BGR uint8, or no blob passes the tests.
    """
    marker = marker or RobotMarker()
    grey, labels, stats = dark_blobs(image, marker)
    best: Optional[Tuple[float, PixelRect]] = None
    passing = blob_candidates(stats, marker, rotated=False)
    for label in np.flatnonzero(passing):
        x, y, w, h, area = (int(v) for v in stats[label])
        contrast = plate_contrast(grey[y:y + h, x:x + w], labels[y:y + h, x:x + w] == label)
        if contrast >= marker.min_plate_contrast and (best is None or contrast > best[0]):
            best = (contrast, PixelRect(x, y, w, h))
    if best is None:
        raise ValueError(
            "no robot found: no dark axis-aligned rectangle with a lighter top plate and aspect "
            f"{marker.aspect:.2f} in the image; give the robot's rectangle with roi:X,Y,W,H "
            "or use another scale source (gsd:, mpp:)")
    return best[1]


def plate_contrast(grey: np.ndarray, blob: np.ndarray, centre: Optional[Tuple[float, float]] = None,
                   short: Optional[float] = None) -> float:
    """Mean grey of the middle disc over the mean grey of the blob's outer rim (step 3).

    The disc has a quarter of the short side's radius and the rim is the blob beyond 0.45 of it,
    both about ``centre`` (continuous ``(u, v)`` in the crop); by default the crop is the blob's
    axis-aligned box, its centre and shorter side. A rotated marker passes its own.
    """
    h, w = blob.shape
    yy, xx = np.mgrid[0:h, 0:w]
    cu, cv = centre if centre is not None else (w / 2.0, h / 2.0)
    r = np.hypot(xx + 0.5 - cu, yy + 0.5 - cv)
    short = min(w, h) if short is None else short
    middle = blob & (r <= short / 4.0)
    rim = blob & (r >= short * 0.45)
    if not middle.any() or not rim.any():
        return 0.0
    return float(grey[middle].mean()) / max(float(grey[rim].mean()), 1.0)


# ---------------------------------------------------------------------------------------------
# Resampling, rotation and placement
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ScaledMap:
    """An occupancy grid in metres made from an image mask, and how image pixels map onto it.

    Attributes:
        grid: int8 (H, W), values 0 / 100 / -1, rows bottom-first like ``OccupancyGrid.data``.
        resolution: metres per cell.
        origin: ``(x, y, yaw)`` of the lower-left corner of ``grid[0, 0]`` (yaw always 0).
        m_per_px: the source image's scale.
        yaw: the rotation applied to the image (rad, counter-clockwise).
        image_to_canvas: 2×3 affine taking continuous source-image ``(u, v)`` to continuous
            canvas-image ``(col, row)`` with rows top-first.
        cropped: True when part of the image fell outside the canvas (``fit="crop"``).
    """

    grid: np.ndarray
    resolution: float
    origin: Tuple[float, float, float]
    m_per_px: float
    yaw: float
    image_to_canvas: np.ndarray
    cropped: bool = False

    @property
    def size_cells(self) -> Tuple[int, int]:
        """``(width, height)`` in cells, as ``MapMetaData`` orders them."""
        return (int(self.grid.shape[1]), int(self.grid.shape[0]))

    def image(self) -> np.ndarray:
        """The grid top-first (row 0 = top of the map image), as the map file stores it."""
        return np.flipud(self.grid)

    def image_to_map(self, u: float, v: float) -> Tuple[float, float]:
        """Map-frame metres of the continuous source-image point ``(u, v)``."""
        col, row = self.image_to_canvas @ np.array([u, v, 1.0])
        x = self.origin[0] + col * self.resolution
        y = self.origin[1] + (self.grid.shape[0] - row) * self.resolution
        return (float(x), float(y))

    def map_to_cell(self, x: float, y: float) -> Tuple[int, int]:
        """``(row, col)`` in ``grid`` (bottom-first) of the map point ``(x, y)``."""
        col = int(math.floor((x - self.origin[0]) / self.resolution))
        row = int(math.floor((y - self.origin[1]) / self.resolution))
        return (row, col)


def as_free_mask(mask: np.ndarray, name: str = "mask") -> np.ndarray:
    """Validate a binary mask (bool, or integers with non-zero = free) and return it as bool (H, W)."""
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.shape[0] == 0 or mask.shape[1] == 0:
        raise ValueError(f"{name} must be a non-empty 2-D array (H, W), got shape {mask.shape}")
    if mask.dtype == np.bool_:
        return mask
    if np.issubdtype(mask.dtype, np.integer):
        return mask != 0
    raise TypeError(f"{name} must be bool (True = free) or integer (non-zero = free), got {mask.dtype}")


def resample_fractions(fraction: np.ndarray, factor: float) -> np.ndarray:
    """Resample a float32 fraction image by ``factor`` (cells per pixel), area-weighted.

    ``cv2.INTER_AREA`` makes each cell the mean of the pixels it covers when shrinking, so a cell
    keeps the fraction of free ground under it; the fraction is thresholded later (nearest
    neighbour would instead keep one arbitrary pixel and alias thin walls away). When enlarging,
    INTER_AREA interpolates bilinearly. ``fx`` is passed exactly so that pixel edge ``u`` lands at
    cell edge ``u · factor``, whatever rounding the output size needs.
    """
    h, w = fraction.shape
    if round(w * factor) < 1 or round(h * factor) < 1:
        raise ValueError(
            f"a {w}x{h} px image at scale factor {factor:.4g} cells/px is smaller than one cell; "
            "check the scale (m/px) and the resolution")
    return cv2.resize(fraction, (0, 0), fx=factor, fy=factor, interpolation=cv2.INTER_AREA)


def rotation_for_yaw(size_wh: Tuple[int, int], yaw: float) -> Tuple[np.ndarray, Tuple[int, int]]:
    """Affine (2×3, continuous coordinates) rotating an image by ``yaw`` and its enlarged size.

    ``yaw`` is map_server's origin yaw (rad, counter-clockwise seen from above, +z up): the
    angle of the image's rightward axis in the map frame. Rotating the picture by it gives the
    map that map_server would give with that yaw, but one that costmaps read correctly.
    The output canvas just holds the whole rotated image, its centre on the image's centre.
    """
    w, h = size_wh
    c, s = math.cos(yaw), math.sin(yaw)
    # Tolerance so that e.g. yaw = pi/2 does not grow the image by one cell from rounding.
    new_w = int(math.ceil(abs(w * c) + abs(h * s) - 1e-6))
    new_h = int(math.ceil(abs(w * s) + abs(h * c) - 1e-6))
    # Image rows point down, so a counter-clockwise turn on screen is [[c, s], [-s, c]].
    rot = np.array([[c, s], [-s, c]])
    shift = np.array([new_w / 2.0, new_h / 2.0]) - rot @ np.array([w / 2.0, h / 2.0])
    return np.hstack([rot, shift[:, None]]), (new_w, new_h)


def _warp_fraction(fraction: np.ndarray, affine: np.ndarray, size_wh: Tuple[int, int]) -> np.ndarray:
    # warpAffine works on pixel-centre indices: shift by half a pixel on each side of the map.
    to_index = affine.copy()
    to_index[:, 2] += affine[:, :2] @ np.array([0.5, 0.5]) - 0.5
    return cv2.warpAffine(fraction, to_index, size_wh, flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)


def _compose(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    return (np.vstack([outer, [0, 0, 1]]) @ np.vstack([inner, [0, 0, 1]]))[:2]


def _placement(image_hw: Tuple[int, int], canvas_hw: Tuple[int, int], fit: str) -> Tuple[Tuple[int, int], int, int]:
    """Canvas size and the (row, col) offset of the image's top-left corner in it."""
    h, w = image_hw
    ch, cw = canvas_hw
    if h > ch or w > cw:
        if fit == "error":
            raise MapDoesNotFitError(
                f"the scaled map is {w}x{h} cells, larger than the {cw}x{ch} canvas; pass "
                "fit='crop' (--fit crop) to keep its middle, fit='grow' (--fit grow) to enlarge the "
                "canvas, or check the scale (a smaller robot ROI means more metres per pixel)")
        if fit == "grow":
            ch, cw = max(ch, h), max(cw, w)
    # Centred; a negative offset (crop) cuts the same amount off both sides.
    return (ch, cw), (ch - h) // 2, (cw - w) // 2


def _paste(canvas: np.ndarray, tile: np.ndarray, row0: int, col0: int) -> bool:
    """Copy ``tile`` into ``canvas`` at (row0, col0), clipping; return True if anything was cut."""
    ch, cw = canvas.shape
    h, w = tile.shape
    r0, c0 = max(row0, 0), max(col0, 0)
    r1, c1 = min(row0 + h, ch), min(col0 + w, cw)
    canvas[r0:r1, c0:c1] = tile[r0 - row0:r1 - row0, c0 - col0:c1 - col0]
    return (r0, c0, r1, c1) != (row0, col0, row0 + h, col0 + w)


def resolve_origin(origin: OriginSpec, canvas_hw: Tuple[int, int], resolution: float) -> Tuple[float, float, float]:
    """map_server origin for ``"centre"``, ``"lower-left"`` or an explicit ``(x, y)`` lower-left corner."""
    if isinstance(origin, str):
        key = origin.strip().lower().replace("_", "-")
        if key in ("centre", "center"):
            # Rounded so that 384 x 0.05 / 2 is written as 9.6, not 9.600000000000001.
            return (round(-canvas_hw[1] * resolution / 2.0, 9), round(-canvas_hw[0] * resolution / 2.0, 9), 0.0)
        if key == "lower-left":
            return (0.0, 0.0, 0.0)
        raise ValueError(f"origin must be 'centre', 'lower-left' or (x, y), got {origin!r}")
    values = tuple(float(v) for v in origin)
    if len(values) != 2 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"origin must be (x, y) in metres, got {origin!r}")
    return (values[0], values[1], 0.0)


def scale_mask(
    free: np.ndarray,
    m_per_px: float,
    *,
    known: Optional[np.ndarray] = None,
    resolution: float = DEFAULT_RESOLUTION_M,
    canvas_cells: Sequence[int] = DEFAULT_CANVAS_CELLS,
    fit: str = "error",
    yaw: float = 0.0,
    origin: OriginSpec = "centre",
    free_fraction: float = DEFAULT_FREE_FRACTION,
    known_fraction: float = 0.5,
) -> ScaledMap:
    """Turn an image mask into a map_server-ready occupancy grid at ``resolution`` m/cell.

    Steps: resample to ``resolution`` (area-weighted, :func:`resample_fractions`); rotate by
    ``yaw`` (:func:`rotation_for_yaw`), new corners unknown; centre in a ``canvas_cells``
    (height, width) canvas of unknown; threshold. A cell is unknown when less than
    ``known_fraction`` of it is covered by known image pixels, otherwise free when at least
    ``free_fraction`` of its known part is free, otherwise occupied.

    Args:
        free: (H, W) bool, True = free for the robot (image orientation, row 0 at the top).
        m_per_px: metres per image pixel (see the scale sources above).
        known: optional (H, W) bool, False where the image says nothing (unknown cells).
        resolution: map resolution, m/cell.
        canvas_cells: (height, width) of the map in cells.
        fit: ``"error"`` (raise :class:`MapDoesNotFitError`), ``"crop"`` or ``"grow"`` when the
            scaled image exceeds the canvas.
        yaw: rotation applied to the image, rad counter-clockwise (see :func:`rotation_for_yaw`).
        origin: ``"centre"``, ``"lower-left"`` or ``(x, y)``; see the module docstring.
        free_fraction: share of a cell's known area that must be free for the cell to be free.
            The default, 0.9, keeps walls thinner than a cell (a 2 cm maze wall covers only
            20-40 % of a 5 cm cell and a majority vote, 0.5, erases it) while tolerating
            isolated mislabelled pixels; lower it to open narrow gaps at the cost of thin walls.
        known_fraction: share of a cell that must be known for the cell to be known.

    Returns:
        The :class:`ScaledMap`.

    Examples:
        >>> m = scale_mask(np.ones((100, 200), bool), 0.01)   # 2 m × 1 m of free floor
        >>> m.grid.shape, m.origin
        ((384, 384), (-9.6, -9.6, 0.0))
        >>> int((m.grid == FREE).sum())                          # 40 × 20 cells
        800
    """
    free = as_free_mask(free, "free")
    _check_positive("m_per_px", m_per_px)
    _check_positive("resolution", resolution)
    if fit not in FIT_MODES:
        raise ValueError(f"fit must be one of {FIT_MODES}, got {fit!r}")
    for name, value in (("free_fraction", free_fraction), ("known_fraction", known_fraction)):
        if not 0.0 < value <= 1.0:
            raise ValueError(f"{name} must be in (0, 1], got {value}")
    if len(canvas_cells) != 2 or min(int(c) for c in canvas_cells) <= 0:
        raise ValueError(f"canvas_cells must be (height, width) > 0, got {canvas_cells!r}")
    if not math.isfinite(yaw):
        raise ValueError(f"yaw must be finite, got {yaw}")
    if known is None:
        known_px = np.ones(free.shape, np.float32)
    else:
        known_mask = as_free_mask(known, "known")
        if known_mask.shape != free.shape:
            raise ValueError(f"known mask {known_mask.shape} and free mask {free.shape} differ in shape")
        known_px = known_mask.astype(np.float32)
    # Free-and-known and known fractions are resampled separately so unknown never counts as free.
    factor = m_per_px / resolution
    free_frac = resample_fractions((free & (known_px > 0)).astype(np.float32), factor)
    known_frac = resample_fractions(known_px, factor)
    to_cells = np.array([[factor, 0.0, 0.0], [0.0, factor, 0.0]])

    if yaw != 0.0:
        rotate, size_wh = rotation_for_yaw((known_frac.shape[1], known_frac.shape[0]), yaw)
        free_frac = _warp_fraction(free_frac, rotate, size_wh)
        known_frac = _warp_fraction(known_frac, rotate, size_wh)
        to_cells = _compose(rotate, to_cells)

    cell_is_known = known_frac >= known_fraction - 1e-6
    cell_is_free = free_frac >= (free_fraction - 1e-6) * known_frac
    tile = np.where(cell_is_known, np.where(cell_is_free, FREE, OCCUPIED), UNKNOWN).astype(np.int8)

    canvas_hw, row0, col0 = _placement(tile.shape, (int(canvas_cells[0]), int(canvas_cells[1])), fit)
    canvas = np.full(canvas_hw, UNKNOWN, np.int8)
    cropped = _paste(canvas, tile, row0, col0)
    to_canvas = to_cells.copy()
    to_canvas[:, 2] += (col0, row0)
    return ScaledMap(
        grid=np.ascontiguousarray(np.flipud(canvas)),
        resolution=float(resolution),
        origin=resolve_origin(origin, canvas_hw, resolution),
        m_per_px=float(m_per_px),
        yaw=float(yaw),
        image_to_canvas=to_canvas,
        cropped=cropped,
    )


def _check_positive(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value}")
