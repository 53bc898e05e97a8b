"""The transform tree: composition up and down edges, interpolation, static edges, gaps."""

from __future__ import annotations

import re

import numpy as np
import pytest

from pedsimkit.errors import DataError
from pedsimkit.io._tf import TransformBuffer, quat_rotate, yaw_of, yaw_quaternion


def _pose(x: float, y: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([[x, y, 0.0]]), yaw_quaternion(np.array([yaw]))


def _buffer() -> TransformBuffer:
    tf = TransformBuffer(tolerance_s=0.05)
    for k in range(11):  # odom -> base: x = 0.1 k, yaw = 0.1 k, at 10 Hz from t = 1 s
        t, q = _pose(0.1 * k, 0.0, 0.1 * k)
        tf.add("/odom", "/base_footprint", np.array([10**9 + k * 10**8]), t, q)
    t, q = _pose(0.5, 0.2, np.pi)  # a rear laser, turned round
    tf.add("base_footprint", "laser_rear_link", np.array([0]), t, q, static=True)
    t, q = _pose(3.0, 4.0, np.pi / 2)
    tf.add("map", "odom", np.array([0]), t, q, static=True)
    tf.finalize()
    return tf


def test_interpolates_between_samples_and_strips_slashes() -> None:
    tf = _buffer()
    pose, covered = tf.planar_pose("odom", "/base_footprint", np.array([10**9 + 25 * 10**7]))
    np.testing.assert_allclose(pose, [[0.25, 0.0, 0.25]], atol=1e-12)
    assert covered.all()


def test_composes_down_and_up_the_tree() -> None:
    tf = _buffer()
    t_ns = np.array([10**9 + 5 * 10**8])  # base at (0.5, 0) yaw 0.5 in odom
    trans, rot, _ = tf.lookup("map", "laser_rear_link", t_ns)
    # Closed form: laser in base, then base in odom, then odom in map.
    yaw_b = 0.5
    laser_in_odom = np.array([0.5, 0.0]) + np.array(
        [[np.cos(yaw_b), -np.sin(yaw_b)], [np.sin(yaw_b), np.cos(yaw_b)]]
    ) @ [0.5, 0.2]
    in_map = np.array([3.0, 4.0]) + np.array([[0.0, -1.0], [1.0, 0.0]]) @ laser_in_odom
    np.testing.assert_allclose(trans[0, :2], in_map, atol=1e-12)
    np.testing.assert_allclose(np.angle(np.exp(1j * yaw_of(rot)[0])), np.angle(np.exp(1j * (np.pi / 2 + 0.5 + np.pi))))
    # The inverse path gives the inverse transform.
    back_t, back_q, _ = tf.lookup("laser_rear_link", "map", t_ns)
    np.testing.assert_allclose(quat_rotate(rot, back_t) + trans, 0.0, atol=1e-12)
    np.testing.assert_allclose(yaw_of(rot) + yaw_of(back_q), 0.0, atol=1e-12)


def test_times_outside_the_range_are_clamped_then_uncovered() -> None:
    tf = _buffer()
    times = np.array([10**9 - 4 * 10**7, 10**9 - 6 * 10**7, 2 * 10**9 + 4 * 10**7])
    pose, covered = tf.planar_pose("odom", "base_footprint", times)
    np.testing.assert_array_equal(covered, [True, False, True])
    np.testing.assert_allclose(pose[0], [0.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(pose[2], [1.0, 0.0, 1.0], atol=1e-12)


def test_stamps_going_backwards_are_dropped_and_counted() -> None:
    tf = TransformBuffer()
    for stamp, x in ((1, 0.0), (3, 3.0), (2, 99.0), (4, 4.0)):
        t, q = _pose(x, 0.0, 0.0)
        tf.add("odom", "base", np.array([stamp * 10**9]), t, q)
    tf.finalize()
    assert tf.skipped_backwards == {("odom", "base"): 1}
    pose, _ = tf.planar_pose("odom", "base", np.array([2 * 10**9]))
    np.testing.assert_allclose(pose[0, 0], 1.5)


def test_unconnected_frames_name_the_tree() -> None:
    tf = _buffer()
    message = (
        "bag.bag: no transform chain from 'odom' to 'base_link' (the tf tree has "
        "base_footprint->laser_rear_link (static), map->odom (static), odom->base_footprint)"
    )
    with pytest.raises(DataError, match=re.escape(message)):
        tf.lookup("odom", "base_link", np.array([0]), "bag.bag")
