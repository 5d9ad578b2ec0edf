"""set_initial_pose builds the message rviz 1.14's "2D Pose Estimate" tool publishes (no master)."""
from __future__ import annotations

import dataclasses
import math
import re

import pytest

from nimblenav.nav.geometry import quaternion_from_yaw, yaw_from_quaternion
from nimblenav.ros import set_initial_pose as sip


def test_message_matches_rviz_tool() -> None:
    msg = sip.initial_pose_msg(1.5, -2.0, math.pi / 2)
    assert msg.header.frame_id == "map"
    assert (msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z) == (1.5, -2.0, 0.0)
    o = msg.pose.pose.orientation
    assert (o.x, o.y) == (0.0, 0.0)
    assert o.z == pytest.approx(math.sqrt(0.5))
    assert o.w == pytest.approx(math.sqrt(0.5))
    cov = list(msg.pose.covariance)
    # rviz SetInitialPoseTool: std 0.5 on x and y, pi/12 on theta, nothing else.
    assert cov[0] == pytest.approx(0.25)
    assert cov[7] == pytest.approx(0.25)
    assert cov[35] == pytest.approx((math.pi / 12) ** 2)
    assert sum(1 for i, v in enumerate(cov) if v != 0.0 and i not in (0, 7, 35)) == 0


@pytest.mark.parametrize("yaw", [0.0, 0.3, -1.2, 3.0, -3.1])
def test_yaw_round_trip(yaw: float) -> None:
    q = quaternion_from_yaw(yaw)
    assert math.isclose(sum(c * c for c in q), 1.0)
    assert yaw_from_quaternion(*q) == pytest.approx(yaw)


def test_bad_input_is_named() -> None:
    with pytest.raises(ValueError, match="x must be a finite"):
        sip.initial_pose_msg(float("nan"), 0.0, 0.0)
    with pytest.raises(ValueError, match="leading slash"):
        sip.initial_pose_msg(0.0, 0.0, 0.0, frame_id="/map")


def test_topic_and_matching() -> None:
    assert sip.initialpose_topic("turtle_1") == "/turtle_1/initialpose"
    assert sip.initialpose_topic("/turtle_1/") == "/turtle_1/initialpose"
    assert sip.initialpose_topic("") == "/initialpose"
    msg = sip.initial_pose_msg(1.0, 1.0, math.pi - 0.01)
    # yaw differences wrap: pi - 0.01 is close to -pi + 0.01
    assert sip.pose_matches(msg, 1.02, 1.0, -math.pi + 0.01, xy_tol=0.05, yaw_tol=0.05)
    assert not sip.pose_matches(msg, 1.2, 1.0, math.pi, xy_tol=0.05, yaw_tol=0.05)


def test_cli_parsing() -> None:
    args = sip.parse_args(["turtle_0", "1", "2", "0.5", "--confirm"])
    assert (args.namespace, args.x, args.y, args.yaw, args.confirm) == ("turtle_0", 1.0, 2.0, 0.5, True)
    assert sip.parse_args(["turtle_0", "1", "2"]).yaw == 0.0


def test_load_config_reads_the_command_line_once() -> None:
    config = sip.load_config(["turtle_0", "1", "2", "0.5", "--confirm", "--timeout", "3"])
    assert config == sip.SetInitialPoseConfig("turtle_0", 1.0, 2.0, 0.5, confirm=True, timeout=3.0)
    assert config.topic == "/turtle_0/initialpose"
    defaults = sip.load_config(["turtle_0", "1", "2"])
    assert (defaults.yaw, defaults.frame, defaults.xy_std, defaults.yaw_std) == (0.0, "map", 0.5, math.pi / 12)
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.x = 0.0  # type: ignore[misc]


@pytest.mark.parametrize("argv, message", [
    (["turtle_0", "nan", "0"], "x must be finite, got nan"),
    (["turtle_0", "0", "0", "inf"], "yaw must be finite"),
    (["turtle_0", "0", "0", "--timeout", "-1"], "--timeout must be >= 0, got -1"),
    (["turtle_0", "0", "0", "--xy-std", "-0.5"], "--xy-std must be >= 0"),
])
def test_load_config_names_bad_values(argv: list, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        sip.load_config(argv)
