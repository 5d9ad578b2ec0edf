"""A fake ArduCopter on a pymavlink connection, for tests and demos without a flight controller.

ArduPilot SITL cannot be pip- or apt-installed here, so this thread plays the vehicle side of the
MAVLink conversation closely enough for the ground-station code to be exercised end to end:

- HEARTBEAT (QUADROTOR, ARDUPILOTMEGA, custom mode, armed flag) at ``heartbeat_hz``;
- GLOBAL_POSITION_INT, ATTITUDE, LOCAL_POSITION_NED (and DISTANCE_SENSOR with ``rangefinder``) at
  the rates asked with MAV_CMD_SET_MESSAGE_INTERVAL / REQUEST_DATA_STREAM; like an ArduPilot whose
  SRx_ stream parameters are 0, nothing streams until asked unless ``stream_by_default``;
- COMMAND_ACK for DO_SET_MODE, ARM/DISARM, NAV_TAKEOFF, NAV_LAND, DO_REPOSITION (COMMAND_INT),
  SET_MESSAGE_INTERVAL, DO_DIGICAM_CONTROL and IMAGE_START_CAPTURE, with ArduCopter's preconditions
  (take-off needs GUIDED and armed; reposition needs to be airborne in GUIDED);
- CAMERA_FEEDBACK after DO_DIGICAM_CONTROL and CAMERA_IMAGE_CAPTURED after IMAGE_START_CAPTURE;
- simple kinematics: climbs, descends and flies straight towards its target at fixed speeds;
- optional MAVLink 2 signing of everything it sends (and rejection of unsigned commands);
- :meth:`FakeVehicle.silence` / :meth:`FakeVehicle.resume` to imitate a lost radio link, and
  ``silence_after_ack`` to lose it in the middle of an exchange (after a command's ACK, before the
  report that follows it).

Run one for a demo: ``python -m nimblenav.uav.fake_vehicle udpout:127.0.0.1:14550``.
"""
from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import socket
import threading
import time
from typing import Any, Callable, Dict, List, Optional, Set, Tuple

from nimblenav.net import free_port as _free_port
from nimblenav.uav import telemetry as tm
from nimblenav.uav._mav import mavlink, mavutil

logger = logging.getLogger(__name__)

COPTER_MODES = mavutil.mode_mapping_byname(mavlink.MAV_TYPE_QUADROTOR)
_MODE_NAMES = {number: name for name, number in COPTER_MODES.items()}
_TELEMETRY_IDS = (
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mavlink.MAVLINK_MSG_ID_ATTITUDE,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR,
)


@dataclasses.dataclass
class FakeVehicleConfig:
    """How the fake vehicle behaves; defaults are a small quadcopter over flat ground."""

    system_id: int = 1
    component_id: int = 1  # MAV_COMP_ID_AUTOPILOT1
    home: Tuple[float, float, float] = (47.397742, 8.545594, 488.0)  # lat, lon, alt MSL
    heartbeat_hz: float = 1.0
    stream_by_default: bool = False
    default_rate_hz: float = 4.0
    climb_rate_mps: float = 10.0
    descent_rate_mps: float = 10.0
    speed_mps: float = 20.0
    yaw_rad: float = 0.3
    focal_length_mm: float = 3.04
    rangefinder: bool = False
    terrain_height_m: float = 0.0  # ground under the vehicle above home; the rangefinder sees it
    signing_key: Optional[bytes] = None
    sign_outgoing: bool = True


class FakeVehicle:
    """The fake vehicle; start it, point a :class:`~nimblenav.uav.link.MavlinkLink` at it, stop it.

    Args:
        device: the vehicle's end of the link, e.g. ``udpout:127.0.0.1:14550`` when the ground
            station listens with ``udpin:127.0.0.1:14550``, or ``tcpin:127.0.0.1:5760`` for ``tcp:``.
        config: behaviour (see :class:`FakeVehicleConfig`); keyword arguments override its fields.
    """

    def __init__(self, device: str, config: Optional[FakeVehicleConfig] = None, **overrides: Any) -> None:
        self.device = device
        self.config = dataclasses.replace(config or FakeVehicleConfig(), **overrides)
        #: COMMAND id -> MAV_RESULT to answer instead of the normal handling (failure injection).
        self.forced_results: Dict[int, int] = {}
        #: COMMAND ids after whose ACK the vehicle falls silent (the report that follows is lost), as a
        #: radio link that drops mid-exchange; :meth:`resume` ends it. Each id works once.
        self.silence_after_ack: Set[int] = set()
        #: Every COMMAND_LONG / COMMAND_INT id received, in order.
        self.received_commands: List[int] = []
        #: message id -> interval in seconds (<= 0: off), as asked by the ground station.
        self.intervals: Dict[int, float] = {}
        self.mode = "STABILIZE"
        self.armed = False
        self.ned = [0.0, 0.0, 0.0]
        self.target_ned: Optional[List[float]] = None
        self.captures = 0
        self.unsigned_rejected = 0
        self._silent = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: Optional[threading.Thread] = None
        self._conn: Any = None
        self._boot = time.monotonic()
        self._last_sent: Dict[int, float] = {}
        if self.config.stream_by_default:
            for msg_id in _TELEMETRY_IDS:
                self.intervals[msg_id] = 1.0 / self.config.default_rate_hz

    # ------------------------------------------------------------------ control
    def start(self) -> FakeVehicle:
        """Open the connection and start the vehicle thread; returns self."""
        self._conn = mavutil.mavlink_connection(
            self.device, source_system=self.config.system_id, source_component=self.config.component_id, retries=0
        )
        if self.config.signing_key is not None:
            self._conn.setup_signing(
                bytes(self.config.signing_key),
                sign_outgoing=self.config.sign_outgoing,
                allow_unsigned_callback=self._allow_unsigned,
            )
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="fake-vehicle", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and close the connection."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def silence(self) -> None:
        """Fall silent, as if the radio link were lost: send nothing, ignore everything received."""
        self._silent.set()

    def resume(self) -> None:
        """End :meth:`silence`."""
        self._silent.clear()

    def __enter__(self) -> FakeVehicle:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    @property
    def relative_alt_m(self) -> float:
        """Current altitude above home, metres."""
        return -self.ned[2]

    def lat_lon(self) -> Tuple[float, float]:
        """Current (lat, lon) in degrees."""
        lat0, lon0, _ = self.config.home
        return tm.offset_lat_lon(lat0, lon0, self.ned[0], self.ned[1])

    # ------------------------------------------------------------------ loop
    def _allow_unsigned(self, mav: Any, msg_id: int) -> bool:
        self.unsigned_rejected += 1
        return False

    def _run(self) -> None:
        last = time.monotonic()
        last_heartbeat = 0.0
        while not self._stop.is_set():
            msg = self._conn.recv_match(blocking=True, timeout=0.01)
            now = time.monotonic()
            with self._lock:
                self._fly(now - last)
            last = now
            if self._silent.is_set():
                continue
            if msg is not None:
                try:
                    self._handle(msg)
                except Exception as exc:  # a malformed request must not kill the fake vehicle
                    logger.warning("fake vehicle: %s on %s", exc, msg.get_type())
            if now - last_heartbeat >= 1.0 / self.config.heartbeat_hz:
                last_heartbeat = now
                self._send_heartbeat()
            self._send_streams(now)

    def _fly(self, dt: float) -> None:
        if self.target_ned is None or not self.armed:
            return
        for axis, limit in ((0, self.config.speed_mps), (1, self.config.speed_mps)):
            step = self.target_ned[axis] - self.ned[axis]
            self.ned[axis] += max(-limit * dt, min(limit * dt, step))
        step = self.target_ned[2] - self.ned[2]
        rate = self.config.descent_rate_mps if step > 0 else self.config.climb_rate_mps
        self.ned[2] += max(-rate * dt, min(rate * dt, step))
        if self.mode == "LAND" and self.ned[2] >= -1e-3:
            self.ned[2] = 0.0
            self.armed = False  # ArduCopter disarms itself after landing
            self.target_ned = None

    # ------------------------------------------------------------------ sending
    def _send_heartbeat(self) -> None:
        base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base_mode |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        self._conn.mav.heartbeat_send(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base_mode, COPTER_MODES[self.mode], status
        )

    def _due(self, msg_id: int, now: float) -> bool:
        interval = self.intervals.get(msg_id, 0.0)
        if interval <= 0 or now - self._last_sent.get(msg_id, 0.0) < interval:
            return False
        self._last_sent[msg_id] = now
        return True

    def _send_streams(self, now: float) -> None:
        mav = self._conn.mav
        boot_ms = int((now - self._boot) * 1000)
        with self._lock:
            north, east, down = self.ned
        lat, lon = self.lat_lon()
        alt_msl = self.config.home[2] - down
        if self._due(mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, now):
            hdg = int(round(math.degrees(self.config.yaw_rad) % 360 * 100))
            mav.global_position_int_send(
                boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt_msl * 1000)),
                int(round(-down * 1000)), 0, 0, 0, hdg,
            )
        if self._due(mavlink.MAVLINK_MSG_ID_ATTITUDE, now):
            mav.attitude_send(boot_ms, 0.0, 0.0, self.config.yaw_rad, 0.0, 0.0, 0.0)
        if self._due(mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, now):
            mav.local_position_ned_send(boot_ms, north, east, down, 0.0, 0.0, 0.0)
        if self.config.rangefinder and self._due(mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR, now):
            distance_cm = int(round(max(0.0, -down - self.config.terrain_height_m) * 100))
            mav.distance_sensor_send(
                boot_ms, 20, 4000, distance_cm, mavlink.MAV_DISTANCE_SENSOR_LASER, 0,
                mavlink.MAV_SENSOR_ROTATION_PITCH_270, 0,
            )

    def _ack(self, msg: Any, command: int, result: int) -> None:
        self._conn.mav.command_ack_send(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    # ------------------------------------------------------------------ receiving
    def _handle(self, msg: Any) -> None:
        mtype = msg.get_type()
        if mtype in ("COMMAND_LONG", "COMMAND_INT"):
            if msg.target_system not in (0, self.config.system_id):
                return
            self.received_commands.append(msg.command)
            forced = self.forced_results.get(msg.command)
            if forced is not None:
                self._ack(msg, msg.command, forced)
                return
            with self._lock:
                result, after = self._command(msg)
            self._ack(msg, msg.command, result)
            if msg.command in self.silence_after_ack:
                self.silence_after_ack.discard(msg.command)
                self._silent.set()
                return
            if after is not None:
                after()
        elif mtype == "REQUEST_DATA_STREAM":
            interval = 1.0 / msg.req_message_rate if msg.start_stop and msg.req_message_rate > 0 else 0.0
            for msg_id in _TELEMETRY_IDS:
                self.intervals[msg_id] = interval
        elif mtype == "SET_POSITION_TARGET_GLOBAL_INT" and self.mode == "GUIDED" and self.armed:
            with self._lock:
                self._set_target(msg.lat_int * 1e-7, msg.lon_int * 1e-7, msg.alt)

    def _set_target(self, lat: float, lon: float, rel_alt: float) -> None:
        lat0, lon0, _ = self.config.home
        north, east = tm.ned_offset_m(lat0, lon0, lat, lon)
        self.target_ned = [north, east, -rel_alt]

    def _command(self, msg: Any) -> Tuple[int, Any]:
        """Handle one command: (MAV_RESULT, optional follow-up sent after the ack)."""
        handlers: Dict[int, Callable[[Any, bool], Tuple[int, Any]]] = {
            mavlink.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            mavlink.MAV_CMD_NAV_TAKEOFF: self._cmd_takeoff,
            mavlink.MAV_CMD_NAV_LAND: self._cmd_land,
            mavlink.MAV_CMD_DO_REPOSITION: self._cmd_reposition,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_message_interval,
            mavlink.MAV_CMD_DO_DIGICAM_CONTROL: self._cmd_digicam,
            mavlink.MAV_CMD_IMAGE_START_CAPTURE: self._cmd_image_capture,
        }
        handler = handlers.get(msg.command)
        if handler is None:
            return mavlink.MAV_RESULT_UNSUPPORTED, None
        airborne = self.armed and self.ned[2] < -0.5
        return handler(msg, airborne)

    def _cmd_set_mode(self, msg: Any, airborne: bool) -> Tuple[int, Any]:
        name = _MODE_NAMES.get(int(msg.param2))
        if name is None or not int(msg.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_DENIED, None
        self.mode = name
        if name == "LAND":
            self._start_landing()
        return mavlink.MAV_RESULT_ACCEPTED, None

    def _cmd_arm_disarm(self, msg: Any, airborne: bool) -> Tuple[int, Any]:
        if msg.param1 == 1:
            self.armed = True
        elif msg.param1 == 0:
            if airborne:
                return mavlink.MAV_RESULT_FAILED, None  # no disarming in flight without force
            self.armed = False
        else:
            return mavlink.MAV_RESULT_DENIED, None
        return mavlink.MAV_RESULT_ACCEPTED, None

    def _cmd_takeoff(self, msg: Any, airborne: bool) -> Tuple[int, Any]:
        if not (self.armed and self.mode == "GUIDED") or airborne or msg.param7 <= 0:
            return mavlink.MAV_RESULT_FAILED, None
        self.target_ned = [self.ned[0], self.ned[1], -float(msg.param7)]
        return mavlink.MAV_RESULT_ACCEPTED, None

    def _cmd_land(self, msg: Any, airborne: bool) -> Tuple[int, Any]:
        self.mode = "LAND"
        self._start_landing()
        return mavlink.MAV_RESULT_ACCEPTED, None

    def _cmd_reposition(self, msg: Any, airborne: bool) -> Tuple[int, Any]:
        if not mtype_is(msg, "COMMAND_INT"):
            return mavlink.MAV_RESULT_UNSUPPORTED, None  # its position needs COMMAND_INT's integers
        if not (airborne and self.mode == "GUIDED"):
            return mavlink.MAV_RESULT_FAILED, None
        self._set_target(msg.x * 1e-7, msg.y * 1e-7, msg.z)
        return mavlink.MAV_RESULT_ACCEPTED, None

    def _cmd_message_interval(self, msg: Any, airborne: bool) -> Tuple[int, Any]:
        msg_id, period_us = int(msg.param1), msg.param2
        if period_us < 0:
            self.intervals[msg_id] = 0.0
        else:
            self.intervals[msg_id] = 1.0 / self.config.default_rate_hz if period_us == 0 else period_us * 1e-6
        return mavlink.MAV_RESULT_ACCEPTED, None

    def _cmd_digicam(self, msg: Any, airborne: bool) -> Tuple[int, Any]:
        if msg.param5 != 1:
            return mavlink.MAV_RESULT_ACCEPTED, None
        return mavlink.MAV_RESULT_ACCEPTED, self._camera_feedback

    def _cmd_image_capture(self, msg: Any, airborne: bool) -> Tuple[int, Any]:
        if msg.param3 != 1:
            return mavlink.MAV_RESULT_DENIED, None  # only single shots
        return mavlink.MAV_RESULT_ACCEPTED, self._image_captured

    def _start_landing(self) -> None:
        self.target_ned = [self.ned[0], self.ned[1], 0.0]

    def _camera_feedback(self) -> None:
        self.captures += 1
        lat, lon = self.lat_lon()
        down = self.ned[2]
        self._conn.mav.camera_feedback_send(
            int(time.time() * 1e6), 0, 0, self.captures, int(round(lat * 1e7)), int(round(lon * 1e7)),
            self.config.home[2] - down, -down, 0.0, 0.0, math.degrees(self.config.yaw_rad),
            self.config.focal_length_mm, mavlink.CAMERA_FEEDBACK_PHOTO, self.captures,
        )

    def _image_captured(self) -> None:
        self.captures += 1
        lat, lon = self.lat_lon()
        down = self.ned[2]
        q = [math.cos(self.config.yaw_rad / 2), 0.0, 0.0, math.sin(self.config.yaw_rad / 2)]  # w, x, y, z
        self._conn.mav.camera_image_captured_send(
            int((time.monotonic() - self._boot) * 1000), int(time.time() * 1e6), 0, int(round(lat * 1e7)),
            int(round(lon * 1e7)), int(round((self.config.home[2] - down) * 1000)), int(round(-down * 1000)), q,
            self.captures - 1, 1, b"",
        )


def free_port(kind: int = socket.SOCK_DGRAM, host: str = "127.0.0.1") -> int:
    """A free port for a vehicle link (UDP by default): :func:`nimblenav.net.free_port`."""
    return _free_port(kind, host)


def mtype_is(msg: Any, name: str) -> bool:
    """True when ``msg`` is a ``name`` message."""
    return msg.get_type() == name


def main(argv: Optional[List[str]] = None) -> None:
    """Run a fake vehicle until interrupted (demo and manual testing)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("device", help="vehicle end, e.g. udpout:127.0.0.1:14550 or tcpin:127.0.0.1:5760")
    parser.add_argument("--key-file", help="sign with this MAVLink 2 key file (passphrase or 64 hex digits)")
    parser.add_argument("--stream", action="store_true", help="stream telemetry without being asked")
    args = parser.parse_args(argv)
    key = None
    if args.key_file:
        from nimblenav.uav.link import load_signing_key

        key = load_signing_key(args.key_file)
    logging.basicConfig(level=logging.INFO)
    with FakeVehicle(args.device, signing_key=key, stream_by_default=args.stream):
        logger.info("fake vehicle on %s; Ctrl-C to stop", args.device)
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass


if __name__ == "__main__":
    main()
