"""``crowd-state``: the privileged critic's vector on hand-built worlds (frames, order, padding, scan)."""

from __future__ import annotations

import numpy as np
import pytest
from _sensor_helpers import box, scene, world

from pedsimkit.core.plugins import get_registry
from pedsimkit.errors import ConfigError
from pedsimkit.sensors.privileged import CrowdState

GOAL, ROBOT, PEDS = slice(0, 5), slice(5, 7), 7  # offsets of the layout with the default K = 6


def test_registered_with_its_documented_size():
    sensor = get_registry().sensor("crowd-state")
    assert sensor.spec().key == "crowd_state"
    assert sensor.spec().shape == (5 + 2 + 6 * 6 + 6 + 36,)
    assert CrowdState({"neighbors": 2, "scan_beams": 0}).spec().shape == (5 + 2 + 12 + 6,)


def test_pedestrians_in_the_robot_frame_nearest_first():
    # Robot 0 at (1, 2) facing +y. Pedestrian A at (0.3, 3.1): 1.1 m ahead, 0.7 m left; B farther.
    s = scene(
        robots=[((1.0, 2.0), np.pi / 2), ((4.0, 2.0), 0.0)],
        pedestrians=[((1.0, 6.0), (1.0, 9.0)), ((0.3, 3.1), (5.0, 3.1))],
    )
    w = world(s)
    w.state.pedestrians.velocity[0, 1] = (0.3, 0.0)  # world +x = robot 0's right
    sensor = CrowdState({"neighbors": 3, "scan_beams": 0})
    state = sensor.observe(w.state, w.context)
    assert state.shape == (1, 2, 5 + 2 + 18 + 6)
    radius_sum = w.state.pedestrians.radius[0, 1] + 0.17
    first = state[0, 0, PEDS : PEDS + 6]
    np.testing.assert_allclose(first[:4], [1.1, 0.7, 0.0, -0.3], atol=1e-6)
    np.testing.assert_allclose(first[4:], [np.hypot(1.1, 0.7) - radius_sum, 1.0], atol=1e-5)
    second = state[0, 0, PEDS + 6 : PEDS + 12]
    np.testing.assert_allclose(second[:2], [4.0, 0.0], atol=1e-6)  # 4 m straight ahead
    # The third slot is empty: zeros, the clipped gap, present = 0.
    np.testing.assert_allclose(state[0, 0, PEDS + 12 : PEDS + 18], [0, 0, 0, 0, 6.0, 0])
    # The nearest other robot: robot 1 is 3 m to robot 0's right (its -y).
    other = state[0, 0, PEDS + 18 : PEDS + 24]
    np.testing.assert_allclose(other[[0, 1, 4, 5]], [0.0, -3.0, 3.0 - 0.34, 1.0], atol=1e-5)
    # Goal: 3 m ahead, heading error 0.
    np.testing.assert_allclose(state[0, 0, GOAL], [3.0, 1.0, 0.0, 1.0, 0.0], atol=1e-5)


def test_scan_sees_walls_not_pedestrians():
    # A wall 1.5 m ahead; a pedestrian 0.8 m ahead does not shorten the static scan.
    s = scene(polygons=[box(1.5, -8.0, 2.5, 8.0)], pedestrians=[((0.8, 0.0), (0.8, 5.0))])
    w = world(s)
    sensor = CrowdState({"neighbors": 1, "scan_beams": 4, "scan_range": 4.0})
    scan = sensor.observe(w.state, w.context)[0, 0, -4:]
    # Beams at -180, -90, 0, 90 degrees (beam 0 straight behind): only the forward one hits the wall.
    np.testing.assert_allclose(scan, [4.0, 4.0, 1.5, 4.0], atol=1e-6)


def test_absent_robots_read_zeros_and_values_are_finite():
    s = scene(robots=[((0.0, 0.0), 0.0), ((2.0, 0.0), 0.0)])
    w = world(s)
    w.state.robots.active[0, 1] = False
    state = CrowdState().observe(w.state, w.context)
    assert np.isfinite(state).all()
    assert not state[0, 1].any()
    # The parked robot is not listed as robot 0's neighbour either.
    assert state[0, 0, 7 + 36 + 5] == 0.0


@pytest.mark.parametrize("params", [{"neighbors": -1}, {"scan_range": float("nan")}, {"typo": 1}])
def test_bad_settings_name_the_sensor(params):
    with pytest.raises(ConfigError, match="crowd-state"):
        CrowdState(params)
