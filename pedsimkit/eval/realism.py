"""How human is a strategy? Behaviour plug-ins scored against recorded pedestrian tracks (docs/realism.md).

For every recorded track of a dataset (ETH/UCY files, or an ``import-bag`` dataset) the strategy
under test walks that pedestrian from its recorded start and initial velocity to its last recorded
position, while everyone else walks their recording (mode ``"focal"``) or is simulated too (mode
``"all"``); all tracks of a scene are environments of batched worlds
(:mod:`pedsimkit.eval._realism_sim`). The simulated path is compared with the recorded one:

- ``ade_4.8`` / ``fde_4.8``: mean / final distance (m) between simulated and recorded positions at
  the annotation times of the first 4.8 s (12 annotations at 2.5 Hz; tracks at least 4.8 s long);
- ``ade`` / ``fde``: the same over the whole recorded track;
- ``time_ratio``: simulated time to reach the goal / recorded duration (tracks that arrived);
- ``arrival``: fraction of tracks whose simulated pedestrian reached its goal within the time limit;
- ``speed_w1``: Wasserstein-1 distance (m/s) between the simulated and recorded speed distributions
  (speeds over one annotation interval, pooled over tracks, until arrival);
- ``min_dist_w1``: Wasserstein-1 distance (m) between the distributions of each track's minimum
  centre distance to anyone else, simulated and recorded;
- ``overlap``: fraction of tracks whose simulated pedestrian overlaps someone (centres closer than
  two body radii) at some step; the recording's own rate is reported beside it;
- ``path_ratio``: simulated path length (until arrival or time limit) / recorded path length.

Every figure comes with a bootstrap confidence interval over tracks (percentile, seeded). The
``constant-velocity`` strategy (straight at the goal at the preferred speed) and ``keep-velocity``
(the constant-velocity predictor of trajectory-prediction papers: the initial velocity, for ever)
are always scored as references.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from pedsimkit._atomic import atomic_write
from pedsimkit.errors import ConfigError
from pedsimkit.eval._realism_jobs import resolve_jobs, run_batches
from pedsimkit.eval._realism_sim import SceneRun, SimulatedTracks, plan_all, plan_focal, run_serially
from pedsimkit.eval._realism_tracks import OPENTRAJ_SCENES, SceneTracks, load_scene, resolve_scene_path

__all__ = [
    "METRICS",
    "REFERENCES",
    "BehaviorScore",
    "MetricValue",
    "RealismConfig",
    "RealismResult",
    "load_scenes",
    "markdown_table",
    "plot_tracks",
    "realism",
    "record_rrd",
    "score_behavior",
    "score_behaviors",
    "terminal_table",
    "to_json_text",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

REFERENCES: tuple[str, ...] = ("constant-velocity", "keep-velocity")
"""Reference strategies scored with every run."""

METRICS: dict[str, tuple[str, str]] = {
    "ade_4.8": ("ADE 4.8 s", "m"),
    "fde_4.8": ("FDE 4.8 s", "m"),
    "ade": ("ADE track", "m"),
    "fde": ("FDE track", "m"),
    "time_ratio": ("time to goal ratio", ""),
    "arrival": ("arrived", ""),
    "speed_w1": ("speed W1", "m/s"),
    "min_dist_w1": ("min-dist W1", "m"),
    "overlap": ("overlap rate", ""),
    "path_ratio": ("path length ratio", ""),
}
"""Metric key -> (column title, unit); the module docstring defines each."""

LOWER_IS_BETTER = {"ade_4.8", "fde_4.8", "ade", "fde", "speed_w1", "min_dist_w1"}
"""Metrics whose ideal is 0 (the ratios' ideal is 1, ``arrival``'s 1, ``overlap``'s the recording's rate)."""


class RealismConfig(BaseModel):
    """Settings of a realism run (the ``pedsimkit realism`` options)."""

    model_config = ConfigDict(extra="forbid")

    mode: Literal["focal", "all"] = Field(
        "focal", description="focal: one simulated pedestrian among the recordings; all: everyone simulated"
    )
    dt: float = Field(0.1, gt=0, description="simulation step, s (must divide the annotation interval)")
    radius: float = Field(0.25, gt=0, description="body radius of every pedestrian, m")
    preferred_speed: float | None = Field(
        None, gt=0, description="max speed of the simulated pedestrians, m/s; None: each track's median walking speed"
    )
    horizon: float = Field(4.8, gt=0, description="prediction horizon of ade_4.8 / fde_4.8, s")
    min_displacement: float = Field(1.0, ge=0, description="tracks moving less than this (m) are not scored")
    min_duration: float = Field(2.0, ge=0, description="tracks shorter than this (s) are not scored")
    max_tracks: int | None = Field(None, gt=0, description="score at most this many tracks per scene (evenly spaced)")
    time_limit_factor: float = Field(1.5, gt=0, description="a run lasts at most this times the recorded duration")
    time_limit_slack: float = Field(4.0, ge=0, description="... plus this many seconds")
    goal_tolerance: float = Field(0.3, gt=0, description="a pedestrian this close (m) to its goal has arrived")
    neighbor_range: float = Field(
        12.0, gt=0, description="focal mode: recorded people never this close (m) to the track are left out"
    )
    batch_size: int = Field(
        64, gt=0, description="tracks per world, each one environment per strategy (tracks sorted by time limit)"
    )
    bootstrap: int = Field(1000, ge=0, description="bootstrap resamples of the confidence intervals (0: none)")
    confidence: float = Field(0.95, gt=0, lt=1, description="confidence level of the intervals")
    seed: int = Field(0, description="seeds the worlds and the bootstrap")


@dataclass(frozen=True)
class MetricValue:
    """A metric over tracks: value, confidence interval and the number of tracks it used."""

    value: float
    low: float
    high: float
    count: int

    def as_dict(self) -> dict[str, float | int]:
        """JSON-ready: ``{"value", "low", "high", "n"}`` (NaN becomes None in the JSON writer)."""
        return {"value": self.value, "low": self.low, "high": self.high, "n": self.count}


@dataclass
class BehaviorScore:
    """The metrics of one strategy on one scene (or pooled over scenes, ``scene == "all"``).

    Attributes:
        behavior: the strategy name as given (``"sfm"``, ``"orca@eth-ucy"``).
        params: parameters given on top of its defaults / preset.
        scene: the scene's short name.
        metrics: metric key -> value.
        seconds: wall time of its simulations, s (its share of joint runs with other strategies).
        tracks: (J,) int64 indices of the scored tracks in the scene (not for pooled scores).
        simulated: the simulated paths (not for pooled scores).
    """

    behavior: str
    params: dict[str, Any]
    scene: str
    metrics: dict[str, MetricValue]
    seconds: float
    tracks: IntArray | None = None
    simulated: SimulatedTracks | None = None
    per_track: dict[str, FloatArray] = field(default_factory=dict)


@dataclass
class RealismResult:
    """Everything a realism run measured.

    Attributes:
        config: the settings.
        scenes: the recordings, by short name.
        scores: one per (scene, strategy), then the pooled ones (``scene == "all"``) when there are
            several scenes.
        recorded: per scene (and ``"all"``), the recording's own overlap rate and mean minimum
            distance, for comparison.
        seconds: wall time of the whole run, s.
    """

    config: RealismConfig
    scenes: dict[str, SceneTracks]
    scores: list[BehaviorScore]
    recorded: dict[str, dict[str, MetricValue]]
    seconds: float

    def score(self, behavior: str, scene: str = "all") -> BehaviorScore:
        """The score of ``behavior`` on ``scene`` (``"all"``: pooled, or the only scene)."""
        for s in self.scores:
            if s.behavior == behavior and s.scene == scene:
                return s
        if scene == "all" and len(self.scenes) == 1:
            return self.score(behavior, next(iter(self.scenes)))
        raise KeyError(f"no score for {behavior!r} on {scene!r}")

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dictionary (``--json``)."""
        return {
            "config": self.config.model_dump(),
            "scenes": {
                name: {"source": s.source, "tracks": int(s.ids.size), "frame_dt": s.frame_dt}
                for name, s in self.scenes.items()
            },
            "scores": [
                {
                    "behavior": s.behavior,
                    "params": s.params,
                    "scene": s.scene,
                    "seconds": s.seconds,
                    "metrics": {k: v.as_dict() for k, v in s.metrics.items()},
                }
                for s in self.scores
            ],
            "recorded": {scene: {k: v.as_dict() for k, v in m.items()} for scene, m in self.recorded.items()},
            "seconds": self.seconds,
        }


# --- scenes -----------------------------------------------------------------------------------


def load_scenes(datasets: Sequence[str], data_root: str | Path | None = None) -> dict[str, SceneTracks]:
    """Load DATASET arguments (short names ``eth hotel zara01 zara02 students03``, files or folders).

    Raises:
        ConfigError: an unknown name or missing file, or two datasets with one short name.
    """
    scenes: dict[str, SceneTracks] = {}
    for text in datasets:
        name, path = resolve_scene_path(text, data_root)
        if name in scenes:
            raise ConfigError(f"{text}: two datasets are named {name!r}; rename one of the files")
        scenes[name] = load_scene(name, path)
    if not scenes:
        raise ConfigError(f"give at least one dataset (a file, a folder, or one of {', '.join(OPENTRAJ_SCENES)})")
    return scenes


def scored_tracks(scene: SceneTracks, config: RealismConfig) -> IntArray:
    """(J,) int64: the tracks of ``scene`` that are scored (long and far enough, at most ``max_tracks``)."""
    keep = np.flatnonzero(
        (scene.displacement >= config.min_displacement) & (scene.duration >= max(config.min_duration, scene.frame_dt))
    )
    if config.max_tracks is not None and keep.size > config.max_tracks:
        keep = keep[np.linspace(0, keep.size - 1, config.max_tracks).round().astype(np.int64)]
    return keep.astype(np.int64)


# --- metrics ----------------------------------------------------------------------------------


def _recorded_paths(scene: SceneTracks, tracks: IntArray) -> tuple[FloatArray, IntArray]:
    """(J, A, 2) recorded positions at the track's annotation offsets (NaN after its end), (J,) annotation counts."""
    count = (scene.last[tracks] - scene.first[tracks] + 1).astype(np.int64)
    a_max = int(count.max()) if count.size else 1
    offsets = np.arange(a_max)
    frames = np.minimum(scene.first[tracks][:, None] + offsets, scene.positions.shape[0] - 1)  # (J, A)
    path = scene.positions[frames, tracks[:, None]]
    path[offsets[None, :] >= count[:, None]] = np.nan
    return path, count


def _recorded_nearest(scene: SceneTracks, tracks: IntArray) -> FloatArray:
    """(J,) m: each track's minimum centre distance to anyone else in the recording over its span."""
    out = np.full(tracks.size, np.inf)
    for j, u in enumerate(tracks):  # per track over its own frames, once per run (not per step)
        frames = slice(int(scene.first[u]), int(scene.last[u]) + 1)
        gap = np.linalg.norm(scene.positions[frames] - scene.positions[frames, u][:, None], axis=-1)
        gap[:, u] = np.nan
        if np.isfinite(gap).any():
            out[j] = np.nanmin(gap)
    return out


def _speeds(path: FloatArray, frame_dt: float) -> FloatArray:
    """(J, A - 1) m/s: speed over each annotation interval; NaN where a sample is missing."""
    s: FloatArray = np.linalg.norm(np.diff(path, axis=1), axis=-1) / frame_dt
    return s


def _path_length(path: FloatArray) -> FloatArray:
    """(J,) m: length of each polyline (J, S, 2), NaN samples skipped at the end."""
    step = np.linalg.norm(np.diff(path, axis=1), axis=-1)
    length: FloatArray = np.nansum(step, axis=1)
    return length


@dataclass(frozen=True)
class RecordedTracks:
    """What the metrics need of the recording of a set of tracks, computed once per scene (not per strategy).

    Attributes:
        tracks: (J,) int64 track indices in the scene.
        path: (J, A, 2) m, recorded positions at the annotation offsets, NaN after a track's end.
        count: (J,) int64 annotations per track.
        speed: (J, A - 1) m/s over each annotation interval.
        nearest: (J,) m, each track's minimum centre distance to anyone else.
    """

    tracks: IntArray
    path: FloatArray
    count: IntArray
    speed: FloatArray
    nearest: FloatArray

    @classmethod
    def of(cls, scene: SceneTracks, tracks: IntArray) -> RecordedTracks:
        """The recording of ``tracks`` (J,) of ``scene``."""
        path, count = _recorded_paths(scene, tracks)
        return cls(tracks, path, count, _speeds(path, scene.frame_dt), _recorded_nearest(scene, tracks))


def per_track_metrics(
    scene: SceneTracks, sim: SimulatedTracks, config: RealismConfig, recorded: RecordedTracks | None = None
) -> tuple[dict[str, FloatArray], dict[str, FloatArray]]:
    """Per-track values of every metric (NaN where a track does not count).

    Args:
        recorded: the recording of ``sim.track`` (:meth:`RecordedTracks.of`), shared by the
            strategies of one scene; computed here when None.

    Returns:
        (per-track metrics, samples): ``samples`` holds the pooled distributions: ``speed_sim`` /
        ``speed_rec`` (J, A - 1) m/s and ``min_dist_sim`` / ``min_dist_rec`` (J,) m.
    """
    tracks = sim.track
    per_frame = round(scene.frame_dt / sim.dt)
    if recorded is None or not np.array_equal(recorded.tracks, tracks):
        recorded = RecordedTracks.of(scene, tracks)
    rec, count = recorded.path, recorded.count  # (J, A, 2), (J,)
    a_max = rec.shape[1]
    k = np.minimum(np.arange(a_max) * per_frame, sim.positions.shape[1] - 1)
    sim_at = sim.positions[:, k]  # (J, A, 2) on the annotation times
    # After its run ended a pedestrian stands where it stopped (at its goal, or where time ran out).
    ended = np.arange(a_max)[None, :] * per_frame > sim.steps[:, None]
    last_pos = sim.positions[np.arange(tracks.size), sim.steps]
    sim_at = np.where(ended[..., None], last_pos[:, None], sim_at)
    error = np.linalg.norm(sim_at - rec, axis=-1)  # (J, A), NaN after the recorded end
    index = np.arange(a_max)[None, :]
    h = round(config.horizon / scene.frame_dt)
    long_enough = count - 1 >= h
    in_horizon = (index >= 1) & (index <= h)
    whole = (index >= 1) & (index < count[:, None])
    out: dict[str, FloatArray] = {}
    with np.errstate(invalid="ignore"):
        out["ade_4.8"] = np.where(long_enough, np.nanmean(np.where(in_horizon, error, np.nan), axis=1), np.nan)
        out["fde_4.8"] = np.where(long_enough, error[:, min(h, a_max - 1)], np.nan)
        out["ade"] = np.nanmean(np.where(whole, error, np.nan), axis=1)
        out["fde"] = error[np.arange(tracks.size), count - 1]
    duration = (count - 1) * scene.frame_dt
    arrived = sim.arrived_step >= 0
    out["time_ratio"] = np.where(arrived, sim.arrived_step * sim.dt / duration, np.nan)
    out["arrival"] = arrived.astype(np.float64)
    # Speeds on the annotation grid, simulated until arrival (standing at the goal is not walking).
    walking_until = np.where(arrived, sim.arrived_step, sim.steps)
    sim_speed = _speeds(sim_at, scene.frame_dt)
    sim_speed[(index[:, 1:] * per_frame) > walking_until[:, None]] = np.nan
    rec_speed = recorded.speed
    min_sim = np.nanmin(np.where(np.isnan(sim.nearest), np.inf, sim.nearest), axis=1)
    min_rec = recorded.nearest
    out["overlap"] = (min_sim < 2.0 * config.radius).astype(np.float64)
    out["path_ratio"] = _path_length(sim.positions) / np.maximum(_path_length(rec), 1e-9)
    samples = {"speed_sim": sim_speed, "speed_rec": rec_speed, "min_dist_sim": min_sim, "min_dist_rec": min_rec}
    return out, samples


_W1_CHUNK = 8  # resamples per vectorised block: (chunk, samples) temporaries of a few MB


def _w1(sim: FloatArray, rec: FloatArray, weights: FloatArray | None = None) -> FloatArray:
    """Wasserstein-1 distances between the finite values of two (J, ...) sample arrays, tracks weighted.

    Args:
        weights: (B, J) track weights, one row per distance (bootstrap counts); None: one row of ones.

    Returns:
        (B,) float64: the area between the two weighted empirical CDFs (as
        ``scipy.stats.wasserstein_distance``), NaN where a side has no weight. Both samples are
        sorted once; every row is a cumulative sum over that one order.
    """
    j = sim.shape[0]
    sim2, rec2 = sim.reshape(j, -1), rec.reshape(j, -1)
    w_all = np.ones((1, j)) if weights is None else np.asarray(weights, np.float64).reshape(-1, j)
    t_sim, c_sim = np.nonzero(np.isfinite(sim2))
    t_rec, c_rec = np.nonzero(np.isfinite(rec2))
    values = np.concatenate([sim2[t_sim, c_sim], rec2[t_rec, c_rec]])
    track = np.concatenate([t_sim, t_rec])
    from_sim = np.arange(values.size) < t_sim.size
    order = np.argsort(values, kind="stable")
    track, from_sim = track[order], from_sim[order]
    gaps = np.diff(values[order])  # (M - 1,)
    out = np.full(w_all.shape[0], np.nan)
    if t_sim.size == 0 or t_rec.size == 0:
        return out
    for lo in range(0, w_all.shape[0], _W1_CHUNK):
        w = w_all[lo : lo + _W1_CHUNK][:, track]  # (b, M) each sample weighted by its track
        w_sim = np.where(from_sim, w, 0.0)
        w_rec = w - w_sim
        total_sim, total_rec = w_sim.sum(axis=1), w_rec.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            cdf_gap = np.cumsum(w_sim / total_sim[:, None] - w_rec / total_rec[:, None], axis=1)[:, :-1]
            dist = np.abs(cdf_gap) @ gaps
        dist[(total_sim <= 0) | (total_rec <= 0)] = np.nan
        out[lo : lo + _W1_CHUNK] = dist
    return out


def _summarise(
    values: Mapping[str, FloatArray], samples: Mapping[str, FloatArray], config: RealismConfig
) -> dict[str, MetricValue]:
    """Mean of each per-track metric and the two W1 distances, with bootstrap intervals over tracks."""
    n = len(samples["min_dist_sim"])
    rng = np.random.default_rng(config.seed)
    # One multinomial resample of the tracks per row, shared by every metric (a track counts 0, 1, 2... times).
    counts = rng.multinomial(n, np.full(n, 1.0 / n), size=config.bootstrap).astype(np.float64) if n else None
    alpha = (1.0 - config.confidence) / 2.0
    out: dict[str, MetricValue] = {}

    def interval(draws: FloatArray) -> tuple[float, float]:
        draws = draws[np.isfinite(draws)]
        if draws.size == 0:
            return math.nan, math.nan
        lo, hi = np.quantile(draws, [alpha, 1.0 - alpha])
        return float(lo), float(hi)

    for key in METRICS:
        if key in ("speed_w1", "min_dist_w1"):
            name = "speed" if key == "speed_w1" else "min_dist"
            sim, rec = samples[f"{name}_sim"], samples[f"{name}_rec"]
            value = float(_w1(sim, rec)[0]) if n else math.nan
            used = int(np.sum(np.isfinite(sim.reshape(n, -1)).any(axis=1))) if n else 0
            draws = _w1(sim, rec, counts[:200]) if counts is not None and len(counts) else np.zeros(0)
            lo, hi = interval(draws)
            out[key] = MetricValue(value, lo, hi, used)
            continue
        v = values[key]
        finite = np.isfinite(v)
        if not finite.any():
            out[key] = MetricValue(math.nan, math.nan, math.nan, 0)
            continue
        mean = float(np.mean(v[finite]))
        if counts is not None and len(counts):
            w = counts[:, finite]
            with np.errstate(invalid="ignore", divide="ignore"):
                draws = (w @ v[finite]) / w.sum(axis=1)
            lo, hi = interval(draws)
        else:
            lo = hi = math.nan
        out[key] = MetricValue(mean, lo, hi, int(finite.sum()))
    return out


def _recorded_summary(min_rec: FloatArray, config: RealismConfig) -> dict[str, MetricValue]:
    """The recording's own overlap rate and mean minimum distance, with bootstrap intervals."""
    overlap = (min_rec < 2.0 * config.radius).astype(np.float64)
    finite = np.where(np.isfinite(min_rec), min_rec, np.nan)
    values = {"overlap": overlap, "min_dist": finite}
    out: dict[str, MetricValue] = {}
    rng = np.random.default_rng(config.seed)
    for key, v in values.items():
        ok = np.isfinite(v)
        if not ok.any():
            out[key] = MetricValue(math.nan, math.nan, math.nan, 0)
            continue
        draws = np.array([np.mean(rng.choice(v[ok], ok.sum())) for _ in range(min(config.bootstrap, 200))])
        alpha = (1.0 - config.confidence) / 2.0
        lo, hi = np.quantile(draws, [alpha, 1 - alpha]) if draws.size else (math.nan, math.nan)
        out[key] = MetricValue(float(np.mean(v[ok])), float(lo), float(hi), int(ok.sum()))
    return out


# --- runs -------------------------------------------------------------------------------------


def _plan(scene: SceneTracks, strategies: Mapping[str, Mapping[str, Any]], config: RealismConfig) -> SceneRun:
    """The batches that simulate ``strategies`` on the scored tracks of ``scene``."""
    tracks = scored_tracks(scene, config)
    if tracks.size == 0:
        raise ConfigError(
            f"{scene.name}: no track moves at least {config.min_displacement} m in at least {config.min_duration} s"
        )
    common: dict[str, Any] = {
        "dt": config.dt,
        "radius": config.radius,
        "preferred_speed": config.preferred_speed,
        "time_limit_factor": config.time_limit_factor,
        "time_limit_slack": config.time_limit_slack,
        "goal_tolerance": config.goal_tolerance,
        "seed": config.seed,
    }
    if config.mode == "all":
        return plan_all(scene, strategies, tracks, **common)
    return plan_focal(
        scene, strategies, tracks, neighbor_range=config.neighbor_range, batch_size=config.batch_size, **common
    )


def _score_run(
    scene: SceneTracks,
    given: Mapping[str, dict[str, Any]],
    simulated: Mapping[str, SimulatedTracks],
    config: RealismConfig,
    seconds: float,
) -> dict[str, tuple[BehaviorScore, dict[str, FloatArray]]]:
    """Score each strategy's simulated tracks of ``scene``; ``seconds`` (the simulation's) is shared among them."""
    t0 = time.perf_counter()
    recorded = RecordedTracks.of(scene, scored_tracks(scene, config))
    out: dict[str, tuple[BehaviorScore, dict[str, FloatArray]]] = {}
    for name, sim in simulated.items():
        values, samples = per_track_metrics(scene, sim, config, recorded)
        metrics = _summarise(values, samples, config)
        score = BehaviorScore(name, given[name], scene.name, metrics, 0.0)
        score.tracks, score.simulated, score.per_track = sim.track, sim, values
        out[name] = (score, {**values, **samples})
    share = (seconds + time.perf_counter() - t0) / max(len(out), 1)
    for score, _ in out.values():
        score.seconds = share
    return out


def score_behaviors(
    scene: SceneTracks, strategies: Mapping[str, Mapping[str, Any] | None], config: RealismConfig
) -> dict[str, tuple[BehaviorScore, dict[str, FloatArray]]]:
    """Simulate several strategies together on one scene in this process; score each (name -> score, samples).

    The strategies share the worlds (:mod:`pedsimkit.eval._realism_sim`) and the recording's side
    of the metrics; each result equals the strategy's run alone. A score's ``seconds`` is its
    share of the joint run (its wall time over the number of strategies).
    """
    t0 = time.perf_counter()
    given = {name: dict(params or {}) for name, params in strategies.items()}
    simulated = run_serially(_plan(scene, given, config), scene)
    return _score_run(scene, given, simulated, config, time.perf_counter() - t0)


def score_behavior(
    scene: SceneTracks, behavior: str, config: RealismConfig, params: Mapping[str, Any] | None = None
) -> tuple[BehaviorScore, dict[str, FloatArray]]:
    """Simulate and score one strategy on one scene; returns the score and its pooled samples."""
    return score_behaviors(scene, {behavior: params}, config)[behavior]


def _pool(parts: Sequence[dict[str, FloatArray]]) -> dict[str, FloatArray]:
    """Concatenate per-track arrays of several scenes (2-D samples padded with NaN to one width)."""
    out: dict[str, FloatArray] = {}
    for key in parts[0]:
        arrays = [p[key] for p in parts]
        if arrays[0].ndim == 2:
            width = max(a.shape[1] for a in arrays)
            arrays = [np.pad(a, ((0, 0), (0, width - a.shape[1])), constant_values=np.nan) for a in arrays]
        out[key] = np.concatenate(arrays, axis=0)
    return out


def realism(
    scenes: Mapping[str, SceneTracks],
    behaviors: Sequence[str],
    config: RealismConfig | None = None,
    params: Mapping[str, Mapping[str, Any]] | None = None,
    *,
    references: bool = True,
    progress: Any = None,
    jobs: int = 1,
) -> RealismResult:
    """Score every strategy on every scene, then pooled over the scenes.

    Args:
        scenes: from :func:`load_scenes`.
        behaviors: strategy names (registered plug-ins, presets such as ``sfm@eth-ucy``).
        params: per strategy name, parameters on top of its defaults.
        references: add the :data:`REFERENCES` strategies that are not in ``behaviors``.
        progress: called as ``progress(scene, behavior, seconds)`` for each strategy once a scene's
            joint simulation is scored (``seconds``: its share of that run's wall time, summed over
            its batches).
        jobs: processes to run the batches in (:mod:`pedsimkit.eval._realism_jobs`; 0: one per
            available core). The result is the same bit for bit for any value; with more than one,
            the plug-ins come from the installed entry points (a plug-in registered only in this
            process is unknown to the workers).

    Raises:
        ConfigError: a scene has no scored track, ``jobs`` is negative, or a worker process died.
    """
    config = config or RealismConfig()
    params = params or {}
    names = list(dict.fromkeys(list(behaviors) + (list(REFERENCES) if references else [])))
    processes = resolve_jobs(jobs)
    t0 = time.perf_counter()
    given = {name: dict(params.get(name) or {}) for name in names}
    runs = {key: (scene, _plan(scene, given, config)) for key, scene in scenes.items()}  # every check before any run
    joint: dict[str, dict[str, tuple[BehaviorScore, dict[str, FloatArray]]]] = {}

    def score_scene(key: str, seconds: float) -> None:
        scene, run = runs[key]
        joint[key] = _score_run(scene, given, run.result(), config, seconds)
        if progress is not None:
            for name in names:
                progress(scene.name, name, joint[key][name][0].seconds)

    run_batches(runs, processes, score_scene)
    scores: list[BehaviorScore] = []
    pooled: dict[str, list[dict[str, FloatArray]]] = {name: [] for name in names}
    recorded: dict[str, dict[str, MetricValue]] = {}
    recorded_parts: list[FloatArray] = []
    for key, scene in scenes.items():  # in the order given, however the runs were spread over processes
        for name in names:
            score, samples = joint[key][name]
            scores.append(score)
            pooled[name].append(samples)
        min_rec = pooled[names[0]][-1]["min_dist_rec"]
        recorded[scene.name] = _recorded_summary(min_rec, config)
        recorded_parts.append(min_rec)
    if len(scenes) > 1:
        for name in names:
            merged = _pool(pooled[name])
            metric_values = {k: merged[k] for k in METRICS if k in merged}
            metrics = _summarise(metric_values, merged, config)
            seconds = sum(s.seconds for s in scores if s.behavior == name)
            scores.append(BehaviorScore(name, dict(params.get(name, {})), "all", metrics, seconds))
        recorded["all"] = _recorded_summary(np.concatenate(recorded_parts), config)
    return RealismResult(config, dict(scenes), scores, recorded, time.perf_counter() - t0)


# --- tables -----------------------------------------------------------------------------------


def _cell(m: MetricValue, digits: int = 2) -> str:
    if not math.isfinite(m.value):
        return "-"
    if math.isfinite(m.low):
        return f"{m.value:.{digits}f} [{m.low:.{digits}f}, {m.high:.{digits}f}]"
    return f"{m.value:.{digits}f}"


def _rows(result: RealismResult, scene: str | None) -> tuple[list[str], list[list[str]]]:
    header = ["scene", "behavior", "n", *(f"{t} [{u}]" if u else t for t, u in METRICS.values())]
    rows: list[list[str]] = []
    for s in result.scores:
        if scene is not None and s.scene != scene:
            continue
        n = max(v.count for k, v in s.metrics.items() if k in ("ade", "arrival"))
        rows.append([s.scene, s.behavior, str(n), *(_cell(s.metrics[k]) for k in METRICS)])
    return header, rows


def markdown_table(result: RealismResult, scene: str | None = None) -> str:
    """The scores as a Markdown table (one row per scene and strategy), and the recording's own rates."""
    header, rows = _rows(result, scene)
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines.append("")
    lines.append(_recorded_line(result, scene))
    return "\n".join(lines) + "\n"


def _recorded_line(result: RealismResult, scene: str | None) -> str:
    parts = []
    for name, m in result.recorded.items():
        if scene is not None and name != scene:
            continue
        parts.append(f"{name}: overlap {_cell(m['overlap'])}, mean min-dist {_cell(m['min_dist'])} m")
    return "recorded: " + "; ".join(parts)


def terminal_table(result: RealismResult, scene: str | None = None) -> str:
    """The scores as an aligned plain-text table."""
    header, rows = _rows(result, scene)
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    fmt = "  ".join("{:<" + str(w) + "}" for w in widths)
    lines = [fmt.format(*header), fmt.format(*("-" * w for w in widths))]
    lines += [fmt.format(*r) for r in rows]
    lines.append(_recorded_line(result, scene))
    return "\n".join(lines) + "\n"


def to_json_text(result: RealismResult) -> str:
    """``--json`` text: NaN and inf become null."""

    def clean(obj: Any) -> Any:
        if isinstance(obj, float):
            return obj if math.isfinite(obj) else None
        if isinstance(obj, dict):
            return {k: clean(v) for k, v in obj.items()}
        if isinstance(obj, list | tuple):
            return [clean(v) for v in obj]
        return obj

    return json.dumps(clean(result.to_json()), indent=2) + "\n"


# --- pictures ---------------------------------------------------------------------------------


def example_tracks(result: RealismResult, count: int) -> list[tuple[str, int]]:
    """``(scene, row)`` of ``count`` tracks to draw: the longest recorded paths of the first scene, spread out."""
    first = next(s for s in result.scores if s.scene != "all")
    scene = result.scenes[first.scene]
    assert first.tracks is not None
    length = scene.duration[first.tracks]
    order = np.argsort(-length, kind="stable")
    pick = order[np.linspace(0, max(order.size // 3, 1) - 1, min(count, order.size)).round().astype(int)]
    return [(first.scene, int(r)) for r in pick]


def plot_tracks(result: RealismResult, path: str | Path, count: int = 6) -> Path:
    """PNG of recorded (black) against simulated paths (one colour per strategy) for ``count`` tracks."""
    # matplotlib loads only when a picture is asked for
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after use("Agg"): no display is opened

    picks = example_tracks(result, count)
    cols = min(3, len(picks))
    rows = -(-len(picks) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 4.0 * rows), squeeze=False)
    names = list(dict.fromkeys(s.behavior for s in result.scores))
    colours = plt.get_cmap("tab10")
    for ax, (scene_name, row) in zip(axes.flat, picks, strict=False):
        scene = result.scenes[scene_name]
        for i, name in enumerate(names):
            s = result.score(name, scene_name)
            assert s.simulated is not None and s.tracks is not None
            sim = s.simulated.positions[row, : s.simulated.steps[row] + 1]
            ax.plot(sim[:, 0], sim[:, 1], color=colours(i % 10), lw=1.4, label=name)
        s0 = result.score(names[0], scene_name)
        assert s0.tracks is not None
        u = int(s0.tracks[row])
        rec = scene.positions[scene.first[u] : scene.last[u] + 1, u]
        ax.plot(rec[:, 0], rec[:, 1], "k.-", lw=2.0, ms=3, label="recorded")
        ax.plot(*rec[0], "go", ms=6)
        ax.plot(*rec[-1], "rx", ms=8)
        ax.set_title(f"{scene_name} track {scene.ids[u]} ({scene.duration[u]:.1f} s)", fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(picks) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=7, loc="best")
    fig.tight_layout()

    def write(tmp: Path) -> None:
        fig.savefig(tmp, dpi=110, format="png")

    try:
        return atomic_write(path, write)
    finally:
        plt.close(fig)


def record_rrd(result: RealismResult, path: str | Path, count: int = 20) -> Path:
    """A rerun recording of recorded and simulated paths (``count`` tracks per scene), one entity per strategy."""
    # rerun loads only when a recording is asked for
    import rerun as rr

    def write(tmp: Path) -> None:
        stream = rr.RecordingStream("pedsimkit-realism")
        stream.save(tmp)
        stream.set_log_time_enabled(False)
        stream.set_log_tick_enabled(False)
        names = list(dict.fromkeys(s.behavior for s in result.scores if s.scene != "all"))
        palette = [(230, 25, 75), (60, 180, 75), (0, 130, 200), (245, 130, 48), (145, 30, 180), (70, 240, 240)]
        for scene_name, scene in result.scenes.items():
            first = result.score(names[0], scene_name)
            assert first.tracks is not None
            rows = np.arange(min(count, first.tracks.size))
            recorded = [scene.positions[scene.first[u] : scene.last[u] + 1, u] for u in first.tracks[rows].astype(int)]
            stream.log(
                f"{scene_name}/recorded",
                rr.LineStrips2D(
                    recorded, colors=[(20, 20, 20)], labels=[str(scene.ids[u]) for u in first.tracks[rows]]
                ),
                static=True,
            )
            for i, name in enumerate(names):
                s = result.score(name, scene_name)
                assert s.simulated is not None
                strips = [s.simulated.positions[r, : s.simulated.steps[r] + 1] for r in rows]
                stream.log(
                    f"{scene_name}/{name}", rr.LineStrips2D(strips, colors=[palette[i % len(palette)]]), static=True
                )
        stream.flush()
        stream.disconnect()

    return atomic_write(path, write)
