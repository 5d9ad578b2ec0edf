"""Telemetry decoding and the NED/FRD -> ENU/FLU conversion."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from nimblenav.uav import telemetry as tm


def test_global_position_units():
    msg = SimpleNamespace(lat=473977420, lon=85455940, alt=508000, relative_alt=20000, vx=150, vy=-20, vz=5, hdg=9000)
    pos = tm.global_position_from_msg(msg, stamp=1.0)
    assert pos.lat_deg == pytest.approx(47.397742)
    assert pos.lon_deg == pytest.approx(8.545594)
    assert pos.alt_msl_m == pytest.approx(508.0)
    assert pos.relative_alt_m == pytest.approx(20.0)
    assert pos.velocity_ned_mps == pytest.approx((1.5, -0.2, 0.05))
    assert pos.heading_deg == pytest.approx(90.0)


def test_unknown_heading_is_none():
    msg = SimpleNamespace(lat=0, lon=0, alt=0, relative_alt=0, vx=0, vy=0, vz=0, hdg=65535)
    assert tm.global_position_from_msg(msg).heading_deg is None


@pytest.mark.parametrize(
    ("yaw_ned", "expected_enu_yaw"),
    [(0.0, math.pi / 2), (math.pi / 2, 0.0), (math.pi, -math.pi / 2), (-math.pi / 2, math.pi)],
)
def test_enu_yaw_follows_rep103(yaw_ned, expected_enu_yaw):
    """Facing north (NED yaw 0) is ENU yaw +90°; facing east is ENU yaw 0."""
    _, quat = tm.enu_pose(None, tm.Attitude(0.0, 0.0, yaw_ned))
    yaw = Rotation.from_quat(quat).as_euler("ZYX")[0]
    assert math.cos(yaw - expected_enu_yaw) == pytest.approx(1.0)


def test_enu_pose_position_and_nose_direction():
    local = tm.LocalPosition(north_m=3.0, east_m=4.0, down_m=-20.0)
    att = tm.Attitude(roll_rad=0.1, pitch_rad=0.2, yaw_rad=0.3)
    xyz, quat = tm.enu_pose(local, att)
    assert xyz == pytest.approx((4.0, 3.0, 20.0))
    # The nose (FLU +x / FRD +x) must point the same way in both conventions.
    nose_ned = Rotation.from_euler("ZYX", [0.3, 0.2, 0.1]).apply([1.0, 0.0, 0.0])
    nose_enu = Rotation.from_quat(quat).apply([1.0, 0.0, 0.0])
    assert nose_enu == pytest.approx([nose_ned[1], nose_ned[0], -nose_ned[2]])
    # ... and "up" in the body (FLU +z) is FRD -z.
    up_ned = Rotation.from_euler("ZYX", [0.3, 0.2, 0.1]).apply([0.0, 0.0, -1.0])
    assert Rotation.from_quat(quat).apply([0.0, 0.0, 1.0]) == pytest.approx([up_ned[1], up_ned[0], -up_ned[2]])


def test_offsets_round_trip():
    lat, lon = tm.offset_lat_lon(47.0, 8.0, 120.0, -35.0)
    north, east = tm.ned_offset_m(47.0, 8.0, lat, lon)
    assert (north, east) == pytest.approx((120.0, -35.0), abs=1e-6)


def test_altitude_prefers_fresh_rangefinder():
    pos = tm.GlobalPosition(0.0, 0.0, 500.0, 20.0)
    assert tm.Telemetry(position=pos).altitude_agl_m() == 20.0
    fresh = tm.Telemetry(position=pos, rangefinder_m=17.5, rangefinder_stamp=100.0)
    assert fresh.altitude_agl_m(now=100.5) == 17.5
    assert fresh.altitude_agl_m(now=110.0) == 20.0  # stale rangefinder ignored
    assert tm.Telemetry().altitude_agl_m() is None
    assert np.isfinite(fresh.altitude_agl_m(now=100.0))
