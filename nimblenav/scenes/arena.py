"""Seeded controlled scenes like the seed paper's: a maze arena seen from above in a cluttered room.

What a generated frame contains (all drawn from one seed, all sizes physical, in metres):

- a textured room floor (wooden planks) with clutter around the arena: boxes, furniture
  tops, cables, small objects in varied colours;
- a bright arena board (a rotated square, ``arena_size_m`` across) fenced by a dark outer wall,
  with a maze of thin dark walls (a random perfect maze over ``maze_cells`` x ``maze_cells``
  cells, with a few walls knocked out to make loops) and a few solid obstacle blocks;
- optionally a TurtleBot-sized marker: an axis-aligned dark rectangle 0.178 m x 0.138 m
  (TurtleBot3 Burger), so that the paper's scale rule (the marker box's longest side is
  0.178 m) holds exactly; or, with ``robots=``, several such markers at given or random poses
  (any heading), each optionally with a coloured top plate and a light nose dot at its front
  (:class:`RobotMarkerSpec`), their exact poses returned in ``ArenaScene.robots``;
- a hard shadow (a band with a 1-2 px penumbra, intensity x ``shadow_strength``) across
  the arena, a smooth lighting gradient, a slight optical blur and Gaussian sensor noise.

Ground truth is rasterised from the very masks the image is painted from, so it is exact:
``free`` is True on arena floor where a robot may drive (inside the outer wall, not on a
wall, an obstacle or the marker). The marker is *not* free: it is an object the camera sees
(the robot itself); a map maker that wants the robot's own cell free clears ``marker_box``.

Scale: the arena is drawn ``arena_fraction`` of the image's shorter side across, so
``metres_per_pixel = arena_size_m / that``; at the defaults (3 m arena, 1280x768 frame)
that is about 5 mm/px, the marker is about 36 px long, and the whole frame is about
6.5 m x 3.9 m: 130 x 78 cells at 0.05 m/cell, well inside a 384 x 384 map canvas.
"""
from __future__ import annotations

import dataclasses
import math
from typing import List, Optional, Sequence, Tuple, Union

import cv2
import numpy as np

#: TurtleBot3 Burger footprint seen from above (m): longest side, shorter side.
TURTLEBOT_LENGTH_M = 0.178
TURTLEBOT_WIDTH_M = 0.138
#: The plain marker's top plate (BGR), and the grey a coloured plate is dimmed to: the plate must
#: stay darker than 0.6 x the board so that the marker is one dark blob (scale.dark_blobs).
PLATE_BGR = (90, 90, 95)
PLATE_GREY = 100.0
#: The nose dot (BGR): light, at ``NOSE_OFFSET_M`` ahead of the centre, ``NOSE_RADIUS_M`` across:
#: inside the body (half-length 0.069 m), so the marker keeps its rectangle.
NOSE_BGR = (235, 235, 235)
NOSE_OFFSET_M = 0.048
NOSE_RADIUS_M = 0.012
#: The top plate's radius (m).
PLATE_RADIUS_M = 0.05


@dataclasses.dataclass(frozen=True)
class RobotMarkerSpec:
    """One robot marker to paint (see ``make_arena_scene(robots=...)``).

    Attributes:
        pose: ``(u, v, heading)``: the centre in continuous image pixels and the heading in the
            image (rad, counter-clockwise on screen, 0 = towards +u, i.e. image right); None =
            the centre of a free maze cell, with a random heading.
        colour: RGB 0-255 of the top plate (dimmed to the plain plate's brightness so the
            marker stays dark; its hue is kept), or None for the plain grey plate.
        nose: paint a light dot at the front, so the heading is not ambiguous by 180°.
    """

    pose: Optional[Tuple[float, float, float]] = None
    colour: Optional[Tuple[int, int, int]] = None
    nose: bool = False


@dataclasses.dataclass(frozen=True)
class PaintedRobot:
    """Ground truth of one painted marker.

    Attributes:
        u, v: the marker's centre in continuous image pixels.
        heading: its heading in the image (rad, counter-clockwise on screen, 0 = image right).
            A marker without ``nose`` looks the same at ``heading + pi``.
        colour: the requested RGB plate colour, or None (plain plate).
        nose: whether the nose dot was painted.
        corners: (4, 2) float pixel corners of the body (the Burger's 0.138 m length along
            ``heading``, its 0.178 m width across).
    """

    u: float
    v: float
    heading: float
    colour: Optional[Tuple[int, int, int]]
    nose: bool
    corners: np.ndarray


@dataclasses.dataclass
class ArenaScene:
    """One generated overhead frame with its exact ground truth.

    Attributes:
        image: (H, W, 3) uint8 BGR picture.
        free: (H, W) bool, True where a ground robot may drive (arena floor only).
        arena_mask: (H, W) bool, the arena region: board plus its outer wall.
        wall_mask: (H, W) bool, maze walls, outer wall and obstacle blocks.
        shadow_mask: (H, W) bool, pixels inside the hard shadow.
        marker_box: (x, y, w, h) pixels of the TurtleBot-sized marker, or None.
        marker_mask: (H, W) bool, the marker's pixels (all False without a marker).
        metres_per_pixel: ground size of one pixel (m/px).
        arena_size_m: the arena's side length (m).
        arena_corners: (4, 2) float pixel coordinates of the arena's outer corners.
        seed: the seed the scene was drawn from.
        robots: every painted marker's exact pose (:class:`PaintedRobot`): the default single
            marker too (axis-aligned, no nose); empty without a marker.
    """

    image: np.ndarray
    free: np.ndarray
    arena_mask: np.ndarray
    wall_mask: np.ndarray
    shadow_mask: np.ndarray
    marker_box: Optional[Tuple[int, int, int, int]]
    marker_mask: np.ndarray
    metres_per_pixel: float
    arena_size_m: float
    arena_corners: np.ndarray
    seed: int
    robots: List[PaintedRobot] = dataclasses.field(default_factory=list)

    @property
    def marker_length_m(self) -> float:
        """Real-world length of the marker's longest side (the TurtleBot's, 0.178 m)."""
        return TURTLEBOT_LENGTH_M


def _maze_walls(cells: int, rng: np.random.Generator, loops: float) -> List[Tuple[int, int, int, int]]:
    """Interior walls of a random perfect maze (depth-first), with a fraction ``loops`` removed.

    Returns wall segments as grid-corner coordinates (x0, y0, x1, y1), corners 0..cells.
    """
    visited = np.zeros((cells, cells), bool)
    # Walls between horizontally adjacent cells (vertical segments) and vertically adjacent ones.
    vert = np.ones((cells, cells - 1), bool)
    horiz = np.ones((cells - 1, cells), bool)
    stack = [(int(rng.integers(cells)), int(rng.integers(cells)))]
    visited[stack[0]] = True
    while stack:
        r, c = stack[-1]
        options = [(r + dr, c + dc) for dr, dc in ((0, 1), (0, -1), (1, 0), (-1, 0))
                   if 0 <= r + dr < cells and 0 <= c + dc < cells and not visited[r + dr, c + dc]]
        if not options:
            stack.pop()
            continue
        nr, nc = options[int(rng.integers(len(options)))]
        if nr == r:
            vert[r, min(c, nc)] = False
        else:
            horiz[min(r, nr), c] = False
        visited[nr, nc] = True
        stack.append((nr, nc))
    # Knock out some remaining walls: loops make a friendlier arena and more free space.
    for wall in (vert, horiz):
        knock = rng.random(wall.shape) < loops
        wall &= ~knock
    segments = [(c + 1, r, c + 1, r + 1) for r, c in zip(*np.nonzero(vert))]
    segments += [(c, r + 1, c + 1, r + 1) for r, c in zip(*np.nonzero(horiz))]
    return segments


def _fill(shape: Tuple[int, int], polygon: np.ndarray) -> np.ndarray:
    """Boolean mask of a filled polygon given in float pixel coordinates."""
    mask = np.zeros(shape, np.uint8)
    cv2.fillPoly(mask, [np.round(polygon * 16).astype(np.int32)], 1, cv2.LINE_8, shift=4)
    return mask.astype(bool)


def _dilate_disc(mask: np.ndarray, radius: int) -> np.ndarray:
    """``mask`` dilated by OpenCV's elliptical (2r+1)² kernel, pixel for pixel, in O(rows x r + pixels).

    ``cv2.dilate`` with that kernel costs O(pixels x r): 49 s for the clutter margin of a 20 MP
    frame (r = 300 px). A convex mask such as the arena has one run per row, and the dilation of
    a row run by a kernel row is a longer run; all of them go into a per-row difference array.
    A mask with several runs in a row falls back to ``cv2.dilate``.
    """
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1,) * 2)
    height, width = mask.shape
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0 or radius == 0:
        return mask.copy()
    left = np.argmax(mask[rows], axis=1)
    right = width - 1 - np.argmax(mask[rows, ::-1], axis=1)
    if not np.array_equal(mask[rows].sum(axis=1), right - left + 1):
        return cv2.dilate(mask.astype(np.uint8), kernel).astype(bool)
    half = kernel.sum(axis=1).astype(np.int64) // 2  # kernel row i is a centred run of 2 * half[i] + 1
    out_rows = (rows[:, None] + np.arange(-radius, radius + 1)[None, :]).ravel()
    start = (left[:, None] - half[None, :]).ravel()
    end = (right[:, None] + half[None, :]).ravel()
    keep = (out_rows >= 0) & (out_rows < height)
    diff = np.zeros((height, width + 1), np.int32)
    np.add.at(diff, (out_rows[keep], np.clip(start[keep], 0, width)), 1)
    np.add.at(diff, (out_rows[keep], np.clip(end[keep] + 1, 0, width)), -1)
    return np.cumsum(diff, axis=1)[:, :width] > 0


def _wood_floor(height: int, width: int, mpp: float, rng: np.random.Generator) -> np.ndarray:
    """Room floor: wooden planks (about 0.15 m wide) with grain, seams and per-plank tint."""
    base = np.array([60, 100, 140], np.float32) * rng.uniform(0.8, 1.1)  # BGR brown
    plank_px = max(4, int(round(0.15 / mpp)))
    ys = np.arange(height)
    plank_id = ys // plank_px
    tint = rng.uniform(0.8, 1.15, size=plank_id.max() + 1).astype(np.float32)
    floor = np.empty((height, width, 3), np.float32)
    floor[:] = base
    floor *= tint[plank_id][:, None, None]
    grain = cv2.GaussianBlur(rng.normal(0, 1, (height, width)).astype(np.float32), (0, 0), 1.0, sigmaY=6.0)
    floor *= (1 + 0.08 * grain)[..., None]
    floor[(ys % plank_px) < 2] *= 0.55  # seams between planks
    return floor


def _clutter(floor: np.ndarray, keep_out: np.ndarray, mpp: float, count: int,
             rng: np.random.Generator) -> None:
    """Paint room clutter (boxes, furniture, cables, small items) outside ``keep_out``, in place."""
    height, width = keep_out.shape
    for _ in range(count):
        colour = rng.uniform(20, 240, size=3).astype(np.float32)
        layer = np.zeros((height, width), np.uint8)
        kind = rng.choice(["box", "disc", "cable", "box"])
        cx, cy = rng.uniform(0, width), rng.uniform(0, height)
        if kind == "box":
            size = rng.uniform(0.15, 0.7, size=2) / mpp
            rect = ((cx, cy), (float(size[0]), float(size[1])), float(rng.uniform(0, 180)))
            cv2.fillPoly(layer, [np.round(cv2.boxPoints(rect)).astype(np.int32)], 1)
        elif kind == "disc":
            cv2.circle(layer, (int(cx), int(cy)), int(rng.uniform(0.05, 0.3) / mpp), 1, -1)
        else:
            pts = np.cumsum(rng.normal(0, 0.25 / mpp, size=(6, 2)), axis=0) + (cx, cy)
            cv2.polylines(layer, [pts.astype(np.int32)], False, 1, max(2, int(0.012 / mpp)))
        layer = layer.astype(bool) & ~keep_out
        floor[layer] = colour * rng.uniform(0.85, 1.0)


def _shadow_polygon(corners: np.ndarray, width: int, height: int, rng: np.random.Generator) -> np.ndarray:
    """A band that crosses the arena: two parallel lines at a random angle through its middle part."""
    centre = corners.mean(axis=0)
    side = float(np.linalg.norm(corners[1] - corners[0]))
    angle = rng.uniform(0, np.pi)
    direction = np.array([np.cos(angle), np.sin(angle)])
    normal = np.array([-direction[1], direction[0]])
    offset = rng.uniform(-0.2, 0.2) * side
    half = rng.uniform(0.12, 0.22) * side
    reach = 2.0 * (width + height)
    a = centre + normal * (offset - half)
    b = centre + normal * (offset + half)
    return np.array([a - direction * reach, a + direction * reach, b + direction * reach, b - direction * reach])


def _robot_specs(robots: Union[int, Sequence[RobotMarkerSpec]]) -> List[RobotMarkerSpec]:
    """``robots=`` as a list of specs (a count means that many plain markers in free cells)."""
    if isinstance(robots, bool):
        raise TypeError("robots must be a count or a list of RobotMarkerSpec, got a bool")
    if isinstance(robots, int):
        if robots < 0:
            raise ValueError(f"robots must be >= 0, got {robots}")
        return [RobotMarkerSpec() for _ in range(robots)]
    specs = list(robots)
    for i, spec in enumerate(specs):
        if not isinstance(spec, RobotMarkerSpec):
            raise TypeError(f"robots[{i}] must be a RobotMarkerSpec, got {spec!r}")
        if spec.pose is not None and (len(spec.pose) != 3 or not all(math.isfinite(float(v)) for v in spec.pose)):
            raise ValueError(f"robots[{i}].pose must be finite (u, v, heading), got {spec.pose!r}")
    return specs


def _place_robots(specs: Sequence[RobotMarkerSpec], free_centres: Sequence[Tuple[float, float]], mpp: float,
                  rng: np.random.Generator, where: str) -> List[PaintedRobot]:
    """Each spec's pose: its own, or the next free cell's centre with a random heading."""
    spare = iter(free_centres)
    painted = []
    for spec in specs:
        if spec.pose is None:
            centre = next(spare, None)
            if centre is None:
                raise ValueError(f"{len(specs)} robots need more free maze cells than {where}; "
                                 "give poses, fewer robots or a larger maze_cells")
            u, v, heading = float(centre[0]), float(centre[1]), float(rng.uniform(-np.pi, np.pi))
        else:
            u, v, heading = (float(x) for x in spec.pose)
        painted.append(PaintedRobot(u, v, heading, spec.colour, spec.nose, _body_corners(u, v, heading, mpp)))
    return painted


def _body_corners(u: float, v: float, heading: float, mpp: float) -> np.ndarray:
    """The body's corners (continuous px): length 0.138 m along ``heading``, width 0.178 m across."""
    # Image rows point down, so the heading's on-screen direction is (cos, -sin).
    forward = np.array([math.cos(heading), -math.sin(heading)]) * (TURTLEBOT_WIDTH_M / mpp / 2.0)
    left = np.array([-math.sin(heading), -math.cos(heading)]) * (TURTLEBOT_LENGTH_M / mpp / 2.0)
    centre = np.array([u, v])
    return np.array([centre + forward + left, centre + forward - left, centre - forward - left,
                     centre - forward + left])


def plate_bgr(colour: Optional[Tuple[int, int, int]]) -> Tuple[float, float, float]:
    """The top plate's BGR for an RGB ``colour``: its hue kept, dimmed to ``PLATE_GREY``."""
    if colour is None:
        return (float(PLATE_BGR[0]), float(PLATE_BGR[1]), float(PLATE_BGR[2]))
    red, green, blue = (float(c) for c in colour)
    grey = max(0.299 * red + 0.587 * green + 0.114 * blue, 1.0)
    k = PLATE_GREY / grey
    return (min(blue * k, 255.0), min(green * k, 255.0), min(red * k, 255.0))


def _disc(shape: Tuple[int, int], u: float, v: float, radius: float) -> np.ndarray:
    """Pixels whose centre lies in the disc at continuous ``(u, v)`` (exact, sub-pixel)."""
    mask = np.zeros(shape, bool)
    x0, y0 = max(int(math.floor(u - radius)), 0), max(int(math.floor(v - radius)), 0)
    x1, y1 = min(int(math.ceil(u + radius)) + 1, shape[1]), min(int(math.ceil(v + radius)) + 1, shape[0])
    if x1 > x0 and y1 > y0:
        yy, xx = np.mgrid[y0:y1, x0:x1]
        mask[y0:y1, x0:x1] = np.hypot(xx + 0.5 - u, yy + 0.5 - v) <= radius
    return mask


def _body_mask(shape: Tuple[int, int], robot: PaintedRobot) -> np.ndarray:
    """Pixels whose centre lies in the body's rectangle: exactly its size on average (``cv2.fillPoly``
    also takes the pixels the outline touches, a turned marker ~1 px larger, which would bias the
    markers' scale)."""
    low = np.maximum(np.floor(robot.corners.min(axis=0)).astype(int), 0)
    high = np.minimum(np.ceil(robot.corners.max(axis=0)).astype(int), (shape[1], shape[0]))
    mask = np.zeros(shape, bool)
    if (high <= low).any():
        return mask
    yy, xx = np.mgrid[low[1]:high[1], low[0]:high[0]]
    du, dv = xx + 0.5 - robot.u, yy + 0.5 - robot.v
    c, s = math.cos(robot.heading), math.sin(robot.heading)
    along = du * c - dv * s  # along the heading (image rows point down)
    across = -du * s - dv * c
    half_l = float(np.linalg.norm(robot.corners[0] - robot.corners[3])) / 2.0
    half_w = float(np.linalg.norm(robot.corners[0] - robot.corners[1])) / 2.0
    mask[low[1]:high[1], low[0]:high[0]] = (np.abs(along) <= half_l) & (np.abs(across) <= half_w)
    return mask


def _default_marker(shape: Tuple[int, int], centre: Tuple[float, float], mpp: float, rng: np.random.Generator
                    ) -> Tuple[np.ndarray, Tuple[int, int, int, int], PaintedRobot]:
    """The single default marker: axis-aligned box about ``centre``, its long side across or along."""
    mx, my = centre
    long_px, short_px = TURTLEBOT_LENGTH_M / mpp, TURTLEBOT_WIDTH_M / mpp
    w, h = (long_px, short_px) if rng.random() < 0.5 else (short_px, long_px)
    x, y = int(round(mx - w / 2)), int(round(my - h / 2))
    box = (x, y, int(round(w)), int(round(h)))
    mask = np.zeros(shape, bool)
    mask[max(0, y):y + box[3], max(0, x):x + box[2]] = True
    # The Burger's length (0.138 m, its forward axis) is the box's short side.
    heading = 0.0 if box[2] <= box[3] else np.pi / 2
    corners = np.array([[x, y], [x + box[2], y], [x + box[2], y + box[3]], [x, y + box[3]]], float)
    return mask, box, PaintedRobot(x + box[2] / 2.0, y + box[3] / 2.0, heading, None, False, corners)


def _robots_mask(shape: Tuple[int, int], painted: Sequence[PaintedRobot]
                 ) -> Tuple[np.ndarray, Optional[Tuple[int, int, int, int]]]:
    """The markers' pixels, and the first one's bounding box (``ArenaScene.marker_box``)."""
    mask = np.zeros(shape, bool)
    for robot in painted:
        mask |= _body_mask(shape, robot)
    if not painted:
        return mask, None
    low = np.floor(painted[0].corners.min(axis=0)).astype(int)
    high = np.ceil(painted[0].corners.max(axis=0)).astype(int)
    return mask, (int(low[0]), int(low[1]), int(high[0] - low[0]), int(high[1] - low[1]))


def _paint_markers(img: np.ndarray, painted: Sequence[PaintedRobot], marker_mask: np.ndarray,
                   plate_centre: Optional[Tuple[float, float]], mpp: float) -> None:
    """Paint the markers in place: the default one (``plate_centre`` given) as it always was, or each
    of ``painted`` with its dark body, (coloured) top plate, and the nose dot where asked."""
    shape = img.shape[:2]
    if plate_centre is not None:
        img[marker_mask] = (35, 35, 35)
        # Top plate and wheel hints: a lighter disc inside the dark body, like a Burger from above.
        body = np.zeros(shape, np.uint8)
        cv2.circle(body, (int(plate_centre[0]), int(plate_centre[1])), max(1, int(0.05 / mpp)), 1, -1)
        img[body.astype(bool) & marker_mask] = PLATE_BGR
        return
    for robot in painted:
        body = _body_mask(shape, robot)
        img[body] = (35, 35, 35)
        img[body & _disc(shape, robot.u, robot.v, PLATE_RADIUS_M / mpp)] = plate_bgr(robot.colour)
        if robot.nose:
            nu = robot.u + math.cos(robot.heading) * NOSE_OFFSET_M / mpp
            nv = robot.v - math.sin(robot.heading) * NOSE_OFFSET_M / mpp
            img[body & _disc(shape, nu, nv, NOSE_RADIUS_M / mpp)] = NOSE_BGR


def make_arena_scene(width: int = 1280, height: int = 768, seed: int = 0, shadow: bool = True,
                     marker: bool = True, *, arena_size_m: float = 3.0, arena_fraction: float = 0.8,
                     maze_cells: int = 5, loops: float = 0.25, wall_thickness_m: float = 0.02,
                     border_thickness_m: float = 0.03, obstacles: int = 2, clutter: int = 40,
                     clutter_margin_m: float = 0.3, shadow_strength: float = 0.55,
                     gradient: float = 0.25, noise_sigma: float = 4.0,
                     blur_sigma_px: float = 0.7,
                     robots: Union[None, int, Sequence[RobotMarkerSpec]] = None) -> ArenaScene:
    """Draw one controlled overhead scene and its exact ground truth (see the module docstring).

    Args:
        width, height: frame size in pixels (each at least 64).
        seed: seed of every random choice; the same arguments give the same scene.
        shadow: cast the hard shadow band across the arena.
        marker: place the TurtleBot-sized marker in a free maze cell.
        arena_size_m: arena side (m). arena_fraction: its share of the shorter image side.
        maze_cells: maze grid size per side (corridors ``arena_size_m / maze_cells`` wide).
        loops: fraction of remaining maze walls knocked out after carving.
        wall_thickness_m, border_thickness_m: maze wall and outer wall thickness (m).
        obstacles: solid blocks placed in maze cells. clutter: room objects around the arena.
        clutter_margin_m: clear floor kept between the arena and the clutter (a controlled scene).
        shadow_strength: intensity factor inside the shadow (0 < s <= 1; 1 = no shadow).
        gradient: peak-to-peak relative amplitude of the linear lighting gradient.
        noise_sigma: Gaussian sensor noise (grey levels). blur_sigma_px: optical blur (px, 0 = none).
        robots: paint these robot markers instead of the single default one (``marker`` is then
            ignored): a list of :class:`RobotMarkerSpec`, or a count of plain markers in free
            maze cells at random headings. Specs without a pose take free maze cells (distinct
            from each other and from the obstacles). Their poses are in ``ArenaScene.robots``.

    Returns:
        The :class:`ArenaScene`.

    Raises:
        ValueError: on a frame too small or a parameter out of range.

    Examples:
        >>> scene = make_arena_scene(640, 384, seed=1)
        >>> scene.image.shape, scene.free.dtype
        ((384, 640, 3), dtype('bool'))
    """
    if width < 64 or height < 64:
        raise ValueError(f"scene size must be at least 64x64 px, got {width}x{height}")
    if not 0.2 <= arena_fraction <= 1.0:
        raise ValueError(f"arena_fraction must be in [0.2, 1], got {arena_fraction}")
    if not 0.0 < shadow_strength <= 1.0:
        raise ValueError(f"shadow_strength must be in (0, 1], got {shadow_strength}")
    if maze_cells < 1:
        raise ValueError(f"maze_cells must be >= 1, got {maze_cells}")
    rng = np.random.default_rng(seed)
    shape = (height, width)
    side_px = arena_fraction * min(width, height)
    mpp = arena_size_m / side_px

    # Arena pose: small rotation, centre jittered but fully inside the frame.
    angle = np.deg2rad(rng.uniform(-8, 8))
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    reach = side_px / 2 * (abs(np.cos(angle)) + abs(np.sin(angle)))
    centre = np.array([rng.uniform(reach, width - reach) if width > 2 * reach else width / 2,
                       rng.uniform(reach, height - reach) if height > 2 * reach else height / 2])

    def to_px(uv: np.ndarray) -> np.ndarray:
        """Arena coordinates in [0, 1]^2 -> image pixels."""
        return (np.atleast_2d(uv) - 0.5) * side_px @ rot.T + centre

    corners = to_px(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float))
    arena = _fill(shape, corners)
    border = max(1.0, border_thickness_m / mpp) / side_px
    inner = _fill(shape, to_px(np.array([[border, border], [1 - border, border],
                                         [1 - border, 1 - border], [border, 1 - border]])))
    walls = arena & ~inner

    # Maze walls as thick lines between grid corners (sub-pixel endpoints via shift).
    wall_layer = np.zeros(shape, np.uint8)
    thick = max(1, int(round(wall_thickness_m / mpp)))
    for x0, y0, x1, y1 in _maze_walls(maze_cells, rng, loops):
        p0, p1 = to_px(np.array([[x0, y0], [x1, y1]], float) / maze_cells)
        cv2.line(wall_layer, tuple(np.round(p0 * 16).astype(int)), tuple(np.round(p1 * 16).astype(int)),
                 1, thick, cv2.LINE_8, shift=4)
    walls |= wall_layer.astype(bool) & arena

    # Obstacle blocks and the marker go into distinct random cells, away from cell walls.
    cells = rng.permutation(maze_cells * maze_cells)
    cell = 1.0 / maze_cells
    for k in range(min(obstacles, len(cells) - 1)):
        r, c = divmod(int(cells[k]), maze_cells)
        half = rng.uniform(0.12, 0.22) * cell
        u, v = (c + 0.5) * cell, (r + 0.5) * cell
        walls |= _fill(shape, to_px(np.array([[u - half, v - half], [u + half, v - half],
                                              [u + half, v + half], [u - half, v + half]])))
    marker_mask = np.zeros(shape, bool)
    marker_box: Optional[Tuple[int, int, int, int]] = None
    painted: List[PaintedRobot] = []
    plate_centre: Optional[Tuple[float, float]] = None
    if robots is not None:
        spare = [int(i) for i in cells[min(obstacles, len(cells) - 1):][::-1]]  # the cells the obstacles left
        centres = [tuple(to_px(np.array([(i % maze_cells + 0.5) * cell, (i // maze_cells + 0.5) * cell]))[0])
                   for i in spare]
        painted = _place_robots(_robot_specs(robots), centres, mpp, rng,
                                f"the {maze_cells}x{maze_cells} maze has after {obstacles} obstacles")
        marker_mask, marker_box = _robots_mask(shape, painted)
    elif marker:
        r, c = divmod(int(cells[-1]), maze_cells)
        plate_centre = tuple(to_px(np.array([(c + 0.5) * cell, (r + 0.5) * cell]))[0])
        marker_mask, marker_box, robot = _default_marker(shape, plate_centre, mpp, rng)
        painted.append(robot)

    # Paint: room floor + clutter, board, walls, marker; then light, shadow, optics, noise.
    keep_out = _dilate_disc(arena, int(clutter_margin_m / mpp))
    img = _wood_floor(height, width, mpp, rng)
    _clutter(img, keep_out, mpp, clutter, rng)
    board = np.array([225, 228, 230], np.float32) * rng.uniform(0.95, 1.05, size=3).astype(np.float32)
    img[arena] = board
    img[walls] = np.array([45, 45, 50], np.float32) * rng.uniform(0.7, 1.3)
    _paint_markers(img, painted, marker_mask, plate_centre, mpp)

    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    g_angle = rng.uniform(0, 2 * np.pi)
    ramp = (np.cos(g_angle) * xx / width + np.sin(g_angle) * yy / height)
    ramp = (ramp - ramp.min()) / max(float(np.ptp(ramp)), 1e-6) - 0.5
    light = 1.0 + gradient * ramp
    shadow_mask = np.zeros(shape, bool)
    if shadow and shadow_strength < 1.0:
        shadow_mask = _fill(shape, _shadow_polygon(corners, width, height, rng))
        shade = np.where(shadow_mask, shadow_strength, 1.0).astype(np.float32)
        light = light * cv2.GaussianBlur(shade, (0, 0), 0.8)  # hard shadow: ~1-2 px penumbra
    img *= light[..., None]
    if blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma_px)
    img += rng.normal(0, noise_sigma, img.shape).astype(np.float32)
    image = np.clip(np.round(img), 0, 255).astype(np.uint8)

    free = inner & ~walls & ~marker_mask
    return ArenaScene(image=image, free=free, arena_mask=arena, wall_mask=walls, shadow_mask=shadow_mask,
                      marker_box=marker_box, marker_mask=marker_mask, metres_per_pixel=float(mpp),
                      arena_size_m=float(arena_size_m), arena_corners=corners, seed=int(seed),
                      robots=painted)
