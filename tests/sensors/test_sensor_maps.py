"""The shared map code (pedsimkit.sensors.maps) against hand-computed cells and values."""

from __future__ import annotations

import re

import numpy as np
import pytest

from pedsimkit.errors import ConfigError
from pedsimkit.sensors.maps import (
    MapGeometry,
    goal_in_robot_frame,
    rasterize_pedestrian_map,
    rasterize_sensor_map,
    rotate_to_robot_frame,
    to_robot_frame,
)

G = MapGeometry()


def test_forward_up_orientation():
    # Row 0 farthest ahead (+x), column 0 farthest left (+y); the robot at the centre of a 6 m map.
    rows, cols = G.cell_of(np.array([[2.94, 2.94], [-2.94, -2.94], [0.06, 0.06], [-0.06, -0.06], [1.06, -0.4]]))
    assert rows.tolist() == [0, 47, 23, 24, 15]
    assert cols.tolist() == [0, 47, 23, 24, 27]
    rows, cols = G.cell_of(np.array([[3.1, 0.0], [0.0, -3.1]]))
    assert not G.contains(rows, cols).any()


def test_ros_orientation_and_offset_centre():
    g = MapGeometry(orientation="ros")
    # Row index grows with y from the right edge, column index with x from the back edge.
    rows, cols = g.cell_of(np.array([[2.94, -2.94], [-2.94, 2.94], [1.06, -0.4]]))
    assert rows.tolist() == [0, 47, 20]
    assert cols.tolist() == [47, 0, 32]
    # Grid centre 1.5 m ahead of the robot: the robot sits 12 rows below the middle.
    ahead = MapGeometry(center=(1.5, 0.0))
    rows, cols = ahead.cell_of(np.array([[0.06, 0.06], [4.44, 0.0]]))
    assert rows.tolist() == [35, 0] and cols.tolist() == [23, 24]


@pytest.mark.parametrize("geometry", [G, MapGeometry(30, 0.2, (0.7, -0.3), "ros"), MapGeometry(5, 1.0)])
def test_cell_centres_round_trip(geometry):
    centres = geometry.cell_centers()
    rows, cols = geometry.cell_of(centres)
    idx = np.arange(geometry.size)
    assert np.array_equal(rows, np.broadcast_to(idx[:, None], rows.shape))
    assert np.array_equal(cols, np.broadcast_to(idx[None, :], cols.shape))
    assert np.allclose(centres.mean(axis=(0, 1)), geometry.center)


def test_geometry_rejects_bad_settings():
    with pytest.raises(ConfigError, match=re.escape("size must be a positive integer (got 0)")):
        MapGeometry(size=0)
    with pytest.raises(ConfigError, match="resolution"):
        MapGeometry(resolution=float("nan"))
    with pytest.raises(ConfigError, match="orientation"):
        MapGeometry(orientation="sideways")  # type: ignore[arg-type]


def test_to_robot_frame_hand_computed():
    # Robot at (1, 2) facing +y: a point at (0.3, 3.1) is 1.1 m ahead and 0.7 m to the left.
    p = to_robot_frame(np.array([[[0.3, 3.1], [1.0, 1.0]]]), np.array([[1.0, 2.0]]), np.array([np.pi / 2]))
    assert np.allclose(p, [[[1.1, 0.7], [-1.0, 0.0]]])
    # (E, R, N, 2) points with (E, R, 2) poses; (K, 2) with (K, 2).
    pts = np.zeros((2, 3, 4, 2))
    pos = np.arange(12.0).reshape(2, 3, 2)
    out = to_robot_frame(pts, pos, np.zeros((2, 3)))
    assert np.allclose(out, -pos[:, :, None, :] * np.ones((1, 1, 4, 1)))
    assert np.allclose(to_robot_frame(np.array([[1.0, 0.0]]), np.array([[0.0, 0.0]]), np.array([np.pi])), [[-1, 0]])
    assert np.allclose(rotate_to_robot_frame(np.array([[0.3, 0.0]]), np.array([np.pi / 2])), [[0.0, -0.3]])


def test_goal_in_robot_frame_hand_computed():
    g = goal_in_robot_frame(
        np.array([[1.0, 1.0], [0.0, 0.0], [2.0, -1.0]]),
        np.array([np.pi / 2, 0.0, 3.0]),
        np.array([[1.0, 3.0], [-1.0, 1.0], [2.0, -1.0]]),
        np.array([0.0, np.pi / 4, -3.0]),
    )
    assert g.dtype == np.float32 and g.shape == (3, 3)
    assert np.allclose(g[0], [2.0, 0.0, -np.pi / 2], atol=1e-6)
    assert np.allclose(g[1], [-1.0, 1.0, np.pi / 4], atol=1e-6)
    # -3 - 3 = -6 rad wraps to 2 pi - 6.
    assert np.allclose(g[2], [0.0, 0.0, 2 * np.pi - 6.0], atol=1e-6)


def test_sensor_map_marks_hit_cells_and_footprint():
    points = np.array([[[1.06, -0.4], [2.9, 2.9], [5.0, 0.0], [np.nan, 0.0], [-1.3, 1.7]]])
    valid = np.array([[True, True, True, True, False]])
    m = rasterize_sensor_map(points, valid)
    assert m.shape == (1, 1, 48, 48) and m.dtype == np.float32
    expected = np.zeros((48, 48), np.float32)
    expected[15, 27] = 1.0  # the hit at (1.06, -0.4)
    expected[0, 0] = 1.0  # the hit at (2.9, 2.9)
    expected[23:25, 23:25] = 1.0  # footprint 0.17 m: the four cells around the centre
    assert np.array_equal(m[0, 0], expected)
    bare = rasterize_sensor_map(points, valid, footprint_radius=None)
    assert bare[0, 0].sum() == 2.0
    # A larger footprint: every cell whose centre lies within 0.4 m of the robot.
    big = rasterize_sensor_map(np.zeros((1, 0, 2)), np.zeros((1, 0), bool), footprint_radius=0.4)
    centres = G.cell_centers()
    assert np.array_equal(big[0, 0] == 1.0, np.linalg.norm(centres, axis=-1) <= 0.4)


def test_sensor_map_inflation_and_per_map_footprint():
    points = np.array([[[1.06, -0.4]], [[1.06, -0.4]]])
    m = rasterize_sensor_map(
        points, np.ones((2, 1), bool), footprint_radius=np.array([0.17, -1.0]), inflation_radius=0.26
    )
    # Cells whose centres are within 0.26 m (2.08 cells) of the hit cell's centre (15, 27).
    r, c = np.meshgrid(np.arange(48), np.arange(48), indexing="ij")
    disc = (r - 15) ** 2 + (c - 27) ** 2 <= (0.26 / 0.125) ** 2
    assert disc.sum() == 13
    assert np.array_equal(m[1, 0] == 1.0, disc)
    assert m[0, 0].sum() == 13 + 4


def test_pedestrian_map_cells_and_values():
    # One pedestrian 1.3 m ahead, 0.7 m left, walking forward-right; not on a cell edge.
    pos = np.array([[[1.3, 0.7]]])
    vel = np.array([[[0.25, -0.1]]])
    m = rasterize_pedestrian_map(pos, vel, np.ones((1, 1), bool))
    assert m.shape == (1, 3, 48, 48) and m.dtype == np.float32
    centres = G.cell_centers()
    covered = np.linalg.norm(centres - [1.3, 0.7], axis=-1) <= 0.3
    assert covered[13, 18]  # the cell holding the pedestrian
    assert np.array_equal(m[0, 0] == 1.0, covered)
    assert np.allclose(m[0, 1][covered], 0.5) and np.allclose(m[0, 2][covered], -0.2)
    assert np.all(m[0, 1:][:, ~covered] == 0.0)


def test_pedestrian_map_nearest_wins_clipping_and_small_discs():
    pos = np.array([[[1.3, 0.7], [1.3, 0.4], [-2.03, -1.96], [9.0, 9.0]]])
    vel = np.array([[[0.25, 0.0], [-0.1, 0.0], [2.0, -3.0], [0.1, 0.1]]])
    valid = np.array([[True, True, True, True]])
    m = rasterize_pedestrian_map(pos, vel, valid, disc_radius=np.array([[0.3, 0.3, 0.01, 0.3]]))
    centres = G.cell_centers()
    d0 = np.linalg.norm(centres - [1.3, 0.7], axis=-1)
    d1 = np.linalg.norm(centres - [1.3, 0.4], axis=-1)
    both = (d0 <= 0.3) & (d1 <= 0.3)
    # The overlap holds cells nearer to either pedestrian, so first-wins or last-wins would fail.
    assert (d0[both] < d1[both]).any() and (d1[both] < d0[both]).any()
    assert np.allclose(m[0, 1][both], np.where(d0[both] < d1[both], 0.5, -0.2))
    # A disc smaller than a cell still marks the cell it stands in; velocity clipped to [-1, 1].
    row, col = G.cell_of(np.array([-2.03, -1.96]))
    assert m[0, 0, row, col] == 1.0 and m[0, 1, row, col] == 1.0 and m[0, 2, row, col] == -1.0
    assert m[0, 0].sum() == (d0 <= 0.3).sum() + (d1 <= 0.3).sum() - both.sum() + 1


def test_map_functions_reject_bad_arrays():
    with pytest.raises(ValueError, match=re.escape("points must have shape (K, P, 2)")):
        rasterize_sensor_map(np.zeros((4, 2)), np.zeros((4,), bool))
    with pytest.raises(ValueError, match="valid has leading shape"):
        rasterize_sensor_map(np.zeros((1, 4, 2)), np.zeros((1, 3), bool))
    with pytest.raises(ValueError, match="velocity_scale"):
        rasterize_pedestrian_map(np.zeros((1, 1, 2)), np.zeros((1, 1, 2)), np.ones((1, 1), bool), velocity_scale=0.0)
