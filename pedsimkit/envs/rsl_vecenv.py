"""rsl-rl adapter: :class:`CrowdNavVecEnv` behind ``rsl_rl.env.VecEnv`` (rsl-rl-lib >= 5.5).

The contract (notes/rsl_rl.md): TensorDict observations with ``batch_size=[num_envs]`` (here one
"env" of rsl-rl = one robot agent), ``step`` auto-resets, ``extras["time_outs"]`` carries
truncations only (PPO bootstraps them), ``extras["log"]`` holds per-episode values of the episodes
that ended in this step (rsl-rl concatenates them over the iteration and logs the mean, so these
are true rates over finished episodes). Discrete actions arrive as one float index per agent
(``num_actions = 1``). ``reward_scale`` multiplies the rewards the learner sees; the logged
``/nav/episode_return`` stays in the environment's (the paper's) units.

Every step returns *new* tensors: PPO keeps a reference to the observation it acted on until the
step is recorded, so updating one buffer in place would store the next observation instead.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from pedsimkit.envs.batched import CrowdNavVecEnv, StepInfo
from pedsimkit.envs.config import EnvConfig

__all__ = ["RslRlNavEnv"]


class RslRlNavEnv(VecEnv):
    """``VecEnv`` over all robot agents of a :class:`CrowdNavVecEnv`.

    Attributes:
        num_envs: A, the number of robot agents.
        num_actions: 1 for discrete (an index carried as float), 2 for continuous (v, w).
        max_episode_length: steps before a time-out.
        reward_scale: the rewards returned by :meth:`step` are the environment's times this.
        episode_length_buf: (A,) int64 on ``device``; the runner may overwrite it
            (``init_at_random_ep_len``), and the next step honours that.
    """

    def __init__(
        self,
        config: EnvConfig,
        device: str | torch.device = "cpu",
        env: CrowdNavVecEnv | None = None,
        reward_scale: float = 1.0,
    ) -> None:
        self.env = env or CrowdNavVecEnv(config)
        self.reward_scale = reward_scale
        self.cfg = config.model_dump(mode="json")
        self.device = torch.device(device)
        self.num_envs = self.env.num_agents
        self.num_actions = 1 if config.action == "discrete" else 2
        self.max_episode_length = config.max_episode_steps
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        self._synced_lengths = np.zeros(self.num_envs, np.int64)
        self._obs = self._to_tensordict(self.env.observe())

    def _to_tensordict(self, observation: dict[str, np.ndarray]) -> TensorDict:
        return TensorDict(
            {key: torch.from_numpy(np.ascontiguousarray(value)).to(self.device) for key, value in observation.items()},
            batch_size=[self.num_envs],
            device=self.device,
        )

    def get_observations(self) -> TensorDict:
        """The current observation: {sensor_map (A,1,48,48), ped_map (A,3,48,48), goal (A,3), ...}."""
        return self._obs

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict[str, Any]]:
        """Step every agent; returns (obs, rewards (A,), dones (A,), extras)."""
        lengths = self.episode_length_buf.cpu().numpy()
        if not np.array_equal(lengths, self._synced_lengths):
            # The runner rewrote the buffer (random initial episode lengths): adopt it.
            self.env.episode_length = lengths.astype(np.int64).copy()
        observation, reward, terminated, truncated, info = self.env.step(actions.detach().cpu().numpy())
        self._obs = self._to_tensordict(observation)
        rewards = torch.from_numpy((reward * self.reward_scale).astype(np.float32)).to(self.device)
        dones = torch.from_numpy(terminated | truncated).to(self.device)
        time_outs = torch.from_numpy(truncated.copy()).to(self.device)
        self._synced_lengths = self.env.episode_length.copy()
        self.episode_length_buf.copy_(torch.from_numpy(self._synced_lengths))
        extras = {"time_outs": time_outs, "log": self.episode_log(info)}
        return self._obs, rewards, dones, extras

    def episode_log(self, info: StepInfo) -> dict[str, torch.Tensor]:
        """Per-episode values of the episodes that ended now on their own terms (not those cut by a
        scene re-sample), by metric and by group."""
        done = info.finished
        if not done.any():
            return {}
        log: dict[str, torch.Tensor] = {}

        def put(key: str, values: np.ndarray) -> None:
            log[key] = torch.as_tensor(values, dtype=torch.float32, device=self.device)

        collided = info.collision_pedestrian | info.collision_robot | info.collision_obstacle
        put("/nav/success_rate", info.arrived[done])
        put("/nav/collision_rate", collided[done])
        put("/nav/collision_pedestrian_rate", info.collision_pedestrian[done])
        put("/nav/collision_robot_rate", info.collision_robot[done])
        put("/nav/collision_obstacle_rate", info.collision_obstacle[done])
        put("/nav/timeout_rate", info.truncated[done])
        put("/nav/episode_return", info.episode_return[done])
        for index, label in enumerate(self.env.group_labels()):
            in_group = done & (self.env.agent_group == index)
            if in_group.any():
                put(f"/nav_success/{label}", info.arrived[in_group])
        return log
