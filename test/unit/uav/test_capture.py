"""Capture against the fake vehicle: trigger acknowledged, feedback read, altitude and GSD right."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from nimblenav.uav import capture as cap
from nimblenav.uav import commands
from nimblenav.uav._mav import mavlink
from nimblenav.uav.fake_vehicle import FakeVehicle
from nimblenav.uav.link import MavlinkLink

# Pi Camera v2 datasheet figures (python-libs.md §5): 3.04 mm lens, 3.68 mm sensor, 3280 x 2464 px.
PI_CAM_V2 = cap.CameraModel.from_sensor(3.04, 3.68, 3280, 2464)


def frame(width: int = 640, height: int = 480) -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.integers(0, 255, (height, width, 3), dtype=np.uint8)


def test_gsd_worked_example():
    """At 20 m the Pi Camera v2 resolves 7.38 mm/px; the footprint is 24.2 m x 18.2 m."""
    f_px = cap.focal_px_from_sensor(3.04, 3.68, 3280)
    assert f_px == pytest.approx(2709.57, abs=0.01)
    assert cap.ground_sample_distance(20.0, f_px) == pytest.approx(0.00738, abs=1e-5)
    assert PI_CAM_V2.focal_px_for_width(820) == pytest.approx(f_px / 4)


@pytest.mark.parametrize(("altitude", "focal"), [(0.0, 100.0), (10.0, 0.0), (-1.0, 100.0)])
def test_gsd_rejects_bad_input(altitude, focal):
    with pytest.raises(ValueError):
        cap.ground_sample_distance(altitude, focal)


def test_camera_model_validation():
    with pytest.raises(ValueError, match="focal_px > 0"):
        cap.CameraModel(0.0, 640, 480)
    k = cap.CameraModel(500.0, 640, 480).camera_matrix(320, 240)
    assert k[0, 0] == 250.0 and k[0, 2] == pytest.approx(159.5)


@pytest.mark.parametrize("trigger", ["digicam", "image_start_capture"])
def test_capture_has_altitude_and_gsd(flying, trigger):
    link, vehicle = flying
    image = frame()
    capturer = cap.Capturer(link, lambda: image, PI_CAM_V2, trigger=trigger)
    shot = capturer.capture()
    expected_cmd = {
        "digicam": mavlink.MAV_CMD_DO_DIGICAM_CONTROL,
        "image_start_capture": mavlink.MAV_CMD_IMAGE_START_CAPTURE,
    }
    assert vehicle.received_commands[-1] == expected_cmd[trigger]
    assert shot.image is image
    assert shot.altitude_source == "camera_feedback"
    assert shot.altitude_m == pytest.approx(20.0, abs=0.05)
    assert shot.feedback.alt_rel_m == pytest.approx(20.0, abs=0.05)
    assert shot.feedback.lat_deg == pytest.approx(vehicle.config.home[0], abs=1e-6)
    # 640 px wide frame from the 3280 px sensor: f = 2709.57 * 640 / 3280 = 528.7 px.
    assert shot.focal_px == pytest.approx(528.70, abs=0.01)
    assert shot.gsd_m_per_px == pytest.approx(20.0 / 528.70, rel=3e-3)
    assert shot.footprint_m == pytest.approx((640 * shot.gsd_m_per_px, 480 * shot.gsd_m_per_px))
    assert shot.telemetry.position.relative_alt_m == pytest.approx(20.0, abs=0.05)
    assert vehicle.captures == 1
    assert capturer.capture().feedback.image_index != shot.feedback.image_index


def test_rangefinder_beats_altitude_above_home(port):
    """Over a 5 m rise the rangefinder sees 15 m while the altitude above home is 20 m."""
    vehicle = FakeVehicle(f"udpout:127.0.0.1:{port}", heartbeat_hz=5.0, rangefinder=True, terrain_height_m=5.0,
                          climb_rate_mps=50.0)
    with vehicle, MavlinkLink(f"udpin:127.0.0.1:{port}") as link:
        link.connect(timeout_s=5.0)
        commands.set_mode(link, "GUIDED")
        commands.arm(link)
        commands.takeoff(link, 20.0)
        commands.wait_altitude(link, 20.0, tolerance_m=0.05, timeout_s=10.0)
        shot = cap.Capturer(link, frame, PI_CAM_V2).capture()
    assert shot.altitude_source == "rangefinder"
    assert shot.altitude_m == pytest.approx(15.0, abs=0.1)
    assert shot.gsd_m_per_px == pytest.approx(15.0 / shot.focal_px, rel=1e-2)


def test_capture_on_the_ground_fails_clearly(link, eventually):
    assert eventually(lambda: link.telemetry().position is not None)
    with pytest.raises(cap.CaptureError, match="GSD is undefined on the ground"):
        cap.Capturer(link, frame, PI_CAM_V2).capture()


def test_missing_feedback(flying):
    link, vehicle = flying
    vehicle._camera_feedback = lambda: None  # a camera that fires but never reports
    strict = cap.Capturer(link, frame, PI_CAM_V2, feedback_timeout_s=0.3)
    with pytest.raises(cap.CaptureError, match="no CAMERA_FEEDBACK within 0.3 s"):
        strict.capture()
    lenient = cap.Capturer(link, frame, PI_CAM_V2, feedback_timeout_s=0.3, require_feedback=False)
    shot = lenient.capture()
    assert shot.feedback is None and shot.altitude_source == "relative_alt"
    assert shot.altitude_m == pytest.approx(20.0, abs=0.05)


def test_trigger_rejected(flying):
    link, vehicle = flying
    vehicle.forced_results[mavlink.MAV_CMD_DO_DIGICAM_CONTROL] = mavlink.MAV_RESULT_UNSUPPORTED
    with pytest.raises(commands.CommandRejectedError, match="MAV_RESULT_UNSUPPORTED"):
        cap.Capturer(link, frame, PI_CAM_V2).capture()


def test_capture_when_hovering(link, vehicle):
    commands.set_mode(link, "GUIDED")
    commands.arm(link)
    commands.takeoff(link, 8.0)  # climbs at 10 m/s: hovering within a second
    shot = cap.Capturer(link, frame, PI_CAM_V2).capture_when_hovering(8.0, tolerance_m=0.2, steady_s=0.3, timeout_s=10)
    assert shot.altitude_m == pytest.approx(8.0, abs=0.2)


def test_hover_timeout(link, eventually):
    assert eventually(lambda: link.telemetry().position is not None)
    with pytest.raises(cap.CaptureError, match="did not hover at 30 m"):
        cap.Capturer(link, frame, PI_CAM_V2).capture_when_hovering(30.0, timeout_s=0.3)


def test_image_file_source(tmp_path):
    path = tmp_path / "overhead.png"
    image = frame(64, 48)
    assert cv2.imwrite(str(path), image)
    source = cap.open_camera_source(str(path))
    assert np.array_equal(source(), image)
    path.write_bytes(b"not an image")
    with pytest.raises(cap.CaptureError, match="cannot decode"):
        source()


def test_video_file_source(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 5, (64, 48))
    assert writer.isOpened()
    for _ in range(3):
        writer.write(frame(64, 48))
    writer.release()
    source = cap.open_camera_source(str(path))
    assert source().shape == (48, 64, 3)


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ("/nonexistent/overhead.png", "does not exist"),
        ("/nonexistent/video0", "cannot open camera source"),
        ("", "device index"),
    ],
)
def test_bad_camera_sources(spec, words):
    with pytest.raises(cap.CaptureError, match=words):
        cap.open_camera_source(spec)


def test_bad_frame_from_callable(flying):
    link, _ = flying
    with pytest.raises(cap.CaptureError, match="dtype float64"):
        cap.Capturer(link, lambda: np.zeros((4, 4)), PI_CAM_V2).capture()


def test_unknown_trigger(link):
    with pytest.raises(ValueError, match="unknown camera trigger 'flash'"):
        cap.Capturer(link, frame, PI_CAM_V2, trigger="flash")
