"""nimblenav.machine: ROS_HOME and the CPU's flags, read once for every cache and report."""
from __future__ import annotations

import os

import pytest

from nimblenav.machine import cpu_model_and_flags, ros_home


def test_ros_home_default_and_override(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    monkeypatch.delenv("ROS_HOME", raising=False)
    assert ros_home() == os.path.join(os.path.expanduser("~"), ".ros")
    monkeypatch.setenv("ROS_HOME", str(tmp_path))
    assert ros_home() == str(tmp_path)


def test_cpu_flags_read_from_cpuinfo() -> None:
    model, flags = cpu_model_and_flags()
    if not os.path.exists("/proc/cpuinfo"):
        pytest.skip("no /proc/cpuinfo on this system")
    assert model
    assert flags and all(f == f.strip() and f for f in flags)
    with open("/proc/cpuinfo") as f:
        first_flags = next(line for line in f if line.startswith("flags")).split(":", 1)[1].split()
    assert flags == frozenset(first_flags)
