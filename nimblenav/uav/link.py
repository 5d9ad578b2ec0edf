"""A MAVLink 2 link to one vehicle: connect, heartbeat, streams, liveness, reconnect, signing.

:class:`MavlinkLink` owns one pymavlink connection and one reader thread. The thread is the only
code that reads the connection; it keeps the latest :class:`~nimblenav.uav.telemetry.Telemetry`,
sends the ground-station heartbeat (1 Hz, as MAVProxy does: ArduPilot's GCS failsafe watches it),
hands messages to whoever waits for them (:meth:`MavlinkLink.expect`), and watches liveness: after
``link_timeout_s`` without a message from the vehicle the link is declared down, the connection is
closed and reopened (a serial port that re-enumerates or a TCP peer that restarts needs a new
handle) until the vehicle's heartbeat comes back. Commands are sent from any thread under a lock.

Example:
    .. code-block:: python

        link = MavlinkLink("udpin:0.0.0.0:14550")
        link.connect(timeout_s=10)            # raises HeartbeatTimeoutError naming the device
        print(link.telemetry().position)
        link.close()
"""
from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
import re
import socket
import stat
import threading
import time
from typing import Any, Callable, Dict, List, Optional, Sequence

from nimblenav.uav import telemetry as tm
from nimblenav.uav._mav import mavlink, mavutil

logger = logging.getLogger(__name__)

#: Connection kinds that take ``host:port``; the value says whether port 0 (any) is allowed.
_HOST_PORT_KINDS = {"udpin": True, "udpout": False, "udp": True, "udpbcast": False, "tcp": False, "tcpin": True}
_PASS_THROUGH_KINDS = ("mcast:", "ws:", "wss:", "wsserver:")
_LOG_SUFFIXES = (".tlog", ".bin", ".log", ".px4log", ".mavlink", ".raw")

#: Messages the link asks the vehicle to stream, with what they feed.
STREAMED_MESSAGES = (
    "GLOBAL_POSITION_INT",  # NavSatFix, altitude above home
    "ATTITUDE",  # orientation
    "LOCAL_POSITION_NED",  # local position
    "DISTANCE_SENSOR",  # downward rangefinder, when fitted
)


class LinkError(RuntimeError):
    """Anything that keeps the link from working; the message says what to check."""


class ConnectionStringError(LinkError, ValueError):
    """The connection string cannot name a usable MAVLink endpoint."""


class HeartbeatTimeoutError(LinkError, TimeoutError):
    """No vehicle heartbeat arrived in time."""


class SigningKeyError(LinkError, ValueError):
    """The signing key file is missing, empty or malformed."""


@dataclasses.dataclass(frozen=True)
class ConnectionSpec:
    """A validated connection string: ``kind`` is udpin/udpout/udp/udpbcast/tcp/tcpin/serial/other."""

    device: str
    kind: str
    host: Optional[str] = None
    port: Optional[int] = None
    baud: int = 115200


def parse_connection_string(device: str, baud: int = 115200) -> ConnectionSpec:
    """Validate a pymavlink connection string before pymavlink guesses what it means.

    pymavlink treats any string with a colon as UDP and anything else as a serial port, so a typo
    such as ``udpinn:127.0.0.1:14550`` fails later with an unrelated socket error. Accepted forms:
    ``udpin:HOST:PORT``, ``udpout:HOST:PORT``, ``udp:HOST:PORT``, ``udpbcast:HOST:PORT``,
    ``tcp:HOST:PORT``, ``tcpin:HOST:PORT``, ``mcast:...``, ``ws[s]:...``, ``wsserver:...``, and a
    serial device path (``/dev/ttyACM0``), optionally ``PATH,BAUD`` as MAVProxy writes it.

    Raises:
        ConnectionStringError: naming the bad part and the accepted forms.
    """
    if not isinstance(device, str) or not device.strip():
        raise ConnectionStringError(f"empty MAVLink connection string {device!r}; expected e.g. udpin:0.0.0.0:14550")
    device = device.strip()
    if baud <= 0:
        raise ConnectionStringError(f"baud rate must be positive, got {baud}")
    if device.startswith(_PASS_THROUGH_KINDS):
        return ConnectionSpec(device=device, kind=device.split(":", 1)[0], baud=baud)
    if device.lower().endswith(_LOG_SUFFIXES) or device.startswith("csv:"):
        raise ConnectionStringError(
            f"{device!r} is a log file; a live link needs a vehicle endpoint (udpin:, tcp:, serial)")
    kind, sep, rest = device.partition(":")
    if sep and kind in _HOST_PORT_KINDS:
        match = re.fullmatch(r"([^:\s]+):(\d{1,5})", rest)
        if match is None:
            raise ConnectionStringError(f"{device!r}: {kind}: needs HOST:PORT, e.g. {kind}:127.0.0.1:14550")
        host, port = match.group(1), int(match.group(2))
        if port > 65535 or (port == 0 and not _HOST_PORT_KINDS[kind]):
            raise ConnectionStringError(f"{device!r}: port {port} is out of range (1..65535)")
        return ConnectionSpec(device=device, kind=kind, host=host, port=port, baud=baud)
    if ":" in device and not device.startswith("/"):
        raise ConnectionStringError(
            f"unknown MAVLink connection kind {kind!r} in {device!r}; use udpin:, udpout:, udp:, udpbcast:, "
            "tcp:, tcpin:, mcast:, ws:, wss:, wsserver: or a serial device path such as /dev/ttyACM0"
        )
    path, _, baud_text = device.rpartition(",") if "," in device else (device, "", "")
    if baud_text:
        if not baud_text.isdigit() or int(baud_text) <= 0:
            raise ConnectionStringError(f"{device!r}: baud after the comma must be a positive integer")
        baud = int(baud_text)
    if not path.startswith("/") and not re.fullmatch(r"COM\d+", path):
        raise ConnectionStringError(
            f"{device!r} is neither HOST:PORT kind nor a serial device path; e.g. udpin:0.0.0.0:14550 or /dev/ttyACM0"
        )
    return ConnectionSpec(device=path, kind="serial", baud=baud)


def load_signing_key(path: str) -> bytes:
    """Read a 32-byte MAVLink 2 signing key from a file.

    The file holds either 64 hexadecimal digits (the key itself) or a passphrase, which becomes
    ``sha256(passphrase)`` exactly as MAVProxy's ``signing setup`` and QGroundControl derive it, so
    one file serves this link, the ground station and the vehicle set-up. Surrounding whitespace is
    ignored. A file readable by group or others is accepted with a warning: the key is a secret.

    Raises:
        SigningKeyError: the file is missing or empty.
    """
    try:
        with open(path, "rb") as handle:
            raw = handle.read()
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise SigningKeyError(f"cannot read MAVLink signing key file {path!r}: {exc.strerror}") from exc
    text = raw.strip()
    if not text:
        raise SigningKeyError(f"MAVLink signing key file {path!r} is empty; put a passphrase or 64 hex digits in it")
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        logger.warning("signing key file %s is readable by others; chmod 600 it", path)
    if re.fullmatch(rb"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text.decode("ascii"))
    return hashlib.sha256(text).digest()


@dataclasses.dataclass(frozen=True)
class SigningConfig:
    """MAVLink 2 signing on a link.

    Attributes:
        key: the 32-byte secret.
        require: drop (and count) every unsigned message. When False, outgoing messages are still
            signed and unsigned incoming ones are accepted and counted; wrongly signed messages are
            always dropped.
        allow_radio_status: accept unsigned RADIO_STATUS, which SiK telemetry radios inject
            and cannot sign (the MAVLink signing guide's recommended exception).
    """

    key: bytes
    require: bool = True
    allow_radio_status: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.key, (bytes, bytearray)) or len(self.key) != 32:
            raise SigningKeyError("a MAVLink 2 signing key is exactly 32 bytes")

    @classmethod
    def from_file(cls, path: str, require: bool = True) -> SigningConfig:
        """Build from a key file (see :func:`load_signing_key`)."""
        return cls(key=load_signing_key(path), require=require)


@dataclasses.dataclass
class LinkStats:
    """Counters over the link's life, across reconnects."""

    messages: int = 0
    bad_data: int = 0
    link_losses: int = 0
    reconnects: int = 0
    reopen_failures: int = 0
    unsigned_rejected: int = 0
    unsigned_accepted: int = 0
    bad_signature: int = 0


class Waiter:
    """A pending wait for one message of some type; created by :meth:`MavlinkLink.expect`."""

    def __init__(self, msg_types: Sequence[str], predicate: Optional[Callable[[Any], bool]]) -> None:
        self.msg_types = frozenset(msg_types)
        self.predicate = predicate
        self.message: Any = None
        self._event = threading.Event()

    def offer(self, msg: Any) -> bool:
        """Take ``msg`` if it is the awaited one; called by the reader thread."""
        if self._event.is_set() or msg.get_type() not in self.msg_types:
            return False
        if self.predicate is not None and not self.predicate(msg):
            return False
        self.message = msg
        self._event.set()
        return True

    def wait(self, timeout_s: float) -> Any:
        """The awaited message, or None after ``timeout_s``."""
        self._event.wait(max(0.0, timeout_s))
        return self.message


class MavlinkLink:
    """One MAVLink 2 connection to one vehicle, read by a background thread.

    Args:
        device: pymavlink connection string (see :func:`parse_connection_string`).
        baud: serial baud rate (ignored by USB CDC ports such as a PixHawk's).
        source_system: our system id; 255 is the ground-station convention.
        source_component: our component id (MAV_COMP_ID_MISSIONPLANNER = 190 by default).
        target_system: the vehicle to talk to; None locks onto the first vehicle heartbeat.
        signing: MAVLink 2 signing, or None for an unsigned link.
        link_timeout_s: silence after which the link is declared down (MAVProxy uses 5 s).
        reconnect_interval_s: how often a down link is closed and reopened.
        stream_rate_hz: telemetry rate asked of the vehicle each time the link comes up (first heartbeat
            and every reconnect); 0 leaves the vehicle's own rates alone.
        on_link_change: called with True/False from the reader thread when the link comes up or down.
    """

    def __init__(
        self,
        device: str,
        baud: int = 115200,
        source_system: int = 255,
        source_component: int = 190,
        target_system: Optional[int] = None,
        signing: Optional[SigningConfig] = None,
        link_timeout_s: float = 5.0,
        reconnect_interval_s: float = 2.0,
        stream_rate_hz: float = 10.0,
        on_link_change: Optional[Callable[[bool], None]] = None,
    ) -> None:
        self.spec = parse_connection_string(device, baud)
        if link_timeout_s <= 0 or reconnect_interval_s <= 0 or stream_rate_hz < 0:
            raise ValueError("link_timeout_s and reconnect_interval_s must be positive, stream_rate_hz >= 0")
        self.source_system = source_system
        self.source_component = source_component
        self.signing = signing
        self.link_timeout_s = link_timeout_s
        self.reconnect_interval_s = reconnect_interval_s
        self.stream_rate_hz = stream_rate_hz
        self.on_link_change = on_link_change
        self.stats = LinkStats()
        self.target_system: int = target_system or 0
        self.target_component: int = 0
        self._conn: Any = None
        self._opened_at = 0.0
        self._send_lock = threading.RLock()
        self._state_lock = threading.Lock()
        self._telemetry = tm.Telemetry()
        self._waiters: List[Waiter] = []
        self._link_up = False
        self._ever_up = False
        self._last_vehicle_msg = 0.0
        self._last_gcs_heartbeat = 0.0
        self._badsig_seen = 0
        self._heartbeat_event = threading.Event()
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None

    # ------------------------------------------------------------------ connection
    def open(self) -> None:
        """Open the connection and start the reader thread, without waiting for the vehicle.

        Raises:
            LinkError: the endpoint cannot be opened (port in use, no such serial device, TCP refused).
        """
        if self._thread is not None:
            return
        self._conn = self._open_connection()
        self._heartbeat_event.clear()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"mavlink-{self.spec.device}", daemon=True)
        self._thread.start()

    def connect(self, timeout_s: float = 10.0) -> tm.VehicleState:
        """Open the link and wait up to ``timeout_s`` for the vehicle's heartbeat.

        Returns:
            The vehicle state from its first heartbeat.

        Raises:
            LinkError: the endpoint cannot be opened.
            HeartbeatTimeoutError: nothing heard in time; with signing required, the message also says how
                many unsigned or wrongly signed messages were dropped (the usual cause).
        """
        self.open()
        if not self._heartbeat_event.wait(timeout_s):
            hint = ""
            if self.stats.unsigned_rejected or self.stats.bad_signature:
                hint = (
                    f"; {self.stats.unsigned_rejected} unsigned and {self.stats.bad_signature} wrongly signed "
                    "messages were dropped: is the vehicle set up with the same signing key?"
                )
            self.close()
            raise HeartbeatTimeoutError(f"no vehicle heartbeat on {self.spec.device} within {timeout_s:g} s{hint}")
        state = self.telemetry().state
        if state is None:  # cannot happen: the heartbeat that released the wait set it
            raise LinkError("heartbeat received but no vehicle state recorded")
        return state

    def close(self) -> None:
        """Stop the reader thread and close the connection. Safe to call twice."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None
        with self._send_lock:
            self._close_connection()
        self._set_link_up(False, count=False)

    def __enter__(self) -> MavlinkLink:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @property
    def link_up(self) -> bool:
        """True while the vehicle has been heard within ``link_timeout_s``."""
        return self._link_up

    def telemetry(self) -> tm.Telemetry:
        """The latest telemetry snapshot (immutable)."""
        with self._state_lock:
            return self._telemetry

    def mode_mapping(self) -> Dict[str, int]:
        """Flight-mode name to custom-mode number for the connected vehicle type."""
        state = self.telemetry().state
        if state is None:
            raise LinkError("flight modes are unknown until the vehicle's heartbeat has been received")
        if state.autopilot == mavlink.MAV_AUTOPILOT_PX4:
            return dict(mavutil.px4_map)
        mapping = mavutil.mode_mapping_byname(state.mav_type)
        if mapping is None:
            raise LinkError(f"no ArduPilot mode table for MAV_TYPE {state.mav_type}")
        return dict(mapping)

    # ------------------------------------------------------------------ sending
    def send(self, build: Callable[[Any], None]) -> None:
        """Run ``build(mav)`` under the send lock, e.g. ``link.send(lambda m: m.ping_send(...))``.

        Raises:
            LinkError: the link is between connections (down and not reopened yet).
        """
        with self._send_lock:
            if self._conn is None:
                raise LinkError(f"link {self.spec.device} is down (reconnecting); command not sent")
            try:
                build(self._conn.mav)
            except OSError as exc:
                raise LinkError(f"sending on {self.spec.device} failed: {exc}") from exc

    def command_long(self, command: int, params: Sequence[float], confirmation: int = 0) -> None:
        """Send COMMAND_LONG ``command`` with up to seven parameters (missing ones are 0)."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        if len(p) != 7:
            raise ValueError(f"COMMAND_LONG takes at most 7 parameters, got {len(params)}")
        self.send(
            lambda mav: mav.command_long_send(self.target_system, self.target_component, command, confirmation, *p)
        )

    def command_int(self, command: int, frame: int, params: Sequence[float], x: int, y: int, z: float) -> None:
        """Send COMMAND_INT (params 1-4, x/y as 1e7 degrees, z in metres in ``frame``)."""
        p = [float(v) for v in params] + [0.0] * (4 - len(params))
        self.send(
            lambda mav: mav.command_int_send(
                self.target_system, self.target_component, frame, command, 0, 0, *p[:4], int(x), int(y), float(z)
            )
        )

    def request_streams(self, rate_hz: Optional[float] = None) -> None:
        """Ask the vehicle to stream :data:`STREAMED_MESSAGES` at ``rate_hz`` (fire and forget).

        Uses MAV_CMD_SET_MESSAGE_INTERVAL (param1 = message id, param2 = period in µs) and, for older
        ArduPilot firmware, the legacy REQUEST_DATA_STREAM. Acknowledgements are not awaited: a
        vehicle that already streams may refuse, and telemetry arriving is the real check.
        """
        rate = self.stream_rate_hz if rate_hz is None else rate_hz
        if rate <= 0:
            raise ValueError(f"stream rate must be positive, got {rate}")
        interval_us = int(1e6 / rate)
        for name in STREAMED_MESSAGES:
            msg_id = getattr(mavlink, "MAVLINK_MSG_ID_" + name)
            # param1 message id, param2 interval µs, param7 0 = to the requester
            self.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, [msg_id, interval_us])
        self.send(
            lambda mav: mav.request_data_stream_send(
                self.target_system, self.target_component, mavlink.MAV_DATA_STREAM_ALL, max(1, int(round(rate))), 1
            )
        )

    # ------------------------------------------------------------------ receiving
    def expect(self, msg_types: Any, predicate: Optional[Callable[[Any], bool]] = None) -> Waiter:
        """Register interest in the next message of ``msg_types`` (a name or list) that passes ``predicate``.

        Register *before* sending the request, then call :meth:`Waiter.wait`: a reply that arrives
        between send and wait is not lost. Always pair with :meth:`forget` (``try/finally``).
        """
        types = [msg_types] if isinstance(msg_types, str) else list(msg_types)
        waiter = Waiter(types, predicate)
        with self._state_lock:
            self._waiters.append(waiter)
        return waiter

    def forget(self, waiter: Waiter) -> None:
        """Drop a waiter registered by :meth:`expect`."""
        with self._state_lock:
            if waiter in self._waiters:
                self._waiters.remove(waiter)

    def wait_message(
        self, msg_types: Any, predicate: Optional[Callable[[Any], bool]] = None, timeout_s: float = 3.0
    ) -> Any:
        """The next matching message within ``timeout_s``, or None."""
        waiter = self.expect(msg_types, predicate)
        try:
            return waiter.wait(timeout_s)
        finally:
            self.forget(waiter)

    # ------------------------------------------------------------------ internals
    def _open_connection(self) -> Any:
        spec = self.spec
        if spec.kind == "serial" and not os.path.exists(spec.device) and not spec.device.startswith("COM"):
            raise LinkError(f"serial device {spec.device} does not exist: is the flight controller plugged in?")
        if spec.kind in ("udpout", "tcp", "udpbcast") and spec.host is not None:
            try:
                socket.getaddrinfo(spec.host, spec.port)
            except socket.gaierror as exc:
                raise LinkError(f"cannot resolve host {spec.host!r} in {spec.device!r}: {exc}") from exc
        try:
            # retries=0: one TCP attempt; reconnecting is this class's job, not a blocking loop's.
            conn = mavutil.mavlink_connection(
                spec.device,
                baud=spec.baud,
                source_system=self.source_system,
                source_component=self.source_component,
                retries=0,
            )
        except (OSError, ValueError) as exc:
            raise LinkError(f"cannot open MAVLink endpoint {spec.device!r}: {exc}") from exc
        except Exception as exc:  # pyserial's SerialException is not an OSError
            raise LinkError(f"cannot open MAVLink endpoint {spec.device!r}: {exc}") from exc
        if self.signing is not None:
            conn.setup_signing(
                bytes(self.signing.key), sign_outgoing=True, allow_unsigned_callback=self._allow_unsigned
            )
        self._badsig_seen = 0
        self._opened_at = time.monotonic()
        return conn

    def _close_connection(self) -> None:
        if self._conn is not None:
            try:
                self._conn.close()
            except Exception as exc:  # closing a dead handle may fail; nothing to recover
                logger.debug("closing %s: %s", self.spec.device, exc)
            self._conn = None

    def _allow_unsigned(self, mav: Any, msg_id: int) -> bool:
        """pymavlink's callback for a message without a valid signature: accept or drop, and count."""
        assert self.signing is not None
        badsig = mav.signing.badsig_count
        if badsig != self._badsig_seen:  # pymavlink calls this for wrong signatures too
            self._badsig_seen = badsig
            self.stats.bad_signature += 1
            return False
        if not self.signing.require or (
            self.signing.allow_radio_status and msg_id == mavlink.MAVLINK_MSG_ID_RADIO_STATUS
        ):
            self.stats.unsigned_accepted += 1
            return True
        self.stats.unsigned_rejected += 1
        return False

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._step()
            except Exception as exc:  # the reader must survive anything one message or socket does
                logger.warning("MAVLink reader on %s: %s", self.spec.device, exc)
                with self._send_lock:
                    self._close_connection()
                self._opened_at = time.monotonic()  # reopen after reconnect_interval_s
                self._stop.wait(0.05)

    def _step(self) -> None:
        conn = self._conn
        if conn is None:  # between connections: a reopen failed or the socket broke
            now = time.monotonic()
            self._check_liveness(now)
            if now - self._opened_at >= self.reconnect_interval_s:
                self._reopen(now)
            else:
                self._stop.wait(0.05)
            return
        msg = conn.recv_match(blocking=True, timeout=0.05)  # socket errors: caught in _run, reopened
        if msg is not None:
            try:
                self._handle(msg, time.monotonic())
            except Exception as exc:  # one odd message is not a reason to drop the connection
                logger.warning("ignoring %s from the vehicle: %s", msg.get_type(), exc)
        now = time.monotonic()
        if now - self._last_gcs_heartbeat >= 1.0:
            self._last_gcs_heartbeat = now
            try:
                self.send(
                    lambda mav: mav.heartbeat_send(
                        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE
                    )
                )
            except LinkError as exc:
                logger.debug("GCS heartbeat not sent: %s", exc)
        if self._check_liveness(now):
            self._reopen(now)
        elif not self._link_up and self._ever_up and now - max(self._opened_at, self._last_vehicle_msg) > max(
            self.reconnect_interval_s, self.link_timeout_s
        ):
            self._reopen(now)  # still silent since the last reopen: try a fresh handle again

    def _reopen(self, now: float) -> None:
        with self._send_lock:
            self._close_connection()
            try:
                self._conn = self._open_connection()
                logger.info("reopened %s; waiting for the vehicle", self.spec.device)
            except LinkError as exc:
                self.stats.reopen_failures += 1
                self._opened_at = now  # retry after reconnect_interval_s
                logger.debug("reopen failed: %s", exc)

    def _check_liveness(self, now: float) -> bool:
        """Declare the link down after ``link_timeout_s`` of silence; True when it just went down."""
        if self._link_up and now - self._last_vehicle_msg > self.link_timeout_s:
            logger.warning(
                "no message from the vehicle for %.1f s on %s: link down", self.link_timeout_s, self.spec.device)
            self._set_link_up(False)
            return True
        return False

    def _set_link_up(self, up: bool, count: bool = True) -> None:
        if up == self._link_up:
            return
        self._link_up = up
        if count:
            if up and self._ever_up:
                self.stats.reconnects += 1
            elif not up:
                self.stats.link_losses += 1
        if up:
            self._ever_up = True
        if self.on_link_change is not None and count:
            try:
                self.on_link_change(up)
            except Exception as exc:
                logger.warning("link-change callback failed: %s", exc)

    def _is_vehicle_heartbeat(self, msg: Any) -> bool:
        return msg.type != mavlink.MAV_TYPE_GCS and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID

    def _handle(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            self.stats.bad_data += 1
            return
        src = msg.get_srcSystem()
        if mtype == "HEARTBEAT" and self.target_system == 0 and self._is_vehicle_heartbeat(msg):
            self.target_system = src  # lock onto the first vehicle, as mavutil does
        if self.target_system == 0 or src != self.target_system:
            return  # another ground station, a camera of another vehicle, ...
        self.stats.messages += 1
        self._last_vehicle_msg = now
        if mtype == "HEARTBEAT":
            if not self._is_vehicle_heartbeat(msg):
                return
            self._on_vehicle_heartbeat(msg)
        else:
            self._update_telemetry(mtype, msg)
        with self._state_lock:
            waiters = list(self._waiters)
        for waiter in waiters:
            try:
                waiter.offer(msg)
            except Exception as exc:  # a faulty predicate only fails its own wait
                logger.warning("waiter for %s failed on %s: %s", sorted(waiter.msg_types), mtype, exc)
                self.forget(waiter)

    def _on_vehicle_heartbeat(self, msg: Any) -> None:
        """The vehicle's state from its heartbeat; on link-up, its stream rates requested again."""
        self.target_component = msg.get_srcComponent()
        self._update(state=self._state_from_heartbeat(msg))
        came_up = not self._link_up
        self._set_link_up(True)
        if came_up:
            logger.info("vehicle %d heard on %s: link up", self.target_system, self.spec.device)
            if self.stream_rate_hz > 0:
                try:  # on every link-up: a vehicle that rebooted has forgotten the rates
                    self.request_streams()
                except LinkError as exc:
                    logger.warning("stream request failed: %s", exc)
        self._heartbeat_event.set()

    def _update_telemetry(self, mtype: str, msg: Any) -> None:
        """The telemetry snapshot updated from one of the vehicle's messages (others are ignored here)."""
        if mtype == "GLOBAL_POSITION_INT":
            self._update(position=tm.global_position_from_msg(msg))
        elif mtype == "ATTITUDE":
            self._update(attitude=tm.attitude_from_msg(msg))
        elif mtype == "LOCAL_POSITION_NED":
            self._update(local=tm.local_position_from_msg(msg))
        elif mtype == "DISTANCE_SENSOR" and msg.orientation == mavlink.MAV_SENSOR_ROTATION_PITCH_270:
            self._update(rangefinder_m=msg.current_distance * 1e-2, rangefinder_stamp=time.time())
        elif mtype == "RANGEFINDER":
            self._update(rangefinder_m=float(msg.distance), rangefinder_stamp=time.time())

    def _state_from_heartbeat(self, msg: Any) -> tm.VehicleState:
        return tm.VehicleState(
            mode=mavutil.mode_string_v10(msg),
            armed=bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
            mav_type=int(msg.type),
            autopilot=int(msg.autopilot),
            system_status=int(msg.system_status),
            stamp=time.time(),
        )

    def _update(self, **changes: Any) -> None:
        with self._state_lock:
            self._telemetry = dataclasses.replace(self._telemetry, **changes)
