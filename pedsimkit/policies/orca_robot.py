"""``orca``: the paper's ORCA baseline — the robot is an ORCA agent with perfect sensing (holonomic).

The robot solves RVO2's ORCA among the pedestrians, the other robots and the obstacles, with its
preferred velocity toward its goal at its max speed (slowed so as not to overshoot). ORCA outputs
a world-frame velocity, so this policy needs ``kinematics="holonomic"`` robots (the evaluator sets
it); as in the paper, it has no angular-velocity change.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from pedsimkit.behaviors._common import preferred_velocity
from pedsimkit.behaviors.orca import Orca, OrcaParams
from pedsimkit.core.policy import Policy
from pedsimkit.core.state import PedestrianState, RobotState, WorldState

__all__ = ["OrcaRobot"]


class OrcaRobotParams(OrcaParams):
    max_speed: float = Field(0.6, gt=0, description="robot max speed, m/s")


def _agents_view(world: WorldState, robot_speed: float) -> tuple[WorldState, int]:
    """The world with the robots appended to the pedestrians (and no robots): ORCA agents for all."""
    p, r = world.pedestrians, world.robots
    n = p.count
    present = r.present
    peds = PedestrianState(
        position=np.concatenate([p.position, r.position], axis=1),
        velocity=np.concatenate([p.velocity, r.velocity], axis=1),
        goal=np.concatenate([p.goal, r.goal], axis=1),
        start=np.concatenate([p.start, r.position], axis=1),
        radius=np.concatenate([p.radius, r.radius], axis=1),
        max_speed=np.concatenate([p.max_speed, np.full(r.radius.shape, robot_speed)], axis=1),
        valid=np.concatenate([p.valid, present], axis=1),
        strategy=np.concatenate([p.strategy, np.full(present.shape, -1)], axis=1),
        goal_mode=np.concatenate([p.goal_mode, np.zeros(present.shape, np.int64)], axis=1),
        gait_phase=np.concatenate([p.gait_phase, np.zeros(present.shape)], axis=1),
    )
    return replace(world, pedestrians=peds, robots=RobotState.empty(present.shape[0])), n


class OrcaRobot(Policy):
    """ORCA-driven robot with perfect sensing (the paper's ORCA baseline)."""

    name = "orca"
    description = "the paper's ORCA baseline: the robot is an RVO2 ORCA agent with perfect sensing (holonomic)"
    kinematics = "holonomic"
    uses_world_state = True
    Params = OrcaRobotParams

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(params)
        orca_params = {k: v for k, v in self.params.model_dump().items() if k != "max_speed"}
        self._orca = Orca(orca_params)

    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        speed = float(self.params.max_speed)  # type: ignore[attr-defined]
        view, n = _agents_view(world, speed)
        controlled = np.zeros(view.pedestrians.valid.shape, bool)
        controlled[:, n:] = world.robots.present
        velocity = self._orca.solve(view, controlled, preferred_velocity(view), world.dt)
        return velocity[:, n:]
