"""Validation on real recordings: open loop on every recorded frame, and reactive replay (docs/validation.md).

- **Open loop** (:func:`open_loop`): the policy's action on every frame of a replay dataset, fed the
  recorded maps and target; action statistics, agreement with the recorded motion, and the rate of
  predicted collisions when its (v, w) is rolled forward among the recorded pedestrians, beside the
  same for the recorded motion (:mod:`pedsimkit.eval._replay_open_loop`).
- **Reactive replay** (:func:`~pedsimkit.eval._replay_closed_loop.run_replay`): the policy drives a
  virtual robot through windows of the recording among ``replay`` pedestrians that walk their
  tracks and hand over to a base strategy near the robot; the metrics of ``pedsimkit evaluate``,
  beside the recorded robot over the same windows.

:func:`validate` runs either or both for a policy given as a checkpoint path or a plug-in name.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pedsimkit.core.policy import Policy
from pedsimkit.errors import ConfigError
from pedsimkit.eval._replay_closed_loop import (
    ReplayConfig,
    ReplayWindow,
    recorded_records,
    replay_scene,
    replay_windows,
    run_replay,
)
from pedsimkit.eval._replay_open_loop import (
    OpenLoopConfig,
    OpenLoopResult,
    distribution,
    motion_summary,
    predicted_collisions,
    recorded_motion,
    unicycle_rollout,
)
from pedsimkit.eval.metrics import EpisodeRecord, MetricSummary, summarize
from pedsimkit.eval.runner import resolve_policy
from pedsimkit.io import Dataset, load_dataset

__all__ = [
    "OpenLoopConfig",
    "OpenLoopResult",
    "ReplayConfig",
    "ReplayWindow",
    "ValidationResult",
    "check_observations",
    "open_loop",
    "open_loop_table",
    "replay_scene",
    "replay_table",
    "replay_windows",
    "unicycle_rollout",
    "validate",
]

Mode = Literal["open-loop", "replay", "both"]
MODES: tuple[str, ...] = ("open-loop", "replay", "both")

_DATASET_KEYS = {"sensor_map": "sensor_map", "ped_map": "ped_map", "goal": "goal"}
"""Observation key of the simulator -> dataset key holding the recorded observation."""


@dataclass
class ValidationResult:
    """Everything :func:`validate` measured.

    Attributes:
        policy: the policy as given.
        dataset: the dataset file.
        frames: T.
        duration: s from the first to the last frame.
        open_loop: the open-loop result, or None when not run (``notes`` says why).
        replay: summary of the closed-loop episodes, or None when not run.
        recorded: summary of the recorded robot over the same windows (the reference), or None.
        records / recorded_records: the episodes behind them.
        windows: the replay windows; skipped_windows: how many had a robot standing still.
        notes: lines for the user (modes skipped, missing laser, ...).
        wall_time: seconds per part (``open_loop``, ``replay``).
    """

    policy: str
    dataset: str
    frames: int
    duration: float
    open_loop: OpenLoopResult | None = None
    open_loop_config: OpenLoopConfig | None = None
    replay: MetricSummary | None = None
    recorded: MetricSummary | None = None
    records: list[EpisodeRecord] = field(default_factory=list)
    recorded_records: list[EpisodeRecord] = field(default_factory=list)
    replay_config: ReplayConfig | None = None
    windows: list[ReplayWindow] = field(default_factory=list)
    skipped_windows: int = 0
    notes: list[str] = field(default_factory=list)
    wall_time: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """A JSON-able dict: config, metrics with ``_ci95`` intervals, histograms, windows, notes."""
        out: dict[str, Any] = {
            "policy": self.policy,
            "dataset": self.dataset,
            "frames": self.frames,
            "duration_s": self.duration,
            "notes": list(self.notes),
            "wall_time_s": {k: round(v, 3) for k, v in self.wall_time.items()},
        }
        if self.open_loop is not None and self.open_loop_config is not None:
            ol = self.open_loop
            out["open_loop"] = {
                "config": _finite(vars(self.open_loop_config)),
                "frames_with_cmd_vel": int(ol.from_cmd_vel.sum()),
                **{row: _interval_json(values) for row, values in ol.rows.items()},
                "distribution": ol.distribution,
            }
        if self.replay is not None and self.replay_config is not None:
            out["replay"] = {
                "config": _finite(
                    {
                        **vars(self.replay_config),
                        "stride": self.replay_config.resolved_stride,
                        "goal_horizon": self.replay_config.resolved_goal_horizon,
                    }
                ),
                "policy": self.replay.to_json(),
                "recorded": self.recorded.to_json() if self.recorded is not None else None,
                "windows": [{"index": w.index, "start_s": w.start, "length_s": w.length} for w in self.windows],
                "skipped_windows": self.skipped_windows,
                "episodes": [r.to_json() for r in self.records],
            }
        return out


def _finite(values: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        elif isinstance(value, tuple):
            value = list(value)
        out[key] = value
    return out


def _interval_json(values: Mapping[str, tuple[float, float, float]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, (mean, low, high) in values.items():
        out[name] = mean if math.isfinite(mean) else None
        out[f"{name}_ci95"] = [v if math.isfinite(v) else None for v in (low, high)]
    return out


# --- open loop ----------------------------------------------------------------------------------


def _map_settings(sensors: Mapping[str, Any], name: str) -> Any:
    """The validated parameters of the policy's ``sensor-map`` or ``ped-map`` sensor (defaults filled)."""
    from pedsimkit.sensors.ped_map import PedestrianMapParams
    from pedsimkit.sensors.sensor_map import SensorMapParams

    model = SensorMapParams if name == "sensor-map" else PedestrianMapParams
    return model.model_validate(dict(sensors.get(name) or {}))


def _same(theirs: Any, ours: Any) -> bool:
    """A meta value of the dataset equals a sensor setting (numbers within 1e-9)."""
    if isinstance(ours, str):
        return bool(theirs == ours)
    try:
        return bool(np.allclose(np.asarray(theirs, dtype=np.float64), np.asarray(ours, dtype=np.float64), atol=1e-9))
    except (TypeError, ValueError):
        return False


def check_observations(loaded: Any, dataset: Dataset, source: str) -> list[str]:
    """Check that the dataset holds what the policy's network reads, as the policy was trained to see it.

    Args:
        loaded: a :class:`~pedsimkit.policies.ppo_policy.LoadedPolicy`.
        dataset: the dataset.
        source: the dataset's file, for messages.

    Returns:
        notes (e.g. no laser in the recording).

    Raises:
        ConfigError: a group the dataset lacks, a shape, map geometry or velocity encoding that differs.
    """
    notes: list[str] = []
    sensors = loaded.config.env.sensors
    for group in loaded.groups:
        key = _DATASET_KEYS.get(group)
        if key is None:
            raise ConfigError(
                f"{loaded.path}: the policy reads observation {group!r}, which a replay dataset does not hold "
                f"(it holds {', '.join(_DATASET_KEYS)})"
            )
        have = tuple(getattr(dataset, key).shape[1:])
        want = tuple(loaded.shapes[group])
        if have != want:
            raise ConfigError(f"{source}: {key} has shape {have} per frame, the policy {loaded.path} reads {want}")
    geometry = dataset.meta.get("map", {})
    for group, sensor in (("sensor_map", "sensor-map"), ("ped_map", "ped-map")):
        if group not in loaded.groups:
            continue
        grid = _map_settings(sensors, sensor).map
        for name, flag in (("resolution", "--map-resolution"), ("center", None), ("orientation", None)):
            theirs, ours = geometry.get(name), getattr(grid, name)
            if theirs is not None and not _same(theirs, ours):
                hint = f" (re-import with {flag} {ours})" if flag else ""
                raise ConfigError(f"{source}: the maps have {name} {theirs}, the policy was trained on {ours}{hint}")
    if "ped_map" in loaded.groups:
        ped = _map_settings(sensors, "ped-map")
        relative = bool(dataset.meta.get("options", {}).get("relative_velocity", False))
        if relative != (ped.velocity == "relative"):
            fix = "with --relative-velocity" if ped.velocity == "relative" else "without --relative-velocity"
            raise ConfigError(
                f"{source}: pedestrian velocities are {'relative' if relative else 'absolute'}, the policy reads "
                f"{ped.velocity} ones (re-import {fix})"
            )
        from pedsimkit.sensors.ped_map import PedestrianMap

        scale, theirs = PedestrianMap(ped).velocity_scale, dataset.meta.get("velocity_scale")
        if theirs is not None and abs(float(theirs) - scale) > 1e-9:
            raise ConfigError(
                f"{source}: pedestrian velocities are scaled by {theirs} m/s, the policy by {scale} m/s "
                f"(re-import with --velocity-scale {scale})"
            )
    if "sensor_map" in loaded.groups and not dataset.has_laser.any():
        if "ped_map" not in loaded.groups:
            raise ConfigError(
                f"{source}: no frame has a laser scan and the policy {loaded.path} reads only the sensor map: it would "
                "see nobody; use a policy with the pedestrian map (PPO-PSD/PSC) or a recording with laser"
            )
        notes.append("the recording has no laser scans: its sensor maps are all zero (no obstacles, no footprint)")
    return notes


def open_loop(loaded: Any, dataset: Dataset, config: OpenLoopConfig | None = None) -> OpenLoopResult:
    """The policy's deterministic action on every frame, with its predicted collisions and agreement.

    Args:
        loaded: a :class:`~pedsimkit.policies.ppo_policy.LoadedPolicy` (checked with
            :func:`check_observations` first).
        dataset: T >= 1 frames.
        config: horizon, radii, tolerances.
    """
    cfg = config or OpenLoopConfig()
    count = len(dataset)
    actions = np.zeros(count, np.int64) if loaded.discrete else None
    commands = np.zeros((count, 2))
    for lo in range(0, count, cfg.batch):
        chunk = slice(lo, min(lo + cfg.batch, count))
        observation = {g: getattr(dataset, _DATASET_KEYS[g])[chunk].astype(np.float32) for g in loaded.groups}
        chosen = loaded.actions(observation)
        commands[chunk] = loaded.commands(chosen)
        if actions is not None:
            actions[chunk] = np.rint(chosen).astype(np.int64)
    recorded, from_cmd = recorded_motion(dataset)
    collision, nearest = {}, {}
    for row, motion in (("policy", commands), ("recorded", recorded)):
        collision[row], nearest[row] = predicted_collisions(dataset, motion, cfg)
    rows = {
        "policy": motion_summary(commands, collision["policy"], nearest["policy"], recorded, cfg),
        "recorded": motion_summary(recorded, collision["recorded"], nearest["recorded"]),
    }
    return OpenLoopResult(
        commands, actions, recorded, from_cmd, collision, nearest, rows, distribution(commands, actions, recorded)
    )


# --- both ---------------------------------------------------------------------------------------


def validate(
    policy: str | Policy,
    dataset: str | Path,
    mode: Mode = "both",
    open_loop_config: OpenLoopConfig | None = None,
    replay_config: ReplayConfig | None = None,
    label: str | None = None,
    on_step: Any = None,
) -> ValidationResult:
    """Validate ``policy`` on a replay dataset.

    Args:
        policy: a checkpoint / policy file path, a policy plug-in name, or a policy object.
        dataset: a ``.npz`` from ``pedsimkit import-bag``.
        mode: ``open-loop``, ``replay`` or ``both``. Open loop needs a policy that reads
            observations; for a world-state policy (``orca``, ``straight``) ``both`` runs only the
            replay and says so in ``notes``.
        open_loop_config / replay_config: settings (defaults when None).
        label: the policy's name in reports; ``str(policy)`` by default.
        on_step: called after every replay step with (env, observation, commands, info), e.g. a
            recorder's ``log_env_step``.

    Raises:
        DataError: a missing or invalid dataset.
        ConfigError: an unknown mode, an empty dataset, open loop for a world-state policy, or a
            policy whose observations the dataset does not hold.
    """
    if mode not in MODES:
        raise ConfigError(f"--mode: expected one of {', '.join(MODES)}, got {mode!r}")
    path = Path(dataset)
    data = load_dataset(path)
    if len(data) == 0:
        raise ConfigError(f"{path}: the dataset has no frames")
    agent = resolve_policy(policy) if isinstance(policy, str) else policy
    name = label or (policy if isinstance(policy, str) else agent.name)
    result = ValidationResult(str(name), str(path), len(data), float(data.time[-1] - data.time[0]))
    loaded = getattr(agent, "loaded", None)
    if mode in ("open-loop", "both"):
        if loaded is None:
            reason = (
                f"policy {name!r} reads the world state, not observations: open-loop validation needs a "
                "trained policy (a checkpoint)"
            )
            if mode == "open-loop":
                raise ConfigError(f"{reason}; use --mode replay")
            result.notes.append(f"open loop skipped: {reason}")
        else:
            result.notes += check_observations(loaded, data, str(path))
            started = time.perf_counter()
            result.open_loop_config = open_loop_config or OpenLoopConfig()
            result.open_loop = open_loop(loaded, data, result.open_loop_config)
            result.wall_time["open_loop"] = time.perf_counter() - started
    if mode in ("replay", "both"):
        cfg = replay_config or ReplayConfig()
        started = time.perf_counter()
        world = loaded.config.env.world if loaded is not None else None
        records, windows, skipped = run_replay(agent, data, str(path), cfg, str(name), world, on_step)
        result.wall_time["replay"] = time.perf_counter() - started
        result.replay_config, result.records, result.windows, result.skipped_windows = cfg, records, windows, skipped
        result.replay = summarize(records)
        result.recorded_records = recorded_records(data, windows, cfg, world)
        result.recorded = summarize(result.recorded_records)
        if skipped:
            result.notes.append(
                f"{skipped} window(s) skipped: the recorded robot moved less than {cfg.min_goal_distance:g} m"
            )
    return result


# --- tables -------------------------------------------------------------------------------------


def _cell(values: Mapping[str, tuple[float, float, float]] | None, name: str, digits: int) -> str:
    if values is None or name not in values or not math.isfinite(values[name][0]):
        return "-"
    mean, low, high = values[name]
    if not (math.isfinite(low) and math.isfinite(high)) or (low == mean == high):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


OPEN_LOOP_ROWS = [
    ("mean_v", "mean v, m/s", 3),
    ("mean_abs_w", "mean abs(w), rad/s", 3),
    ("predicted_collision_rate", "predicted collision rate", 3),
    ("predicted_min_distance", "predicted min distance, m", 2),
    ("mae_v", "v MAE vs recorded, m/s", 3),
    ("mae_w", "w MAE vs recorded, rad/s", 3),
    ("within_tolerance", "within tolerance", 3),
    ("same_discrete_action", "same discrete action", 3),
    ("corr_v", "correlation of v", 3),
    ("corr_w", "correlation of w", 3),
]


def open_loop_table(result: ValidationResult) -> str:
    """Markdown: the policy's and the recorded motion's open-loop metrics (mean [95 % CI]), then the top actions."""
    ol, cfg = result.open_loop, result.open_loop_config
    if ol is None or cfg is None:
        return ""
    title = (
        f"**open loop: {result.policy} on {result.frames} frames of {Path(result.dataset).name}** "
        f"(horizon {cfg.horizon:g} s; recorded motion: cmd_vel on {int(ol.from_cmd_vel.sum())} frames, "
        f"measured velocity elsewhere)"
    )
    lines = [title, "", "| metric | policy | recorded |", "|---|---|---|"]
    for key, label, digits in OPEN_LOOP_ROWS:
        cells = [_cell(ol.rows[row], key, digits) for row in ("policy", "recorded")]
        lines.append(f"| {label} | {cells[0]} | {cells[1]} |")
    dist = ol.distribution
    counts = np.asarray(dist["policy_action_counts"])
    recorded = np.asarray(dist["recorded_nearest_action_counts"])
    top = np.argsort(-counts, kind="stable")[:5]
    kind = "nearest discrete action" if dist["policy_actions_are_nearest"] else "action"
    lines += ["", f"| {kind} (v, w) | policy | recorded (nearest) |", "|---|---|---|"]
    for a in top:
        if counts[a] == 0:
            break
        v, w = dist["actions"][a]
        share, recorded_share = counts[a] / counts.sum(), recorded[a] / recorded.sum()
        lines.append(f"| {a}: ({v:.1f}, {w:+.1f}) | {share:.3f} | {recorded_share:.3f} |")
    return "\n".join(lines) + "\n"


REPLAY_ROWS = [
    ("success_rate", 3),
    ("collision_pedestrian_rate", 3),
    ("collision_obstacle_rate", 3),
    ("timeout_rate", 3),
    ("extra_time", 2),
    ("angular_velocity_change", 2),
    ("time", 2),
    ("path_length", 2),
    ("min_pedestrian_distance", 2),
    ("intimate_intrusion", 3),
    ("personal_intrusion", 3),
]


def replay_table(result: ValidationResult) -> str:
    """Markdown: closed-loop metrics of the policy (all, then per strategy involved) beside the recorded robot."""
    if result.replay is None or result.replay_config is None:
        return ""
    s, rec, cfg = result.replay, result.recorded, result.replay_config
    strategies = list(s.by_strategy)
    header = [
        "metric",
        f"policy ({s.episodes})",
        *(f"{k} ({s.by_strategy[k].episodes})" for k in strategies),
        f"recorded ({rec.episodes if rec else 0})",
    ]
    title = (
        f"**reactive replay: {result.policy} on {len(result.windows)} windows of {Path(result.dataset).name}** "
        f"({cfg.window:g} s windows every {cfg.resolved_stride:g} s, goal {cfg.resolved_goal_horizon:g} s ahead, "
        f"base {cfg.base}, trigger {cfg.trigger_radius:g} m)"
    )
    lines = [title, "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, digits in REPLAY_ROWS:
        cells = [_cell(s.values, name, digits)] + [_cell(s.by_strategy[k].values, name, digits) for k in strategies]
        cells.append(_cell(rec.values if rec else None, name, digits))
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    handed = [int(r.extra.get("handed_over", 0)) for r in result.records]
    lines.append(f"| pedestrians handed over per episode | {np.mean(handed):.2f} |" + " |" * len(strategies) + " - |")
    return "\n".join(lines) + "\n"
