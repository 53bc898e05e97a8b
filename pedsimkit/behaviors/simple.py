"""Three reference strategies: ``constant-velocity``, ``keep-velocity`` and ``static``.

``constant-velocity`` is CrowdNav's "non-cooperative" human: it walks straight at its goal at its
max speed and ignores everyone (robots, pedestrians and obstacles). ``keep-velocity`` is the
constant-velocity predictor of trajectory prediction (Schöller et al., "What the constant velocity
model can teach us about pedestrian motion prediction", RA-L 2020): it keeps the velocity it has
(the one it starts with), ignoring its goal and everyone. ``static`` stands still.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from pedsimkit.core.behavior import Behavior, StepContext
from pedsimkit.core.geometry import preferred_velocity
from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.state import WorldState

__all__ = ["ConstantVelocity", "KeepVelocity", "Static"]


class ConstantVelocity(Behavior):
    """Walks straight at its goal at max speed, ignoring everyone."""

    name = "constant-velocity"
    description = "walks straight at its goal at max speed and ignores robots, pedestrians and obstacles"

    def compute_velocities(
        self, world: WorldState, controlled: NDArray[np.bool_], ctx: StepContext
    ) -> NDArray[np.float64]:
        return preferred_velocity(world)


class KeepVelocity(Behavior):
    """Keeps its current velocity for ever (capped at max speed by the world)."""

    name = "keep-velocity"
    description = "keeps the velocity it starts with, ignoring its goal, robots, pedestrians and obstacles"

    def compute_velocities(
        self, world: WorldState, controlled: NDArray[np.bool_], ctx: StepContext
    ) -> NDArray[np.float64]:
        velocity = world.pedestrians.velocity.copy()
        velocity[~world.pedestrians.valid] = 0.0
        return velocity


class Static(Behavior):
    """Stands still."""

    name = "static"
    description = "stands still where it starts"

    def compute_velocities(
        self, world: WorldState, controlled: NDArray[np.bool_], ctx: StepContext
    ) -> NDArray[np.float64]:
        return np.zeros_like(world.pedestrians.velocity)


@hookimpl
def pedsimkit_behaviors() -> Sequence[type[Behavior]]:
    return [ConstantVelocity, KeepVelocity, Static]
