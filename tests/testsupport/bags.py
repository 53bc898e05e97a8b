"""Bags for the io tests, written with rosbags directly (not through pedsimkit's writer), plus ground truth.

The scenario: a robot driving a straight line while turning at a constant rate, seen through
``/tf`` (30 Hz), with a latched ``/tf_static`` laser mount, SPENCER tracks at 15 Hz in ``odom``
(header stamps between the tf samples, record times a few ms later), one front laser at 15 Hz and
recorded ``/cmd_vel`` commands. Everything moves linearly in time, so interpolating the recorded
samples is exact and the expected maps follow from closed-form poses.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from pedsimkit.io._msgdefs import DEFINITIONS

TP = "spencer_tracking_msgs/msg/TrackedPersons"
TP1 = "spencer_tracking_msgs/msg/TrackedPerson"
TF = "tf2_msgs/msg/TFMessage"
SCAN = "sensor_msgs/msg/LaserScan"
TWIST = "geometry_msgs/msg/Twist"
TRACKS_TOPIC = "/spencer/perception/tracked_persons"
FRONT = "/spencer/sensors/laser_front/echo0"
SPENCER_MD5 = "21c0b1a57c4933e68f39aa3802861828"
T0_NS = 1_400_000_000 * 10**9


def spencer_texts(shared: Path | None) -> dict[str, str]:
    """TrackedPerson(s) .msg texts: the real files when ``shared`` is given, else pedsimkit's copies."""
    if shared is None:
        return {TP1: DEFINITIONS[TP1], TP: DEFINITIONS[TP]}
    folder = shared / "spencer_tracking_msgs"
    return {TP1: (folder / "TrackedPerson.msg").read_text(), TP: (folder / "TrackedPersons.msg").read_text()}


def typestore(ros2: bool, texts: dict[str, str]) -> Typestore:
    store = get_typestore(Stores.ROS2_HUMBLE if ros2 else Stores.ROS1_NOETIC)
    for name in (TP1, TP):
        store.register(get_types_from_msg(texts[name], name))
    if TF not in store.fielddefs:  # ROS1_NOETIC has no tf2_msgs
        store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms\n", TF))
    return store


@dataclass(frozen=True)
class Scenario:
    """Closed-form motion of the robot and three pedestrians (all in ``odom``)."""

    p0: tuple[float, float] = (1.0, -0.5)
    v: tuple[float, float] = (0.4, 0.3)  # m/s, world frame
    yaw0: float = 0.3
    w: float = 0.25  # rad/s
    duration: float = 3.0
    mount: tuple[float, float, float] = (0.2, 0.05, np.pi / 2)  # laser in base_footprint: x, y, yaw
    ped_start: tuple[tuple[float, float], ...] = ((2.3, 0.6), (0.1, -1.7), (2.6, -1.9))
    ped_vel: tuple[tuple[float, float], ...] = ((-0.3, 0.1), (0.35, 0.2), (0.0, 0.45))
    ped_ids: tuple[int, ...] = (4, 11, 27)
    late_id: int = 27  # appears only after 1.5 s
    occluded_id: int = 11  # flagged occluded after 2 s

    def robot(self, t: np.ndarray) -> np.ndarray:
        """(K, 3) x, y, yaw at times t (s since start)."""
        t = np.asarray(t, np.float64)
        return np.column_stack([self.p0[0] + self.v[0] * t, self.p0[1] + self.v[1] * t, self.yaw0 + self.w * t])

    def peds(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """ids (P,), positions (P, 2), velocities (P, 2), occluded (P,) present at time t."""
        start, vel = np.asarray(self.ped_start), np.asarray(self.ped_vel)
        ids = np.asarray(self.ped_ids)
        present = (ids != self.late_id) | (t >= 1.5)
        occluded = (ids == self.occluded_id) & (t >= 2.0)
        return ids[present], (start + vel * t)[present], vel[present], occluded[present]

    def scan_ranges(self, k: int) -> np.ndarray:
        """(90,) ranges of scan k: a few returns, the rest inf, plus invalid readings."""
        r = np.full(90, np.inf, np.float32)
        beams = np.array([3, 17, 30, 44, 58, 71, 86])
        r[beams] = (0.6 + 0.37 * ((beams + k) % 7)).astype(np.float32)
        r[10] = 0.01  # below range_min
        r[20] = 40.0  # above range_max
        r[25] = np.nan
        return r


SCAN_ANGLE_MIN = -np.pi / 2
SCAN_INC = np.pi / 89
SCAN_RANGE_MIN, SCAN_RANGE_MAX = 0.05, 25.0


def _stamp(store: Typestore, ros2: bool, t_ns: int, frame: str, seq: int) -> object:
    T = store.types
    stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    if ros2:
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)
    return T["std_msgs/msg/Header"](seq=seq, stamp=stamp, frame_id=frame)


def _tf_msg(store: Typestore, ros2: bool, t_ns: int, parent: str, child: str, xyz, yaw: float) -> object:
    T = store.types
    return T[TF](
        transforms=[
            T["geometry_msgs/msg/TransformStamped"](
                header=_stamp(store, ros2, t_ns, parent, 0),
                child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=np.sin(yaw / 2), w=np.cos(yaw / 2)),
                ),
            )
        ]
    )


def _tracks_msg(store: Typestore, ros2: bool, t_ns: int, seq: int, ids, pos, vel, occ) -> object:
    T = store.types
    z36 = np.zeros(36)
    V3, P = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Point"]
    tracks = [
        T[TP1](
            track_id=int(i),
            is_occluded=bool(o),
            is_matched=not bool(o),
            detection_id=0,
            age=T["builtin_interfaces/msg/Duration"](sec=1, nanosec=0),
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](
                    position=P(x=float(p[0]), y=float(p[1]), z=0.0),
                    orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
                ),
                covariance=z36,
            ),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](
                    linear=V3(x=float(v[0]), y=float(v[1]), z=0.0), angular=V3(x=0.0, y=0.0, z=0.0)
                ),
                covariance=z36,
            ),
        )
        for i, p, v, o in zip(ids, pos, vel, occ, strict=True)
    ]
    return T[TP](header=_stamp(store, ros2, t_ns, "odom", seq), tracks=tracks)


def write_scenario(
    path: Path,
    fmt: str,
    texts: dict[str, str],
    sc: Scenario = Scenario(),
    slash_frames: bool = False,
    base: str = "base_footprint",
    static: bool = True,
    track_shift_ns: dict[int, int] | None = None,
    tf_until: float | None = None,
) -> None:
    """Write the scenario bag (``fmt``: ros1, sqlite3 or mcap) with rosbags' own writers.

    Args:
        slash_frames: write frame ids with a leading '/' (ROS1 tf style).
        base: the robot frame id on /tf.
        static: write the laser mount on /tf_static.
        track_shift_ns: track message index -> offset added to its header stamp (time going backwards).
        tf_until: write /tf only up to this time, s.
    """
    ros2 = fmt != "ros1"
    store = typestore(ros2, texts)
    ser = store.serialize_cdr if ros2 else store.serialize_ros1
    odom, base_id = ("/odom", "/" + base) if slash_frames else ("odom", base)
    if ros2:
        plugin = StoragePlugin.SQLITE3 if fmt == "sqlite3" else StoragePlugin.MCAP
        writer: Writer1 | Writer2 = Writer2(path, version=9, storage_plugin=plugin)
    else:
        writer = Writer1(path)
    T = store.types
    with writer:
        extra = {} if ros2 else {"latching": 1}
        c_static = writer.add_connection("/tf_static", TF, typestore=store, **extra)
        c_tf = writer.add_connection("/tf", TF, typestore=store)
        c_tr = writer.add_connection(TRACKS_TOPIC, TP, typestore=store)
        c_scan = writer.add_connection(FRONT, SCAN, typestore=store)
        c_cmd = writer.add_connection("/cmd_vel", TWIST, typestore=store)
        mx, my, myaw = sc.mount
        laser_id = "/laser_front_link" if slash_frames else "laser_front_link"
        if static:
            mount = _tf_msg(store, ros2, T0_NS, base_id, laser_id, (mx, my, 0.3), myaw)
            writer.write(c_static, T0_NS, ser(mount, TF))
        for k in range(int(sc.duration * 30) + 1):
            if tf_until is not None and k / 30 > tf_until:
                break
            t_ns = T0_NS + round(k * 1e9 / 30)
            x, y, yaw = sc.robot(np.array([k / 30]))[0]
            writer.write(c_tf, t_ns + 2_000_000, ser(_tf_msg(store, ros2, t_ns, odom, base_id, (x, y, 0.0), yaw), TF))
        for k in range(int(sc.duration * 10) + 1):
            t_ns = T0_NS + round(k * 1e8)
            v, w = (0.4, 0.1) if k < 15 else (0.2, -0.1)
            V3 = T["geometry_msgs/msg/Vector3"]
            writer.write(c_cmd, t_ns, ser(T[TWIST](linear=V3(x=v, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=w)), TWIST))
        for k in range(int((sc.duration - 0.1) * 15) + 1):
            t_scan = T0_NS + round(k * 1e9 / 15)
            scan = T[SCAN](
                header=_stamp(store, ros2, t_scan, "laser_front_link", k),
                angle_min=SCAN_ANGLE_MIN,
                angle_max=SCAN_ANGLE_MIN + 89 * SCAN_INC,
                angle_increment=SCAN_INC,
                time_increment=0.0,
                scan_time=1 / 15,
                range_min=SCAN_RANGE_MIN,
                range_max=SCAN_RANGE_MAX,
                ranges=sc.scan_ranges(k),
                intensities=np.zeros(0, np.float32),
            )
            writer.write(c_scan, t_scan + 5_000_000, ser(scan, SCAN))
            t_tr = t_scan + 33_000_000  # tracks 33 ms after each scan, between tf samples
            ids, pos, vel, occ = sc.peds((t_tr - T0_NS) * 1e-9)
            stamp = t_tr + (track_shift_ns or {}).get(k, 0)  # the record time keeps its order
            writer.write(c_tr, t_tr + 8_000_000, ser(_tracks_msg(store, ros2, stamp, k, ids, pos, vel, occ), TP))


def expected_scan_points(sc: Scenario, k: int, robot_at_frame: np.ndarray) -> np.ndarray:
    """(V, 2) robot-frame points of scan k's valid returns seen from the robot pose at the frame time."""
    r = sc.scan_ranges(k).astype(np.float64)
    a = SCAN_ANGLE_MIN + SCAN_INC * np.arange(len(r))
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(r) & (r >= SCAN_RANGE_MIN) & (r <= SCAN_RANGE_MAX)
    local = np.column_stack([r[ok] * np.cos(a[ok]), r[ok] * np.sin(a[ok])])
    mx, my, myaw = sc.mount
    in_base = local @ rot(myaw).T + [mx, my]
    x, y, yaw = sc.robot(np.array([k / 15]))[0]
    world = in_base @ rot(yaw).T + [x, y]
    return to_robot(world, robot_at_frame)


def rot(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def to_robot(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """p_r = R(-yaw) (p - t), written out (the notes' formula), for (..., 2) points."""
    return (np.asarray(points) - pose[:2]) @ rot(pose[2])
