"""Overhead capture: trigger the camera, take the frame, attach that instant's telemetry and GSD.

The picture does not travel over MAVLink. The flight controller is told to shoot
(MAV_CMD_DO_DIGICAM_CONTROL, any ArduPilot, answered by CAMERA_FEEDBACK; or
MAV_CMD_IMAGE_START_CAPTURE, ArduPilot ≥ 4.4 and MAVLink cameras, answered by
CAMERA_IMAGE_CAPTURED), and the frame is taken from a camera source on the companion computer: an
OpenCV device or file, or any callable returning an image (a ROS topic's latest image in the node).

The ground sample distance (metres per pixel of a nadir camera) is ``GSD = H / f_px``, with ``H``
the height above ground and ``f_px`` the focal length in pixels (K[0][0]); from a datasheet
``f_px = focal_mm * image_width_px / sensor_width_mm``. The map generator can then scale the map from
GSD instead of the paper's robot-ROI method. ``H`` is taken, best first, from a fresh downward
rangefinder, the CAMERA_FEEDBACK altitude above home at the shot, or the telemetry's altitude above
home (flat ground at home's elevation assumed).

A link lost during a capture (no heartbeat for the link's timeout, or a reconnect meanwhile) does
not fail the capture at once: it waits up to ``link_wait_s`` for the vehicle's heartbeat and then
takes the whole capture again, once (a shot whose report was lost cannot be trusted). Otherwise it
fails with a :class:`CaptureError` that starts "UAV link lost during capture". Either way nothing
half done is returned: a :class:`Capture` is only built from one complete attempt.
"""
from __future__ import annotations

import dataclasses
import logging
import os
import threading
import time
from typing import Any, Callable, Optional, Tuple, Union

import cv2
import numpy as np

from nimblenav.mapping.scale import mpp_from_gsd
from nimblenav.uav import commands
from nimblenav.uav import telemetry as tm
from nimblenav.uav._mav import mavlink
from nimblenav.uav.link import LinkError, MavlinkLink

logger = logging.getLogger(__name__)

FrameSource = Callable[[], np.ndarray]
TRIGGERS = ("digicam", "image_start_capture", "none")
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")


class CaptureError(LinkError):
    """A capture could not be completed; the message says which step failed."""


class CaptureLinkLostError(CaptureError):
    """A capture refused because the link was lost during it; the message starts "UAV link lost during capture"."""


class _AttemptLinkLostError(CaptureError):
    """Internal to :meth:`Capturer.capture`: an attempt failed because the link did (cause attached)."""


def focal_px_from_sensor(focal_mm: float, sensor_width_mm: float, image_width_px: int) -> float:
    """Focal length in pixels from the datasheet: ``focal_mm * image_width_px / sensor_width_mm``."""
    checks = (("focal_mm", focal_mm), ("sensor_width_mm", sensor_width_mm), ("image_width_px", image_width_px))
    for name, value in checks:
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value}")
    return focal_mm * image_width_px / sensor_width_mm


def ground_sample_distance(altitude_m: float, focal_px: float) -> float:
    """GSD of a nadir camera in m/px: ``altitude_m / focal_px`` (shared with the map scaler)."""
    return mpp_from_gsd(altitude_m, focal_px)


@dataclasses.dataclass(frozen=True)
class CameraModel:
    """Pinhole intrinsics at a reference resolution.

    Attributes:
        focal_px: focal length in pixels (K[0][0]) at ``image_width_px``.
        image_width_px, image_height_px: the resolution ``focal_px`` belongs to; a frame of another
            width from the same sensor scales the focal length proportionally.
    """

    focal_px: float
    image_width_px: int
    image_height_px: int

    def __post_init__(self) -> None:
        if not self.focal_px > 0 or self.image_width_px <= 0 or self.image_height_px <= 0:
            raise ValueError(
                f"camera model needs focal_px > 0 and a positive size, got f={self.focal_px} "
                f"size={self.image_width_px}x{self.image_height_px}"
            )

    @classmethod
    def from_sensor(
        cls, focal_mm: float, sensor_width_mm: float, image_width_px: int, image_height_px: int
    ) -> CameraModel:
        """From datasheet figures, e.g. Pi Camera v2: 3.04 mm, 3.68 mm, 3280 x 2464 px."""
        return cls(focal_px_from_sensor(focal_mm, sensor_width_mm, image_width_px), image_width_px, image_height_px)

    def focal_px_for_width(self, width_px: int) -> float:
        """Focal length in pixels for a frame ``width_px`` wide (same sensor, resized)."""
        return self.focal_px * width_px / self.image_width_px

    def camera_matrix(self, width_px: int, height_px: int) -> np.ndarray:
        """3x3 K for a ``width_px`` x ``height_px`` frame, principal point at the centre."""
        f = self.focal_px_for_width(width_px)
        return np.array([[f, 0.0, (width_px - 1) / 2.0], [0.0, f, (height_px - 1) / 2.0], [0.0, 0.0, 1.0]])


@dataclasses.dataclass(frozen=True)
class CameraFeedback:
    """What the vehicle reported about one shot (CAMERA_FEEDBACK or CAMERA_IMAGE_CAPTURED)."""

    source: str
    image_index: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    alt_rel_m: float
    time_usec: int
    yaw_deg: Optional[float] = None
    focal_mm: Optional[float] = None

    @classmethod
    def from_message(cls, msg: Any) -> CameraFeedback:
        """Decode either message into SI units."""
        if msg.get_type() == "CAMERA_FEEDBACK":
            return cls("CAMERA_FEEDBACK", int(msg.img_idx), msg.lat * 1e-7, msg.lng * 1e-7, float(msg.alt_msl),
                       float(msg.alt_rel), int(msg.time_usec), float(msg.yaw), float(msg.foc_len) or None)
        if msg.get_type() == "CAMERA_IMAGE_CAPTURED":
            return cls("CAMERA_IMAGE_CAPTURED", int(msg.image_index), msg.lat * 1e-7, msg.lon * 1e-7,
                       msg.alt * 1e-3, msg.relative_alt * 1e-3, int(msg.time_utc))
        raise ValueError(f"not a camera report: {msg.get_type()}")


@dataclasses.dataclass(frozen=True)
class Capture:
    """One overhead picture with the telemetry of its instant and its ground sample distance.

    Attributes:
        image: the frame, HxWx3 BGR (or HxW grey), uint8.
        telemetry: snapshot taken when the shutter was triggered.
        feedback: the vehicle's camera report, or None with ``trigger="none"``.
        altitude_m: height above ground used for the GSD; ``altitude_source`` says where from
            (``rangefinder``, ``camera_feedback`` or ``relative_alt``).
        focal_px: focal length in pixels at this frame's width.
        gsd_m_per_px: ``altitude_m / focal_px``.
        stamp: host time (``time.time()``) of the trigger.
        attempts: 2 when the link was lost during the first attempt and the capture was taken again.
    """

    image: np.ndarray
    telemetry: tm.Telemetry
    feedback: Optional[CameraFeedback]
    altitude_m: float
    altitude_source: str
    focal_px: float
    gsd_m_per_px: float
    stamp: float
    attempts: int = 1

    @property
    def footprint_m(self) -> Tuple[float, float]:
        """Ground covered (width, height) in metres."""
        return self.image.shape[1] * self.gsd_m_per_px, self.image.shape[0] * self.gsd_m_per_px


class OpenCVSource:
    """Frames from an OpenCV ``VideoCapture`` (device index, device path, video file or URL).

    Live cameras buffer frames; ``flush`` frames are grabbed and dropped first so that the frame
    returned was exposed after the call, i.e. after the trigger.
    """

    def __init__(self, device: Union[int, str], flush: int = 4) -> None:
        self.device = device
        self.flush = flush
        self._lock = threading.Lock()
        self._cap = cv2.VideoCapture(device)
        if not self._cap.isOpened():
            raise CaptureError(f"cannot open camera source {device!r} with OpenCV")
        self._live = isinstance(device, int) or str(device).startswith("/dev/")

    def __call__(self) -> np.ndarray:
        with self._lock:
            for _ in range(self.flush if self._live else 0):
                self._cap.grab()
            ok, frame = self._cap.read()
        if not ok or frame is None:
            raise CaptureError(f"camera source {self.device!r} returned no frame")
        return frame

    def close(self) -> None:
        """Release the device."""
        self._cap.release()


class ImageFileSource:
    """The image in a file, read anew at each call (a companion process may overwrite it)."""

    def __init__(self, path: str) -> None:
        if not os.path.isfile(path):
            raise CaptureError(f"camera image file {path!r} does not exist")
        self.path = path

    def __call__(self) -> np.ndarray:
        frame = cv2.imread(self.path, cv2.IMREAD_COLOR)
        if frame is None:
            raise CaptureError(f"OpenCV cannot decode the image file {self.path!r}")
        return frame


def open_camera_source(spec: Union[int, str, FrameSource]) -> FrameSource:
    """A frame source from a device index (``0`` or ``"0"``), an image file, a device/video path, or a callable."""
    if callable(spec):
        return spec
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().isdigit()):
        return OpenCVSource(int(spec))
    if not isinstance(spec, str) or not spec.strip():
        raise CaptureError(f"camera source must be a device index, a path or a callable, got {spec!r}")
    if spec.lower().endswith(_IMAGE_SUFFIXES):
        return ImageFileSource(spec)
    return OpenCVSource(spec)


def _check_frame(frame: Any) -> np.ndarray:
    if not isinstance(frame, np.ndarray) or frame.ndim not in (2, 3) or frame.size == 0:
        shape = getattr(frame, "shape", "")
        raise CaptureError(f"camera source gave {type(frame).__name__} {shape}; expected an HxW[x3] uint8 image")
    if frame.dtype != np.uint8:
        raise CaptureError(f"camera source gave dtype {frame.dtype}; expected uint8")
    return frame


class Capturer:
    """Takes :class:`Capture` s through a link and a frame source.

    Args:
        link: a connected :class:`MavlinkLink`.
        source: anything :func:`open_camera_source` accepts.
        camera: the camera's intrinsics (for the focal length in pixels).
        trigger: ``"digicam"`` (MAV_CMD_DO_DIGICAM_CONTROL, all ArduPilot versions),
            ``"image_start_capture"`` (MAV_CMD_IMAGE_START_CAPTURE) or ``"none"`` (no flight-controller
            camera: frame and telemetry only).
        ack_timeout_s: wait for the trigger's COMMAND_ACK.
        feedback_timeout_s: wait for the vehicle's camera report after the ACK.
        require_feedback: fail when the report does not come (else warn and use the telemetry).
        rangefinder_max_age_s: a rangefinder reading older than this is not used for the altitude.
        link_wait_s: how long a capture whose link was lost waits for the vehicle to come back before
            it is taken again (once); 0 fails it at once.
    """

    def __init__(
        self,
        link: MavlinkLink,
        source: Union[int, str, FrameSource],
        camera: CameraModel,
        trigger: str = "digicam",
        ack_timeout_s: float = 3.0,
        feedback_timeout_s: float = 3.0,
        require_feedback: bool = True,
        rangefinder_max_age_s: float = 1.0,
        link_wait_s: float = 10.0,
    ) -> None:
        if link_wait_s < 0:
            raise ValueError(f"link_wait_s must be >= 0, got {link_wait_s}")
        if trigger not in TRIGGERS:
            raise ValueError(f"unknown camera trigger {trigger!r}; use one of {', '.join(TRIGGERS)}")
        self.link = link
        self.source = open_camera_source(source)
        self.camera = camera
        self.trigger = trigger
        self.ack_timeout_s = ack_timeout_s
        self.feedback_timeout_s = feedback_timeout_s
        self.require_feedback = require_feedback
        self.rangefinder_max_age_s = rangefinder_max_age_s
        self.link_wait_s = link_wait_s
        self._sequence = 0
        self._lock = threading.Lock()

    def capture(self) -> Capture:
        """Trigger, read the camera report, take the frame, and compute the GSD (one at a time).

        If the link is lost during the trigger's exchange, waits up to ``link_wait_s`` for the vehicle
        and takes the capture again, once (``Capture.attempts == 2``).

        Raises:
            CaptureError: no report, no frame, or no usable altitude (on the ground: GSD undefined).
            CaptureLinkLostError: "UAV link lost during capture; ..." when the link did not come back
                in time or the second attempt failed too.
            commands.CommandRejectedError / commands.CommandTimeoutError: the trigger was refused, or
                unanswered on a link that stayed up.
        """
        with self._lock:
            losses = self.link.stats.link_losses
            try:
                return self._capture_once(1)
            except _AttemptLinkLostError as lost:
                first = lost.__cause__
            if not self.link_wait_s > 0:
                raise CaptureLinkLostError(f"UAV link lost during capture; not retried (link_wait_s is 0): {first}"
                                           ) from first
            waited = time.monotonic()
            if not self._wait_for_link(self.link_wait_s):
                raise CaptureLinkLostError(
                    f"UAV link lost during capture; the vehicle was not back within {self.link_wait_s:g} s, "
                    f"nothing captured (first attempt: {first})") from first
            logger.warning("UAV link lost during capture (%s); back after %.1f s (%d loss(es)): capturing again",
                           first, time.monotonic() - waited, self.link.stats.link_losses - losses)
            try:
                return self._capture_once(2)
            except _AttemptLinkLostError as lost:
                raise CaptureLinkLostError(
                    f"UAV link lost during capture, twice; nothing captured: {lost.__cause__}") from lost.__cause__
            except LinkError as exc:
                raise CaptureLinkLostError(
                    f"UAV link lost during capture; the second attempt, after it came back, failed: {exc}") from exc

    def _capture_once(self, attempt: int) -> Capture:
        """One complete attempt; _AttemptLinkLostError when the trigger's exchange failed because the link did."""
        stamp = time.time()
        snapshot = self.link.telemetry()
        losses = self.link.stats.link_losses
        try:
            feedback = self._trigger()
        except commands.CommandRejectedError:
            raise  # the vehicle answered: the link is fine
        except LinkError as exc:
            if self._link_lost_since(losses):
                raise _AttemptLinkLostError(str(exc)) from exc
            raise
        frame = _check_frame(self.source())
        altitude, source = self._altitude(snapshot, feedback, stamp)
        focal_px = self.camera.focal_px_for_width(frame.shape[1])
        return Capture(frame, snapshot, feedback, altitude, source, focal_px,
                       ground_sample_distance(altitude, focal_px), stamp, attempt)

    def _link_lost_since(self, losses: int) -> bool:
        """Whether the link went down since ``losses`` was read, or is silent now.

        An unanswered trigger on a silent link usually fails before the link is declared down
        (ACK wait < link timeout), so silence is settled by waiting one link timeout for a
        heartbeat: none means lost; one, with no loss counted, means the vehicle itself failed.
        """
        if self.link.stats.link_losses != losses or not self.link.link_up:
            return True
        heard = self.link.wait_message("HEARTBEAT", timeout_s=self.link.link_timeout_s)
        return heard is None or self.link.stats.link_losses != losses

    def _wait_for_link(self, timeout_s: float) -> bool:
        """Wait for the link to be up with a fresh vehicle heartbeat; False after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            heard = self.link.wait_message("HEARTBEAT", timeout_s=deadline - time.monotonic())
            if heard is not None and self.link.link_up:
                return True
        return False

    def capture_when_hovering(
        self, altitude_m: float, tolerance_m: float = 0.5, steady_s: float = 1.0, timeout_s: float = 60.0
    ) -> Capture:
        """Wait until the vehicle has held ``altitude_m`` (± ``tolerance_m``) for ``steady_s``, then capture."""
        deadline = time.monotonic() + timeout_s
        steady_since: Optional[float] = None
        while steady_since is None or time.monotonic() - steady_since < steady_s:
            now = time.monotonic()
            if now > deadline:
                raise CaptureError(
                    f"vehicle did not hover at {altitude_m:g} m ± {tolerance_m:g} within {timeout_s:g} s")
            agl = self.link.telemetry().altitude_agl_m(self.rangefinder_max_age_s)
            near = agl is not None and abs(agl - altitude_m) <= tolerance_m
            steady_since = (steady_since or now) if near else None
            time.sleep(0.05)
        return self.capture()

    def _trigger(self) -> Optional[CameraFeedback]:
        if self.trigger == "none":
            return None
        self._sequence += 1
        if self.trigger == "digicam":
            report, command = "CAMERA_FEEDBACK", mavlink.MAV_CMD_DO_DIGICAM_CONTROL
            # param5 = 1: shoot; the others (session, zoom, focus, command id) left alone
            params = [0, 0, 0, 0, 1, 0, 0]
        else:
            report, command = "CAMERA_IMAGE_CAPTURED", mavlink.MAV_CMD_IMAGE_START_CAPTURE
            # param1 camera id 0 = all, param2 interval 0, param3 one image, param4 sequence number
            params = [0, 0, 1, self._sequence]
        waiter = self.link.expect(report)  # before the command: the report may beat our wait
        try:
            commands.command_long(self.link, command, params, self.ack_timeout_s, retries=0)
            msg = waiter.wait(self.feedback_timeout_s)
        finally:
            self.link.forget(waiter)
        if msg is None:
            if self.require_feedback:
                raise CaptureError(f"camera triggered but no {report} within {self.feedback_timeout_s:g} s")
            logger.warning("no %s after the trigger; using the telemetry snapshot", report)
            return None
        return CameraFeedback.from_message(msg)

    def _altitude(self, snapshot: tm.Telemetry, feedback: Optional[CameraFeedback], now: float) -> Tuple[float, str]:
        if snapshot.rangefinder_m is not None and now - snapshot.rangefinder_stamp <= self.rangefinder_max_age_s:
            altitude, source = snapshot.rangefinder_m, "rangefinder"
        elif feedback is not None:
            altitude, source = feedback.alt_rel_m, "camera_feedback"
        elif snapshot.position is not None:
            altitude, source = snapshot.position.relative_alt_m, "relative_alt"
        else:
            raise CaptureError("no altitude known at the capture: no position telemetry yet")
        if not altitude > 0:
            raise CaptureError(  # (+ 0.0: no "-0.00 m")
                f"altitude above ground is {altitude + 0.0:.2f} m ({source}): GSD is undefined on the ground")
        return float(altitude), source
