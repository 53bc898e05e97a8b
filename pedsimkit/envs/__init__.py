"""Navigation environments: the batched numpy env, its rsl-rl adapter and a Gymnasium env."""

from pedsimkit.envs.actions import DISCRETE_ACTIONS
from pedsimkit.envs.batched import CrowdNavVecEnv, StepInfo
from pedsimkit.envs.config import EnvConfig, EnvGroup
from pedsimkit.envs.reward import RewardConfig, compute_reward

__all__ = [
    "DISCRETE_ACTIONS",
    "CrowdNavVecEnv",
    "EnvConfig",
    "EnvGroup",
    "RewardConfig",
    "StepInfo",
    "compute_reward",
]
