"""Synthetic replay datasets written through :mod:`pedsimkit.io` (real files, known contents)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pedsimkit.io import Dataset

RATE_HZ = 10.0


def make_dataset(
    robot_pose: np.ndarray,
    tracks: Mapping[int, np.ndarray],
    *,
    rate_hz: float = RATE_HZ,
    cmd_vel: np.ndarray | None = None,
    robot_velocity: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    map_size: int = 48,
    has_laser: bool = False,
    laser_points: np.ndarray | None = None,
    meta: Mapping[str, object] | None = None,
) -> Dataset:
    """A dataset of T = len(robot_pose) frames ``1 / rate_hz`` apart.

    Args:
        robot_pose: (T, 3) x, y, yaw of the recorded robot, world frame.
        tracks: id -> (T, 2) positions, NaN where the track is absent.
        cmd_vel / robot_velocity: (T, 2) (v, w); default: NaN commands and pose differences.
        goal: (T, 3) robot-frame target; default: the pose 2 s ahead, as import-bag makes it.
        laser_points: (T, B, 2) robot-frame returns, NaN for none; given, every frame has a scan.
    """
    pose = np.asarray(robot_pose, dtype=np.float64)
    t_count = pose.shape[0]
    time = np.arange(t_count) / rate_hz
    ids = sorted(tracks)
    counts = sum((np.isfinite(np.asarray(tracks[i])[:, 0]).astype(int) for i in ids), np.zeros(t_count, int))
    slots = max(1, int(np.max(counts, initial=0)))
    track_ids = np.full((t_count, slots), -1, np.int64)
    positions = np.zeros((t_count, slots, 2))
    velocities = np.zeros((t_count, slots, 2))
    for k in range(t_count):
        slot = 0
        for i in ids:
            p = tracks[i]
            if np.isfinite(p[k, 0]):
                track_ids[k, slot] = i
                positions[k, slot] = p[k]
                ahead = p[min(k + 1, t_count - 1)]
                behind = p[max(k - 1, 0)]
                if np.isfinite(ahead[0]) and np.isfinite(behind[0]) and t_count > 1:
                    span = (min(k + 1, t_count - 1) - max(k - 1, 0)) / rate_hz
                    velocities[k, slot] = (ahead - behind) / span
                slot += 1
    if robot_velocity is None and t_count == 0:
        robot_velocity = np.zeros((0, 2))
    if goal is None and t_count == 0:
        goal = np.zeros((0, 3))
    if robot_velocity is None:
        step = np.diff(pose[:, :2], axis=0, append=pose[-1:, :2]) * rate_hz
        forward = np.sum(step * np.stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])], axis=-1), axis=-1)
        turn = np.diff(np.unwrap(pose[:, 2]), append=pose[-1, 2]) * rate_hz
        robot_velocity = np.stack([forward, turn], axis=-1)
    if goal is None:
        ahead = np.minimum(np.arange(t_count) + int(2 * rate_hz), t_count - 1)
        delta = pose[ahead, :2] - pose[:, :2]
        c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
        goal = np.stack(
            [
                c * delta[:, 0] + s * delta[:, 1],
                -s * delta[:, 0] + c * delta[:, 1],
                np.angle(np.exp(1j * (pose[ahead, 2] - pose[:, 2]))),
            ],
            axis=-1,
        )
    goal_pose = pose.copy()
    full_meta: dict[str, object] = {
        "format": "pedsimkit-dataset",
        "version": 1,
        "rate_hz": rate_hz,
        "sources": ["synthetic"],
        "frames": {"world": "odom", "robot": "base_footprint", "tracks": ["odom"], "lasers": {}},
        "map": {"size": map_size, "resolution": 0.125, "center": [0.0, 0.0], "orientation": "forward-up"},
        "start_stamp_ns": 0,
        "pedsimkit_version": "test",
        "velocity_scale": 0.5,
        "options": {"relative_velocity": False},
    }
    full_meta.update(meta or {})
    return Dataset(
        time=time,
        stamp_ns=np.round(time * 1e9).astype(np.int64),
        robot_pose=pose,
        robot_velocity=np.asarray(robot_velocity, dtype=np.float64),
        cmd_vel=np.full((t_count, 2), np.nan) if cmd_vel is None else np.asarray(cmd_vel, dtype=np.float64),
        goal=np.asarray(goal, dtype=np.float32),
        goal_pose=goal_pose,
        sensor_map=np.zeros((t_count, 1, map_size, map_size), np.float32),
        ped_map=np.zeros((t_count, 3, map_size, map_size), np.float32),
        has_laser=np.full(t_count, has_laser or laser_points is not None),
        track_ids=track_ids,
        track_positions=positions,
        track_velocities=velocities,
        track_occluded=np.zeros((t_count, slots), bool),
        track_mask=track_ids >= 0,
        meta=full_meta,
        laser_points=np.zeros((t_count, 0, 2), np.float32)
        if laser_points is None
        else np.asarray(laser_points, dtype=np.float32),
    )


def straight_robot(t_count: int, speed: float, heading: float = 0.0, start=(0.0, 0.0), rate_hz: float = RATE_HZ):
    """(T, 3) poses of a robot driving a straight line at ``speed`` m/s."""
    s = speed * np.arange(t_count) / rate_hz
    return np.stack([start[0] + s * np.cos(heading), start[1] + s * np.sin(heading), np.full(t_count, heading)], -1)


def line_track(t_count: int, start, velocity, first: int = 0, last: int | None = None, rate_hz: float = RATE_HZ):
    """(T, 2) positions of a pedestrian walking from ``start`` at ``velocity``, present in frames [first, last]."""
    k = np.arange(t_count)[:, None]
    out = np.asarray(start, float) + np.asarray(velocity, float) * (k - first) / rate_hz
    present = (k[:, 0] >= first) & (k[:, 0] <= (t_count - 1 if last is None else last))
    out[~present] = np.nan
    return out


def save(dataset: Dataset, path: Path) -> Path:
    return dataset.save(path)
