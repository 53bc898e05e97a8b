"""The real ``pedsimkit`` command: convert-trajectories, import-bag --list, import-bag."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from testsupport.bags import spencer_texts, write_scenario

from pedsimkit.errors import DataError
from pedsimkit.io import load_dataset
from pedsimkit.sensors.maps import rasterize_sensor_map


def test_convert_then_import_through_the_cli(cli, shared_data: Path, tmp_path: Path) -> None:
    source = shared_data / "opentraj" / "UCY" / "zara01" / "obsmat.txt"
    bag = tmp_path / "zara.mcap"
    converted = cli("convert-trajectories", str(source), "--out", str(bag), "--ego-id", "8")
    assert converted.returncode == 0, converted.stderr
    assert f"wrote {bag} (mcap)" in converted.stdout and "frames      197 (78.4 s)" in converted.stdout
    listed = cli("import-bag", "--list", str(bag))
    assert listed.returncode == 0, listed.stderr
    assert "/spencer/perception/tracked_persons  spencer_tracking_msgs/msg/TrackedPersons  197" in listed.stdout
    out = tmp_path / "zara.npz"
    imported = cli("import-bag", str(bag), "--out", str(out), "--rate", "5", "--goal-horizon", "1.5")
    assert imported.returncode == 0, imported.stderr
    d = load_dataset(out)
    assert len(d) == 393 and d.meta["rate_hz"] == 5.0 and d.meta["options"]["goal_horizon_s"] == 1.5
    # No laser in ETH/UCY: every sensor map holds only the robot footprint, as the simulator draws it.
    footprint = rasterize_sensor_map(np.zeros((1, 0, 2)), np.zeros((1, 0), bool))[0]
    assert not d.has_laser.any() and np.array_equal(d.sensor_map, np.broadcast_to(footprint, d.sensor_map.shape))
    assert footprint.sum() > 0 and d.laser_points.shape == (len(d), 0, 2)
    again = cli("convert-trajectories", str(source), "--out", str(bag), "--ego-id", "8")
    assert again.returncode == 2 and "exists already (pass --overwrite to replace it)" in again.stderr


def test_import_with_flags_and_warnings(cli, tmp_path: Path) -> None:
    bag = tmp_path / "s.bag"
    write_scenario(bag, "ros1", spencer_texts(None), track_shift_ns={5: -200_000_000})
    out = tmp_path / "s.npz"
    result = cli(
        "import-bag", str(bag), "--out", str(out), "--rate", "0", "--keep-occluded", "--laser-topic",
        "/spencer/sensors/laser_front/echo0", "--cmd-vel-topic", "/cmd_vel", "--map-size", "32",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "warning: " in result.stderr and "skipped 1 messages whose header stamps went backwards" in result.stderr
    d = load_dataset(out)
    assert d.sensor_map.shape[1:] == (1, 32, 32) and d.meta["options"]["keep_occluded"] is True
    assert np.isfinite(d.cmd_vel).all()


def test_usage_errors(cli, tmp_path: Path) -> None:
    bag = tmp_path / "s.bag"
    write_scenario(bag, "ros1", spencer_texts(None))
    no_out = cli("import-bag", str(bag))
    assert no_out.returncode == 2 and "error: --out: give the dataset file to write" in no_out.stderr
    mount = cli("import-bag", str(bag), "--out", str(tmp_path / "x.npz"), "--laser-mount", "1,2")
    assert mount.returncode == 2 and "--laser-mount: expected 3 comma-separated" in mount.stderr
    nowhere = cli("import-bag", str(bag), "--out", str(tmp_path / "missing" / "x.npz"))
    assert (
        nowhere.returncode == 2
        and f"error: --out: the directory {tmp_path / 'missing'} does not exist" in nowhere.stderr
    )
    none = cli("convert-trajectories", str(tmp_path / "t.txt"), "--out", str(tmp_path / "t.bag"))
    assert none.returncode == 2 and "give exactly one of --ego-id" in none.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.bag"]


def test_frames_without_a_scan_are_counted_kept_with_the_footprint_or_dropped(cli, tmp_path: Path) -> None:
    bag = tmp_path / "s.bag"
    write_scenario(bag, "ros1", spencer_texts(None))  # scans at 15 Hz, frames at 10 Hz
    kept, dropped = tmp_path / "kept.npz", tmp_path / "dropped.npz"
    # With scans no older than 45 ms only about half of the frames have one.
    result = cli("import-bag", str(bag), "--out", str(kept), "--max-age", "0.045")
    assert result.returncode == 0, result.stderr
    d = load_dataset(kept)
    missing = int((~d.has_laser).sum())
    assert 0 < missing < len(d)
    assert f"{missing} of {len(d)} frames have no laser scan (none within 0.045 s)" in result.stderr
    footprint = rasterize_sensor_map(np.zeros((1, 0, 2)), np.zeros((1, 0), bool))[0]
    assert all(np.array_equal(m, footprint) for m in d.sensor_map[~d.has_laser])  # as the simulator draws it
    assert np.isnan(d.laser_points[~d.has_laser]).all()
    result = cli("import-bag", str(bag), "--out", str(dropped), "--max-age", "0.045", "--drop-scanless")
    assert result.returncode == 0, result.stderr
    assert f"dropped {missing} of {len(d)} frames without a laser scan" in result.stderr
    e = load_dataset(dropped)
    assert len(e) == len(d) - missing and e.has_laser.all() and e.meta["dropped_scanless_frames"] == missing
    np.testing.assert_array_equal(e.stamp_ns, d.stamp_ns[d.has_laser])
    np.testing.assert_array_equal(e.sensor_map, d.sensor_map[d.has_laser])
    assert e.time[0] == 0.0 and e.meta["start_stamp_ns"] == int(e.stamp_ns[0])


def test_outputs_checked_first_and_nothing_left_behind(cli, tmp_path: Path) -> None:
    bag = tmp_path / "s.bag"
    write_scenario(bag, "ros1", spencer_texts(None))
    out = tmp_path / "s.npz"
    failed = cli("import-bag", str(bag), "--out", str(out), "--rrd", str(tmp_path / "missing" / "s.rrd"))
    assert (
        failed.returncode == 2
        and failed.stderr == f"error: --rrd: the directory {tmp_path / 'missing'} does not exist\n"
    )
    assert failed.stdout == "" and sorted(p.name for p in tmp_path.iterdir()) == ["s.bag"]  # no .npz left behind
    done = cli("import-bag", str(bag), "--out", str(out), "--rrd", str(tmp_path / "s.rrd"))
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.bag", "s.npz", "s.rrd"]  # no temporary files either
    assert f"wrote {out} (" in done.stdout and " MB) in " in done.stdout
    # A dataset given where a bag is expected (also renamed .bag), and a bag where a dataset is expected.
    renamed = tmp_path / "renamed.bag"
    renamed.write_bytes(out.read_bytes())
    for wrong in (out, renamed):
        result = cli("import-bag", str(wrong), "--out", str(tmp_path / "again.npz"))
        assert result.returncode == 2 and result.stderr == (
            f"error: {wrong}: this is a pedsimkit dataset (.npz), not a bag: it is already imported "
            "(give it to `pedsimkit validate` or `pedsimkit view`)\n"
        )
    with pytest.raises(DataError, match=re.escape(f"{bag}: this is a ROS1 bag, not a dataset: import it first")):
        load_dataset(bag)
