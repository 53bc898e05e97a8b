"""``straight``: turn toward the goal, then drive at it (no avoidance) — the reference robot."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from pedsimkit.core.geometry import wrap_angle
from pedsimkit.core.params import PluginParams
from pedsimkit.core.policy import ActionSpec, Policy, PolicySpec
from pedsimkit.core.state import WorldState

__all__ = ["StraightToGoal"]


class StraightParams(PluginParams):
    max_linear_speed: float = Field(0.6, gt=0, description="m/s")
    max_angular_speed: float = Field(0.9, gt=0, description="rad/s")
    heading_gain: float = Field(2.0, gt=0, description="w = gain * heading error, 1/s")
    turn_in_place_above: float = Field(0.6, gt=0, description="heading error (rad) above which it turns before driving")


class StraightToGoal(Policy[StraightParams]):
    """Drives straight at its goal with perfect knowledge of its own pose; avoids nothing."""

    name = "straight"
    description = "turns toward its goal and drives straight at it, avoiding nothing (reference robot)"
    kinematics = "unicycle"
    uses_world_state = True

    def spec(self) -> PolicySpec:
        """Unicycle commands within its own speed limits, from the world state (no observations)."""
        p = self.params
        bounds = ActionSpec(low=(0.0, -p.max_angular_speed), high=(p.max_linear_speed, p.max_angular_speed))
        return PolicySpec("unicycle", reads_world=True, actions=bounds, variant=self.name)

    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        p = self.params
        r = world.robots
        to_goal = r.goal - r.position
        distance = np.linalg.norm(to_goal, axis=-1)
        error = wrap_angle(np.arctan2(to_goal[..., 1], to_goal[..., 0]) - r.heading)
        w = np.clip(p.heading_gain * error, -p.max_angular_speed, p.max_angular_speed)
        v = np.where(np.abs(error) > p.turn_in_place_above, 0.0, np.minimum(p.max_linear_speed, distance / world.dt))
        return np.stack([v, w], axis=-1)
