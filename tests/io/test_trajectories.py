"""ETH/UCY trajectories: reading, timing, and the conversion -> SPENCER bag -> import path."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Reader as Reader1

from pedsimkit.errors import ConfigError, DataError
from pedsimkit.io import (
    EgoPedestrian,
    ImportOptions,
    PathFollower,
    VirtualRobot,
    import_bag,
    read_trajectories,
    write_trajectory_bag,
)
from pedsimkit.io._msgdefs import genmsg_full_text
from pedsimkit.sensors.maps import MapGeometry

OBSMAT = ["ETH/seq_eth", "ETH/seq_hotel", "UCY/zara01", "UCY/zara02", "UCY/students03"]
GEOMETRY = MapGeometry()
START = 1.0e9


def _file(shared_data: Path, rel: str) -> Path:
    path = shared_data / "opentraj" / rel
    if not path.is_file():
        pytest.skip(f"{rel} is not present")
    return path


@pytest.mark.parametrize("scene", OBSMAT)
def test_obsmat_timing_is_confirmed_by_the_recorded_velocities(shared_data: Path, scene: str) -> None:
    traj = read_trajectories(_file(shared_data, f"{scene}/obsmat.txt"))
    assert traj.velocity_source == "recorded"
    times = traj.annotation_times
    np.testing.assert_allclose(np.median(np.diff(times)), 0.4)  # 2.5 annotations per second
    # Finite differences of the positions agree with the recorded velocities (least squares).
    t, ids, p = traj.times, traj.ids, traj.positions
    same = (ids[1:] == ids[:-1]) & np.isclose(np.diff(t), 0.4)
    fd = (np.diff(p, axis=0) / 0.4)[same]
    mean_v = 0.5 * (traj.velocities[1:] + traj.velocities[:-1])[same]
    gain = np.sum(fd * mean_v) / np.sum(mean_v * mean_v)  # least squares: fd = gain * recorded velocity
    assert gain == pytest.approx(1.0, abs=0.02)


def test_four_column_file_gets_finite_difference_velocities(tmp_path: Path) -> None:
    path = tmp_path / "walk.txt"
    rows = [f"{10 * k}\t7\t{0.5 + 1.2 * 0.4 * k:.4f}\t{2.0 - 0.4 * 0.4 * k:.4f}" for k in range(6)]
    rows += ["0 9 1.0 1.0", "40 9 1.0 1.0"]  # gap of 4 steps: two separate standing samples
    path.write_text("\n".join(rows) + "\n")
    traj = read_trajectories(path)
    assert traj.velocity_source == "finite differences"
    _, _, v = traj.samples_of(7)
    np.testing.assert_allclose(v, np.tile([1.2, -0.4], (6, 1)), atol=1e-3)
    _, _, v9 = traj.samples_of(9)
    np.testing.assert_array_equal(v9, 0.0)
    fast = read_trajectories(path, frame_rate=50.0)
    np.testing.assert_allclose(fast.samples_of(7)[2], np.tile([1.2, -0.4], (6, 1)) * 2.0, atol=1e-3)


def test_biwi_eth_four_column_file(shared_data: Path) -> None:
    traj = read_trajectories(_file(shared_data, "ETH/seq_eth/biwi_eth_10fps.txt"))
    assert len(traj.ids) == 5492 and len(np.unique(traj.ids)) == 360
    np.testing.assert_allclose(traj.seconds_per_frame * 10, 0.4)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1 2 3\n", "walk.txt:1: expected 8 columns (obsmat: frame id pos_x pos_z pos_y v_x v_z v_y) or 4"),
        ("1 2 3 4\n5 6 7\n", "walk.txt:2: expected 4 columns like row 1, got 3"),
        ("1 2 3 4\n5 6 x 8\n", "walk.txt:2: not a number in '5 6 x 8'"),
        ("1 2 nan 4\n", "walk.txt:1: NaN or infinite value"),
        ("\n", "walk.txt: no trajectory rows"),
    ],
)
def test_bad_trajectory_files(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "walk.txt"
    path.write_text(text)
    with pytest.raises(DataError, match=re.escape(message)):
        read_trajectories(path)


def test_contradicting_velocities_are_reported(tmp_path: Path) -> None:
    rows = [f"{10 * k} 1 {1.0 * k:.3f} 0 0 1.0 0 0" for k in range(5)]  # moves 1 m per step at 1 m/s
    path = tmp_path / "obsmat.txt"
    path.write_text("\n".join(rows))
    with pytest.raises(DataError, match=re.escape("the recorded velocities imply 1 annotations/s, not 2.5")):
        read_trajectories(path)


@pytest.mark.parametrize("name", ["zara.bag", "zara_sqlite3.db3", "zara_mcap"])
def test_ego_pedestrian_conversion_then_import(shared_data: Path, tmp_path: Path, name: str) -> None:
    traj = read_trajectories(_file(shared_data, "UCY/zara01/obsmat.txt"))
    ego = 8  # the longest walk of zara01 (197 annotations)
    out = tmp_path / name
    summary = write_trajectory_bag(traj, EgoPedestrian(ego), out, start_stamp_s=START)
    assert summary["frames"] == 197
    d = import_bag([out], ImportOptions(rate_hz=0)).dataset
    t_ego, p_ego, v_ego = traj.samples_of(ego)
    np.testing.assert_allclose(d.stamp_ns, np.round((START + t_ego) * 1e9), atol=1)
    np.testing.assert_allclose(d.robot_pose[:, :2], p_ego, atol=1e-9)
    assert ego not in d.track_ids
    for k in (20, 100, 180):
        at = np.isclose(traj.times, t_ego[k]) & (traj.ids != ego)
        got = d.track_mask[k]
        assert sorted(d.track_ids[k][got]) == sorted(traj.ids[at])
        order = np.argsort(d.track_ids[k][got])
        np.testing.assert_allclose(d.track_positions[k][got][order], traj.positions[at][np.argsort(traj.ids[at])])
        x, y, yaw = d.robot_pose[k]
        rel = (traj.positions[at] - [x, y]) @ np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        rows, cols = GEOMETRY.cell_of(rel)
        inside = GEOMETRY.contains(rows, cols)
        assert np.all(d.ped_map[k, 0, rows[inside], cols[inside]] == 1.0)
    assert d.ped_map[:, 0].any()
    # The robot faces where it walks.
    moving = np.linalg.norm(v_ego, axis=-1) > 0.2
    heading = np.arctan2(v_ego[moving, 1], v_ego[moving, 0])
    np.testing.assert_allclose(np.angle(np.exp(1j * (d.robot_pose[moving, 2] - heading))), 0.0, atol=1e-9)


def test_converted_ros1_bag_carries_the_exact_spencer_definition(shared_data: Path, tmp_path: Path) -> None:
    traj = read_trajectories(_file(shared_data, "UCY/zara01/obsmat.txt"))
    out = tmp_path / "z.bag"
    write_trajectory_bag(traj, EgoPedestrian(8), out)
    with Reader1(out) as reader:
        conn = next(c for c in reader.connections if c.topic == "/spencer/perception/tracked_persons")
    assert conn.digest == "21c0b1a57c4933e68f39aa3802861828"
    folder = shared_data / "spencer_tracking_msgs"
    assert conn.msgdef.data == genmsg_full_text("spencer_tracking_msgs/msg/TrackedPersons")
    assert conn.msgdef.data.startswith((folder / "TrackedPersons.msg").read_text() + "\n" + "=" * 80)
    assert (folder / "TrackedPerson.msg").read_text() in conn.msgdef.data


def test_virtual_robot_line_and_commands(shared_data: Path, tmp_path: Path) -> None:
    traj = read_trajectories(_file(shared_data, "UCY/zara01/obsmat.txt"))
    out = tmp_path / "virtual.mcap"
    write_trajectory_bag(traj, VirtualRobot((0.0, 5.0), (12.0, 5.0), speed=0.6, start_time=20.0), out)
    d = import_bag([out], ImportOptions(rate_hz=5, goal_horizon_s=2.0)).dataset
    t = (d.stamp_ns - round((START + 20.0) * 1e9)) * 1e-9
    driving = t < 20.0 - 0.2
    np.testing.assert_allclose(d.robot_pose[:, 0], np.minimum(0.6 * t, 12.0), atol=1e-6)
    np.testing.assert_allclose(d.robot_pose[:, 1:], [[5.0, 0.0]] * len(d), atol=1e-9)
    np.testing.assert_allclose(d.cmd_vel[driving], [[0.6, 0.0]] * driving.sum())
    np.testing.assert_allclose(d.goal[driving & (t < 18), 0], 1.2, atol=1e-5)  # 2 s ahead at 0.6 m/s
    assert d.meta["topics"]["cmd_vel"] == "/cmd_vel"


def test_path_follower_and_ego_errors(shared_data: Path, tmp_path: Path) -> None:
    traj = read_trajectories(_file(shared_data, "UCY/zara01/obsmat.txt"))
    out = tmp_path / "follow.bag"
    summary = write_trajectory_bag(traj, PathFollower(8, speed=0.8), out)
    d = import_bag([out], ImportOptions(rate_hz=0)).dataset
    _, p_ego, _ = traj.samples_of(8)
    steps = np.linalg.norm(np.diff(d.robot_pose[:, :2], axis=0), axis=-1)
    assert np.all(steps <= 0.8 * 0.4 + 1e-9) and summary["frames"] == len(d)
    assert np.allclose(d.robot_pose[0, :2], p_ego[0]) and 8 in d.track_ids  # the pedestrian stays a track
    with pytest.raises(ConfigError, match=re.escape("no pedestrian with id 9999")):
        write_trajectory_bag(traj, EgoPedestrian(9999), tmp_path / "x.bag")
    with pytest.raises(ConfigError, match=re.escape("exists already (pass --overwrite to replace it)")):
        write_trajectory_bag(traj, EgoPedestrian(8), out)
