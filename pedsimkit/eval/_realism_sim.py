"""Batched simulation of recorded pedestrians with a behaviour plug-in (the realism score's runs).

Mode ``"focal"``: every selected track is one environment of a batch. Its pedestrian (slot 0)
starts at the track's first sample with the recorded initial velocity, takes the track's last
sample as its goal and its median walking speed as max speed, and is driven by the strategy under
test; every other track that overlaps it in time walks its recording (slots 1..), entering and
leaving the scene at its recorded times (those present at the start enter after the first step of
0.1 s, so that recorded couples closer than two body radii are no overlap at the start).

Mode ``"all"``: every pedestrian of the recording is simulated from its recorded start, entering
at its recorded time and leaving once it reaches its goal (or after its time limit). One
environment per scene.

Both give, per track, the simulated positions on the world's grid from the track's start, the
step it arrived at its goal, and the distance to its nearest neighbour at every step.

Several strategies are simulated in one world: each strategy gets its own copy of every
environment (and the same per-environment generator), so the world's fixed per-step cost is paid
once for all of them, and a strategy's result equals its run alone (environments never interact).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.behavior import Behavior, StepContext
from pedsimkit.core.plugins import PluginInfo, PluginRegistry, get_registry
from pedsimkit.core.scene import PedestrianSpec, Scene
from pedsimkit.core.state import GoalMode, WorldState
from pedsimkit.core.world import World, WorldConfig
from pedsimkit.errors import ConfigError
from pedsimkit.eval._realism_tracks import SceneTracks

__all__ = [
    "PLAYBACK",
    "Batch",
    "SceneRun",
    "SimulatedTracks",
    "plan_all",
    "plan_focal",
    "run_serially",
    "simulate_all",
    "simulate_focal",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

PLAYBACK = "realism-recorded"
"""Strategy name of the pedestrians that walk their recordings (registered only in the realism run's registry)."""
_PLAYBACK_SPEED_MARGIN = 1.0  # m/s above a track's fastest step: the world's speed cap never bends a recording
_TIME_EPS = 1e-6  # s
_FIRST_STEP = 0.1 * _TIME_EPS
"""s: recorded people present at a track's start enter after the first step, so that the scene starts
with one pedestrian (the simulated one) and recorded couples closer than two radii are no error."""


class _Playback(Behavior):
    """Pedestrians on their recordings: the velocity that lands on the next grid sample of the track.

    The run hands it the scene's tracks after the world is built (:meth:`attach`); until then (the
    world's first reset) it has nothing to play.
    """

    name = PLAYBACK
    description = "walks recorded tracks exactly (realism runs only)"

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(params)
        self._tracks: FloatArray = np.zeros((0, 0, 2))
        self._track_of = np.zeros((0, 0), np.int64)
        self._start_frame = np.zeros(0)
        self._frame_dt = 1.0

    def attach(self, scene: SceneTracks, track_of: IntArray, start_frame: FloatArray) -> None:
        """Play ``scene``'s tracks: slot (e, n) walks track ``track_of[e, n]`` (-1: none).

        Environment e starts at the (fractional) frame ``start_frame[e]`` of the scene.
        """
        self._tracks = scene.positions
        self._track_of = track_of
        self._start_frame = start_frame
        self._frame_dt = scene.frame_dt

    def compute_velocities(self, world: WorldState, controlled: BoolArray, ctx: StepContext) -> FloatArray:
        """(E, N, 2) m/s: onto the track's position one step later; zero without one."""
        p = world.pedestrians
        out = np.zeros_like(p.velocity)
        if self._track_of.size == 0:
            return out
        e_idx, n_idx = np.nonzero(controlled & (self._track_of >= 0))  # only the present recorded people
        frame = (self._start_frame + (world.step_count + 1) * ctx.dt / self._frame_dt)[e_idx]
        target = _interpolate(self._tracks, frame, self._track_of[e_idx, n_idx])  # (P, 2)
        usable = np.isfinite(target[:, 0])
        e_idx, n_idx = e_idx[usable], n_idx[usable]
        out[e_idx, n_idx] = (target[usable] - p.position[e_idx, n_idx]) / ctx.dt
        return out


def _interpolate(tracks: FloatArray, frame: FloatArray, track: IntArray) -> FloatArray:
    """Positions (..., 2) of tracks ``track`` (...) at fractional frames ``frame`` (broadcast to it); NaN outside."""
    f_count = tracks.shape[0]
    frame = np.broadcast_to(frame, track.shape)
    lo = np.clip(np.floor(frame + 1e-9).astype(np.int64), 0, f_count - 1)
    hi = np.minimum(lo + 1, f_count - 1)
    a = np.clip(frame - lo, 0.0, 1.0)[..., None]
    safe = np.maximum(track, 0)
    p_lo, p_hi = tracks[lo, safe], tracks[hi, safe]
    on_lo = a <= 1e-6  # on a frame only that frame counts: a track's last sample still has a position
    value = np.where(on_lo, p_lo, (1.0 - a) * p_lo + a * p_hi)
    outside = (track < 0) | (frame < -1e-9) | (frame > f_count - 1 + 1e-9)
    value[outside] = np.nan
    out: FloatArray = value
    return out


def _registry() -> PluginRegistry:
    """The installed plug-ins plus the playback strategy."""
    base = get_registry()
    registry = PluginRegistry({kind: dict(table) for kind, table in base.plugins.items()}, list(base.failures))
    registry.add(PluginInfo(PLAYBACK, "behavior", _Playback, "pedsimkit", "", "pedsimkit.eval._realism_sim"))
    return registry


@dataclass
class SimulatedTracks:
    """The simulated paths of a set of tracks, each on the world grid from its own start.

    Attributes:
        track: (J,) int64, index of each simulated track in its scene (over U).
        dt: grid step, s.
        positions: (J, K + 1, 2) float64, m: position at ``k dt`` after the track's start; NaN after
            its run ended.
        steps: (J,) int64, the last k of each run (arrival, or its time limit).
        arrived_step: (J,) int64, the k it first reached its goal, -1 if it never did.
        nearest: (J, K + 1) float64, m: centre distance to the nearest other pedestrian present, inf
            when alone; NaN after the run ended.
    """

    track: IntArray
    dt: float
    positions: FloatArray
    steps: IntArray
    arrived_step: IntArray
    nearest: FloatArray


def _steps_per_frame(scene: SceneTracks, dt: float) -> int:
    ratio = scene.frame_dt / dt
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise ConfigError(f"dt: {dt:g} s must divide the annotation interval of {scene.name} ({scene.frame_dt:g} s)")
    return round(ratio)


def _time_limit(duration: FloatArray, factor: float, slack: float, dt: float) -> IntArray:
    """(J,) steps each run may last: ``factor`` times the recorded duration plus ``slack`` s."""
    limit: IntArray = np.ceil((factor * duration + slack) / dt - 1e-9).astype(np.int64)
    return limit


def _nearest_distance(world: World, focal: BoolArray) -> FloatArray:
    """(E, N) m: for pedestrians in ``focal``, the centre distance to the nearest other valid one; inf if none."""
    p = world.state.pedestrians
    out = np.full(p.valid.shape, np.inf)
    e_idx, n_idx = np.nonzero(focal & p.valid)
    if e_idx.size == 0:
        return out
    gap = np.linalg.norm(p.position[e_idx, n_idx][:, None, :] - p.position[e_idx], axis=-1)  # (F, N)
    others = p.valid[e_idx].copy()
    others[np.arange(e_idx.size), n_idx] = False
    out[e_idx, n_idx] = np.min(np.where(others, gap, np.inf), axis=-1)
    return out


def _separate_starts(specs: list[PedestrianSpec]) -> None:
    """Delay by a fraction of a microsecond the pedestrians whose start at t = 0 overlaps an earlier one.

    Recorded people walk closer than two body radii (couples, groups); a scene may not start with
    overlapping discs, a later entrance may (docs/scenario-format.md).
    """
    at_start = [i for i, spec in enumerate(specs) if spec.appear_time == 0]
    if len(at_start) < 2:
        return
    centre = np.array([specs[i].position for i in at_start])
    radius = np.array([specs[i].radius for i in at_start])
    overlap = np.linalg.norm(centre[:, None] - centre[None], axis=-1) < radius[:, None] + radius[None]
    kept = np.zeros(len(at_start), bool)
    for a in range(len(at_start)):  # greedy in slot order: the simulated pedestrian (slot 0) is always kept
        if np.any(overlap[a, :a] & kept[:a]):
            specs[at_start[a]].appear_time = _FIRST_STEP
        else:
            kept[a] = True


def _initial_velocity(scene: SceneTracks, u: IntArray) -> FloatArray:
    """(J, 2) m/s: the first finite difference of each track (zero for a single sample)."""
    first = scene.first[u]
    nxt = np.minimum(first + 1, scene.last[u])
    v: FloatArray = (scene.positions[nxt, u] - scene.positions[first, u]) / scene.frame_dt
    return np.nan_to_num(v)


Strategies = Mapping[str, Mapping[str, Any]]
"""Strategy name -> its parameters (on top of its defaults or preset), simulated together."""


def _empty_result(tracks: IntArray, dt: float, limit: IntArray, k_max: int) -> SimulatedTracks:
    return SimulatedTracks(
        tracks,
        dt,
        np.full((tracks.size, k_max + 1, 2), np.nan),
        limit.copy(),
        np.full(tracks.size, -1, np.int64),
        np.full((tracks.size, k_max + 1), np.nan),
    )


def _split(joint: SimulatedTracks, names: Sequence[str]) -> dict[str, SimulatedTracks]:
    """The per-strategy results of a joint run whose rows are strategy-major (S * J)."""
    j = joint.track.size // max(len(names), 1)
    out = {}
    for s, name in enumerate(names):
        rows = slice(s * j, (s + 1) * j)
        out[name] = SimulatedTracks(
            joint.track[rows],
            joint.dt,
            joint.positions[rows],
            joint.steps[rows],
            joint.arrived_step[rows],
            joint.nearest[rows],
        )
    return out


@dataclass(frozen=True)
class Batch:
    """One world of a realism run: everything a worker process needs besides the scene (picklable).

    Attributes:
        scene: the scene's short name (the worker looks the scene up by it).
        index: the batch's position in its run (:attr:`SceneRun.batches`).
        cost: an estimate of its work (steps x pedestrian slots x strategies), to start the
            largest first when batches are spread over processes.
        call: a module-level function ``call(scene, **kwargs)``, returning what
            :meth:`SceneRun.add` takes.
        kwargs: its arguments.
    """

    scene: str
    index: int
    cost: float
    call: Callable[..., Any]
    kwargs: dict[str, Any]

    def run(self, scene: SceneTracks) -> Any:
        """Simulate this batch on ``scene`` (the scene named :attr:`scene`)."""
        return self.call(scene, **self.kwargs)


class SceneRun:
    """The simulation of one scene, split into independent :class:`Batch` es.

    Run every batch (in this process or in others, in any order), hand each result to :meth:`add`,
    then :meth:`result` gives the strategies' simulated tracks, the same bit for bit however the
    batches were run: each batch is a world of its own with its own generators.
    """

    def __init__(self, names: Sequence[str], batches: list[Batch]) -> None:
        self.names = list(names)
        self.batches = batches
        self._done: set[int] = set()

    def add(self, index: int, part: Any) -> None:
        """The result of batch ``index`` (what its :meth:`Batch.run` returned)."""
        self._done.add(index)

    @property
    def complete(self) -> bool:
        """Every batch has its result."""
        return len(self._done) == len(self.batches)

    def result(self) -> dict[str, SimulatedTracks]:
        """Strategy name -> its simulated tracks (every batch must have been added)."""
        raise NotImplementedError


class _FocalRun(SceneRun):
    """A focal run: batches of tracks; each batch's rows are written into one strategy-major result."""

    def __init__(
        self, names: Sequence[str], batches: list[Batch], out: SimulatedTracks, joint_rows: list[IntArray]
    ) -> None:
        super().__init__(names, batches)
        self._out = out
        self._joint_rows = joint_rows

    def add(self, index: int, part: Any) -> None:
        rows = self._joint_rows[index]
        width = part.positions.shape[1]
        self._out.positions[rows, :width] = part.positions
        self._out.nearest[rows, :width] = part.nearest
        self._out.steps[rows] = part.steps
        self._out.arrived_step[rows] = part.arrived_step
        super().add(index, part)

    def result(self) -> dict[str, SimulatedTracks]:
        assert self.complete, "a batch of the run has no result"
        return _split(self._out, self.names)


class _AllRun(SceneRun):
    """Mode ``"all"``: one batch, the whole scene."""

    def __init__(self, names: Sequence[str], batches: list[Batch]) -> None:
        super().__init__(names, batches)
        self._result: dict[str, SimulatedTracks] = {}

    def add(self, index: int, part: Any) -> None:
        self._result = part
        super().add(index, part)

    def result(self) -> dict[str, SimulatedTracks]:
        assert self.complete, "the run has no result"
        return self._result


def run_serially(run: SceneRun, scene: SceneTracks) -> dict[str, SimulatedTracks]:
    """Simulate every batch of ``run`` in this process, in order; the strategies' simulated tracks."""
    for batch in run.batches:
        run.add(batch.index, batch.run(scene))
    return run.result()


def simulate_focal(
    scene: SceneTracks, strategies: Strategies, tracks: IntArray, **settings: Any
) -> dict[str, SimulatedTracks]:
    """Simulate each of ``tracks`` (J,) among the others' recordings, per strategy, in this process.

    ``settings``: the keyword arguments of :func:`plan_focal`.
    """
    return run_serially(plan_focal(scene, strategies, tracks, **settings), scene)


def plan_focal(
    scene: SceneTracks,
    strategies: Strategies,
    tracks: IntArray,
    *,
    dt: float,
    radius: float,
    preferred_speed: float | None,
    time_limit_factor: float,
    time_limit_slack: float,
    goal_tolerance: float,
    neighbor_range: float,
    batch_size: int,
    seed: int,
) -> SceneRun:
    """The batches that simulate each of ``tracks`` (J,) among the others' recordings (module docstring, ``"focal"``).

    Tracks are grouped into batches of ``batch_size`` tracks in order of their time limits, so that
    short runs do not wait for long ones; each batch is one world holding ``batch_size`` environments
    per strategy.

    Args:
        strategies: name -> parameters of every strategy to simulate.
        preferred_speed: max speed of the simulated pedestrians, m/s; None: each track's median
            walking speed.
        neighbor_range: recorded people who never come this close (m) to the track's recorded
            position are left out of its environment (inf: nobody is).
        seed: seeds every batch's environments (``SeedSequence(seed)`` spawned per batch, then per
            track); a track's environment has the same generator for every strategy.

    Returns:
        The run; its result is strategy name -> its simulated tracks, in the order of ``tracks``.
    """
    names = list(strategies)
    per_frame = _steps_per_frame(scene, dt)
    tracks = np.asarray(tracks, np.int64)
    limit = _time_limit(scene.duration[tracks], time_limit_factor, time_limit_slack, dt)
    order = np.argsort(limit, kind="stable")
    k_max = int(limit.max()) if limit.size else 0
    count = len(names)
    out = _empty_result(np.tile(tracks, count), dt, np.tile(limit, count), k_max)
    seeds = np.random.SeedSequence(seed).spawn(max(1, -(-tracks.size // batch_size)))
    # Pedestrian slots of a track's environment: at most everyone present during its run.
    end_frame = scene.first[tracks] + limit / per_frame
    overlapping = (scene.first[None, :] <= end_frame[:, None]) & (scene.last[None, :] >= scene.first[tracks][:, None])
    slots = overlapping.sum(axis=1)
    batches: list[Batch] = []
    joint_rows: list[IntArray] = []
    for b, start in enumerate(range(0, tracks.size, batch_size)):
        rows = order[start : start + batch_size]
        kwargs = {
            "strategies": {name: dict(params) for name, params in strategies.items()},
            "focal": tracks[rows], "limit": limit[rows], "seed": seeds[b], "dt": dt, "radius": radius,
            "preferred_speed": preferred_speed, "goal_tolerance": goal_tolerance, "neighbor_range": neighbor_range,
        }  # fmt: skip
        cost = float(limit[rows].max() * slots[rows].sum() * count)
        batches.append(Batch(scene.name, b, cost, _run_focal_batch, kwargs))
        joint_rows.append((np.arange(count)[:, None] * tracks.size + rows[None, :]).ravel())
    return _FocalRun(names, batches, out, joint_rows)


def _neighbours(scene: SceneTracks, u: int, end_frame: float, reach: float) -> IntArray:
    """Tracks other than ``u`` seen in frames ``[first[u], end_frame]`` that come within ``reach`` m of it.

    "Within reach" compares positions at the same frame, the track's goal standing in for it after
    its recorded end: people who never come that near cannot affect a strategy that sees no farther.
    """
    t_first = int(scene.first[u])
    last = min(int(np.floor(end_frame)), scene.positions.shape[0] - 1)
    seen = np.flatnonzero((scene.first <= last) & (scene.last >= t_first)).astype(np.int64)
    candidates: IntArray = seen[seen != u]
    if candidates.size == 0 or not np.isfinite(reach):
        return candidates
    frames = np.arange(t_first, last + 1)
    own = scene.positions[np.minimum(frames, scene.last[u]), u]  # (F, 2), held at the goal after the end
    gap = np.linalg.norm(scene.positions[frames][:, candidates] - own[:, None], axis=-1)  # (F, C), NaN when absent
    near = np.any(gap < reach, axis=0)
    out: IntArray = candidates[near]
    return out


def _peak_speed(scene: SceneTracks) -> FloatArray:
    """(U,) m/s: each track's fastest step between frames."""
    step = np.linalg.norm(np.diff(scene.positions, axis=0), axis=-1) / scene.frame_dt
    return np.nanmax(np.where(np.isfinite(step), step, 0.0), axis=0) if step.size else np.zeros(scene.ids.size)


def _run_focal_batch(
    scene: SceneTracks,
    *,
    strategies: Strategies,
    focal: IntArray,
    limit: IntArray,
    seed: np.random.SeedSequence,
    dt: float,
    radius: float,
    preferred_speed: float | None,
    goal_tolerance: float,
    neighbor_range: float,
) -> SimulatedTracks:
    """One world: the batch's tracks ``focal`` (B,) once per strategy; returns their runs, strategy-major
    (S * B rows, ``limit.max() + 1`` steps)."""
    per_frame = _steps_per_frame(scene, dt)
    speed = scene.preferred_speed if preferred_speed is None else np.full(scene.ids.size, preferred_speed)
    peak = _peak_speed(scene)
    frame_dt = scene.frame_dt
    velocity0 = _initial_velocity(scene, focal)
    focal_specs: list[PedestrianSpec] = []
    recorded_specs: list[list[PedestrianSpec]] = []
    slot_tracks: list[IntArray] = []
    for j, u in enumerate(focal):  # scene set-up, once per track (not per step, not per strategy)
        t_first = int(scene.first[u])
        others = _neighbours(scene, int(u), t_first + limit[j] / per_frame, neighbor_range)
        goal = scene.positions[scene.last[u], u]
        focal_specs.append(
            PedestrianSpec(
                tuple(scene.positions[t_first, u]),
                (float(goal[0]), float(goal[1])),
                PLAYBACK,  # replaced by each strategy's name below
                radius,
                float(max(speed[u], 0.05)),
                (float(velocity0[j, 0]), float(velocity0[j, 1])),
                GoalMode.STOP,
            )
        )
        appear = np.maximum(0, np.ceil((scene.first[others] - t_first) * per_frame - 1e-9)).astype(np.int64)
        start = _interpolate(scene.positions, t_first + appear / per_frame, others)  # on its track at that step
        leave = (scene.last[others] - t_first) * frame_dt + _TIME_EPS
        cap = peak[others] + _PLAYBACK_SPEED_MARGIN
        specs = []
        for i in range(others.size):
            xy = (float(start[i, 0]), float(start[i, 1]))
            specs.append(
                PedestrianSpec(
                    xy,
                    xy,
                    PLAYBACK,
                    radius,
                    float(cap[i]),
                    (0.0, 0.0),
                    GoalMode.STOP,
                    appear_time=max(appear[i] * dt - _TIME_EPS, _FIRST_STEP),
                    leave_time=float(leave[i]),
                )
            )
        recorded_specs.append(specs)
        slot_tracks.append(np.concatenate([[-1], others]).astype(np.int64))
    scenes = [
        Scene(
            pedestrians=[replace(focal_specs[j], behavior=name), *recorded_specs[j]],
            name=f"{scene.name}:{scene.ids[u]}",
        )
        for name in strategies
        for j, u in enumerate(focal)
    ]
    children = seed.spawn(focal.size)
    world = World(
        scenes,
        WorldConfig(dt=dt, pedestrian_goal_tolerance=goal_tolerance),
        rngs=[np.random.default_rng(c) for _ in strategies for c in children],  # the same stream per strategy
        registry=_registry(),
        behavior_params={name: params for name, params in strategies.items()},
    )
    n = world.state.pedestrians.valid.shape[1]
    track_of = np.full((focal.size, n), -1, np.int64)
    for e, ids in enumerate(slot_tracks):
        track_of[e, : ids.size] = ids
    playback = world.behaviors.get(PLAYBACK)
    count = len(strategies)
    if isinstance(playback, _Playback):
        playback.attach(scene, np.tile(track_of, (count, 1)), np.tile(scene.first[focal].astype(np.float64), count))
    joint_limit = np.tile(limit, count)
    out = _empty_result(np.tile(focal, count), dt, joint_limit, int(limit.max()))
    _step_and_record(world, joint_limit, np.arange(count * focal.size), out)
    return out


def _focal_nearest(world: World, envs: IntArray) -> FloatArray:
    """(K,) m: centre distance of the slot-0 pedestrian of each of ``envs`` (K,) to the nearest other valid one.

    inf where there is none (or slot 0 is not valid).
    """
    p = world.state.pedestrians
    position, valid = p.position[envs], p.valid[envs]
    gap = np.linalg.norm(position - position[:, :1], axis=-1)  # (K, N)
    valid[:, 0] = False
    nearest: FloatArray = np.min(np.where(valid, gap, np.inf), axis=1, initial=np.inf)
    nearest[~p.valid[envs, 0]] = np.inf
    return nearest


def _step_and_record(world: World, limit: IntArray, rows: IntArray, out: SimulatedTracks) -> None:
    """Step until every environment's slot-0 pedestrian arrived or ran out of time; write into ``out``."""
    st = world.state
    running = np.ones(world.num_envs, bool)
    out.positions[rows, 0] = st.pedestrians.position[:, 0]
    out.nearest[rows, 0] = _focal_nearest(world, np.arange(world.num_envs))
    k = 0
    while running.any():
        events = world.step()
        k += 1
        arrived = events.pedestrian_arrived[:, 0] & running
        envs = np.flatnonzero(running)
        out.positions[rows[envs], k] = st.pedestrians.position[envs, 0]
        out.nearest[rows[envs], k] = _focal_nearest(world, envs)
        out.arrived_step[rows[arrived]] = k
        out.steps[rows[arrived]] = k
        done = running & (arrived | (k >= limit))
        running &= ~done
        # A finished environment is retired: its people leave, so that the strategies and the
        # playback skip it while the others of its world run on (environments never interact).
        st.pedestrians.exists[done] = False
        st.pedestrians.valid[done] = False


def plan_all(scene: SceneTracks, strategies: Strategies, tracks: IntArray, **settings: Any) -> SceneRun:
    """Mode ``"all"`` as a run of one batch (the whole scene, :func:`simulate_all` with ``settings``)."""
    names = list(strategies)
    steps = float(np.max(scene.last - scene.first.min()) + 1) * _steps_per_frame(scene, settings["dt"])
    kwargs = {"strategies": {name: dict(params) for name, params in strategies.items()}, "tracks": tracks, **settings}
    return _AllRun(names, [Batch(scene.name, 0, steps * scene.ids.size * len(names), simulate_all, kwargs)])


def simulate_all(
    scene: SceneTracks,
    strategies: Strategies,
    tracks: IntArray,
    *,
    dt: float,
    radius: float,
    preferred_speed: float | None,
    time_limit_factor: float,
    time_limit_slack: float,
    goal_tolerance: float,
    seed: int,
) -> dict[str, SimulatedTracks]:
    """Simulate every pedestrian of the scene at once from its recorded start (module docstring, mode ``"all"``).

    One environment per strategy (all in one world, with the same generator,
    ``SeedSequence(seed).spawn(1)[0]``); a pedestrian enters at its recorded first sample and
    leaves the scene when it reaches its goal or its time limit. Only ``tracks`` are reported,
    every track is simulated.

    Returns:
        Strategy name -> its simulated tracks, in the order of ``tracks``.
    """
    per_frame = _steps_per_frame(scene, dt)
    names = list(strategies)
    count, u_count = len(names), scene.ids.size
    everyone = np.arange(u_count)
    limit_all = _time_limit(scene.duration, time_limit_factor, time_limit_slack, dt)
    speed = scene.preferred_speed if preferred_speed is None else np.full(u_count, preferred_speed)
    velocity0 = _initial_velocity(scene, everyone)
    t0 = int(scene.first.min())
    specs = []
    for u in everyone:
        appear = (scene.first[u] - t0) * per_frame
        goal = scene.positions[scene.last[u], u]
        specs.append(
            PedestrianSpec(
                tuple(scene.positions[scene.first[u], u]),
                (float(goal[0]), float(goal[1])),
                PLAYBACK,  # replaced by each strategy's name below
                radius,
                float(max(speed[u], 0.05)),
                (float(velocity0[u, 0]), float(velocity0[u, 1])),
                GoalMode.STOP,
                appear_time=max(appear * dt - _TIME_EPS, 0.0),
                leave_time=(appear + limit_all[u]) * dt + _TIME_EPS,
            )
        )
    _separate_starts(specs)
    child = np.random.SeedSequence(seed).spawn(1)[0]  # as World(seed=seed) seeds a world of one environment
    world = World(
        [Scene(pedestrians=[replace(spec, behavior=name) for spec in specs], name=scene.name) for name in names],
        WorldConfig(dt=dt, pedestrian_goal_tolerance=goal_tolerance),
        rngs=[np.random.default_rng(child) for _ in names],
        registry=_registry(),
        behavior_params={name: params for name, params in strategies.items()},
    )
    appear_step = ((scene.first - t0) * per_frame).astype(np.int64)
    total = int(np.max(appear_step + limit_all))
    k_max = int(limit_all.max())
    positions = np.full((count, u_count, k_max + 1, 2), np.nan)
    nearest = np.full((count, u_count, k_max + 1), np.nan)
    arrived_step = np.full((count, u_count), -1, np.int64)
    steps = np.tile(limit_all, (count, 1))
    st = world.state
    p = st.pedestrians
    everyone_mask = np.ones((count, u_count), bool)
    arrived = np.zeros((count, u_count), bool)
    for k in range(total + 1):
        local = k - appear_step  # (U,) each pedestrian's own step
        if k:
            present = p.valid.copy()
            events = world.step()
            # Who enters now starts with its recorded velocity (the world held it at rest while absent).
            entering = p.valid & ~present
            p.velocity[entering] = np.broadcast_to(velocity0, p.velocity.shape)[entering]
            arrived = events.pedestrian_arrived & (local >= 1) & (local <= steps) & (arrived_step < 0)
            arrived_step[arrived] = np.broadcast_to(local, arrived.shape)[arrived]
            steps[arrived] = arrived_step[arrived]
        s_idx, live = np.nonzero((local >= 0) & (local <= steps))
        positions[s_idx, live, local[live]] = p.position[s_idx, live]
        nearest[s_idx, live, local[live]] = _nearest_distance(world, everyone_mask)[s_idx, live]
        if k:  # leaves at its goal: nobody waits behind it
            p.leave_time[arrived] = np.broadcast_to(st.time[:, None], arrived.shape)[arrived]
            p.valid[arrived] = False
    picked = np.asarray(tracks, np.int64)
    return {
        name: SimulatedTracks(
            picked, dt, positions[s, picked], steps[s, picked], arrived_step[s, picked], nearest[s, picked]
        )
        for s, name in enumerate(names)
    }
