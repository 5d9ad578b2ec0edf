"""fake_localization's offset algebra: O from the deltas, O.G, map->odom, the initialpose update."""
from __future__ import annotations

import math

import numpy as np
import pytest

from nimblenav import localization as loc


def test_transform_round_trip_and_normalisation():
    T = loc.transform((1.0, -2.0, 0.5), (0.0, 0.0, math.sin(0.4), math.cos(0.4)))
    assert loc.pose_2d(T) == pytest.approx((1.0, -2.0, 0.8))
    # A non-unit quaternion is normalised (tf2 divides by its squared length too).
    T2 = loc.transform((1.0, -2.0, 0.5), (0.0, 0.0, 3 * math.sin(0.4), 3 * math.cos(0.4)))
    np.testing.assert_allclose(T2, T, atol=1e-12)
    t, q = loc.translation_quaternion(T)
    assert t == pytest.approx((1.0, -2.0, 0.5))
    assert q == pytest.approx((0.0, 0.0, math.sin(0.4), math.cos(0.4)))


@pytest.mark.parametrize("quat", [(0.0, 0.0, 0.0, 0.0), (float("nan"), 0.0, 0.0, 1.0)])
def test_bad_quaternion_is_refused(quat):
    with pytest.raises(ValueError, match="quaternion"):
        loc.transform((0.0, 0.0, 0.0), quat)


def test_invert_is_exact_inverse():
    T = loc.transform((0.3, 0.7, -0.2), (0.1, -0.2, 0.3, 0.9))
    np.testing.assert_allclose(loc.invert(T) @ T, np.eye(4), atol=1e-12)


def test_offset_from_deltas_matches_the_cpp_constructor():
    # O = [Rz(-dyaw) | (-dx, -dy, 0)]: the translation is NOT rotated by -dyaw.
    fl = loc.FakeLocalizer(delta_x=1.0, delta_y=2.0, delta_yaw=math.pi / 2)
    assert loc.pose_2d(fl.offset) == pytest.approx((-1.0, -2.0, -math.pi / 2))
    # Ground truth at (1, 0) facing +x: O.G = Rz(-90deg)(1, 0) + (-1, -2) = (-1, -3), yaw -90deg.
    est = fl.estimate(loc.transform_2d(1.0, 0.0, 0.0))
    assert loc.pose_2d(est) == pytest.approx((-1.0, -3.0, -math.pi / 2))


def test_zero_deltas_give_the_ground_truth():
    fl = loc.FakeLocalizer()
    G = loc.transform_2d(2.0, 3.0, 0.5)
    np.testing.assert_allclose(fl.estimate(G), G)


def test_map_to_odom_composes_with_odom_to_the_estimate():
    fl = loc.FakeLocalizer(0.2, -0.1, 0.3)
    G = loc.transform_2d(2.0, 3.0, 0.5)
    odom_T_base = loc.transform_2d(0.5, -0.2, 1.1)  # odometry drifted from the ground truth
    map_T_odom = fl.map_to_odom(G, odom_T_base)
    np.testing.assert_allclose(map_T_odom @ odom_T_base, fl.estimate(G), atol=1e-12)
    # With perfect odometry started at pose S, map->odom is S itself (deltas zero).
    start = loc.transform_2d(1.0, 1.0, 0.25)
    fl0 = loc.FakeLocalizer()
    np.testing.assert_allclose(fl0.map_to_odom(G, loc.invert(start) @ G), start, atol=1e-12)


def test_initialpose_makes_the_estimate_jump_to_the_given_pose():
    fl = loc.FakeLocalizer(0.5, 0.0, 0.1)
    G = loc.transform_2d(2.0, 3.0, 0.5)
    P = loc.transform_2d(-1.0, 4.0, -2.0)
    fl.set_initial_pose(P, fl.estimate(G))
    np.testing.assert_allclose(fl.estimate(G), P, atol=1e-12)
    # The robot then moves: the estimate follows the ground-truth motion from P.
    motion = loc.transform_2d(0.3, 0.0, 0.2)
    np.testing.assert_allclose(fl.estimate(G @ motion), P @ motion, atol=1e-12)
    # And map->odom moved so that map->odom->base is P.
    odom_T_base = loc.transform_2d(0.1, 0.2, 0.3)
    np.testing.assert_allclose(fl.map_to_odom(G, odom_T_base) @ odom_T_base, P, atol=1e-12)


def test_initialpose_with_a_stale_lookup_is_applied_as_the_cpp_does():
    # The real node multiplies by the *looked-up* base_T_map, even if it lags the estimate:
    # O' = P . (M)^-1 . O, so O'.G = P . M^-1 . (O.G).
    fl = loc.FakeLocalizer()
    G = loc.transform_2d(1.0, 0.0, 0.0)
    stale = loc.transform_2d(0.9, 0.0, 0.0)
    P = loc.transform_2d(5.0, 5.0, 0.0)
    fl.set_initial_pose(P, stale)
    assert loc.pose_2d(fl.estimate(G)) == pytest.approx((5.1, 5.0, 0.0))


def test_bad_deltas_are_refused():
    with pytest.raises(ValueError, match="delta"):
        loc.FakeLocalizer(delta_x=float("inf"))


def test_quaternion_conversions_agree_with_scipy_on_random_rotations():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(7)
    for q in Rotation.random(200, random_state=rng).as_quat():
        T = loc.transform((0.0, 0.0, 0.0), q)
        np.testing.assert_allclose(T[:3, :3], Rotation.from_quat(q).as_matrix(), atol=1e-12)
        _, back = loc.translation_quaternion(T)
        want = q if q[3] >= 0 else -q
        np.testing.assert_allclose(back, want, atol=1e-9)
    # The branches for w ~ 0 (180-degree turns about each axis).
    for axis in np.eye(3):
        q = np.r_[axis, 0.0]
        _, back = loc.translation_quaternion(loc.transform((0, 0, 0), q))
        assert abs(abs(np.dot(back, q)) - 1.0) < 1e-12
