"""Stable-Baselines3 on the batched env: a ``VecEnv`` adapter and the paper's trunk as a features extractor.

    from stable_baselines3 import PPO
    from pedsimkit.envs.sb3 import PaperTrunkExtractor, make_sb3_vec_env

    venv = make_sb3_vec_env(num_envs=16, scenario="random", behavior="sfm")
    model = PPO("MultiInputPolicy", venv, policy_kwargs={"features_extractor_class": PaperTrunkExtractor})
    model.learn(100_000)

SB3's ``VecEnv`` resets finished environments inside ``step`` and hands the last observation over in
``infos[i]["terminal_observation"]`` with ``infos[i]["TimeLimit.truncated"]`` for time-outs, which is
Gymnasium's same-step autoreset: :class:`SB3VecEnv` runs a :class:`CrowdNavVectorEnv` in that mode and
converts its dict-of-arrays infos to SB3's list of dicts. It agrees step for step with SB3's own
``DummyVecEnv`` over ``gymnasium.make("pedsimkit/CrowdNav-v0")`` envs (tests/envs/test_sb3.py).
Needs the ``rl`` extra (``pip install pedsimkit[rl]``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn
from torch import nn

from pedsimkit.envs.gym_vector import CrowdNavVectorEnv
from pedsimkit.policies.network import MapEncoder, NetworkConfig

__all__ = ["PaperTrunkExtractor", "SB3VecEnv", "evaluate_returns", "make_sb3_vec_env"]

_EPISODE_KEYS = ("arrived", "collision_pedestrian", "collision_robot", "collision_obstacle")


class SB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over a :class:`CrowdNavVectorEnv` in ``SAME_STEP`` autoreset mode.

    Observations are ``{key: (E, ...) float32}``; rewards (E,) float32; dones (E,) bool; infos a
    list of E dicts with ``arrived`` and the collision flags, plus ``terminal_observation`` and
    ``TimeLimit.truncated`` where an episode ended.
    """

    def __init__(self, env: CrowdNavVectorEnv) -> None:
        if env.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError(f"SB3VecEnv needs autoreset_mode SAME_STEP, got {env.autoreset_mode}")
        self.env = env
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self) -> dict[str, np.ndarray]:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        observation, infos = self.env.reset(seed=seeds)
        self.reset_infos = [{"scene": name} for name in infos["scene"]]
        self._reset_seeds()
        self._reset_options()
        return observation

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        actions = np.asarray(self._actions)
        if isinstance(self.action_space, spaces.Discrete):
            actions = actions.reshape(self.num_envs)
        observation, rewards, terminated, truncated, infos = self.env.step(actions)
        self._actions = None
        dones = terminated | truncated
        out: list[dict[str, Any]] = []
        for e in range(self.num_envs):
            # A finished episode's step infos sit in final_info; the others' at the top level.
            source = infos["final_info"] if dones[e] else infos
            info: dict[str, Any] = {key: bool(source[key][e]) for key in _EPISODE_KEYS if key in source}
            info["TimeLimit.truncated"] = bool(truncated[e] and not terminated[e])
            if dones[e]:
                info["terminal_observation"] = infos["final_obs"][e]
                self.reset_infos[e] = {"scene": infos["scene"][e]}
            out.append(info)
        return observation, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.env.render() if self.env.render_mode == "rgb_array" else None
        return list(frames) if frames is not None else [None] * self.num_envs

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        # One batch behind all sub-environments: its attributes are theirs.
        return [getattr(self.env, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        result = getattr(self.env, method_name)(*method_args, **kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]


def make_sb3_vec_env(num_envs: int = 16, **kwargs: Any) -> SB3VecEnv:
    """An :class:`SB3VecEnv` of ``num_envs`` sub-environments; ``kwargs`` as for ``gymnasium.make_vec``
    of ``pedsimkit/CrowdNav-v0`` (scenario, behavior, sensors, action, EnvConfig fields)."""
    return SB3VecEnv(CrowdNavVectorEnv(num_envs=num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs))


class PaperTrunkExtractor(BaseFeaturesExtractor):
    """The paper's trunk (Fig. 2) as an SB3 features extractor: the map observations through the
    conv trunk and FC layer of :class:`pedsimkit.policies.network.MapEncoder`, the target pose through
    a linear layer, concatenated. SB3's ``net_arch`` then plays the paper's FC 512 x 2.

    Args:
        observation_space: Dict with (C, H, W) maps and flat vectors (e.g. ``sensor_map``,
            ``ped_map``, ``goal``).
        network: :class:`NetworkConfig` fields (channels, strides, feature_dim, goal_dim, fusion, ...).

    Output: (B, feature_dim + goal_dim) features (feature_dim without vector observations).
    """

    def __init__(self, observation_space: spaces.Dict, network: dict[str, Any] | None = None) -> None:
        config = NetworkConfig.model_validate(network or {})
        shapes = {k: tuple(s.shape or ()) for k, s in observation_space.spaces.items()}
        map_keys = [k for k, shape in shapes.items() if len(shape) == 3]
        vector_keys = [k for k, shape in shapes.items() if len(shape) == 1]
        sides = {shapes[k][1:] for k in map_keys}
        if not map_keys or len(sides) != 1 or len(set(next(iter(sides)))) != 1:
            raise ValueError(f"PaperTrunkExtractor needs square (C, H, W) maps of one size; got {shapes}")
        vector_dim = sum(shapes[k][0] for k in vector_keys)
        super().__init__(observation_space, config.feature_dim + (config.goal_dim if vector_dim else 0))
        self.map_keys, self.vector_keys = map_keys, vector_keys
        self.maps = MapEncoder([shapes[k][0] for k in map_keys], next(iter(sides))[0], config)
        # As in the rsl-rl actor: the vectors (target pose) through one linear layer, no activation.
        self.goal_projection = nn.Linear(vector_dim, config.goal_dim) if vector_dim else None

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        features: torch.Tensor = self.maps([observations[k] for k in self.map_keys])
        if self.goal_projection is None:
            return features
        vectors = torch.cat([observations[k] for k in self.vector_keys], dim=1)
        return torch.cat([features, self.goal_projection(vectors)], dim=1)


def evaluate_returns(model: Any, num_episodes: int = 16, seed: int = 0, **env_kwargs: Any) -> np.ndarray:
    """Undiscounted returns (num_episodes,) of ``model``'s deterministic policy: the first episode of
    each of ``num_episodes`` sub-environments of one batch, seeded ``seed, seed + 1, ...``."""
    env = CrowdNavVectorEnv(num_envs=num_episodes, **env_kwargs)
    observation, _ = env.reset(seed=seed)
    returns = np.zeros(num_episodes)
    running = np.ones(num_episodes, bool)
    while running.any():
        actions, _ = model.predict(observation, deterministic=True)
        observation, rewards, terminated, truncated, _ = env.step(actions)
        returns += np.where(running, rewards, 0.0)
        running &= ~(terminated | truncated)
    env.close()
    return returns
