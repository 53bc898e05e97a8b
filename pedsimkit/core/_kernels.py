"""numba kernels of the world step (pair checks that numpy would do with N x N temporaries)."""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = ["count_overlapping_pairs"]


@numba.njit(cache=True)  # type: ignore[untyped-decorator,unused-ignore]  # numba ships no type information
def count_overlapping_pairs(
    position: NDArray[np.float64], radius: NDArray[np.float64], valid: NDArray[np.bool_]
) -> NDArray[np.int64]:
    """Overlapping pedestrian pairs per environment.

    Args:
        position: (E, N, 2) m; radius: (E, N) m; valid: (E, N).

    Returns:
        (E,) int64: pairs (i < j) whose discs overlap.
    """
    num_envs, count = valid.shape
    out = np.zeros(num_envs, np.int64)
    for e in range(num_envs):
        for i in range(count):
            if not valid[e, i]:
                continue
            xi, yi, ri = position[e, i, 0], position[e, i, 1], radius[e, i]
            for j in range(i + 1, count):
                if not valid[e, j]:
                    continue
                reach = ri + radius[e, j]
                dx = position[e, j, 0] - xi
                if dx >= reach or dx <= -reach:
                    continue
                dy = position[e, j, 1] - yi
                if dx * dx + dy * dy < reach * reach:
                    out[e] += 1
    return out
