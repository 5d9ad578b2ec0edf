"""Robots localised from the picture: detection, image -> map poses and matching on generated scenes."""
from __future__ import annotations

import math
from typing import List, Optional, Sequence, Tuple

import numpy as np
import pytest

from nimblenav.fleet.robot import Robot, robot_rgb
from nimblenav.mapping.generator import GeneratorConfig, generate_map
from nimblenav.mapping.robot_markers import (
    MarkerMatchError,
    detect_robot_markers,
    hue_distance,
    hue_of_bgr,
    image_pose_to_map,
    localise_robots,
    map_scaling,
    marker_poses,
    match_markers,
    robot_hues,
)
from nimblenav.mapping.scale import ScaledMap
from nimblenav.scenes.arena import ArenaScene, RobotMarkerSpec, make_arena_scene

#: Stated bounds on generated 1280x768 scenes (~4.9 mm/px): position within 1 cm (2 px), heading
#: within 3 degrees where the nose shows it (the axis alone otherwise).
POSITION_TOL_M = 0.01
HEADING_TOL = math.radians(3.0)


def angle_error(a: float, b: float) -> float:
    return abs(math.atan2(math.sin(a - b), math.cos(a - b)))


def scene_and_scaling(seed: int, specs: Sequence[RobotMarkerSpec], config: Optional[GeneratorConfig] = None,
                      **kwargs) -> Tuple[ArenaScene, ScaledMap]:
    scene = make_arena_scene(seed=seed, robots=list(specs), **kwargs)
    scaled, _ = map_scaling(scene.image, config or GeneratorConfig(scale=f"mpp:{scene.metres_per_pixel}"))
    return scene, scaled


def truth(scene: ArenaScene, scaled: ScaledMap) -> List[Tuple[float, float, float]]:
    return [image_pose_to_map(scaled, r.u, r.v, r.heading) for r in scene.robots]


def fleet(poses: Sequence[Tuple[float, float, float]], offset: Tuple[float, float] = (0.0, 0.0)) -> List[Robot]:
    return [Robot.at(f"turtle_{i}", x + offset[0], y + offset[1], yaw) for i, (x, y, yaw) in enumerate(poses)]


# ---------------------------------------------------------------------------------------------
# The scene's markers
# ---------------------------------------------------------------------------------------------


def test_default_scene_reports_its_single_marker() -> None:
    scene = make_arena_scene(640, 384, seed=1)
    assert len(scene.robots) == 1
    x, y, w, h = scene.marker_box
    assert (scene.robots[0].u, scene.robots[0].v) == (x + w / 2, y + h / 2)
    assert make_arena_scene(640, 384, seed=1, marker=False).robots == []


def test_scene_paints_robots_at_given_poses_and_in_free_cells() -> None:
    specs = [RobotMarkerSpec(pose=(400.0, 300.0, 0.5), colour=(230, 60, 50), nose=True), RobotMarkerSpec()]
    scene = make_arena_scene(seed=2, robots=specs)
    assert len(scene.robots) == 2 and scene.robots[0].heading == 0.5 and scene.robots[0].nose
    assert scene.marker_mask[300, 400] and not scene.free[scene.marker_mask].any()
    assert len(make_arena_scene(640, 384, seed=2, robots=3).robots) == 3
    with pytest.raises(ValueError, match="more free maze cells"):
        make_arena_scene(640, 384, seed=2, maze_cells=2, obstacles=2, robots=3)
    with pytest.raises(ValueError, match="pose must be finite"):
        make_arena_scene(640, 384, robots=[RobotMarkerSpec(pose=(1.0, float("nan"), 0.0))])


# ---------------------------------------------------------------------------------------------
# Image -> map
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("config", [GeneratorConfig(), GeneratorConfig(yaw=0.4, origin="lower-left"),
                                    GeneratorConfig(work_px_per_cell=3.0)])
def test_map_scaling_is_the_generators_transform(config: GeneratorConfig) -> None:
    scene = make_arena_scene(seed=0)
    made = generate_map(scene.image, config, segmenter=lambda image: np.ones(image.shape[:2], bool))
    scaled, estimate = map_scaling(scene.image, config)
    assert estimate == made.scale
    np.testing.assert_allclose(scaled.image_to_canvas, made.scaled.image_to_canvas, atol=1e-12)
    assert scaled.origin == made.scaled.origin and scaled.grid.shape == made.scaled.grid.shape


def test_image_pose_to_map_turns_headings_with_the_map() -> None:
    scene = make_arena_scene(640, 384, seed=0)
    flat, _ = map_scaling(scene.image, GeneratorConfig())
    turned, _ = map_scaling(scene.image, GeneratorConfig(yaw=0.4))
    assert image_pose_to_map(flat, 100.0, 100.0, 0.3)[2] == pytest.approx(0.3)
    assert image_pose_to_map(turned, 100.0, 100.0, 0.3)[2] == pytest.approx(0.7)


# ---------------------------------------------------------------------------------------------
# Detection
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("count, seed", [(2, 0), (3, 1), (4, 2), (4, 3)])
def test_detects_every_marker_within_the_bounds(count: int, seed: int) -> None:
    specs = [RobotMarkerSpec(colour=robot_rgb(i) if i % 2 == 0 else None, nose=i != 1) for i in range(count)]
    scene, scaled = scene_and_scaling(seed, specs)
    markers = marker_poses(detect_robot_markers(scene.image), scaled)
    assert len(markers) == count
    for painted, (x, y, yaw) in zip(scene.robots, truth(scene, scaled)):
        m = min(markers, key=lambda m: math.hypot(m.x - x, m.y - y))
        assert math.hypot(m.x - x, m.y - y) < POSITION_TOL_M
        # The axis is the heading up to 180 degrees; the nose resolves it.
        assert min(angle_error(m.axis_yaw, yaw), angle_error(m.axis_yaw, yaw + math.pi)) < HEADING_TOL
        if painted.nose:
            assert m.yaw is not None and angle_error(m.yaw, yaw) < HEADING_TOL
        else:
            assert m.yaw is None
        if painted.colour is None:
            assert m.detection.hue_deg is None
        else:
            assert hue_distance(m.detection.hue_deg, hue_of_bgr(painted.colour[::-1])) < 10


def test_no_markers_in_a_scene_without_robots() -> None:
    assert detect_robot_markers(make_arena_scene(seed=4, marker=False).image) == []
    with pytest.raises(ValueError, match="BGR uint8"):
        detect_robot_markers(np.zeros((10, 10), np.uint8))


def test_auto_scale_with_axis_aligned_robots() -> None:
    # detect_robot_roi (the generator's auto scale) still finds one of several robots.
    # Free cells' centres from a first draw (walls and obstacles are drawn before the markers).
    cells = make_arena_scene(seed=5, robots=2).robots
    specs = [RobotMarkerSpec(pose=(cells[0].u, cells[0].v, 0.0), nose=True),
             RobotMarkerSpec(pose=(cells[1].u, cells[1].v, math.pi / 2))]
    scene, scaled = scene_and_scaling(5, specs, GeneratorConfig(scale="auto"))
    assert scaled.m_per_px == pytest.approx(make_arena_scene(seed=5).metres_per_pixel, rel=0.05)
    poses = truth(scene, scaled)
    result = localise_robots(scene.image, fleet(poses, (0.1, -0.1)), scaled)
    for got, (x, y, _) in zip(result.robots, poses):
        assert math.hypot(got.x - x, got.y - y) < POSITION_TOL_M


# ---------------------------------------------------------------------------------------------
# Matching
# ---------------------------------------------------------------------------------------------


def test_nearest_rule_names_each_robot_and_notes_unknown_headings() -> None:
    specs = [RobotMarkerSpec(nose=True), RobotMarkerSpec(nose=True), RobotMarkerSpec()]
    scene, scaled = scene_and_scaling(6, specs)
    poses = truth(scene, scaled)
    # Rough poses 0.25 m off, yaws 0.3 rad off; listed in another order than the markers.
    rough = [Robot.at(f"r{i}", x + 0.2, y - 0.15, yaw + 0.3) for i, (x, y, yaw) in enumerate(poses)][::-1]
    result = localise_robots(scene.image, rough, scaled, "nearest")
    assert [r.name for r in result.robots] == ["r2", "r1", "r0"]
    for got, (x, y, yaw) in zip(result.robots, poses[::-1]):
        assert math.hypot(got.x - x, got.y - y) < POSITION_TOL_M
        assert angle_error(got.yaw, yaw) < HEADING_TOL  # the plain one: axis turned to the rough yaw
    assert [r.heading_known for r in result.robots] == [False, True, True]
    assert len(result.notes) == 1 and "r2" in result.notes[0] and "no heading cue" in result.notes[0]


def test_colour_rule_ignores_rough_poses() -> None:
    specs = [RobotMarkerSpec(colour=robot_rgb(i), nose=True) for i in range(4)][::-1]
    scene, scaled = scene_and_scaling(7, specs)
    poses = truth(scene, scaled)
    robots = [Robot.at(f"turtle_{i}", 0.0, 0.0) for i in range(4)]
    result = localise_robots(scene.image, robots, scaled, "colour")
    for got, (x, y, yaw) in zip(result.robots, poses[::-1]):  # painted in reverse robot order
        assert math.hypot(got.x - x, got.y - y) < POSITION_TOL_M and angle_error(got.yaw, yaw) < HEADING_TOL
        assert got.hue_error_deg is not None and got.hue_error_deg < 10


def test_marker_count_mismatch_is_named() -> None:
    scene, scaled = scene_and_scaling(8, [RobotMarkerSpec(), RobotMarkerSpec()])
    poses = truth(scene, scaled)
    with pytest.raises(MarkerMatchError, match=r"2 robot marker\(s\) in the picture for 3 robot\(s\) "
                                               r"\(turtle_0, turtle_1, turtle_2\)"):
        localise_robots(scene.image, fleet(poses + [(0.0, 0.0, 0.0)]), scaled)
    with pytest.raises(MarkerMatchError, match="looks like a Burger marker"):
        localise_robots(scene.image, fleet(poses[:1]), scaled)


def test_robot_far_from_every_marker_is_named() -> None:
    scene, scaled = scene_and_scaling(9, [RobotMarkerSpec(), RobotMarkerSpec()])
    poses = truth(scene, scaled)
    robots = fleet(poses)
    robots[1] = Robot.at("turtle_1", poses[1][0] + 1.0, poses[1][1])
    with pytest.raises(MarkerMatchError, match=r"robot turtle_1 has no marker within 0.5 m"):
        localise_robots(scene.image, robots, scaled, max_distance=0.5)
    assert len(localise_robots(scene.image, robots, scaled, max_distance=1.5).robots) == 2


def test_colour_rule_errors() -> None:
    plain, scaled = scene_and_scaling(10, [RobotMarkerSpec(colour=robot_rgb(0)), RobotMarkerSpec()])
    with pytest.raises(MarkerMatchError, match="carries no colour"):
        localise_robots(plain.image, fleet(truth(plain, scaled)), scaled, "colour")
    # A green plate where the fleet is red and blue: no robot's colour.
    wrong, scaled = scene_and_scaling(10, [RobotMarkerSpec(colour=robot_rgb(0)), RobotMarkerSpec(colour=robot_rgb(2))])
    with pytest.raises(MarkerMatchError, match="matches no robot colour within 15 deg"):
        localise_robots(wrong.image, fleet(truth(wrong, scaled)), scaled, "colour")
    # Red and orange are 37 degrees apart: a 20 degree tolerance cannot tell them.
    with pytest.raises(MarkerMatchError, match="turtle_0 and turtle_3 have colours too alike"):
        robot_hues(fleet([(0, 0, 0)] * 4), 0.3, 20.0)
    with pytest.raises(MarkerMatchError, match="grey"):
        robot_hues(fleet([(0, 0, 0)] * 8), 0.3, 15.0)


def test_bad_rule_is_refused() -> None:
    with pytest.raises(ValueError, match="nearest, colour"):
        match_markers([], [Robot.at("a", 0, 0)], "closest")
