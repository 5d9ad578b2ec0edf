"""MavlinkLink against the fake vehicle on 127.0.0.1: connect, streams, liveness, signing, errors."""
from __future__ import annotations

import contextlib
import hashlib
import os
import socket

import pytest

from nimblenav.uav import commands
from nimblenav.uav._mav import mavlink
from nimblenav.uav.fake_vehicle import FakeVehicle, free_port
from nimblenav.uav.link import (
    ConnectionStringError,
    HeartbeatTimeoutError,
    LinkError,
    MavlinkLink,
    SigningConfig,
    SigningKeyError,
    load_signing_key,
    parse_connection_string,
)

DoesNotRaise = contextlib.ExitStack
LINK_TIMEOUT_S = 0.6
HEARTBEAT_HZ = 5.0
KEY = bytes(range(32))


# ---------------------------------------------------------------------------- connection strings
@pytest.mark.parametrize(
    ("device", "kind", "host", "port", "baud"),
    [
        ("udpin:0.0.0.0:14550", "udpin", "0.0.0.0", 14550, 115200),
        ("udpout:127.0.0.1:14551", "udpout", "127.0.0.1", 14551, 115200),
        ("udp:localhost:14550", "udp", "localhost", 14550, 115200),
        ("tcp:127.0.0.1:5760", "tcp", "127.0.0.1", 5760, 115200),
        ("tcpin:0.0.0.0:5760", "tcpin", "0.0.0.0", 5760, 115200),
        ("/dev/ttyACM0", "serial", None, None, 115200),
        ("/dev/ttyUSB0,57600", "serial", None, None, 57600),
    ],
)
def test_connection_strings_accepted(device, kind, host, port, baud):
    spec = parse_connection_string(device)
    assert (spec.kind, spec.host, spec.port, spec.baud) == (kind, host, port, baud)


@pytest.mark.parametrize(
    ("device", "words"),
    [
        ("", "empty"),
        ("udpinn:127.0.0.1:14550", "unknown MAVLink connection kind 'udpinn'"),
        ("udpin:127.0.0.1", "needs HOST:PORT"),
        ("udpout:127.0.0.1:0", "out of range"),
        ("tcp:127.0.0.1:99999", "out of range"),
        ("tcp:127.0.0.1:port", "needs HOST:PORT"),
        ("flight.tlog", "log file"),
        ("ttyUSB0", "serial device path"),
        ("/dev/ttyUSB0,fast", "baud"),
    ],
)
def test_bad_connection_strings_fail_clearly(device, words):
    with pytest.raises(ConnectionStringError, match=words):
        parse_connection_string(device)
    with pytest.raises(ConnectionStringError):
        MavlinkLink(device)  # the constructor validates before anything is opened


def test_missing_serial_device_fails_clearly():
    with pytest.raises(LinkError, match="does not exist"):
        MavlinkLink("/dev/ttyNIMBLENAV_NONE").connect(timeout_s=0.5)


def test_refused_tcp_port_fails_clearly():
    port = free_port(socket.SOCK_STREAM)
    with pytest.raises(LinkError, match=f"cannot open MAVLink endpoint 'tcp:127.0.0.1:{port}'"):
        MavlinkLink(f"tcp:127.0.0.1:{port}").connect(timeout_s=0.5)


def test_no_vehicle_times_out_naming_device():
    port = free_port()
    link = MavlinkLink(f"udpin:127.0.0.1:{port}")
    with pytest.raises(HeartbeatTimeoutError, match=f"no vehicle heartbeat on udpin:127.0.0.1:{port} within 0.3 s"):
        link.connect(timeout_s=0.3)
    assert not link.link_up


def test_port_in_use_fails_clearly():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen(1)
        port = sock.getsockname()[1]
        with pytest.raises(LinkError, match="cannot open"):
            MavlinkLink(f"tcpin:127.0.0.1:{port}").connect(timeout_s=0.3)


# ---------------------------------------------------------------------------- connect and telemetry
def test_connect_reads_heartbeat(link, vehicle):
    state = link.telemetry().state
    assert link.link_up
    assert link.target_system == 1 and link.target_component == 1
    assert state.mode == "STABILIZE" and not state.armed
    assert state.mav_type == mavlink.MAV_TYPE_QUADROTOR
    assert link.mode_mapping()["GUIDED"] == 4


def test_streams_are_requested_and_telemetry_arrives(link, vehicle, eventually):
    # The fake vehicle streams nothing until asked (SRx_ = 0): telemetry proves the request worked.
    assert eventually(lambda: vehicle.intervals.get(mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT) == pytest.approx(0.1))
    assert eventually(lambda: None not in (link.telemetry().position, link.telemetry().attitude))
    assert eventually(lambda: link.telemetry().local is not None)
    snap = link.telemetry()
    assert snap.position.lat_deg == pytest.approx(vehicle.config.home[0], abs=1e-7)
    assert snap.position.alt_msl_m == pytest.approx(vehicle.config.home[2], abs=1e-3)
    assert snap.attitude.yaw_rad == pytest.approx(vehicle.config.yaw_rad, abs=1e-6)
    assert mavlink.MAV_CMD_SET_MESSAGE_INTERVAL in vehicle.received_commands


def test_tcp_link(port, eventually):
    tcp_port = free_port(socket.SOCK_STREAM)
    vehicle = FakeVehicle(f"tcpin:127.0.0.1:{tcp_port}", heartbeat_hz=HEARTBEAT_HZ)
    with vehicle, MavlinkLink(f"tcp:127.0.0.1:{tcp_port}", link_timeout_s=LINK_TIMEOUT_S) as link:
        assert link.connect(timeout_s=5.0).mode == "STABILIZE"
        assert eventually(lambda: link.telemetry().position is not None)


# ---------------------------------------------------------------------------- link loss
def test_silent_vehicle_is_detected_and_reconnected(link, vehicle, eventually):
    changes = []
    link.on_link_change = changes.append
    vehicle.silence()
    assert eventually(lambda: not link.link_up, timeout_s=LINK_TIMEOUT_S * 5)
    assert link.stats.link_losses == 1
    with pytest.raises(commands.CommandTimeoutError, match="link down"):
        commands.set_mode(link, "GUIDED", timeout_s=0.2)
    vehicle.resume()
    assert eventually(lambda: link.link_up, timeout_s=5.0)
    assert link.stats.reconnects == 1
    assert changes == [False, True]
    commands.set_mode(link, "GUIDED")  # commands work again on the reopened connection
    assert eventually(lambda: link.telemetry().state.mode == "GUIDED")


def test_restarted_tcp_vehicle_is_reconnected(eventually):
    tcp_port = free_port(socket.SOCK_STREAM)
    first = FakeVehicle(f"tcpin:127.0.0.1:{tcp_port}", heartbeat_hz=HEARTBEAT_HZ).start()
    link = MavlinkLink(f"tcp:127.0.0.1:{tcp_port}", link_timeout_s=LINK_TIMEOUT_S, reconnect_interval_s=0.2)
    try:
        link.connect(timeout_s=5.0)
        first.stop()  # the vehicle's TCP server goes away: reopening fails until it is back
        assert eventually(lambda: not link.link_up, timeout_s=LINK_TIMEOUT_S * 5)
        assert eventually(lambda: link.stats.reopen_failures > 0, timeout_s=3.0)
        with FakeVehicle(f"tcpin:127.0.0.1:{tcp_port}", heartbeat_hz=HEARTBEAT_HZ):
            assert eventually(lambda: link.link_up, timeout_s=5.0)
            assert link.stats.reconnects == 1
    finally:
        link.close()
        first.stop()


# ---------------------------------------------------------------------------- signing
def _signed_link(port: int, key: bytes, require: bool = True) -> MavlinkLink:
    return MavlinkLink(f"udpin:127.0.0.1:{port}", signing=SigningConfig(key, require=require), link_timeout_s=1.0)


def test_signed_vehicle_connects(port):
    vehicle = FakeVehicle(f"udpout:127.0.0.1:{port}", signing_key=KEY, heartbeat_hz=HEARTBEAT_HZ)
    with vehicle, _signed_link(port, KEY) as link:
        link.connect(timeout_s=5.0)
        commands.set_mode(link, "GUIDED")  # the vehicle, too, requires signed commands
        assert vehicle.mode == "GUIDED"
        assert link.stats.unsigned_rejected == 0 and link.stats.bad_signature == 0
        assert vehicle.unsigned_rejected == 0


def test_unsigned_vehicle_rejected_and_counted(port):
    with FakeVehicle(f"udpout:127.0.0.1:{port}", heartbeat_hz=HEARTBEAT_HZ):
        link = _signed_link(port, KEY)
        with pytest.raises(HeartbeatTimeoutError, match="unsigned .* dropped"):
            link.connect(timeout_s=1.0)
        assert link.stats.unsigned_rejected >= 3  # about five heartbeats in a second
        assert link.stats.messages == 0 and link.telemetry().state is None


def test_wrongly_signed_vehicle_rejected_and_counted(port):
    with FakeVehicle(f"udpout:127.0.0.1:{port}", signing_key=bytes(32), heartbeat_hz=HEARTBEAT_HZ):
        link = _signed_link(port, KEY)
        with pytest.raises(HeartbeatTimeoutError):
            link.connect(timeout_s=1.0)
        assert link.stats.bad_signature >= 3
        assert link.stats.unsigned_rejected == 0


def test_unsigned_accepted_and_counted_when_not_required(port):
    vehicle = FakeVehicle(f"udpout:127.0.0.1:{port}", heartbeat_hz=HEARTBEAT_HZ)
    with vehicle, _signed_link(port, KEY, require=False) as link:
        link.connect(timeout_s=5.0)
        assert link.stats.unsigned_accepted >= 1


@pytest.mark.parametrize(
    ("content", "expected", "exception"),
    [
        (KEY.hex(), KEY, DoesNotRaise()),
        ("  " + KEY.hex().upper() + "\n", KEY, DoesNotRaise()),
        # MAVProxy / QGroundControl: key = sha256(passphrase)
        ("secret passphrase\n", hashlib.sha256(b"secret passphrase").digest(), DoesNotRaise()),
        ("\n \n", None, pytest.raises(SigningKeyError, match="empty")),
    ],
)
def test_signing_key_file(tmp_path, content, expected, exception):
    path = tmp_path / "key"
    path.write_text(content)
    os.chmod(path, 0o600)
    with exception:
        assert load_signing_key(str(path)) == expected


def test_missing_key_file_fails_clearly(tmp_path):
    with pytest.raises(SigningKeyError, match="cannot read MAVLink signing key file"):
        SigningConfig.from_file(str(tmp_path / "nope"))


def test_signing_key_must_be_32_bytes():
    with pytest.raises(SigningKeyError, match="32 bytes"):
        SigningConfig(b"short")


def test_other_ground_station_is_not_taken_for_the_vehicle(port, eventually):
    """A GCS heartbeat (MAV_TYPE_GCS) on the same port must not lock the link onto that system."""
    from nimblenav.uav._mav import mavutil

    other_gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=254)
    link = MavlinkLink(f"udpin:127.0.0.1:{port}")
    try:
        link.open()
        for _ in range(5):
            other_gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        with FakeVehicle(f"udpout:127.0.0.1:{port}", heartbeat_hz=HEARTBEAT_HZ, system_id=7):
            assert link.connect(timeout_s=5.0).mav_type == mavlink.MAV_TYPE_QUADROTOR
            assert link.target_system == 7
    finally:
        link.close()
        other_gcs.close()


def test_stream_rate_zero_leaves_vehicle_rates_alone(port):
    vehicle = FakeVehicle(f"udpout:127.0.0.1:{port}", heartbeat_hz=HEARTBEAT_HZ, stream_by_default=True)
    with vehicle, MavlinkLink(f"udpin:127.0.0.1:{port}", stream_rate_hz=0) as link:
        link.connect(timeout_s=5.0)
        assert link.wait_message("GLOBAL_POSITION_INT", timeout_s=2.0) is not None  # the vehicle's own rate
        assert mavlink.MAV_CMD_SET_MESSAGE_INTERVAL not in vehicle.received_commands


def test_faulty_waiter_does_not_break_the_link(link, eventually):
    def broken(_msg):
        raise RuntimeError("bug in a predicate")

    assert link.wait_message("HEARTBEAT", broken, timeout_s=0.5) is None
    assert link.wait_message("HEARTBEAT", timeout_s=2.0) is not None
    assert link.link_up and link.stats.link_losses == 0


def test_udpout_link_speaks_first(port, eventually):
    """With ``udpout:`` the ground station sends first (its heartbeat); a udpin vehicle answers it."""
    vehicle = FakeVehicle(f"udpin:127.0.0.1:{port}", heartbeat_hz=HEARTBEAT_HZ)
    with vehicle, MavlinkLink(f"udpout:127.0.0.1:{port}") as link:
        assert link.connect(timeout_s=5.0).mode == "STABILIZE"
        commands.set_mode(link, "GUIDED")
        assert vehicle.mode == "GUIDED"
