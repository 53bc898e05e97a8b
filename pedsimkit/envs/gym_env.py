"""A single-robot Gymnasium environment, registered as ``pedsimkit/CrowdNav-v0``.

    import gymnasium, pedsimkit
    env = gymnasium.make("pedsimkit/CrowdNav-v0", scenario="random", behavior={"orca": 0.5, "sfm": 0.5})

Keyword arguments choose the scenario, the strategy or mixture, the sensors and the action type.
The observation is a Dict of ``sensor_map`` (1, 48, 48), ``ped_map`` (3, 48, 48) and ``goal``
(3,) (the configured sensors); the action is ``Discrete(28)`` or a ``Box`` of (v, w).
``render_mode="rgb_array"`` returns top-down frames (:mod:`pedsimkit.envs.render`), ``"human"``
shows them in a window. ``gymnasium.make_vec`` builds the batched
:class:`~pedsimkit.envs.gym_vector.CrowdNavVectorEnv` (the id's vector entry point).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.envs.batched import CrowdNavVecEnv
from pedsimkit.envs.config import DEFAULT_SENSORS, EnvConfig, EnvGroup
from pedsimkit.envs.render import FramePresenter, TopDownRenderer, display_available, require_display

__all__ = ["CrowdNavEnv", "make_env_config", "single_spaces"]

RENDER_MODES = ["rgb_array", "human"]
"""All render modes; an instance's ``metadata["render_modes"]`` has "human" only where a display exists."""

STAND_STILL_INDEX = int(np.flatnonzero((DISCRETE_ACTIONS == 0.0).all(axis=1))[0])
"""Index of (v, w) = (0, 0) among the 28 discrete actions."""


def available_render_modes() -> list[str]:
    """The render modes this machine supports (``"human"`` needs a display)."""
    return list(RENDER_MODES) if display_available() else ["rgb_array"]


def check_render_mode(render_mode: str | None) -> None:
    """Raise a clear error for a render mode that is unknown, or "human" without a display."""
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be one of {RENDER_MODES} or None, got {render_mode!r}")
    if render_mode == "human":
        require_display()


def make_env_config(
    count: int,
    scenario: str,
    behavior: str | dict[str, float],
    sensors: dict[str, dict[str, Any]] | None,
    action: str,
    scenario_params: dict[str, Any] | None,
    config: dict[str, Any],
    one_robot: bool = True,
) -> EnvConfig:
    """The :class:`EnvConfig` of ``count`` environments as the Gymnasium and PettingZoo envs take
    them: finished robots park and the adapter restarts the scene; with ``one_robot`` a generated
    scenario gets one robot unless ``scenario_params`` sets ``robots``."""
    params = dict(scenario_params or {})
    if one_robot and not scenario.endswith((".yaml", ".yml")):
        params.setdefault("robots", 1)
    return EnvConfig.model_validate(
        {
            "groups": [EnvGroup(scenario=scenario, behavior=behavior, count=count, scenario_params=params)],
            "sensors": sensors if sensors is not None else dict(DEFAULT_SENSORS),
            "action": action,
            "robot_reset": "park",
            **config,
        }
    )


def single_spaces(env: CrowdNavVecEnv) -> tuple[spaces.Dict, spaces.Space[Any]]:
    """(observation space, action space) of one robot of ``env``."""
    observation_space = spaces.Dict(
        {
            key: spaces.Box(spec.low, spec.high, shape=spec.shape, dtype=np.dtype(spec.dtype))
            for key, spec in env.observation_specs.items()
        }
    )
    if env.config.action == "discrete":
        return observation_space, spaces.Discrete(len(DISCRETE_ACTIONS))
    w = env.config.world
    action_space = spaces.Box(
        np.array([0.0, -w.max_angular_speed], np.float32),
        np.array([w.max_linear_speed, w.max_angular_speed], np.float32),
        dtype=np.float32,
    )
    return observation_space, action_space


def draw_frame(
    renderer: TopDownRenderer,
    env: CrowdNavVecEnv,
    e: int,
    observation: dict[str, np.ndarray] | None,
    observation_space: spaces.Space[Any],
) -> np.ndarray:
    """The top-down frame of environment ``e`` of ``env`` with its first robot's maps."""
    assert isinstance(observation_space, spaces.Dict)
    ranges = {}
    for key, box in observation_space.spaces.items():
        assert isinstance(box, spaces.Box)
        ranges[key] = (float(np.min(box.low)), float(np.max(box.high)))
    return renderer.draw(env.world.state, e, env.world.scenes[e], observation, ranges)


class CrowdNavEnv(gym.Env[dict[str, np.ndarray], Any]):
    """One robot among pedestrians (see the module docstring).

    Args:
        scenario: generated scenario name or a scenario file path.
        behavior: strategy name or ``{name: weight}`` mixture for the pedestrians.
        sensors: ``{sensor name: params}``; the paper's three by default.
        action: ``"discrete"`` (28 pairs) or ``"continuous"``.
        scenario_params: overrides of :class:`pedsimkit.core.scenarios.ScenarioParams`; a generated
            scenario gets ``robots=1`` unless set here (further robots would stand still).
        render_mode: ``"rgb_array"`` (frames from :meth:`render`), ``"human"`` (a window) or None.
        render_size: side of the scene square in the frames, pixels.
        render_maps: draw the robot's map observations below the scene.
        config: any further :class:`EnvConfig` fields (reward, world, max_episode_steps, ...).

    The observation returned with ``terminated`` or ``truncated`` is the robot's last one, where
    its episode ended.
    """

    metadata = {"render_modes": RENDER_MODES, "render_fps": 10}  # noqa: RUF012 - Gymnasium's class attribute

    def __init__(
        self,
        scenario: str = "random",
        behavior: str | dict[str, float] = "orca",
        sensors: dict[str, dict[str, Any]] | None = None,
        action: str = "discrete",
        scenario_params: dict[str, Any] | None = None,
        render_mode: str | None = None,
        render_size: int = 400,
        render_maps: bool = True,
        **config: Any,
    ) -> None:
        check_render_mode(render_mode)
        self.config = make_env_config(1, scenario, behavior, sensors, action, scenario_params, config)
        self._env = CrowdNavVecEnv(self.config, auto_reset=False, keep_final_observation=True)
        self.observation_space: spaces.Space[Any]
        self.observation_space, self.action_space = single_spaces(self._env)
        self.render_mode = render_mode
        self.metadata = {
            **self.metadata,
            "render_modes": available_render_modes(),
            "render_fps": 1.0 / self.config.world.dt,
        }
        self._renderer = TopDownRenderer(render_size, render_maps)
        self._presenter = FramePresenter(render_mode, self.metadata["render_fps"])
        self._last_observation: dict[str, np.ndarray] | None = None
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
        # A new scene in the existing world, its streams restarted from the scene seed: the same as
        # rebuilding the batch from that seed, without the rebuild.
        self._env.restart_envs(np.array([0]), [scene_seed])
        observation = self._single(self._env.observe())
        self._needs_reset = False
        self._last_observation = observation
        if self.render_mode == "human":
            self.render()
        return observation, {"scene": self._env.world.scenes[0].name}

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
        single = self._single(observation)
        self._last_observation = single
        if self.render_mode == "human":
            self.render()
        return single, float(reward[0]), bool(terminated[0]), bool(truncated[0]), details

    def render(self) -> np.ndarray | None:
        """``"rgb_array"``: the frame (H, W, 3) uint8 RGB of the current state; ``"human"``: show it."""
        if self.render_mode is None:
            gym.logger.warn('render() was called without a render_mode; pass render_mode="rgb_array"')
            return None
        frame = draw_frame(self._renderer, self._env, 0, self._last_observation, self.observation_space)
        return self._presenter.present(frame)

    def close(self) -> None:
        self._presenter.close()
