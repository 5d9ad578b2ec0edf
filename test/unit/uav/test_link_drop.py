"""Issue 19, the UAV link dropped during a capture: the capture is taken again once it is back, or refused.

Against the fake vehicle on 127.0.0.1 (conftest: link timeout 0.6 s, reopen every 0.3 s): the
radio falls silent right after the trigger's ACK (the camera report is lost), the vehicle's end of
the link dies and another process takes over while it flies, or it never comes back. The capture
must never hang, never return a half-made result, and say why it failed.
"""
from __future__ import annotations

import threading
import time
from typing import Dict, List, Tuple

import numpy as np
import pytest

from nimblenav.faults import report_fault
from nimblenav.uav import capture as cap
from nimblenav.uav._mav import mavlink
from nimblenav.uav.fake_vehicle import FakeVehicle

LINK_TIMEOUT_S = 0.6  # conftest's link fixture
HEARTBEAT_HZ = 5.0  # conftest's vehicle fixture
CAMERA = cap.CameraModel(500.0, 640, 480)
DIGICAM = mavlink.MAV_CMD_DO_DIGICAM_CONTROL
OUTAGE_S = 1.5  # longer than the link timeout: the link is declared down and reopened


def frame() -> np.ndarray:
    return np.full((480, 640, 3), 128, np.uint8)


class LinkWatch:
    """Records (time, link_up) at every change of the link's state, through its on_link_change hook."""

    def __init__(self, link) -> None:
        self.changes: List[Tuple[float, bool]] = [(time.monotonic(), link.link_up)]
        link.on_link_change = lambda up: self.changes.append((time.monotonic(), up))


def capturer(link, link_wait_s: float = 5.0) -> cap.Capturer:
    return cap.Capturer(link, frame, CAMERA, ack_timeout_s=0.5, feedback_timeout_s=0.5, link_wait_s=link_wait_s)


def resume_later(vehicle: FakeVehicle, after_s: float) -> Dict[str, float]:
    """Resume ``vehicle`` ``after_s`` after it fell silent (bounded: 10 s); the times of both, once known."""
    times: Dict[str, float] = {}

    def run() -> None:
        deadline = time.monotonic() + 10.0
        while not vehicle._silent.is_set() and time.monotonic() < deadline:
            time.sleep(0.002)
        times["silent"] = time.monotonic()
        time.sleep(after_s)
        times["resumed"] = time.monotonic()
        vehicle.resume()

    threading.Thread(target=run, daemon=True).start()
    return times


def test_report_lost_mid_exchange_then_link_back_capture_retried(flying):
    link, vehicle = flying
    vehicle.silence_after_ack.add(DIGICAM)  # the ACK arrives, the CAMERA_FEEDBACK does not
    watch = LinkWatch(link)
    times = resume_later(vehicle, OUTAGE_S)
    started = time.monotonic()
    shot = capturer(link).capture()
    took = time.monotonic() - started
    changes = watch.changes
    assert shot.attempts == 2
    assert shot.altitude_source == "camera_feedback" and shot.altitude_m == pytest.approx(20.0, abs=0.05)
    assert shot.gsd_m_per_px == pytest.approx(20.0 / 500.0, rel=3e-3)
    assert [up for _, up in changes] == [True, False, True]
    assert (link.stats.link_losses, link.stats.reconnects) == (1, 1)
    assert vehicle.received_commands.count(DIGICAM) == 2
    assert took < OUTAGE_S + 3.0
    (_, _), (down_at, _), (up_at, _) = changes
    assert times["silent"] < down_at < times["resumed"] < up_at
    report_fault(f"fault uav_link_drop: link lost {times['resumed'] - times['silent']:.1f} s right after the "
                 f"trigger's ACK (declared down after {down_at - times['silent']:.1f} s), reconnected "
                 f"{up_at - times['resumed']:.2f} s after the vehicle spoke again, capture retried (ok, attempt 2, "
                 f"gsd {shot.gsd_m_per_px:.4f} m/px, {took:.1f} s in all)")


def test_vehicle_end_restarted_while_flying_capture_retried(flying, port):
    """The vehicle's end of the link (its process, a radio) dies and another takes over, in the air."""
    link, vehicle = flying
    vehicle.stop()  # no more heartbeats; the trigger goes nowhere
    successor = FakeVehicle(f"udpout:127.0.0.1:{port}", heartbeat_hz=HEARTBEAT_HZ)
    successor.mode, successor.armed, successor.ned = "GUIDED", True, list(vehicle.ned)
    result: List[object] = []

    def shoot() -> None:
        try:
            result.append(capturer(link).capture())
        except Exception as exc:  # recorded for the assertions below
            result.append(exc)

    thread = threading.Thread(target=shoot, daemon=True)
    thread.start()
    time.sleep(OUTAGE_S)
    successor.start()
    try:
        thread.join(10.0)
        assert not thread.is_alive(), "the capture hung"
        shot = result[0]
        assert isinstance(shot, cap.Capture), shot
        assert shot.attempts == 2 and shot.altitude_m == pytest.approx(20.0, abs=0.05)
        assert successor.received_commands.count(DIGICAM) == 1
        assert link.stats.link_losses == 1 and link.stats.reconnects == 1
    finally:
        successor.stop()


def test_link_not_back_in_time_capture_refused(flying):
    link, vehicle = flying
    vehicle.silence()
    started = time.monotonic()
    with pytest.raises(cap.CaptureLinkLostError, match=r"^UAV link lost during capture; the vehicle was not back "
                                               r"within 1.5 s, nothing captured \(first attempt: no COMMAND_ACK"):
        capturer(link, link_wait_s=1.5).capture()
    took = time.monotonic() - started
    # ACK wait + one link timeout to tell silence from a failing vehicle + the wait for the link
    assert took < 0.5 + LINK_TIMEOUT_S + 1.5 + 0.5
    assert not link.link_up and link.stats.link_losses == 1
    vehicle.resume()


def test_no_wait_refuses_at_once(flying):
    link, vehicle = flying
    vehicle.silence_after_ack.add(DIGICAM)
    with pytest.raises(cap.CaptureLinkLostError, match=r"^UAV link lost during capture; not retried .*CAMERA_FEEDBACK"):
        capturer(link, link_wait_s=0.0).capture()
    vehicle.resume()


def test_vehicle_that_fails_on_a_live_link_is_not_retried(flying):
    """A camera that never reports, on a link that stays up, fails as before: no wait, no retry."""
    link, vehicle = flying
    vehicle._camera_feedback = lambda: None
    started = time.monotonic()
    with pytest.raises(cap.CaptureError, match="^camera triggered but no CAMERA_FEEDBACK"):
        capturer(link).capture()
    assert time.monotonic() - started < 0.5 + 0.5 + 2.0 / HEARTBEAT_HZ + 0.3
    assert vehicle.received_commands.count(DIGICAM) == 1
    assert link.stats.link_losses == 0


def test_link_wait_must_not_be_negative(link):
    with pytest.raises(ValueError, match="link_wait_s"):
        capturer(link, link_wait_s=-1.0)
