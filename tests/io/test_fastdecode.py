"""The vectorised SPENCER decoder agrees with rosbags' generic deserialiser, byte layout by byte layout."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from testsupport.bags import spencer_texts, write_scenario

import pedsimkit.io._bagreader as bagreader
from pedsimkit.io import ImportOptions, import_bag
from pedsimkit.io._fastdecode import spencer_tracks_cdr, spencer_tracks_ros1
from pedsimkit.io._msgdefs import TRACKED_PERSON, TRACKED_PERSONS, builtin_typestore


def _message(ros2: bool, count: int, frame: str, seed: int) -> tuple[object, list]:
    store = builtin_typestore(ros2)
    T = store.types
    rng = np.random.default_rng(seed)
    v3 = T["geometry_msgs/msg/Vector3"]
    tracks = [
        T[TRACKED_PERSON](
            track_id=int(rng.integers(0, 2**62)), is_occluded=bool(rng.integers(2)), is_matched=True,
            detection_id=9,
            age=T["builtin_interfaces/msg/Duration"](sec=2, nanosec=5),
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=rng.normal(), y=rng.normal(), z=0.5),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                ),
                covariance=rng.normal(size=36),
            ),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=v3(x=rng.normal(), y=rng.normal(), z=0.0),
                                                   angular=v3(x=0.0, y=0.0, z=0.1)),
                covariance=rng.normal(size=36),
            ),
        )
        for _ in range(count)
    ]  # fmt: skip
    stamp = T["builtin_interfaces/msg/Time"](sec=1_400_000_123, nanosec=456_789)
    header = T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame, **({} if ros2 else {"seq": 3}))
    return T[TRACKED_PERSONS](header=header, tracks=tracks), tracks


@pytest.mark.parametrize("ros2", [False, True])
@pytest.mark.parametrize(("count", "frame"), [(0, "odom"), (1, "odom"), (4, "o"), (7, "wörld_frame")])
def test_fast_decode_matches_the_fields(ros2: bool, count: int, frame: str) -> None:
    msg, tracks = _message(ros2, count, frame, seed=count)
    store = builtin_typestore(ros2)
    raw = bytes(store.serialize_cdr(msg, TRACKED_PERSONS) if ros2 else store.serialize_ros1(msg, TRACKED_PERSONS))
    got = spencer_tracks_cdr(raw) if ros2 else spencer_tracks_ros1(raw)
    assert got.frame_id == frame and got.stamp_ns == 1_400_000_123 * 10**9 + 456_789
    np.testing.assert_array_equal(got.ids, [t.track_id for t in tracks])
    np.testing.assert_array_equal(got.occluded, [t.is_occluded for t in tracks])
    want_p = np.array([[t.pose.pose.position.x, t.pose.pose.position.y] for t in tracks]).reshape(-1, 2)
    want_v = np.array([[t.twist.twist.linear.x, t.twist.twist.linear.y] for t in tracks]).reshape(-1, 2)
    np.testing.assert_array_equal(got.positions, want_p)
    np.testing.assert_array_equal(got.velocities, want_v)
    with pytest.raises(ValueError, match="size mismatch"):
        (spencer_tracks_cdr if ros2 else spencer_tracks_ros1)(raw + b"\x00" * 8)


@pytest.mark.parametrize("fmt", ["ros1", "mcap"])
def test_import_is_identical_with_and_without_the_fast_path(tmp_path: Path, fmt: str, monkeypatch) -> None:
    path = tmp_path / ("s.bag" if fmt == "ros1" else "s")
    write_scenario(path, fmt, spencer_texts(None))
    fast = import_bag([path], ImportOptions(rate_hz=0)).dataset
    with bagreader.Bag([path]) as bag:
        assert all(bag._plans[id(c)].decoder.fast for c in bag.connections if c.msgtype == TRACKED_PERSONS)
    monkeypatch.setattr(bagreader, "_SPENCER_LAYOUT", ())
    slow = import_bag([path], ImportOptions(rate_hz=0)).dataset
    for key, value in fast.arrays().items():
        np.testing.assert_array_equal(getattr(slow, key), value, err_msg=key)
