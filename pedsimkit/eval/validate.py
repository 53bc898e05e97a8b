"""Validation on real recordings: open loop on every recorded frame, and replay (docs/validation.md).

- **Open loop** (:func:`open_loop`): the policy's action on every frame of a replay dataset, fed the
  recorded maps and target; action statistics, agreement with the recorded motion (not for a
  synthetic robot), predicted collisions with the recorded people and the predicted clearance to
  the real laser returns when its (v, w) is held for a moment, beside the same for the ``straight``
  reference and the recorded motion, and the clearance the recorded robot had
  (:mod:`pedsimkit.eval._replay_open_loop`).
- **Replay** (:func:`~pedsimkit.eval._replay_closed_loop.run_replay`): the policy drives a virtual
  robot through windows of the recording, in named modes side by side: non-reactive (people follow
  their recordings whatever the robot does) and reactive (``--reactive orca:2.0``: people within
  the distance hand over to the strategy); the metrics of ``pedsimkit evaluate`` beside the
  ``straight`` robot and the recorded robot over the same windows, with windows that start in an
  unavoidable collision reported apart.

:func:`validate` runs either or both for a policy given as a checkpoint path or a plug-in name.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pedsimkit.core.plugins import get_registry
from pedsimkit.core.policy import Policy, check_policy_spec
from pedsimkit.envs.config import DEFAULT_SENSORS
from pedsimkit.errors import ConfigError
from pedsimkit.eval._replay_closed_loop import (
    IMITATION_HORIZONS,
    NON_REACTIVE,
    ReplayConfig,
    ReplayMode,
    ReplayWindow,
    parse_reactive,
    recorded_records,
    replay_scene,
    replay_windows,
    run_replay,
    unavoidable_starts,
)
from pedsimkit.eval._replay_open_loop import (
    OpenLoopConfig,
    OpenLoopResult,
    clearance_summary,
    distribution,
    laser_clearance_now,
    motion_summary,
    predicted_collisions,
    predicted_laser_clearance,
    quantile_interval,
    recorded_motion,
    straight_commands,
    track_clearance_now,
    unicycle_rollout,
)
from pedsimkit.eval.metrics import EpisodeRecord, MetricSummary, mean_interval, summarize
from pedsimkit.eval.runner import resolve_policy, trained_env
from pedsimkit.io import Dataset, load_dataset

__all__ = [
    "NON_REACTIVE",
    "OpenLoopConfig",
    "OpenLoopResult",
    "ReplayConfig",
    "ReplayMode",
    "ReplayRun",
    "ReplayWindow",
    "ValidationResult",
    "check_observations",
    "open_loop",
    "open_loop_table",
    "parse_reactive",
    "replay_scene",
    "replay_table",
    "replay_windows",
    "unicycle_rollout",
    "validate",
    "window_rows",
]

Mode = Literal["open-loop", "replay", "both"]
MODES: tuple[str, ...] = ("open-loop", "replay", "both")
OPEN_LOOP_COLUMNS = ("policy", "straight", "recorded")

_DATASET_KEYS = {"sensor_map": "sensor_map", "ped_map": "ped_map", "goal": "goal"}
"""Observation key of the simulator -> dataset key holding the recorded observation."""

Interval = tuple[float, float, float]


@dataclass
class ReplayRun:
    """The episodes of one policy in one replay mode.

    Attributes:
        mode: how the pedestrians react.
        policy: the policy's label (the one validated, or ``straight``).
        records: one episode per window, in window order.
        summary: metrics over the windows whose start is avoidable.
        unavoidable: metrics over the windows flagged unavoidable (None when there are none).
        imitation: ``ade_H`` / ``fde_H`` -> (mean, low, high) m over the avoidable windows.
    """

    mode: ReplayMode
    policy: str
    records: list[EpisodeRecord]
    summary: MetricSummary
    unavoidable: MetricSummary | None
    imitation: dict[str, Interval]

    def label(self, validated: str) -> str:
        """Column header: the mode, and ``policy`` for the validated one (named in the title) or its name."""
        return f"{self.mode.name}: {'policy' if self.policy == validated else self.policy}"


@dataclass
class ValidationResult:
    """Everything :func:`validate` measured.

    Attributes:
        policy: the policy as given.
        dataset: the dataset file.
        frames: T.
        duration: s from the first to the last frame.
        open_loop: the open-loop result, or None when not run (``notes`` says why).
        runs: the replay runs: every mode, the policy then ``straight`` in each.
        recorded: the recorded robot over the same windows (avoidable ones), or None.
        recorded_unavoidable: the same over the unavoidable windows, or None.
        recorded_records: its episodes, one per window.
        windows: the replay windows; skipped_windows: how many had a robot standing still.
        starts: per window ``{"unavoidable": bool, "ttc_s": float}`` (:func:`unavoidable_starts`).
        synthetic_robot: the recorded robot is the converter's (no real commands to agree with).
        notes: lines for the user (modes skipped, missing laser, ...).
        wall_time: seconds per part (``open_loop``, ``replay``).
    """

    policy: str
    dataset: str
    frames: int
    duration: float
    open_loop: OpenLoopResult | None = None
    open_loop_config: OpenLoopConfig | None = None
    runs: list[ReplayRun] = field(default_factory=list)
    recorded: MetricSummary | None = None
    recorded_unavoidable: MetricSummary | None = None
    recorded_records: list[EpisodeRecord] = field(default_factory=list)
    replay_config: ReplayConfig | None = None
    windows: list[ReplayWindow] = field(default_factory=list)
    skipped_windows: int = 0
    starts: list[dict[str, Any]] = field(default_factory=list)
    synthetic_robot: bool = False
    notes: list[str] = field(default_factory=list)
    wall_time: dict[str, float] = field(default_factory=dict)

    @property
    def replay(self) -> MetricSummary | None:
        """The validated policy's summary in the first mode (non-reactive), or None without a replay."""
        mine = [r for r in self.runs if r.policy == self.policy]
        return mine[0].summary if mine else None

    @property
    def records(self) -> list[EpisodeRecord]:
        """The validated policy's episodes in the first mode."""
        mine = [r for r in self.runs if r.policy == self.policy]
        return mine[0].records if mine else []

    def to_json(self) -> dict[str, Any]:
        """A JSON-able dict: config, metrics with ``_ci95`` intervals, histograms, windows, notes."""
        out: dict[str, Any] = {
            "policy": self.policy,
            "dataset": self.dataset,
            "frames": self.frames,
            "duration_s": self.duration,
            "synthetic_robot": self.synthetic_robot,
            "notes": list(self.notes),
            "wall_time_s": {k: round(v, 3) for k, v in self.wall_time.items()},
        }
        if self.open_loop is not None and self.open_loop_config is not None:
            ol = self.open_loop
            out["open_loop"] = {
                "config": _finite(vars(self.open_loop_config)),
                "frames_with_cmd_vel": int(ol.from_cmd_vel.sum()),
                "frames_with_laser": int(np.sum(~np.isnan(ol.clearance_now["laser"]))),
                "command_agreement": ol.agreement,
                **{row: _interval_json(values) for row, values in ol.rows.items()},
                "distribution": ol.distribution,
            }
        if self.runs and self.replay_config is not None:
            cfg = self.replay_config
            out["replay"] = {
                "config": _finite(
                    {
                        key: value
                        for key, value in vars(cfg).items()
                        if key not in ("base", "base_params", "trigger_radius")
                    }
                    | {"stride": cfg.resolved_stride, "goal_horizon": cfg.resolved_goal_horizon}
                ),
                "runs": [
                    {
                        "mode": run.mode.name,
                        "reactive": run.mode.reactive,
                        "base": run.mode.base if run.mode.reactive else None,
                        "trigger_radius": run.mode.trigger_radius,
                        "policy": run.policy,
                        "avoidable": run.summary.to_json(),
                        "unavoidable": run.unavoidable.to_json() if run.unavoidable is not None else None,
                        "imitation": _interval_json(run.imitation),
                        "episodes": [r.to_json() for r in run.records],
                    }
                    for run in self.runs
                ],
                "recorded": self.recorded.to_json() if self.recorded is not None else None,
                "recorded_unavoidable": (
                    self.recorded_unavoidable.to_json() if self.recorded_unavoidable is not None else None
                ),
                "windows": [
                    {
                        "index": w.index,
                        "start_s": w.start,
                        "length_s": w.length,
                        "unavoidable_start": bool(start["unavoidable"]),
                        "ttc_start_s": _number(float(start["ttc_s"])),
                    }
                    for w, start in zip(self.windows, self.starts, strict=True)
                ],
                "results": window_rows(self),
                "skipped_windows": self.skipped_windows,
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


def _number(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


# --- open loop ----------------------------------------------------------------------------------


def _map_sensor(sensors: Mapping[str, Any], name: str) -> Any:
    """The policy's ``sensor-map`` or ``ped-map`` sensor as it was configured (defaults filled), from the registry."""
    return get_registry().sensor(name, dict(sensors.get(name) or {}))


def _same(theirs: Any, ours: Any) -> bool:
    """A meta value of the dataset equals a sensor setting (numbers within 1e-9)."""
    if isinstance(ours, str):
        return bool(theirs == ours)
    try:
        return bool(np.allclose(np.asarray(theirs, dtype=np.float64), np.asarray(ours, dtype=np.float64), atol=1e-9))
    except (TypeError, ValueError):
        return False


def check_observations(policy: Policy, dataset: Dataset, source: str) -> list[str]:
    """Check that the dataset holds what the policy reads, as the policy was trained to see it.

    Args:
        policy: a policy that reads observations (its :meth:`~pedsimkit.core.policy.Policy.spec`
            lists them; the map settings come from its training environment, or the defaults).
        dataset: the dataset.
        source: the dataset's file, for messages.

    Returns:
        notes (e.g. no laser in the recording).

    Raises:
        ConfigError: a group the dataset lacks, a shape, map geometry or velocity encoding that differs.
    """
    notes: list[str] = []
    spec = check_policy_spec(policy)
    trained = trained_env(spec)
    sensors = trained.sensors if trained is not None else dict(DEFAULT_SENSORS)
    groups, who = spec.observation_keys, spec.source or f"policy {policy.name!r}"
    for group in groups:
        key = _DATASET_KEYS.get(group)
        if key is None:
            raise ConfigError(
                f"{who}: the policy reads observation {group!r}, which a replay dataset does not hold "
                f"(it holds {', '.join(_DATASET_KEYS)})"
            )
        have = tuple(getattr(dataset, key).shape[1:])
        want = spec.shape(group)
        if have != want:
            raise ConfigError(f"{source}: {key} has shape {have} per frame, the policy {who} reads {want}")
    geometry = dataset.meta.get("map", {})
    for group, sensor in (("sensor_map", "sensor-map"), ("ped_map", "ped-map")):
        if group not in groups:
            continue
        grid = _map_sensor(sensors, sensor).params.map
        for name, flag in (("resolution", "--map-resolution"), ("center", None), ("orientation", None)):
            theirs, ours = geometry.get(name), getattr(grid, name)
            if theirs is not None and not _same(theirs, ours):
                hint = f" (re-import with {flag} {ours})" if flag else ""
                raise ConfigError(f"{source}: the maps have {name} {theirs}, the policy was trained on {ours}{hint}")
    if "ped_map" in groups:
        ped_map = _map_sensor(sensors, "ped-map")
        ped = ped_map.params
        relative = bool(dataset.meta.get("options", {}).get("relative_velocity", False))
        if relative != (ped.velocity == "relative"):
            fix = "with --relative-velocity" if ped.velocity == "relative" else "without --relative-velocity"
            raise ConfigError(
                f"{source}: pedestrian velocities are {'relative' if relative else 'absolute'}, the policy reads "
                f"{ped.velocity} ones (re-import {fix})"
            )
        scale, theirs = ped_map.velocity_scale, dataset.meta.get("velocity_scale")
        if theirs is not None and abs(float(theirs) - scale) > 1e-9:
            raise ConfigError(
                f"{source}: pedestrian velocities are scaled by {theirs} m/s, the policy by {scale} m/s "
                f"(re-import with --velocity-scale {scale})"
            )
    if "sensor_map" in groups and not dataset.has_laser.any():
        if "ped_map" not in groups:
            raise ConfigError(
                f"{source}: no frame has a laser scan and the policy {who} reads only the sensor map: it would "
                "see nobody; use a policy with the pedestrian map (PPO-PSD/PSC) or a recording with laser"
            )
        notes.append("the recording has no laser scans: its sensor maps hold only the robot footprint (no obstacles)")
    return notes


def is_synthetic_robot(dataset: Dataset) -> bool:
    """The recorded robot is the converter's (a virtual robot or path follower), not a real agent."""
    ego = dataset.meta.get("ego")
    return bool(isinstance(ego, dict) and ego.get("synthetic", False))


def _safety_rows(
    dataset: Dataset, motion: np.ndarray, cfg: OpenLoopConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, Interval]]:
    """Predicted people collisions and distances, and laser clearance, of ``motion`` (T, 2) held from every frame."""
    collision, nearest = predicted_collisions(dataset, motion, cfg)
    laser = predicted_laser_clearance(dataset, motion, cfg)
    rows = clearance_summary(laser, cfg, "laser", cfg.collision_margin)
    people = nearest[np.isfinite(nearest)]
    if people.size:
        rows["people_p05"] = quantile_interval(people, 0.05)
        rows["people_min"] = (float(people.min()), math.nan, math.nan)
    return collision, nearest, laser, rows


def open_loop(policy: Policy, dataset: Dataset, config: OpenLoopConfig | None = None) -> OpenLoopResult:
    """The policy's deterministic action on every frame, with its predicted collisions, clearance and agreement.

    Beside the policy: the ``straight`` reference (toward the frame's local target) and the recorded
    motion, through the same rollouts; and the clearance the recorded robot had at every frame.

    Args:
        policy: a policy that reads observations (checked with :func:`check_observations` first);
            its :meth:`~pedsimkit.core.policy.Policy.act_per_agent` gives the commands, and for a
            discrete policy the action is the index of the command among ``spec().actions.choices``.
        dataset: T >= 1 frames.
        config: horizon, radii, tolerances, collision margin.
    """
    cfg = config or OpenLoopConfig()
    spec = check_policy_spec(policy)
    count = len(dataset)
    commands = np.zeros((count, 2))
    for lo in range(0, count, cfg.batch):
        chunk = slice(lo, min(lo + cfg.batch, count))
        observation = {g: getattr(dataset, _DATASET_KEYS[g])[chunk].astype(np.float32) for g in spec.observation_keys}
        commands[chunk] = policy.act_per_agent(observation)
    actions = _choice_indices(commands, spec.actions.choices) if spec.actions.discrete else None
    recorded, from_cmd = recorded_motion(dataset)
    straight = straight_commands(dataset.goal)
    agreement = not is_synthetic_robot(dataset)
    collision, nearest, laser, rows = {}, {}, {}, {}
    for row, motion in (("policy", commands), ("straight", straight), ("recorded", recorded)):
        collision[row], nearest[row], laser[row], safety = _safety_rows(dataset, motion, cfg)
        reference = recorded if row == "policy" and agreement else None
        rows[row] = motion_summary(motion, collision[row], nearest[row], reference, cfg) | safety
    now = {"laser": laser_clearance_now(dataset, cfg), "people": track_clearance_now(dataset, cfg)}
    rows["recorded"] |= clearance_summary(now["laser"], cfg, "measured_laser", cfg.collision_margin)
    if dataset.track_mask.any():
        rows["recorded"] |= clearance_summary(now["people"], cfg, "measured_people", 0.0)
    else:  # nobody tracked: a people collision rate of 0 would say nothing
        for values in rows.values():
            values.pop("predicted_collision_rate", None)
    return OpenLoopResult(
        commands,
        actions,
        recorded,
        from_cmd,
        collision,
        nearest,
        rows,
        distribution(commands, actions, recorded),
        laser_clearance=laser,
        clearance_now=now,
        straight=straight,
        agreement=agreement,
    )


def _choice_indices(commands: np.ndarray, choices: Sequence[tuple[float, float]]) -> np.ndarray:
    """(T,) int64: the index of each (T, 2) command among a discrete policy's ``choices`` (K, 2),
    exact for commands taken from them (the nearest one otherwise)."""
    table = np.asarray(choices, dtype=np.float64)
    nearest: np.ndarray = np.argmin(((commands[:, None, :] - table[None]) ** 2).sum(axis=-1), axis=1)
    return nearest.astype(np.int64)


# --- replay -------------------------------------------------------------------------------------


def _split(records: list[EpisodeRecord], flags: Sequence[bool]) -> tuple[MetricSummary, MetricSummary | None]:
    """Summaries over the avoidable windows and (None when there are none) the unavoidable ones."""
    by_window = {r.seed: r for r in records}
    avoidable = [by_window[k] for k, bad in enumerate(flags) if not bad and k in by_window]
    unavoidable = [by_window[k] for k, bad in enumerate(flags) if bad and k in by_window]
    return summarize(avoidable), summarize(unavoidable) if unavoidable else None


def _imitation_summary(records: list[EpisodeRecord], flags: Sequence[bool]) -> dict[str, Interval]:
    out: dict[str, Interval] = {}
    kept = [r for r in records if not flags[r.seed]]
    for horizon in IMITATION_HORIZONS:
        for kind in ("ade", "fde"):
            key = f"{kind}_{horizon:g}"
            out[key] = mean_interval([float(r.extra.get(key, math.nan)) for r in kept])
    return out


def _replays(
    agent: Policy,
    name: str,
    data: Dataset,
    path: Path,
    cfg: ReplayConfig,
    modes: Sequence[ReplayMode],
    world: Any,
    references: bool,
    on_step: Any,
    on_batch: Any,
) -> tuple[list[ReplayRun], list[ReplayWindow], int, list[dict[str, Any]]]:
    """Every (mode, policy) run over the same windows, and the windows' start flags."""
    windows, skipped = replay_windows(data, cfg)
    if not windows:
        raise ConfigError(
            f"{path}: no window in which the recorded robot moves {cfg.min_goal_distance:g} m or more "
            f"({skipped} skipped); nothing to replay"
        )
    starts = unavoidable_starts(data, windows, cfg, dt=world.dt if world is not None else 0.1)
    flags = [s["unavoidable"] for s in starts]
    policies: list[tuple[str, Policy]] = [(name, agent)]
    if references and agent.name != "straight":
        policies.append(("straight", resolve_policy("straight")))
    runs: list[ReplayRun] = []
    for mode in modes:
        mode_cfg = dataclasses.replace(cfg, base=mode.base, trigger_radius=mode.trigger_radius)
        for label, policy in policies:
            hooks = (on_step, on_batch) if label == name else (None, None)
            records, _, _ = run_replay(
                policy, data, str(path), mode_cfg, label, world, hooks[0], _tagged(hooks[1], mode)
            )
            summary, unavoidable = _split(records, flags)
            runs.append(ReplayRun(mode, label, records, summary, unavoidable, _imitation_summary(records, flags)))
    return runs, windows, skipped, starts


def _tagged(on_batch: Any, mode: ReplayMode) -> Any:
    """``on_batch(env, windows)`` -> ``on_batch(env, windows, mode)`` (None stays None)."""
    if on_batch is None:
        return None
    return lambda env, windows: on_batch(env, windows, mode)


# --- both ---------------------------------------------------------------------------------------


def validate(
    policy: str | Policy,
    dataset: str | Path,
    mode: Mode = "both",
    open_loop_config: OpenLoopConfig | None = None,
    replay_config: ReplayConfig | None = None,
    label: str | None = None,
    on_step: Any = None,
    reactive: Sequence[ReplayMode] = (ReplayMode("orca", 2.0),),
    references: bool = True,
    on_batch: Callable[..., None] | None = None,
) -> ValidationResult:
    """Validate ``policy`` on a replay dataset.

    Args:
        policy: a checkpoint / policy file path, a policy plug-in name, or a policy object.
        dataset: a ``.npz`` from ``pedsimkit import-bag``.
        mode: ``open-loop``, ``replay`` or ``both``. Open loop needs a policy that reads
            observations; for a world-state policy (``orca``, ``straight``) ``both`` runs only the
            replay and says so in ``notes``; a recording whose robot never moves (a laser-only
            bag) has no replay window, and ``both`` then runs only the open loop.
        open_loop_config / replay_config: settings (defaults when None).
        label: the policy's name in reports; ``str(policy)`` by default.
        on_step: called after every replay step of the validated policy with (env, observation,
            commands, info), e.g. a recorder's ``log_env_step``.
        reactive: reactive modes run after the non-reactive one (which always runs).
        references: also replay the ``straight`` robot in every mode.
        on_batch: called with (env, windows, mode) when a batch of the validated policy's windows starts.

    Raises:
        DataError: a missing or invalid dataset.
        ConfigError: an unknown mode, an empty dataset, open loop for a world-state policy, a
            policy whose observations the dataset does not hold, or nothing to validate.
    """
    if mode not in MODES:
        raise ConfigError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
    path = Path(dataset)
    data = load_dataset(path)
    if len(data) == 0:
        raise ConfigError(f"{path}: the dataset has no frames")
    agent = resolve_policy(policy) if isinstance(policy, str) else policy
    name = label or (policy if isinstance(policy, str) else agent.name)
    result = ValidationResult(
        str(name), str(path), len(data), float(data.time[-1] - data.time[0]), synthetic_robot=is_synthetic_robot(data)
    )
    spec = check_policy_spec(agent)
    if mode in ("open-loop", "both"):
        if spec.reads_world:
            reason = (
                f"policy {name!r} reads the world state, not observations: open-loop validation needs a "
                "trained policy (a checkpoint)"
            )
            if mode == "open-loop":
                raise ConfigError(f"{reason}; use --mode replay")
            result.notes.append(f"open loop skipped: {reason}")
        else:
            result.notes += check_observations(agent, data, str(path))
            started = time.perf_counter()
            result.open_loop_config = open_loop_config or OpenLoopConfig()
            result.open_loop = open_loop(agent, data, result.open_loop_config)
            result.wall_time["open_loop"] = time.perf_counter() - started
            if result.synthetic_robot:
                kind = data.meta["ego"].get("kind", "synthetic robot")
                result.notes.append(
                    f"the recorded robot is synthetic ({kind} from convert-trajectories): no command agreement "
                    "is reported, its row is a blind reference"
                )
    if mode in ("replay", "both"):
        cfg = replay_config or ReplayConfig()
        trained = trained_env(spec)
        world = trained.world if trained is not None else None
        modes = [NON_REACTIVE, *(m for m in reactive if m.reactive)]
        started = time.perf_counter()
        try:
            runs, windows, skipped, starts = _replays(
                agent, str(name), data, path, cfg, modes, world, references, on_step, on_batch
            )
        except ConfigError as exc:
            if mode == "replay" or result.open_loop is None or "no window" not in str(exc):
                raise
            result.notes.append(f"replay skipped: {exc}")
        else:
            result.wall_time["replay"] = time.perf_counter() - started
            result.replay_config, result.runs, result.windows = cfg, runs, windows
            result.skipped_windows, result.starts = skipped, starts
            result.recorded_records = recorded_records(data, windows, cfg, world)
            flags = [s["unavoidable"] for s in starts]
            result.recorded, result.recorded_unavoidable = _split(result.recorded_records, flags)
            if skipped:
                result.notes.append(
                    f"{skipped} window(s) skipped: the recorded robot moved less than {cfg.min_goal_distance:g} m"
                )
            if any(flags):
                result.notes.append(
                    f"{sum(flags)} of {len(flags)} window(s) start in an unavoidable collision (every action "
                    "meets a recorded pedestrian within 1 s): reported apart, not in the rates"
                )
    return result


def window_rows(result: ValidationResult) -> list[dict[str, Any]]:
    """One JSON-able row per (run, window) and per recorded-robot window: what ``--jsonl`` writes.

    Keys: ``mode``, ``policy``, ``window``, ``start_s``, ``outcome``, ``min_clearance_m`` (surface
    distance to the nearest pedestrian), ``time_s``, ``handed_over``, ``flags`` (``unavoidable_start``),
    ``ttc_start_s`` and the ``ade_H`` / ``fde_H`` of the run's path from the recorded one.
    """
    rows: list[dict[str, Any]] = []
    named = [(run.mode.name, run.policy, run.records) for run in result.runs]
    named.append(("recorded", "recorded", result.recorded_records))
    for mode_name, policy, records in named:
        for record in records:
            start = result.starts[record.seed] if record.seed < len(result.starts) else {}
            row: dict[str, Any] = {
                "mode": mode_name,
                "policy": policy,
                "window": record.seed,
                "start_s": round(float(record.extra.get("window_start", math.nan)), 6),
                "outcome": record.outcome,
                "involved": record.involved_strategy or None,
                "min_clearance_m": _number(record.min_pedestrian_distance),
                "time_s": round(record.time, 6),
                "handed_over": int(record.extra.get("handed_over", 0)),
                "flags": ["unavoidable_start"] if start.get("unavoidable") else [],
                "ttc_start_s": _number(float(start.get("ttc_s", math.inf))),
            }
            for key, value in record.extra.items():
                if key.startswith(("ade_", "fde_")):
                    row[key] = _number(float(value))
            rows.append(row)
    return rows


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
    ("predicted_collision_rate", "people: predicted collision rate", 3),
    ("predicted_min_distance", "people: predicted min distance, mean, m", 2),
    ("people_p05", "people: predicted min distance, 5th pct, m", 2),
    ("people_min", "people: predicted min distance, min, m", 2),
    ("laser_collision_rate", "laser: predicted collision rate", 3),
    ("laser_near_rate", "laser: predicted clearance < near", 3),
    ("laser_min", "laser: predicted clearance, min, m", 2),
    ("laser_p05", "laser: predicted clearance, 5th pct, m", 2),
    ("laser_p50", "laser: predicted clearance, median, m", 2),
    ("mae_v", "v MAE vs recorded, m/s", 3),
    ("mae_w", "w MAE vs recorded, rad/s", 3),
    ("within_tolerance", "within tolerance", 3),
    ("same_discrete_action", "same discrete action", 3),
    ("corr_v", "correlation of v", 3),
    ("corr_w", "correlation of w", 3),
]

MEASURED_ROWS = [
    ("measured_laser_collision_rate", "laser: clearance < margin", 3),
    ("measured_laser_near_rate", "laser: clearance < near", 3),
    ("measured_laser_min", "laser: clearance, min, m", 2),
    ("measured_laser_p05", "laser: clearance, 5th pct, m", 2),
    ("measured_laser_p50", "laser: clearance, median, m", 2),
    ("measured_people_collision_rate", "people: overlap", 3),
    ("measured_people_near_rate", "people: clearance < near", 3),
    ("measured_people_min", "people: clearance, min, m", 2),
    ("measured_people_p05", "people: clearance, 5th pct, m", 2),
    ("measured_people_p50", "people: clearance, median, m", 2),
]


def open_loop_table(result: ValidationResult) -> str:
    """Markdown: the open-loop metrics of the policy, ``straight`` and the recorded motion (value [95 % CI]),
    the recorded robot's measured clearance, then the top actions."""
    ol, cfg = result.open_loop, result.open_loop_config
    if ol is None or cfg is None:
        return ""
    laser_frames = int(np.sum(~np.isnan(ol.clearance_now["laser"])))
    recorded = "recorded (synthetic)" if result.synthetic_robot else "recorded"
    title = (
        f"**open loop: {result.policy} on {result.frames} frames of {Path(result.dataset).name}** "
        f"(horizon {cfg.horizon:g} s; laser on {laser_frames} frames, static returns only, collision below "
        f"{cfg.collision_margin:g} m, near below {cfg.near_distance:g} m; recorded motion: cmd_vel on "
        f"{int(ol.from_cmd_vel.sum())} frames, measured velocity elsewhere)"
    )
    lines = [title, "", f"| metric | policy | straight | {recorded} |", "|---|---|---|---|"]
    for key, label, digits in OPEN_LOOP_ROWS:
        cells = [_cell(ol.rows[row], key, digits) for row in OPEN_LOOP_COLUMNS]
        if all(c == "-" for c in cells):
            continue
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    measured = [(label, _cell(ol.rows["recorded"], key, digits)) for key, label, digits in MEASURED_ROWS]
    measured = [(label, cell) for label, cell in measured if cell != "-"]
    if measured:
        lines += ["", f"| where the {recorded} robot was (every frame) | value |", "|---|---|"]
        lines += [f"| {label} | {cell} |" for label, cell in measured]
    dist = ol.distribution
    counts = np.asarray(dist["policy_action_counts"])
    recorded_counts = np.asarray(dist["recorded_nearest_action_counts"])
    top = np.argsort(-counts, kind="stable")[:5]
    kind = "nearest discrete action" if dist["policy_actions_are_nearest"] else "action"
    lines += ["", f"| {kind} (v, w) | policy | recorded (nearest) |", "|---|---|---|"]
    for a in top:
        if counts[a] == 0:
            break
        v, w = dist["actions"][a]
        share, recorded_share = counts[a] / counts.sum(), recorded_counts[a] / recorded_counts.sum()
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


def _outcomes(summary: MetricSummary | None) -> str:
    if summary is None or summary.episodes == 0:
        return "-"
    n = summary.episodes
    hit = round(summary.mean("collision_pedestrian_rate") * n)
    ok = round(summary.mean("success_rate") * n)
    return f"{n}: {ok} success, {hit} collision"


def replay_table(result: ValidationResult) -> str:
    """Markdown: replay metrics of every (mode, policy) run beside the recorded robot, over the avoidable
    windows; the unavoidable-start windows on their own row."""
    if not result.runs or result.replay_config is None:
        return ""
    cfg = result.replay_config
    flags = [s["unavoidable"] for s in result.starts]
    avoidable = len(flags) - sum(flags)
    recorded = "recorded (synthetic)" if result.synthetic_robot else "recorded"
    header = ["metric", *(run.label(result.policy) for run in result.runs), recorded]
    title = (
        f"**replay: {result.policy} on {len(result.windows)} windows of {Path(result.dataset).name}** "
        f"({cfg.window:g} s windows every {cfg.resolved_stride:g} s, goal {cfg.resolved_goal_horizon:g} s ahead; "
        f"rates over the {avoidable} windows with an avoidable start)"
    )
    lines = [title, "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    summaries = [run.summary for run in result.runs] + [result.recorded]
    for name, digits in REPLAY_ROWS:
        cells = [_cell(s.values if s else None, name, digits) for s in summaries]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    for key in next(iter(result.runs)).imitation:
        horizon = key.split("_", 1)[1]
        label = f"{key[:3].upper()} {horizon} s from the recorded path, m"
        cells = [_cell(run.imitation, key, 2) for run in result.runs] + ["-"]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    handed = [
        f"{np.mean([int(r.extra.get('handed_over', 0)) for r in run.records]):.2f}" if run.mode.reactive else "-"
        for run in result.runs
    ]
    lines.append("| pedestrians handed over per episode | " + " | ".join(handed) + " | - |")
    unavoidable = [_outcomes(run.unavoidable) for run in result.runs] + [_outcomes(result.recorded_unavoidable)]
    lines.append("| unavoidable-start windows (left out above) | " + " | ".join(unavoidable) + " |")
    return "\n".join(lines) + "\n"
