"""Two reference strategies: ``constant-velocity`` and ``static``.

``constant-velocity`` is CrowdNav's "non-cooperative" human: it walks straight at its goal at its
max speed and ignores everyone (robots, pedestrians and obstacles). ``static`` stands still.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from pedsimkit.behaviors._common import preferred_velocity
from pedsimkit.core.behavior import Behavior, StepContext
from pedsimkit.core.hookspecs import hookimpl
from pedsimkit.core.state import WorldState

__all__ = ["ConstantVelocity", "Static"]


class ConstantVelocity(Behavior):
    """Walks straight at its goal at max speed, ignoring everyone."""

    name = "constant-velocity"
    description = "walks straight at its goal at max speed and ignores robots, pedestrians and obstacles"

    def compute_velocities(
        self, world: WorldState, controlled: NDArray[np.bool_], ctx: StepContext
    ) -> NDArray[np.float64]:
        return preferred_velocity(world)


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
    return [ConstantVelocity, Static]
