"""A simulated nadir (straight-down) camera over a known top-down scene, for flying the loop without a drone.

The scene is an orthographic overhead image with a known ground size per pixel (a generated
arena: :func:`nimblenav.scenes.arena.make_arena_scene` knows it exactly), laid on the ground with
its centre at ``scene_origin`` in the vehicle's local ENU frame (east, north) and its image
"up" pointing north. A pinhole camera looking straight down from the vehicle, with its image's
top towards the vehicle's nose, sees the ground at ``altitude / focal_px`` metres per pixel:
that is the ground sample distance the bridge computes from telemetry, so a map scaled by it has
the scene's true size. Outside the scene the ground is a flat ``background`` colour.

One affine warp per frame (:func:`cv2.warpAffine`): the camera is nadir, so ground to image is a
rotation, a scale and a shift.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

import cv2
import numpy as np

from nimblenav.uav.capture import CameraModel
from nimblenav.validators import as_float


def gsd_at(camera: CameraModel, altitude_m: float) -> float:
    """Ground sample distance (m/px) of ``camera``'s frame seen straight down from ``altitude_m``."""
    return as_float(altitude_m, "altitude above the ground (m)", minimum=0.0, exclusive_minimum=True) \
        / camera.focal_px


@dataclass(frozen=True)
class GroundScene:
    """The top-down scene on the ground: its pixels, metres per pixel, and where its centre lies (ENU)."""

    image: np.ndarray  # BGR uint8, image up = north
    m_per_px: float
    origin_en: Tuple[float, float] = (0.0, 0.0)
    background: Tuple[int, int, int] = (120, 120, 120)

    def __post_init__(self) -> None:
        if self.image.ndim != 3 or self.image.shape[2] != 3 or self.image.dtype != np.uint8:
            raise ValueError(f"scene image must be BGR uint8 (H, W, 3), got {self.image.dtype} {self.image.shape}")
        as_float(self.m_per_px, "scene m_per_px", minimum=0.0, exclusive_minimum=True)


def ground_to_image_affine(scene: GroundScene, camera: CameraModel, east: float, north: float,
                           altitude_m: float, yaw_enu: float) -> np.ndarray:
    """The 2x3 affine taking camera image pixels (u right, v down) to scene pixels (col, row).

    ``yaw_enu`` is the vehicle's heading, counter-clockwise from east (REP 103); the image's top
    is its nose, its right the vehicle's right.
    """
    gsd = gsd_at(camera, altitude_m)
    c, s = math.cos(yaw_enu), math.sin(yaw_enu)
    k = gsd / scene.m_per_px  # scene pixels per camera pixel
    h, w = scene.image.shape[:2]
    # In ENU the nose is (c, s), so image right (+u) is (s, -c) and image down (+v, backwards) is
    # (-c, -s); scene columns grow east and rows grow south.
    du_col, dv_col, du_row, dv_row = s * k, -c * k, c * k, s * k
    col_c = w / 2.0 + (east - scene.origin_en[0]) / scene.m_per_px
    row_c = h / 2.0 - (north - scene.origin_en[1]) / scene.m_per_px
    u0, v0 = camera.image_width_px / 2.0, camera.image_height_px / 2.0
    return np.array([[du_col, dv_col, col_c - du_col * u0 - dv_col * v0],
                     [du_row, dv_row, row_c - du_row * u0 - dv_row * v0]], dtype=np.float64)


def render(scene: GroundScene, camera: CameraModel, east: float, north: float, altitude_m: float,
           yaw_enu: float) -> np.ndarray:
    """What the nadir camera sees from (east, north, altitude) with heading ``yaw_enu``: BGR uint8.

    Where a camera pixel covers several scene pixels, the scene is first reduced by area
    averaging (as a sensor integrates light), then warped bilinearly.
    """
    affine = ground_to_image_affine(scene, camera, east, north, altitude_m, yaw_enu)
    image = scene.image
    k = gsd_at(camera, altitude_m) / scene.m_per_px
    if k > 1.5:
        factor = int(k)
        small = cv2.resize(image, (max(1, image.shape[1] // factor), max(1, image.shape[0] // factor)),
                           interpolation=cv2.INTER_AREA)
        # scene pixel p is small pixel p * (small size / size) (pixel edges, not centres)
        sx, sy = small.shape[1] / image.shape[1], small.shape[0] / image.shape[0]
        affine = affine * np.array([[sx], [sy]])
        image = small
    return cv2.warpAffine(image, affine, (camera.image_width_px, camera.image_height_px),
                          flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT,
                          borderValue=tuple(int(v) for v in scene.background))


def altitude_to_fill(scene: GroundScene, camera: CameraModel, margin: float = 1.15) -> float:
    """The altitude (m) at which the whole scene fits in the frame with ``margin``, for a demo flight."""
    h, w = scene.image.shape[:2]
    need = max(w * scene.m_per_px / camera.image_width_px, h * scene.m_per_px / camera.image_height_px) * margin
    return need * camera.focal_px
