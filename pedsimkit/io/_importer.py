"""``import_bag``: a people-tracking recording -> the replay dataset of :mod:`pedsimkit.io._dataset`.

Pipeline: pick the topics (:mod:`._select`), read every message once (:mod:`._bagreader`,
:mod:`._extract`), build the transform tree (:mod:`._tf`), place frames on a regular clock
(:mod:`._frames`), and draw the maps with the simulator's own rasterisers
(:mod:`pedsimkit.sensors.maps`) so real and simulated maps are made by the same code.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from pedsimkit.core.plugins import format_validation_error
from pedsimkit.errors import ConfigError, DataError
from pedsimkit.io._bagreader import Bag, TopicInfo
from pedsimkit.io._bagwriter import EGO_TOPIC
from pedsimkit.io._dataset import DATASET_FORMAT, DATASET_VERSION, Dataset
from pedsimkit.io._extract import CommandLog, OdometryLog, ScanLog, TrackLog, add_tf_message
from pedsimkit.io._frames import FrameBuilder
from pedsimkit.io._select import TopicSelection, select_topics
from pedsimkit.io._tf import TransformBuffer
from pedsimkit.sensors.maps import DEFAULT_FOOTPRINT_RADIUS, DEFAULT_VELOCITY_SCALE, MapGeometry
from pedsimkit.sensors.ped_map import DEFAULT_RELATIVE_VELOCITY_SCALE

__all__ = ["ImportOptions", "ImportResult", "import_bag", "list_topics"]


class ImportOptions(BaseModel):
    """How a recording becomes a dataset; every field has its ``pedsimkit import-bag`` option
    (generated from this model by :mod:`pedsimkit.cli.bags`).

    Raises:
        ConfigError: a value out of range, naming the field and the range
            (``rate_hz: Input should be greater than or equal to 0 (got -1.0)``).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    tracks_topic: str | None = Field(
        None,
        description="track topic (SPENCER TrackedPersons, pedsim AgentStates, people_msgs/People); found by type "
        "when unset",
    )
    laser_topics: tuple[str, ...] = Field(
        (), description="LaserScan topics; every one (but SPENCER's echo1/echo2) when empty"
    )
    use_laser: bool = Field(True, description="read laser scans at all (without them the sensor maps stay zero)")
    odom_topic: str | None = Field(
        None, description="nav_msgs/Odometry topic (pose if tf lacks it; velocity); by type when unset"
    )
    cmd_vel_topic: str | None = Field(
        None,
        description="geometry_msgs/Twist(Stamped) topic of recorded commands (default: /cmd_vel, or the one topic "
        "named like it)",
    )
    world_frame: str = Field(
        "odom", min_length=1, description="world (odometry) frame id the robot moves in, tf parent"
    )
    base_frame: str = Field("base_footprint", min_length=1, description="robot frame id, tf child")
    rate_hz: float = Field(
        10.0, ge=0.0, allow_inf_nan=False, description="frames per second (0: one frame per track message), Hz"
    )
    goal_horizon_s: float = Field(
        2.0, ge=0.0, allow_inf_nan=False, description="local target: the recorded robot pose this many s ahead"
    )
    max_age_s: float = Field(
        0.5, gt=0.0, allow_inf_nan=False, description="ignore tracks, scans, commands older than this at a frame, s"
    )
    tf_tolerance_s: float = Field(
        0.1, ge=0.0, allow_inf_nan=False, description="clamp transforms this far outside their range, s"
    )
    keep_occluded: bool = Field(False, description="draw tracks flagged occluded in the pedestrian map")
    relative_velocity: bool = Field(False, description="pedestrian-map velocities relative to the robot")
    pedestrian_radius: float = Field(
        0.3, ge=0.0, allow_inf_nan=False, description="pedestrian disc radius in the map, m"
    )
    velocity_scale: float | None = Field(
        None,
        gt=0.0,
        allow_inf_nan=False,
        description=f"m/s mapped to 1 in the pedestrian map (default {DEFAULT_VELOCITY_SCALE}; relative "
        f"{DEFAULT_RELATIVE_VELOCITY_SCALE})",
    )
    footprint_radius: float | None = Field(
        DEFAULT_FOOTPRINT_RADIUS,
        ge=0.0,
        allow_inf_nan=False,
        description="robot footprint in the sensor map, m (None: none)",
    )
    inflation_radius: float = Field(
        0.0, ge=0.0, allow_inf_nan=False, description="also mark sensor-map cells this close to a hit, m"
    )
    map_size: int = Field(48, gt=0, description="map cells per side")
    map_resolution: float = Field(0.125, gt=0.0, allow_inf_nan=False, description="map cell side, m")
    laser_mount: tuple[float, float, float] | None = Field(
        None,
        description="(x m, y m, yaw deg) of laser frames without a transform in the recording (e.g. the mount "
        "lives only in the URDF)",
    )
    drop_scanless: bool = Field(
        False, description="leave out frames without a laser scan (default: keep them, with a warning that counts them)"
    )

    def __init__(self, **values: Any) -> None:
        try:
            super().__init__(**values)
        except ValidationError as exc:
            raise ConfigError(format_validation_error(exc)) from None

    @model_validator(mode="after")
    def _check_geometry(self) -> ImportOptions:
        self.geometry()  # size and resolution (ConfigError naming the map geometry)
        if self.laser_mount is not None and not all(math.isfinite(v) for v in self.laser_mount):
            raise ConfigError(f"laser_mount: three finite numbers expected (got {self.laser_mount!r})")
        return self

    @property
    def scale(self) -> float:
        """The velocity scale in use, m/s (the ``ped-map`` sensor's default when unset)."""
        if self.velocity_scale is not None:
            return float(self.velocity_scale)
        return DEFAULT_RELATIVE_VELOCITY_SCALE if self.relative_velocity else DEFAULT_VELOCITY_SCALE

    def geometry(self) -> MapGeometry:
        """The map geometry of both maps."""
        return MapGeometry(self.map_size, self.map_resolution)


@dataclass
class ImportResult:
    """What :func:`import_bag` made.

    Attributes:
        dataset: the dataset (not yet saved).
        warnings: one line per problem that did not stop the import.
        messages: messages read and decoded.
        selection: the topics used.
    """

    dataset: Dataset
    warnings: list[str]
    messages: int
    selection: TopicSelection
    counts: dict[str, int] = field(default_factory=dict)


def list_topics(paths: Sequence[str | Path]) -> tuple[list[TopicInfo], list[str]]:
    """Every topic of a recording (name, type, count, decodable) and the definition warnings."""
    with Bag(paths) as bag:
        topics = list(bag.topics.values())
        bag.collect_warnings([t.name for t in topics])
        return topics, list(bag.warnings)


@dataclass
class _Logs:
    tracks: TrackLog | None
    scans: dict[str, ScanLog]
    odom: OdometryLog | None
    cmd: CommandLog | None
    tf: TransformBuffer
    counts: dict[str, int]


def _read(bag: Bag, sel: TopicSelection, options: ImportOptions) -> _Logs:
    """One pass over the selected topics into columnar logs."""
    logs = _Logs(
        TrackLog(sel.tracks[1]) if sel.tracks else None,
        {t: ScanLog(t) for t in sel.lasers},
        OdometryLog() if sel.odom else None,
        CommandLog() if sel.cmd_vel else None,
        TransformBuffer(options.tf_tolerance_s),
        {},
    )
    static = dict(sel.tf)
    sinks: dict[str, Any] = {t: logs.scans[t] for t in sel.lasers}
    if sel.tracks and logs.tracks:
        sinks[sel.tracks[0]] = logs.tracks
    if sel.odom and logs.odom:
        sinks[sel.odom] = logs.odom
    if sel.cmd_vel and logs.cmd:
        sinks[sel.cmd_vel[0]] = logs.cmd
    for topic, record_ns, msg in bag.messages(sel.topics):
        logs.counts[topic] = logs.counts.get(topic, 0) + 1
        if topic in static:
            add_tf_message(logs.tf, msg, static[topic])
        else:
            sinks[topic].add(msg, record_ns)
    for sink in sinks.values():
        sink.finish()
    logs.tf.finalize()
    return logs


def _report_skips(bag: Bag, logs: _Logs, warnings: list[str]) -> None:
    """Warnings for undecodable messages and stamps going backwards; errors when nothing is left."""
    for topic, count in sorted(bag.skipped.items()):
        if logs.counts.get(topic, 0) == 0:
            raise DataError(f"{bag.label}: {topic}: none of its {count} messages could be decoded")
        total = count + logs.counts.get(topic, 0)
        warnings.append(f"{bag.label}: {topic}: skipped {count} of {total} messages that could not be decoded")
    named: list[tuple[str, Any]] = [(t, s) for t, s in logs.scans.items()]
    if logs.tracks is not None:
        named.append(("tracks", logs.tracks))
    named += [("odometry", logs.odom), ("cmd_vel", logs.cmd)]
    for what, log in named:
        if log is not None and log.backwards:
            warnings.append(f"{bag.label}: {what}: skipped {log.backwards} messages whose header stamps went backwards")
    for topic, log in logs.scans.items():
        if log.other_frames:
            others = ", ".join(sorted(log.other_frames))
            warnings.append(f"{bag.label}: {topic}: frame id changes ({others}); all scans taken in {log.frame!r}")
    for (parent, child), count in sorted(logs.tf.skipped_backwards.items()):
        warnings.append(f"{bag.label}: tf {parent}->{child}: skipped {count} transforms whose stamps went backwards")


def _meta(paths: Sequence[Path], sel: TopicSelection, options: ImportOptions, frames: FrameBuilder) -> dict[str, Any]:
    geometry = options.geometry()
    return {
        "format": DATASET_FORMAT,
        "version": DATASET_VERSION,
        "pedsimkit_version": _version("pedsimkit"),
        "rosbags_version": _version("rosbags"),
        "sources": [str(p) for p in paths],
        "start_stamp_ns": int(frames.start_ns),
        "rate_hz": options.rate_hz,
        "clock": frames.clock,
        "frames": frames.frame_info(),
        "topics": {
            "tracks": sel.tracks[0] if sel.tracks else None,
            "track_type": sel.tracks[1] if sel.tracks else None,
            "lasers": list(sel.lasers),
            "odom": sel.odom,
            "cmd_vel": sel.cmd_vel[0] if sel.cmd_vel else None,
            "tf": [t for t, _ in sel.tf],
        },
        "map": {
            "size": geometry.size,
            "resolution": geometry.resolution,
            "center": list(geometry.center),
            "orientation": geometry.orientation,
        },
        "options": {k: (list(v) if isinstance(v, tuple) else v) for k, v in options.model_dump().items()},
        "robot_pose_source": frames.pose_source,
        "robot_velocity_source": frames.velocity_source,
        "velocity_scale": options.scale,
    }


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "unknown"


def _ego(bag: Bag) -> dict[str, Any] | None:
    """What made a converted recording (:data:`~pedsimkit.io._bagwriter.EGO_TOPIC`), or None (a real robot)."""
    info = bag.topics.get(EGO_TOPIC)
    if info is None or not info.decodable or info.msgtype != "std_msgs/msg/String":
        return None
    for _, _, msg in bag.messages([EGO_TOPIC]):
        with contextlib.suppress(json.JSONDecodeError):
            value = json.loads(msg.data)
            if isinstance(value, dict):
                return value
        break
    return None


def import_bag(paths: Sequence[str | Path], options: ImportOptions | None = None) -> ImportResult:
    """Read a recording (ROS1 .bag files, or one ROS2 sqlite3/mcap bag) into a dataset.

    Raises:
        DataError: unreadable or corrupted bag, missing topics, undecodable types, transform
            chains that do not connect, or no frame left to write (messages name the bag and topic).
    """
    options = options or ImportOptions()
    warnings: list[str] = []
    bag_paths = [Path(p) for p in paths]
    with Bag(bag_paths) as bag:
        sel = select_topics(
            bag,
            warnings,
            options.tracks_topic,
            options.laser_topics,
            options.odom_topic,
            options.cmd_vel_topic,
            options.use_laser,
        )
        logs = _read(bag, sel, options)
        warnings[:0] = bag.warnings
        _report_skips(bag, logs, warnings)
        frames = FrameBuilder(bag.label, options, logs.tracks, logs.scans, logs.odom, logs.cmd, logs.tf, warnings)
        arrays = frames.build()
        ego = _ego(bag)
    dataset = Dataset(**arrays, meta=_meta(bag_paths, sel, options, frames))
    if ego is not None:
        dataset.meta["ego"] = ego
    if frames.dropped_scanless:
        dataset.meta["dropped_scanless_frames"] = frames.dropped_scanless
    dataset.meta["warnings"] = list(warnings)
    dataset.meta["message_counts"] = dict(sorted(logs.counts.items()))
    dataset.validate(bag.label)
    return ImportResult(dataset, warnings, sum(logs.counts.values()), sel, dict(logs.counts))
