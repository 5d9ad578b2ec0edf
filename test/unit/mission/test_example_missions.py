"""The example missions in config/missions/ are valid and lie on free cells of the room test map."""
from __future__ import annotations

import glob
import os

import pytest

from nimblenav.mapping.map_files import read_map
from nimblenav.mission import grid_check, load_mission

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
MISSIONS = sorted(glob.glob(os.path.join(ROOT, "config", "missions", "*.yaml")))


def test_there_are_examples():
    assert len(MISSIONS) >= 2


@pytest.mark.parametrize("path", MISSIONS, ids=os.path.basename)
def test_example_mission_is_valid_on_room_map(path):
    room = read_map(os.path.join(ROOT, "maps", "test", "room.yaml"))
    check = grid_check(room.data, room.resolution, room.origin, refuse_occupied=True, refuse_unknown=True)
    mission = load_mission(path, ["turtle_0", "turtle_1", "turtle_2", "turtle_3"], check)
    assert mission.goals
