"""numba kernels of the world step (checks that numpy would do with large temporaries)."""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["nearest_pedestrians"]


@numba.njit(cache=True)  # type: ignore[untyped-decorator,unused-ignore]  # numba ships no type information
def nearest_pedestrians(
    robot_position: NDArray[np.float64],
    robot_radius: NDArray[np.float64],
    present: NDArray[np.bool_],
    position: NDArray[np.float64],
    radius: NDArray[np.float64],
    valid: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Nearest valid pedestrian of each present robot, by surface-to-surface distance.

    Args:
        robot_position: (E, R, 2) m; robot_radius: (E, R) m; present: (E, R).
        position: (E, N, 2) m; radius: (E, N) m; valid: (E, N).

    Returns:
        distance (E, R) float64 m (inf when none: no pedestrian, or the robot is absent) and
        index (E, R) int64 (-1 when none); the lowest slot wins a tie. O(R N): robots are few,
        and the nearest pedestrian has no distance bound that a local search could use.
    """
    num_envs, num_robots = present.shape
    best = np.full((num_envs, num_robots), np.inf)
    which = np.full((num_envs, num_robots), -1, np.int64)
    for e in range(num_envs):
        for k in range(num_robots):
            if not present[e, k]:
                continue
            rx, ry, rr = robot_position[e, k, 0], robot_position[e, k, 1], robot_radius[e, k]
            for i in range(valid.shape[1]):
                if not valid[e, i]:
                    continue
                dx, dy = rx - position[e, i, 0], ry - position[e, i, 1]
                gap = math.sqrt(dx * dx + dy * dy) - rr - radius[e, i]
                if gap < best[e, k]:
                    best[e, k] = gap
                    which[e, k] = i
    return best, which
