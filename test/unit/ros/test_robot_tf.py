"""nimblenav.ros.robot_tf: which prefix a robot's listener keeps."""
from __future__ import annotations

import pytest

from nimblenav.ros.robot_tf import robot_prefix


@pytest.mark.parametrize(("frame", "prefix"), [
    ("turtle_3/base_footprint", "turtle_3/"),
    ("/turtle_3/base_footprint", "turtle_3/"),
    ("fleet/turtle_3/base_footprint", "fleet/turtle_3/"),
    ("base_footprint", ""),  # a robot without a prefix: the full listener
])
def test_robot_prefix(frame: str, prefix: str) -> None:
    assert robot_prefix(frame) == prefix
