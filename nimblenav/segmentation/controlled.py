"""The seed paper's hand-crafted pipeline (its §III-A) for controlled overhead scenes: faithful and fast.

Stages, in the paper's order (every parameter in :class:`ControlledParams`, defaults the paper's):

1. dilation of the BGR input with a 5x5 kernel;
2. a 55x55 Gaussian blur of the dilation: the *background* (a smooth estimate of the floor
   brightness with thin dark structure removed);
3. ``|input - background|`` per colour plane;
4. a second 55x55 Gaussian blur of that difference, on every plane;
5. the planes merged (the paper's "concatenation", ``cv2.merge``); Otsu needs one plane, so the
   merged image is taken to grey (``cv2.COLOR_BGR2GRAY``): the *first-step output*;
6. Otsu's threshold on it (the value is reported; the paper found 244 on its frame) -> binary;
7. contours, and the region of interest cut from the Otsu image: the largest external contour,
   the one containing a given point, or none (the whole frame).

σ of the two blurs (``sigma_rule``): the paper prints σ = 0.3·((K−1)·0.5 − 1) (7.8 for K=55);
OpenCV's rule for ``sigmaX=0`` is that **plus 0.8** (8.6). The default is ``'opencv'``: the paper's
code called ``cv2.GaussianBlur(img, (55, 55), 0)``, so 8.6 is what produced its figures and
timings, and the printed formula is an erratum; ``'paper'`` reproduces the formula as printed.

The map (``map_rule``): what the pipeline's output means, measured on generated arenas
(:mod:`nimblenav.scenes.arena`). After Otsu the *white* pixels are walls, board edges and clutter
edges, thickened by the two blurs, and the open floor is black; the largest external contour is
the arena outline. ``'paper'`` takes that literally: free = inside the ROI and below the Otsu
threshold. Its free-space IoU against ground truth is only about 0.82: the blurs widen every
wall by ~2σ on each side, a hard shadow's two edges come out as false walls (the second blur does
*not* remove them at σ ≈ 8.6), and in a deep shadow (×0.4) the *absolute* difference of walls
inside the shadow falls below Otsu's threshold, so walls vanish and the ROI breaks apart.

``'refined'`` (the default) keeps stages 1–2 and decides per pixel against that background: a
pixel is an obstacle where it is darker than its local background by more than
``relative_threshold`` (I < (1 − t)·background, on grey levels). This is

- *shadow invariant*: a shadow scales pixel and background alike, so the ratio does not change;
  at the shadow's edge the background is a blend of lit and shaded floor, so the ratio deviates
  by at most (1 − s)/(1 + s) for a shadow factor s (0.29 at s = 0.55, 0.43 at s = 0.4), and
  only on a 1–2 px line, which the default t = 0.4 rejects or leaves as a hairline;
- *wall-thinning*: the decision is at the wall's own pixels, not a blurred band around it.

Dark blocks wider than the kernel have an interior whose background is itself dark; those
interiors come out as small enclosed holes, so enclosed non-obstacle regions smaller than
``fill_holes_px`` (default K², a patch no robot path can need) are filled. The ROI is then cut
from the obstacle image with the same contour rule: ``'largest'`` is the outer contour of the
largest enclosed free region (the arena inside its outer wall; the room floor outside is not
enclosed), ``'point'`` the outer contour containing ``roi_point``. Stages 3–7 are still computed
by the faithful pipeline (figures, the Otsu threshold, the ``'paper'`` rule).

Fast mode (``fast=True``): the same map from well-understood approximations, agreement measured
by ``bench/controlled_pipeline.py`` and asserted in the tests:

- one grey plane instead of three: the map is decided on grey levels anyway, and the blurs are
  linear, so blur(grey) = grey(blur) exactly; only dilation and ``|·|`` do not commute with the
  grey mix (a difference at strongly coloured edges, i.e. clutter outside the arena);
- each 55x55 blur at 1/``fast_scale`` resolution: an INTER_AREA reduction (a box mean, which
  keeps thin structure's mass), a Gaussian of σ' = sqrt(σ² − (f² − 1)/12)/f there (the box already
  contributed variance (f² − 1)/12), and bilinear enlargement; the background is smooth at
  σ ≈ 8.6 px, so nothing of it is lost;
- the contour work (ROI and hole filling) on the obstacle mask reduced by ``fast_scale`` with a
  max (any-obstacle) pooling, then enlarged; the ROI is trimmed by f − 1 px so that its
  blocky edge stays on the outer wall. Per-pixel decisions stay at full resolution;
- stages not needed by the chosen ``map_rule`` are skipped (``'refined'`` needs no stages 3–6).
"""
from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Dict, List, Optional, Tuple, Union

import cv2
import numpy as np

ImageInput = Union[str, "os.PathLike[str]", np.ndarray]

SIGMA_RULES = ("opencv", "paper")
ROI_MODES = ("largest", "point", "none")
MAP_RULES = ("refined", "paper")


def gaussian_sigma(ksize: int, rule: str = "opencv") -> float:
    """σ of a ``ksize`` Gaussian by OpenCV's rule (σ for sigmaX=0) or the paper's printed formula.

    Examples:
        >>> round(gaussian_sigma(55), 2), round(gaussian_sigma(55, "paper"), 2)
        (8.6, 7.8)
    """
    if rule not in SIGMA_RULES:
        raise ValueError(f"sigma_rule must be one of {SIGMA_RULES}, got {rule!r}")
    sigma = 0.3 * ((ksize - 1) * 0.5 - 1)
    return sigma + 0.8 if rule == "opencv" else sigma


@dataclasses.dataclass(frozen=True)
class ControlledParams:
    """Every knob of the pipeline; defaults are the paper's (stages) or measured (map rule).

    Attributes:
        dilate_ksize: side of the square dilation kernel (paper: 5).
        blur_ksize: side of the first Gaussian kernel (paper: 55), odd.
        second_blur_ksize: side of the second Gaussian kernel (paper: 55), odd.
        sigma_rule: ``'opencv'`` (σ = 8.6 for 55, default, what the paper's code ran) or ``'paper'``.
        sigma: explicit σ overriding the rule for both blurs (None = use the rule).
        roi_mode: ``'largest'``, ``'point'`` (contour containing ``roi_point``) or ``'none'``.
        roi_point: (x, y) pixel for ``roi_mode='point'``.
        map_rule: ``'refined'`` (default) or ``'paper'`` (free = ROI and below Otsu); see module doc.
        relative_threshold: obstacle where pixel < (1 - t) * background (``'refined'``), 0 < t < 1.
        fill_holes_px: enclosed free regions up to this many pixels become obstacles
            (None = blur_ksize²; 0 = off).
        roi_hull: ``'refined'`` only: clip the ROI to the convex hull of the chosen free region
            (controlled arenas are convex; set False for a non-convex arena).
        fast_scale: reduction factor of the fast mode's blurs and contour work (>= 1).
    """

    dilate_ksize: int = 5
    blur_ksize: int = 55
    second_blur_ksize: int = 55
    sigma_rule: str = "opencv"
    sigma: Optional[float] = None
    roi_mode: str = "largest"
    roi_point: Optional[Tuple[int, int]] = None
    map_rule: str = "refined"
    relative_threshold: float = 0.4
    fill_holes_px: Optional[int] = None
    roi_hull: bool = True
    fast_scale: int = 4

    def __post_init__(self) -> None:
        for name in ("blur_ksize", "second_blur_ksize"):
            k = getattr(self, name)
            if not isinstance(k, (int, np.integer)) or k < 1 or k % 2 == 0:
                raise ValueError(f"{name} must be a positive odd integer, got {k!r}")
        if self.dilate_ksize < 1:
            raise ValueError(f"dilate_ksize must be >= 1, got {self.dilate_ksize}")
        if self.sigma_rule not in SIGMA_RULES:
            raise ValueError(f"sigma_rule must be one of {SIGMA_RULES}, got {self.sigma_rule!r}")
        if self.sigma is not None and self.sigma <= 0:
            raise ValueError(f"sigma must be > 0 or None, got {self.sigma}")
        if self.roi_mode not in ROI_MODES:
            raise ValueError(f"roi_mode must be one of {ROI_MODES}, got {self.roi_mode!r}")
        if self.roi_mode == "point" and self.roi_point is None:
            raise ValueError("roi_mode='point' needs roi_point=(x, y)")
        if self.map_rule not in MAP_RULES:
            raise ValueError(f"map_rule must be one of {MAP_RULES}, got {self.map_rule!r}")
        if not 0.0 < self.relative_threshold < 1.0:
            raise ValueError(f"relative_threshold must be in (0, 1), got {self.relative_threshold}")
        if self.fill_holes_px is not None and self.fill_holes_px < 0:
            raise ValueError(f"fill_holes_px must be >= 0 or None, got {self.fill_holes_px}")
        if self.fast_scale < 1:
            raise ValueError(f"fast_scale must be >= 1, got {self.fast_scale}")

    def sigmas(self) -> Tuple[float, float]:
        """σ of the first and second blur."""
        if self.sigma is not None:
            return float(self.sigma), float(self.sigma)
        return gaussian_sigma(self.blur_ksize, self.sigma_rule), gaussian_sigma(self.second_blur_ksize,
                                                                                self.sigma_rule)

    def hole_limit(self) -> int:
        """Largest enclosed free region (px) that is filled as an obstacle."""
        return self.blur_ksize ** 2 if self.fill_holes_px is None else int(self.fill_holes_px)


@dataclasses.dataclass
class ControlledResult:
    """Every stage of one run. Arrays the chosen mode did not compute are None.

    Attributes:
        image: (H, W, 3) uint8 BGR input after conversion (see :func:`as_bgr`).
        dilated: (H, W, 3) uint8, stage 1.
        background: (H, W, 3) uint8 (faithful) or (H, W) uint8 grey (fast), stage 2.
        difference: (H, W, 3) uint8, stage 3 (faithful only).
        first_step: (H, W, 3) uint8, stages 4-5, the blurred difference merged (faithful only).
        otsu_input: (H, W) uint8, grey of ``first_step`` (fast ``'paper'``: from the grey path).
        otsu_threshold: Otsu's threshold (None when the mode skipped stage 6).
        otsu: (H, W) uint8 0/255, white = above threshold (walls, edges).
        otsu_roi: (H, W) bool, the paper's ROI cut from the Otsu image (stage 7).
        obstacles: (H, W) bool, the map rule's obstacle pixels (after hole filling).
        roi: (H, W) bool, the region of interest used for the map.
        free: (H, W) bool, True = free floor inside the ROI.
        params: the parameters used. fast: whether the fast mode ran.
    """

    image: np.ndarray
    dilated: Optional[np.ndarray]
    background: np.ndarray
    difference: Optional[np.ndarray]
    first_step: Optional[np.ndarray]
    otsu_input: Optional[np.ndarray]
    otsu_threshold: Optional[float]
    otsu: Optional[np.ndarray]
    otsu_roi: Optional[np.ndarray]
    obstacles: np.ndarray
    roi: np.ndarray
    free: np.ndarray
    params: ControlledParams
    fast: bool


def load_image(path: Union[str, os.PathLike[str]]) -> np.ndarray:
    """Read an image file unchanged (any depth/channels), with clear errors.

    Raises:
        FileNotFoundError: no such file.
        ValueError: the file exists but OpenCV cannot decode it as an image.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"image file not found: {path!r}")
    # imdecode instead of imread: no stderr noise and non-ASCII paths work.
    data = np.fromfile(path, dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise ValueError(f"{path!r} is not an image OpenCV can decode (PNG, JPEG, PGM, TIFF, ...)")
    return image


def as_bgr(image: ImageInput, min_size: int = 1) -> np.ndarray:
    """Return a contiguous (H, W, 3) uint8 BGR copy of ``image`` (an array or a file path).

    Documented conversions: grey (H, W) or (H, W, 1) is replicated to 3 planes; 4-channel BGRA
    drops alpha; uint16 is scaled to 8 bits (value / 257, so 65535 -> 255); bool becomes 0/255.

    Raises:
        ValueError: empty array, unsupported shape or channel count, or smaller than ``min_size``
            on a side (the pipeline's largest kernel).
        TypeError: an unsupported dtype (float images are ambiguous in range: convert them).
    """
    arr: np.ndarray = image if isinstance(image, np.ndarray) else load_image(image)
    if arr.size == 0:
        raise ValueError(f"image is empty (shape {arr.shape})")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if arr.ndim not in (2, 3) or (arr.ndim == 3 and arr.shape[2] not in (3, 4)):
        raise ValueError(f"expected an (H, W), (H, W, 3) or (H, W, 4) image, got shape {arr.shape}")
    if arr.dtype == np.bool_:
        arr = arr.astype(np.uint8) * 255
    elif arr.dtype == np.uint16:
        arr = ((arr.astype(np.uint32) + 128) // 257).astype(np.uint8)
    elif arr.dtype != np.uint8:
        raise TypeError(f"expected a uint8 or uint16 image, got dtype {arr.dtype}; scale float "
                        "images to 0..255 and convert with .astype(np.uint8)")
    if arr.ndim == 2:
        arr = cv2.cvtColor(arr, cv2.COLOR_GRAY2BGR)
    elif arr.shape[2] == 4:
        arr = cv2.cvtColor(arr, cv2.COLOR_BGRA2BGR)
    height, width = arr.shape[:2]
    if min(height, width) < min_size:
        raise ValueError(f"image is {width}x{height} px, smaller than the {min_size}x{min_size} kernel; "
                         "use a larger image or smaller kernels (ControlledParams)")
    return np.ascontiguousarray(arr)


def _fill_contours(shape: Tuple[int, int], contours: List[np.ndarray]) -> np.ndarray:
    """Boolean mask of the given contours filled (boundary included)."""
    mask = np.zeros(shape, np.uint8)
    if contours:
        cv2.drawContours(mask, contours, -1, 1, thickness=cv2.FILLED)
    return mask.astype(bool)


def _label(mask: np.ndarray, connectivity: int) -> Tuple[np.ndarray, np.ndarray]:
    """Connected components of a uint8 mask (non-zero = member): (labels int32, stats).

    Label 0 is the mask's zero pixels. One linear pass whatever the content: this, not contour
    tracing, is how the ROI functions look at regions, because ``cv2.findContours`` makes one
    Python array per contour and a noisy frame has millions (issue 21: minutes and gigabytes).
    """
    _, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=connectivity, ltype=cv2.CV_32S)
    return labels, stats


def _trace(mask: np.ndarray) -> List[np.ndarray]:
    """Outer contours of a uint8 mask; only ever called on one chosen region (one contour)."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return list(contours)


def _on_border(stats: np.ndarray, shape: Tuple[int, int]) -> np.ndarray:
    """Per label: does the component touch the image border?"""
    x, y = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    return ((x == 0) | (y == 0) | (x + stats[:, cv2.CC_STAT_WIDTH] == shape[1])
            | (y + stats[:, cv2.CC_STAT_HEIGHT] == shape[0]))


def _outside(blocked: np.ndarray) -> np.ndarray:
    """Pixels 4-connected to the image border without crossing ``blocked`` (bool), as bool."""
    labels, stats = _label(np.logical_not(blocked).view(np.uint8), 4)
    lut = _on_border(stats, blocked.shape)
    lut[0] = False  # label 0 is ``blocked`` itself
    return lut[labels]


def _point_pixel(shape: Tuple[int, int], params: ControlledParams, scale: float) -> Optional[Tuple[int, int]]:
    """(row, col) of ``roi_point`` at this resolution, or None when it lies outside the image."""
    x, y = params.roi_point  # type: ignore[misc]
    col, row = int(math.floor(float(x) / scale)), int(math.floor(float(y) / scale))
    if not (0 <= row < shape[0] and 0 <= col < shape[1]):
        return None
    return row, col


def paper_roi(binary: np.ndarray, params: ControlledParams, scale: float = 1.0) -> np.ndarray:
    """Stage 7: the ROI cut from an Otsu image (white = structure) by the paper's contour rule.

    The filled external contour of a white component is that component with every hole in it,
    i.e. a connected (8-) region of "not reachable from the border through black"; the largest
    such region (``'largest'``, by pixel area) or the one holding the point (``'point'``) is the
    ROI. Computed by labelling (linear), not by tracing every contour.
    """
    shape = binary.shape
    if params.roi_mode == "none":
        return np.ones(shape, bool)
    filled = np.logical_not(_outside(binary > 0))
    labels, stats = _label(filled.view(np.uint8), 8)
    if params.roi_mode == "point":
        at = _point_pixel(shape, params, scale)
        chosen = 0 if at is None else int(labels[at])
    else:
        area = stats[1:, cv2.CC_STAT_AREA]
        chosen = 1 + int(np.argmax(area)) if area.size else 0
    if chosen == 0:
        return np.zeros(shape, bool)
    return labels == chosen


def refined_roi(obstacles: np.ndarray, params: ControlledParams, scale: float = 1.0
                ) -> Tuple[np.ndarray, np.ndarray]:
    """ROI and filled small holes from an obstacle mask (uint8 0/1), in a fixed number of linear passes.

    Holes are free regions (4-connected) that do not reach the image border; those up to
    ``hole_limit()`` px (full-resolution px: ``scale`` is the mask's reduction) are filled.
    ``'largest'`` picks the largest region enclosed by an outermost obstacle component (the arena
    inside its outer wall; the room floor outside is not enclosed) and returns that component's
    filled outline; ``'point'`` the enclosed region (or outermost obstacle) holding the point.
    With ``roi_hull`` the outline is clipped to the convex hull of the chosen region.

    The work is four connected-component labellings, a few masks and one contour trace (of the
    chosen region), so time and memory are linear in the pixels whatever the content: a noisy
    frame's millions of specks are never enumerated one by one.

    Returns:
        (roi, small_holes): bool masks at ``obstacles``' resolution.
    """
    shape = obstacles.shape
    limit = params.hole_limit()
    labels, stats = _label(cv2.compare(obstacles, 0, cv2.CMP_EQ), 4)
    border = _on_border(stats, shape)
    border[0] = False  # label 0 = the obstacles
    small_lut = ~border & (stats[:, cv2.CC_STAT_AREA] * (scale * scale) <= limit)
    small_lut[0] = False
    small = small_lut[labels]
    if params.roi_mode == "none":
        return np.ones(shape, bool), small
    outside = border[labels]  # free floor reachable from the border (the room)
    del labels
    blocked = (obstacles > 0) | small
    # Outermost obstacle components: those touching the room (8-adjacent, as obstacles connect)
    # or the border. Islands inside a hole touch neither.
    comp, _ = _label(blocked.view(np.uint8), 8)
    near = cv2.dilate(outside.view(np.uint8), np.ones((3, 3), np.uint8)).view(np.bool_) & blocked
    top_lut = np.zeros(int(comp.max()) + 1, bool)
    top_lut[comp[near]] = True
    for edge in (comp[0], comp[-1], comp[:, 0], comp[:, -1]):
        top_lut[edge] = True
    top_lut[0] = False
    top = top_lut[comp]
    # Each 4-connected region enclosed by outermost components (islands and all) is one hole.
    holes, hstats = _label((~outside & ~top).view(np.uint8), 4)
    if params.roi_mode == "point":
        at = _point_pixel(shape, params, scale)
        if at is None:
            return np.zeros(shape, bool), small
        hole = int(holes[at])
        if hole == 0:
            # On an outermost obstacle: its filled outline (no hull: there is no region to hull);
            # in the room: nothing encloses the point.
            owner = int(comp[at]) if top[at] else 0
            return (np.zeros(shape, bool) if owner == 0 else ~_outside(comp == owner)), small
    else:
        area = hstats[1:, cv2.CC_STAT_AREA] * (scale * scale)
        if not area.size or area.max() <= limit:
            return np.zeros(shape, bool), small
        hole = 1 + int(np.argmax(area))
    region = holes == hole
    # The enclosing component: left of the region's leftmost pixel (a ray to the left leaves the
    # region there and meets the outermost component around it; the region never touches the border).
    col = int(hstats[hole, cv2.CC_STAT_LEFT])
    row = int(np.argmax(region[:, col]))
    roi = ~_outside(comp == comp[row, col - 1])
    if params.roi_hull:
        # Room floor pockets walled in by clutter that touches the outer wall belong to the same
        # outline; the convex hull of the arena's own region excludes them. Grown by one pixel:
        # the hole's outline runs on the wall pixels around the region, as a hole contour does.
        points = np.concatenate(_trace(region.view(np.uint8)))
        hull = _fill_contours(shape, [cv2.convexHull(points)])
        roi &= cv2.dilate(hull.view(np.uint8), np.ones((3, 3), np.uint8)).view(np.bool_)
    return roi, small


def _otsu(gray: np.ndarray) -> Tuple[float, np.ndarray]:
    """Stage 6: Otsu's threshold and the binary image (255 above the threshold)."""
    threshold, binary = cv2.threshold(gray, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    return float(threshold), binary


def _faithful(image: np.ndarray, params: ControlledParams) -> ControlledResult:
    """All stages at full resolution with plain OpenCV calls, as the paper ran them."""
    s1, s2 = params.sigmas()
    k = params.blur_ksize
    dilated = cv2.dilate(image, np.ones((params.dilate_ksize,) * 2, np.uint8))
    background = cv2.GaussianBlur(dilated, (k, k), s1)
    difference = cv2.absdiff(image, background)
    planes = [cv2.GaussianBlur(p, (params.second_blur_ksize,) * 2, s2) for p in cv2.split(difference)]
    first_step = cv2.merge(planes)
    otsu_input = cv2.cvtColor(first_step, cv2.COLOR_BGR2GRAY)
    threshold, otsu = _otsu(otsu_input)
    otsu_roi = paper_roi(otsu, params)
    if params.map_rule == "paper":
        obstacles, roi = otsu > 0, otsu_roi
    else:
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(np.float32)
        bg_grey = cv2.cvtColor(background, cv2.COLOR_BGR2GRAY).astype(np.float32)
        raw = (grey < (1.0 - params.relative_threshold) * bg_grey).astype(np.uint8)
        roi, small = refined_roi(raw, params)
        obstacles = raw.astype(bool) | small
    return ControlledResult(image=image, dilated=dilated, background=background, difference=difference,
                            first_step=first_step, otsu_input=otsu_input, otsu_threshold=threshold,
                            otsu=otsu, otsu_roi=otsu_roi, obstacles=obstacles, roi=roi,
                            free=roi & ~obstacles, params=params, fast=False)


def _reduced_blur(plane: np.ndarray, ksize: int, sigma: float, f: int, enlarge: bool = True) -> np.ndarray:
    """Gaussian blur of ``plane`` computed at 1/f resolution (enlarged back unless ``enlarge=False``)."""
    if f == 1:
        return cv2.GaussianBlur(plane, (ksize, ksize), sigma)
    height, width = plane.shape[:2]
    small = cv2.resize(plane, (max(1, width // f), max(1, height // f)), interpolation=cv2.INTER_AREA)
    sigma_small = math.sqrt(max(sigma * sigma - (f * f - 1) / 12.0, 0.25)) / f
    k_small = 2 * max(1, int(round((ksize // 2) / f))) + 1  # same truncation radius in full-res px
    small = cv2.GaussianBlur(small, (k_small, k_small), sigma_small)
    return _enlarge_grey(small, (height, width)) if enlarge else small


def _enlarge_grey(plane: np.ndarray, shape: Tuple[int, int]) -> np.ndarray:
    """Bilinear enlargement of a reduced plane to ``shape`` (H, W); identity when sizes match."""
    if plane.shape[:2] == tuple(shape):
        return plane
    return cv2.resize(plane, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)


def _enlarge_u8(mask: np.ndarray, shape: Tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour enlargement of a uint8 mask to ``shape`` (H, W)."""
    if mask.shape[:2] == tuple(shape):
        return np.ascontiguousarray(mask)
    return cv2.resize(mask, (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)


def _enlarge(mask: np.ndarray, shape: Tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour enlargement of a bool mask to ``shape`` (H, W)."""
    return cv2.resize(mask.astype(np.uint8), (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST) > 0


def _fast(image: np.ndarray, params: ControlledParams) -> ControlledResult:
    """The approximated pipeline: grey plane, reduced-resolution blurs and contour work."""
    s1, s2 = params.sigmas()
    f = params.fast_scale
    shape = image.shape[:2]
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    dilated = cv2.dilate(grey, np.ones((params.dilate_ksize,) * 2, np.uint8))
    background_small = _reduced_blur(dilated, params.blur_ksize, s1, f, enlarge=False)
    background = _enlarge_grey(background_small, shape)
    otsu_input = threshold = otsu = otsu_roi = None
    small_shape = (max(1, shape[0] // f), max(1, shape[1] // f))
    if params.map_rule == "paper":
        diff = cv2.absdiff(grey, background)
        small = cv2.resize(diff, small_shape[::-1], interpolation=cv2.INTER_AREA)
        k2 = params.second_blur_ksize
        sigma_small = math.sqrt(max(s2 * s2 - (f * f - 1) / 12.0, 0.25)) / f
        small = cv2.GaussianBlur(small, (2 * max(1, int(round((k2 // 2) / f))) + 1,) * 2, sigma_small)
        threshold, otsu_small = _otsu(small)
        otsu_input = cv2.resize(small, shape[::-1], interpolation=cv2.INTER_LINEAR)
        otsu = np.where(otsu_input > threshold, 255, 0).astype(np.uint8)
        otsu_roi = _enlarge(paper_roi(otsu_small, params, scale=f), shape)
        obstacles, roi = otsu > 0, otsu_roi
    else:
        # I < (1 - t) * bg in integers: scale the background once, compare once (0/1 uint8).
        limit_small = cv2.convertScaleAbs(background_small, alpha=1.0 - params.relative_threshold)
        limit = cv2.convertScaleAbs(background, alpha=1.0 - params.relative_threshold)
        raw = cv2.compare(grey, limit, cv2.CMP_LT)
        # Any-obstacle pooling without touching the full mask again: a block holds an obstacle pixel
        # iff its darkest pixel (erosion = min filter) is below the block's limit.
        if f > 1:
            darkest = cv2.erode(grey, np.ones((f, f), np.uint8), anchor=(0, 0))
            darkest = np.ascontiguousarray(darkest[: small_shape[0] * f: f, : small_shape[1] * f: f])
            pooled = cv2.compare(darkest, limit_small, cv2.CMP_LT) // 255
        else:
            pooled = raw // 255
        roi_small, holes_small = refined_roi(pooled, params, scale=f)
        # One enlargement of "inside the ROI and not a filled hole", then the trim: the blocky
        # edge reaches up to f - 1 px past the outer wall (and past filled holes, which lie
        # inside obstacles anyway).
        keep = _enlarge_u8((roi_small & ~holes_small).view(np.uint8), shape)
        if f > 1 and params.roi_mode != "none":
            keep = cv2.erode(keep, np.ones((2 * f - 1,) * 2, np.uint8))
        free = cv2.bitwise_and(keep, cv2.bitwise_not(raw)).view(np.bool_)
        return ControlledResult(image=image, dilated=dilated, background=background, difference=None,
                                first_step=None, otsu_input=None, otsu_threshold=None, otsu=None,
                                otsu_roi=None, obstacles=raw > 0,
                                roi=keep.view(np.bool_), free=free, params=params, fast=True)
    return ControlledResult(image=image, dilated=dilated, background=background, difference=None,
                            first_step=None, otsu_input=otsu_input, otsu_threshold=threshold, otsu=otsu,
                            otsu_roi=otsu_roi, obstacles=obstacles, roi=roi, free=roi & ~obstacles,
                            params=params, fast=True)


def run_pipeline(image: ImageInput, params: Optional[ControlledParams] = None,
                 fast: bool = False) -> ControlledResult:
    """Run the controlled pipeline on a BGR image (or a file path) and return every stage.

    Args:
        image: (H, W, 3) uint8 BGR array, or anything :func:`as_bgr` converts, or a file path.
        params: :class:`ControlledParams` (None = the defaults).
        fast: use the fast approximations (see the module docstring) instead of the faithful stages.

    Returns:
        A :class:`ControlledResult`; ``.free`` is the map, ``.otsu_threshold`` Otsu's value.

    Raises:
        FileNotFoundError, ValueError, TypeError: see :func:`load_image` and :func:`as_bgr`.
    """
    params = ControlledParams() if params is None else params
    if not isinstance(params, ControlledParams):
        raise TypeError(f"params must be a ControlledParams, got {type(params).__name__}")
    bgr = as_bgr(image, min_size=max(params.blur_ksize, params.second_blur_ksize, params.dilate_ksize))
    return _fast(bgr, params) if fast else _faithful(bgr, params)


def free_space(image: ImageInput, params: Optional[ControlledParams] = None, fast: bool = False) -> np.ndarray:
    """Binary map of an overhead controlled scene: (H, W) bool, True = free floor inside the ROI.

    Examples:
        >>> from nimblenav.scenes.arena import make_arena_scene
        >>> scene = make_arena_scene(640, 384, seed=3)
        >>> mask = free_space(scene.image)
        >>> mask.shape, mask.dtype
        ((384, 640), dtype('bool'))
    """
    return run_pipeline(image, params, fast).free


def agreement(a: np.ndarray, b: np.ndarray) -> Tuple[float, float]:
    """(pixel agreement, IoU of the True class) of two bool masks of the same shape."""
    if a.shape != b.shape:
        raise ValueError(f"masks differ in shape: {a.shape} vs {b.shape}")
    union = int(np.count_nonzero(a | b))
    iou = float(np.count_nonzero(a & b)) / union if union else 1.0
    return float(np.mean(a == b)), iou


def describe(result: ControlledResult) -> Dict[str, Any]:
    """Small JSON-able summary of a run (threshold, σ, areas) for logs and the CLI."""
    s1, s2 = result.params.sigmas()
    out: Dict[str, Any] = {"fast": result.fast, "sigma": [round(s1, 3), round(s2, 3)],
                           "otsu_threshold": result.otsu_threshold, "map_rule": result.params.map_rule,
                           "free_fraction": round(float(result.free.mean()), 4),
                           "roi_fraction": round(float(result.roi.mean()), 4)}
    return out
