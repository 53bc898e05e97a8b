"""Open-loop validation: a policy's action on every recorded frame, against the recorded motion.

For frame ``t`` the policy reads ``sensor_map[t]``, ``ped_map[t]`` and ``goal[t]`` (the groups its
network reads) and chooses (v, w). The recorded motion at ``t`` is ``cmd_vel[t]`` where the bag had
commands, else ``robot_velocity[t]`` (odometry or pose differences). Both are rolled forward from
the recorded pose with constant (v, w) on the unicycle's exact arcs, every ``rollout_dt`` up to
``horizon``, against the pedestrians present at ``t``: each at its recorded future position while
its track goes on (linear between frames), at constant velocity from ``t`` where it does not. A
rollout collides when the robot disc comes within ``robot_radius + pedestrian_radius`` of a
pedestrian's centre at any rollout time after ``t``.

Laser safety (datasets with ``laser_points``): the clearance of the robot footprint to the nearest
laser return, measured on every frame where the robot was, and predicted for each command over
the horizon against the frame's *static* returns (those not within ``dynamic_radius`` of a tracked
person, who is checked by its track instead). A clearance below ``collision_margin`` is a
collision. Rates have Wilson intervals, percentiles distribution-free (order-statistic) ones.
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
    "clearance_summary",
    "laser_clearance_now",
    "motion_summary",
    "predicted_collisions",
    "predicted_laser_clearance",
    "quantile_interval",
    "recorded_motion",
    "straight_commands",
    "track_clearance_now",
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
        collision_margin: a clearance (footprint to laser return, or disc to disc) below this is a
            collision, m: laser range noise (a few cm) and the rollout's 0.1 s sampling (up to
            3 cm between samples at 0.6 m/s) make a smaller gap indistinguishable from contact.
        near_distance: clearances below this are counted as "near", m.
        dynamic_radius: laser returns this close to a tracked person's centre are that person's
            (checked through the track), not static obstacles, m.
    """

    horizon: float = 1.5
    rollout_dt: float = 0.1
    robot_radius: float = DEFAULT_ROBOT_RADIUS
    pedestrian_radius: float = DEFAULT_PEDESTRIAN_RADIUS
    tolerance_v: float = 0.1
    tolerance_w: float = 0.15
    batch: int = 512
    collision_margin: float = 0.05
    near_distance: float = 0.2
    dynamic_radius: float = 0.5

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
        rows: {"policy": {...}, "straight": {...}, "recorded": {...}} metric -> (value, low, high)
            with 95 % intervals.
        distribution: action statistics (histograms) for the report and the JSON file.
        laser_clearance: {row: (T,)} float64, m, smallest predicted clearance of the footprint to
            the static laser returns over the horizon (inf: no return; NaN: no scan at the frame).
        clearance_now: {"laser": (T,), "people": (T,)} float64, m, the recorded robot's clearance at
            each frame (laser: footprint to nearest return, NaN without a scan; people: disc to
            disc, inf without anyone).
        straight: (T, 2) the ``straight`` reference's (v, w) toward the frame's local target.
        agreement: whether the command agreement is reported (not for a synthetic recorded robot).
    """

    commands: FloatArray
    actions: NDArray[np.int64] | None
    recorded: FloatArray
    from_cmd_vel: BoolArray
    collision: dict[str, BoolArray]
    min_distance: dict[str, FloatArray]
    rows: dict[str, dict[str, Interval]] = field(default_factory=dict)
    distribution: dict[str, Any] = field(default_factory=dict)
    laser_clearance: dict[str, FloatArray] = field(default_factory=dict)
    clearance_now: dict[str, FloatArray] = field(default_factory=dict)
    straight: FloatArray | None = None
    agreement: bool = True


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


def straight_commands(
    goal: NDArray[np.floating[Any]],
    dt: float = 0.1,
    max_linear_speed: float = 0.6,
    max_angular_speed: float = 0.9,
    heading_gain: float = 2.0,
    turn_in_place_above: float = 0.6,
) -> FloatArray:
    """(T, 2) (v m/s, w rad/s) of the ``straight`` policy toward ``goal`` (T, 3) (x m, y m in the robot frame).

    The same rule as :class:`~pedsimkit.policies.straight.StraightToGoal` with its defaults: turn
    toward the target, drive at it once the heading error is below ``turn_in_place_above``.
    """
    g = np.asarray(goal, dtype=np.float64)
    error = np.arctan2(g[:, 1], g[:, 0])
    distance = np.hypot(g[:, 0], g[:, 1])
    w = np.clip(heading_gain * error, -max_angular_speed, max_angular_speed)
    v = np.where(np.abs(error) > turn_in_place_above, 0.0, np.minimum(max_linear_speed, distance / dt))
    return np.stack([v, w], axis=-1)


def _static_returns(dataset: Dataset, frames: NDArray[np.int64], config: OpenLoopConfig) -> FloatArray:
    """(M, B, 2) laser returns of ``frames`` in the robot frame; NaN for no return and for a tracked person's."""
    points = dataset.laser_points[frames].astype(np.float64)
    if dataset.track_positions.shape[1]:
        pose = dataset.robot_pose[frames]
        rel = dataset.track_positions[frames] - pose[:, None, :2]
        c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
        local = np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]], axis=-1)
        gap = np.linalg.norm(points[:, :, None, :] - local[:, None, :, :], axis=-1)  # (M, B, P)
        person = np.any((gap < config.dynamic_radius) & dataset.track_mask[frames][:, None, :], axis=-1)
        points = np.where(person[..., None], np.nan, points)
    return points


def laser_clearance_now(dataset: Dataset, config: OpenLoopConfig | None = None) -> FloatArray:
    """(T,) m, clearance of the recorded robot's footprint to the nearest laser return at each frame.

    Every return counts (people's legs too). NaN on frames without a scan, inf where a scan has no return.
    """
    cfg = config or OpenLoopConfig()
    out = np.full(len(dataset), np.nan)
    if dataset.laser_points.shape[1] == 0:
        return out
    with np.errstate(invalid="ignore"):
        distance = np.linalg.norm(dataset.laser_points.astype(np.float64), axis=-1)
        nearest = np.where(np.isfinite(distance), distance, np.inf).min(axis=1)
    out[dataset.has_laser] = nearest[dataset.has_laser] - cfg.robot_radius
    return out


def track_clearance_now(dataset: Dataset, config: OpenLoopConfig | None = None) -> FloatArray:
    """(T,) m, disc-to-disc clearance of the recorded robot to the nearest tracked person (inf: nobody)."""
    cfg = config or OpenLoopConfig()
    if dataset.track_positions.shape[1] == 0:
        return np.full(len(dataset), np.inf)
    centre = np.linalg.norm(dataset.track_positions - dataset.robot_pose[:, None, :2], axis=-1)
    gap = np.where(dataset.track_mask, centre - cfg.robot_radius - cfg.pedestrian_radius, np.inf)
    return np.asarray(gap.min(axis=1), dtype=np.float64)


def predicted_laser_clearance(dataset: Dataset, commands: FloatArray, config: OpenLoopConfig) -> FloatArray:
    """(T,) m, smallest clearance of the footprint to the frame's static laser returns while
    ``commands`` (T, 2) are held over the horizon (inf: no static return; NaN: no scan at the frame).

    The rollout runs in the robot frame of each frame, where the returns were measured.
    """
    count = len(dataset)
    out = np.full(count, np.nan)
    if dataset.laser_points.shape[1] == 0:
        return out
    times = config.rollout_times
    chunk = max(1, config.batch // 8)  # (chunk, J, B, 2) distances: about 8 MB for 512 beams
    for lo in range(0, count, chunk):
        frames = np.arange(lo, min(lo + chunk, count))
        path = unicycle_rollout(np.zeros((len(frames), 3)), commands[frames], times)  # (M, J, 2) robot frame
        points = _static_returns(dataset, frames, config)  # (M, B, 2)
        with np.errstate(invalid="ignore"):
            gap = np.linalg.norm(points[:, None, :, :] - path[:, :, None, :], axis=-1)  # (M, J, B)
            nearest = np.where(np.isfinite(gap), gap, np.inf).min(axis=(1, 2))
        out[frames] = nearest - config.robot_radius
    out[~dataset.has_laser] = np.nan
    return out


def quantile_interval(values: FloatArray, q: float, z: float = 1.96) -> Interval:
    """The ``q`` quantile of finite ``values`` with a distribution-free 95 % interval (order statistics
    whose ranks bound ``n q`` by ``z`` binomial standard deviations). NaN values are left out, inf
    values kept (a clearance of inf: nothing in range); NaN without values."""
    x = np.sort(values[~np.isnan(values)])
    n = x.size
    if n == 0:
        return (math.nan, math.nan, math.nan)
    half = z * math.sqrt(n * q * (1.0 - q))
    lo = int(np.clip(math.floor(n * q - half), 0, n - 1))
    hi = int(np.clip(math.ceil(n * q + half), 0, n - 1))
    return (float(np.quantile(x, q, method="inverted_cdf")), float(x[lo]), float(x[hi]))


def clearance_summary(
    clearance: FloatArray, config: OpenLoopConfig, prefix: str, margin: float | None = None
) -> dict[str, Interval]:
    """Rates below ``margin`` (default the collision margin) and the near distance, minimum, 5th
    percentile and median of a clearance (m) over the frames where it is defined (NaN frames left
    out; inf counts as clear). Keys ``{prefix}_collision_rate``, ``_near_rate``, ``_min``, ``_p05``, ``_p50``."""
    defined = clearance[~np.isnan(clearance)]
    out: dict[str, Interval] = {}
    if defined.size == 0:
        return out
    finite = defined[np.isfinite(defined)]
    out[f"{prefix}_collision_rate"] = _rate(defined < (config.collision_margin if margin is None else margin))
    out[f"{prefix}_near_rate"] = _rate(defined < config.near_distance)
    smallest = float(finite.min()) if finite.size else math.inf
    out[f"{prefix}_min"] = (smallest, math.nan, math.nan)
    out[f"{prefix}_p05"] = quantile_interval(defined, 0.05)
    out[f"{prefix}_p50"] = quantile_interval(defined, 0.5)
    return out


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
