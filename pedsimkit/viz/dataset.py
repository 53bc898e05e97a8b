"""Record an imported dataset (real robot, real tracks, real laser maps) to rerun.

Every frame becomes one world state with one robot at the recorded pose and one pedestrian per
track slot (present where the track is), the robot's sensor map, pedestrian map and local target
as panels, and every laser return in the world frame (scan ``laser``, also the returns beyond the
3 m map): the same layout as a simulated episode, so a recording and its simulated re-run can be
compared side by side in the viewer.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pedsimkit.core.state import ObstacleState, PedestrianState, RobotState, WorldState
from pedsimkit.viz._frame import RobotRows
from pedsimkit.viz.config import RecorderConfig
from pedsimkit.viz.recorder import open_recorder

__all__ = ["laser_in_world", "log_dataset", "record_dataset"]

_SPECS = {"sensor_map": (0.0, 1.0), "ped_map": (-1.0, 1.0), "goal": (-np.inf, np.inf)}


def _state(dataset: Any, t: int, dt: float) -> WorldState:
    p = dataset.track_positions.shape[1]
    present = dataset.track_mask[t][None]
    peds = PedestrianState(
        position=np.nan_to_num(dataset.track_positions[t][None]),
        velocity=np.nan_to_num(dataset.track_velocities[t][None]),
        goal=np.nan_to_num(dataset.track_positions[t][None]),
        start=np.nan_to_num(dataset.track_positions[t][None]),
        radius=np.full((1, p), 0.3),
        max_speed=np.full((1, p), 2.0),
        valid=present.copy(),
        strategy=np.where(present, 0, -1).astype(np.int64),
        goal_mode=np.zeros((1, p), np.int64),
        gait_phase=np.zeros((1, p)),
    )
    pose = dataset.robot_pose[t]
    goal = dataset.goal_pose[t]
    v = float(dataset.robot_velocity[t, 0])
    robots = RobotState(
        position=pose[None, None, :2].copy(),
        heading=np.array([[pose[2]]]),
        velocity=np.array([[[v * np.cos(pose[2]), v * np.sin(pose[2])]]]),
        linear=np.array([[dataset.robot_velocity[t, 0]]]),
        angular=np.array([[dataset.robot_velocity[t, 1]]]),
        radius=np.full((1, 1), 0.17),
        goal=goal[None, None, :2].copy(),
        goal_heading=np.array([[goal[2]]]),
        valid=np.ones((1, 1), bool),
        active=np.ones((1, 1), bool),
    )
    obstacles = ObstacleState(
        vertices=np.zeros((1, 0, 2)),
        next_index=np.zeros((1, 0), np.int64),
        prev_index=np.zeros((1, 0), np.int64),
        edge_direction=np.zeros((1, 0, 2)),
        is_convex=np.zeros((1, 0), bool),
        polygon_id=np.zeros((1, 0), np.int64),
        vertex_valid=np.zeros((1, 0), bool),
        circles=np.zeros((1, 0, 3)),
        circle_valid=np.zeros((1, 0), bool),
        bounds=np.full((1, 4), np.nan),
    )
    return WorldState(peds, robots, obstacles, dt, np.array([float(dataset.time[t])]), np.array([t]), ["recorded"])


def laser_in_world(dataset: Any, t: int) -> tuple[np.ndarray, np.ndarray]:
    """The laser returns of frame ``t`` in the world frame: points (1, B, 2) m and returned (1, B) bool.

    Every return is shown, also those beyond the 3 m sensor map (``laser_points`` is in the robot
    frame, placed with the recorded robot pose).
    """
    local = np.asarray(dataset.laser_points[t], dtype=np.float64)
    returned = np.isfinite(local[:, 0])
    x, y, yaw = dataset.robot_pose[t]
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.where(returned[:, None], local, 0.0)
    world = np.stack([x + c * local[:, 0] - s * local[:, 1], y + s * local[:, 0] + c * local[:, 1]], axis=-1)
    return world[None], returned[None]


def log_dataset(recorder: Any, dataset: Any, max_frames: int | None = None, scene: str = "recording") -> None:
    """Log the frames of ``dataset`` into an open recorder (environment 0), as :func:`record_dataset` does."""
    frames = len(dataset) if max_frames is None else min(len(dataset), max_frames)
    # Each frame advances the timeline by its own interval, so it follows `time` even at an uneven rate.
    steps = np.diff(dataset.time, prepend=dataset.time[0] - 0.1) if len(dataset) else np.zeros(0)
    steps = np.where(steps > 0, steps, 1e-3)
    for t in range(frames):
        rows = RobotRows(
            slots=np.array([0]),
            observations={
                "sensor_map": dataset.sensor_map[t : t + 1],
                "ped_map": dataset.ped_map[t : t + 1],
                "goal": dataset.goal[t : t + 1],
            },
            specs=_SPECS,
        )
        recorder.log_state(
            _state(dataset, t, float(steps[t])),
            robot_rows={0: rows},
            scans={0: {"laser": laser_in_world(dataset, t)}},
            scene_names=[scene],
        )


def record_dataset(dataset: Any, path: str | Path, max_frames: int | None = None) -> Path:
    """Write ``dataset`` (a :class:`pedsimkit.io.Dataset`) to a rerun recording at ``path``."""
    recorder = open_recorder(path, RecorderConfig(envs=[0], legs=False))
    try:
        log_dataset(recorder, dataset, max_frames)
    finally:
        recorder.close()
    return Path(path)
