"""Real laser recordings (angusleigh/leg_tracker, BSD-3): sensor maps from real scans, hand-labelled legs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pedsimkit.io import Bag, ImportOptions, import_bag
from pedsimkit.sensors.maps import MapGeometry, rasterize_sensor_map

GEOMETRY = MapGeometry()


@pytest.fixture
def leg_bags(shared_data: Path) -> Path:
    folder = shared_data / "leg_tracker"
    if not (folder / "positive_2_extracted.bag").is_file():
        pytest.skip("leg_tracker bags are not present")
    return folder


def _stamp(m) -> int:
    return int(m.header.stamp.sec) * 10**9 + int(m.header.stamp.nanosec)


def test_labelled_legs_fall_in_occupied_cells(leg_bags: Path) -> None:
    path = leg_bags / "positive_2_extracted.bag"
    d = import_bag([path], ImportOptions(rate_hz=0)).dataset  # one frame per scan
    legs, stamps = [], []
    with Bag([path]) as bag:  # the labels, in the scan frame, one PoseArray before each scan
        for topic, _, msg in bag.messages(["/leg_cluster_positions", "/training_scan"]):
            if topic == "/leg_cluster_positions":
                legs.append(np.array([[p.position.x, p.position.y] for p in msg.poses]).reshape(-1, 2))
            else:
                stamps.append(_stamp(msg))
    assert len(legs) == len(stamps) == len(d) == 83
    frame = np.searchsorted(d.stamp_ns, stamps)
    np.testing.assert_array_equal(d.stamp_ns[frame], stamps)
    checked = 0
    for k, labelled in enumerate(legs):
        rows, cols = GEOMETRY.cell_of(labelled)
        inside = GEOMETRY.contains(rows, cols)
        assert np.all(d.sensor_map[frame[k], 0, rows[inside], cols[inside]] == 1.0), f"scan {k}"
        checked += int(inside.sum())
    assert checked >= 60  # most labels lie within the 3 m of the map
    assert d.sensor_map[:, 0].mean() < 0.1  # the map is mostly free: occupancy is not trivially everywhere


def test_laser_only_bag_real_scans_cell_by_cell(leg_bags: Path) -> None:
    path = leg_bags / "demo_stationary_simple_environment.bag"
    if not path.is_file():
        pytest.skip("demo bag is not present")
    result = import_bag([path], ImportOptions(rate_hz=0))
    d = result.dataset
    assert any("robot pose identity, pedestrian map empty" in w for w in result.warnings)
    assert len(d) == 1265 and d.has_laser.all()
    assert not d.ped_map.any() and not d.robot_pose.any() and d.track_ids.shape == (1265, 0)
    assert np.isnan(d.cmd_vel).all()
    picks = [0, 400, 1264]
    scans = {}
    with Bag([path]) as bag:
        for k, (_, _, msg) in enumerate(bag.messages(["/scan"])):
            if k in picks:
                scans[k] = msg
    for k in picks:
        msg = scans[k]
        r = np.asarray(msg.ranges, np.float64)
        a = msg.angle_min + msg.angle_increment * np.arange(len(r))
        ok = np.isfinite(r) & (r >= msg.range_min) & (r <= msg.range_max)
        points = np.column_stack([r * np.cos(a), r * np.sin(a)])[ok]
        expected = rasterize_sensor_map(points[None], np.ones((1, len(points)), bool), GEOMETRY)[0]
        np.testing.assert_array_equal(d.sensor_map[k], expected)
        footprint_only = rasterize_sensor_map(np.zeros((1, 0, 2)), np.zeros((1, 0), bool), GEOMETRY)[0]
        assert d.sensor_map[k].sum() >= footprint_only.sum() + 5  # real returns within 3 m


def test_laser_points_are_the_scans_end_points_and_the_recording_shows_them(leg_bags: Path, tmp_path: Path) -> None:
    """Every beam of every real scan, in the robot frame (NaN without a return), and in the world frame in rerun."""
    path = leg_bags / "demo_stationary_simple_environment.bag"
    if not path.is_file():
        pytest.skip("demo bag is not present")
    d = import_bag([path], ImportOptions(rate_hz=0)).dataset
    assert d.laser_points.shape == (1265, 512, 2) and d.laser_points.dtype == np.float32
    with Bag([path]) as bag:
        for k, (_, _, msg) in enumerate(bag.messages(["/scan"])):
            if k % 100:
                continue
            r = np.asarray(msg.ranges, np.float64)
            a = msg.angle_min + msg.angle_increment * np.arange(len(r))
            ok = np.isfinite(r) & (r >= msg.range_min) & (r <= msg.range_max)
            expected = np.where(ok[:, None], np.column_stack([r * np.cos(a), r * np.sin(a)]), np.nan)
            np.testing.assert_allclose(d.laser_points[k], expected, atol=1e-5)
    # The rerun recording of the import holds every return, also those beyond the 3 m map.
    from rerun.chunk import RrdReader

    from pedsimkit.viz.dataset import record_dataset

    rrd = record_dataset(d, tmp_path / "demo.rrd", max_frames=20)
    shown = []
    for chunk in RrdReader(str(rrd)).stream().to_chunks():
        if chunk.entity_path.endswith("/scans/laser") and not chunk.is_static:
            batch = chunk.to_record_batch()
            column = next(n for n in batch.schema.names if n.endswith("positions"))
            shown += [np.asarray(p, np.float64).reshape(-1, 3) for p in batch.column(column).to_pylist() if p]
    assert len(shown) == 20
    expected0 = d.laser_points[0][np.isfinite(d.laser_points[0, :, 0])]
    np.testing.assert_allclose(shown[0][:, :2], expected0, atol=1e-5)  # robot pose identity: world = robot frame
    assert np.linalg.norm(expected0, axis=1).max() > 3.0  # returns beyond the map's 3 m are shown
