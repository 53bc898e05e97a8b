"""The replay dataset: one ``.npz`` of egocentric maps, robot motion and raw tracks per frame.

Letters: ``T`` frames, ``P`` track slots (the most tracks in one frame), ``H = W`` map cells.
Frames are ``meta["rate_hz"]`` apart (or at the clock topic's stamps when the rate is 0). The world
frame is the recording's odometry frame (``meta["frames"]["world"]``, usually ``odom``); the robot
frame is ``meta["frames"]["robot"]`` (usually ``base_footprint``): +x forward, +y left. The map
layout (rows, columns, velocity scaling) is that of :mod:`pedsimkit.sensors.maps` with the geometry
in ``meta["map"]``. docs/datasets.md describes every key.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit._inputs import check_npz, load_json_text
from pedsimkit._limits import memory_budget
from pedsimkit.errors import DataError

__all__ = [
    "DATASET_FORMAT",
    "DATASET_KEYS",
    "DATASET_VERSION",
    "OPTIONAL_KEYS",
    "Dataset",
    "KeySpec",
    "load_dataset",
    "sniff_recording",
]

DATASET_FORMAT = "pedsimkit-dataset"
DATASET_VERSION = 2
"""2 added ``laser_points``; version-1 files load with no laser points (``B = 0``)."""


@dataclass(frozen=True)
class KeySpec:
    """One array of the dataset: its shape in letters, dtype, unit and frame."""

    shape: tuple[str | int, ...]
    dtype: str
    doc: str


DATASET_KEYS: dict[str, KeySpec] = {
    "time": KeySpec(("T",), "float64", "s since meta.start_stamp_ns, increasing"),
    "stamp_ns": KeySpec(("T",), "int64", "ns, ROS time of each frame"),
    "robot_pose": KeySpec(("T", 3), "float64", "x m, y m, yaw rad of the robot frame in the world frame"),
    "robot_velocity": KeySpec(
        ("T", 2), "float64", "v m/s forward, w rad/s counter-clockwise (odometry twist or tf differences)"
    ),
    "cmd_vel": KeySpec(
        ("T", 2), "float64", "recorded command v m/s, w rad/s held from the last message; NaN where absent"
    ),
    "goal": KeySpec(("T", 3), "float32", "local target x m, y m, alpha rad in the robot frame"),
    "goal_pose": KeySpec(("T", 3), "float64", "local target x m, y m, yaw rad in the world frame"),
    "sensor_map": KeySpec(
        ("T", 1, "H", "W"), "float32", "laser occupancy {0, 1} (+ robot footprint); zeros without laser"
    ),
    "ped_map": KeySpec(
        ("T", 3, "H", "W"), "float32", "pedestrian occupancy and robot-frame x/y velocity, scaled to [-1, 1]"
    ),
    "has_laser": KeySpec(("T",), "bool", "whether a scan no older than meta.max_age_s went into the sensor map"),
    "track_ids": KeySpec(("T", "P"), "int64", "track id, -1 in padding slots"),
    "track_positions": KeySpec(("T", "P", 2), "float64", "m, world frame; 0 in padding slots"),
    "track_velocities": KeySpec(("T", "P", 2), "float64", "m/s, world frame; 0 in padding slots"),
    "track_occluded": KeySpec(("T", "P"), "bool", "the tracker flagged the track occluded (a prediction)"),
    "track_mask": KeySpec(("T", "P"), "bool", "slot holds a track"),
}
"""Every array key of a dataset file (besides ``meta``, a JSON string)."""

OPTIONAL_KEYS: dict[str, KeySpec] = {
    "laser_points": KeySpec(
        ("T", "B", 2),
        "float32",
        "m, robot frame: end point of every beam of the frame's scans (lasers concatenated); NaN for a "
        "beam without a return and on frames without a scan",
    ),
}
"""Keys that files of older versions lack: they load as empty arrays (B = 0)."""

_REQUIRED_META = (
    "format",
    "version",
    "rate_hz",
    "frames",
    "map",
    "start_stamp_ns",
    "sources",
    "pedsimkit_version",
)


@dataclass
class Dataset:
    """A loaded or freshly imported dataset; attributes as in :data:`DATASET_KEYS`, plus ``meta``."""

    time: NDArray[np.float64]
    stamp_ns: NDArray[np.int64]
    robot_pose: NDArray[np.float64]
    robot_velocity: NDArray[np.float64]
    cmd_vel: NDArray[np.float64]
    goal: NDArray[np.float32]
    goal_pose: NDArray[np.float64]
    sensor_map: NDArray[np.float32]
    ped_map: NDArray[np.float32]
    has_laser: NDArray[np.bool_]
    track_ids: NDArray[np.int64]
    track_positions: NDArray[np.float64]
    track_velocities: NDArray[np.float64]
    track_occluded: NDArray[np.bool_]
    track_mask: NDArray[np.bool_]
    meta: dict[str, Any]
    laser_points: NDArray[np.float32] = field(default_factory=lambda: np.zeros((0, 0, 2), np.float32))

    def __post_init__(self) -> None:
        if self.laser_points.size == 0 and self.laser_points.shape[0] != self.time.shape[0]:
            self.laser_points = np.zeros((self.time.shape[0], 0, 2), np.float32)

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array key -> array (no ``meta``)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "meta"}

    def validate(self, source: str = "dataset") -> None:
        """Check keys, dtypes and shapes; DataError ``source: key: problem`` otherwise."""
        _validate(self.arrays(), self.meta, source)

    def save(self, path: str | Path) -> Path:
        """Write atomically as a compressed ``.npz`` (a temporary sibling, then a rename).

        The maps are mostly zeros: compressed, a 2-minute laser bag takes about 1 MB instead of
        47 MB (docs/datasets.md). ``np.load`` reads both kinds the same way.

        Returns:
            the path written.
        """
        from pedsimkit._atomic import atomic_write  # the one atomic writer of the project

        self.validate(str(path))
        payload = {**self.arrays(), "meta": np.array(json.dumps(self.meta, sort_keys=True))}

        def write(tmp: Path) -> None:
            with open(tmp, "wb") as handle:  # a handle: np.savez would append ".npz" to a name
                np.savez_compressed(handle, **payload)  # type: ignore[arg-type]  # numpy's stub types **kwds as allow_pickle

        return atomic_write(path, write)


def _dims(spec: KeySpec, array: np.ndarray, sizes: dict[str, int], where: str) -> None:
    if array.ndim != len(spec.shape):
        want = "(" + ", ".join(str(d) for d in spec.shape) + ")"
        raise DataError(f"{where}: expected shape {want}, got {array.shape}")
    for letter, size in zip(spec.shape, array.shape, strict=True):
        if isinstance(letter, int):
            if size != letter:
                raise DataError(f"{where}: expected {spec.shape}, got {array.shape}")
        elif sizes.setdefault(letter, size) != size:
            raise DataError(f"{where}: axis {letter} has {size} entries but other keys have {sizes[letter]}")


def _validate(arrays: dict[str, np.ndarray], meta: dict[str, Any], source: str) -> None:
    for key in _REQUIRED_META:
        if key not in meta:
            raise DataError(f"{source}: meta: missing field {key!r}")
    if meta["format"] != DATASET_FORMAT:
        raise DataError(f"{source}: meta.format is {meta['format']!r}, expected {DATASET_FORMAT!r}")
    if not isinstance(meta["version"], int) or meta["version"] > DATASET_VERSION:
        raise DataError(
            f"{source}: dataset version {meta['version']!r} is newer than this pedsimkit reads "
            f"({DATASET_VERSION}); upgrade pedsimkit"
        )
    size = meta["map"].get("size") if isinstance(meta["map"], dict) else None
    sizes: dict[str, int] = {"H": size, "W": size} if isinstance(size, int) else {}
    for key, spec in DATASET_KEYS.items():
        if key not in arrays:
            raise DataError(f"{source}: missing key {key!r}")
        array = arrays[key]
        if array.dtype != np.dtype(spec.dtype):
            raise DataError(f"{source}: {key}: expected dtype {spec.dtype}, got {array.dtype}")
        _dims(spec, array, sizes, f"{source}: {key}")
    for key, spec in OPTIONAL_KEYS.items():
        if key in arrays:
            if arrays[key].dtype != np.dtype(spec.dtype):
                raise DataError(f"{source}: {key}: expected dtype {spec.dtype}, got {arrays[key].dtype}")
            _dims(spec, arrays[key], sizes, f"{source}: {key}")
    t = arrays["time"]
    if t.size and (not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0.0)):
        raise DataError(f"{source}: time: must be finite and strictly increasing")
    for key in ("robot_pose", "robot_velocity", "goal", "goal_pose", "track_positions", "track_velocities"):
        if not np.all(np.isfinite(arrays[key])):
            raise DataError(f"{source}: {key}: contains NaN or infinite values")
    if np.any(arrays["track_mask"] != (arrays["track_ids"] >= 0)):
        raise DataError(f"{source}: track_mask: disagrees with track_ids >= 0")


def load_dataset(path: str | Path) -> Dataset:
    """Load and validate a dataset written by ``pedsimkit import-bag``.

    Raises:
        DataError: the file is missing, not an npz, or a key is missing or has the wrong dtype/shape
            (the message names the file and the key).
    """
    path = Path(path)
    kind = sniff_recording(path)
    if kind is not None and kind != "dataset":
        raise DataError(
            f"{path}: this is a {kind}, not a dataset: import it first with "
            f"`pedsimkit import-bag {path} --out DATASET.npz`"
        )
    if not path.is_file():
        raise DataError(f"{path}: no such dataset file")
    check_npz(path, "dataset", memory_budget())  # headers against the file, before inflating anything
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {key: npz[key] for key in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile, zlib.error, EOFError) as exc:
        raise DataError(f"{path}: not a readable .npz dataset ({type(exc).__name__}: {exc})") from None
    if "meta" not in arrays:
        raise DataError(f"{path}: missing key 'meta'")
    try:
        meta = load_json_text(str(arrays.pop("meta")[()]), f"{path}: meta")  # bounded nesting
    except (json.JSONDecodeError, TypeError, IndexError) as exc:
        raise DataError(f"{path}: meta: not a JSON string ({exc})") from None
    if not isinstance(meta, dict):
        raise DataError(f"{path}: meta: expected a JSON object")
    _validate(arrays, meta, str(path))
    optional = {key: arrays[key] for key in OPTIONAL_KEYS if key in arrays}
    return Dataset(**{key: arrays[key] for key in DATASET_KEYS}, meta=meta, **optional)


_MAGIC = (
    (b"#ROSBAG V2.0", "ROS1 bag"),
    (b"\x89MCAP", "ROS2 bag (mcap)"),
    (b"SQLite format 3\x00", "ROS2 bag (sqlite3)"),
    (b"PK\x03\x04", "dataset"),
)


def sniff_recording(path: str | Path) -> str | None:
    """What a file is by its first bytes: ``"dataset"`` (a zip, i.e. ``.npz``), ``"ROS1 bag"``,
    ``"ROS2 bag (mcap)"``, ``"ROS2 bag (sqlite3)"``, ``"ROS2 bag (directory)"`` (a folder with a
    ``metadata.yaml``), or None (missing, unreadable or anything else)."""
    path = Path(path)
    if path.is_dir():
        return "ROS2 bag (directory)" if (path / "metadata.yaml").is_file() else None
    if not path.is_file():
        return None  # opening a FIFO would wait for a writer
    try:
        with open(path, "rb") as handle:
            head = handle.read(16)
    except OSError:
        return None
    return next((kind for magic, kind in _MAGIC if head.startswith(magic)), None)
