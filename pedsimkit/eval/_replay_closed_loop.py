"""Reactive replay: a policy drives a virtual robot among recorded pedestrians, window by window.

Each window of the recording becomes one environment: the robot starts at the recorded robot pose
at the window start ``t0`` and gets as goal the recorded robot position ``goal_horizon`` s later;
the window's tracks are pedestrians of the ``replay`` strategy (:mod:`pedsimkit.behaviors.replay`)
that enter and leave at their recorded times and hand over to a base strategy near the robot. An
episode times out after the window length. Episodes are :class:`~pedsimkit.eval.metrics.EpisodeRecord`
s, the same as :func:`~pedsimkit.eval.evaluate` writes, so :func:`~pedsimkit.eval.summarize` applies;
the pedestrian *involved* is labelled ``replay`` while it follows its track and with the base's name
once handed over.

The recorded robot itself, over the same windows and against the same tracks, gives a reference
(:func:`recorded_records`).
"""

from __future__ import annotations

import contextlib
import math
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit.behaviors.replay import Replay, TrackWindow, recorded_tracks, window_tracks
from pedsimkit.core.policy import Policy, check_policy_spec
from pedsimkit.core.scene import DEFAULT_PEDESTRIAN_RADIUS, DEFAULT_ROBOT_RADIUS, PedestrianSpec, RobotSpec, Scene
from pedsimkit.core.world import WorldConfig
from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.envs.batched import CrowdNavVecEnv, StepInfo
from pedsimkit.errors import ConfigError
from pedsimkit.eval._replay_open_loop import _future_positions, unicycle_rollout
from pedsimkit.eval._tracking import EpisodeTracker
from pedsimkit.eval.metrics import INTIMATE_DISTANCE, PERSONAL_DISTANCE, EpisodeRecord, episode_outcome
from pedsimkit.eval.runner import EvalScenario, _env_config, check_env_matches
from pedsimkit.io import Dataset

__all__ = [
    "IMITATION_HORIZONS",
    "ReplayConfig",
    "ReplayMode",
    "ReplayWindow",
    "parse_reactive",
    "recorded_records",
    "replay_scene",
    "replay_windows",
    "run_replay",
    "unavoidable_starts",
]

IMITATION_HORIZONS: tuple[float, ...] = (2.4, 4.8)
"""s: horizons of the distance between the robot's path and the recorded one (ADE/FDE); 4.8 s is
the prediction horizon of the ETH/UCY benchmarks (12 annotations at 2.5 Hz)."""


@dataclass(frozen=True)
class ReplayMode:
    """How the recorded pedestrians react to the virtual robot.

    Attributes:
        base: strategy that takes a pedestrian over near the robot (any behaviour plug-in).
        trigger_radius: robot centre distance that hands a pedestrian over, m; 0: never (the
            pedestrians follow their recordings whatever the robot does).
    """

    base: str = "orca"
    trigger_radius: float = 0.0

    @property
    def reactive(self) -> bool:
        return self.trigger_radius > 0.0

    @property
    def name(self) -> str:
        """``non-reactive`` or ``reactive BASE:RADIUS``, as in the tables."""
        return f"reactive {self.base}:{self.trigger_radius:.1f}" if self.reactive else "non-reactive"


NON_REACTIVE = ReplayMode()


def parse_reactive(text: str) -> ReplayMode:
    """``--reactive`` value ``STRATEGY:DIST`` (``orca:2.0``; ``STRATEGY`` alone: 2 m) -> a reactive mode.

    Raises:
        ConfigError: not ``NAME[:METRES]`` with a positive distance (the strategy's name is checked
            against the registry by the caller).
    """
    name, _, dist = text.partition(":")
    name = name.strip()
    try:
        radius = float(dist) if dist.strip() else 2.0
    except ValueError:
        radius = math.nan
    if not name or not (math.isfinite(radius) and radius > 0):
        raise ConfigError(f"reactive: expected STRATEGY:DIST with DIST > 0 m (e.g. orca:2.0), got {text!r}")
    return ReplayMode(name, radius)


FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ReplayConfig:
    """Settings of the reactive replay.

    Attributes:
        window: window length and episode time limit, s.
        stride: s between window starts; None: ``window / 2``.
        goal_horizon: the goal is the recorded robot position this long after the window start, s;
            None: ``window / 2`` (the policy gets twice the recorded robot's time).
        base: behaviour that takes over a pedestrian near the robot (``orca``, ``sfm``, ...).
        base_params: its parameters.
        trigger_radius: robot-pedestrian centre distance that hands a pedestrian over, m.
        min_goal_distance: windows whose recorded robot ends closer than this to its start are
            skipped (it stood still), m.
        robot_radius: m.
        pedestrian_radius: m.
        bounds: (x_min, y_min, x_max, y_max) walls in the dataset's world frame, m; None: open space.
        exclude_ids: track ids not replayed.
        batch: windows stepped together.
        torch_threads: torch threads while the replay runs (a policy network called on a few
            robots per step runs several times faster on one thread than on a contended pool);
            None: leave torch's setting.
        seed: seeds the world streams of window ``k`` as ``default_rng([seed, k])``.
    """

    window: float = 20.0
    stride: float | None = None
    goal_horizon: float | None = None
    base: str = "orca"
    base_params: dict[str, Any] = field(default_factory=dict)
    trigger_radius: float = 2.0
    min_goal_distance: float = 1.0
    robot_radius: float = DEFAULT_ROBOT_RADIUS
    pedestrian_radius: float = DEFAULT_PEDESTRIAN_RADIUS
    bounds: tuple[float, float, float, float] | None = None
    exclude_ids: tuple[int, ...] = ()
    batch: int = 32
    torch_threads: int | None = 1
    seed: int = 0

    def __post_init__(self) -> None:
        # Messages start with the field (the CLI maps fields to its flags).
        checks = {"window": self.window, "stride": self.stride, "goal_horizon": self.goal_horizon}
        for name, value in checks.items():
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{name}: must be a positive number of seconds, got {value!r}")
        if self.goal_horizon is not None and self.goal_horizon > self.window + 1e-9:
            raise ConfigError(
                f"goal_horizon: {self.goal_horizon:g} s is longer than the window ({self.window:g} s); "
                "the episode would time out before the recorded robot got there"
            )
        if not (math.isfinite(self.trigger_radius) and self.trigger_radius >= 0):
            raise ConfigError(f"trigger_radius: must be >= 0 m, got {self.trigger_radius!r}")
        if self.batch < 1:
            raise ConfigError(f"batch: must be >= 1, got {self.batch}")

    @property
    def resolved_stride(self) -> float:
        """s between window starts."""
        return self.stride if self.stride is not None else 0.5 * self.window

    @property
    def resolved_goal_horizon(self) -> float:
        """s from the window start to the goal."""
        return self.goal_horizon if self.goal_horizon is not None else 0.5 * self.window


@dataclass(frozen=True)
class ReplayWindow:
    """One window: frames of the dataset where it starts and where its goal lies.

    Attributes:
        index: position in the list of windows.
        start_frame: frame of t0.
        goal_frame: frame of the goal (t0 + goal horizon, clamped to the last frame).
        start: t0, s (dataset time).
        length: s (the window length, shorter only for a recording shorter than one window).
    """

    index: int
    start_frame: int
    goal_frame: int
    start: float
    length: float


def replay_windows(dataset: Dataset, config: ReplayConfig) -> tuple[list[ReplayWindow], int]:
    """The windows of a recording (starts on frames, ``stride`` apart) and how many were skipped.

    A recording shorter than one window gives one shorter window. Windows whose recorded robot ends
    less than ``min_goal_distance`` from where it started are skipped.

    Raises:
        ConfigError: the recording has fewer than two frames.
    """
    t = dataset.time
    if t.size < 2:
        raise ConfigError(f"the dataset has {t.size} frame(s); a replay needs at least two")
    length = min(config.window, float(t[-1] - t[0]))
    last_start = t[-1] - length + 1e-9
    starts = np.arange(t[0], last_start, config.resolved_stride) if last_start > t[0] else np.array([t[0]])
    frames = np.unique(np.minimum(np.searchsorted(t, starts - 1e-9), t.size - 1))
    horizon = min(config.resolved_goal_horizon, length)
    windows: list[ReplayWindow] = []
    skipped = 0
    for f in frames:
        g = min(int(np.searchsorted(t, t[f] + horizon - 1e-9)), t.size - 1)
        travel = float(np.linalg.norm(dataset.robot_pose[g, :2] - dataset.robot_pose[f, :2]))
        if travel < config.min_goal_distance:
            skipped += 1
            continue
        windows.append(ReplayWindow(len(windows), int(f), g, float(t[f]), length))
    return windows, skipped


def _disc_clear(centre: FloatArray, radius: float, others: list[tuple[FloatArray, float]]) -> bool:
    return all(np.linalg.norm(centre - c) >= radius + r for c, r in others)


def _inside(point: FloatArray, bounds: tuple[float, float, float, float] | None, radius: float) -> bool:
    if bounds is None:
        return True
    x0, y0, x1, y1 = bounds
    return bool(x0 + radius <= point[0] <= x1 - radius and y0 + radius <= point[1] <= y1 - radius)


def replay_scene(
    tracks: TrackWindow,
    robot: RobotSpec | None,
    pedestrian_radius: float = DEFAULT_PEDESTRIAN_RADIUS,
    bounds: tuple[float, float, float, float] | None = None,
    name: str = "replay",
) -> Scene:
    """A scene whose ``replay`` pedestrians are the window's tracks, in the window's slot order.

    Pedestrian ``j`` stands at its track's first grid sample and is in the scene from that step
    (``appear_time``) to its last (``leave_time`` half a step later); its goal is the track's last
    position and its ``max_speed`` covers its fastest recorded step. A scene cannot start with
    overlapping discs, and real people walk closer than two discs: a pedestrian whose first sample
    at t = 0 overlaps the robot or an earlier pedestrian (or lies outside ``bounds``) enters one
    step later (or, with bounds, at its first sample inside them), at its sample there.

    Every track gets a slot, so the slot order stays the window's order that ``replay`` relies on.
    """
    dt = tracks.dt
    others: list[tuple[FloatArray, float]] = []
    if robot is not None:
        others.append((np.asarray(robot.position, dtype=np.float64), robot.radius))
    scene = Scene(robots=[robot] if robot is not None else [], bounds=bounds, name=name)
    for j in range(tracks.count):
        first, last = int(tracks.first_step[j]), int(tracks.last_step[j])
        samples = tracks.positions[:, j]
        entry = first
        while entry <= last and not _inside(samples[entry], bounds, pedestrian_radius):
            entry += 1
        if entry == 0 and not _disc_clear(samples[0], pedestrian_radius, others):
            entry = 1
        if entry > last:  # never enters: a slot that stays out of the scene
            appear, position = (last + 0.25) * dt, samples[last]
        else:
            appear, position = entry * dt, samples[entry]
            if entry == 0:
                others.append((samples[0], pedestrian_radius))
        scene.pedestrians.append(
            PedestrianSpec(
                position=(float(position[0]), float(position[1])),
                goal=(float(tracks.final_position[j, 0]), float(tracks.final_position[j, 1])),
                behavior="replay",
                radius=pedestrian_radius,
                max_speed=float(max(1.05 * tracks.peak_speed[j] + 0.05, tracks.preferred_speed[j])),
                appear_time=float(appear),
                leave_time=float((last + 0.5) * dt),
            )
        )
    return scene


def _robot_spec(dataset: Dataset, window: ReplayWindow, radius: float) -> RobotSpec:
    start, goal = dataset.robot_pose[window.start_frame], dataset.robot_pose[window.goal_frame]
    return RobotSpec(
        position=(float(start[0]), float(start[1])),
        goal=(float(goal[0]), float(goal[1])),
        heading=float(start[2]),
        radius=radius,
        goal_heading=float(goal[2]),
    )


def _replay_params(path: str, windows: list[ReplayWindow], config: ReplayConfig) -> dict[str, Any]:
    return {
        "dataset": path,
        "windows": [w.start for w in windows],
        "window": windows[0].length,
        "base": config.base,
        "base_params": dict(config.base_params),
        "trigger_radius": config.trigger_radius,
        "exclude_ids": list(config.exclude_ids),
    }


@dataclass
class _Trackers(EpisodeTracker):
    """:class:`EpisodeTracker` of one batch (one robot per environment, so A = E) plus replay's own sums.

    Attributes:
        min_label: (E,) strategy label of the nearest pedestrian so far ("replay" or the base).
        handed: (E,) most pedestrians handed over to the base strategy at once.
    """

    min_label: NDArray[np.object_] = field(init=False)
    handed: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        self.min_label = np.full(self.straight.size, "", dtype=object)
        self.handed = np.zeros(self.straight.size)


def _labels(replay: Replay | None, index: NDArray[np.int64], base: str) -> NDArray[np.str_]:
    """(E,) strategy label of pedestrian ``index[e]`` of each environment: ``replay``, or the base once handed over."""
    if replay is None:
        return np.full(index.shape, "", dtype=object)
    handed = replay.handed_over
    n = handed.shape[1]
    inside = (index >= 0) & (index < n)
    taken = inside & handed[np.arange(index.size), np.clip(index, 0, max(n - 1, 0))] if n else inside
    return np.where(index < 0, "", np.where(taken, base, "replay")).astype(object)


def _run_batch(
    policy: Policy,
    dataset: Dataset,
    path: str,
    windows: list[ReplayWindow],
    config: ReplayConfig,
    label: str,
    world_config: WorldConfig | None,
    on_step: Callable[[CrowdNavVecEnv, dict[str, Any], NDArray[np.float64], StepInfo], None] | None = None,
    on_batch: Callable[[CrowdNavVecEnv, list[ReplayWindow]], None] | None = None,
) -> list[EpisodeRecord]:
    """Episodes of one batch of windows (one environment each); ``on_step`` as in ``evaluate``,
    ``on_batch`` once the batch's scenes are loaded (before the first step)."""
    count = len(windows)
    spec = check_policy_spec(policy)
    env_config = _env_config(spec, EvalScenario("replay", "empty", "static", "replay"), count, 1, None)
    world_settings = (world_config or env_config.world).model_copy(update={"kinematics": spec.kinematics})
    env_config = env_config.model_copy(
        update={
            "world": world_settings,
            "max_episode_steps": max(1, round(windows[0].length / world_settings.dt)),
            "behavior_params": {"replay": _replay_params(path, windows, config)},
        }
    )
    env = CrowdNavVecEnv(env_config, auto_reset=False)
    check_env_matches(policy, spec, env)
    world = env.world
    dt = world.config.dt
    tracks = recorded_tracks(path)
    mode_name = ReplayMode(config.base, config.trigger_radius).name
    scenes = []
    for w in windows:
        window = window_tracks(tracks, w.start, w.length, dt, config.exclude_ids)
        robot = _robot_spec(dataset, w, config.robot_radius)
        scenes.append(
            replay_scene(
                window,
                robot,
                config.pedestrian_radius,
                config.bounds,
                name=f"{mode_name} replay, {label}, window {w.index} (t0 = {w.start:.1f} s)",
            )
        )
    env.load_scenes(np.arange(count), scenes, [np.random.default_rng([config.seed, w.index]) for w in windows])
    policy.reset(np.ones(count, dtype=bool))
    replay = world.behaviors.get("replay")
    assert replay is None or isinstance(replay, Replay)
    r = world.state.robots
    tolerance, max_speed = world.config.robot_goal_tolerance, world.config.max_linear_speed
    start_distance = np.linalg.norm(r.goal[:, 0] - r.position[:, 0], axis=-1)
    trackers = _Trackers(np.maximum(start_distance - tolerance, 0.0) / max_speed)
    holonomic = world.config.kinematics == "holonomic"
    records: list[EpisodeRecord] = []
    observation = env.observe() if env.sensors else {}
    if on_batch is not None:
        on_batch(env, windows)
    history = [r.position[:, 0].copy()]  # (E, 2) per step: the robots' paths, for ADE/FDE
    recorded_path = [_recorded_path(dataset, w, dt) for w in windows]
    while world.state.robots.present[:, 0].any():
        per_env = {k: v.reshape(count, 1, *v.shape[1:]) for k, v in observation.items()}
        _pin_torch_threads(config.torch_threads)
        commands = np.asarray(policy.act(per_env, world.state), dtype=np.float64)
        before = r.position[:, 0].copy()
        acted_on = observation
        observation, _, _, _, info = env.step_commands(commands)  # the sensors run once per step
        if on_step is not None:
            on_step(env, acted_on, commands, info)
        _track(trackers, info, env, r.position[:, 0] - before, replay, config.base)
        history.append(r.position[:, 0].copy())
        for e in np.flatnonzero(info.done):
            record = _record(windows[e], info, trackers, int(e), dt, holonomic, label)
            record.extra.update(_imitation(np.asarray(history)[:, e], recorded_path[e], dt))
            records.append(record)
    return records


def _recorded_path(dataset: Dataset, window: ReplayWindow, dt: float) -> FloatArray:
    """(K + 1, 2) m: the recorded robot position at t0 + k dt over the window (held past the recording's end)."""
    times = window.start + dt * np.arange(round(window.length / dt) + 1)
    pose = dataset.robot_pose
    return np.stack([np.interp(times, dataset.time, pose[:, 0]), np.interp(times, dataset.time, pose[:, 1])], -1)


def _imitation(path: FloatArray, recorded: FloatArray, dt: float) -> dict[str, float]:
    """ADE / FDE (m) of the robot's ``path`` (n, 2) from the ``recorded`` one over :data:`IMITATION_HORIZONS`.

    After the episode ends (arrival, collision) the robot is held where it was; a horizon longer
    than the window gives NaN.
    """
    out: dict[str, float] = {}
    for horizon in IMITATION_HORIZONS:
        k = round(horizon / dt)
        if k >= len(recorded):
            out[f"ade_{horizon:g}"] = out[f"fde_{horizon:g}"] = math.nan
            continue
        held = path[np.minimum(np.arange(1, k + 1), len(path) - 1)]
        error = np.linalg.norm(held - recorded[1 : k + 1], axis=-1)
        out[f"ade_{horizon:g}"] = float(error.mean())
        out[f"fde_{horizon:g}"] = float(error[-1])
    return out


def _track(
    t: _Trackers, info: StepInfo, env: CrowdNavVecEnv, moved: FloatArray, replay: Replay | None, base: str
) -> None:
    """Fold one step into the running sums (the same quantities :func:`~pedsimkit.eval.evaluate` keeps)."""
    closer = t.add_step(
        info.active,
        moved,
        env.world.state.robots.angular[:, 0],
        env.episode_length,
        info.nearest_pedestrian_distance,
    )
    if closer.any():
        t.min_label = np.where(closer, _labels(replay, info.events.nearest_pedestrian_index[:, 0], base), t.min_label)
    if replay is not None:
        t.handed = np.maximum(t.handed, replay.handed_over.sum(axis=1))
    hit = info.collision_pedestrian
    if hit.any():  # the pedestrian hit is the one involved, labelled by who drove it then
        t.min_label = np.where(hit, _labels(replay, info.collided_pedestrian, base), t.min_label)


def _record(
    window: ReplayWindow, info: StepInfo, t: _Trackers, e: int, dt: float, holonomic: bool, label: str
) -> EpisodeRecord:
    outcome = episode_outcome(info, e)
    length = int(info.episode_length[e])
    return EpisodeRecord(
        scenario="replay",
        seed=window.index,
        robot=0,
        outcome=outcome,
        steps=length,
        time=length * dt,
        **t.record_fields(e, length, holonomic),
        involved_strategy=str(t.min_label[e]),
        episode_return=float(info.episode_return[e]),
        policy=label,
        extra={"window_start": window.start, "handed_over": int(t.handed[e])},
    )


@contextlib.contextmanager
def _torch_threads(threads: int | None) -> Iterator[None]:
    """Restore torch's thread count after a run that pins it (:func:`_pin_torch_threads`)."""
    torch = sys.modules.get("torch")
    before = torch.get_num_threads() if torch is not None else None
    try:
        yield
    finally:
        if torch is not None and threads is not None and before is not None:
            torch.set_num_threads(before)


def _pin_torch_threads(threads: int | None) -> None:
    """Set torch's thread count before a policy call, when torch is loaded (a learned policy).

    Set before every call, not once: the first numba call of a run (the behaviours' kernels)
    starts numba's OpenMP layer, which resets the OpenMP thread count that torch shares.
    """
    torch = sys.modules.get("torch")
    if threads is not None and torch is not None and torch.get_num_threads() != threads:
        torch.set_num_threads(threads)


def run_replay(
    policy: Policy,
    dataset: Dataset,
    path: str,
    config: ReplayConfig,
    label: str = "",
    world_config: WorldConfig | None = None,
    on_step: Callable[[CrowdNavVecEnv, dict[str, Any], NDArray[np.float64], StepInfo], None] | None = None,
    on_batch: Callable[[CrowdNavVecEnv, list[ReplayWindow]], None] | None = None,
) -> tuple[list[EpisodeRecord], list[ReplayWindow], int]:
    """Closed-loop episodes of ``policy`` over every window of the recording.

    Args:
        policy: any policy plug-in (a learned one sees the simulated sensors of its training config).
        dataset: the loaded dataset at ``path``.
        path: its file (the ``replay`` behaviour reads the tracks from it).
        config: windows, base strategy, trigger radius.
        label: the policy's name in the records.
        world_config: world settings; None: the policy's training world (or the defaults).

    Returns:
        (records sorted by window, the windows, the number of windows skipped).

    Raises:
        ConfigError: no window in which the recorded robot moves.
    """
    windows, skipped = replay_windows(dataset, config)
    if not windows:
        raise ConfigError(
            f"{path}: no window in which the recorded robot moves {config.min_goal_distance:g} m or more "
            f"({skipped} skipped); nothing to replay"
        )
    records: list[EpisodeRecord] = []
    with _torch_threads(config.torch_threads):
        for first in range(0, len(windows), config.batch):
            chunk = windows[first : first + config.batch]
            records += _run_batch(policy, dataset, path, chunk, config, label, world_config, on_step, on_batch)
    records.sort(key=lambda rec: rec.seed)
    return records, windows, skipped


def unavoidable_starts(
    dataset: Dataset, windows: list[ReplayWindow], config: ReplayConfig, horizon: float = 1.0, dt: float = 0.1
) -> list[dict[str, Any]]:
    """Which windows start in a collision no robot could avoid.

    From the window's start pose, each of the 28 discrete actions and standing still is held for
    ``horizon`` s (unicycle arcs every ``dt``) against the pedestrians present at the start, each
    on its recorded path (as in the open loop). A window is ``unavoidable`` when every one of them
    brings the robot disc onto a pedestrian disc: the time to collision is shorter than the robot
    needs to get out of the way, whatever it does.

    Returns:
        per window: ``{"unavoidable": bool, "ttc_s": float}``, the time to collision of the robot
        standing still (0: overlapping at the start; inf: none within ``horizon``).
    """
    candidates = np.concatenate([np.zeros((1, 2)), DISCRETE_ACTIONS])  # row 0: standing still
    count = max(1, round(horizon / dt))
    times = horizon * np.arange(0, count + 1) / count  # from t = 0: overlapping at the start counts
    reach = config.robot_radius + config.pedestrian_radius
    out: list[dict[str, Any]] = []
    for w in windows:
        frames = np.full(len(candidates), w.start_frame)
        path = unicycle_rollout(np.repeat(dataset.robot_pose[frames[:1]], len(candidates), 0), candidates, times)
        peds, present = _future_positions(dataset, frames, times)  # (C, J, P, 2), (C, P)
        if config.exclude_ids:
            present = present & ~np.isin(dataset.track_ids[frames], np.asarray(config.exclude_ids))
        hit = (np.linalg.norm(peds - path[:, :, None, :], axis=-1) < reach) & present[:, None, :]  # (C, J, P)
        when = hit.any(axis=2)  # (C, J)
        ttc = float(times[np.argmax(when[0])]) if when[0].any() else math.inf
        out.append({"unavoidable": bool(when.any(axis=1).all()), "ttc_s": ttc})
    return out


def recorded_records(
    dataset: Dataset, windows: list[ReplayWindow], config: ReplayConfig, world_config: WorldConfig | None = None
) -> list[EpisodeRecord]:
    """The recorded robot over the same windows, against the recorded tracks: the reference row.

    Per window, from the start frame to the goal frame: surface distances from the robot disc to
    every track's disc at every frame; an overlap ends the episode as ``collision_pedestrian``,
    otherwise it is a success in the recorded time. Angular-velocity change is the mean
    ``|w_t - w_{t-1}|`` of the recorded ``robot_velocity`` between frames.
    """
    wc = world_config or WorldConfig()
    records = []
    for w in windows:
        frames = slice(w.start_frame, w.goal_frame + 1)
        pose = dataset.robot_pose[frames]
        mask = dataset.track_mask[frames]
        if config.exclude_ids:
            mask = mask & ~np.isin(dataset.track_ids[frames], np.asarray(config.exclude_ids))
        centre = np.linalg.norm(dataset.track_positions[frames] - pose[:, None, :2], axis=-1)
        surface = np.where(mask, centre - config.robot_radius - config.pedestrian_radius, np.inf)
        nearest = surface.min(axis=1) if surface.shape[1] else np.full(len(pose), np.inf)
        hit = np.flatnonzero(nearest < 0.0)
        end = int(hit[0]) if hit.size else len(pose) - 1
        steps = end + 1
        w_rec = dataset.robot_velocity[frames, 1][:steps]
        straight = max(float(np.linalg.norm(pose[-1, :2] - pose[0, :2])) - wc.robot_goal_tolerance, 0.0)
        records.append(
            EpisodeRecord(
                scenario="replay",
                seed=w.index,
                robot=0,
                outcome="collision_pedestrian" if hit.size else "success",
                steps=steps,
                time=float(dataset.time[w.start_frame + end] - dataset.time[w.start_frame]),
                straight_line_time=straight / wc.max_linear_speed,
                path_length=float(np.sum(np.linalg.norm(np.diff(pose[:steps, :2], axis=0), axis=-1))),
                angular_velocity_change=float(np.mean(np.abs(np.diff(w_rec)))) if steps > 1 else 0.0,
                min_pedestrian_distance=float(nearest[:steps].min()),
                intimate_fraction=float(np.mean(nearest[:steps] < INTIMATE_DISTANCE)),
                personal_fraction=float(np.mean(nearest[:steps] < PERSONAL_DISTANCE)),
                involved_strategy="replay" if np.isfinite(nearest[:steps]).any() else "",
                episode_return=math.nan,
                policy="recorded",
                extra={"window_start": w.start},
            )
        )
    return records
