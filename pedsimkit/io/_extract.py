"""Decoded ROS messages -> columnar numpy logs, one per topic kind.

Each ``*Log`` collects messages with ``add(msg, record_ns)`` and turns them into arrays with
``finish()``; times are the header stamps (``int`` ns), falling back to the record time for
messages without a header (``geometry_msgs/Twist``). Messages whose stamps go backwards are
dropped and counted (``backwards``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit.io._fastdecode import TrackArrays
from pedsimkit.io._msgdefs import PEDSIM_AGENT_STATES, PEOPLE, TRACKED_PERSONS
from pedsimkit.io._tf import TransformBuffer, strip_frame

__all__ = [
    "CMD_TYPES",
    "LASER_TYPE",
    "ODOM_TYPE",
    "TF_TYPE",
    "TRACK_TYPES",
    "CommandLog",
    "OdometryLog",
    "ScanLog",
    "TrackLog",
    "add_tf_message",
    "stamp_ns",
]

TRACK_TYPES = (TRACKED_PERSONS, "pedsim_msgs/msg/TrackedPersons", PEDSIM_AGENT_STATES, PEOPLE)
"""Track message types in order of preference (pedsim's TrackedPersons copies SPENCER's layout)."""
LASER_TYPE = "sensor_msgs/msg/LaserScan"
ODOM_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"
CMD_TYPES = ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped")

_PEDSIM_ROBOT_TYPE = 2  # pedsim_msgs/AgentState.type of the robot itself


def stamp_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` -> int ns."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _keep_forward(stamps: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Mask of messages whose stamp is not older than an earlier one's (time going backwards)."""
    if stamps.size == 0:
        return np.ones(0, bool)
    running = np.maximum.accumulate(stamps)
    keep: NDArray[np.bool_] = stamps >= running
    return keep


@dataclass
class TrackLog:
    """Tracks of one topic.

    After :meth:`finish`: ``stamps`` (M,) int64 ns; rows grouped by message: ``starts`` (M + 1,)
    offsets; per row ``ids`` (Q,) int64, ``positions`` / ``velocities`` (Q, 2) m, m/s in the
    message frame ``frames[m]``, ``occluded`` (Q,) bool.
    """

    msgtype: str
    names: dict[str, int] = field(default_factory=dict)
    backwards: int = 0
    _stamps: list[int] = field(default_factory=list)
    _frames: list[str] = field(default_factory=list)
    _parts: list[TrackArrays] = field(default_factory=list)

    def _id(self, value: Any) -> int:
        """Integer track ids; string ids (people_msgs names, some pedsim forks) get stable numbers."""
        if isinstance(value, int | np.integer):
            return int(value) & 0x7FFFFFFFFFFFFFFF
        text = str(value)
        if text.isdigit():
            return int(text) & 0x7FFFFFFFFFFFFFFF
        return self.names.setdefault(text, 2**62 + len(self.names))

    def _rows(self, msg: Any) -> list[tuple[int, float, float, float, float, bool]]:
        """Generic path: one row per track of a decoded message object."""
        if self.msgtype == PEDSIM_AGENT_STATES:
            return [
                (
                    self._id(a.id),
                    a.pose.position.x,
                    a.pose.position.y,
                    a.twist.linear.x,
                    a.twist.linear.y,
                    False,
                )
                for a in msg.agent_states
                if str(a.type) != str(_PEDSIM_ROBOT_TYPE)  # pedsim lists the robot among its agents
            ]
        if self.msgtype == PEOPLE:
            return [
                (self._id(p.name), p.position.x, p.position.y, p.velocity.x, p.velocity.y, False) for p in msg.people
            ]
        return [  # SPENCER layout
            (self._id(tr.track_id), tr.pose.pose.position.x, tr.pose.pose.position.y,
             tr.twist.twist.linear.x, tr.twist.twist.linear.y, bool(tr.is_occluded))
            for tr in msg.tracks
        ]  # fmt: skip

    def add(self, msg: Any, record_ns: int) -> None:
        if not isinstance(msg, TrackArrays):  # the vectorised SPENCER decoder gives arrays already
            rows = self._rows(msg)
            table = np.asarray([r[1:5] for r in rows], np.float64).reshape(-1, 4)
            msg = TrackArrays(
                stamp_ns(msg.header.stamp),
                msg.header.frame_id,
                np.asarray([r[0] for r in rows], np.int64),
                table[:, :2],
                table[:, 2:],
                np.asarray([r[5] for r in rows], bool),
            )
        self._stamps.append(msg.stamp_ns)
        self._frames.append(strip_frame(msg.frame_id))
        self._parts.append(msg)

    def finish(self) -> None:
        stamps = np.asarray(self._stamps, np.int64)
        keep = _keep_forward(stamps)
        self.backwards = int((~keep).sum())
        parts = [p for p, k in zip(self._parts, keep, strict=True) if k]
        self.stamps = stamps[keep]
        self.frames = [f for f, k in zip(self._frames, keep, strict=True) if k]
        counts = np.asarray([len(p.ids) for p in parts], np.int64)
        self.starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.ids = np.concatenate([p.ids for p in parts]) if parts else np.zeros(0, np.int64)
        self.positions = np.concatenate([p.positions for p in parts]) if parts else np.zeros((0, 2))
        self.velocities = np.concatenate([p.velocities for p in parts]) if parts else np.zeros((0, 2))
        self.occluded = np.concatenate([p.occluded for p in parts]) if parts else np.zeros(0, bool)
        self._parts, self._stamps, self._frames = [], [], []


@dataclass
class ScanLog:
    """Scans of one LaserScan topic.

    After :meth:`finish`: ``stamps`` (M,) int64 ns, ``frame`` the laser frame id, ``ranges``
    (M, B) float32 m (NaN where a scan has fewer beams) and ``head`` (M, 4) float64 of
    angle_min rad, angle_increment rad, range_min m, range_max m; :meth:`points` gives end points.
    Ranges stay float32 (4 bytes a beam) so hour-long recordings fit in memory.
    """

    topic: str
    backwards: int = 0
    other_frames: set[str] = field(default_factory=set)
    _stamps: list[int] = field(default_factory=list)
    _frames: list[str] = field(default_factory=list)
    _scans: list[tuple[float, float, float, float, NDArray[np.float32]]] = field(default_factory=list)

    def add(self, msg: Any, record_ns: int) -> None:
        self._stamps.append(stamp_ns(msg.header.stamp))
        self._frames.append(strip_frame(msg.header.frame_id))
        ranges = np.asarray(msg.ranges, dtype=np.float32)
        self._scans.append((msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max, ranges))

    def finish(self) -> None:
        stamps = np.asarray(self._stamps, np.int64)
        keep = _keep_forward(stamps)
        self.backwards = int((~keep).sum())
        scans = [s for s, k in zip(self._scans, keep, strict=True) if k]
        frames = [f for f, k in zip(self._frames, keep, strict=True) if k]
        self.stamps = stamps[keep]
        self.frame = frames[0] if frames else ""
        self.other_frames = set(frames) - {self.frame}
        beams = max((len(s[4]) for s in scans), default=0)
        self.ranges = np.full((len(scans), beams), np.nan, np.float32)
        self.head = np.zeros((len(scans), 4))
        for m, (a0, inc, rmin, rmax, r) in enumerate(scans):  # one row copy per scan, beams vectorised
            self.ranges[m, : len(r)] = r
            self.head[m] = (a0, inc, rmin, rmax)
        self._scans, self._stamps, self._frames = [], [], []

    def points(self, rows: NDArray[np.int64]) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """End points (K, B, 2) float64 m in the laser frame of scans ``rows`` (K,), and valid (K, B)
        bool: finite and ``range_min <= r <= range_max`` (invalid points are at the origin)."""
        head = self.head[rows]
        ranges = self.ranges[rows].astype(np.float64)
        with np.errstate(invalid="ignore"):
            valid = np.isfinite(ranges) & (ranges >= head[:, 2:3]) & (ranges <= head[:, 3:4])
        angles = head[:, :1] + head[:, 1:2] * np.arange(ranges.shape[1])
        r = np.where(valid, ranges, 0.0)
        return np.stack([r * np.cos(angles), r * np.sin(angles)], axis=-1), valid


@dataclass
class OdometryLog:
    """``nav_msgs/Odometry``: ``stamps`` (M,), ``pose`` translation (M, 3) / rotation (M, 4) of the child
    frame in the header frame, ``twist`` (M, 2) v m/s, w rad/s in the child frame."""

    backwards: int = 0
    frame: str = ""
    child: str = ""
    _rows: list[tuple[int, float, float, float, float, float, float, float, float, float]] = field(default_factory=list)

    def add(self, msg: Any, record_ns: int) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        tw = msg.twist.twist
        self.frame = self.frame or strip_frame(msg.header.frame_id)
        self.child = self.child or strip_frame(msg.child_frame_id)
        self._rows.append((stamp_ns(msg.header.stamp), p.x, p.y, p.z, q.x, q.y, q.z, q.w, tw.linear.x, tw.angular.z))

    def finish(self) -> None:
        stamps = np.asarray([r[0] for r in self._rows], np.int64)
        table = np.asarray([r[1:] for r in self._rows], np.float64).reshape(-1, 9)
        keep = _keep_forward(stamps)
        self.backwards = int((~keep).sum())
        self.stamps, table = stamps[keep], table[keep]
        self.translation, self.rotation, self.twist = table[:, 0:3], table[:, 3:7], table[:, 7:9]


@dataclass
class CommandLog:
    """Velocity commands: ``stamps`` (M,) int64 ns and ``values`` (M, 2) v m/s, w rad/s."""

    backwards: int = 0
    _rows: list[tuple[int, float, float]] = field(default_factory=list)

    def add(self, msg: Any, record_ns: int) -> None:
        if hasattr(msg, "header"):  # TwistStamped
            self._rows.append((stamp_ns(msg.header.stamp), msg.twist.linear.x, msg.twist.angular.z))
        else:
            self._rows.append((int(record_ns), msg.linear.x, msg.angular.z))

    def finish(self) -> None:
        stamps = np.asarray([r[0] for r in self._rows], np.int64)
        keep = _keep_forward(stamps)
        self.backwards = int((~keep).sum())
        self.stamps = stamps[keep]
        self.values = np.asarray([r[1:] for r in self._rows], np.float64).reshape(-1, 2)[keep]


def add_tf_message(buffer: TransformBuffer, msg: Any, static: bool) -> None:
    """Queue every transform of a ``tf2_msgs/TFMessage`` in ``buffer``."""
    for tr in msg.transforms:
        t, q = tr.transform.translation, tr.transform.rotation
        buffer.add(
            tr.header.frame_id,
            tr.child_frame_id,
            np.array([stamp_ns(tr.header.stamp)]),
            np.array([[t.x, t.y, t.z]]),
            np.array([[q.x, q.y, q.z, q.w]]),
            static=static,
        )
