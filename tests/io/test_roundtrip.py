"""Round trips: SPENCER bags written by rosbags in three storages, imported, maps checked cell by cell."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Reader as Reader1
from testsupport.bags import (
    FRONT,
    SPENCER_MD5,
    T0_NS,
    TP,
    TRACKS_TOPIC,
    Scenario,
    expected_scan_points,
    rot,
    spencer_texts,
    to_robot,
    write_scenario,
)

from pedsimkit.io import ImportOptions, import_bag, load_dataset
from pedsimkit.sensors.maps import MapGeometry, rasterize_pedestrian_map, rasterize_sensor_map

FORMATS = {"ros1": "scenario.bag", "sqlite3": "scenario_sqlite3", "mcap": "scenario_mcap"}
SC = Scenario()
GEOMETRY = MapGeometry()


@pytest.fixture(params=["pedsimkit-texts", "shared-texts"])
def texts(request: pytest.FixtureRequest) -> dict[str, str]:
    if request.param == "shared-texts":
        return spencer_texts(request.getfixturevalue("shared_data"))
    return spencer_texts(None)


@pytest.fixture(params=list(FORMATS))
def bag(request: pytest.FixtureRequest, tmp_path: Path, texts: dict[str, str]) -> Path:
    path = tmp_path / FORMATS[request.param]
    write_scenario(path, request.param, texts)
    return path


def test_definitions_carry_the_spencer_md5(tmp_path: Path, texts: dict[str, str]) -> None:
    path = tmp_path / "s.bag"
    write_scenario(path, "ros1", texts)
    with Reader1(path) as reader:
        conn = next(c for c in reader.connections if c.topic == TRACKS_TOPIC)
    assert conn.msgtype == TP
    assert conn.digest == SPENCER_MD5


def _frame_seconds(d) -> np.ndarray:
    return (d.stamp_ns - T0_NS) * 1e-9


def test_robot_pose_goal_and_commands_follow_ground_truth(bag: Path) -> None:
    d = import_bag([bag], ImportOptions(rate_hz=0, goal_horizon_s=1.0)).dataset
    t = _frame_seconds(d)
    assert len(d) == 44 and np.allclose(t, np.arange(44) / 15 + 0.033)  # one frame per track message
    truth = SC.robot(t)
    np.testing.assert_allclose(d.robot_pose[:, :2], truth[:, :2], atol=1e-9)
    np.testing.assert_allclose(d.robot_pose[:, 2], truth[:, 2], atol=1e-9)
    # Straight line and constant turn rate: forward speed is the velocity along the heading.
    v_forward = SC.v[0] * np.cos(truth[:, 2]) + SC.v[1] * np.sin(truth[:, 2])
    np.testing.assert_allclose(d.robot_velocity[:, 0], v_forward, atol=1e-6)
    np.testing.assert_allclose(d.robot_velocity[:, 1], SC.w, atol=1e-6)
    ahead = SC.robot(np.minimum(t + 1.0, t[-1]))
    goal_xy = np.array([to_robot(ahead[k, :2], truth[k]) for k in range(len(t))])
    np.testing.assert_allclose(d.goal[:, :2], goal_xy, atol=1e-5)
    np.testing.assert_allclose(d.goal[:, 2], ahead[:, 2] - truth[:, 2], atol=1e-6)
    expected_cmd = np.where((t < 1.5)[:, None], [0.4, 0.1], [0.2, -0.1])
    np.testing.assert_allclose(d.cmd_vel, expected_cmd)


def test_tracks_and_pedestrian_map_cell_by_cell(bag: Path) -> None:
    d = import_bag([bag], ImportOptions(rate_hz=0)).dataset
    t = _frame_seconds(d)
    for k in (0, 25, 40):
        ids, pos, vel, occ = SC.peds(t[k])
        got = d.track_mask[k]
        assert sorted(d.track_ids[k][got]) == sorted(ids)
        order = np.argsort(d.track_ids[k][got])
        np.testing.assert_allclose(d.track_positions[k][got][order], pos[np.argsort(ids)], atol=1e-12)
        np.testing.assert_array_equal(d.track_occluded[k][got][order], occ[np.argsort(ids)])
        pose = SC.robot(np.array([t[k]]))[0]
        drawn = ~occ  # occluded tracks stay out of the map by default
        pos_r, vel_r = to_robot(pos, pose), vel @ rot(pose[2])
        expected = rasterize_pedestrian_map(pos_r[None], vel_r[None], drawn[None], GEOMETRY)[0]
        np.testing.assert_array_equal(d.ped_map[k], expected)
        rows, cols = GEOMETRY.cell_of(pos_r)
        inside = GEOMETRY.contains(rows, cols) & drawn
        assert inside.any()
        assert np.all(d.ped_map[k, 0, rows[inside], cols[inside]] == 1.0)
        want = np.clip(vel_r[inside] / 0.5, -1, 1)
        np.testing.assert_allclose(d.ped_map[k, 1, rows[inside], cols[inside]], want[:, 0], atol=1e-6)
        np.testing.assert_allclose(d.ped_map[k, 2, rows[inside], cols[inside]], want[:, 1], atol=1e-6)
    assert d.ped_map[:, 0].sum() > 0


def test_sensor_map_cell_by_cell_through_the_mount(bag: Path) -> None:
    d = import_bag([bag], ImportOptions(rate_hz=0)).dataset
    t = _frame_seconds(d)
    assert d.has_laser.all()
    for k in (0, 13, 43):
        pose = SC.robot(np.array([t[k]]))[0]
        points = expected_scan_points(SC, k, pose)  # scan k is the latest one before track frame k
        expected = rasterize_sensor_map(points[None], np.ones((1, len(points)), bool), GEOMETRY)[0]
        np.testing.assert_array_equal(d.sensor_map[k], expected)
        rows, cols = GEOMETRY.cell_of(points)
        inside = GEOMETRY.contains(rows, cols)
        assert inside.sum() >= 5
        assert np.all(d.sensor_map[k, 0, rows[inside], cols[inside]] == 1.0)


def test_resampled_frames_interpolate_tracks(bag: Path, tmp_path: Path) -> None:
    d = import_bag([bag], ImportOptions(rate_hz=10)).dataset
    t = _frame_seconds(d)
    np.testing.assert_allclose(np.diff(t), 0.1, atol=1e-9)
    np.testing.assert_allclose(d.robot_pose[:, :2], SC.robot(t)[:, :2], atol=1e-9)
    k = 12
    ids, pos, _, _ = SC.peds(t[k])
    got = d.track_mask[k]
    order = np.argsort(d.track_ids[k][got])
    np.testing.assert_allclose(d.track_positions[k][got][order], pos[np.argsort(ids)], atol=1e-9)
    out = d.save(tmp_path / "d.npz")
    again = load_dataset(out)
    for key, value in d.arrays().items():
        np.testing.assert_array_equal(getattr(again, key), value, err_msg=key)
    assert again.meta["topics"]["tracks"] == TRACKS_TOPIC and again.meta["topics"]["lasers"] == [FRONT]


def test_leading_slashes_in_frame_ids_are_stripped(tmp_path: Path) -> None:
    path = tmp_path / "slash.bag"
    write_scenario(path, "ros1", spencer_texts(None), slash_frames=True)
    d = import_bag([path], ImportOptions(rate_hz=0)).dataset
    np.testing.assert_allclose(d.robot_pose[:, :2], SC.robot(_frame_seconds(d))[:, :2], atol=1e-9)
    assert d.has_laser.all()


def test_relative_velocity_subtracts_the_robot_motion(tmp_path: Path) -> None:
    path = tmp_path / "rel.bag"
    write_scenario(path, "ros1", spencer_texts(None))
    d = import_bag([path], ImportOptions(rate_hz=0, relative_velocity=True)).dataset
    assert d.meta["velocity_scale"] == pytest.approx(1.1)
    k = 5
    pose = SC.robot(np.array([_frame_seconds(d)[k]]))[0]
    _, pos, vel, occ = SC.peds(_frame_seconds(d)[k])
    robot_world_v = d.robot_velocity[k, 0] * np.array([np.cos(pose[2]), np.sin(pose[2])])
    rel = (vel - robot_world_v) @ rot(pose[2])
    expected = rasterize_pedestrian_map(
        to_robot(pos, pose)[None], rel[None], (~occ)[None], GEOMETRY, velocity_scale=1.1
    )
    np.testing.assert_allclose(d.ped_map[k], expected[0], atol=1e-6)


def test_a_recording_split_over_several_ros1_bags(tmp_path: Path) -> None:
    from rosbags.rosbag1 import Writer as Writer1

    whole = tmp_path / "whole.bag"
    write_scenario(whole, "ros1", spencer_texts(None))
    parts = [tmp_path / "part_0.bag", tmp_path / "part_1.bag"]
    split = T0_NS + 1_500_000_000
    with Reader1(whole) as reader:
        for index, part in enumerate(parts):
            with Writer1(part) as w:
                conns = {
                    c.id: w.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest,
                                           latching=c.ext.latching)
                    for c in reader.connections
                }  # fmt: skip
                # rosbag record --split: each part latches /tf_static again.
                for c, t, raw in reader.messages(
                    start=None if index == 0 else split, stop=split if index == 0 else None
                ):
                    w.write(conns[c.id], t, raw)
                if index == 1:
                    static = [(c, t, raw) for c, t, raw in reader.messages() if c.topic == "/tf_static"]
                    w.write(conns[static[0][0].id], split, static[0][2])
    one = import_bag([whole], ImportOptions(rate_hz=10)).dataset
    two = import_bag(parts, ImportOptions(rate_hz=10)).dataset
    for key, value in one.arrays().items():
        np.testing.assert_array_equal(getattr(two, key), value, err_msg=key)
    assert two.meta["sources"] == [str(p) for p in parts]
