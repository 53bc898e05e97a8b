"""The robot's action spaces: the paper's 28 discrete (v, w) pairs and the continuous box."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pedsimkit.errors import ConfigError

__all__ = [
    "ANGULAR_SPEEDS",
    "DISCRETE_ACTIONS",
    "LINEAR_SPEEDS",
    "continuous_to_commands",
    "discrete_to_commands",
    "nearest_discrete_action",
]

LINEAR_SPEEDS = np.array([0.0, 0.2, 0.4, 0.6])
"""Paper: v in {0, 0.2, 0.4, 0.6} m/s."""
ANGULAR_SPEEDS = np.array([-0.9, -0.6, -0.3, 0.0, 0.3, 0.6, 0.9])
"""Paper: w in {-0.9, -0.6, -0.3, 0, 0.3, 0.6, 0.9} rad/s (the paper's text prints the first as 0.9)."""

DISCRETE_ACTIONS = np.stack(np.meshgrid(LINEAR_SPEEDS, ANGULAR_SPEEDS, indexing="ij"), axis=-1).reshape(-1, 2)
"""(28, 2) table of (v m/s, w rad/s); index = 7 * i_v + i_w."""


def discrete_to_commands(indices: NDArray[np.generic]) -> NDArray[np.float64]:
    """Map action indices (A,) (int, or float carrying an int as rsl-rl does) to (A, 2) (v, w).

    Raises:
        ConfigError: an index that is NaN, not integral or outside [0, 27].
    """
    raw = np.asarray(indices, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(raw)):
        raise ConfigError("discrete action is NaN or inf; expected an index in [0, 27]")
    index = np.rint(raw)
    if np.any(np.abs(index - raw) > 1e-6) or np.any(index < 0) or np.any(index >= len(DISCRETE_ACTIONS)):
        bad = raw[(np.abs(index - raw) > 1e-6) | (index < 0) | (index >= len(DISCRETE_ACTIONS))][0]
        raise ConfigError(f"discrete action {bad!r} out of range; expected an integer index in [0, 27]")
    commands: NDArray[np.float64] = DISCRETE_ACTIONS[index.astype(np.int64)]
    return commands


def continuous_to_commands(
    actions: NDArray[np.generic], max_linear: float = 0.6, max_angular: float = 0.9
) -> NDArray[np.float64]:
    """Clip continuous (A, 2) actions to v in [0, max_linear], w in [-max_angular, max_angular].

    The robot never moves backwards (the paper: no rear sensors).

    Raises:
        ConfigError: NaN/inf or a wrong shape.
    """
    arr = np.asarray(actions, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ConfigError(f"continuous actions must have shape (A, 2) = (v, w), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError("continuous action contains NaN or inf")
    out = np.empty_like(arr)
    out[:, 0] = np.clip(arr[:, 0], 0.0, max_linear)
    out[:, 1] = np.clip(arr[:, 1], -max_angular, max_angular)
    return out


def nearest_discrete_action(commands: NDArray[np.floating]) -> NDArray[np.int64]:
    """(A, 2) (v m/s, w rad/s) -> (A,) index of the nearest of the 28 discrete actions.

    The table is the product of :data:`LINEAR_SPEEDS` and :data:`ANGULAR_SPEEDS`, so the nearest
    pair is the nearest v with the nearest w, whatever the relative weight of the two axes.
    """
    arr = np.asarray(commands, dtype=np.float64)
    iv = np.argmin(np.abs(arr[:, 0:1] - LINEAR_SPEEDS[None]), axis=1)
    iw = np.argmin(np.abs(arr[:, 1:2] - ANGULAR_SPEEDS[None]), axis=1)
    index: NDArray[np.int64] = (iv * len(ANGULAR_SPEEDS) + iw).astype(np.int64)
    return index
