"""A single-robot Gymnasium environment, registered as ``pedsimkit/CrowdNav-v0``.

    import gymnasium, pedsimkit
    env = gymnasium.make("pedsimkit/CrowdNav-v0", scenario="random", behavior={"orca": 0.5, "sfm": 0.5})

Keyword arguments choose the scenario, the strategy or mixture, the sensors and the action type.
The observation is a Dict of ``sensor_map`` (1, 48, 48), ``ped_map`` (3, 48, 48) and ``goal``
(3,) (the configured sensors); the action is ``Discrete(28)`` or a ``Box`` of (v, w).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.envs.config import DEFAULT_SENSORS, EnvConfig, EnvGroup

__all__ = ["CrowdNavEnv"]

STAND_STILL_INDEX = int(np.flatnonzero((DISCRETE_ACTIONS == 0.0).all(axis=1))[0])
"""Index of (v, w) = (0, 0) among the 28 discrete actions."""


class CrowdNavEnv(gym.Env[dict[str, np.ndarray], Any]):
    """One robot among pedestrians (see the module docstring).

    Args:
        scenario: generated scenario name or a scenario file path.
        behavior: strategy name or ``{name: weight}`` mixture for the pedestrians.
        sensors: ``{sensor name: params}``; the paper's three by default.
        action: ``"discrete"`` (28 pairs) or ``"continuous"``.
        scenario_params: overrides of :class:`pedsimkit.core.scenarios.ScenarioParams`; a generated
            scenario gets ``robots=1`` unless set here (further robots would stand still).
        config: any further :class:`EnvConfig` fields (reward, world, max_episode_steps, ...).
    """

    metadata = {"render_modes": []}  # noqa: RUF012 - Gymnasium's documented class attribute

    def __init__(
        self,
        scenario: str = "random",
        behavior: str | dict[str, float] = "orca",
        sensors: dict[str, dict[str, Any]] | None = None,
        action: str = "discrete",
        scenario_params: dict[str, Any] | None = None,
        **config: Any,
    ) -> None:
        params = dict(scenario_params or {})
        if not scenario.endswith((".yaml", ".yml")):
            params.setdefault("robots", 1)
        self.config = EnvConfig.model_validate(
            {
                "groups": [EnvGroup(scenario=scenario, behavior=behavior, count=1, scenario_params=params)],
                "sensors": sensors if sensors is not None else dict(DEFAULT_SENSORS),
                "action": action,
                "robot_reset": "park",
                **config,
            }
        )
        self._env = CrowdNavVecEnv(self.config, auto_reset=False)
        self.observation_space = spaces.Dict(
            {
                key: spaces.Box(spec.low, spec.high, shape=spec.shape, dtype=np.dtype(spec.dtype))
                for key, spec in self._env.observation_specs.items()
            }
        )
        if self.config.action == "discrete":
            self.action_space: spaces.Space[Any] = spaces.Discrete(len(DISCRETE_ACTIONS))
        else:
            w = self.config.world
            self.action_space = spaces.Box(
                np.array([0.0, -w.max_angular_speed], np.float32),
                np.array([w.max_linear_speed, w.max_angular_speed], np.float32),
                dtype=np.float32,
            )
        self._needs_reset = True

    @property
    def world(self) -> Any:
        """The underlying :class:`pedsimkit.core.World` (one environment)."""
        return self._env.world

    def _single(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {key: value[0].copy() for key, value in observation.items()}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        # Gymnasium seeds only here: a seed restarts the scene stream, no seed continues it.
        scene_seed = int(self.np_random.integers(0, 2**63 - 1))
        observation = self._env.reset(seed=scene_seed)
        self._needs_reset = False
        return self._single(observation), {"scene": self._env.world.scenes[0].name}

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise gym.error.ResetNeeded("call reset() before step() (the episode has ended)")
        arr = np.asarray(action)
        # Robots other than the first (only in scenario files) stand still: (v, w) = (0, 0).
        if self.config.action == "discrete":
            actions = np.full(self._env.num_agents, STAND_STILL_INDEX, dtype=np.float64)
            actions[0] = arr.reshape(-1)[0]
        else:
            actions = np.zeros((self._env.num_agents, 2))
            actions[0] = arr.reshape(2)
        observation, reward, terminated, truncated, info = self._env.step(actions)
        done = bool(terminated[0] or truncated[0])
        self._needs_reset = done
        details = {
            "arrived": bool(info.arrived[0]),
            "collision_pedestrian": bool(info.collision_pedestrian[0]),
            "collision_robot": bool(info.collision_robot[0]),
            "collision_obstacle": bool(info.collision_obstacle[0]),
            "reward_terms": {k: float(v[0]) for k, v in info.reward_terms.items()},
            "nearest_pedestrian_distance": float(info.nearest_pedestrian_distance[0]),
        }
        return self._single(observation), float(reward[0]), bool(terminated[0]), bool(truncated[0]), details
