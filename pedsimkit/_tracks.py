"""Recorded tracks indexed by id instead of by slot (shared by the replay strategy and validation)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["positions_by_track_id"]


def positions_by_track_id(
    ids: NDArray[np.int64], present: NDArray[np.bool_], positions: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Re-index per-slot track positions by track id.

    Args:
        ids: (F, P) track id in each frame's slots.
        present: (F, P) bool, the slots to use.
        positions: (F, P, 2) m.

    Returns:
        (unique ids (U,) sorted, positions (F, U, 2) m, NaN where an id is absent from a frame).
    """
    unique = np.unique(ids[present])
    dense = np.full((ids.shape[0], unique.size, 2), np.nan)
    rows, slots = np.nonzero(present)
    dense[rows, np.searchsorted(unique, ids[rows, slots])] = positions[rows, slots]
    return unique, dense
