"""Robots localised from the overhead picture: every TurtleBot's marker, its pose in the map frame,
and which robot of the fleet it is (issue 17; the paper does this by hand with rviz's 2D Pose
Estimate).

Three steps, all ROS-free (the node :mod:`nimblenav.ros.marker_localizer` is a thin wrapper):

1. :func:`detect_robot_markers` finds every Burger marker in the image: the test of
   :func:`nimblenav.mapping.scale.detect_robot_roi` (a dark rectangle of the Burger's aspect with
   a lighter top plate), generalised to any rotation and to all blobs that pass, sharing its
   code (``scale.dark_blobs``, ``scale.blob_candidates``, ``scale.plate_contrast``). Each marker
   gives its centre, its forward axis (the Burger's 0.138 m length is the box's *short* side) and,
   where the marker shows them, two cues: a light **nose dot** at the front (the heading; without
   it the rectangle looks the same turned by 180°) and a **coloured top plate** (its hue).
2. :func:`marker_poses` converts them to map-frame poses through the very pixel -> map transform
   the map generator used for that image (:func:`map_scaling` rebuilds it with the generator's
   own functions, so the poses are exact on the map ``generate_map`` makes of the same image).
3. :func:`match_markers` names them: rule ``"nearest"`` (least total distance to the robots' rough
   poses, Hungarian assignment, each within ``max_distance``) or ``"colour"`` (plate hue to the
   robot's fleet colour, :func:`nimblenav.fleet.robot.robot_rgb`). Anything that does not match
   (counts differ, a robot with no marker near it, a marker without or with an ambiguous colour)
   raises :class:`MarkerMatchError` saying which robot or marker and what to do.

Where no nose is seen the heading is reported unknown (``MarkerDetection.heading`` None): the
pose's yaw is then the marker's axis direction nearest the robot's rough yaw (0 when the robots
list gives none), with a note saying so (``LocalisedRobot.note``), since the front cannot be told.

:func:`localise_robots` runs the three steps. Conventions: image points are continuous pixels
(pixel ``(col, row)`` covers ``[col, col+1) x [row, row+1)``, see :mod:`~nimblenav.mapping.scale`);
image headings are counter-clockwise on screen with 0 towards image right, map yaws are ROS's
(counter-clockwise about +z, 0 along +x).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from nimblenav.fleet.robot import Robot, robot_rgb
from nimblenav.mapping.generator import GeneratorConfig, check_fits, scale_work_mask, work_reduction
from nimblenav.mapping.scale import (
    RobotMarker,
    ScaledMap,
    ScaleEstimate,
    blob_candidates,
    dark_blobs,
    plate_contrast,
)

LOG = logging.getLogger(__name__)

MATCH_RULES = ("nearest", "colour")
#: Default of ``max_distance`` (m) for the nearest rule: about two robot lengths of error in the
#: rough poses; farther than that the rough pose says little about which marker is which.
DEFAULT_MAX_DISTANCE_M = 0.5
#: Default hue tolerance (degrees) of the colour rule: the fleet palette's closest hues are ~35°
#: apart (red/orange, red/pink, cyan/blue), so ±15° keeps every pair of them apart.
DEFAULT_HUE_TOLERANCE_DEG = 15.0


class MarkerMatchError(ValueError):
    """The markers seen and the robots of the fleet cannot be paired; the message says why."""


@dataclass(frozen=True)
class MarkerCues:
    """Where and how strongly the optional cues show (fractions of the body's 0.138 m length).

    The defaults fit the markers :func:`nimblenav.scenes.arena.make_arena_scene` paints: a nose
    dot 0.048 m ahead of the centre (0.35 of the length), 0.012 m in radius.

    Attributes:
        nose_offset: the nose dot's distance ahead of the centre.
        nose_sample: radius of the disc sampled there (and at the same point behind).
        min_nose_contrast: the brighter sample over its side's body grey must reach this.
        min_nose_ratio: and the brighter side over the other (after that normalisation): a plain
            marker is symmetric, so a light side only shows where a nose is.
        min_saturation: the plate's mean colour carries a hue only when (max - min) / max of its
            channels reaches this (the plain grey plate is ~0.05).
    """

    nose_offset: float = 0.35
    nose_sample: float = 0.08
    min_nose_contrast: float = 2.5
    min_nose_ratio: float = 1.5
    min_saturation: float = 0.3


@dataclass(frozen=True)
class MarkerDetection:
    """One robot marker found in the image.

    Attributes:
        u, v: centre in continuous image pixels (centroid of the filled blob).
        length_px, width_px: the body's sides (px): along the forward axis (0.138 m) and across.
        axis: image angle of the forward axis (rad, counter-clockwise on screen, 0 = image
            right), in ``[0, pi)``: the heading up to 180°.
        heading: the image heading (rad, in ``(-pi, pi]``) where the nose was seen, else None.
        colour_bgr: the plate's mean colour where it carries a hue, else None.
        hue_deg: that colour's hue (degrees, 0-360), else None.
        plate_contrast: the top plate's contrast (the detection's strength).
        nose_contrast: the brighter nose sample over its body grey (0 where not measured).
    """

    u: float
    v: float
    length_px: float
    width_px: float
    axis: float
    heading: Optional[float]
    colour_bgr: Optional[Tuple[int, int, int]]
    hue_deg: Optional[float]
    plate_contrast: float
    nose_contrast: float = 0.0


@dataclass(frozen=True)
class MarkerPose:
    """A marker in the map frame.

    Attributes:
        detection: what was seen in the image.
        x, y: map-frame position (m).
        axis_yaw: map yaw of the forward axis, one of its two directions (rad).
        yaw: map yaw where the heading is known (nose seen), else None.
    """

    detection: MarkerDetection
    x: float
    y: float
    axis_yaw: float
    yaw: Optional[float]

    def describe(self) -> str:
        """``(x, y)`` and what the marker shows, for messages."""
        cues = []
        if self.yaw is not None:
            cues.append(f"heading {self.yaw:.2f} rad")
        if self.detection.hue_deg is not None:
            cues.append(f"hue {self.detection.hue_deg:.0f} deg")
        return f"({self.x:.2f}, {self.y:.2f})" + (f" [{', '.join(cues)}]" if cues else "")


@dataclass(frozen=True)
class LocalisedRobot:
    """A robot of the fleet with the pose its marker gives.

    Attributes:
        name: the robot's name.
        x, y, yaw: the pose in the map frame (m, rad).
        heading_known: True when the yaw came from the marker's nose; False when it is the
            marker's axis turned to the rough yaw (front and back cannot be told).
        marker: the marker's index in the list given to :func:`match_markers`.
        distance: distance from the robot's rough pose (m).
        hue_error_deg: the colour rule's hue difference (degrees), None for the nearest rule.
        note: what the caller should log, empty when nothing is uncertain.
    """

    name: str
    x: float
    y: float
    yaw: float
    heading_known: bool
    marker: int
    distance: float
    hue_error_deg: Optional[float] = None
    note: str = ""


@dataclass(frozen=True)
class Localisation:
    """The result of :func:`localise_robots`: the robots' poses and the markers they came from."""

    robots: List[LocalisedRobot]
    markers: List[MarkerPose]
    scale: Optional[ScaleEstimate] = None
    notes: List[str] = field(default_factory=list)


# ---------------------------------------------------------------------------------------------
# 1. Detection
# ---------------------------------------------------------------------------------------------


def detect_robot_markers(image: np.ndarray, marker: Optional[RobotMarker] = None,
                         cues: Optional[MarkerCues] = None) -> List[MarkerDetection]:
    """Every robot marker in a BGR overhead image, at any rotation (see the module docstring).

    The candidates are :func:`~nimblenav.mapping.scale.detect_robot_roi`'s dark blobs; the
    rectangle test is made on each blob's rotated rectangle (``cv2.minAreaRect`` of its outer
    contour, holes such as the nose dot filled): it must fill ``marker.min_extent`` of it, with
    the aspect of ``marker``, and show the lighter top plate about its centre.

    Returns:
        The markers, top to bottom then left to right (possibly none).

    Raises:
        ValueError: the image is not BGR uint8.
    """
    marker = marker or RobotMarker()
    cues = cues or MarkerCues()
    grey, labels, stats = dark_blobs(image, marker)
    found = []
    for label in np.flatnonzero(blob_candidates(stats, marker, rotated=True)):
        detection = _measure(image, grey, labels, stats[label], int(label), marker, cues)
        if detection is not None:
            found.append(detection)
    return sorted(found, key=lambda d: (round(d.v), d.u))


def _measure(image: np.ndarray, grey: np.ndarray, labels: np.ndarray, stat: np.ndarray, label: int,
             marker: RobotMarker, cues: MarkerCues) -> Optional[MarkerDetection]:
    """The blob as a marker, or None if its rotated rectangle, aspect or plate fail the tests."""
    x, y, w, h = (int(v) for v in stat[:4])
    x0, y0 = max(x - 1, 0), max(y - 1, 0)
    x1, y1 = min(x + w + 1, grey.shape[1]), min(y + h + 1, grey.shape[0])
    blob = labels[y0:y1, x0:x1] == label
    contours, _ = cv2.findContours(blob.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    outline = max(contours, key=cv2.contourArea)
    rect = cv2.minAreaRect(outline)
    # The rectangle runs through the outer pixels' centres: the body is one pixel larger.
    sides = sorted((rect[1][0] + 1.0, rect[1][1] + 1.0))
    short, long_ = sides
    ratio = long_ / short
    if short < marker.min_side_px or not (marker.aspect * (1 - marker.aspect_tolerance) <= ratio
                                          <= marker.aspect * (1 + marker.aspect_tolerance)):
        return None
    filled = np.zeros(blob.shape, np.uint8)
    cv2.drawContours(filled, [outline], -1, 1, -1)
    if filled.sum() < marker.min_extent * short * long_:
        return None
    moments = cv2.moments(filled, binaryImage=True)
    cu, cv = moments["m10"] / moments["m00"] + 0.5, moments["m01"] / moments["m00"] + 0.5  # continuous, crop
    contrast = plate_contrast(grey[y0:y1, x0:x1], blob, (cu, cv), short)
    if contrast < marker.min_plate_contrast:
        return None
    # The sides from the second moments: a uniform L x W rectangle has variances L²/12 and W²/12
    # along its axes, measured on every pixel, where minAreaRect's staircase hull of a turned
    # marker is ~1.5 px too long. The axis from the rectangle: its edges are the straighter cue
    # (the bench: 1.3° worst case, against 4° from the moments of a 1.29:1 blob).
    cov = np.array([[moments["mu20"], moments["mu11"]], [moments["mu11"], moments["mu02"]]]) / moments["m00"]
    short, long_ = (math.sqrt(12.0 * max(float(v), 0.0)) for v in np.linalg.eigvalsh(cov))
    # The forward axis is along the short side (the Burger is 0.138 m long, 0.178 m wide).
    corners = cv2.boxPoints(rect)
    edges = [corners[1] - corners[0], corners[2] - corners[1]]
    forward = min(edges, key=lambda e: float(np.hypot(*e)))
    axis = math.atan2(-float(forward[1]), float(forward[0])) % math.pi
    heading, nose = _nose(grey[y0:y1, x0:x1], blob, (cu, cv), axis, short, cues)
    bgr, hue = _plate_colour(image[y0:y1, x0:x1], blob, (cu, cv), short, cues)
    return MarkerDetection(u=cu + x0, v=cv + y0, length_px=short, width_px=long_, axis=axis, heading=heading,
                           colour_bgr=bgr, hue_deg=hue, plate_contrast=contrast, nose_contrast=nose)


def _nose(grey: np.ndarray, blob: np.ndarray, centre: Tuple[float, float], axis: float, length: float,
          cues: MarkerCues) -> Tuple[Optional[float], float]:
    """The image heading if a nose dot shows at one end of the axis, and its contrast."""
    h, w = blob.shape
    yy, xx = np.mgrid[0:h, 0:w]
    du, dv = xx + 0.5 - centre[0], yy + 0.5 - centre[1]
    direction = (math.cos(axis), -math.sin(axis))
    along = du * direction[0] + dv * direction[1]
    rim = blob & (np.hypot(du, dv) >= 0.45 * length)
    values = []
    for sign in (1.0, -1.0):
        pu, pv = sign * cues.nose_offset * length * direction[0], sign * cues.nose_offset * length * direction[1]
        sample = np.hypot(du - pu, dv - pv) <= max(cues.nose_sample * length, 1.0)
        # Each end is measured against the body on its own side, so a shadow edge across the
        # marker does not make one end look lit.
        side = rim & (along * sign > 0)
        body = grey[side] if side.any() else grey[rim] if rim.any() else grey[blob]
        values.append(float(grey[sample].mean()) / max(float(body.mean()), 1.0) if sample.any() else 0.0)
    front, back = values
    best = max(front, back)
    if best < cues.min_nose_contrast or best < cues.min_nose_ratio * max(min(front, back), 1e-6):
        return None, best
    heading = axis if front >= back else axis - math.pi
    return math.atan2(math.sin(heading), math.cos(heading)), best


def _plate_colour(bgr: np.ndarray, blob: np.ndarray, centre: Tuple[float, float], length: float,
                  cues: MarkerCues) -> Tuple[Optional[Tuple[int, int, int]], Optional[float]]:
    """The plate's mean BGR and hue (degrees) where it is saturated enough to carry one."""
    h, w = blob.shape
    yy, xx = np.mgrid[0:h, 0:w]
    middle = blob & (np.hypot(xx + 0.5 - centre[0], yy + 0.5 - centre[1]) <= length / 4.0)
    if not middle.any():
        return None, None
    mean = bgr[middle].astype(np.float64).mean(axis=0)
    if (mean.max() - mean.min()) / max(mean.max(), 1.0) < cues.min_saturation:
        return None, None
    return (int(round(mean[0])), int(round(mean[1])), int(round(mean[2]))), hue_of_bgr(mean)


def hue_of_bgr(bgr: Sequence[float]) -> float:
    """Hue (degrees, 0-360) of a BGR colour; a multiplicative light (shadow) leaves it unchanged.

    Examples:
        >>> round(hue_of_bgr((0, 0, 200))), round(hue_of_bgr((0, 200, 0))), round(hue_of_bgr((200, 0, 0)))
        (0, 120, 240)
    """
    pixel = np.array([[list(bgr)]], np.float32) / 255.0
    return float(cv2.cvtColor(pixel, cv2.COLOR_BGR2HSV)[0, 0, 0]) % 360.0


def saturation_of_rgb(rgb: Sequence[float]) -> float:
    """(max - min) / max of a colour's channels: 0 for greys."""
    top = max(float(c) for c in rgb)
    return (top - min(float(c) for c in rgb)) / top if top > 0 else 0.0


# ---------------------------------------------------------------------------------------------
# 2. Image -> map
# ---------------------------------------------------------------------------------------------


def map_scaling(image: np.ndarray, config: Optional[GeneratorConfig] = None) -> Tuple[ScaledMap, ScaleEstimate]:
    """The :class:`ScaledMap` ``generate_map(image, config)`` makes, but of an all-free mask.

    Its ``image_to_map`` is the generator's for this image (the transform depends only on the
    image's size, the scale, the working reduction and the placement, not on the mask): the same
    steps with the generator's own functions (scale source, :func:`check_fits`,
    :func:`work_reduction`, :func:`scale_mask`), without the segmentation. The unit tests hold it
    equal to ``generate_map``'s.

    Raises:
        ValueError: a scale that cannot be resolved, or a map that does not fit (as the generator).
    """
    config = config or GeneratorConfig()
    estimate = config.scale_source().resolve(image)
    check_fits(image.shape[:2], estimate.m_per_px, config)
    f = work_reduction(estimate.m_per_px, config.resolution, config.work_px_per_cell)
    shape = (image.shape[0] // f, image.shape[1] // f) if f > 1 else image.shape[:2]
    return scale_work_mask(np.ones(shape, bool), estimate, f, config), estimate


def image_pose_to_map(scaled: ScaledMap, u: float, v: float, heading: float) -> Tuple[float, float, float]:
    """Map ``(x, y, yaw)`` of the image point ``(u, v)`` facing the image heading ``heading``."""
    x, y = scaled.image_to_map(u, v)
    # The heading's direction goes through the same affine (rotation, flip of rows) as the point.
    ahead = scaled.image_to_map(u + math.cos(heading), v - math.sin(heading))
    return x, y, math.atan2(ahead[1] - y, ahead[0] - x)


def marker_poses(detections: Sequence[MarkerDetection], scaled: ScaledMap) -> List[MarkerPose]:
    """Each detection in the map frame of ``scaled`` (see :func:`map_scaling`)."""
    poses = []
    for d in detections:
        x, y, axis_yaw = image_pose_to_map(scaled, d.u, d.v, d.axis)
        yaw = None if d.heading is None else image_pose_to_map(scaled, d.u, d.v, d.heading)[2]
        poses.append(MarkerPose(d, x, y, axis_yaw, yaw))
    return poses


# ---------------------------------------------------------------------------------------------
# 3. Matching
# ---------------------------------------------------------------------------------------------


def _angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def hue_distance(a: float, b: float) -> float:
    """Difference of two hues on the colour circle (degrees, 0-180)."""
    d = abs(a - b) % 360.0
    return min(d, 360.0 - d)


def _names(robots: Sequence[Robot]) -> str:
    return ", ".join(r.name for r in robots)


def _check_counts(markers: Sequence[MarkerPose], robots: Sequence[Robot]) -> None:
    if len(markers) == len(robots):
        return
    seen = "; ".join(f"#{i} {m.describe()}" for i, m in enumerate(markers)) or "none"
    hint = ("a robot's marker is hidden, outside the picture or not a Burger's dark rectangle with "
            "its lighter plate" if len(markers) < len(robots) else
            "something else in the picture looks like a Burger marker, or ~robots lacks a robot")
    raise MarkerMatchError(f"{len(markers)} robot marker(s) in the picture for {len(robots)} robot(s) "
                           f"({_names(robots)}): {hint}; markers seen: {seen}")


def robot_hues(robots: Sequence[Robot], min_saturation: float, tolerance_deg: float) -> List[float]:
    """The fleet colours' hues for the colour rule; MarkerMatchError if two cannot be told apart."""
    hues = []
    for i, robot in enumerate(robots):
        rgb = robot_rgb(i)
        if saturation_of_rgb(rgb) < min_saturation:
            raise MarkerMatchError(f"robot {robot.name}'s fleet colour RGB{rgb} is grey: the colour rule "
                                   "cannot recognise it; use match 'nearest' (rough poses)")
        hues.append(hue_of_bgr(rgb[::-1]))
    for i in range(len(robots)):
        for j in range(i + 1, len(robots)):
            if hue_distance(hues[i], hues[j]) <= 2.0 * tolerance_deg:
                raise MarkerMatchError(
                    f"robots {robots[i].name} and {robots[j].name} have colours too alike for the colour rule "
                    f"(RGB{robot_rgb(i)} and RGB{robot_rgb(j)}, hues {hues[i]:.0f} and {hues[j]:.0f} deg, "
                    f"within 2 x {tolerance_deg:g} deg); use match 'nearest', or fewer robots than the "
                    "palette's colours")
    return hues


def match_markers(markers: Sequence[MarkerPose], robots: Sequence[Robot], rule: str = "nearest", *,
                  max_distance: float = DEFAULT_MAX_DISTANCE_M,
                  hue_tolerance_deg: float = DEFAULT_HUE_TOLERANCE_DEG,
                  cues: Optional[MarkerCues] = None) -> List[LocalisedRobot]:
    """Name the markers: one per robot, by ``rule`` (see the module docstring).

    Args:
        markers: the markers in the map frame (:func:`marker_poses`).
        robots: the fleet, with rough poses (for ``"nearest"``, and the rough yaw used where a
            marker shows no heading) in robot order (which gives each robot's colour).
        rule: ``"nearest"`` or ``"colour"``.
        max_distance: the nearest rule's limit (m) between a robot's rough pose and its marker.
        hue_tolerance_deg: the colour rule's limit between a plate's hue and the robot's colour.
        cues: the saturation a robot's colour needs (``MarkerCues.min_saturation``).

    Returns:
        One :class:`LocalisedRobot` per robot, in ``robots`` order.

    Raises:
        MarkerMatchError: counts differ; (nearest) a robot's marker is farther than
            ``max_distance``; (colour) a marker without colour, two robot colours too alike, or
            a plate whose hue matches no robot's colour within ``hue_tolerance_deg``.
        ValueError: a bad rule or limit.
    """
    cues = cues or MarkerCues()
    if rule not in MATCH_RULES:
        raise ValueError(f"match rule must be one of {', '.join(MATCH_RULES)}, got {rule!r}")
    if not robots:
        raise ValueError("match_markers needs at least one robot")
    if not (max_distance > 0 and hue_tolerance_deg > 0):
        raise ValueError(f"max_distance and hue_tolerance_deg must be > 0, got {max_distance}, {hue_tolerance_deg}")
    _check_counts(markers, robots)
    distance = np.array([[math.hypot(m.x - r.x, m.y - r.y) for m in markers] for r in robots])
    hue_error: Optional[np.ndarray] = None
    if rule == "nearest":
        cost = distance
    else:
        hues = robot_hues(robots, cues.min_saturation, hue_tolerance_deg)
        marker_hues: List[float] = []
        for i, m in enumerate(markers):
            if m.detection.hue_deg is None:
                raise MarkerMatchError(f"marker #{i} at {m.describe()} carries no colour (grey or plain top plate): "
                                       "the colour rule needs a coloured plate on every robot; use match 'nearest'")
            marker_hues.append(float(m.detection.hue_deg))
        hue_error = np.array([[hue_distance(h, mh) for mh in marker_hues] for h in hues])
        cost = hue_error
    rows, cols = linear_sum_assignment(cost)
    out = []
    for r, c in sorted(zip(rows, cols)):
        robot, m = robots[r], markers[c]
        if rule == "nearest" and distance[r, c] > max_distance:
            nearest = int(np.argmin(distance[r]))
            raise MarkerMatchError(
                f"robot {robot.name} has no marker within {max_distance:g} m of its rough pose "
                f"({robot.x:.2f}, {robot.y:.2f}): its marker #{c} at {m.describe()} is {distance[r, c]:.2f} m away "
                f"(the nearest, #{nearest}, {distance[r, nearest]:.2f} m); correct the rough pose in ~robots or raise "
                "max_match_distance")
        if hue_error is not None and hue_error[r, c] > hue_tolerance_deg:
            raise MarkerMatchError(
                f"marker #{c} at {m.describe()} matches no robot colour within {hue_tolerance_deg:g} deg: the best "
                f"pairing gives it {robot.name} (RGB{robot_rgb(r)}, {hue_error[r, c]:.0f} deg off); check the "
                "robots' plate colours against the fleet palette (robot_rgb) and the robots' order")
        out.append(_localised(robot, m, c, float(distance[r, c]),
                              None if hue_error is None else float(hue_error[r, c])))
    return out


def _localised(robot: Robot, m: MarkerPose, index: int, distance: float,
               hue_error: Optional[float]) -> LocalisedRobot:
    """The robot at its marker; without a nose, the axis direction nearest its rough yaw."""
    if m.yaw is not None:
        return LocalisedRobot(robot.name, m.x, m.y, m.yaw, True, index, distance, hue_error)
    yaw = m.axis_yaw if abs(_angle(m.axis_yaw - robot.yaw)) <= math.pi / 2 else _angle(m.axis_yaw + math.pi)
    note = (f"{robot.name}: marker #{index} shows no heading cue (nose dot); yaw {yaw:.2f} rad is its axis "
            f"turned towards the rough yaw {robot.yaw:.2f} rad, front and back unknown")
    return LocalisedRobot(robot.name, m.x, m.y, yaw, False, index, distance, hue_error, note)


def localise_robots(image: np.ndarray, robots: Sequence[Robot], scaled: ScaledMap, rule: str = "nearest", *,
                    max_distance: float = DEFAULT_MAX_DISTANCE_M,
                    hue_tolerance_deg: float = DEFAULT_HUE_TOLERANCE_DEG,
                    marker: Optional[RobotMarker] = None, cues: Optional[MarkerCues] = None,
                    scale: Optional[ScaleEstimate] = None) -> Localisation:
    """Detect, convert and match in one call; notes for headings taken from rough yaws are logged.

    Args:
        image: the overhead BGR picture the map was made from.
        robots: the fleet (rough poses in the map frame).
        scaled: the map's scaling for that image: ``GeneratedMap.scaled``, or :func:`map_scaling`.
        rule, max_distance, hue_tolerance_deg: see :func:`match_markers`.
        marker, cues: the marker's look (:class:`~nimblenav.mapping.scale.RobotMarker`, :class:`MarkerCues`).
        scale: the scale estimate, kept in the result for reports.

    Raises:
        MarkerMatchError: markers and robots do not match (see :func:`match_markers`).
        ValueError: a bad image.
    """
    markers = marker_poses(detect_robot_markers(image, marker, cues), scaled)
    located = match_markers(markers, robots, rule, max_distance=max_distance,
                            hue_tolerance_deg=hue_tolerance_deg, cues=cues)
    notes = [r.note for r in located if r.note]
    for note in notes:
        LOG.info("%s", note)
    return Localisation(located, markers, scale, notes)


__all__ = ["DEFAULT_HUE_TOLERANCE_DEG", "DEFAULT_MAX_DISTANCE_M", "MATCH_RULES", "LocalisedRobot",
           "Localisation", "MarkerCues", "MarkerDetection", "MarkerMatchError", "MarkerPose", "detect_robot_markers",
           "hue_distance", "hue_of_bgr", "image_pose_to_map", "localise_robots", "map_scaling", "marker_poses",
           "match_markers", "robot_hues"]
