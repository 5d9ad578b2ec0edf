"""The commands a mapping flight needs, each confirmed by its COMMAND_ACK.

Every function sends one MAVLink command through a :class:`~nimblenav.uav.link.MavlinkLink`, waits
for the COMMAND_ACK that names that command, and raises a clear error if the vehicle refuses
(:class:`CommandRejectedError`, with the MAV_RESULT name) or never answers (:class:`CommandTimeoutError`,
after resending with an incremented ``confirmation`` as the MAVLink command protocol asks).
``MAV_RESULT_IN_PROGRESS`` extends the wait until the final result.

Sequence for a capture flight (ArduCopter): ``set_mode(link, "GUIDED")``, ``arm(link)``,
``takeoff(link, 20)``, ``wait_altitude(link, 20)``, capture, ``goto(...)``, ``land(link)``.
"""
from __future__ import annotations

import logging
import math
import time
from typing import Any, Callable, Optional, Sequence

from nimblenav.uav import telemetry as tm
from nimblenav.uav._mav import mavlink
from nimblenav.uav.link import LinkError, MavlinkLink

logger = logging.getLogger(__name__)

DEFAULT_ACK_TIMEOUT_S = 3.0
#: How many MAV_RESULT_IN_PROGRESS reports may each extend a wait by another timeout.
MAX_PROGRESS_EXTENSIONS = 20


class CommandError(LinkError):
    """A command did not take effect."""


class CommandRejectedError(CommandError):
    """The vehicle answered with a result other than MAV_RESULT_ACCEPTED."""

    def __init__(self, command: int, result: int) -> None:
        self.command = command
        self.result = result
        super().__init__(f"{command_name(command)} rejected by the vehicle: {result_name(result)}")


class CommandTimeoutError(CommandError, TimeoutError):
    """No COMMAND_ACK for the command in time."""


def command_name(command: int) -> str:
    """``MAV_CMD_...`` name of a command id (or the number)."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"MAV_CMD {command}"


def result_name(result: int) -> str:
    """``MAV_RESULT_...`` name of a result code (or the number)."""
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"MAV_RESULT {result}"


def _send_and_ack(
    link: MavlinkLink, command: int, send: Callable[[int], None], timeout_s: float, retries: int
) -> Any:
    """Send (``send(confirmation)``), wait for this command's final ACK; resend on silence."""
    if timeout_s <= 0:
        raise ValueError(f"timeout_s must be positive, got {timeout_s}")

    def final(m: Any) -> bool:
        return m.command == command and m.result != mavlink.MAV_RESULT_IN_PROGRESS

    def progress(m: Any) -> bool:
        return m.command == command and m.result == mavlink.MAV_RESULT_IN_PROGRESS

    for attempt in range(retries + 1):
        waiter = link.expect("COMMAND_ACK", final)
        busy = link.expect("COMMAND_ACK", progress)
        try:
            send(attempt)
            ack = waiter.wait(timeout_s)
            extensions = 0
            # IN_PROGRESS: the vehicle is working on it; each progress report buys one more timeout_s.
            while ack is None and busy.message is not None and extensions < MAX_PROGRESS_EXTENSIONS:
                extensions += 1
                link.forget(busy)
                busy = link.expect("COMMAND_ACK", progress)
                ack = waiter.wait(timeout_s)
        finally:
            link.forget(waiter)
            link.forget(busy)
        if ack is None:
            logger.info("no ACK for %s (attempt %d of %d)", command_name(command), attempt + 1, retries + 1)
            continue
        if ack.result != mavlink.MAV_RESULT_ACCEPTED:
            raise CommandRejectedError(command, ack.result)
        return ack
    raise CommandTimeoutError(
        f"no COMMAND_ACK for {command_name(command)} from vehicle {link.target_system} on {link.spec.device} "
        f"after {retries + 1} tries of {timeout_s:g} s (link {'up' if link.link_up else 'down'})"
    )


def command_long(
    link: MavlinkLink,
    command: int,
    params: Sequence[float] = (),
    timeout_s: float = DEFAULT_ACK_TIMEOUT_S,
    retries: int = 1,
) -> Any:
    """Send COMMAND_LONG and return its accepted COMMAND_ACK.

    Raises:
        CommandRejectedError, CommandTimeoutError, LinkError (link down).
    """
    return _send_and_ack(link, command, lambda conf: link.command_long(command, params, conf), timeout_s, retries)


def set_mode(link: MavlinkLink, mode: str, timeout_s: float = DEFAULT_ACK_TIMEOUT_S) -> None:
    """Switch flight mode by name (e.g. ``"GUIDED"``) with MAV_CMD_DO_SET_MODE.

    Raises:
        ValueError: the vehicle type has no such mode (the message lists the known ones).
    """
    mapping = link.mode_mapping()
    if mode not in mapping:
        raise ValueError(f"unknown flight mode {mode!r}; this vehicle knows {', '.join(sorted(mapping))}")
    # param1 base mode: custom mode enabled; param2 the ArduPilot custom mode number
    command_long(link, mavlink.MAV_CMD_DO_SET_MODE, [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mapping[mode]],
                 timeout_s)


def arm(link: MavlinkLink, timeout_s: float = DEFAULT_ACK_TIMEOUT_S) -> None:
    """Arm the motors (MAV_CMD_COMPONENT_ARM_DISARM, param1 = 1); pre-arm failures are rejections."""
    command_long(link, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1], timeout_s)


def disarm(link: MavlinkLink, timeout_s: float = DEFAULT_ACK_TIMEOUT_S) -> None:
    """Disarm (param1 = 0); the vehicle refuses while flying."""
    command_long(link, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [0], timeout_s)


def takeoff(link: MavlinkLink, altitude_m: float, timeout_s: float = DEFAULT_ACK_TIMEOUT_S) -> None:
    """Take off to ``altitude_m`` above home (MAV_CMD_NAV_TAKEOFF, param7); needs GUIDED and armed."""
    if not altitude_m > 0 or not math.isfinite(altitude_m):
        raise ValueError(f"take-off altitude must be a positive number of metres, got {altitude_m}")
    command_long(link, mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, math.nan, 0, 0, altitude_m], timeout_s)


def goto(
    link: MavlinkLink, lat_deg: float, lon_deg: float, relative_alt_m: float, timeout_s: float = DEFAULT_ACK_TIMEOUT_S
) -> None:
    """Fly to a point in GUIDED with MAV_CMD_DO_REPOSITION in a COMMAND_INT (acknowledged, unlike
    SET_POSITION_TARGET_GLOBAL_INT). Altitude is above home."""
    if not (-90 <= lat_deg <= 90 and -180 <= lon_deg <= 180):
        raise ValueError(f"goto target ({lat_deg}, {lon_deg}) is not a latitude/longitude in degrees")
    frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    # param1 ground speed (-1 default), param2 flags (change to GUIDED), param3 reserved, param4 yaw (NaN keep)
    params = [-1, mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan]
    lat_e7, lon_e7 = int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7))
    command = mavlink.MAV_CMD_DO_REPOSITION
    _send_and_ack(
        link, command, lambda _conf: link.command_int(command, frame, params, lat_e7, lon_e7, relative_alt_m),
        timeout_s, 1,
    )


def land(link: MavlinkLink, timeout_s: float = DEFAULT_ACK_TIMEOUT_S) -> None:
    """Land where the vehicle is (MAV_CMD_NAV_LAND)."""
    command_long(link, mavlink.MAV_CMD_NAV_LAND, [0, 0, 0, math.nan, 0, 0, 0], timeout_s)


def wait_until(
    link: MavlinkLink, condition: Callable[[tm.Telemetry], bool], timeout_s: float, what: str, poll_s: float = 0.05
) -> tm.Telemetry:
    """Poll the telemetry until ``condition`` holds; raise :class:`CommandTimeoutError` naming ``what``."""
    deadline = time.monotonic() + timeout_s
    while True:
        snapshot = link.telemetry()
        if condition(snapshot):
            return snapshot
        if time.monotonic() >= deadline:
            raise CommandTimeoutError(f"vehicle did not reach {what} within {timeout_s:g} s")
        time.sleep(poll_s)


def wait_altitude(
    link: MavlinkLink, altitude_m: float, tolerance_m: float = 0.5, timeout_s: float = 60.0
) -> tm.Telemetry:
    """Wait until the altitude above home is within ``tolerance_m`` of ``altitude_m``."""

    def near(t: tm.Telemetry) -> bool:
        return t.position is not None and abs(t.position.relative_alt_m - altitude_m) <= tolerance_m

    return wait_until(link, near, timeout_s, f"{altitude_m:g} m above home (±{tolerance_m:g} m)")


def wait_position(
    link: MavlinkLink,
    lat_deg: float,
    lon_deg: float,
    tolerance_m: float = 1.0,
    timeout_s: float = 120.0,
    relative_alt_m: Optional[float] = None,
) -> tm.Telemetry:
    """Wait until the vehicle is within ``tolerance_m`` (horizontally, and vertically if given)."""

    def near(t: tm.Telemetry) -> bool:
        if t.position is None:
            return False
        north, east = tm.ned_offset_m(lat_deg, lon_deg, t.position.lat_deg, t.position.lon_deg)
        vertical = 0.0 if relative_alt_m is None else t.position.relative_alt_m - relative_alt_m
        return math.hypot(north, east) <= tolerance_m and abs(vertical) <= tolerance_m

    return wait_until(link, near, timeout_s, f"({lat_deg:.7f}, {lon_deg:.7f}) within {tolerance_m:g} m")
