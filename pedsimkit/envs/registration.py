"""Registers the Gymnasium id ``pedsimkit/CrowdNav-v0`` (done on ``import pedsimkit``): the single env
for ``gymnasium.make`` and the batched vector env for ``gymnasium.make_vec``."""

from __future__ import annotations

import gymnasium as gym

ENV_ID = "pedsimkit/CrowdNav-v0"

if ENV_ID not in gym.registry:
    gym.register(
        id=ENV_ID,
        entry_point="pedsimkit.envs.gym_env:CrowdNavEnv",
        vector_entry_point="pedsimkit.envs.gym_vector:CrowdNavVectorEnv",
        max_episode_steps=None,
    )
