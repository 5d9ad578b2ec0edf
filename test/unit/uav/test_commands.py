"""Flight commands against the fake vehicle: each acknowledged, refusals and silence reported."""
from __future__ import annotations

import pytest

from nimblenav.uav import commands
from nimblenav.uav import telemetry as tm
from nimblenav.uav._mav import mavlink


def test_guided_arm_takeoff_acknowledged(link, vehicle, eventually):
    commands.set_mode(link, "GUIDED")
    commands.arm(link)
    commands.takeoff(link, 12.0)
    assert vehicle.mode == "GUIDED" and vehicle.armed
    assert vehicle.received_commands[-3:] == [
        mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_NAV_TAKEOFF]
    snap = commands.wait_altitude(link, 12.0, tolerance_m=0.1, timeout_s=10.0)
    assert snap.position.relative_alt_m == pytest.approx(12.0, abs=0.1)
    assert eventually(lambda: link.telemetry().state.armed and link.telemetry().state.mode == "GUIDED")


def test_takeoff_before_arming_is_rejected_clearly(link, vehicle):
    commands.set_mode(link, "GUIDED")
    words = "MAV_CMD_NAV_TAKEOFF rejected by the vehicle: MAV_RESULT_FAILED"
    with pytest.raises(commands.CommandRejectedError, match=words):
        commands.takeoff(link, 10.0)
    assert vehicle.relative_alt_m == 0.0


def test_forced_denial_is_reported(link, vehicle):
    vehicle.forced_results[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] = mavlink.MAV_RESULT_DENIED
    with pytest.raises(commands.CommandRejectedError) as info:
        commands.arm(link)
    assert info.value.result == mavlink.MAV_RESULT_DENIED
    assert not vehicle.armed


def test_unknown_mode_lists_known_ones(link):
    with pytest.raises(ValueError, match="unknown flight mode 'HOVER'.*GUIDED"):
        commands.set_mode(link, "HOVER")


def test_silent_vehicle_times_out_after_retry(link, vehicle):
    vehicle.silence()
    with pytest.raises(commands.CommandTimeoutError, match="no COMMAND_ACK for MAV_CMD_DO_SET_MODE .* after 2 tries"):
        commands.set_mode(link, "GUIDED", timeout_s=0.2)


def test_in_progress_extends_wait_until_final(link, vehicle):
    """MAV_RESULT_IN_PROGRESS is not the answer: the final ACK that follows is."""
    first_ack = link.expect("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_NAV_LAND)
    vehicle.forced_results[mavlink.MAV_CMD_NAV_LAND] = mavlink.MAV_RESULT_IN_PROGRESS
    original = vehicle._ack

    def ack_then_finish(msg, command, result):
        original(msg, command, result)
        if result == mavlink.MAV_RESULT_IN_PROGRESS:
            original(msg, command, mavlink.MAV_RESULT_DENIED)

    vehicle._ack = ack_then_finish
    with pytest.raises(commands.CommandRejectedError, match="MAV_RESULT_DENIED"):
        commands.land(link)
    assert first_ack.wait(1.0).result == mavlink.MAV_RESULT_IN_PROGRESS  # it came first, and was not the answer
    link.forget(first_ack)


def test_goto_and_land(flying, eventually):
    link, vehicle = flying
    lat0, lon0, _ = vehicle.config.home
    lat, lon = tm.offset_lat_lon(lat0, lon0, 30.0, -10.0)
    commands.goto(link, lat, lon, 25.0)
    commands.wait_position(link, lat, lon, tolerance_m=0.5, timeout_s=10.0, relative_alt_m=25.0)
    assert vehicle.ned == pytest.approx([30.0, -10.0, -25.0], abs=0.5)
    commands.land(link)
    assert eventually(lambda: not link.telemetry().state.armed, timeout_s=10.0)
    assert link.telemetry().state.mode == "LAND"
    assert eventually(lambda: abs(link.telemetry().position.relative_alt_m) < 0.05)


def test_goto_on_the_ground_is_rejected(link):
    commands.set_mode(link, "GUIDED")
    with pytest.raises(commands.CommandRejectedError, match="MAV_CMD_DO_REPOSITION"):
        commands.goto(link, 47.4, 8.55, 20.0)


@pytest.mark.parametrize("altitude", [0.0, -5.0, float("nan")])
def test_bad_takeoff_altitude(link, altitude):
    with pytest.raises(ValueError, match="take-off altitude"):
        commands.takeoff(link, altitude)


def test_bad_goto_target(link):
    with pytest.raises(ValueError, match="latitude/longitude"):
        commands.goto(link, 123.0, 8.0, 20.0)
