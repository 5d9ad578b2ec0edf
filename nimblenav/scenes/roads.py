"""Seeded aerial road scenes in the style of Massachusetts Roads tiles, with exact ground truth.

Why: the real dataset (Mnih 2013) cannot be downloaded here, yet the U-Net needs data for tests,
demos and a smoke-level training run. The scenes imitate what makes that dataset hard at its
1 m/px ground sample distance:

- a road network: major curved roads crossing the tile, a rotated residential grid with bent
  streets, intersections, dead ends with cul-de-sacs, a winding rural lane; residential streets
  6-10 px wide, major roads 10-18 px, the odd highway 18-26 px (metres at 1 m/px);
- textured ground (fields, forest, bare soil) from multi-octave noise;
- hard negatives: roofs beside the streets, driveways and parking lots (asphalt that is *not*
  road in OSM-derived labels);
- occlusions: tree canopies and their shadows over the roads (the road stays road underneath,
  as in Mnih's labels, which come from OSM centrelines, not from what is visible);
- sensor effects: blur, noise, brightness and colour jitter.

Ground truth: ``road`` is the road surface (what a ground robot may drive on, occluded parts
included); ``centerline`` is the Mnih-style label, the centrelines drawn 7 px thick.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import List, Sequence, Tuple

import cv2
import numpy as np

#: Mnih's labels rasterise OSM centrelines with a 7-pixel line (no smoothing).
MNIH_LABEL_WIDTH_PX = 7


@dataclass
class RoadSegment:
    """One road as drawn: a polyline (N x 2, x/y in pixels) and its width in pixels."""

    points: np.ndarray
    width: int
    kind: str  # "major", "highway", "street" or "lane"


@dataclass
class RoadScene:
    """A generated aerial tile and its ground truth.

    Attributes:
        image: BGR uint8, H x W x 3.
        road: bool H x W, the road surface (True = road = free for a ground robot).
        centerline: bool H x W, Mnih-style label (centrelines 7 px thick, whatever the road's
            real width, as in the Massachusetts labels).
        occluded: bool H x W, road pixels hidden under tree canopy in ``image``.
        roads: the road polylines and widths.
        seed: the seed that reproduces this scene.
        resolution_m: ground sample distance, metres per pixel.
    """

    image: np.ndarray
    road: np.ndarray
    centerline: np.ndarray
    occluded: np.ndarray
    roads: List[RoadSegment] = field(default_factory=list)
    seed: int = 0
    resolution_m: float = 1.0

    @property
    def free(self) -> np.ndarray:
        """Alias of :attr:`road`, so road and arena scenes share the ``.free`` name."""
        return self.road


# ------------------------------------------------------------------------------------------
# noise and colour helpers


def _fractal_noise(rng: np.random.Generator, h: int, w: int, base: float, octaves: int = 4) -> np.ndarray:
    """Multi-octave value noise in [0, 1]: coarse random grids upsampled bicubically and summed."""
    out = np.zeros((h, w), np.float32)
    amp, total = 1.0, 0.0
    cell = base
    for _ in range(octaves):
        gh, gw = max(2, int(np.ceil(h / cell)) + 1), max(2, int(np.ceil(w / cell)) + 1)
        grid = rng.random((gh, gw), dtype=np.float32)
        out += amp * cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)
        total += amp
        amp *= 0.5
        cell = max(1.0, cell / 2.0)
    out /= total
    lo, hi = float(out.min()), float(out.max())
    return (out - lo) / max(hi - lo, 1e-6)


def _jitter(rng: np.random.Generator, bgr: Sequence[float], amount: float) -> np.ndarray:
    return np.clip(np.asarray(bgr, np.float32) + rng.normal(0.0, amount, 3), 0, 255)


# ------------------------------------------------------------------------------------------
# road geometry


def _bezier(p: np.ndarray, n: int = 200) -> np.ndarray:
    """Cubic Bezier through 4 control points (4 x 2) sampled at n points."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    return (
        (1 - t) ** 3 * p[0] + 3 * (1 - t) ** 2 * t * p[1] + 3 * (1 - t) * t**2 * p[2] + t**3 * p[3]
    )


def _edge_point(rng: np.random.Generator, side: int, w: int, h: int, pad: float) -> np.ndarray:
    u = rng.uniform(0.1, 0.9)
    return np.array(
        [[u * w, -pad], [w + pad, u * h], [u * w, h + pad], [-pad, u * h]][side], np.float64
    )


def _major_roads(rng: np.random.Generator, w: int, h: int) -> List[RoadSegment]:
    out = []
    for _ in range(int(rng.integers(1, 3))):
        a, b = rng.choice(4, 2, replace=False)
        p0, p3 = _edge_point(rng, int(a), w, h, 30), _edge_point(rng, int(b), w, h, 30)
        c = np.array([w, h], np.float64)
        p1 = p0 + (rng.uniform(0.2, 0.8, 2) * c - p0) * rng.uniform(0.3, 0.7)
        p2 = p3 + (rng.uniform(0.2, 0.8, 2) * c - p3) * rng.uniform(0.3, 0.7)
        highway = rng.random() < 0.15
        width = int(rng.integers(18, 27)) if highway else int(rng.integers(10, 19))
        out.append(RoadSegment(_bezier(np.stack([p0, p1, p2, p3])), width, "highway" if highway else "major"))
    return out


def _street_grid(rng: np.random.Generator, w: int, h: int) -> Tuple[List[RoadSegment], List[np.ndarray]]:
    """A rotated, slightly bent residential grid; returns streets and dead-end points."""
    theta = rng.uniform(0, np.pi)
    d1 = np.array([np.cos(theta), np.sin(theta)])
    d2 = np.array([-d1[1], d1[0]])
    centre = rng.uniform(0.25, 0.75, 2) * np.array([w, h])
    half = rng.uniform(0.35, 0.8) * max(w, h)
    streets: List[RoadSegment] = []
    dead_ends: List[np.ndarray] = []
    for along, across in ((d1, d2), (d2, d1)):
        spacing = rng.uniform(45, 95)
        offsets = np.arange(-half, half + 1e-6, spacing) + rng.uniform(-spacing / 2, spacing / 2)
        for off in offsets:
            if rng.random() < 0.2:
                continue
            s0, s1 = -half * rng.uniform(0.4, 1.0), half * rng.uniform(0.4, 1.0)
            s = np.linspace(s0, s1, 120)[:, None]
            bend = rng.uniform(-12, 12) * np.sin(np.linspace(0, np.pi * rng.uniform(0.5, 2), 120))[:, None]
            pts = centre + along * s + across * (off + bend)
            streets.append(RoadSegment(pts, int(rng.integers(6, 11)), "street"))
            for end in (pts[0], pts[-1]):
                if 10 < end[0] < w - 10 and 10 < end[1] < h - 10 and rng.random() < 0.5:
                    dead_ends.append(end)
    return streets, dead_ends


def _rural_lane(rng: np.random.Generator, w: int, h: int) -> RoadSegment:
    """A winding lane: a smoothed random walk entering from one edge."""
    side = int(rng.integers(4))
    p = _edge_point(rng, side, w, h, 5)
    heading = np.arctan2(h / 2 - p[1], w / 2 - p[0]) + rng.uniform(-0.6, 0.6)
    pts = [p.copy()]
    turn = 0.0
    for _ in range(int(rng.integers(60, 160))):
        turn = 0.85 * turn + rng.normal(0, 0.05)
        heading += turn
        p = p + 4.0 * np.array([np.cos(heading), np.sin(heading)])
        pts.append(p.copy())
    return RoadSegment(np.asarray(pts), int(rng.integers(5, 8)), "lane")


def _draw_polyline(canvas: np.ndarray, pts: np.ndarray, value, thickness: int, aa: bool = False) -> None:
    cv2.polylines(
        canvas, [np.round(pts).astype(np.int32).reshape(-1, 1, 2)], False, value,
        thickness=max(1, int(thickness)), lineType=cv2.LINE_AA if aa else cv2.LINE_8,
    )


# ------------------------------------------------------------------------------------------
# rendering


def _window(box: np.ndarray, w: int, h: int, pad: int) -> Tuple[int, int, int, int] | None:
    """Bounding window (x0, y0, x1, y1) of a polygon grown by ``pad``, clipped; None if outside."""
    x0, y0 = np.maximum(box.min(axis=0) - pad, 0)
    x1, y1 = np.minimum(box.max(axis=0) + pad + 1, [w, h])
    if x1 - x0 < 2 * pad or y1 - y0 < 2 * pad:
        return None
    return int(x0), int(y0), int(x1), int(y1)


def _ground(rng: np.random.Generator, h: int, w: int) -> Tuple[np.ndarray, np.ndarray]:
    """Textured land cover; returns the BGR float image and a forest-density map in [0, 1]."""
    palettes = {
        "field": (70, 140, 120), "dry": (95, 150, 160), "forest": (45, 80, 50), "soil": (90, 115, 140),
    }
    cover = _fractal_noise(rng, h, w, rng.uniform(90, 200), 3)
    moist = _fractal_noise(rng, h, w, rng.uniform(60, 150), 3)
    forest = np.clip((cover - rng.uniform(0.45, 0.75)) * 4.0, 0, 1)
    soil = np.clip((moist - 0.75) * 4.0, 0, 1) * (1 - forest)
    dry = np.clip(moist, 0, 1) * (1 - forest - soil)
    fieldw = 1 - forest - soil - dry
    img = np.zeros((h, w, 3), np.float32)
    for weight, name in ((fieldw, "field"), (dry, "dry"), (forest, "forest"), (soil, "soil")):
        img += weight[..., None] * _jitter(rng, palettes[name], 10)
    fine = _fractal_noise(rng, h, w, 8, 3) - 0.5
    img += fine[..., None] * rng.uniform(25, 45)
    return img, forest


def _stamp_trees(rng, img, centres, radii, shadow_dir, occl_canvas) -> None:
    """Draw tree canopies (dark green discs, lit side lighter) with their cast shadows."""
    h, w = img.shape[:2]
    shadow = np.zeros((h, w), np.uint8)
    canopy = np.zeros((h, w), np.uint8)
    shade = np.zeros((h, w), np.float32)
    for (cx, cy), r in zip(centres, radii):
        sx, sy = int(cx + shadow_dir[0] * r), int(cy + shadow_dir[1] * r)
        cv2.circle(shadow, (sx, sy), int(r), 255, -1)
        cv2.circle(canopy, (int(cx), int(cy)), int(r), 255, -1)
        cv2.circle(shade, (int(cx - r / 3), int(cy - r / 3)), max(1, int(r / 2)), 1.0, -1)
    shadow_only = (shadow > 0) & (canopy == 0)
    img[shadow_only] *= 0.55
    col = _jitter(rng, (40, 75, 45), 6)
    tex = _fractal_noise(rng, h, w, 3, 2)[..., None]
    tree_col = col * (0.75 + 0.5 * tex) + cv2.GaussianBlur(shade, (0, 0), 1.5)[..., None] * 18
    img[canopy > 0] = tree_col[canopy > 0]
    occl_canvas |= canopy > 0


def make_road_scene(
    width: int = 512,
    height: int = 512,
    seed: int = 0,
    trees: float = 1.0,
    buildings: float = 1.0,
    noise: float = 1.0,
    resolution_m: float = 1.0,
) -> RoadScene:
    """Generate one Massachusetts-Roads-style aerial tile at ~1 m/px.

    Args:
        width, height: tile size in pixels (the real tiles are 1500 x 1500).
        seed: every random choice derives from it; the same seed gives the same scene.
        trees, buildings: density multipliers (0 disables trees / roofs, driveways and lots).
        noise: sensor-noise multiplier (0 gives a clean rendering).
        resolution_m: the ground sample distance the scene is declared at (metres per pixel);
            the pixels do not change (the demo declares a model town at 0.1 m/px).

    Returns:
        A :class:`RoadScene` with the image and the exact road ground truth.
    """
    if width < 16 or height < 16:
        raise ValueError(f"make_road_scene: width and height must be >= 16 px, got {width}x{height}")
    if not resolution_m > 0:
        raise ValueError(f"make_road_scene: resolution_m must be > 0, got {resolution_m}")
    if min(trees, buildings, noise) < 0:
        raise ValueError("make_road_scene: trees, buildings and noise must be >= 0")
    rng = np.random.default_rng(seed)
    h, w = int(height), int(width)

    img, forest = _ground(rng, h, w)

    # --- network ---------------------------------------------------------------------
    segments = _major_roads(rng, w, h)
    dead_ends: List[np.ndarray] = []
    if rng.random() < 0.8:
        streets, dead_ends = _street_grid(rng, w, h)
        segments += streets
    if rng.random() < 0.6:
        segments.append(_rural_lane(rng, w, h))

    road_u8 = np.zeros((h, w), np.uint8)
    label_u8 = np.zeros((h, w), np.uint8)
    for seg in segments:
        _draw_polyline(road_u8, seg.points, 255, seg.width)
        _draw_polyline(label_u8, seg.points, 255, MNIH_LABEL_WIDTH_PX)
    for end in dead_ends:
        if rng.random() < 0.6:
            cv2.circle(road_u8, (int(end[0]), int(end[1])), int(rng.integers(7, 12)), 255, -1)
    road = road_u8 > 0

    # --- hard negatives: parking lots and driveways (asphalt that is not road) ----------
    asphalt_neg = np.zeros((h, w), np.uint8)
    dist = cv2.distanceTransform((~road).astype(np.uint8), cv2.DIST_L2, 3)
    n_lots = int(rng.poisson(1.5 * buildings))
    for _ in range(n_lots):
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        if dist[int(min(cy, h - 1)), int(min(cx, w - 1))] < 12:
            continue
        rect = ((cx, cy), (rng.uniform(20, 60), rng.uniform(15, 45)), rng.uniform(0, 180))
        cv2.fillPoly(asphalt_neg, [np.int32(cv2.boxPoints(rect))], 255)

    # --- roofs along the streets ---------------------------------------------------------
    roofs = []  # (box polygon, colour)
    for seg in segments:
        if seg.kind not in ("street", "lane") or buildings <= 0:
            continue
        pts = seg.points
        step = int(rng.integers(6, 10))
        for i in range(2, len(pts) - 2, step):
            if rng.random() > 0.55 * buildings:
                continue
            tangent = pts[i + 1] - pts[i - 1]
            tangent = tangent / (np.linalg.norm(tangent) + 1e-9)
            normal = np.array([-tangent[1], tangent[0]]) * (1 if rng.random() < 0.5 else -1)
            size = rng.uniform(8, 18, 2)
            off = seg.width / 2 + rng.uniform(6, 14) + size[1] / 2
            c = pts[i] + normal * off
            ang = np.degrees(np.arctan2(tangent[1], tangent[0])) + rng.normal(0, 4)
            box = cv2.boxPoints(((c[0], c[1]), (size[0], size[1]), ang)).astype(np.int32)
            win = _window(box, w, h, pad=8)
            if win is None:
                continue
            x0, y0, x1, y1 = win
            local = np.zeros((y1 - y0, x1 - x0), np.uint8)
            cv2.fillPoly(local, [box - np.array([x0, y0])], 255)
            grown = cv2.dilate(local, np.ones((5, 5), np.uint8)) > 0
            if (grown & road[y0:y1, x0:x1]).any() or not local.any():
                continue
            roofs.append((box, win, local > 0))
            # driveway from roof to street
            drive_end = pts[i] + normal * (seg.width / 2)
            _draw_polyline(asphalt_neg, np.stack([c, drive_end]), 255, int(rng.integers(2, 4)))
    asphalt_neg[road] = 0

    # --- paint roads and negatives --------------------------------------------------------
    shadow_dir = np.array([rng.uniform(0.2, 0.6), rng.uniform(0.2, 0.6)])
    tex = (_fractal_noise(rng, h, w, 4, 2) - 0.5)[..., None]
    road_col = np.zeros((h, w, 3), np.float32)
    per_seg = np.zeros((h, w), np.uint8)
    for k, seg in enumerate(segments):
        _draw_polyline(per_seg, seg.points, 1 + (k % 250), seg.width)
    base_cols = [_jitter(rng, tuple([rng.uniform(95, 150)] * 3), 6) for _ in segments]
    road_col[:] = base_cols[0] if base_cols else 120
    for k, col in enumerate(base_cols):
        road_col[per_seg == 1 + (k % 250)] = col
    road_col += tex * 30
    edge = road & ~cv2.erode(road_u8, np.ones((3, 3), np.uint8)).astype(bool)
    img[road] = road_col[road]
    img[edge] *= 0.85
    for seg in segments:  # dashed centre lines on wide roads
        if seg.width >= 12:
            dash = np.zeros((h, w), np.uint8)
            for j in range(0, len(seg.points) - 3, 6):
                _draw_polyline(dash, seg.points[j : j + 3], 255, 1)
            img[(dash > 0) & road] = _jitter(rng, (200, 220, 225), 5)
    neg = asphalt_neg > 0
    img[neg] = (_jitter(rng, (110, 110, 112), 8) + tex * 25)[neg]

    # --- roofs with shadows ------------------------------------------------------------------
    palette = [(70, 70, 150), (90, 95, 100), (60, 80, 110), (150, 150, 150), (50, 50, 60)]
    shift = (int(round(shadow_dir[1] * 5)), int(round(shadow_dir[0] * 5)))
    for box, (x0, y0, x1, y1), mask in roofs:
        sub = img[y0:y1, x0:x1]
        shifted = np.roll(mask, shift, axis=(0, 1))  # the window's pad keeps the roll in bounds
        sub[shifted & ~mask & ~road[y0:y1, x0:x1]] *= 0.55
        sub[mask] = _jitter(rng, palette[int(rng.integers(len(palette)))], 10)
        # gable roof: the half on one side of the ridge is darker
        yy, xx = np.nonzero(mask)
        m = box.mean(axis=0) - np.array([x0, y0])
        v = box[1] - box[0]
        side = (xx - m[0]) * v[0] + (yy - m[1]) * v[1] > 0
        sub[yy[side], xx[side]] *= 0.8

    # --- trees: forest interior and roadside trees, some over the roads -------------------
    occluded_all = np.zeros((h, w), bool)
    if trees > 0:
        n_forest = int(trees * forest.sum() / 60)
        ys, xs = np.nonzero(forest > rng.random(forest.shape))
        centres, radii = [], []
        if len(xs):
            idx = rng.choice(len(xs), min(n_forest, len(xs)), replace=False)
            centres += list(zip(xs[idx], ys[idx]))
            radii += list(rng.uniform(2.5, 7, len(idx)))
        # roadside trees: near road edges, a fraction overhanging
        near = (dist > 2) & (dist < 10)
        ys, xs = np.nonzero(near)
        if len(xs):
            n_side = int(trees * rng.uniform(20, 60) * (w * h) / 512**2)
            idx = rng.choice(len(xs), min(n_side, len(xs)), replace=False)
            centres += list(zip(xs[idx], ys[idx]))
            radii += list(rng.uniform(3, 8, len(idx)))
        _stamp_trees(rng, img, centres, radii, shadow_dir, occluded_all)
    occluded = occluded_all & road

    # --- sensor effects ------------------------------------------------------------------
    img = img * rng.uniform(0.85, 1.15) + rng.uniform(-12, 12)
    img = cv2.GaussianBlur(img, (0, 0), rng.uniform(0.5, 0.9))
    if noise > 0:
        img += rng.normal(0, 4.0 * noise, img.shape).astype(np.float32)
    image = np.clip(img, 0, 255).astype(np.uint8)

    return RoadScene(
        image=image, road=road, centerline=label_u8 > 0, occluded=occluded,
        roads=segments, seed=int(seed), resolution_m=float(resolution_m),
    )
