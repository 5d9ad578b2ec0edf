"""Fixtures for the UAV tests: a fake vehicle and a link on 127.0.0.1, on a free port each time."""
from __future__ import annotations

import time
from typing import Callable, Iterator, Tuple

import pytest

from nimblenav.uav.fake_vehicle import FakeVehicle, free_port
from nimblenav.uav.link import MavlinkLink

#: Short timings keep every wait in these tests to a second or two (also used by the test files).
LINK_TIMEOUT_S = 0.6
HEARTBEAT_HZ = 5.0


def _eventually(condition: Callable[[], bool], timeout_s: float = 5.0, poll_s: float = 0.02) -> bool:
    """Poll ``condition`` until true or ``timeout_s``; returns its last value (bounded wait)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(poll_s)
    return bool(condition())


@pytest.fixture
def eventually() -> Callable[..., bool]:
    """``eventually(condition, timeout_s=5.0)``: bounded polling for asynchronous effects."""
    return _eventually


@pytest.fixture
def port() -> int:
    return free_port()


@pytest.fixture
def vehicle(port: int) -> Iterator[FakeVehicle]:
    # Fast climbs and flights keep each take-off to a fraction of a second.
    fake = FakeVehicle(
        f"udpout:127.0.0.1:{port}",
        heartbeat_hz=HEARTBEAT_HZ,
        climb_rate_mps=50.0,
        descent_rate_mps=50.0,
        speed_mps=50.0,
    ).start()
    yield fake
    fake.stop()


@pytest.fixture
def link(port: int, vehicle: FakeVehicle) -> Iterator[MavlinkLink]:
    gcs = MavlinkLink(f"udpin:127.0.0.1:{port}", link_timeout_s=LINK_TIMEOUT_S, reconnect_interval_s=0.3)
    gcs.connect(timeout_s=5.0)
    yield gcs
    gcs.close()


@pytest.fixture
def flying(link: MavlinkLink, vehicle: FakeVehicle) -> Tuple[MavlinkLink, FakeVehicle]:
    """A link whose vehicle hovers at 20 m above home in GUIDED."""
    from nimblenav.uav import commands

    commands.set_mode(link, "GUIDED")
    commands.arm(link)
    commands.takeoff(link, 20.0)
    commands.wait_altitude(link, 20.0, tolerance_m=0.05, timeout_s=10.0)
    return link, vehicle
