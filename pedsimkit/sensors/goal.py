"""The ``goal`` sensor: the target pose (x, y, alpha) in the robot frame (the paper's g^t)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel

from pedsimkit.core.behavior import NoParams, StepContext
from pedsimkit.core.sensor import Sensor, SensorSpec
from pedsimkit.core.state import WorldState
from pedsimkit.sensors._params import validate_params
from pedsimkit.sensors.maps import goal_in_robot_frame

__all__ = ["TargetPose"]


class TargetPose(Sensor[NoParams]):
    """(x, y, alpha) of each robot's goal: x m ahead, y m to the left, alpha = goal heading - heading.

    alpha is wrapped to [-pi, pi) rad. Padding and parked robots read zeros.
    """

    name = "goal"
    description = "target pose (x, y, alpha) in the robot frame (paper: target pose)"

    def __init__(self, params: Mapping[str, Any] | BaseModel | None = None) -> None:
        self.params = validate_params(NoParams, params, self.name)

    def spec(self) -> SensorSpec:
        return SensorSpec("goal", (3,), float("-inf"), float("inf"))

    def observe(self, world: WorldState, ctx: StepContext) -> NDArray[np.float32]:
        """(E, R, 3) float32: x m, y m, alpha rad, robot frame."""
        r = world.robots
        pose = goal_in_robot_frame(r.position, r.heading, r.goal, r.goal_heading)
        pose[~r.present] = 0.0
        return pose
