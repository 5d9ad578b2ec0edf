"""The one place NimbleNav imports pymavlink, so that every link speaks MAVLink 2.

pymavlink chooses its wire protocol from the ``MAVLINK20`` environment variable when ``mavutil``
is first imported; without it the link is MAVLink 1, which cannot sign messages nor carry ids above
255 (CAMERA_IMAGE_CAPTURED is 263). If something imported ``mavutil`` before us without the
variable, the dialect is loaded again as MAVLink 2.
"""
from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil  # noqa: E402  (must follow the environment variable)

if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "1.0") != "2.0":
    mavutil.set_dialect(mavutil.current_dialect)  # the same dialect (ArduPilot's included), as MAVLink 2

mavlink = mavutil.mavlink

__all__ = ["mavlink", "mavutil"]
