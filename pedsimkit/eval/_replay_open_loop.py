"""Open-loop validation: a policy's action on every recorded frame, against the recorded motion.

For frame ``t`` the policy reads ``sensor_map[t]``, ``ped_map[t]`` and ``goal[t]`` (the groups its
network reads) and chooses (v, w). The recorded motion at ``t`` is ``cmd_vel[t]`` where the bag had
commands, else ``robot_velocity[t]`` (odometry or pose differences). Both are rolled forward from
the recorded pose with constant (v, w) on the unicycle's exact arcs, every ``rollout_dt`` up to
``horizon``, against the pedestrians present at ``t``: each at its recorded future position while
its track goes on (linear between frames), at constant velocity from ``t`` where it does not. A
rollout collides when the robot disc comes within ``robot_radius + pedestrian_radius`` of a
pedestrian's centre at any rollout time after ``t``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit._tracks import positions_by_track_id
from pedsimkit.core.scene import DEFAULT_PEDESTRIAN_RADIUS, DEFAULT_ROBOT_RADIUS
from pedsimkit.envs.actions import DISCRETE_ACTIONS, nearest_discrete_action
from pedsimkit.errors import ConfigError
from pedsimkit.eval.metrics import mean_interval, wilson_interval
from pedsimkit.io import Dataset

__all__ = [
    "OpenLoopConfig",
    "OpenLoopResult",
    "motion_summary",
    "predicted_collisions",
    "recorded_motion",
    "unicycle_rollout",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Interval = tuple[float, float, float]


@dataclass(frozen=True)
class OpenLoopConfig:
    """Settings of the open-loop validation.

    Attributes:
        horizon: how far (v, w) is rolled forward, s.
        rollout_dt: rollout step, s.
        robot_radius: m.
        pedestrian_radius: m.
        tolerance_v: |v - v_recorded| counted as agreeing, m/s (half the 0.2 m/s step of the discrete actions).
        tolerance_w: |w - w_recorded| counted as agreeing, rad/s (half the 0.3 rad/s step).
        batch: frames per policy call and per rollout chunk.
    """

    horizon: float = 1.5
    rollout_dt: float = 0.1
    robot_radius: float = DEFAULT_ROBOT_RADIUS
    pedestrian_radius: float = DEFAULT_PEDESTRIAN_RADIUS
    tolerance_v: float = 0.1
    tolerance_w: float = 0.15
    batch: int = 512

    def __post_init__(self) -> None:
        for option, value in (("--horizon", self.horizon), ("rollout_dt", self.rollout_dt)):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{option}: must be a positive number of seconds, got {value!r}")

    @property
    def rollout_times(self) -> FloatArray:
        """(J,) s after the frame: rollout_dt, 2 rollout_dt, ..., horizon."""
        count = max(1, round(self.horizon / self.rollout_dt))
        return self.horizon * np.arange(1, count + 1) / count


@dataclass
class OpenLoopResult:
    """Per-frame commands and rollouts, and their summary.

    Attributes:
        commands: (T, 2) float64, the policy's (v m/s, w rad/s) per frame.
        actions: (T,) int64 discrete action indices, or None for a continuous policy.
        recorded: (T, 2) float64, the recorded (v, w) per frame.
        from_cmd_vel: (T,) bool, the recorded motion is the command (else the measured velocity).
        collision: {"policy": (T,) bool, "recorded": (T,) bool} predicted collisions.
        min_distance: {"policy": (T,), "recorded": (T,)} float64, m, smallest predicted surface
            distance over the horizon (inf without pedestrians).
        rows: {"policy": {...}, "recorded": {...}} metric -> (mean, low, high) with 95 % intervals.
        distribution: action statistics (histograms) for the report and the JSON file.
    """

    commands: FloatArray
    actions: NDArray[np.int64] | None
    recorded: FloatArray
    from_cmd_vel: BoolArray
    collision: dict[str, BoolArray]
    min_distance: dict[str, FloatArray]
    rows: dict[str, dict[str, Interval]] = field(default_factory=dict)
    distribution: dict[str, Any] = field(default_factory=dict)


def recorded_motion(dataset: Dataset) -> tuple[FloatArray, BoolArray]:
    """The recorded (v, w) (T, 2): ``cmd_vel`` where it is finite, else ``robot_velocity``; and (T,) cmd_vel used."""
    has_cmd = np.all(np.isfinite(dataset.cmd_vel), axis=-1)
    motion = np.where(has_cmd[:, None], dataset.cmd_vel, dataset.robot_velocity)
    return motion.astype(np.float64), has_cmd


def unicycle_rollout(pose: FloatArray, commands: FloatArray, times: FloatArray) -> FloatArray:
    """Robot positions (M, J, 2), m, world frame, after ``times`` (J,) s of constant (v, w) from ``pose`` (M, 3).

    Exact arcs: straight where |w| < 1e-9, else a circle of radius v / w (the world's integration).
    """
    x, y, yaw = pose[:, 0:1], pose[:, 1:2], pose[:, 2:3]
    v, w = commands[:, 0:1], commands[:, 1:2]
    s = times[None, :]
    straight = np.abs(w) < 1e-9
    safe_w = np.where(straight, 1.0, w)
    heading = yaw + w * s
    dx = np.where(straight, v * s * np.cos(yaw), v / safe_w * (np.sin(heading) - np.sin(yaw)))
    dy = np.where(straight, v * s * np.sin(yaw), -v / safe_w * (np.cos(heading) - np.cos(yaw)))
    return np.stack([x + dx, y + dy], axis=-1)


def _future_positions(dataset: Dataset, frames: NDArray[np.int64], times: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Positions (M, J, P, 2) of the pedestrians present at ``frames`` (M,, contiguous) ``times`` (J,) s later.

    A track's recorded position where it is seen at both frames around the time (linear between
    them), else its position at the frame plus its velocity times the delay. Also returns (M, P)
    presence at the frames.
    """
    t = dataset.time
    present = dataset.track_mask[frames]  # (M, P)
    query = t[frames][:, None] + times[None, :]  # (M, J)
    g = np.clip(np.searchsorted(t, query, side="right") - 1, 0, t.size - 1)
    nxt = np.minimum(g + 1, t.size - 1)
    span = t[nxt] - t[g]
    a = np.where(span > 0, np.clip((query - t[g]) / np.where(span > 0, span, 1.0), 0.0, 1.0), 0.0)
    constant = (
        dataset.track_positions[frames][:, None]
        + times[None, :, None, None] * dataset.track_velocities[frames][:, None]
    )
    # Positions by track id over the frames the chunk reaches: (F, U, 2), NaN where an id is absent.
    f_lo, f_hi = int(frames[0]), int(nxt.max()) + 1
    unique, dense = positions_by_track_id(
        dataset.track_ids[f_lo:f_hi], dataset.track_mask[f_lo:f_hi], dataset.track_positions[f_lo:f_hi]
    )
    if unique.size == 0:
        return constant, present
    column = np.clip(np.searchsorted(unique, dataset.track_ids[frames]), 0, unique.size - 1)[:, None, :]  # (M, 1, P)
    lo = dense[(g - f_lo)[:, :, None], column]  # (M, J, P, 2)
    hi = dense[(nxt - f_lo)[:, :, None], column]
    known = np.isfinite(lo[..., 0]) & np.isfinite(hi[..., 0]) & (query <= t[-1])[..., None] & present[:, None, :]
    blended = lo + a[..., None, None] * (hi - lo)
    return np.where(known[..., None], blended, constant), present


def predicted_collisions(
    dataset: Dataset, commands: FloatArray, config: OpenLoopConfig
) -> tuple[BoolArray, FloatArray]:
    """Predicted collision (T,) and smallest surface distance (T,) m of constant ``commands`` (T, 2) from each frame.

    Chunks of ``config.batch`` frames; no loop per frame.
    """
    count = len(dataset)
    times = config.rollout_times
    reach = config.robot_radius + config.pedestrian_radius
    collision = np.zeros(count, dtype=bool)
    nearest = np.full(count, np.inf)
    for lo in range(0, count, config.batch):
        frames = np.arange(lo, min(lo + config.batch, count))
        robot = unicycle_rollout(dataset.robot_pose[frames], commands[frames], times)  # (M, J, 2)
        peds, present = _future_positions(dataset, frames, times)  # (M, J, P, 2), (M, P)
        gap = np.linalg.norm(peds - robot[:, :, None, :], axis=-1) - reach  # (M, J, P)
        gap = np.where(present[:, None, :], gap, np.inf)
        smallest = gap.min(axis=(1, 2)) if gap.shape[2] else np.full(len(frames), np.inf)
        nearest[frames] = smallest
        collision[frames] = smallest < 0.0
    return collision, nearest


def _rate(flags: BoolArray) -> Interval:
    k, n = int(np.sum(flags)), int(flags.size)
    low, high = wilson_interval(k, n)
    return (k / n if n else math.nan, low, high)


def _correlation(a: FloatArray, b: FloatArray) -> Interval:
    """Pearson correlation with a Fisher-z 95 % interval; NaN when either side is constant."""
    n = a.size
    if n < 3 or np.std(a) < 1e-12 or np.std(b) < 1e-12:
        return (math.nan, math.nan, math.nan)
    r = float(np.clip(np.corrcoef(a, b)[0, 1], -1.0, 1.0))
    if abs(r) >= 1.0 - 1e-12 or n < 4:
        return (r, r, r)
    z, half = math.atanh(r), 1.96 / math.sqrt(n - 3)
    return (r, math.tanh(z - half), math.tanh(z + half))


def motion_summary(
    commands: FloatArray,
    collision: BoolArray,
    min_distance: FloatArray,
    reference: FloatArray | None = None,
    config: OpenLoopConfig | None = None,
) -> dict[str, Interval]:
    """Metrics of one row: speeds, predicted collisions and, against ``reference`` (T, 2), agreement."""
    cfg = config or OpenLoopConfig()
    row: dict[str, Interval] = {
        "mean_v": mean_interval(commands[:, 0].tolist()),
        "mean_abs_w": mean_interval(np.abs(commands[:, 1]).tolist()),
        "predicted_collision_rate": _rate(collision),
        "predicted_min_distance": mean_interval(min_distance[np.isfinite(min_distance)].tolist()),
    }
    if reference is not None:
        dv, dw = np.abs(commands[:, 0] - reference[:, 0]), np.abs(commands[:, 1] - reference[:, 1])
        row["mae_v"] = mean_interval(dv.tolist())
        row["mae_w"] = mean_interval(dw.tolist())
        row["within_tolerance"] = _rate((dv <= cfg.tolerance_v) & (dw <= cfg.tolerance_w))
        row["same_discrete_action"] = _rate(nearest_discrete_action(commands) == nearest_discrete_action(reference))
        row["corr_v"] = _correlation(commands[:, 0], reference[:, 0])
        row["corr_w"] = _correlation(commands[:, 1], reference[:, 1])
    return row


def distribution(commands: FloatArray, actions: NDArray[np.int64] | None, recorded: FloatArray) -> dict[str, Any]:
    """Histograms: over the 28 actions (the policy's own, and the recorded motion's nearest), and of v and w."""
    v_edges = np.linspace(0.0, 0.6, 7)
    w_edges = np.linspace(-0.9, 0.9, 7)
    chosen = actions if actions is not None else nearest_discrete_action(commands)
    return {
        "actions": DISCRETE_ACTIONS.tolist(),
        "policy_action_counts": np.bincount(chosen, minlength=len(DISCRETE_ACTIONS)).tolist(),
        "policy_actions_are_nearest": actions is None,
        "recorded_nearest_action_counts": np.bincount(
            nearest_discrete_action(recorded), minlength=len(DISCRETE_ACTIONS)
        ).tolist(),
        "v_edges": v_edges.tolist(),
        "policy_v_counts": np.histogram(np.clip(commands[:, 0], 0.0, 0.6), v_edges)[0].tolist(),
        "recorded_v_counts": np.histogram(np.clip(recorded[:, 0], 0.0, 0.6), v_edges)[0].tolist(),
        "w_edges": w_edges.tolist(),
        "policy_w_counts": np.histogram(np.clip(commands[:, 1], -0.9, 0.9), w_edges)[0].tolist(),
        "recorded_w_counts": np.histogram(np.clip(recorded[:, 1], -0.9, 0.9), w_edges)[0].tolist(),
    }
