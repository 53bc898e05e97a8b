"""The ``ppo`` policy plug-in: a trained map-based PPO policy (torch is imported on first use)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from pedsimkit.core.params import PluginParams
from pedsimkit.core.policy import ActionSpec, ObservationSpec, Policy, PolicySpec, per_robot
from pedsimkit.core.scene import DEFAULT_ROBOT_RADIUS
from pedsimkit.core.state import WorldState
from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.errors import ConfigError
from pedsimkit.policies.goal_capture import GoalCapture
from pedsimkit.policies.shield import VETOED_COST, SensorMapShield, shield_for_sensors

if TYPE_CHECKING:  # the module imports torch
    from pedsimkit.policies.ppo_policy import LoadedPolicy

__all__ = ["PPOParams", "PPOPolicy"]


class PPOParams(PluginParams):
    checkpoint: str = Field(description="policy file or training checkpoint (.pt)")
    device: str = Field("cpu", description="torch device the networks run on")
    stochastic: bool = Field(False, description="sample actions instead of taking the most probable / the mean")
    shield_horizon: float = Field(
        0.0,
        ge=0,
        description="s; > 0: take the most probable of the 28 actions whose next shield_horizon seconds keep the "
        "robot's disc off every occupied cell of its sensor map (pedsimkit.policies.shield; 0: off)",
    )
    shield_margin: float = Field(0.05, ge=0, description="m added to the robot's radius in the shield's check")
    shield_movers: bool = Field(
        True,
        description="the shield predicts the pedestrian map's movers at their velocity (a policy that reads a "
        "ped-map with absolute velocities; without one, or with false, it checks the sensor map as it is)",
    )
    shield_radius: float = Field(
        DEFAULT_ROBOT_RADIUS, gt=0, description="m, the robot's radius in the shield's check (the scenarios': 0.17)"
    )
    capture_horizon: float = Field(
        0.0,
        ge=0,
        description="s; > 0: where some of the 28 actions held this long bring the robot within its arrival "
        "tolerance of the goal, take the most probable of those (pedsimkit.policies.goal_capture; 0: off)",
    )
    capture_margin: float = Field(
        0.02, ge=0, description="m taken off the training world's arrival tolerance in the goal capture's check"
    )


class PPOPolicy(Policy[PPOParams]):
    """A trained PPO-PSD / PSC / SD policy loaded from a policy file or training checkpoint.

    Its :meth:`spec` comes from the file: the observation groups and shapes the networks read,
    the 28 discrete (v, w) actions (PSD, SD) or the continuous bounds of the training world (PSC),
    the variant and the training environment.
    """

    name = "ppo"
    description = "a trained map-based PPO policy (PPO-PSD / PSC / SD) loaded from a checkpoint"
    kinematics = "unicycle"
    uses_world_state = False

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(params)
        # torch loads with the first PPO policy, not with the plug-in listing
        from pedsimkit.policies.ppo_policy import load_policy

        self.loaded = load_policy(self.params.checkpoint, self.params.device)
        self._spec = _spec_of(self.loaded)
        self.shield = _shield_of(self.loaded, self.params) if self.params.shield_horizon > 0 else None
        self.capture = _capture_of(self.loaded, self.params) if self.params.capture_horizon > 0 else None

    def spec(self) -> PolicySpec:
        return self._spec

    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        reads = {k: observation[k] for k in self.loaded.groups}
        return per_robot(self._act_stochastic_or_not, reads)

    def act_per_agent(self, observation: Mapping[str, NDArray[np.float32]]) -> NDArray[np.float64]:
        """Deterministic (B, 2) (v m/s, w rad/s) commands: the most probable action (with the
        shield: the most probable one it lets through; with goal capture: of those, the most
        probable one that reaches the goal, where one does), or the mean."""
        if self.shield is None and self.capture is None:
            return self.loaded.commands(self.loaded.actions(observation))
        probabilities = self.loaded.probabilities(observation)
        allowed = self._allowed(observation, len(probabilities))
        if self.capture is not None:
            chosen = self.capture.choose(probabilities, observation["goal"], allowed)
        else:
            chosen = np.where(allowed, probabilities, -np.inf).argmax(axis=1)
        return DISCRETE_ACTIONS[chosen]

    def _allowed(self, observation: Mapping[str, NDArray[np.float32]], batch: int) -> NDArray[np.bool_]:
        """(B, 28) the actions the shield lets through (all of them without a shield)."""
        if self.shield is None:
            return np.ones((batch, len(DISCRETE_ACTIONS)), dtype=bool)
        return ~self.shield.effective_vetoes(observation["sensor_map"], observation.get("ped_map"))

    def details(self, observation: Mapping[str, NDArray[np.float32]]) -> dict[str, NDArray[np.float64]]:
        return self.loaded.details(observation)

    @property
    def scores_discrete_actions(self) -> bool:
        """Whether :meth:`observed_action_costs` can score the 28 actions (a discrete policy)."""
        return bool(self.loaded.discrete)

    def observed_action_costs(self, observation: Mapping[str, NDArray[np.float32]]) -> NDArray[np.float64]:
        """(E, R, 28) -log pi(a | s) for (E, R, ...) per-slot observations, the shield's vetoes (when on)
        excluded and the rest renormalised; a vetoed action costs :data:`VETOED_COST`. Where goal
        capture takes an action, that action is the only one left (cost 0, every other
        :data:`VETOED_COST`). The argmin is the action :meth:`act` takes; softmax(-costs) is the
        policy's distribution as the shield and the capture leave it (a teacher's soft labels,
        ``pretrain.soft_label_temperature: 1``)."""
        if not self.loaded.discrete:
            raise ConfigError(f"policy 'ppo' ({self.loaded.path}): a continuous policy has no action costs")
        reads = {k: observation[k] for k in self.loaded.groups}
        return per_robot(self._costs_per_agent, reads, columns=len(DISCRETE_ACTIONS))

    def _costs_per_agent(self, observation: Mapping[str, NDArray[np.float32]]) -> NDArray[np.float64]:
        """(B, 28) :meth:`observed_action_costs` of (B, ...) observations."""
        probabilities = self.loaded.probabilities(observation)
        allowed = self._allowed(observation, len(probabilities))
        if self.shield is not None:
            probabilities = np.where(allowed, probabilities, 0.0)
            probabilities /= probabilities.sum(axis=1, keepdims=True)
        if self.capture is not None:
            captured = self.capture.captured_action(probabilities, observation["goal"], allowed)
            only = np.eye(len(DISCRETE_ACTIONS), dtype=np.float64)[np.maximum(captured, 0)]
            probabilities = np.where(captured[:, None] >= 0, only, probabilities)
        costs: NDArray[np.float64] = -np.log(np.maximum(probabilities, np.exp(-VETOED_COST)))
        return costs

    def _act_stochastic_or_not(self, observation: Mapping[str, NDArray[np.float32]]) -> NDArray[np.float64]:
        if self.shield is not None or self.capture is not None:
            return self.act_per_agent(observation)
        return self.loaded.commands(self.loaded.actions(observation, stochastic=self.params.stochastic))


def _refuse_unless_greedy_discrete(
    loaded: LoadedPolicy, params: PPOParams, where: str, filter_: str, kind: str
) -> None:
    """A filter over the 28 actions (the shield, goal capture) needs a discrete, greedy policy."""
    if not loaded.discrete:
        raise ConfigError(f"{where}: {filter_} chooses among the 28 discrete actions; this policy is continuous")
    if params.stochastic:
        raise ConfigError(f"{where}: {filter_} keeps the most probable {kind} action; it needs stochastic: false")


def _shield_of(loaded: LoadedPolicy, params: PPOParams) -> SensorMapShield:
    """The shield over the policy's own sensor map (its training config's ``sensor-map`` settings)."""
    where = f"policy 'ppo' ({loaded.path}): shield_horizon"
    _refuse_unless_greedy_discrete(loaded, params, where, "the shield", "safe")
    try:
        shield, predicts_movers = shield_for_sensors(
            loaded.config.env.sensors,
            loaded.groups,
            params.shield_horizon,
            params.shield_radius,
            params.shield_margin,
            params.shield_movers,
        )
    except ValueError as error:
        raise ConfigError(f"{where}: {error}") from None
    if params.shield_movers and not predicts_movers and "shield_movers" in params.model_fields_set:
        raise ConfigError(
            f"policy 'ppo' ({loaded.path}): shield_movers: needs a policy that reads a ped-map with absolute "
            "velocities on its sensor map's grid"
        )
    return shield


def _capture_of(loaded: LoadedPolicy, params: PPOParams) -> GoalCapture:
    """Goal capture in the policy's training world (its step and arrival tolerance)."""
    where = f"policy 'ppo' ({loaded.path}): capture_horizon"
    _refuse_unless_greedy_discrete(loaded, params, where, "goal capture", "reaching")
    if "goal" not in loaded.groups:
        raise ConfigError(f"{where}: needs a policy that reads the goal sensor")
    world = loaded.config.env.world
    try:
        return GoalCapture(params.capture_horizon, world.dt, world.robot_goal_tolerance, params.capture_margin)
    except ValueError as error:
        raise ConfigError(f"policy 'ppo' ({loaded.path}): capture_margin: {error}") from None


def _spec_of(loaded: LoadedPolicy) -> PolicySpec:
    """The contract of a :class:`~pedsimkit.policies.ppo_policy.LoadedPolicy`, read from its file."""
    world = loaded.config.env.world
    choices = tuple((float(v), float(w)) for v, w in DISCRETE_ACTIONS) if loaded.discrete else ()
    return PolicySpec(
        kinematics="unicycle",
        observations=tuple(ObservationSpec(k, tuple(int(n) for n in loaded.shapes[k])) for k in loaded.groups),
        reads_world=False,
        actions=ActionSpec(
            low=(0.0, -float(world.max_angular_speed)),
            high=(float(world.max_linear_speed), float(world.max_angular_speed)),
            choices=choices,
        ),
        variant=str(loaded.config.policy.variant),
        trained_env=loaded.config.env.model_dump(),
        source=str(loaded.path),
    )
