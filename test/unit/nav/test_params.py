"""Parameters: the real defaults, the real names, and the shipped YAML loaded as the launch files load it."""
from __future__ import annotations

import os

import pytest
import yaml

from nimblenav.nav.params import MoveBaseParams, footprint_radii, pad_footprint, parse_footprint

CONFIG = os.path.join(os.path.dirname(__file__), "..", "..", "..", "config")


def load(name: str) -> dict:
    with open(os.path.join(CONFIG, name)) as f:
        return yaml.safe_load(f) or {}


def launch_tree() -> dict:
    """The private tree navigation.launch builds: common params twice, then the node-level files."""
    tree = {}
    tree.update(load("move_base_params.yaml"))
    common = load("costmap_common_params.yaml")
    tree["global_costmap"] = dict(common)
    tree["local_costmap"] = dict(common)
    for name in ("global_costmap_params.yaml", "local_costmap_params.yaml"):
        for ns, values in load(name).items():
            tree[ns].update(values)
    tree.update(load("base_local_planner_params.yaml"))
    tree.update(load("navfn_params.yaml"))
    tree["global_costmap"]["robot_base_frame"] = "turtle_0/base_footprint"
    tree["global_costmap"]["scan"]["sensor_frame"] = "turtle_0/base_scan"
    return tree


def test_real_defaults_without_parameters() -> None:
    p = MoveBaseParams.from_tree({})
    assert (p.controller_frequency, p.planner_frequency, p.planner_patience, p.controller_patience) == (20.0, 0.0,
                                                                                                      5.0, 15.0)
    assert (p.oscillation_timeout, p.oscillation_distance, p.max_planning_retries) == (0.0, 0.5, -1)
    assert (p.global_frame, p.robot_base_frame) == ("map", "base_link")
    assert [r.name for r in p.recovery_behaviors] == ["conservative_reset", "rotate_recovery", "aggressive_reset",
                                                      "rotate_recovery"]
    assert p.recovery_behaviors[0].reset_distance == 3.0
    assert p.recovery_behaviors[2].reset_distance == pytest.approx(4 * 0.46)
    tp = p.planner
    assert (tp.max_vel_x, tp.min_vel_x, tp.max_vel_theta, tp.acc_lim_theta, tp.holonomic_robot) == (0.5, 0.1, 1.0,
                                                                                                   3.2, True)
    assert (tp.xy_goal_tolerance, tp.yaw_goal_tolerance, tp.sim_time, tp.sim_period) == (0.10, 0.05, 1.0, 0.05)
    assert p.navfn.allow_unknown is True
    g = p.global_costmap
    assert (g.inflation_radius, g.cost_scaling_factor, g.robot_radius, g.footprint_padding) == (0.55, 10.0, 0.46,
                                                                                               0.01)


def test_shipped_yaml_as_launched() -> None:
    p = MoveBaseParams.from_tree(launch_tree())
    assert (p.controller_frequency, p.planner_frequency, p.oscillation_timeout) == (10.0, 5.0, 10.0)
    assert p.robot_base_frame == "turtle_0/base_footprint"
    g, local = p.global_costmap, p.local_costmap
    assert g.static_layer and not local.static_layer and local.rolling_window
    assert (local.global_frame, local.width, local.height) == ("odom", 3.0, 3.0)
    assert g.inflation_radius == 1.0 and g.cost_scaling_factor == 3.0
    src = g.observation_sources[0]
    assert (src.name, src.topic, src.sensor_frame, src.data_type, src.marking, src.clearing) == (
        "scan", "scan", "turtle_0/base_scan", "LaserScan", True, True)
    assert (src.obstacle_range, src.raytrace_range) == (3.0, 3.5)  # searched upwards from the source
    assert g.footprint[2] == (0.041, 0.105)
    assert p.planner.max_vel_x == 0.22 and p.planner.max_vel_theta <= 2.84 and not p.planner.holonomic_robot
    assert p.planner.sim_period == pytest.approx(0.1)  # controller_frequency found by searchParam


def test_footprint_geometry() -> None:
    fp = pad_footprint(parse_footprint("[[-0.105, -0.105], [-0.105, 0.105], [0.041, 0.105], [0.041, -0.105]]"), 0.01)
    inscribed, circumscribed = footprint_radii(fp)
    assert inscribed == pytest.approx(0.051) and circumscribed == pytest.approx((2 * 0.115 ** 2) ** 0.5)


@pytest.mark.parametrize("tree, words", [({"controller_frequency": "fast"}, "controller_frequency"),
                                         ({"global_costmap": {"footprint": [[0, 0], [1, 1]]}}, "at least 3"),
                                         ({"local_costmap": {"observation_sources": "s", "s": {"data_type": "Sonar"}}},
                                          "data_type")])
def test_bad_parameters_name_the_problem(tree, words) -> None:
    with pytest.raises(ValueError, match=words):
        MoveBaseParams.from_tree(tree)


def test_malformed_recovery_list_falls_back_to_defaults() -> None:
    p = MoveBaseParams.from_tree({"recovery_behaviors": [{"name": "a"}]})
    assert "name and a type" in p.recovery_list_problem
    assert len(p.recovery_behaviors) == 4
