"""The ``ppo`` policy plug-in: a trained map-based PPO policy (torch is imported on first use)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

from pedsimkit.core.policy import Policy
from pedsimkit.core.state import WorldState

__all__ = ["PPOPolicy"]


class PPOParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    checkpoint: str
    device: str = "cpu"
    stochastic: bool = False


class PPOPolicy(Policy):
    """A trained PPO-PSD / PSC / SD policy loaded from a policy file or training checkpoint."""

    name = "ppo"
    description = "a trained map-based PPO policy (PPO-PSD / PSC / SD) loaded from a checkpoint"
    kinematics = "unicycle"
    uses_world_state = False
    Params = PPOParams

    def __init__(self, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(params)
        from pedsimkit.policies.ppo_policy import load_policy

        self.loaded = load_policy(self.params.checkpoint, self.params.device)  # type: ignore[attr-defined]

    @property
    def observation_keys(self) -> list[str]:
        """Observation keys the network reads."""
        return list(self.loaded.groups)

    def act(self, observation: Mapping[str, NDArray[np.float32]], world: WorldState) -> NDArray[np.float64]:
        first = observation[self.loaded.groups[0]]
        e, r = first.shape[:2]
        flat = {k: np.asarray(observation[k]).reshape(e * r, *self.loaded.shapes[k]) for k in self.loaded.groups}
        actions = self.loaded.actions(flat, stochastic=self.params.stochastic)  # type: ignore[attr-defined]
        return self.loaded.commands(actions).reshape(e, r, 2)
