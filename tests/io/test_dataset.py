"""The dataset file: keys, dtypes and shapes validated on load, errors naming the file and key."""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
from testsupport.bags import spencer_texts, write_scenario

from pedsimkit.errors import DataError, PedsimkitError
from pedsimkit.io import DATASET_KEYS, DATASET_VERSION, OPTIONAL_KEYS, ImportOptions, import_bag, load_dataset


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("ds")
    write_scenario(folder / "s.bag", "ros1", spencer_texts(None))
    return import_bag([folder / "s.bag"], ImportOptions(rate_hz=10)).dataset.save(folder / "d.npz")


def _rewrite(src: Path, dst: Path, **changes: object) -> Path:
    with np.load(src) as npz:
        arrays = {k: npz[k] for k in npz.files}
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value(arrays[key]) if callable(value) else value  # type: ignore[assignment]
    with open(dst, "wb") as handle:
        np.savez(handle, **arrays)
    return dst


def test_documented_keys_shapes_and_meta(saved: Path) -> None:
    d = load_dataset(saved)
    t = len(d)
    p = d.track_ids.shape[1]
    assert d.sensor_map.shape == (t, 1, 48, 48) and d.ped_map.shape == (t, 3, 48, 48)
    assert d.robot_pose.shape == (t, 3) and d.goal.shape == (t, 3) and d.cmd_vel.shape == (t, 2)
    assert d.track_positions.shape == (t, p, 2) and p == 3
    assert set(d.arrays()) == set(DATASET_KEYS) | set(OPTIONAL_KEYS)
    assert d.laser_points.shape == (t, 90, 2) and d.laser_points.dtype == np.float32
    # 7 valid returns per scan (the rest: no return, below/above range, NaN), none on frames without one.
    returns = np.isfinite(d.laser_points[..., 0]).sum(axis=1)
    assert set(returns[d.has_laser]) == {7} and not returns[~d.has_laser].any()
    meta = d.meta
    assert meta["format"] == "pedsimkit-dataset" and meta["version"] == 2 and meta["rate_hz"] == 10.0
    assert meta["frames"]["world"] == "odom" and meta["frames"]["robot"] == "base_footprint"
    assert meta["sources"] == [str(saved.parent / "s.bag")] and meta["pedsimkit_version"]
    assert meta["map"] == {"size": 48, "resolution": 0.125, "center": [0.0, 0.0], "orientation": "forward-up"}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"ped_map": None}, "bad.npz: missing key 'ped_map'"),
        ({"goal": np.zeros((3, 3))}, "bad.npz: goal: expected dtype float32, got float64"),
        (
            {"sensor_map": lambda a: a[..., :47]},
            "bad.npz: sensor_map: axis W has 47 entries but other keys have 48",
        ),
        (
            {"track_ids": lambda a: a[:, :2]},
            "bad.npz: track_positions: axis P has 3 entries but other keys have 2",
        ),
        ({"robot_pose": np.zeros((2,))}, "bad.npz: robot_pose: expected shape (T, 3), got (2,)"),
        ({"meta": np.array("not json")}, "bad.npz: meta: invalid JSON"),
        ({"meta": None}, "bad.npz: missing key 'meta'"),
    ],
)
def test_invalid_files_name_file_and_key(saved: Path, tmp_path: Path, change: dict, message: str) -> None:
    bad = _rewrite(saved, tmp_path / "bad.npz", **change)
    with pytest.raises(DataError, match=re.escape(message)):
        load_dataset(bad)


def test_newer_version_and_non_npz(saved: Path, tmp_path: Path) -> None:
    meta = json.loads(str(np.load(saved)["meta"]))
    meta["version"] = 99
    bad = _rewrite(saved, tmp_path / "bad.npz", meta=np.array(json.dumps(meta)))
    with pytest.raises(DataError, match=re.escape("dataset version 99 is newer than this pedsimkit reads (2)")):
        load_dataset(bad)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(DataError, match=re.escape(f"{junk}: not a readable .npz dataset")):
        load_dataset(junk)
    with pytest.raises(DataError, match=re.escape(f"{tmp_path / 'none.npz'}: no such dataset file")):
        load_dataset(tmp_path / "none.npz")


def test_save_is_atomic(saved: Path, tmp_path: Path) -> None:
    d = load_dataset(saved)
    target = tmp_path / "d.npz"
    target.write_bytes(b"previous")
    d.goal = d.goal.astype(np.float64)  # invalid: save must refuse before touching the target
    with pytest.raises(DataError, match="goal: expected dtype float32"):
        d.save(target)
    assert target.read_bytes() == b"previous" and list(tmp_path.iterdir()) == [target]


def test_a_write_failing_midway_leaves_the_old_file(saved: Path, tmp_path: Path, monkeypatch) -> None:
    d = load_dataset(saved)
    target = tmp_path / "d.npz"
    target.write_bytes(b"previous")

    def broken_savez(handle, **arrays) -> None:
        handle.write(b"PK\x03\x04 half a zip")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", broken_savez)
    # The OS error becomes a one-line pedsimkit error naming the file (no traceback from the CLI).
    with pytest.raises(PedsimkitError, match=re.escape(f"{target}: cannot write: disk full")):
        d.save(target)
    assert target.read_bytes() == b"previous" and list(tmp_path.iterdir()) == [target]


def test_saved_compressed_and_a_version_1_file_loads_without_laser_points(saved: Path, tmp_path: Path) -> None:
    with zipfile.ZipFile(saved) as archive:
        assert {info.compress_type for info in archive.infolist()} == {zipfile.ZIP_DEFLATED}
    meta = json.loads(str(np.load(saved)["meta"]))
    meta["version"] = 1
    old = _rewrite(saved, tmp_path / "v1.npz", laser_points=None, meta=np.array(json.dumps(meta)))
    d = load_dataset(old)
    assert DATASET_VERSION == 2 and d.laser_points.shape == (len(d), 0, 2)
    bad = _rewrite(saved, tmp_path / "bad.npz", laser_points=lambda a: a.astype(np.float64))
    with pytest.raises(DataError, match=re.escape("bad.npz: laser_points: expected dtype float32, got float64")):
        load_dataset(bad)
