"""Bad recordings: one-line DataErrors naming bag and topic, or warnings with counts; no partial output."""

from __future__ import annotations

import re
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag1 import Writer as Writer1
from rosbags.typesys import Stores, get_typestore
from testsupport.bags import TP, TRACKS_TOPIC, Scenario, expected_scan_points, spencer_texts, write_scenario

from pedsimkit.errors import ConfigError, DataError
from pedsimkit.io import ImportOptions, import_bag, list_topics
from pedsimkit.io._msgdefs import GENMSG_MD5
from pedsimkit.sensors.maps import rasterize_sensor_map

TEXTS = spencer_texts(None)


@pytest.fixture(scope="module")
def ros1_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("bags") / "good.bag"
    write_scenario(path, "ros1", TEXTS)
    return path


def _copy_bag(src: Path, dst: Path, compress: bool = False, blank_definition_of: str = "", md5: str = "") -> Path:
    """Copy a ROS1 bag message by message (notes snippet D), optionally LZ4 or with one definition blanked."""
    w = Writer1(dst)
    if compress:
        w.set_compression(Writer1.CompressionFormat.LZ4)
    with Reader1(src) as r, w:
        out = {}
        for c in r.connections:
            blank = c.topic == blank_definition_of
            out[c.id] = w.add_connection(
                c.topic,
                c.msgtype,
                msgdef="" if blank else c.msgdef.data,
                md5sum=md5 if blank and md5 else c.digest,
                callerid=c.ext.callerid,
                latching=c.ext.latching,
            )
        for c, t, raw in r.messages():
            w.write(out[c.id], t, raw)
    return dst


def _flip(data: bytes, at: int, count: int = 64) -> bytes:
    b = bytearray(data)
    b[at : at + count] = bytes(x ^ 0xFF for x in b[at : at + count])
    return bytes(b)


def _assert_cli_fails_cleanly(cli, tmp_path: Path, *args: str, expect: str) -> None:
    out = tmp_path / "out" / "d.npz"
    out.parent.mkdir(exist_ok=True)
    result = cli("import-bag", *args, "--out", str(out))
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and expect in lines[0], result.stderr
    assert "Traceback" not in result.stderr
    assert list(out.parent.iterdir()) == []  # no dataset, no temporary left behind


@pytest.mark.parametrize("fraction", [0.3, 0.6, 0.95])
def test_truncated_ros1_bag(ros1_bag: Path, tmp_path: Path, fraction: float) -> None:
    cut = tmp_path / "cut.bag"
    data = ros1_bag.read_bytes()
    cut.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(DataError, match=re.escape(f"{cut}: not a readable ROS1 bag: ReaderError")):
        import_bag([cut])


@pytest.mark.parametrize("fmt", ["mcap", "sqlite3"])
def test_truncated_ros2_bags(tmp_path: Path, fmt: str) -> None:
    folder = tmp_path / "bag"
    write_scenario(folder, fmt, TEXTS)
    storage = next(folder.glob("*.mcap" if fmt == "mcap" else "*.db3"))
    cut = tmp_path / f"cut{storage.suffix}"
    cut.write_bytes(storage.read_bytes()[: len(storage.read_bytes()) // 2])
    with pytest.raises(DataError, match=re.escape(f"{cut}: not a readable ROS2 bag: ReaderError")):
        import_bag([cut])


def test_corrupted_compressed_chunk(ros1_bag: Path, tmp_path: Path) -> None:
    packed = _copy_bag(ros1_bag, tmp_path / "lz4.bag", compress=True)
    broken = tmp_path / "broken.bag"
    broken.write_bytes(_flip(packed.read_bytes(), len(packed.read_bytes()) // 2))
    with pytest.raises(DataError, match=r"broken\.bag: unreadable after \d+ messages of .*/tf.*truncated or corrupted"):
        import_bag([broken])


def test_corrupted_message_is_skipped_with_a_count(ros1_bag: Path, tmp_path: Path) -> None:
    data = bytearray(ros1_bag.read_bytes())
    # The first TrackedPersons with two tracks: header frame "odom", then the uint32 track count.
    at = data.find(b"\x04\x00\x00\x00odom\x02\x00\x00\x00")
    assert at > 0
    data[at + 8 : at + 12] = b"\xff\xff\xff\x7f"
    broken = tmp_path / "flipped.bag"
    broken.write_bytes(bytes(data))
    result = import_bag([broken], ImportOptions(rate_hz=0))
    assert f"{broken}: {TRACKS_TOPIC}: skipped 1 of 44 messages that could not be decoded" in result.warnings
    assert len(result.dataset) == 43


def test_bag_without_the_needed_topics_lists_what_it_has(tmp_path: Path) -> None:
    store = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "chatter.bag"
    with Writer1(path) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        for k in range(3):
            w.write(
                conn,
                10**18 + k,
                store.serialize_ros1(store.types["std_msgs/msg/String"](data="hi"), "std_msgs/msg/String"),
            )
    with pytest.raises(DataError, match=re.escape("the bag has: /chatter (std_msgs/msg/String, 3)")):
        import_bag([path])
    with pytest.raises(
        DataError, match=re.escape(f"{path}: --tracks-topic: /chatter is std_msgs/msg/String, expected")
    ):
        import_bag([path], ImportOptions(tracks_topic="/chatter"))
    with pytest.raises(DataError, match=re.escape("--laser-topic: no topic '/scan'; the bag has: /chatter")):
        import_bag([path], ImportOptions(laser_topics=("/scan",)))


def test_unknown_type_without_definition(tmp_path: Path) -> None:
    path = tmp_path / "unknown.bag"
    with Writer1(path) as w:
        conn = w.add_connection("/crowd", "my_msgs/msg/Crowd", msgdef="", md5sum="0123456789abcdef0123456789abcdef")
        w.write(conn, 10**18, b"\x00\x00\x00\x00")
    topics, _ = list_topics([path])
    assert not topics[0].decodable
    assert topics[0].source == "unknown type: the bag carries no definition and pedsimkit knows none"


def test_empty_definition_falls_back_to_the_builtin_one(ros1_bag: Path, tmp_path: Path) -> None:
    blank = _copy_bag(ros1_bag, tmp_path / "blank.bag", blank_definition_of=TRACKS_TOPIC)
    with pytest.raises(AnyReaderError, match="hash mismatch"), AnyReader([blank]):  # why the fallback exists
        pass
    result = import_bag([blank], ImportOptions(rate_hz=0))
    expect = (
        f"{blank}: {TRACKS_TOPIC} ({TP}): definition missing or empty in the bag; "
        "decoding with pedsimkit's built-in definition"
    )
    assert expect in result.warnings
    good = import_bag([ros1_bag], ImportOptions(rate_hz=0)).dataset
    np.testing.assert_array_equal(result.dataset.ped_map, good.ped_map)


def test_empty_definition_with_an_unknown_hash_is_an_error(ros1_bag: Path, tmp_path: Path) -> None:
    blank = _copy_bag(ros1_bag, tmp_path / "variant.bag", blank_definition_of=TRACKS_TOPIC, md5="f" * 32)
    message = (
        f"{blank}: {TRACKS_TOPIC}: cannot decode {TP}: no definition in the bag; built-in hash "
        f"{GENMSG_MD5[TP]} differs from the bag's {'f' * 32}"
    )
    with pytest.raises(DataError, match=re.escape(message)):
        import_bag([blank])


def test_ros2_bag_without_definitions_uses_the_builtin_ones(tmp_path: Path) -> None:
    folder = tmp_path / "bag"
    write_scenario(folder, "sqlite3", TEXTS)
    db = next(folder.glob("*.db3"))
    with sqlite3.connect(db) as con:
        con.execute("DELETE FROM message_definitions")
    result = import_bag([db], ImportOptions(rate_hz=0))
    assert any("definition missing or empty" in w for w in result.warnings)
    assert result.dataset.track_mask.any()


def test_tf_chain_missing(tmp_path: Path) -> None:
    path = tmp_path / "base_link.bag"
    write_scenario(path, "ros1", TEXTS, base="base_link")
    message = (
        f"{path}: no transform chain from 'odom' to 'base_footprint' "
        "(the tf tree has base_link->laser_front_link (static), odom->base_link)"
    )
    with pytest.raises(DataError, match=re.escape(message)):
        import_bag([path])
    assert len(import_bag([path], ImportOptions(base_frame="base_link")).dataset) > 0


def test_laser_mount_missing_then_given(tmp_path: Path) -> None:
    path = tmp_path / "no_static.bag"
    write_scenario(path, "ros1", TEXTS, static=False)
    with pytest.raises(DataError, match=re.escape("no transform chain from 'odom' to 'laser_front_link'")) as info:
        import_bag([path])
    assert "--laser-mount" in str(info.value)
    sc = Scenario()
    mount = (sc.mount[0], sc.mount[1], float(np.rad2deg(sc.mount[2])))
    d = import_bag([path], ImportOptions(rate_hz=0, laser_mount=mount)).dataset
    pose = sc.robot(np.array([(d.stamp_ns[7] - 1_400_000_000 * 10**9) * 1e-9]))[0]
    points = expected_scan_points(sc, 7, pose)
    np.testing.assert_array_equal(
        d.sensor_map[7], rasterize_sensor_map(points[None], np.ones((1, len(points)), bool))[0]
    )


def test_time_going_backwards_is_skipped_with_a_count(tmp_path: Path) -> None:
    path = tmp_path / "backwards.bag"
    write_scenario(path, "ros1", TEXTS, track_shift_ns={20: -300_000_000, 30: -200_000_000})
    result = import_bag([path], ImportOptions(rate_hz=0))
    assert f"{path}: tracks: skipped 2 messages whose header stamps went backwards" in result.warnings
    assert len(result.dataset) == 42 and np.all(np.diff(result.dataset.time) > 0)


def test_frames_outside_the_tf_range_are_dropped(tmp_path: Path) -> None:
    path = tmp_path / "short_tf.bag"
    write_scenario(path, "ros1", TEXTS, tf_until=1.5)
    result = import_bag([path], ImportOptions(rate_hz=10))
    dropped = [w for w in result.warnings if "frames outside the time range of the robot pose" in w]
    assert len(dropped) == 1
    assert result.dataset.time[-1] <= 1.5 + 0.1


def test_cli_errors_are_one_line_and_leave_nothing(cli, ros1_bag: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.bag"
    cut.write_bytes(ros1_bag.read_bytes()[:5000])
    _assert_cli_fails_cleanly(cli, tmp_path, str(cut), expect="not a readable ROS1 bag")
    _assert_cli_fails_cleanly(cli, tmp_path, str(ros1_bag), "--base-frame", "base_link", expect="no transform chain")
    _assert_cli_fails_cleanly(cli, tmp_path, str(tmp_path / "missing.bag"), expect="no such file or directory")


def test_option_errors_name_the_field_and_its_range() -> None:
    with pytest.raises(ConfigError, match=re.escape("rate_hz: Input should be greater than or equal to 0 (got -1.0)")):
        ImportOptions(rate_hz=-1.0)
    with pytest.raises(ConfigError, match=re.escape("max_age_s: Input should be greater than 0 (got 0.0)")):
        ImportOptions(max_age_s=0.0)
    with pytest.raises(ConfigError, match=re.escape("rate_hz: Input should be a finite number (got nan)")):
        ImportOptions(rate_hz=float("nan"))
    with pytest.raises(ConfigError, match=re.escape("map_size: Input should be greater than 0 (got 0)")):
        ImportOptions(map_size=0)


def test_the_cli_names_the_flag_of_a_bad_option(cli, ros1_bag: Path, tmp_path: Path) -> None:
    for flag, value, expected in (
        ("--rate", "-1", "error: --rate: Input should be greater than or equal to 0 (got -1.0)"),
        ("--max-age", "0", "error: --max-age: Input should be greater than 0 (got 0.0)"),
        ("--odom-frame", "", "error: --odom-frame: String should have at least 1 character (got '')"),
        ("--footprint-radius", "-0.1", "error: --footprint-radius: Input should be greater than or equal to 0"),
    ):
        result = cli("import-bag", str(ros1_bag), "--out", str(tmp_path / "d.npz"), flag, value)
        assert result.returncode == 2 and result.stderr.startswith(expected), result.stderr
        assert not (tmp_path / "d.npz").exists()
