"""The map generator: an overhead picture becomes map_server files at TurtleBot scale.

Pipeline (ROS-free; the CLI :mod:`nimblenav.mapping.cli` and the node
:mod:`nimblenav.ros.map_generator` are thin wrappers around :func:`generate_map`):

1. **segment** the BGR image into a free-space mask (True = free for a ground robot) with
   ``method``: ``"controlled"`` (the paper's hand-crafted OpenCV pipeline,
   :func:`nimblenav.segmentation.controlled.free_space`), ``"unet"`` (the U-Net,
   :func:`nimblenav.segmentation.unet.infer.free_space`, the shipped checkpoint unless one is named) or ``"mask"`` (the
   picture already is the binary map: white = free, as the paper draws it). A callable can be
   injected instead (tests, other segmenters).
2. **scale**: resolve metres per pixel (:mod:`nimblenav.mapping.scale`: the robot's ROI, found
   automatically or given, GSD or explicit), then resample to 0.05 m/cell, rotate by the yaw
   and centre in the 384×384 canvas of unknown. When the scale came from the robot's
   rectangle, that rectangle is marked free first (``clear_robot``): the robot stands on
   floor, and a map where its own cell is an obstacle would leave it stuck from the start.
3. **write** ``<out>.pgm`` and ``<out>.yaml`` with :func:`nimblenav.mapping.map_files.write_map`
   (map_saver's bytes, atomically), and debug PNGs on request.

The decoders for ``sensor_msgs/Image`` and ``CompressedImage`` payloads live in
:mod:`nimblenav.mapping.image_codec`.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import cv2
import numpy as np

from nimblenav.io_utils import atomic_write_bytes
from nimblenav.mapping import map_files
from nimblenav.mapping.scale import (
    DEFAULT_CANVAS_CELLS,
    DEFAULT_FREE_FRACTION,
    DEFAULT_RESOLUTION_M,
    FIT_MODES,
    TURTLEBOT3_BURGER_SIZE_M,
    MapDoesNotFitError,
    OriginSpec,
    ScaledMap,
    ScaleEstimate,
    ScaleSource,
    as_free_mask,
    parse_scale,
    resolve_origin,
    rotation_for_yaw,
    scale_mask,
)
from nimblenav.segmentation.controlled import ControlledParams

LOG = logging.getLogger(__name__)

METHODS = ("controlled", "unet", "mask")

#: A segmenter: BGR uint8 (H, W, 3) image -> (H, W) bool, True = free.
Segmenter = Callable[[np.ndarray], np.ndarray]

#: Default working resolution, pixels per map cell: the paper's frames (a 3 m arena in 1280x768,
#: ~4.9 mm/px) have ~10 px per 5 cm cell, the regime the controlled pipeline's pixel-sized kernels
#: are tuned for, where a 2 cm wall is ~4 px wide and the 90 % free-cell rule still sees it.
DEFAULT_WORK_PX_PER_CELL = 10.0

#: The :class:`ControlledParams` a user tunes, under their own names, in ``generate_map``
#: (``--map-rule`` ...), the ``map_generator`` node (``~map_rule`` ...), ``multi_turtle.launch`` and
#: the demo. ``fast_scale`` is left out: it is the fast path's internal reduction, not a choice
#: about the map (its agreement with the faithful path is what the tests hold it to).
CONTROLLED_OPTIONS = ("map_rule", "sigma_rule", "sigma", "roi_mode", "roi_point", "relative_threshold",
                      "fill_holes_px", "roi_hull", "dilate_ksize", "blur_ksize", "second_blur_ksize")

_INT_OPTIONS = ("fill_holes_px", "dilate_ksize", "blur_ksize", "second_blur_ksize")


def _as_int(value: Any, name: str) -> int:
    # bool is an int to Python; a ROS param `true` where a kernel size belongs is a mistake.
    if isinstance(value, bool) or not isinstance(value, (int, np.integer, str)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    try:
        return int(value)
    except ValueError:
        raise ValueError(f"{name} must be an integer, got {value!r}") from None


def _as_bool(value: Any, name: str) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    text = str(value).strip().lower()
    if text in ("true", "1", "yes"):
        return True
    if text in ("false", "0", "no"):
        return False
    raise ValueError(f"{name} must be true or false, got {value!r}")


def _as_point(value: Any) -> Tuple[int, int]:
    """``(x, y)``, ``[x, y]`` or ``"x,y"`` (a ROS param or launch arg) -> (x, y) pixels."""
    parts = value.replace(",", " ").split() if isinstance(value, str) else value
    try:
        x, y = (_as_int(v, "roi_point") for v in parts)
    except (TypeError, ValueError):
        raise ValueError(f"roi_point must be two integer pixel coordinates x, y, got {value!r}") from None
    return (x, y)


def controlled_params(options: Optional[Mapping[str, Any]] = None) -> ControlledParams:
    """:class:`ControlledParams` from ``{name: value}`` (ROS params, parsed arguments), checked.

    Only the names of :data:`CONTROLLED_OPTIONS` are accepted; a value None leaves that field at
    its default; ``roi_point`` without ``roi_mode`` means ``roi_mode='point'``. Strings are
    converted (a launch arg arrives as one), then ``ControlledParams`` validates the values
    (``map_rule must be one of ('refined', 'paper'), got 'x'``).
    """
    values: Dict[str, Any] = {}
    for name, value in (options or {}).items():
        if name not in CONTROLLED_OPTIONS:
            raise ValueError(f"unknown controlled option {name!r}; the options are {', '.join(CONTROLLED_OPTIONS)}")
        if value is None:
            continue
        if name in _INT_OPTIONS:
            value = _as_int(value, name)
        elif name in ("sigma", "relative_threshold"):
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a number, got {value!r}") from None
        elif name == "roi_hull":
            value = _as_bool(value, name)
        elif name == "roi_point":
            value = _as_point(value)
        else:
            value = str(value)
        values[name] = value
    if "roi_point" in values and "roi_mode" not in values:
        values["roi_mode"] = "point"  # a point given is a point meant; 'largest' would ignore it
    return ControlledParams(**values)


@dataclass(frozen=True)
class GeneratorConfig:
    """Everything :func:`generate_map` needs besides the image (see the module docstring).

    Attributes:
        method: ``"controlled"``, ``"unet"`` or ``"mask"``.
        checkpoint: U-Net weights file (``method="unet"`` only; None: the one that ships with NimbleNav).
        scale: a :mod:`~nimblenav.mapping.scale` source or its string form
            (``roi:X,Y,W,H``, ``auto``, ``gsd:ALT,FPX``, ``gsd:ALT,FOCAL_MM,SENSOR_MM``, ``mpp:V``).
        robot_size_m: the robot's longest side for ROI scales (TurtleBot3 Burger: 0.178 m).
        resolution: map resolution, m/cell.
        canvas_cells: (height, width) of the map in cells.
        fit: ``"error"``, ``"crop"`` or ``"grow"`` when the scaled image exceeds the canvas.
        yaw: rotation applied to the image (rad, counter-clockwise; see ``scale.rotation_for_yaw``).
        origin: ``"centre"`` (map (0, 0) at the canvas centre), ``"lower-left"`` or ``(x, y)``.
        free_fraction: share of a cell that must be free for the cell to be free (0.9: thin
            walls survive the resampling; see ``scale.scale_mask``).
        clear_robot: mark the robot's rectangle free when the scale came from it.
        clear_markers: mark every robot marker seen in the picture free
            (:func:`nimblenav.mapping.robot_markers.detect_robot_markers`): on the UAV's picture of
            a fleet the markers are the robots themselves, which must start on free cells.
        fast: ask the controlled pipeline for its fast path.
        image_format: ``"pgm"`` (map_saver's) or ``"png"``.
        work_px_per_cell: segment at a working resolution of at least this many pixels per map
            cell: a frame finer than that is reduced by the integer factor
            ``floor(px_per_cell / work_px_per_cell)`` (a box mean) before segmentation, so the
            work follows the map, not the camera (see :func:`work_reduction`); 0 = never reduce.
        controlled: the controlled pipeline's parameters (``map_rule``, ``sigma_rule``, ...;
            :data:`CONTROLLED_OPTIONS`), a :class:`ControlledParams` or a ``{name: value}`` mapping
            (converted by :func:`controlled_params`). Kernel sizes, ``fill_holes_px`` and ``sigma``
            are in *working* pixels (the paper's ~10 px per cell, see ``work_px_per_cell``);
            ``roi_point`` is in the input frame's pixels. Only ``method="controlled"`` uses them,
            so other methods refuse anything but the defaults rather than silently ignore it.
    """

    method: str = "controlled"
    checkpoint: Optional[str] = None
    scale: Union[str, ScaleSource] = "auto"
    robot_size_m: float = TURTLEBOT3_BURGER_SIZE_M
    resolution: float = DEFAULT_RESOLUTION_M
    canvas_cells: Tuple[int, int] = DEFAULT_CANVAS_CELLS
    fit: str = "error"
    yaw: float = 0.0
    origin: OriginSpec = "centre"
    free_fraction: float = DEFAULT_FREE_FRACTION
    clear_robot: bool = True
    clear_markers: bool = False
    fast: bool = False
    image_format: str = "pgm"
    work_px_per_cell: float = DEFAULT_WORK_PX_PER_CELL
    controlled: ControlledParams = field(default_factory=ControlledParams)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if not isinstance(self.controlled, ControlledParams):
            # Validated here, once: a bad rule fails before any image is read.
            object.__setattr__(self, "controlled", controlled_params(self.controlled))
        if self.method != "controlled" and self.controlled != ControlledParams():
            changed = [f.name for f in dataclasses.fields(ControlledParams)
                       if getattr(self.controlled, f.name) != getattr(ControlledParams(), f.name)]
            raise ValueError(f"the controlled options ({', '.join(changed)}) apply to method 'controlled' "
                             f"only, not {self.method!r}; leave them at their defaults")
        if self.method == "unet" and not self.checkpoint:  # the weights that ship with the package
            from nimblenav.segmentation.unet import SHIPPED_CHECKPOINT

            object.__setattr__(self, "checkpoint", SHIPPED_CHECKPOINT)
        if self.fit not in FIT_MODES:
            raise ValueError(f"fit must be one of {', '.join(FIT_MODES)}, got {self.fit!r}")
        if self.image_format not in ("pgm", "png"):
            raise ValueError(f"image_format must be 'pgm' or 'png', got {self.image_format!r}")
        if not self.work_px_per_cell >= 0:  # also refuses NaN
            raise ValueError(f"work_px_per_cell must be >= 0 (0 = full resolution), got {self.work_px_per_cell}")
        if isinstance(self.scale, str):
            # Parsed once here so that a bad spec fails before any image is processed.
            object.__setattr__(self, "scale", parse_scale(self.scale, self.robot_size_m))
        resolve_origin(self.origin, (1, 1), 1.0)  # validates the form

    def scale_source(self) -> ScaleSource:
        """The parsed scale source."""
        assert not isinstance(self.scale, str)  # parsed in __post_init__
        return self.scale


@dataclass
class GeneratedMap:
    """The result of one run: the grid, how it was scaled, and the files written."""

    scaled: ScaledMap
    mask: np.ndarray
    scale: ScaleEstimate
    image_path: Optional[str] = None
    yaml_path: Optional[str] = None
    debug_paths: List[str] = field(default_factory=list)
    timings_ms: Dict[str, float] = field(default_factory=dict)
    #: ``mask`` is at 1/work_scale of the image's resolution (see ``GeneratorConfig.work_px_per_cell``).
    work_scale: int = 1
    #: How it was made (method, map_rule, sigma_rule, scale source ...; see :func:`provenance`).
    provenance: Dict[str, Any] = field(default_factory=dict)

    def occupancy(self) -> map_files.OccupancyMap:
        """The grid as the map it is, in memory: what map_server serves from the files written.

        Its ``spec`` names the image written (Stage's floorplan needs the file), None if none was.
        """
        scaled = self.scaled
        origin = (float(scaled.origin[0]), float(scaled.origin[1]), float(scaled.origin[2]))
        spec = (map_files.MapSpec(image=os.path.abspath(self.image_path), resolution=scaled.resolution, origin=origin)
                if self.image_path else None)
        return map_files.OccupancyMap(np.asarray(scaled.grid, dtype=np.int8), float(scaled.resolution), origin, spec)

    def summary(self) -> str:
        """One human-readable line: size, resolution, origin, scale and where it went."""
        w, h = self.scaled.size_cells
        grid = self.scaled.grid
        counts = f"free {int((grid == 0).sum())} occupied {int((grid == 100).sum())} unknown {int((grid < 0).sum())}"
        where = f" -> {self.yaml_path}" if self.yaml_path else ""
        return (f"map {w}x{h} cells @ {self.scaled.resolution:.3f} m/cell, origin "
                f"({self.scaled.origin[0]:.3f}, {self.scaled.origin[1]:.3f}), {counts}; scale "
                f"{self.scale.m_per_px * 1000:.3f} mm/px from {self.scale.source}{where}")


# ---------------------------------------------------------------------------------------------
# Inputs
# ---------------------------------------------------------------------------------------------


def load_image(path: str) -> np.ndarray:
    """Read an image file as BGR uint8 (H, W, 3); grey and alpha images are converted."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"image file '{path}' does not exist")
    image = cv2.imread(path, cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError(f"image file '{path}' could not be decoded (not an image OpenCV reads)")
    return image


def check_bgr(image: np.ndarray) -> np.ndarray:
    """Validate a BGR uint8 (H, W, 3) image; a grey (H, W) image is expanded to BGR."""
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise ValueError(f"image must be uint8, got {image.dtype}")
    if image.ndim == 2:
        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"image must be BGR (H, W, 3), got shape {image.shape}")
    return image


# ---------------------------------------------------------------------------------------------
# Segmentation
# ---------------------------------------------------------------------------------------------


def mask_from_binary_image(image: np.ndarray) -> np.ndarray:
    """Method ``"mask"``: the picture is already the binary map, white (> 127 grey) = free."""
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    return grey > 127


def make_segmenter(method: str, checkpoint: Optional[str] = None, fast: bool = False,
                   params: Optional[ControlledParams] = None) -> Segmenter:
    """The segmenter for ``method`` (``params``: the controlled pipeline's); torch loads only for the U-Net."""
    if method == "mask":
        return mask_from_binary_image
    if method == "controlled":
        from nimblenav.segmentation import controlled

        return lambda image: controlled.free_space(image, params, fast=fast)
    if method == "unet":
        path = checkpoint
        if not path:  # the shipped weights (checkpoint imports torch: only then)
            from nimblenav.segmentation.unet.checkpoint import resolve_checkpoint

            path = resolve_checkpoint(None)
        if not os.path.isfile(path):  # before torch loads: a wrong path is told without it
            raise FileNotFoundError(f"U-Net checkpoint '{path}' does not exist")
        from nimblenav.segmentation.unet import infer

        return lambda image: infer.free_space(image, path)
    raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")


def segment(image: np.ndarray, segmenter: Segmenter) -> np.ndarray:
    """Run ``segmenter`` and check that it returned a bool mask of the image's size."""
    mask = as_free_mask(segmenter(image), "segmentation output")
    if mask.shape != image.shape[:2]:
        raise ValueError(f"segmentation returned a {mask.shape} mask for a {image.shape[:2]} image")
    return mask


# ---------------------------------------------------------------------------------------------
# The pipeline
# ---------------------------------------------------------------------------------------------


def work_reduction(m_per_px: float, resolution: float, work_px_per_cell: float = DEFAULT_WORK_PX_PER_CELL) -> int:
    """Integer factor by which a frame is reduced before segmentation (1 = full resolution).

    The largest ``f`` that keeps at least ``work_px_per_cell`` pixels per map cell. An integer
    factor makes the reduction an exact f x f box mean, so pixel edges stay on cell edges and a
    thin wall keeps its share of each cell's area (what the free-cell rule votes on).

    Examples:
        >>> work_reduction(0.001, 0.05), work_reduction(0.0049, 0.05), work_reduction(0.001, 0.05, 0)
        (5, 1, 1)
    """
    if work_px_per_cell <= 0:
        return 1
    return max(1, int(math.floor(resolution / m_per_px / work_px_per_cell + 1e-9)))


def check_fits(image_hw: Tuple[int, int], m_per_px: float, config: GeneratorConfig) -> None:
    """Raise :class:`MapDoesNotFitError` now, before any segmentation, when ``fit="error"`` will.

    The scaled size is known from the scale alone; a frame that cannot fit the canvas is refused
    in microseconds instead of after segmenting it (a 54 MP frame at 1 cm/px is 1800 cells wide).
    """
    if config.fit != "error":
        return
    factor = m_per_px / config.resolution
    size = (max(1, int(round(image_hw[1] * factor))), max(1, int(round(image_hw[0] * factor))))
    if config.yaw != 0.0:
        size = rotation_for_yaw(size, config.yaw)[1]
    cells_h, cells_w = (int(c) for c in config.canvas_cells)
    if size[0] > cells_w or size[1] > cells_h:
        raise MapDoesNotFitError(
            f"the scaled map would be {size[0]}x{size[1]} cells, larger than the {cells_w}x{cells_h} "
            "canvas; pass fit='crop' (--fit crop) to keep its middle, fit='grow' (--fit grow) to "
            "enlarge the canvas, or check the scale")


def _reduce(image: np.ndarray, f: int) -> np.ndarray:
    """The image as f x f box means (the last < f rows/columns dropped: under 1/10 of a cell)."""
    h, w = (image.shape[0] // f) * f, (image.shape[1] // f) * f
    return cv2.resize(image[:h, :w], (w // f, h // f), interpolation=cv2.INTER_AREA)


def generate_map(
    image: np.ndarray,
    config: Optional[GeneratorConfig] = None,
    out_stem: Optional[str] = None,
    *,
    segmenter: Optional[Segmenter] = None,
    debug_dir: Optional[str] = None,
) -> GeneratedMap:
    """Overhead BGR image -> :class:`GeneratedMap`, and map files when ``out_stem`` is given.

    Args:
        image: (H, W, 3) BGR uint8 (grey (H, W) is accepted).
        config: the :class:`GeneratorConfig` (defaults: controlled, auto scale, 0.05 m, 384²).
        out_stem: path without extension; ``<out_stem>.pgm`` and ``<out_stem>.yaml`` are written.
        segmenter: overrides ``config.method`` (a callable image -> bool mask).
        debug_dir: when given, ``<name>_mask.png``, ``<name>_overlay.png`` and ``<name>_map.png``
            are written there (``<name>`` is the stem's base name, or ``map``).

    Raises:
        ValueError: bad image, a scale that cannot be resolved (e.g. no robot found),
            a map that does not fit (``scale.MapDoesNotFitError``), or bad config.
    """
    config = config or GeneratorConfig()
    image = check_bgr(image)
    timings: Dict[str, float] = {}
    # The scale first: it is cheap and fails clearly (no robot found) before a long segmentation.
    start = time.perf_counter()
    estimate = config.scale_source().resolve(image)
    timings["scale_source"] = _lap(start)
    LOG.info("scale %.3f mm/px (%s)", estimate.m_per_px * 1000, estimate.source)
    check_fits(image.shape[:2], estimate.m_per_px, config)

    # Work at the map's needs: a frame with far more pixels per cell than segmentation needs is
    # reduced first, so a 50 MP frame costs about what its map needs, not what the camera gave.
    full = image
    f = work_reduction(estimate.m_per_px, config.resolution, config.work_px_per_cell)
    if f > 1:
        start = time.perf_counter()
        image = _reduce(image, f)
        timings["reduce"] = _lap(start)
        LOG.info("reduced %dx%d to %dx%d (1/%d) to segment at %.1f px per cell", full.shape[1], full.shape[0],
                 image.shape[1], image.shape[0], f, config.resolution / (estimate.m_per_px * f))

    start = time.perf_counter()
    params = config.controlled
    if f > 1 and params.roi_point is not None:
        # The user points in the frame's pixels; the pipeline runs on the reduced image.
        params = dataclasses.replace(params, roi_point=(params.roi_point[0] // f, params.roi_point[1] // f))
    seg = segmenter or make_segmenter(config.method, config.checkpoint, config.fast, params)
    mask = segment(image, seg)
    timings["segment"] = _lap(start)
    LOG.info("segmented %dx%d image (%s): %.1f%% free in %.0f ms", image.shape[1], image.shape[0],
             "injected" if segmenter else config.method, 100.0 * mask.mean(), timings["segment"])

    start = time.perf_counter()
    if estimate.roi is not None and config.clear_robot:
        roi = estimate.roi
        mask = mask.copy()
        # In working pixels, rounded outwards: every pixel the robot touches is floor.
        mask[roi.y // f:-(-(roi.y + roi.height) // f), roi.x // f:-(-(roi.x + roi.width) // f)] = True
    if config.clear_markers:
        mask = clear_marker_bodies(mask, full, f)
    scaled = scale_work_mask(mask, estimate, f, config)
    timings["scale"] = _lap(start)
    LOG.info("resampled to %dx%d cells at %.3f m/cell%s", scaled.size_cells[0], scaled.size_cells[1],
             scaled.resolution, " (cropped)" if scaled.cropped else "")

    result = GeneratedMap(scaled=scaled, mask=mask, scale=estimate, timings_ms=timings, work_scale=f,
                          provenance=provenance(config, estimate, f, injected=segmenter is not None))
    if out_stem is not None:
        start = time.perf_counter()
        result.image_path, result.yaml_path = map_files.write_map(
            out_stem, scaled.grid, scaled.resolution, scaled.origin, image_format=config.image_format,
            provenance=result.provenance)
        timings["write"] = _lap(start)
        LOG.info("wrote %s and %s", result.image_path, result.yaml_path)
    if debug_dir is not None:
        name = os.path.basename(out_stem) if out_stem else "map"
        result.debug_paths = write_debug_images(debug_dir, name, image, result)
        LOG.info("debug images: %s", ", ".join(result.debug_paths))
    timings["total"] = sum(timings.values())
    return result


def scale_work_mask(mask: np.ndarray, estimate: ScaleEstimate, f: int, config: GeneratorConfig) -> ScaledMap:
    """``mask`` (segmented at 1/``f`` of the frame) as the map ``config`` asks for, its pixel
    transform in the frame's own pixels: what :func:`generate_map` serves, and what anything that
    places image points on that map (robot markers) must use."""
    scaled = scale_mask(mask, estimate.m_per_px * f, resolution=config.resolution,
                        canvas_cells=config.canvas_cells, fit=config.fit, yaw=config.yaw,
                        origin=config.origin, free_fraction=config.free_fraction)
    if f > 1:
        # Callers place things by the frame's own pixels: back to them (u_work = u / f).
        to_canvas = scaled.image_to_canvas.copy()
        to_canvas[:, :2] /= f
        scaled = dataclasses.replace(scaled, m_per_px=float(estimate.m_per_px), image_to_canvas=to_canvas)
    return scaled


def clear_marker_bodies(mask: np.ndarray, frame: np.ndarray, f: int = 1, grow: float = 1.25) -> np.ndarray:
    """``mask`` (at 1/``f`` of ``frame``) with every robot marker of ``frame`` marked free, each
    body's rotated rectangle grown by ``grow`` so its dark outline goes too."""
    from nimblenav.mapping.robot_markers import detect_robot_markers  # it builds on this module

    found = detect_robot_markers(frame)
    if not found:
        return mask
    out: np.ndarray = mask.astype(np.uint8)
    for m in found:
        box = cv2.boxPoints(((m.u / f, m.v / f), (m.length_px * grow / f, m.width_px * grow / f),
                             -math.degrees(m.axis)))
        cv2.fillConvexPoly(out, np.round(box).astype(np.int32), 1)
    LOG.info("cleared %d robot marker(s) from the map", len(found))
    return out.astype(bool)


def provenance(config: GeneratorConfig, estimate: ScaleEstimate, work_scale: int = 1,
               injected: bool = False) -> Dict[str, Any]:
    """How the map was made, as written under the map YAML's ``nimblenav:`` key.

    The paper's map and the refined one look alike at a glance; the file must say which it is
    (``map_rule``, ``sigma_rule`` and the σ they gave), with the scale's source, so that a map
    on disk can be traced to the choices that made it. Plain YAML types only.
    """
    doc: Dict[str, Any] = {"method": "injected" if injected else config.method}
    if config.method == "controlled" and not injected:
        p = config.controlled
        doc.update(map_rule=p.map_rule, sigma_rule=p.sigma_rule,
                   sigma=[round(v, 4) for v in p.sigmas()], fast=bool(config.fast), roi_mode=p.roi_mode)
        if p.roi_point is not None:
            doc["roi_point"] = [int(p.roi_point[0]), int(p.roi_point[1])]
        if p.map_rule == "refined":  # the paper's rule has no relative threshold, hole filling or hull
            doc.update(relative_threshold=float(p.relative_threshold), fill_holes_px=p.hole_limit(),
                       roi_hull=bool(p.roi_hull))
        doc.update(dilate_ksize=int(p.dilate_ksize), blur_ksize=int(p.blur_ksize),
                   second_blur_ksize=int(p.second_blur_ksize))
    elif config.method == "unet" and not injected:
        doc["checkpoint"] = os.path.basename(config.checkpoint or "")
    doc.update(scale=estimate.source, m_per_px=float(estimate.m_per_px), work_scale=int(work_scale))
    return doc


def render_overlay(image: np.ndarray, mask: np.ndarray, roi_xywh: Optional[Sequence[int]] = None) -> np.ndarray:
    """The image with free space tinted green and the robot's rectangle drawn in red."""
    overlay = image.copy()
    tint = np.array([0, 255, 0], np.float32)
    overlay[mask] = (0.55 * overlay[mask] + 0.45 * tint).astype(np.uint8)
    if roi_xywh is not None:
        x, y, w, h = (int(v) for v in roi_xywh)
        cv2.rectangle(overlay, (x, y), (x + w - 1, y + h - 1), (0, 0, 255), 2)
    return overlay


def write_debug_images(debug_dir: str, name: str, image: np.ndarray, result: GeneratedMap) -> List[str]:
    """Write the mask (white = free), the overlay and the map image as PNGs; return their paths."""
    roi = result.scale.roi
    f = result.work_scale  # ``image`` is the working image the mask was made from
    images = {
        "mask": np.where(result.mask, 255, 0).astype(np.uint8),
        "overlay": render_overlay(image, result.mask, None if roi is None else
                                  (roi.x // f, roi.y // f, max(1, roi.width // f), max(1, roi.height // f))),
        "map": map_files.grid_to_pgm_pixels(result.scaled.grid),
    }
    paths = []
    for suffix, pixels in images.items():
        ok, encoded = cv2.imencode(".png", pixels)
        if not ok:
            raise ValueError(f"could not encode the {suffix} debug image")
        path = os.path.join(debug_dir, f"{name}_{suffix}.png")
        atomic_write_bytes(path, encoded.tobytes())
        paths.append(path)
    return paths


def _lap(start: float) -> float:
    return (time.perf_counter() - start) * 1000.0
