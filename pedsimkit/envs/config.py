"""Configuration of the navigation environments (validated, every field documented)."""

from __future__ import annotations

import copy
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from pedsimkit.core.behavior_choice import BehaviorOption, check_behavior_name, check_behavior_params
from pedsimkit.core.plugins import PluginRegistry
from pedsimkit.core.world import WorldConfig
from pedsimkit.envs.reward import RewardConfig
from pedsimkit.errors import ConfigError, PedsimkitError

__all__ = ["DEFAULT_SENSORS", "EnvConfig", "EnvGroup"]

DEFAULT_SENSORS: dict[str, dict[str, Any]] = {"sensor-map": {}, "ped-map": {}, "goal": {}}
"""The paper's observation: sensor map, pedestrian map, target pose."""


class EnvGroup(BaseModel):
    """``count`` environments of one scenario with one strategy or a per-pedestrian mixture."""

    model_config = ConfigDict(extra="forbid")

    scenario: str = Field(description="generated scenario name, or a path to a scenario file (.yaml)")
    behavior: str | dict[str, float] = Field("orca", description="strategy name or {name: weight} mixture")
    count: int = Field(1, ge=1, description="number of environments in this group")
    scenario_params: dict[str, Any] = Field(default_factory=dict, description="pedsimkit.core.scenarios.ScenarioParams")

    @field_validator("behavior")
    @classmethod
    def _weights_valid(cls, value: str | dict[str, float]) -> str | dict[str, float]:
        if isinstance(value, dict) and (not value or any(w < 0 for w in value.values()) or sum(value.values()) <= 0):
            raise ValueError("mixture weights must be >= 0 and sum to > 0")
        return value

    @property
    def label(self) -> str:
        """``"random/orca"`` or ``"circular/orca+sfm"`` for logs."""
        name = self.behavior if isinstance(self.behavior, str) else "+".join(self.behavior)
        return f"{self.scenario.rsplit('/', 1)[-1]}/{name}"


class EnvConfig(BaseModel):
    """A batch of navigation environments.

    The defaults reproduce the paper's training mixture: four groups {random, circular} x
    {ORCA, SFM}, the 48x48 sensor map, the 3x48x48 pedestrian map and the target pose, discrete
    actions, the paper's reward and 200-step episodes.
    """

    model_config = ConfigDict(extra="forbid")

    groups: list[EnvGroup] = Field(
        default_factory=lambda: [
            EnvGroup(scenario="random", behavior="orca"),
            EnvGroup(scenario="random", behavior="sfm"),
            EnvGroup(scenario="circular", behavior="orca"),
            EnvGroup(scenario="circular", behavior="sfm"),
        ],
        min_length=1,
    )
    world: WorldConfig = Field(default_factory=WorldConfig)
    sensors: dict[str, dict[str, Any]] = Field(default_factory=lambda: copy.deepcopy(DEFAULT_SENSORS))
    behavior_params: dict[str, dict[str, Any]] = Field(default_factory=dict, description="per strategy")
    action: Literal["discrete", "continuous"] = "discrete"
    reward: RewardConfig = Field(default_factory=RewardConfig)
    max_episode_steps: int = Field(200, ge=1, description="paper, Table I: an episode times out after this")
    robot_reset: Literal["respawn", "park"] = Field(
        "respawn",
        description="respawn: a finished robot starts a new episode at once (training); "
        "park: it leaves the scene and the scene restarts when all its robots are done (evaluation)",
    )
    scene_max_steps: int | None = Field(
        1000, ge=1, description="re-sample a scene after this many steps (respawn mode), truncating running episodes"
    )
    spawn_clearance: float = Field(0.5, ge=0.0, description="free gap around a respawned robot, m")
    seed: int = 0

    @property
    def num_envs(self) -> int:
        """E, environments over all groups."""
        return sum(g.count for g in self.groups)

    def check_strategies(self, where: str = "env", registry: PluginRegistry | None = None) -> None:
        """Check every strategy name and parameter set against the plug-in registry.

        Group strategies and mixture keys must be registered (did-you-mean, or the failed plug-in's
        reason), and every ``behavior_params`` entry must pass its strategy's ``Params``, whether a
        group uses that strategy or not (a shared parameter block stays valid when a mixture weight
        is set to 0, and a typo in it is still an error). Not a pydantic validator: a checkpoint's
        config must still load where one of its plug-ins is no longer installed.

        Args:
            where: the path of this config in its file, prefixed to the field (``"cfg.yaml: env"``).

        Raises:
            ConfigError: ``"<where>.groups.1.behavior.sfn: unknown behavior 'sfn' (did you mean 'sfm'?)..."``
                or ``"<where>.behavior_params.sfm.gama: Extra inputs are not permitted (got 1)"``.
        """
        for k, group in enumerate(self.groups):
            names = [group.behavior] if isinstance(group.behavior, str) else list(group.behavior)
            for name in names:
                field = f"{where}.groups.{k}.behavior" + ("" if isinstance(group.behavior, str) else f".{name}")
                try:
                    check_behavior_name(name, registry)
                except PedsimkitError as exc:
                    raise ConfigError(f"{field}: {exc}") from None
        try:
            check_behavior_params(self.behavior_params, registry)
        except ConfigError as exc:
            raise ConfigError(f"{where}.behavior_params.{exc}") from None

    def with_behavior(self, option: BehaviorOption) -> EnvConfig:
        """A copy in which every group uses ``option``'s strategy or mixture, with its parameters merged in."""
        data = self.model_dump()
        for group in data["groups"]:
            group["behavior"] = option.choice
        data["behavior_params"] = option.merged_params(self.behavior_params)
        return EnvConfig.model_validate(data)
