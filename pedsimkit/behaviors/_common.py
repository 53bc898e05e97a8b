"""Helpers shared by the built-in behaviours (not part of the plug-in API)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.state import WorldState

__all__ = ["preferred_velocity"]


def preferred_velocity(world: WorldState, slow_down: bool = True) -> NDArray[np.float64]:
    """Velocity toward the goal at max speed, slowed so as not to overshoot in one step (RVO2 examples).

    Returns:
        (E, N, 2) float64, m/s, world frame; zero for padding slots and pedestrians at their goal.
    """
    p = world.pedestrians
    to_goal = p.goal - p.position
    dist = np.linalg.norm(to_goal, axis=-1)
    speed = p.max_speed
    if slow_down:
        speed = np.minimum(speed, dist / world.dt)
    velocity = to_goal * (speed / np.maximum(dist, 1e-12))[..., None]
    velocity[~p.valid] = 0.0
    return velocity
