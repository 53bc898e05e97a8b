"""Recorded scenes for the realism score: every pedestrian track of a dataset on one uniform time grid.

A scene comes from an ETH/UCY trajectory file (``obsmat.txt`` or ``frame id x y``, read by
:func:`pedsimkit.io.read_trajectories`) or from a replay dataset written by ``pedsimkit import-bag``
(``.npz``). Either way its tracks are resampled on the grid ``t_first + f * frame_dt`` (the
annotation interval: 0.4 s for ETH/UCY) with :func:`pedsimkit.behaviors.replay.window_tracks`, so
both sources give the same arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pedsimkit.behaviors.replay import RecordedTracks, recorded_tracks, window_tracks
from pedsimkit.errors import ConfigError, DataError

__all__ = ["OPENTRAJ_SCENES", "SceneTracks", "load_scene", "resolve_scene_path"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

OPENTRAJ_SCENES: dict[str, str] = {
    "eth": "ETH/seq_eth/obsmat.txt",
    "hotel": "ETH/seq_hotel/obsmat.txt",
    "zara01": "UCY/zara01/obsmat.txt",
    "zara02": "UCY/zara02/obsmat.txt",
    "students03": "UCY/students03/obsmat.txt",
}
"""Short names of the five ETH/UCY scenes -> their files under an OpenTraj checkout."""


@dataclass(frozen=True)
class SceneTracks:
    """Every track of one recording on a uniform grid.

    Attributes:
        name: short name for tables (``"eth"``, ``"zara01"``, the file stem otherwise).
        source: the file read.
        frame_dt: grid step, s (the annotation interval).
        ids: (U,) int64 track ids, ordered by first sample then id.
        positions: (F, U, 2) float64, m, world frame of the dataset, at ``f * frame_dt`` s after the
            first sample; NaN outside a track's span (gaps inside it are filled linearly).
        first: (U,) int64, the first frame of each track.
        last: (U,) int64, the last frame of each track.
        preferred_speed: (U,) float64, m/s, median speed of a track's walking steps (> 0.1 m/s).
    """

    name: str
    source: str
    frame_dt: float
    ids: IntArray
    positions: FloatArray
    first: IntArray
    last: IntArray
    preferred_speed: FloatArray

    @property
    def duration(self) -> FloatArray:
        """(U,) float64, s: last minus first sample of each track."""
        d: FloatArray = (self.last - self.first).astype(np.float64) * self.frame_dt
        return d

    @property
    def displacement(self) -> FloatArray:
        """(U,) float64, m: straight-line distance from a track's first to its last sample."""
        u = np.arange(self.ids.size)
        d: FloatArray = np.linalg.norm(self.positions[self.last, u] - self.positions[self.first, u], axis=-1)
        return d

    def subset(self, keep: NDArray[np.bool_] | IntArray) -> SceneTracks:
        """The scene with only the tracks ``keep`` (mask or indices, over U)."""
        return SceneTracks(
            self.name,
            self.source,
            self.frame_dt,
            self.ids[keep],
            self.positions[:, keep],
            self.first[keep],
            self.last[keep],
            self.preferred_speed[keep],
        )


def resolve_scene_path(text: str, data_root: str | Path | None) -> tuple[str, Path]:
    """``(name, path)`` of a DATASET argument: a short ETH/UCY name under ``data_root``, a file, or a folder.

    A folder stands for its ``obsmat.txt``. Names: ``seq_eth`` -> ``eth``, else the folder or file stem.

    Raises:
        ConfigError: a short name without a data root, or a path that does not exist.
    """
    key = text.lower()
    if key in OPENTRAJ_SCENES and not Path(text).exists():
        if data_root is None:
            raise ConfigError(
                f"{text}: a short scene name needs --data-root (an OpenTraj checkout holding "
                f"{OPENTRAJ_SCENES[key]}) or the PEDSIMKIT_OPENTRAJ environment variable"
            )
        path = Path(data_root) / OPENTRAJ_SCENES[key]
        if not path.is_file():
            raise ConfigError(f"{text}: {path} does not exist (check --data-root)")
        return key, path
    path = Path(text)
    if path.is_dir():
        path = path / "obsmat.txt"
    if not path.is_file():
        known = ", ".join(OPENTRAJ_SCENES)
        raise ConfigError(f"{text}: no such file or folder (or give a scene name: {known})")
    stem = path.parent.name if path.name == "obsmat.txt" else path.stem
    name = stem.removeprefix("seq_")
    return name, path


def _tracks_from_text(path: Path) -> RecordedTracks:
    """An ETH/UCY text file as :class:`RecordedTracks` (one frame per annotation time)."""
    # rosbags and the bag reader load only for recorded text files
    from pedsimkit.io import read_trajectories

    traj = read_trajectories(path)
    order = np.lexsort((traj.ids, traj.times))
    times, ids, pos = traj.times[order], traj.ids[order], traj.positions[order]
    frame_time, frame = np.unique(times, return_inverse=True)
    starts = np.searchsorted(frame, np.arange(frame_time.size))
    slot = np.arange(times.size) - starts[frame]  # rank of a row within its frame
    width = int(slot.max()) + 1
    track_ids = np.full((frame_time.size, width), -1, np.int64)
    positions = np.zeros((frame_time.size, width, 2))
    track_ids[frame, slot] = ids
    positions[frame, slot] = pos
    return RecordedTracks(str(path), frame_time, track_ids, positions)


def load_scene(name: str, path: str | Path, frame_dt: float | None = None) -> SceneTracks:
    """Read a recording and resample its tracks on a uniform grid.

    Args:
        name: short name for tables.
        path: ``obsmat.txt`` / ``frame id x y`` text file, or an ``import-bag`` dataset (``.npz``).
        frame_dt: grid step, s; None: the most common interval between consecutive frames.

    Raises:
        DataError: an unreadable file, or one with fewer than two frames.
        ConfigError: a non-positive ``frame_dt``.
    """
    path = Path(path)
    tracks = recorded_tracks(path) if path.suffix == ".npz" else _tracks_from_text(path)
    if tracks.time.size < 2:
        raise DataError(f"{path}: needs at least two frames of tracks, got {tracks.time.size}")
    if frame_dt is None:
        gaps = np.round(np.diff(tracks.time), 6)
        values, counts = np.unique(gaps[gaps > 0], return_counts=True)
        frame_dt = float(values[np.argmax(counts)])
    if not (np.isfinite(frame_dt) and frame_dt > 0):
        raise ConfigError(f"frame_dt: must be a positive number of seconds, got {frame_dt!r}")
    start = float(tracks.time[0])
    window = window_tracks(tracks, start, float(tracks.time[-1]) - start, frame_dt)
    if window.count == 0:
        raise DataError(f"{path}: no pedestrian tracks")
    return SceneTracks(
        name,
        str(path),
        float(frame_dt),
        window.ids,
        window.positions,
        window.first_step,
        window.last_step,
        window.preferred_speed,
    )
