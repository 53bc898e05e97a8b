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

from pedsimkit.behaviors.orca import Orca, OrcaParams
from pedsimkit.core.geometry import wrap_angle
from pedsimkit.core.policy import ActionSpec, Policy, PolicySpec
from pedsimkit.core.state import WorldState

__all__ = ["OrcaRobot", "OrcaUnicycle"]


class OrcaRobotParams(OrcaParams):
    max_speed: float = Field(0.6, gt=0, description="robot max speed, m/s")


def _robot_preferred_velocity(world: WorldState, robot_speed: float) -> NDArray[np.float64]:
    """(E, R, 2) m/s, world frame: toward the goal at ``robot_speed``, slowed so as not to overshoot
    (``preferred_velocity`` of a pedestrian, for the robots); zero for robots not present."""
    r = world.robots
    to_goal = r.goal - r.position
    dist = np.linalg.norm(to_goal, axis=-1)
    speed = np.minimum(np.full(dist.shape, robot_speed), dist / world.dt)
    velocity: NDArray[np.float64] = to_goal * (speed / np.maximum(dist, 1e-12))[..., None]
    velocity[~r.present] = 0.0
    return velocity


class OrcaRobot(Policy[OrcaRobotParams]):
    """ORCA-driven robot with perfect sensing (the paper's ORCA baseline)."""

    name = "orca"
    description = "the paper's ORCA baseline: the robot is an RVO2 ORCA agent with perfect sensing (holonomic)"
    kinematics = "holonomic"
    uses_world_state = True

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(params)
        orca_params = {k: v for k, v in self.params.model_dump().items() if k != "max_speed"}
        self._orca = Orca(orca_params)

    def spec(self) -> PolicySpec:
        """World-frame velocities no faster than ``max_speed`` per component, from the world state."""
        s = self.params.max_speed
        return PolicySpec("holonomic", reads_world=True, actions=ActionSpec((-s, -s), (s, s)), variant=self.name)

    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        speed = float(self.params.max_speed)
        preferred = _robot_preferred_velocity(world, speed)
        # Solved on the world itself, so the step's neighbour index serves the robots' search too.
        return self._orca.solve_robots(world, world.robots.present, preferred, speed, world.dt)


class OrcaUnicycleParams(OrcaRobotParams):
    max_angular_speed: float = Field(0.9, gt=0, description="robot |w| limit, rad/s")
    heading_gain: float = Field(2.0, gt=0, description="w = gain * heading error to the ORCA velocity, 1/s")
    safety_margin: float = Field(
        0.1, ge=0, description="ORCA plans with the robot radius plus this, m: room for the turning lag"
    )


class OrcaUnicycle(Policy[OrcaUnicycleParams]):
    """ORCA with perfect sensing, tracked by a differential-drive robot.

    The robot solves the same ORCA problem as ``orca``, then steers toward the ORCA velocity u:
    w = clip(gain * e, +-max_angular_speed) with e the angle from the heading to u, and
    v = |u| cos(e) when |e| < pi/2, else 0 (it turns in place first). A unicycle baseline for the
    paper's robot, and the expert of demonstration pretraining (docs/training.md).
    """

    name = "orca-unicycle"
    description = "ORCA with perfect sensing, steered by a differential-drive robot (unicycle baseline, expert)"
    kinematics = "unicycle"
    uses_world_state = True

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(params)
        own = ("max_angular_speed", "heading_gain", "safety_margin")
        holonomic = {k: v for k, v in self.params.model_dump().items() if k not in own}
        self._holonomic = OrcaRobot(holonomic)

    def spec(self) -> PolicySpec:
        """Unicycle commands, v in [0, max_speed] and |w| <= max_angular_speed, from the world state."""
        p = self.params
        bounds = ActionSpec(low=(0.0, -p.max_angular_speed), high=(p.max_speed, p.max_angular_speed))
        return PolicySpec("unicycle", reads_world=True, actions=bounds, variant=self.name)

    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        """(E, R, 2) (v m/s, w rad/s) for the robots of ``world``."""
        p = self.params
        if p.safety_margin > 0:
            world = world.view(robots=replace(world.robots, radius=world.robots.radius + p.safety_margin))
        velocity = self._holonomic.act(observation, world)  # (E, R, 2) world frame, m/s
        heading = world.robots.heading
        speed = np.linalg.norm(velocity, axis=-1)
        error = wrap_angle(np.arctan2(velocity[..., 1], velocity[..., 0]) - heading)
        # A standing ORCA solution keeps the heading (no spin on the spot).
        error = np.where(speed > 1e-6, error, 0.0)
        w = np.clip(p.heading_gain * error, -p.max_angular_speed, p.max_angular_speed)
        v = np.where(np.abs(error) < np.pi / 2, np.minimum(speed * np.cos(error), p.max_speed), 0.0)
        return np.stack([v, w], axis=-1)
