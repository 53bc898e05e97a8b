"""Per-episode records and the metrics computed from them (docs/evaluation.md).

Paper metrics (Sec. V-B):

- success rate: episodes that end with the robot at its target without collision;
- extra time: for successful episodes, time to reach the target minus the time to drive the
  straight line from start to target at maximum speed (s);
- average angular-velocity change: mean |w_t - w_{t-1}| over the steps of an episode (rad/s),
  averaged over successful episodes (as the paper reports it next to extra time).

Beyond the paper: collision rate by type, time-out rate, path length, minimum distance to a
pedestrian, personal-space intrusions (fraction of steps closer than 0.45 m, intimate, and 1.2 m,
personal — HuNavSim's zones, measured from the robot's edge to the pedestrian's edge), each also
broken down by the strategy of the pedestrian *involved*: the one hit, or else the nearest one
over the episode.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "INTIMATE_DISTANCE",
    "PERSONAL_DISTANCE",
    "EpisodeRecord",
    "MetricSummary",
    "episode_outcome",
    "mean_interval",
    "success_difference_interval",
    "summarize",
    "wilson_interval",
]

INTIMATE_DISTANCE = 0.45
"""m: HuNavSim's intimate zone."""
PERSONAL_DISTANCE = 1.2
"""m: HuNavSim's personal zone."""


@dataclass
class EpisodeRecord:
    """One robot episode.

    Attributes:
        scenario: evaluation scenario name.
        seed: the scene seed index.
        robot: robot slot in the scene.
        outcome: ``"success"``, ``"collision_pedestrian"``, ``"collision_robot"``, ``"collision_obstacle"``
            or ``"timeout"``.
        steps: steps taken.
        time: s.
        straight_line_time: |goal - start| / max speed, s.
        path_length: m.
        angular_velocity_change: mean |w_t - w_{t-1}|, rad/s (NaN for holonomic robots).
        min_pedestrian_distance: m, surface distance (inf without pedestrians).
        intimate_fraction / personal_fraction: fraction of steps closer than 0.45 m / 1.2 m.
        involved_strategy: strategy of the pedestrian hit, or of the nearest one; "" without pedestrians.
        episode_return: summed reward.
    """

    scenario: str
    seed: int
    robot: int
    outcome: str
    steps: int
    time: float
    straight_line_time: float
    path_length: float
    angular_velocity_change: float
    min_pedestrian_distance: float
    intimate_fraction: float
    personal_fraction: float
    involved_strategy: str
    episode_return: float
    policy: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.outcome == "success"

    @property
    def collision(self) -> bool:
        return self.outcome.startswith("collision")

    @property
    def extra_time(self) -> float:
        """time - straight_line_time for a success, NaN otherwise (s)."""
        return self.time - self.straight_line_time if self.success else math.nan

    def to_json(self) -> dict[str, Any]:
        """A JSON-able dict (inf/NaN as null)."""
        data = asdict(self)
        data["extra_time"] = self.extra_time
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in data.items()}


def episode_outcome(info: Any, agent: int) -> str:
    """The outcome of agent ``agent``'s finished episode from a step's ``StepInfo``.

    A pedestrian collision wins over a robot or obstacle one in the same step; any collision wins
    over an arrival.
    """
    if info.collision_pedestrian[agent]:
        return "collision_pedestrian"
    if info.collision_robot[agent]:
        return "collision_robot"
    if info.collision_obstacle[agent]:
        return "collision_obstacle"
    if info.arrived[agent]:
        return "success"
    return "timeout"


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion (good at 0 and 1, unlike the normal one)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def success_difference_interval(
    successes_a: int, n_a: int, successes_b: int, n_b: int, z: float = 1.96
) -> tuple[float, float, float]:
    """(p_a - p_b, low, high): Newcombe's hybrid score interval (95 %) for the difference of two
    independent proportions, built from the two Wilson intervals.

    Unlike the normal (Wald) interval it stays inside [-1, 1] and keeps its coverage near 0 and 1,
    where a good policy's success rate lies. NaNs when either sample is empty.
    """
    if n_a == 0 or n_b == 0:
        return (math.nan, math.nan, math.nan)
    p_a, p_b = successes_a / n_a, successes_b / n_b
    low_a, high_a = wilson_interval(successes_a, n_a, z)
    low_b, high_b = wilson_interval(successes_b, n_b, z)
    diff = p_a - p_b
    low = diff - math.sqrt((p_a - low_a) ** 2 + (high_b - p_b) ** 2)
    high = diff + math.sqrt((high_a - p_a) ** 2 + (p_b - low_b) ** 2)
    return (diff, low, high)


def mean_interval(values: Sequence[float], z: float = 1.96) -> tuple[float, float, float]:
    """(mean, low, high) with a normal-approximation 95 % interval; NaNs are dropped."""
    arr = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if arr.size == 0:
        return (math.nan, math.nan, math.nan)
    mean = float(arr.mean())
    if arr.size == 1:
        return (mean, mean, mean)
    half = z * float(arr.std(ddof=1)) / math.sqrt(arr.size)
    return (mean, mean - half, mean + half)


@dataclass
class MetricSummary:
    """Metrics of a set of episodes: each value a (mean, low, high) triple (95 % intervals)."""

    episodes: int
    values: dict[str, tuple[float, float, float]]
    by_strategy: dict[str, MetricSummary] = field(default_factory=dict)

    def mean(self, name: str) -> float:
        return self.values[name][0]

    def to_json(self) -> dict[str, Any]:
        """``{"episodes", name: mean, name + "_ci": [low, high], ..., "by_strategy": {...}}``."""
        out: dict[str, Any] = {"episodes": self.episodes}
        for name, (mean, low, high) in self.values.items():
            out[name] = _finite_or_none(mean)
            out[f"{name}_ci95"] = [_finite_or_none(low), _finite_or_none(high)]
        if self.by_strategy:
            out["by_strategy"] = {k: v.to_json() for k, v in self.by_strategy.items()}
        return out


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


RATES: dict[str, Callable[[EpisodeRecord], bool]] = {
    "success_rate": lambda e: e.success,
    "collision_rate": lambda e: e.collision,
    "collision_pedestrian_rate": lambda e: e.outcome == "collision_pedestrian",
    "collision_robot_rate": lambda e: e.outcome == "collision_robot",
    "collision_obstacle_rate": lambda e: e.outcome == "collision_obstacle",
    "timeout_rate": lambda e: e.outcome == "timeout",
}


def summarize(episodes: Iterable[EpisodeRecord], by_strategy: bool = True) -> MetricSummary:
    """Means with 95 % intervals of every metric; ``by_strategy`` adds the per-strategy breakdown."""
    eps = list(episodes)
    n = len(eps)
    values: dict[str, tuple[float, float, float]] = {}
    for name, test in RATES.items():
        k = sum(1 for e in eps if test(e))
        low, high = wilson_interval(k, n)
        values[name] = (k / n if n else math.nan, low, high)
    successes = [e for e in eps if e.success]
    values["extra_time"] = mean_interval([e.extra_time for e in successes])
    values["angular_velocity_change"] = mean_interval([e.angular_velocity_change for e in successes])
    values["time"] = mean_interval([e.time for e in successes])
    values["path_length"] = mean_interval([e.path_length for e in successes])
    values["min_pedestrian_distance"] = mean_interval([e.min_pedestrian_distance for e in eps])
    values["intimate_intrusion"] = mean_interval([e.intimate_fraction for e in eps])
    values["personal_intrusion"] = mean_interval([e.personal_fraction for e in eps])
    values["episode_return"] = mean_interval([e.episode_return for e in eps])
    summary = MetricSummary(n, values)
    if by_strategy:
        strategies = sorted({e.involved_strategy for e in eps if e.involved_strategy})
        for name in strategies:
            summary.by_strategy[name] = summarize([e for e in eps if e.involved_strategy == name], by_strategy=False)
    return summary
