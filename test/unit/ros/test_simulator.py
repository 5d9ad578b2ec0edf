"""The simulator reads its parameters once into a frozen SimulatorConfig (no master: get_param patched)."""
from __future__ import annotations

import dataclasses
import re
from typing import Any, Dict

import pytest
import rospy

from nimblenav.ros import simulator as sim


@pytest.fixture
def params(monkeypatch: pytest.MonkeyPatch) -> Dict[str, Any]:
    """The parameter server as a dict: keys as the node names them (``~step_rate``, ``/use_sim_time``)."""
    server: Dict[str, Any] = {}
    _missing = object()

    def get_param(name: str, default: Any = _missing) -> Any:
        if name in server:
            return server[name]
        if default is _missing:
            raise KeyError(name)
        return default

    monkeypatch.setattr(rospy, "get_param", get_param)
    return server


def test_defaults(params: Dict[str, Any]) -> None:
    config = sim.load_config()
    assert config == sim.SimulatorConfig()
    assert [r.name for r in config.robots] == ["turtle_0"]
    assert (config.step_rate, config.odom_rate, config.scan_rate, config.ground_truth_rate) == (30.0, 30.0, 5.0, None)
    assert config.frame_templates["base"] == "{name}/base_footprint"
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.step_rate = 10.0  # type: ignore[misc]


def test_values_are_read_and_converted(params: Dict[str, Any]) -> None:
    params.update({"~robots": [{"name": "turtle_1", "x": 1, "y": 2}], "~step_rate": "10", "~seed": 7,
                   "~ground_truth_rate": 10, "~odom_error": [0.01, 0.0, 0.0, 0.02], "~scan_topic": "lidar",
                   "/use_sim_time": "true", "~real_time_factor": 0, "~unknown_is_occupied": 0})
    config = sim.load_config()
    assert [(r.name, r.x, r.y) for r in config.robots] == [("turtle_1", 1.0, 2.0)]
    assert (config.step_rate, config.ground_truth_rate, config.seed) == (10.0, 10.0, 7)
    assert config.odom_error == (0.01, 0.02)
    assert (config.use_sim_time, config.real_time_factor, config.unknown_is_occupied) == (True, 0.0, False)
    assert config.scan_topic == "lidar"


def test_real_time_factor_only_under_sim_time(params: Dict[str, Any]) -> None:
    params["~real_time_factor"] = 4.0
    assert sim.load_config().real_time_factor == 1.0


@pytest.mark.parametrize("key, value, message", [
    ("~step_rate", 0, "~step_rate must be > 0, got 0"),
    ("~scan_rate", "fast", "~scan_rate must be a number, got 'fast'"),
    ("~ground_truth_rate", -1, "~ground_truth_rate must be > 0"),
    ("~occupied_threshold", 65.5, "~occupied_threshold must be an integer, got 65.5"),
    ("~publish_static_frames", "maybe", "~publish_static_frames must be true or false"),
    ("/use_sim_time", "maybe", "/use_sim_time must be true or false"),
    ("~seed", "x", "~seed must be an integer"),
    ("~odom_error", [0.5], "~odom_error must be"),
    ("~robots", [], "~robots"),
])
def test_bad_values_are_named(params: Dict[str, Any], key: str, value: Any, message: str) -> None:
    params[key] = value
    with pytest.raises(ValueError, match=re.escape(message)):
        sim.load_config()
