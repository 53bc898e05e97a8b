"""The paper's reward, term by term.

    r = r_goal + r_safe + r_step + r_shaping
    r_goal    = r_arr                      if the target is reached, else 0
    r_safe    = r_col                      on a collision,
              = -eps1 * (1 - d_min)        if d_min < safety_distance (1 m),
              = 0                          otherwise
    r_step    = a constant (negative)
    r_shaping = eps2 * (|p_{t-1} - p_g| - |p_t - p_g|)

with r_arr = 500, r_col = -500, eps1 = 50, eps2 = 200, r_step = -5 (paper, Sec. IV-A).
d_min is the distance from the robot to its nearest pedestrian; the paper does not say whether
centre or surface: pedsimkit uses the surface (clearance) distance by default (docs/environment.md).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

__all__ = ["RewardConfig", "compute_reward"]


class RewardConfig(BaseModel):
    """Reward constants; defaults are the paper's."""

    model_config = ConfigDict(extra="forbid")

    arrival: float = Field(500.0, description="r_arr, reward on reaching the target")
    collision: float = Field(-500.0, description="r_col, reward on a collision")
    eps1: float = Field(50.0, description="proximity penalty factor")
    safety_distance: float = Field(1.0, gt=0, description="proximity penalty applies below this d_min, m")
    eps2: float = Field(200.0, description="progress (shaping) factor, per m")
    step: float = Field(-5.0, description="r_step, constant per step")
    distance: Literal["surface", "center"] = Field("surface", description="how d_min is measured")
    robots_in_d_min: bool = Field(
        False,
        description="d_min also counts the other robots of the scene (the paper's counts pedestrians only; "
        "a departure)",
    )


def compute_reward(
    config: RewardConfig,
    previous_goal_distance: NDArray[np.float64],
    goal_distance: NDArray[np.float64],
    arrived: NDArray[np.bool_],
    collided: NDArray[np.bool_],
    nearest_pedestrian: NDArray[np.float64],
) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """Reward of every agent for one step.

    Args:
        previous_goal_distance: (A,) m, |p_{t-1} - p_g|.
        goal_distance: (A,) m, |p_t - p_g|.
        arrived: (A,) bool, target reached this step (and no collision).
        collided: (A,) bool, any collision this step.
        nearest_pedestrian: (A,) m, d_min (inf when there is no pedestrian).

    Returns:
        (reward (A,), {"goal", "safe", "step", "shaping"} each (A,)).
    """
    goal = np.where(arrived & ~collided, config.arrival, 0.0)
    close = nearest_pedestrian < config.safety_distance
    proximity = np.where(
        close, -config.eps1 * (config.safety_distance - np.minimum(nearest_pedestrian, config.safety_distance)), 0.0
    )
    safe = np.where(collided, config.collision, proximity)
    step = np.full(goal.shape, config.step)
    shaping = config.eps2 * (previous_goal_distance - goal_distance)
    terms = {"goal": goal, "safe": safe, "step": step, "shaping": shaping}
    return goal + safe + step + shaping, terms
