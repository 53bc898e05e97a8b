"""The ``ppo`` policy plug-in: a trained map-based PPO policy (torch is imported on first use)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from pedsimkit.core.params import PluginParams
from pedsimkit.core.policy import ActionSpec, ObservationSpec, Policy, PolicySpec, per_robot
from pedsimkit.core.state import WorldState
from pedsimkit.envs.actions import DISCRETE_ACTIONS

if TYPE_CHECKING:  # the module imports torch
    from pedsimkit.policies.ppo_policy import LoadedPolicy

__all__ = ["PPOParams", "PPOPolicy"]


class PPOParams(PluginParams):
    checkpoint: str = Field(description="policy file or training checkpoint (.pt)")
    device: str = Field("cpu", description="torch device the networks run on")
    stochastic: bool = Field(False, description="sample actions instead of taking the most probable / the mean")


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

    def spec(self) -> PolicySpec:
        return self._spec

    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        reads = {k: observation[k] for k in self.loaded.groups}
        return per_robot(self._act_stochastic_or_not, reads)

    def act_per_agent(self, observation: Mapping[str, NDArray[np.float32]]) -> NDArray[np.float64]:
        """Deterministic (B, 2) (v m/s, w rad/s) commands: the most probable action, or the mean."""
        return self.loaded.commands(self.loaded.actions(observation))

    def details(self, observation: Mapping[str, NDArray[np.float32]]) -> dict[str, NDArray[np.float64]]:
        return self.loaded.details(observation)

    def _act_stochastic_or_not(self, observation: Mapping[str, NDArray[np.float32]]) -> NDArray[np.float64]:
        return self.loaded.commands(self.loaded.actions(observation, stochastic=self.params.stochastic))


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
