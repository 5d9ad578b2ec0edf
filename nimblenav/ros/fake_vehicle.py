"""fake_vehicle: NimbleNav's fake ArduCopter (:mod:`nimblenav.uav.fake_vehicle`) as a launchable node.

For flying the paper's loop without a drone: ``uav_bridge`` talks MAVLink to it exactly as to a
PixHawk (take-off, camera trigger and feedback, telemetry), and ``sim_camera`` renders what its
camera sees from the pose it reports.

ROS Parameters (private):
    ~device (str, "udpout:127.0.0.1:14550"): the vehicle's end of the link (the bridge listens
        with ``udpin:127.0.0.1:14550``).
    ~yaw (float, 0.0): heading, rad clockwise from north (MAVLink's NED yaw); 0 = nose north,
        so the camera's image has north up.
    ~climb_rate (float, 10.0), ~speed (float, 20.0): m/s.
    ~heartbeat_hz (float, 1.0).
"""
from __future__ import annotations

from dataclasses import dataclass

import rospy

from nimblenav.uav.fake_vehicle import FakeVehicle
from nimblenav.validators import as_float


@dataclass(frozen=True)
class FakeVehicleNodeConfig:
    """The node's parameters, read once."""

    device: str = "udpout:127.0.0.1:14550"
    yaw: float = 0.0
    climb_rate: float = 10.0
    speed: float = 20.0
    heartbeat_hz: float = 1.0


def load_config() -> FakeVehicleNodeConfig:
    """The private parameters, checked (ValueError naming the one that is wrong)."""
    d = FakeVehicleNodeConfig()
    p = rospy.get_param
    positive = {"minimum": 0.0, "exclusive_minimum": True}
    return FakeVehicleNodeConfig(
        device=str(p("~device", d.device)), yaw=as_float(p("~yaw", d.yaw), "~yaw"),
        climb_rate=as_float(p("~climb_rate", d.climb_rate), "~climb_rate", **positive),
        speed=as_float(p("~speed", d.speed), "~speed", **positive),
        heartbeat_hz=as_float(p("~heartbeat_hz", d.heartbeat_hz), "~heartbeat_hz", **positive))


def main() -> None:
    """Entry point of ``scripts/fake_vehicle``."""
    rospy.init_node("fake_vehicle")
    try:
        cfg = load_config()
    except ValueError as exc:
        rospy.logfatal("fake_vehicle: %s", exc)
        raise SystemExit(1) from exc
    vehicle = FakeVehicle(cfg.device, yaw_rad=cfg.yaw, climb_rate_mps=cfg.climb_rate, descent_rate_mps=cfg.climb_rate,
                          speed_mps=cfg.speed, heartbeat_hz=cfg.heartbeat_hz).start()
    rospy.loginfo("fake_vehicle: a fake ArduCopter on %s (not a real drone)", cfg.device)
    rospy.spin()
    vehicle.stop()
