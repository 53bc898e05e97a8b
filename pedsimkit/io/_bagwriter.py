"""Write SPENCER-format recordings (ROS1 ``.bag``, ROS2 sqlite3 or mcap) with rosbags.

The layout is the one a SPENCER robot records: ``spencer_tracking_msgs/TrackedPersons`` on
``/spencer/perception/tracked_persons`` in frame ``odom``, the robot pose as the tf
``odom -> base_footprint`` on ``/tf``, sensor mounts on ``/tf_static`` (latched), laser scans as
``sensor_msgs/LaserScan``. ROS1 bags carry the genmsg full text of TrackedPersons with its real md5
(21c0b1a57c4933e68f39aa3802861828), exactly as ``rosbag record`` writes it; ROS2 bags carry the same
types as ``ros2msg`` definitions with their RIHS01 hashes.

Output is atomic: the bag is written inside a temporary sibling directory and renamed into place
only once it is complete.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike
from rosbags.interfaces import Connection
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2

from pedsimkit._atomic import BAG_MARKER, check_replaceable
from pedsimkit.errors import ConfigError, DataError
from pedsimkit.io._msgdefs import GENMSG_MD5, TF_MESSAGE, TRACKED_PERSONS, builtin_typestore, genmsg_full_text

__all__ = ["EGO_TOPIC", "SPENCER_TRACKS_TOPIC", "BagFormat", "SpencerBagWriter", "bag_format_for"]

BagFormat = Literal["ros1", "sqlite3", "mcap"]
SPENCER_TRACKS_TOPIC = "/spencer/perception/tracked_persons"
EGO_TOPIC = "/pedsimkit/ego"
"""``std_msgs/String`` with a JSON object saying what the robot of a converted recording is
(``{"kind": "virtual-robot" | "path-follower" | "pedestrian", ...}``); ``import-bag`` keeps it in
``meta["ego"]``, and ``validate`` drops the command agreement of a synthetic robot."""

_UNSET_VARIANCE = 999999.0  # SPENCER: "unset dimensions have a variance > 99999"


def bag_format_for(path: Path, fmt: str | None) -> BagFormat:
    """The storage of an output: ``fmt`` if given, else by suffix (.bag, .db3, .mcap; a directory: mcap)."""
    if fmt:
        if fmt not in ("ros1", "sqlite3", "mcap"):
            raise ConfigError(f"format: expected ros1, sqlite3 or mcap, got {fmt!r}")
        if (fmt == "ros1") != (path.suffix == ".bag"):
            raise ConfigError(f"{path}: a {fmt} bag {'needs' if fmt == 'ros1' else 'cannot have'} the suffix .bag")
        return fmt  # type: ignore[return-value]  # checked against the literal values above
    return {".bag": "ros1", ".db3": "sqlite3"}.get(path.suffix, "mcap")  # type: ignore[return-value]  # every value is one of the Literal's


def _covariance(variances: tuple[float, ...]) -> np.ndarray:
    return np.diag(np.asarray(variances, dtype=np.float64)).reshape(36)


class SpencerBagWriter:
    """``with SpencerBagWriter(path, "mcap") as w: w.tracked_persons(...); w.transform(...)``.

    Times are ``int`` nanoseconds. The record time of a message is its header stamp unless
    ``record_ns`` is given (real recorders add a few ms of latency).

    Args:
        path: output; ``.bag`` for ROS1, a directory (rosbag2 layout) or a bare ``.db3`` / ``.mcap`` file.
        fmt: ``"ros1"``, ``"sqlite3"`` or ``"mcap"``; from the suffix when None.
        overwrite: replace an existing output (otherwise ConfigError).
    """

    def __init__(self, path: str | Path, fmt: str | None = None, overwrite: bool = False) -> None:
        self.path = Path(path)
        self.format: BagFormat = bag_format_for(self.path, fmt)
        self.ros2 = self.format != "ros1"
        if self.path.exists() and not overwrite:
            raise ConfigError(f"{self.path} exists already (pass --overwrite to replace it)")
        check_replaceable(self.path)  # never a directory pedsimkit did not write, even with overwrite
        if not self.path.parent.is_dir():
            raise ConfigError(f"{self.path}: the directory {self.path.parent} does not exist")
        self.store = builtin_typestore(self.ros2)
        self._types = self.store.types
        self._tmpdir: Path | None = None
        self._writer: Writer1 | Writer2 | None = None
        self._conns: dict[str, Connection] = {}
        self._seq: dict[str, int] = {}
        self.counts: dict[str, int] = {}

    # -- lifecycle -----------------------------------------------------------------------------
    def __enter__(self) -> SpencerBagWriter:
        self._tmpdir = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent))
        inner = self._tmpdir / (self.path.stem if self.path.suffix in (".db3", ".mcap") else self.path.name)
        if self.format == "ros1":
            self._writer = Writer1(inner)
        else:
            plugin = StoragePlugin.SQLITE3 if self.format == "sqlite3" else StoragePlugin.MCAP
            self._writer = Writer2(inner, version=9, storage_plugin=plugin)
        self._writer.open()
        if isinstance(self._writer, Writer2):  # the mark check_replaceable looks for before replacing a directory
            self._writer.set_custom_data(BAG_MARKER, "SpencerBagWriter")
        self._inner = inner
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        assert self._tmpdir is not None and self._writer is not None
        try:
            self._writer.close()
            if exc_type is None:
                self._publish()
        finally:
            shutil.rmtree(self._tmpdir, ignore_errors=True)

    def _publish(self) -> None:
        """Move the finished bag into place (the bare storage file for a .db3/.mcap path)."""
        source = self._inner
        if self.path.suffix in (".db3", ".mcap"):
            source = self._inner / f"{self._inner.name}{self.path.suffix}"
        if self.path.is_dir():
            shutil.rmtree(self.path)
        elif self.path.exists():
            self.path.unlink()
        os.replace(source, self.path)

    # -- connections ---------------------------------------------------------------------------
    def _connection(self, topic: str, msgtype: str, latching: bool = False) -> Connection:
        if topic in self._conns:
            return self._conns[topic]
        w = self._writer
        if w is None:
            raise DataError(f"{self.path}: the writer is not open (use it in a with block)")
        if isinstance(w, Writer1):
            kwargs: dict[str, Any] = {"latching": 1 if latching else None}
            if msgtype == TRACKED_PERSONS:
                # The genmsg text and md5 rosbag record would store, not rosbags' comment-free one.
                kwargs.update(msgdef=genmsg_full_text(msgtype), md5sum=GENMSG_MD5[msgtype])
            else:
                kwargs["typestore"] = self.store
            conn = w.add_connection(topic, msgtype, **kwargs)
        else:
            conn = w.add_connection(topic, msgtype, typestore=self.store)
        self._conns[topic] = conn
        return conn

    def _header(self, topic: str, stamp_ns: int, frame_id: str) -> Any:
        T = self._types
        stamp = T["builtin_interfaces/msg/Time"](sec=int(stamp_ns // 10**9), nanosec=int(stamp_ns % 10**9))
        if self.ros2:
            return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame_id)
        seq = self._seq.get(topic, 0)
        self._seq[topic] = seq + 1
        return T["std_msgs/msg/Header"](seq=seq, stamp=stamp, frame_id=frame_id)

    def write(self, topic: str, msgtype: str, record_ns: int, message: Any, latching: bool = False) -> None:
        """Serialise and write one message object of ``msgtype`` (types from :attr:`store`)."""
        conn = self._connection(topic, msgtype, latching)
        raw = self.store.serialize_cdr(message, msgtype) if self.ros2 else self.store.serialize_ros1(message, msgtype)
        assert self._writer is not None
        self._writer.write(conn, int(record_ns), raw)
        self.counts[topic] = self.counts.get(topic, 0) + 1

    # -- message helpers -----------------------------------------------------------------------
    def _vector3(self, x: float, y: float, z: float = 0.0) -> Any:
        return self._types["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=float(z))

    def _quaternion(self, yaw: float) -> Any:
        return self._types["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=float(np.sin(0.5 * yaw)), w=float(np.cos(0.5 * yaw))
        )

    def tracked_persons(
        self,
        stamp_ns: int,
        track_ids: ArrayLike,
        positions: ArrayLike,
        velocities: ArrayLike,
        *,
        frame_id: str = "odom",
        occluded: ArrayLike | None = None,
        topic: str = SPENCER_TRACKS_TOPIC,
        record_ns: int | None = None,
    ) -> None:
        """One ``TrackedPersons`` message.

        Args:
            stamp_ns: header stamp, ns.
            track_ids: (P,) non-negative int track ids.
            positions: (P, 2) m, in ``frame_id``.
            velocities: (P, 2) m/s, in ``frame_id``.
            occluded: (P,) bool; default none occluded.
        """
        T = self._types
        ids = np.asarray(track_ids, dtype=np.int64).reshape(-1)
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        vel = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
        occ = np.zeros(len(ids), bool) if occluded is None else np.asarray(occluded, bool).reshape(-1)
        pose_cov = _covariance((0.01, 0.01, _UNSET_VARIANCE, _UNSET_VARIANCE, _UNSET_VARIANCE, _UNSET_VARIANCE))
        twist_cov = _covariance((0.04, 0.04, _UNSET_VARIANCE, _UNSET_VARIANCE, _UNSET_VARIANCE, _UNSET_VARIANCE))
        tracks = []
        for k in range(len(ids)):
            yaw = float(np.arctan2(vel[k, 1], vel[k, 0]))
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=float(pos[k, 0]), y=float(pos[k, 1]), z=0.0),
                orientation=self._quaternion(yaw),
            )
            twist = T["geometry_msgs/msg/Twist"](
                linear=self._vector3(vel[k, 0], vel[k, 1]), angular=self._vector3(0, 0)
            )
            tracks.append(
                T[TRACKED_PERSONS.replace("TrackedPersons", "TrackedPerson")](
                    track_id=int(ids[k]),
                    is_occluded=bool(occ[k]),
                    is_matched=not bool(occ[k]),
                    detection_id=int(ids[k]),
                    age=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=pose_cov),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=twist_cov),
                )
            )
        msg = T[TRACKED_PERSONS](header=self._header(topic, stamp_ns, frame_id), tracks=tracks)
        self.write(topic, TRACKED_PERSONS, stamp_ns if record_ns is None else record_ns, msg)

    def transform(
        self,
        stamp_ns: int,
        parent: str,
        child: str,
        xyz: ArrayLike,
        yaw: float = 0.0,
        *,
        static: bool = False,
        record_ns: int | None = None,
    ) -> None:
        """One transform on ``/tf`` (or ``/tf_static``, latched): the pose of ``child`` in ``parent``.

        Args:
            xyz: (2,) or (3,) m, translation in ``parent``.
            yaw: rad, rotation about z.
        """
        T = self._types
        t = np.zeros(3)
        t[: len(np.asarray(xyz).reshape(-1))] = np.asarray(xyz, dtype=np.float64).reshape(-1)
        topic = "/tf_static" if static else "/tf"
        stamped = T["geometry_msgs/msg/TransformStamped"](
            header=self._header(topic, stamp_ns, parent),
            child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](translation=self._vector3(*t), rotation=self._quaternion(yaw)),
        )
        msg = T[TF_MESSAGE](transforms=[stamped])
        self.write(topic, TF_MESSAGE, stamp_ns if record_ns is None else record_ns, msg, latching=static)

    def laser_scan(
        self,
        topic: str,
        stamp_ns: int,
        frame_id: str,
        ranges: ArrayLike,
        *,
        angle_min: float,
        angle_increment: float,
        range_min: float = 0.05,
        range_max: float = 25.0,
        scan_time: float = 0.0,
        record_ns: int | None = None,
    ) -> None:
        """One ``sensor_msgs/LaserScan``; ``ranges`` (B,) m (inf or NaN: no return)."""
        r = np.asarray(ranges, dtype=np.float32).reshape(-1)
        msg = self._types["sensor_msgs/msg/LaserScan"](
            header=self._header(topic, stamp_ns, frame_id),
            angle_min=float(angle_min),
            angle_max=float(angle_min + angle_increment * (len(r) - 1)),
            angle_increment=float(angle_increment),
            time_increment=0.0,
            scan_time=float(scan_time),
            range_min=float(range_min),
            range_max=float(range_max),
            ranges=r,
            intensities=np.zeros(0, np.float32),
        )
        self.write(topic, "sensor_msgs/msg/LaserScan", stamp_ns if record_ns is None else record_ns, msg)

    def twist(self, topic: str, record_ns: int, v: float, w: float) -> None:
        """One ``geometry_msgs/Twist`` command (no header): ``v`` m/s forward, ``w`` rad/s."""
        T = self._types
        msg = T["geometry_msgs/msg/Twist"](linear=self._vector3(v, 0.0), angular=self._vector3(0.0, 0.0, w))
        self.write(topic, "geometry_msgs/msg/Twist", record_ns, msg)

    def text(self, topic: str, record_ns: int, text: str) -> None:
        """One latched ``std_msgs/String`` (e.g. :data:`EGO_TOPIC`, what made a converted recording)."""
        msg = self._types["std_msgs/msg/String"](data=text)
        self.write(topic, "std_msgs/msg/String", record_ns, msg, latching=True)

    def odometry(
        self, topic: str, stamp_ns: int, frame_id: str, child: str, pose: ArrayLike, v: float, w: float
    ) -> None:
        """One ``nav_msgs/Odometry``: ``pose`` (x m, y m, yaw rad) in ``frame_id``; twist in ``child``."""
        T = self._types
        x, y, yaw = (float(a) for a in np.asarray(pose, dtype=np.float64).reshape(3))
        msg = T["nav_msgs/msg/Odometry"](
            header=self._header(topic, stamp_ns, frame_id),
            child_frame_id=child,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=self._quaternion(yaw)
                ),
                covariance=np.zeros(36),
            ),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=self._vector3(v, 0.0), angular=self._vector3(0.0, 0.0, w)),
                covariance=np.zeros(36),
            ),
        )
        self.write(topic, "nav_msgs/msg/Odometry", stamp_ns, msg)
