"""``replay``: pedestrians walk their recorded tracks until a robot comes near, then a base strategy takes over.

Every environment of a batch replays one time window of a recording (a replay dataset written by
``pedsimkit import-bag``, docs/datasets.md). The recorded tracks seen in the window
``[t0, t0 + window]`` are resampled on the world's time grid ``t0 + k dt`` (linear interpolation
between the dataset's frames, interior gaps of a track filled linearly) and ordered by the step at
which they first appear, then by track id: the ``j``-th pedestrian of this strategy in an
environment (in slot order) replays the ``j``-th track of its window (:func:`window_tracks`).

At step ``k`` a replayed pedestrian gets the velocity ``(track(k + 1) - position) / dt``: on its
track it moves exactly along it; off it (a scene not built from the recording) it heads for the
track at no more than its ``max_speed``. Where the track has no sample at ``k + 1`` (before it
appears, after it ends) the pedestrian stands. Once any robot's centre comes within
``trigger_radius`` of the pedestrian's, the pedestrian is handed to the ``base`` strategy for good
(until the environment is reset): the base sees a view of the world in which that pedestrian's goal
is its track's last position in the window and its ``max_speed`` its preferred (median walking)
speed. Pedestrians of this strategy beyond the window's track count have no recording and are the
base's from the start, with their own goal and speed (without a ``dataset``, all of them are).

:func:`pedsimkit.eval.validate.replay_scene` builds scenes whose pedestrians start on their tracks
and enter and leave the scene at their recorded times (``appear_time`` / ``leave_time``).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator

from pedsimkit._tracks import positions_by_track_id
from pedsimkit.core.behavior import Behavior, StepContext
from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.params import PluginParams
from pedsimkit.core.plugins import get_registry
from pedsimkit.core.scene import DEFAULT_PEDESTRIAN_MAX_SPEED
from pedsimkit.core.state import WorldState
from pedsimkit.errors import ConfigError, DataError

__all__ = ["RecordedTracks", "Replay", "ReplayParams", "TrackWindow", "recorded_tracks", "window_tracks"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

MOVING_SPEED = 0.1
"""m/s: steps faster than this count as walking for a track's preferred speed."""
_GRID_TOLERANCE = 1e-9  # s: a grid time this close to a frame time is that frame


@dataclass(frozen=True)
class RecordedTracks:
    """The raw tracks of a dataset, the only part of it the behaviour keeps.

    Attributes:
        path: the dataset file.
        time: (T,) float64, s since the dataset's ``meta.start_stamp_ns``, increasing.
        ids: (T, P) int64 track ids, -1 in padding slots.
        positions: (T, P, 2) float64, m, world (odometry) frame.
    """

    path: str
    time: FloatArray
    ids: IntArray
    positions: FloatArray


@functools.lru_cache(maxsize=4)
def _load_tracks(path: str, mtime_ns: int, size: int) -> RecordedTracks:
    from pedsimkit.io import load_dataset  # the io package is only needed once a replay starts

    d = load_dataset(path)
    return RecordedTracks(path, d.time, np.where(d.track_mask, d.track_ids, -1), d.track_positions)


def recorded_tracks(path: str | Path) -> RecordedTracks:
    """The tracks of dataset ``path`` (validated by :func:`pedsimkit.io.load_dataset`; cached per file version).

    Raises:
        DataError: a missing or invalid dataset.
    """
    p = Path(path)
    try:
        stat = p.stat()
    except OSError:
        raise DataError(f"{p}: no such dataset file") from None
    return _load_tracks(str(p.resolve()), stat.st_mtime_ns, stat.st_size)


_NO_TRACKS = RecordedTracks("", np.zeros(0), np.zeros((0, 0), np.int64), np.zeros((0, 0, 2)))
"""A recording without frames: every window is empty."""


@dataclass(frozen=True)
class TrackWindow:
    """The tracks of one window resampled on a time grid, in slot order.

    Attributes:
        start: t0, s (dataset time).
        dt: grid step, s.
        ids: (N,) int64 track ids.
        positions: (S, N, 2) float64, m, world frame, at ``start + k dt`` for k = 0..S-1; NaN where
            the track has no sample.
        first_step: (N,) int64, the first k with a sample.
        last_step: (N,) int64, the last k with a sample.
        final_position: (N, 2) float64, m: the position at ``last_step``.
        preferred_speed: (N,) float64, m/s: median speed of the walking steps (> 0.1 m/s), or 0.5
            for a track that never walks.
        peak_speed: (N,) float64, m/s: the fastest step (0 for a single sample).
    """

    start: float
    dt: float
    ids: IntArray
    positions: FloatArray
    first_step: IntArray
    last_step: IntArray
    final_position: FloatArray
    preferred_speed: FloatArray
    peak_speed: FloatArray

    @property
    def count(self) -> int:
        """N, the number of tracks."""
        return int(self.ids.shape[0])

    @property
    def steps(self) -> int:
        """S, the number of grid samples."""
        return int(self.positions.shape[0])


def _frame_positions(tracks: RecordedTracks, frames: slice, exclude: Sequence[int]) -> tuple[IntArray, FloatArray]:
    """Track ids (U,) seen in ``frames`` and their positions (F, U, 2) per frame, NaN where absent."""
    ids = tracks.ids[frames]
    present = ids >= 0
    if len(exclude):
        present &= ~np.isin(ids, np.asarray(exclude, dtype=np.int64))
    return positions_by_track_id(ids, present, tracks.positions[frames])


def _resample(frame_time: FloatArray, dense: FloatArray, grid: FloatArray) -> FloatArray:
    """Linear interpolation of (F, U, 2) frame positions at grid times (S,); NaN where a neighbour is absent."""
    out = np.full((grid.size, dense.shape[1], 2), np.nan)
    if frame_time.size == 0:
        return out
    inside = (grid >= frame_time[0] - _GRID_TOLERANCE) & (grid <= frame_time[-1] + _GRID_TOLERANCE)
    g = np.clip(np.searchsorted(frame_time, grid, side="right") - 1, 0, max(frame_time.size - 2, 0))
    nxt = np.minimum(g + 1, frame_time.size - 1)
    span = frame_time[nxt] - frame_time[g]
    a = np.clip(np.where(span > 0, (grid - frame_time[g]) / np.where(span > 0, span, 1.0), 0.0), 0.0, 1.0)
    lo, hi = dense[g], dense[nxt]
    # On a frame (a ~ 0 or 1) only that frame counts, so a track seen there alone still has a sample.
    at_lo = a[:, None, None] <= _GRID_TOLERANCE
    at_hi = a[:, None, None] >= 1.0 - _GRID_TOLERANCE
    blend = (1.0 - a)[:, None, None] * lo + a[:, None, None] * hi
    values = np.where(at_lo, lo, np.where(at_hi, hi, blend))
    out[inside] = values[inside]
    return out


def _fill_gaps(positions: FloatArray) -> None:
    """Fill NaN samples between a track's first and last sample linearly, in place (S, N, 2)."""
    have = np.isfinite(positions[..., 0])
    steps = np.arange(positions.shape[0])
    for j in np.flatnonzero(have.any(axis=0)):  # only tracks with a hole: rare
        known = np.flatnonzero(have[:, j])
        if known[-1] - known[0] + 1 == known.size:
            continue
        inner = steps[known[0] : known[-1] + 1]
        for c in range(2):
            positions[inner, j, c] = np.interp(inner, known, positions[known, j, c])


def _speeds(positions: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
    """(preferred (N,), peak (N,)) m/s from consecutive samples of each track (S, N, 2)."""
    n = positions.shape[1]
    if positions.shape[0] < 2 or n == 0:
        return np.full(n, DEFAULT_PEDESTRIAN_MAX_SPEED), np.zeros(n)
    step = np.linalg.norm(np.diff(positions, axis=0), axis=-1) / dt  # (S-1, N), NaN where a sample is missing
    known = np.isfinite(step)
    walking = known & (step > MOVING_SPEED)
    # Median over the walking steps of each track; a track that never walks gets the default speed.
    ordered = np.sort(np.where(walking, step, np.inf), axis=0)  # walking steps first, ascending
    count = walking.sum(axis=0)
    cols = np.arange(n)
    median = 0.5 * (ordered[np.maximum(count - 1, 0) // 2, cols] + ordered[count // 2, cols])
    preferred = np.where(count > 0, median, DEFAULT_PEDESTRIAN_MAX_SPEED)
    peak = np.max(np.where(known, step, 0.0), axis=0)
    return preferred, peak


def window_tracks(
    tracks: RecordedTracks, start: float, length: float, dt: float, exclude_ids: Sequence[int] = ()
) -> TrackWindow:
    """The tracks seen in ``[start, start + length]`` sampled at ``start + k dt``, k = 0..floor(length / dt).

    Tracks are ordered by their first grid sample, then by id; tracks with no grid sample (seen
    between two grid times only) are left out. Deterministic: the same arguments give the same window.

    Args:
        tracks: from :func:`recorded_tracks`.
        start: t0, s (dataset time).
        length: window length, s (> 0).
        dt: grid step, s (> 0): the world's time step.
        exclude_ids: track ids to leave out (e.g. a pedestrian the recording's robot follows).
    """
    steps = int(np.floor(length / dt + 1e-9)) + 1
    grid: FloatArray = start + dt * np.arange(steps, dtype=np.float64)
    t = tracks.time
    lo = max(int(np.searchsorted(t, grid[0] + _GRID_TOLERANCE, side="right")) - 1, 0)
    hi = min(int(np.searchsorted(t, grid[-1] - _GRID_TOLERANCE, side="left")) + 1, t.size)
    ids, dense = _frame_positions(tracks, slice(lo, hi), exclude_ids)
    positions = _resample(t[lo:hi], dense, grid)
    _fill_gaps(positions)
    have = np.isfinite(positions[..., 0])
    keep = have.any(axis=0)
    ids, positions, have = ids[keep], positions[:, keep], have[:, keep]
    first = np.argmax(have, axis=0).astype(np.int64)
    last = (steps - 1 - np.argmax(have[::-1], axis=0)).astype(np.int64)
    order = np.lexsort((ids, first))
    ids, positions, first, last = ids[order], positions[:, order], first[order], last[order]
    preferred, peak = _speeds(positions, dt)
    final = positions[last, np.arange(ids.size)] if ids.size else np.zeros((0, 2))
    return TrackWindow(float(start), float(dt), ids, positions, first, last, final, preferred, peak)


class ReplayParams(PluginParams):
    """Parameters of ``replay``."""

    dataset: str | None = Field(
        None, description="replay dataset (.npz from pedsimkit import-bag); None: no tracks, all pedestrians the base's"
    )
    windows: list[float] = Field(
        default_factory=lambda: [0.0],
        description="t0 of each environment's window, s of dataset time (one per environment, or one for all)",
    )
    window: float = Field(20.0, gt=0, description="window length, s: the tracks seen in [t0, t0 + window] replay")
    base: str = Field("orca", description="registered behaviour that takes over near a robot")
    base_params: dict[str, Any] = Field(default_factory=dict, description="parameters of the base behaviour")
    trigger_radius: float = Field(2.0, ge=0, description="a robot centre this close (m) hands a pedestrian over")
    exclude_ids: list[int] = Field(default_factory=list, description="track ids not replayed")

    @field_validator("base")
    @classmethod
    def _not_itself(cls, value: str) -> str:
        if value == "replay":
            raise ValueError("the base cannot be 'replay' itself")
        return value


@dataclass
class _Packed:
    """The windows of a batch on one grid: (E, S, N, 2) positions, (E, N, 2) final positions, ..."""

    dt: float
    positions: FloatArray
    final_position: FloatArray
    preferred_speed: FloatArray
    count: IntArray


class Replay(Behavior[ReplayParams]):
    """Recorded pedestrians that hand over to a base strategy near a robot (module docstring)."""

    name = "replay"
    description = "walks recorded tracks (a replay dataset) and hands over to a base strategy near a robot"

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(params)
        # Without a recording every pedestrian is beyond the (zero) tracks of its window: the base's.
        self.tracks = recorded_tracks(self.params.dataset) if self.params.dataset else _NO_TRACKS
        self._base = get_registry().behavior(self.params.base, self.params.base_params)
        self._windows: dict[float, TrackWindow] = {}
        self._packed: _Packed | None = None
        self._handed = np.zeros((0, 0), dtype=bool)
        """(E, N) bool: pedestrians handed to the base (sticky until their environment is reset)."""

    # --- windows --------------------------------------------------------------------------------

    def window(self, env: int, dt: float) -> TrackWindow:
        """The :class:`TrackWindow` environment ``env`` replays at time step ``dt``."""
        starts = self.params.windows
        t0 = float(starts[env] if len(starts) > 1 else starts[0])
        cached = self._windows.get(t0)
        if cached is None or cached.dt != dt:
            cached = window_tracks(self.tracks, t0, self.params.window, dt, self.params.exclude_ids)
            self._windows[t0] = cached
        return cached

    def _pack(self, num_envs: int, dt: float) -> _Packed:
        packed = self._packed
        if packed is not None and packed.dt == dt and packed.count.size == num_envs:
            return packed
        starts = self.params.windows
        if len(starts) not in (1, num_envs):
            raise ConfigError(
                f"behavior 'replay': params.windows has {len(starts)} entries but the world has {num_envs} "
                "environments; give one t0 per environment, or one for all"
            )
        windows = [self.window(e, dt) for e in range(num_envs)]
        s = max(w.steps for w in windows)
        n = max(max(w.count for w in windows), 1)
        positions = np.full((num_envs, s, n, 2), np.nan)
        final = np.zeros((num_envs, n, 2))
        preferred = np.full((num_envs, n), DEFAULT_PEDESTRIAN_MAX_SPEED)
        for e, w in enumerate(windows):  # once per batch, not per step
            positions[e, : w.steps, : w.count] = w.positions
            final[e, : w.count] = w.final_position
            preferred[e, : w.count] = w.preferred_speed
        self._packed = _Packed(dt, positions, final, preferred, np.array([w.count for w in windows], np.int64))
        return self._packed

    def track_of(self, world: WorldState) -> IntArray:
        """(E, N) int64: the window track each pedestrian slot replays, -1 for none.

        The ``j``-th slot (in slot order) of this strategy in environment ``e`` replays track ``j``
        of ``e``'s window, whether or not the pedestrian is in the scene yet.
        """
        p = world.pedestrians
        packed = self._pack(world.num_envs, world.dt)
        if self.name not in world.strategy_names:
            return np.full(p.valid.shape, -1, np.int64)
        mine = p.exists & (p.strategy == world.strategy_names.index(self.name))
        rank = np.cumsum(mine, axis=1) - 1
        return np.where(mine & (rank < packed.count[:, None]), rank, -1).astype(np.int64)

    # --- state ----------------------------------------------------------------------------------

    @property
    def handed_over(self) -> BoolArray:
        """(E, N) bool: the pedestrians the base drives now (a copy)."""
        return self._handed.copy()

    def _fit(self, shape: tuple[int, int]) -> None:
        if self._handed.shape == shape:
            return
        grown = np.zeros(shape, dtype=bool)
        e, n = (min(a, b) for a, b in zip(shape, self._handed.shape, strict=True))
        grown[:e, :n] = self._handed[:e, :n]
        self._handed = grown

    def reset(self, world: WorldState, env_mask: BoolArray, ctx: StepContext) -> None:
        """Forget the hand-overs of the environments in ``env_mask``: their replay restarts at t0."""
        self._fit(world.pedestrians.valid.shape)
        self._handed[env_mask] = False
        self._base.reset(world, env_mask, ctx)

    # --- decisions ------------------------------------------------------------------------------

    def compute_velocities(self, world: WorldState, controlled: BoolArray, ctx: StepContext) -> FloatArray:
        """(E, N, 2) m/s: along the recorded tracks, or the base's velocities for handed-over pedestrians."""
        self._fit(controlled.shape)
        p, r = world.pedestrians, world.robots
        packed = self._pack(world.num_envs, ctx.dt)
        track = self.track_of(world)
        if r.count:
            gap = np.linalg.norm(p.position[:, :, None, :] - r.position[:, None, :, :], axis=-1)  # (E, N, R)
            near = np.any((gap < self.params.trigger_radius) & r.present[:, None, :], axis=-1)
            self._handed |= controlled & near
        to_base = controlled & (self._handed | (track < 0))
        out = np.zeros_like(p.velocity)
        following = controlled & ~to_base
        if following.any():
            out[following] = self._follow(world, packed, track, ctx.dt)[following]
        if to_base.any():
            view = self._base_view(world, packed, track)
            out[to_base] = self._base.compute_velocities(view, to_base, ctx)[to_base]
        return out

    def _follow(self, world: WorldState, packed: _Packed, track: IntArray, dt: float) -> FloatArray:
        """(E, N, 2) m/s toward the next grid sample of each slot's track, capped at max speed; 0 without one."""
        p = world.pedestrians
        steps = packed.positions.shape[1]
        k = world.step_count + 1  # (E,): the sample the step ends on
        e_idx = np.arange(world.num_envs)[:, None]
        target = packed.positions[e_idx, np.minimum(k, steps - 1)[:, None], np.maximum(track, 0)]  # (E, N, 2)
        usable = (track >= 0) & (k < steps)[:, None] & np.isfinite(target[..., 0])
        velocity = np.where(usable[..., None], (np.nan_to_num(target) - p.position) / dt, 0.0)
        speed = np.linalg.norm(velocity, axis=-1)
        scale = np.where(speed > p.max_speed, p.max_speed / np.maximum(speed, 1e-12), 1.0)
        return velocity * scale[..., None]

    def _base_view(self, world: WorldState, packed: _Packed, track: IntArray) -> WorldState:
        """The world with each replayed pedestrian's goal at its track's end and its preferred speed."""
        p = world.pedestrians
        e_idx = np.arange(world.num_envs)[:, None]
        safe = np.maximum(track, 0)
        has = (track >= 0)[..., None]
        goal = np.where(has, packed.final_position[e_idx, safe], p.goal)
        speed = np.where(track >= 0, np.minimum(p.max_speed, packed.preferred_speed[e_idx, safe]), p.max_speed)
        return world.view(pedestrians=dataclasses.replace(p, goal=goal, max_speed=speed))

    def debug_info(self) -> dict[str, FloatArray]:
        """``replay/handed_over`` (E, N): 1.0 for pedestrians the base drives."""
        return {"replay/handed_over": self._handed.astype(np.float64)}


@hookimpl
def pedsimkit_behaviors() -> Sequence[type[Behavior]]:
    return [Replay]
