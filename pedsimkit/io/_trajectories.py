"""ETH/UCY trajectory files -> SPENCER-format bags, so real human motion takes the bag import path.

Two text formats, whitespace separated, one row per (frame, pedestrian):

- ``obsmat.txt`` (ETH "BIWI Walking Pedestrians", UCY crowds in OpenTraj): 8 columns
  ``frame ped_id pos_x pos_z pos_y v_x v_z v_y`` in metres and m/s (z unused).
- 4 columns ``frame ped_id x y`` (trajnet / sgan style); velocities by finite differences.

Both are annotated at 2.5 Hz (0.4 s between annotations; the frame step in the file differs:
6 in ETH seq_eth, 10 elsewhere). An annotation step is the most common frame gap of one pedestrian;
``obsmat`` files confirm its duration from their recorded velocities.

The ego frame ("the robot") is a chosen pedestrian, or a virtual robot driving a straight line or
along a pedestrian's path at a set speed; its pose goes to ``/tf`` as ``odom -> base_footprint``,
everyone else to ``/spencer/perception/tracked_persons`` in ``odom``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit._inputs import read_input_text
from pedsimkit.errors import ConfigError, DataError
from pedsimkit.io._bagwriter import EGO_TOPIC, SpencerBagWriter

__all__ = [
    "EgoPedestrian",
    "PathFollower",
    "Trajectories",
    "VirtualRobot",
    "read_trajectories",
    "write_trajectory_bag",
]

FloatArray = NDArray[np.float64]
ANNOTATION_RATE_HZ = 2.5
_STANDING_SPEED = 0.1  # m/s: below this a pedestrian's heading is held, not taken from its velocity
_RATE_TOLERANCE = 0.05  # relative: velocities confirming the 0.4 s interval within 5% snap to it


@dataclass(frozen=True)
class Trajectories:
    """Pedestrian samples sorted by (id, time).

    Attributes:
        times: (M,) float64, s since the first annotation of the file.
        ids: (M,) int64 pedestrian ids.
        positions: (M, 2) float64, m, world frame of the dataset.
        velocities: (M, 2) float64, m/s, world frame.
        path: the file read.
        seconds_per_frame: duration of one frame number, s.
        velocity_source: ``"recorded"`` (obsmat) or ``"finite differences"``.
    """

    times: FloatArray
    ids: NDArray[np.int64]
    positions: FloatArray
    velocities: FloatArray
    path: str
    seconds_per_frame: float
    velocity_source: str

    def samples_of(self, track_id: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(times (S,), positions (S, 2), velocities (S, 2)) of one pedestrian, in time order."""
        rows = self.ids == track_id
        if not rows.any():
            known = np.unique(self.ids)
            raise ConfigError(
                f"{self.path}: no pedestrian with id {track_id} (ids {known.min()}..{known.max()}, {len(known)} in all)"
            )
        return self.times[rows], self.positions[rows], self.velocities[rows]

    @property
    def annotation_times(self) -> FloatArray:
        """(A,) float64, s: every distinct annotation time."""
        return np.unique(self.times)


def _parse(path: Path) -> tuple[FloatArray, int]:
    """The numeric table of a trajectory file and its column count (8 or 4)."""
    # A regular file of bounded size: a FIFO or /dev/urandom is refused before reading (pedsimkit/_inputs.py).
    lines = read_input_text(path, "trajectories file", 256 << 20, DataError).splitlines()
    rows: list[list[float]] = []
    columns = 0
    for number, line in enumerate(lines, start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if columns == 0:
            columns = len(parts)
            if columns not in (4, 8):
                raise DataError(
                    f"{path}:{number}: expected 8 columns (obsmat: frame id pos_x pos_z pos_y v_x v_z v_y) "
                    f"or 4 (frame id x y), got {columns}"
                )
        if len(parts) != columns:
            raise DataError(f"{path}:{number}: expected {columns} columns like row 1, got {len(parts)}")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise DataError(f"{path}:{number}: not a number in {line.strip()!r}") from None
        if not all(np.isfinite(values)):
            raise DataError(f"{path}:{number}: NaN or infinite value in {line.strip()!r}")
        rows.append(values)
    if not rows:
        raise DataError(f"{path}: no trajectory rows")
    return np.asarray(rows, np.float64), columns


def _finite_differences(t: FloatArray, ids: NDArray[np.int64], p: FloatArray, max_gap: float) -> FloatArray:
    """(M, 2) m/s: mean of the backward and forward differences of each pedestrian's samples.

    Samples farther apart than ``max_gap`` s count as separate walks (no difference across the gap);
    a lone sample gets zero velocity.
    """
    dt = np.diff(t)
    linked = (ids[1:] == ids[:-1]) & (dt > 0) & (dt <= max_gap)
    step = np.where(linked[:, None], np.diff(p, axis=0) / np.where(dt > 0, dt, 1.0)[:, None], 0.0)
    total = np.zeros_like(p)
    count = np.zeros(len(p))
    total[1:] += step
    total[:-1] += step
    count[1:] += linked
    count[:-1] += linked
    return total / np.maximum(count, 1)[:, None]


def read_trajectories(
    path: str | Path, frame_rate: float | None = None, annotation_rate: float = ANNOTATION_RATE_HZ
) -> Trajectories:
    """Read an ETH/UCY ``obsmat.txt`` (8 columns) or a 4-column ``frame id x y`` file.

    Args:
        path: the text file.
        frame_rate: frame numbers per second of the file; when None, one annotation step (the most
            common frame gap of a pedestrian) lasts ``1 / annotation_rate`` s.
        annotation_rate: annotations per second, Hz (2.5 for ETH/UCY).

    Raises:
        DataError: unreadable file, wrong column count, non-numeric or non-finite value (with the
            line number), or obsmat velocities that contradict the timing.
        ConfigError: a non-positive rate.
    """
    path = Path(path)
    for name, value in (("--frame-rate", frame_rate), ("--annotation-rate", annotation_rate)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise ConfigError(f"{name}: must be a positive number of Hz, got {value!r}")
    table, columns = _parse(path)
    order = np.lexsort((table[:, 0], table[:, 1]))
    table = table[order]
    frames, ids = table[:, 0], table[:, 1].astype(np.int64)
    pos = table[:, [2, 4]] if columns == 8 else table[:, 2:4]
    gaps = np.diff(frames)[(ids[1:] == ids[:-1])]
    gaps = gaps[gaps > 0]
    step = float(np.bincount(np.round(gaps).astype(np.int64)).argmax()) if gaps.size else 1.0
    step = step if step > 0 else 1.0
    if frame_rate is not None:
        spf = 1.0 / frame_rate
    else:
        spf = 1.0 / (annotation_rate * step)
        if columns == 8:
            _check_recorded_timing(path, frames, ids, pos, table[:, [5, 7]], step, spf)
    times = (frames - frames.min()) * spf
    if columns == 8:
        vel, source = table[:, [5, 7]].copy(), "recorded"
    else:
        vel, source = _finite_differences(times, ids, pos, 1.5 * step * spf), "finite differences"
    return Trajectories(times, ids, np.ascontiguousarray(pos), vel, str(path), spf, source)


def _check_recorded_timing(
    path: Path,
    frames: FloatArray,
    ids: NDArray[np.int64],
    pos: FloatArray,
    vel: FloatArray,
    step: float,
    spf: float,
) -> None:
    """Least-squares seconds per frame from displacement against mean recorded velocity; must agree."""
    same = (ids[1:] == ids[:-1]) & (np.diff(frames) == step)
    dp = np.diff(pos, axis=0)[same]
    vbar = 0.5 * (vel[1:] + vel[:-1])[same]
    denom = float(np.sum(vbar * vbar)) * step
    if denom < 1e-9:
        return  # nobody moves: nothing to check against
    estimate = float(np.sum(dp * vbar)) / denom
    if abs(estimate - spf) > _RATE_TOLERANCE * spf:
        raise DataError(
            f"{path}: the recorded velocities imply {1.0 / (estimate * step):.3g} annotations/s, not "
            f"{1.0 / (spf * step):.3g}; pass --frame-rate {1.0 / estimate:.4g} (frame numbers per second)"
        )


@dataclass(frozen=True)
class EgoPedestrian:
    """One pedestrian of the file is the robot; it leaves the tracks."""

    track_id: int


@dataclass(frozen=True)
class VirtualRobot:
    """A robot driving a straight line at constant speed, then standing at the goal.

    Attributes:
        start: (x, y) m, world frame.
        goal: (x, y) m, world frame.
        speed: m/s, > 0.
        start_time: s since the first annotation.
    """

    start: tuple[float, float]
    goal: tuple[float, float]
    speed: float = 0.5
    start_time: float = 0.0


@dataclass(frozen=True)
class PathFollower:
    """A robot driving along a pedestrian's path at its own constant speed (the pedestrian stays a track)."""

    track_id: int
    speed: float = 0.5


Ego = EgoPedestrian | VirtualRobot | PathFollower


def _held_heading(vel: FloatArray, fallback: float) -> FloatArray:
    """(S,) rad: direction of motion, held through samples slower than the standing speed."""
    speed = np.linalg.norm(vel, axis=-1)
    heading = np.arctan2(vel[:, 1], vel[:, 0])
    moving = speed >= _STANDING_SPEED
    if not moving.any():
        return np.full(len(vel), fallback)
    idx = np.where(moving, np.arange(len(vel)), -1)
    idx = np.maximum.accumulate(idx)
    idx = np.where(idx < 0, np.flatnonzero(moving)[0], idx)  # before the first step: its heading
    return heading[idx]


def _along(points: FloatArray, distance: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Positions (K, 2) and headings (K,) at arc lengths ``distance`` (K,) m along a polyline (S, 2)."""
    seg = np.diff(points, axis=0)
    length = np.linalg.norm(seg, axis=-1)
    keep = length > 1e-9
    if not keep.any():
        return np.repeat(points[:1], len(distance), 0), np.zeros(len(distance))
    starts, seg, length = points[:-1][keep], seg[keep], length[keep]
    cum = np.concatenate([[0.0], np.cumsum(length)])
    d = np.clip(distance, 0.0, cum[-1])
    i = np.clip(np.searchsorted(cum, d, side="right") - 1, 0, len(length) - 1)
    frac = ((d - cum[i]) / length[i])[:, None]
    return starts[i] + frac * seg[i], np.arctan2(seg[i, 1], seg[i, 0])


def ego_motion(traj: Trajectories, ego: Ego) -> tuple[FloatArray, FloatArray, FloatArray | None, int | None]:
    """The robot's samples.

    Returns:
        times (K,) s, poses (K, 3) x m, y m, yaw rad (world frame), commands (K, 2) v m/s, w rad/s
        or None, and the pedestrian id to leave out of the tracks (or None).
    """
    all_times = traj.annotation_times
    if isinstance(ego, EgoPedestrian):
        t, p, v = traj.samples_of(ego.track_id)
        return t, np.column_stack([p, _held_heading(v, 0.0)]), None, ego.track_id
    if ego.speed <= 0 or not np.isfinite(ego.speed):
        raise ConfigError(f"speed: must be a positive number of m/s, got {ego.speed!r}")
    if isinstance(ego, VirtualRobot):
        path = np.array([ego.start, ego.goal], dtype=np.float64)
        t0 = float(ego.start_time)
    else:
        t_ped, path, _ = traj.samples_of(ego.track_id)
        t0 = float(t_ped[0])
    total = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=-1)))
    arrival = t0 + total / ego.speed
    times = all_times[(all_times >= t0 - 1e-9) & (all_times <= arrival + 1.0 / ANNOTATION_RATE_HZ)]
    if times.size < 2:
        raise ConfigError(
            f"{traj.path}: the virtual robot starts at {t0:g} s, the annotations end at {all_times[-1]:g} s"
        )
    xy, yaw = _along(path, ego.speed * (times - t0))
    driving = times < arrival
    w = np.gradient(np.unwrap(yaw), times)
    commands = np.column_stack([np.where(driving, ego.speed, 0.0), np.where(driving, w, 0.0)])
    return times, np.column_stack([xy, yaw]), commands, None


def ego_description(ego: Ego) -> dict[str, Any]:
    """What the robot of a converted recording is, as written on :data:`EGO_TOPIC`."""
    if isinstance(ego, EgoPedestrian):
        return {"kind": "pedestrian", "id": int(ego.track_id), "synthetic": False}
    if isinstance(ego, VirtualRobot):
        return {"kind": "virtual-robot", "speed": float(ego.speed), "synthetic": True}
    return {"kind": "path-follower", "id": int(ego.track_id), "speed": float(ego.speed), "synthetic": True}


def write_trajectory_bag(
    traj: Trajectories,
    ego: Ego,
    out: str | Path,
    fmt: str | None = None,
    start_stamp_s: float = 1.0e9,
    overwrite: bool = False,
    cmd_vel_topic: str = "/cmd_vel",
) -> dict[str, Any]:
    """Write the trajectories as a SPENCER recording seen from ``ego``.

    At every annotation time of the robot's span: ``/tf`` ``odom -> base_footprint`` (the robot
    pose) and ``/spencer/perception/tracked_persons`` in ``odom`` with every other pedestrian;
    for a virtual robot also its ``geometry_msgs/Twist`` commands on ``cmd_vel_topic``.

    Args:
        start_stamp_s: ROS time of the first annotation, s.

    Returns:
        a summary: frames, tracks written, distinct pedestrians, duration, the storage format.
    """
    times, poses, commands, excluded = ego_motion(traj, ego)
    keep = traj.ids != excluded if excluded is not None else np.ones(len(traj.ids), bool)
    order = np.argsort(traj.times[keep], kind="stable")
    r_t, r_id = traj.times[keep][order], traj.ids[keep][order]
    r_p, r_v = traj.positions[keep][order], traj.velocities[keep][order]
    lo = np.searchsorted(r_t, times - 1e-9, side="left")
    hi = np.searchsorted(r_t, times + 1e-9, side="right")
    stamps = np.round((start_stamp_s + times) * 1e9).astype(np.int64)
    written = 0
    with SpencerBagWriter(out, fmt, overwrite=overwrite) as w:
        if len(times):
            w.text(EGO_TOPIC, int(stamps[0]), json.dumps(ego_description(ego), sort_keys=True))
        for k in range(len(times)):  # one message per annotation time; the tracks within are batched
            s = int(stamps[k])
            w.transform(s, "odom", "base_footprint", poses[k, :2], float(poses[k, 2]))
            w.tracked_persons(s, r_id[lo[k] : hi[k]], r_p[lo[k] : hi[k]], r_v[lo[k] : hi[k]])
            written += int(hi[k] - lo[k])
            if commands is not None:
                w.twist(cmd_vel_topic, s, float(commands[k, 0]), float(commands[k, 1]))
        fmt_used = w.format
    return {
        "frames": len(times),
        "tracks_written": written,
        "pedestrians": len(np.unique(r_id[lo.min() : hi.max()])) if len(times) else 0,
        "duration_s": float(times[-1] - times[0]),
        "format": fmt_used,
        "velocity_source": traj.velocity_source,
        "seconds_per_frame": traj.seconds_per_frame,
    }
