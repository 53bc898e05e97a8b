"""Running per-robot sums behind an :class:`~pedsimkit.eval.metrics.EpisodeRecord`.

Simulated evaluation (:func:`pedsimkit.eval.evaluate`) and reactive replay among recorded people
keep exactly the same quantities; each caller adds only how it labels the pedestrian involved.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

from pedsimkit.eval.metrics import INTIMATE_DISTANCE, PERSONAL_DISTANCE

__all__ = ["EpisodeSums", "EpisodeTracker"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class EpisodeSums(TypedDict):
    """The :class:`~pedsimkit.eval.metrics.EpisodeRecord` fields an :class:`EpisodeTracker` gives (units there)."""

    straight_line_time: float
    path_length: float
    angular_velocity_change: float
    min_pedestrian_distance: float
    intimate_fraction: float
    personal_fraction: float


@dataclass
class EpisodeTracker:
    """Sums over the running episode of each robot agent; every array is (A,).

    Attributes:
        straight: s, straight-line time to the goal (start distance minus the goal tolerance,
            at max speed), set when an episode starts.
        path: m driven. dw_sum, dw_count: sum and count of |w_t - w_{t-1}| (rad/s) from each
            episode's second step. prev_w: rad/s, the last angular speed.
        min_dist: m, the smallest surface distance to a pedestrian so far.
        intimate, personal: steps closer than the intimate / personal distance.
    """

    straight: FloatArray
    path: FloatArray = field(init=False)
    dw_sum: FloatArray = field(init=False)
    dw_count: FloatArray = field(init=False)
    prev_w: FloatArray = field(init=False)
    min_dist: FloatArray = field(init=False)
    intimate: FloatArray = field(init=False)
    personal: FloatArray = field(init=False)

    def __post_init__(self) -> None:
        n = self.straight.size
        for name in ("path", "dw_sum", "dw_count", "prev_w", "intimate", "personal"):
            setattr(self, name, np.zeros(n))
        self.min_dist = np.full(n, np.inf)

    def restart(self, agents: BoolArray, straight: FloatArray) -> None:
        """Zero the sums of ``agents`` (A,) bool; their straight-line times become ``straight[agents]`` s."""
        for values in (self.path, self.dw_sum, self.dw_count, self.prev_w, self.intimate, self.personal):
            values[agents] = 0.0
        self.min_dist[agents] = np.inf
        self.straight[agents] = straight[agents]

    def add_step(
        self,
        active: BoolArray,
        moved: FloatArray,
        angular: FloatArray,
        episode_length: NDArray[np.int64],
        nearest: FloatArray,
    ) -> BoolArray:
        """Fold one step in and return (A,) bool: the agents whose nearest pedestrian is a new minimum.

        Args:
            active: (A,) robots that were in their episode this step.
            moved: (A, 2) m, displacement over the step.
            angular: (A,) rad/s, angular speed after the step.
            episode_length: (A,) steps of the episode including this one.
            nearest: (A,) m, surface distance to the nearest pedestrian (inf without one).
        """
        self.path += np.where(active, np.linalg.norm(moved, axis=-1), 0.0)
        counted = active & (episode_length >= 2)
        self.dw_sum += np.where(counted, np.abs(angular - self.prev_w), 0.0)
        self.dw_count += counted
        self.prev_w = np.where(active, angular, self.prev_w)
        closer: BoolArray = active & (nearest < self.min_dist)
        self.min_dist = np.where(closer, nearest, self.min_dist)
        self.intimate += active & (nearest < INTIMATE_DISTANCE)
        self.personal += active & (nearest < PERSONAL_DISTANCE)
        return closer

    def record_fields(self, agent: int, length: int, holonomic: bool) -> EpisodeSums:
        """The :class:`EpisodeRecord` fields these sums give for ``agent``'s episode of ``length`` steps.

        A holonomic robot has no angular-velocity change (NaN), as the paper's ORCA baseline.
        """
        if holonomic:
            change = math.nan
        else:
            change = float(self.dw_sum[agent] / self.dw_count[agent]) if self.dw_count[agent] else 0.0
        return {
            "straight_line_time": float(self.straight[agent]),
            "path_length": float(self.path[agent]),
            "angular_velocity_change": change,
            "min_pedestrian_distance": float(self.min_dist[agent]),
            "intimate_fraction": float(self.intimate[agent] / max(length, 1)),
            "personal_fraction": float(self.personal[agent] / max(length, 1)),
        }
