"""Vehicle telemetry as plain dataclasses, decoded from MAVLink messages.

Everything here is ROS-free and pymavlink-free: converters take any object with the MAVLink field
names (a pymavlink message, or a ``SimpleNamespace`` in a test), so the units are checked in one
place. MAVLink's own conventions are kept in the dataclasses (NED local frame, FRD body, angles in
radians); :func:`enu_pose` converts to the ROS conventions (REP 103: ENU local frame, FLU body).
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Optional, Tuple

import numpy as np
from scipy.spatial.transform import Rotation

#: NED (MAVLink local frame) to ENU (ROS local frame): swap x/y, flip z.
_R_ENU_NED = Rotation.from_matrix(np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]))
#: FLU (ROS base_link) to FRD (MAVLink body): flip y and z.
_R_FRD_FLU = Rotation.from_matrix(np.diag([1.0, -1.0, -1.0]))


@dataclasses.dataclass(frozen=True)
class GlobalPosition:
    """Fused global position (GLOBAL_POSITION_INT), in SI units.

    Attributes:
        lat_deg, lon_deg: WGS-84 degrees.
        alt_msl_m: altitude above mean sea level, metres.
        relative_alt_m: altitude above the home position, metres.
        velocity_ned_mps: ground speed (north, east, down), m/s.
        heading_deg: 0..360, or None when the vehicle does not know it.
        stamp: host time (``time.time()``) at which the message arrived.
    """

    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    relative_alt_m: float
    velocity_ned_mps: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    heading_deg: Optional[float] = None
    stamp: float = 0.0


@dataclasses.dataclass(frozen=True)
class Attitude:
    """Body attitude (ATTITUDE): roll, pitch, yaw of FRD against NED, radians; rates in rad/s."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_radps: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    stamp: float = 0.0


@dataclasses.dataclass(frozen=True)
class LocalPosition:
    """Local position (LOCAL_POSITION_NED): metres from the EKF origin, north-east-down."""

    north_m: float
    east_m: float
    down_m: float
    velocity_ned_mps: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    stamp: float = 0.0


@dataclasses.dataclass(frozen=True)
class VehicleState:
    """What the heartbeat says: flight mode name, armed flag, MAV_TYPE, autopilot, system status."""

    mode: str
    armed: bool
    mav_type: int
    autopilot: int
    system_status: int
    stamp: float = 0.0


@dataclasses.dataclass(frozen=True)
class Telemetry:
    """One consistent snapshot of the vehicle: the latest of every kind, any of them possibly None.

    ``rangefinder_m`` is the downward distance sensor reading, when the vehicle has one.
    """

    position: Optional[GlobalPosition] = None
    attitude: Optional[Attitude] = None
    local: Optional[LocalPosition] = None
    state: Optional[VehicleState] = None
    rangefinder_m: Optional[float] = None
    rangefinder_stamp: float = 0.0

    def altitude_agl_m(self, rangefinder_max_age_s: float = 1.0, now: Optional[float] = None) -> Optional[float]:
        """Altitude above ground: a fresh rangefinder reading if any, else altitude above home.

        Altitude above home equals height above ground only over flat ground at home's elevation;
        a rangefinder measures it directly, hence the preference.
        """
        now = time.time() if now is None else now
        if self.rangefinder_m is not None and now - self.rangefinder_stamp <= rangefinder_max_age_s:
            return self.rangefinder_m
        return None if self.position is None else self.position.relative_alt_m


def global_position_from_msg(msg: Any, stamp: Optional[float] = None) -> GlobalPosition:
    """Decode GLOBAL_POSITION_INT (lat/lon 1e7 deg, alt mm, velocities cm/s, hdg cdeg, 65535 = unknown)."""
    return GlobalPosition(
        lat_deg=msg.lat * 1e-7,
        lon_deg=msg.lon * 1e-7,
        alt_msl_m=msg.alt * 1e-3,
        relative_alt_m=msg.relative_alt * 1e-3,
        velocity_ned_mps=(msg.vx * 1e-2, msg.vy * 1e-2, msg.vz * 1e-2),
        heading_deg=None if msg.hdg == 65535 else msg.hdg * 1e-2,
        stamp=time.time() if stamp is None else stamp,
    )


def attitude_from_msg(msg: Any, stamp: Optional[float] = None) -> Attitude:
    """Decode ATTITUDE (already radians and rad/s)."""
    return Attitude(
        roll_rad=float(msg.roll),
        pitch_rad=float(msg.pitch),
        yaw_rad=float(msg.yaw),
        rates_radps=(float(msg.rollspeed), float(msg.pitchspeed), float(msg.yawspeed)),
        stamp=time.time() if stamp is None else stamp,
    )


def local_position_from_msg(msg: Any, stamp: Optional[float] = None) -> LocalPosition:
    """Decode LOCAL_POSITION_NED (metres and m/s, NED)."""
    return LocalPosition(
        north_m=float(msg.x),
        east_m=float(msg.y),
        down_m=float(msg.z),
        velocity_ned_mps=(float(msg.vx), float(msg.vy), float(msg.vz)),
        stamp=time.time() if stamp is None else stamp,
    )


def enu_pose(
    local: Optional[LocalPosition], attitude: Optional[Attitude]
) -> Tuple[Tuple[float, float, float], Tuple[float, float, float, float]]:
    """The vehicle pose in ROS conventions: position ENU (m) and orientation quaternion (x, y, z, w).

    The orientation is base_link (FLU) in the local ENU frame, as mavros publishes it:
    ``R_enu_flu = R_enu_ned * R_ned_frd * R_frd_flu``. A missing part is the origin / identity.
    """
    xyz = (0.0, 0.0, 0.0) if local is None else (local.east_m, local.north_m, -local.down_m)
    if attitude is None:
        return xyz, (0.0, 0.0, 0.0, 1.0)
    # MAVLink's Euler angles are the aerospace Z-Y-X (yaw, pitch, roll) intrinsic sequence.
    r_ned_frd = Rotation.from_euler("ZYX", [attitude.yaw_rad, attitude.pitch_rad, attitude.roll_rad])
    q = (_R_ENU_NED * r_ned_frd * _R_FRD_FLU).as_quat()
    return xyz, (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


def ned_offset_m(lat0_deg: float, lon0_deg: float, lat_deg: float, lon_deg: float) -> Tuple[float, float]:
    """(north, east) metres from (lat0, lon0) to (lat, lon), flat-earth (good to a few km)."""
    radius = 6378137.0
    north = math.radians(lat_deg - lat0_deg) * radius
    east = math.radians(lon_deg - lon0_deg) * radius * math.cos(math.radians(lat0_deg))
    return north, east


def offset_lat_lon(lat0_deg: float, lon0_deg: float, north_m: float, east_m: float) -> Tuple[float, float]:
    """The inverse of :func:`ned_offset_m`: the point ``north_m``/``east_m`` from (lat0, lon0)."""
    radius = 6378137.0
    lat = lat0_deg + math.degrees(north_m / radius)
    lon = lon0_deg + math.degrees(east_m / (radius * math.cos(math.radians(lat0_deg))))
    return lat, lon
