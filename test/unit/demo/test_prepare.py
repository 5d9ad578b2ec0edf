"""Prepare: the picture, the map held in memory as served, reachable poses, clear errors."""
from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from nimblenav.demo.options import DemoError, parse_options
from nimblenav.demo.prepare import make_map, overhead_image, plan_robots
from nimblenav.mapping.map_files import FREE, OccupancyMap, read_map


def test_user_image_is_read_and_described(tmp_path):
    path = str(tmp_path / "mine.png")
    picture = np.full((50, 80, 3), 200, np.uint8)
    cv2.imwrite(path, picture)
    image, info = overhead_image(parse_options(["--image", path]))
    assert image.shape == (50, 80, 3) and info == {"source": "file", "path": path}


def test_an_image_without_a_robot_asks_for_another_scale(tmp_path):
    opts = parse_options(["--out", str(tmp_path)])
    blank = np.full((200, 300, 3), 230, np.uint8)
    with pytest.raises(DemoError, match="--scale mpp"):
        make_map(blank, opts, str(tmp_path))


def test_generated_scene_becomes_a_map_with_reachable_poses(built):
    occ, plans, info = built["occ"], built["plans"], built["info"]
    assert info["seed"] == 0 and info["true_free"].dtype == bool
    assert os.path.isfile(os.path.join(built["out"], "map.pgm"))
    assert occ.resolution == pytest.approx(0.05)
    # The auto scale (TurtleBot marker) is within a few percent of the scene's true scale.
    assert built["generated"].scale.m_per_px == pytest.approx(info["true_m_per_px"], rel=0.05)
    assert [p.name for p in plans] == ["turtle_0", "turtle_1"]
    for plan in plans:
        assert len(plan.goals) == 2
        for pose in (plan.start,) + plan.goals:
            row, col = occ.world_to_cell(pose.x, pose.y)
            assert occ.data[row, col] == FREE


def test_too_many_robots_for_the_map_is_a_clear_error():
    data = np.full((8, 8), 100, np.int8)
    data[1:-1, 1:-1] = FREE  # 0.3 m of floor: no cell has a Burger's clearance
    tiny = OccupancyMap(data, 0.05)
    opts = parse_options(["--robots", "3"])
    with pytest.raises(DemoError, match="fewer --robots"):
        plan_robots(tiny, opts)


def test_arena_options_shape_the_generated_scene():
    opts = parse_options(["--arena-size", "3", "--maze-cells", "4", "--seed", "5"])
    _image, info = overhead_image(opts)
    assert (info["arena_size_m"], info["maze_cells"], info["seed"]) == (3.0, 4, 5)
    with pytest.raises(SystemExit):
        parse_options(["--arena-size", "0.2"])


def test_the_map_in_memory_is_what_map_server_reads_from_the_files(built):
    prepared = built["prepared"]
    served = read_map(prepared.generated.yaml_path)
    np.testing.assert_array_equal(prepared.occ.data, served.data)
    assert prepared.occ.resolution == served.resolution
    assert prepared.occ.origin == pytest.approx(served.origin)
    assert prepared.occ.spec.image == served.spec.image  # Stage's floorplan is the file written
    assert sorted(g.goal_id for g in prepared.mission.goals) == sorted(f"{p.name}_g{i}" for p in prepared.plans
                                                                   for i in range(len(p.goals)))


def test_map_rule_options_make_the_map_and_are_recorded(built, tmp_path):
    from nimblenav.mapping.map_files import read_provenance

    # The default run (conftest's) used the refined rule; --map-rule paper changes the map itself.
    refined = built["generated"]
    assert read_provenance(refined.yaml_path)["map_rule"] == "refined"
    opts = parse_options(["--out", str(tmp_path), "--map-rule", "paper", "--sigma-rule", "paper"])
    paper = make_map(built["image"], opts, str(tmp_path))
    record = read_provenance(paper.yaml_path)
    assert (record["map_rule"], record["sigma_rule"]) == ("paper", "paper")
    assert paper.provenance == record
    assert not np.array_equal(paper.scaled.grid, refined.scaled.grid)
