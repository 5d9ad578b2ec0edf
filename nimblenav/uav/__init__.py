"""The UAV side of NimbleNav over MAVLink 2 (pymavlink), free of ROS.

- :mod:`~nimblenav.uav.link`: connection strings, heartbeat wait, stream requests, link-loss
  detection and reconnection, MAVLink 2 signing (:class:`MavlinkLink`).
- :mod:`~nimblenav.uav.commands`: GUIDED, arm, take-off, go-to, land, each confirmed by COMMAND_ACK.
- :mod:`~nimblenav.uav.telemetry`: position, attitude, altitude, mode and armed state as dataclasses.
- :mod:`~nimblenav.uav.capture`: camera trigger, frame, telemetry of that instant, ground sample distance.
- :mod:`~nimblenav.uav.fake_vehicle`: a pymavlink vehicle on loopback for tests and demos.

Importing this package sets ``MAVLINK20=1`` before pymavlink is loaded (see ``_mav``).
"""
from __future__ import annotations

from nimblenav.uav import _mav  # noqa: F401  (MAVLink 2 before anything else imports mavutil)
from nimblenav.uav.capture import (
    CameraModel,
    Capture,
    CaptureError,
    Capturer,
    focal_px_from_sensor,
    ground_sample_distance,
    open_camera_source,
)
from nimblenav.uav.commands import CommandError, CommandRejectedError, CommandTimeoutError
from nimblenav.uav.link import (
    ConnectionStringError,
    HeartbeatTimeoutError,
    LinkError,
    MavlinkLink,
    SigningConfig,
    load_signing_key,
    parse_connection_string,
)
from nimblenav.uav.telemetry import Telemetry

__all__ = [
    "CameraModel",
    "Capture",
    "CaptureError",
    "Capturer",
    "CommandError",
    "CommandRejectedError",
    "CommandTimeoutError",
    "ConnectionStringError",
    "HeartbeatTimeoutError",
    "LinkError",
    "MavlinkLink",
    "SigningConfig",
    "Telemetry",
    "focal_px_from_sensor",
    "ground_sample_distance",
    "load_signing_key",
    "open_camera_source",
    "parse_connection_string",
]
